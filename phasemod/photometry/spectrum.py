"""Amplitude spectra of unevenly sampled data (paper Sect 2.2.1).

The discrete Fourier transform (DFT) of a series y_k sampled at times t_k,
normalised so that a sinusoid of semi-amplitude A gives a peak of height A,

    A(nu) = (2 / N) | sum_k (y_k - <y>) exp(-2 pi i nu t_k) |,

or, with weights w_k (e.g. 1 / sigma_k**2),

    A(nu) = (2 / sum_k w_k) | sum_k w_k (y_k - <y>_w) exp(-2 pi i nu t_k) |,

where <y>_w is the weighted mean.  Amplitudes are in the units of ``values``
(mmag for light curves, s for time delays), frequencies in cycles per unit of
``time`` (c/d for times in days).

On a uniform frequency grid the sum is evaluated with a type-1 non-uniform FFT
(``finufft``) in O(N + M log M) operations instead of the direct O(N M): a
4-yr Kepler light curve (65,000 points) on 0-50 c/d at 10x oversampling
(~700,000 frequencies) takes a few hundredths of a second on one core.
:func:`dft` is the direct sum at arbitrary frequencies: the reference for the
tests and the right tool for a handful of frequencies.

Functions
---------
amplitude_spectrum
    A(nu) on a uniform grid (NUFFT).
fourier_grid
    The complex amplitudes A e^{i phi} on a uniform grid (NUFFT).
frequency_grid
    The grid that :func:`amplitude_spectrum` uses.
dft, amplitude_at
    Direct DFT / amplitude at arbitrary frequencies.
spectral_window
    The spectral window of a sampling (height 1 at nu = 0).
noise_level
    Local mean or median amplitude, for signal-to-noise ratios.
"""

from __future__ import annotations

import threading

import numpy as np

try:  # finufft is a declared dependency; the direct DFT still works without it
    import finufft
except ImportError:  # pragma: no cover - exercised only on broken installs
    finufft = None

__all__ = [
    "DEFAULT_EPS",
    "amplitude_at",
    "amplitude_spectrum",
    "dft",
    "dft_columns",
    "fourier_grid",
    "frequency_grid",
    "LocalMean",
    "noise_level",
    "spectral_window",
]

#: Requested relative precision of the NUFFT.  finufft's error per output is
#: about eps * sum_k |c_k|, i.e. eps * 2 <|y|> in amplitude units; 1e-9 keeps
#: the spectrum within ~3e-9 of the peak height even for pure Gaussian noise
#: with 65,000 points (measured against the direct DFT), far inside the 1e-6
#: that frequency extraction needs, at about the cost of eps = 1e-6.
DEFAULT_EPS = 1e-9

#: Below this eps the finufft kernel for upsampling factor 1.25 would need more
#: than its maximum width of 16 points, so finufft's own choice (2.0) is used.
_EPS_MIN_UPSAMP_125 = 1e-9

#: Largest grid that :func:`fourier_grid` will allocate (16 bytes each).
MAX_FREQUENCIES = 100_000_000

#: Elements of the (frequency x time) block that :func:`dft` builds at once.
_DFT_BLOCK = 2_000_000


# --------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------


def _as_1d(name: str, x, func: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{func}: {name} cannot be converted to float64 numbers ({err})") from None
    if arr.ndim != 1:
        raise ValueError(f"{func}: {name} must be one-dimensional, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(
            f"{func}: {name} contains {int(bad.sum())} NaN or infinite value(s) "
            f"(first at index {int(np.flatnonzero(bad)[0])}); remove them first"
        )
    return arr


def _prepare(time, values, weights, func: str, subtract_mean: bool = True):
    """Check the inputs; drop zero-weight points; subtract the (weighted) mean.

    Returns
    -------
    t, y, w : numpy.ndarray
        Times, values (mean-subtracted if asked) and positive weights.
    """
    t = _as_1d("time", time, func)
    y = _as_1d("values", values, func)
    if t.size != y.size:
        raise ValueError(f"{func}: time and values have different lengths ({t.size} and {y.size})")
    if weights is None:
        w = np.ones_like(t)
    else:
        w = _as_1d("weights", weights, func)
        if w.size != t.size:
            raise ValueError(f"{func}: weights has length {w.size} but time has length {t.size}")
        if (w < 0).any():
            raise ValueError(f"{func}: weights must be non-negative ({int((w < 0).sum())} are negative)")
        keep = w > 0  # a zero-weight point is dropped, also from the time span
        t, y, w = t[keep], y[keep], w[keep]
    if t.size < 2:
        raise ValueError(f"{func}: need at least 2 points with positive weight, got {t.size}")
    if subtract_mean:
        y = y - np.sum(w * y) / np.sum(w)
    return t, y, w


def _check_nthreads(nthreads, func: str) -> int:
    if isinstance(nthreads, bool) or not isinstance(nthreads, (int, np.integer)) or nthreads < 0:
        raise ValueError(f"{func}: nthreads must be a non-negative integer (0 = all cores), got {nthreads!r}")
    return int(nthreads)


def _check_eps(eps, func: str) -> float:
    eps = float(eps)
    if not (1e-15 <= eps < 1e-1):
        raise ValueError(f"{func}: eps must be in [1e-15, 0.1), got {eps}")
    return eps


def _grid_params(t: np.ndarray, fmin, fmax, oversample, df, func: str):
    """Start, step and length of the uniform grid fmin, fmin + df, ... <= fmax."""
    fmin, fmax = float(fmin), float(fmax)
    if not (np.isfinite(fmin) and np.isfinite(fmax)):
        raise ValueError(f"{func}: fmin and fmax must be finite, got {fmin} and {fmax}")
    if fmax <= fmin:
        raise ValueError(f"{func}: fmax ({fmax}) must be greater than fmin ({fmin})")
    if df is None:
        oversample = float(oversample)
        if not (np.isfinite(oversample) and oversample > 0):
            raise ValueError(f"{func}: oversample must be positive, got {oversample}")
        span = float(t.max() - t.min())
        if span <= 0:
            raise ValueError(f"{func}: all times are equal, so the time span is zero; give df explicitly")
        df = 1.0 / (oversample * span)
    else:
        df = float(df)
        if not (np.isfinite(df) and df > 0):
            raise ValueError(f"{func}: df must be positive, got {df}")
    # the small tolerance keeps fmax on the grid when (fmax - fmin) / df is an integer
    n_freq = int(np.floor((fmax - fmin) / df + 1e-9)) + 1
    if n_freq > MAX_FREQUENCIES:
        raise ValueError(
            f"{func}: the grid would have {n_freq} frequencies (more than {MAX_FREQUENCIES}); "
            "raise df, lower oversample or narrow fmin..fmax"
        )
    return fmin, df, n_freq


def _reduce(cycles: np.ndarray) -> np.ndarray:
    """Cycles to the nearest-integer remainder in [-0.5, 0.5] (keeps phases exact)."""
    return cycles - np.rint(cycles)


# --------------------------------------------------------------------------
# the uniform-grid transform
# --------------------------------------------------------------------------


#: Grids of at most this many frequencies keep their NUFFT plan (:data:`_THREAD`) for the next
#: transform of the same time stamps: the prewhitening loop computes the spectrum of the
#: residuals on one grid again and again, and making the plan (finufft's sort of the points and
#: its FFT plan) cost as much as the transform itself.  The fine grid of such a plan is
#: ~1.25 x 16 bytes a frequency (20 MB for the largest kept; a 4-year Kepler search grid has
#: ~330,000 frequencies), :data:`_PLAN_SLOTS` of them at a time.
_PLAN_MAX_FREQUENCIES = 1_000_000
_PLAN_SLOTS = 2
#: The plans kept, per thread (a finufft plan must not run in two threads at once):
#: (n_freq, eps, nthreads, upsampfac, fmin, df), dt copy, (plan, phase factors, points); newest last.
_THREAD = threading.local()


def _planned(dt: np.ndarray, fmin: float, df: float, n_freq: int, eps: float, nthreads: int, upsampfac: float):
    """A finufft type-1 plan with the points of ``dt`` set, and the strengths' phase factors, reused when kept."""
    if not hasattr(_THREAD, "plans"):
        _THREAD.plans = []
    plans = _THREAD.plans
    for k, (key, dt_kept, value) in enumerate(plans):
        if key == (n_freq, eps, nthreads, upsampfac, fmin, df) and dt_kept.shape == dt.shape and np.array_equal(dt_kept, dt):
            plans.append(plans.pop(k))
            return value
    h = n_freq // 2
    dt = np.array(dt, dtype=np.float64)  # our own copy: the plan keeps a reference to its points
    x = 2.0 * np.pi * _reduce(df * dt)
    centre = fmin + h * df
    factors = np.exp(-2j * np.pi * _reduce(centre * dt))
    plan = finufft.Plan(1, (n_freq,), n_trans=1, eps=eps, isign=-1, nthreads=nthreads, upsampfac=upsampfac)
    plan.setpts(x)
    value = (plan, factors, x)
    if n_freq <= _PLAN_MAX_FREQUENCIES:
        plans.append(((n_freq, eps, nthreads, upsampfac, fmin, df), dt, value))
        del plans[:-_PLAN_SLOTS]
    return value


def _grid_sum(dt: np.ndarray, c: np.ndarray, fmin: float, df: float, n_freq: int, eps: float, nthreads: int):
    """F_j = sum_k c_k exp(-2 pi i (fmin + j df) dt_k), j = 0 .. n_freq-1, by a type-1 NUFFT.

    finufft computes f_m = sum_k c_k exp(-i m x_k) for integer modes
    m = -h .. n_freq-1-h, h = n_freq // 2.  With x_k = 2 pi df dt_k (folded into
    [-pi, pi), exact because m is an integer) and the strengths pre-multiplied by
    exp(-2 pi i (fmin + h df) dt_k), mode m is frequency fmin + (m + h) df.
    The plan (points and FFT) is kept for the next call with the same time
    stamps and grid (:func:`_planned`); its transform is the one
    ``finufft.nufft1d1`` makes, bit for bit.
    """
    if finufft is None:  # pragma: no cover
        raise ImportError("phasemod.photometry.spectrum: the finufft package is required for spectra on a grid")
    # Our grids have many more frequencies than points, so the FFT dominates and
    # the smaller fine grid of upsampling factor 1.25 is ~2x faster than 2.0
    # (which finufft's heuristic picks for eps < ~1e-8), at the same accuracy.
    upsampfac = 1.25 if eps >= _EPS_MIN_UPSAMP_125 else 0.0  # 0.0: finufft decides
    plan, factors, _ = _planned(dt, float(fmin), float(df), int(n_freq), eps, nthreads, upsampfac)
    return plan.execute(np.ascontiguousarray(c * factors, dtype=np.complex128))


def frequency_grid(time, fmin=0.0, fmax=50.0, oversample=10, df=None) -> np.ndarray:
    """The uniform frequency grid used by :func:`amplitude_spectrum`.

    Parameters
    ----------
    time : array_like
        Sample times [d].
    fmin, fmax : float
        First frequency and upper limit [c/d]; the grid is fmin, fmin + df, ...
        up to and including fmax if it falls on the grid.
    oversample : float
        Points per resolution element 1/T, with T the time span [d]; ignored if
        ``df`` is given.
    df : float, optional
        Grid step [c/d]; default 1 / (oversample T).

    Returns
    -------
    numpy.ndarray
        Frequencies [c/d], float64.
    """
    t = _as_1d("time", time, "frequency_grid")
    if t.size < 1:
        raise ValueError("frequency_grid: time is empty")
    fmin, df, n_freq = _grid_params(t, fmin, fmax, oversample, df, "frequency_grid")
    return fmin + df * np.arange(n_freq)


def fourier_grid(
    time,
    values,
    fmin,
    df,
    n_freq,
    weights=None,
    t_ref=0.0,
    eps=DEFAULT_EPS,
    nthreads=1,
) -> np.ndarray:
    """Complex amplitudes on the grid fmin + j df (j = 0 .. n_freq-1), by NUFFT.

    The same quantity as :func:`dft` (so ``abs`` gives :func:`amplitude_spectrum`):
    Z(nu) = (2 / sum w) sum_k w_k (y_k - <y>_w) exp(-2 pi i nu (t_k - t_ref)),
    for which a sinusoid A cos(2 pi nu (t - t_ref) + phi) gives Z = A e^{i phi}.

    Parameters
    ----------
    time, values : array_like
        Sample times [d] and values (e.g. [mmag]).
    fmin, df : float
        First frequency and step [c/d].
    n_freq : int
        Number of frequencies.
    weights : array_like, optional
        Non-negative weights (e.g. 1/sigma^2); zero-weight points are ignored.
    t_ref : float or None
        Time origin of the phases [d]; None uses the middle of the time span
        (slightly cheaper; use it when only amplitudes matter).
    eps : float
        Requested relative precision of the NUFFT.
    nthreads : int
        Threads for finufft; default 1 so that parallel workflow jobs do not
        oversubscribe the cores; 0 lets finufft use all cores.

    Returns
    -------
    numpy.ndarray
        complex128, shape (n_freq,), in the units of ``values``.
    """
    func = "fourier_grid"
    t, y, w = _prepare(time, values, weights, func)
    n_freq = int(n_freq)
    if not (1 <= n_freq <= MAX_FREQUENCIES):
        raise ValueError(f"{func}: n_freq must be between 1 and {MAX_FREQUENCIES}, got {n_freq}")
    fmin, df = float(fmin), float(df)
    if not (np.isfinite(fmin) and np.isfinite(df) and df > 0):
        raise ValueError(f"{func}: fmin must be finite and df positive, got {fmin} and {df}")
    eps = _check_eps(eps, func)
    nthreads = _check_nthreads(nthreads, func)
    t0 = 0.5 * (t.min() + t.max())  # centred times keep |x| <= pi / oversample
    z = _grid_sum(t - t0, (2.0 / w.sum()) * w * y, fmin, df, n_freq, eps, nthreads)
    if t_ref is not None and float(t_ref) != t0:
        # move the phase origin from t0 to t_ref: multiply by exp(-2 pi i nu (t0 - t_ref))
        freq = fmin + df * np.arange(n_freq)
        z *= np.exp(-2j * np.pi * _reduce(freq * (t0 - float(t_ref))))
    return z


def amplitude_spectrum(
    time,
    values,
    fmin=0.0,
    fmax=50.0,
    oversample=10,
    df=None,
    weights=None,
    eps=DEFAULT_EPS,
    nthreads=1,
):
    """Fourier amplitude spectrum of unevenly sampled data on a uniform grid.

    A(nu) = (2 / sum w) | sum_k w_k (y_k - <y>_w) exp(-2 pi i nu t_k) |, so a
    sinusoid of semi-amplitude A gives a peak of height A (exactly A at its
    frequency, in the limit of many cycles; between grid points the peak is
    lower by the sinc-shaped scalloping, < 1.6 per cent at 10x oversampling).

    Parameters
    ----------
    time : array_like
        Sample times [d] (any order; BJD - 2400000 is fine).
    values : array_like
        Values at those times, e.g. flux [mmag] or time delays [s]; the
        (weighted) mean is subtracted.
    fmin, fmax : float
        Frequency range [c/d]; the grid runs fmin, fmin + df, ... <= fmax.
    oversample : float
        Grid points per resolution element 1/T (T = time span [d]); default 10.
        For a 4-yr Kepler light curve this gives ~700,000 frequencies on 0-50 c/d.
    df : float, optional
        Grid step [c/d]; overrides ``oversample``.
    weights : array_like, optional
        Non-negative weights, e.g. 1/sigma^2; zero-weight points are ignored
        entirely (also for the time span).  Equal weights give the unweighted
        spectrum.
    eps : float
        Requested NUFFT precision; with the default 1e-9 the spectrum agrees
        with a direct DFT to a few 1e-9 of the peak height.
    nthreads : int
        finufft threads; default 1 (one per workflow job), 0 = all cores.

    Returns
    -------
    freq : numpy.ndarray
        Frequencies [c/d], float64.
    amp : numpy.ndarray
        Amplitudes in the units of ``values``, float64.

    Raises
    ------
    ValueError
        Mismatched lengths, NaN/inf, fewer than 2 usable points, fmax <= fmin,
        negative weights, a zero time span without ``df``.

    Examples
    --------
    >>> t = np.sort(np.random.default_rng(1).uniform(0, 100, 3000))
    >>> freq, amp = amplitude_spectrum(t, 2.0 * np.sin(2 * np.pi * 12.3 * t), 0, 25)
    >>> round(float(freq[np.argmax(amp)]), 2), round(float(amp.max()), 1)
    (12.3, 2.0)
    """
    func = "amplitude_spectrum"
    t, y, w = _prepare(time, values, weights, func)
    fmin, df, n_freq = _grid_params(t, fmin, fmax, oversample, df, func)
    eps = _check_eps(eps, func)
    nthreads = _check_nthreads(nthreads, func)
    t0 = 0.5 * (t.min() + t.max())
    z = _grid_sum(t - t0, (2.0 / w.sum()) * w * y, fmin, df, n_freq, eps, nthreads)
    return fmin + df * np.arange(n_freq), np.abs(z)


def spectral_window(
    time,
    fmin=0.0,
    fmax=50.0,
    oversample=10,
    df=None,
    weights=None,
    eps=DEFAULT_EPS,
    nthreads=1,
):
    """Spectral window of a sampling: W(nu) = | sum_k w_k exp(-2 pi i nu t_k) | / sum w.

    W(0) = 1.  The amplitude spectrum of a unit-amplitude sinusoid of frequency
    nu_0 sampled at ``time`` is, near nu_0, W(nu - nu_0) (plus the small
    leakage of its negative-frequency image at -nu_0), so a peak at
    nu_0 + delta whose height relative to the main peak matches W(delta) is a
    window peak, not a new signal.  Kepler long cadence gives W ~ 1 again at the
    sampling frequency ~48.9 c/d (Nyquist aliases) and small side lobes at
    multiples of 1/372.5 d (the spacecraft orbit).

    Parameters
    ----------
    time : array_like
        Sample times [d].
    fmin, fmax : float
        Frequency range [c/d] (W is symmetric, W(-nu) = W(nu)).
    oversample, df :
        Grid step as in :func:`amplitude_spectrum`.
    weights : array_like, optional
        Non-negative weights (zero-weight points are ignored).
    eps, nthreads :
        As in :func:`amplitude_spectrum`.

    Returns
    -------
    freq : numpy.ndarray
        Frequencies [c/d].
    window : numpy.ndarray
        Dimensionless window amplitude, 1 at nu = 0.
    """
    func = "spectral_window"
    t = _as_1d("time", time, func)
    t, _, w = _prepare(t, np.ones_like(t), weights, func, subtract_mean=False)
    fmin, df, n_freq = _grid_params(t, fmin, fmax, oversample, df, func)
    eps = _check_eps(eps, func)
    nthreads = _check_nthreads(nthreads, func)
    t0 = 0.5 * (t.min() + t.max())
    z = _grid_sum(t - t0, w / w.sum(), fmin, df, n_freq, eps, nthreads)
    return fmin + df * np.arange(n_freq), np.abs(z)


# --------------------------------------------------------------------------
# direct transform at arbitrary frequencies
# --------------------------------------------------------------------------


def dft(time, values, freq, weights=None, t_ref=0.0):
    """Direct discrete Fourier transform at arbitrary frequencies: complex amplitudes.

    Z(nu) = (2 / sum w) sum_k w_k (y_k - <y>_w) exp(-2 pi i nu (t_k - t_ref)).

    A sinusoid y = A cos(2 pi nu (t - t_ref) + phi) gives Z(nu) ~ A e^{i phi}
    (exactly, in the limit of many cycles), i.e. y ~ Re[Z e^{2 pi i nu (t - t_ref)}]:
    ``abs(Z)`` is the amplitude and ``angle(Z)`` the phase [rad] at t_ref.

    Cost O(N M) for N points and M frequencies, in blocks of ~2e6 elements, so
    memory stays small: fine for a few frequencies of a full light curve or for
    whole spectra of short series; use :func:`amplitude_spectrum` for big grids.

    Parameters
    ----------
    time : array_like
        Sample times [d].
    values : array_like
        Values (e.g. [mmag]); the (weighted) mean is subtracted.
    freq : float or array_like
        Frequencies [c/d], any shape and order.
    weights : array_like, optional
        Non-negative weights (zero-weight points are ignored).
    t_ref : float
        Time origin of the phases [d].

    Returns
    -------
    complex or numpy.ndarray
        complex128 of the shape of ``freq``, units of ``values``.
    """
    func = "dft"
    t, y, w = _prepare(time, values, weights, func)
    nu = np.asarray(freq, dtype=np.float64)
    if not np.isfinite(nu).all():
        raise ValueError(f"{func}: freq contains NaN or infinite values")
    t_ref = float(t_ref)
    if not np.isfinite(t_ref):
        raise ValueError(f"{func}: t_ref must be finite, got {t_ref}")
    dt = t - t_ref
    wy = (2.0 / w.sum()) * w * y
    flat = nu.ravel()
    out = np.empty(flat.size, dtype=np.complex128)
    block = max(1, _DFT_BLOCK // dt.size)
    for start in range(0, flat.size, block):
        # reduce nu * dt to [-0.5, 0.5] cycles before multiplying by 2 pi
        phase = 2.0 * np.pi * _reduce(np.outer(flat[start : start + block], dt))
        out[start : start + block] = np.cos(phase) @ wy - 1j * (np.sin(phase) @ wy)
    out = out.reshape(nu.shape)
    return out[()] if out.ndim == 0 else out


def dft_columns(time, values, freq, weights) -> np.ndarray:
    """:func:`dft` of several series on one set of time stamps at once (phase origin 0).

    Column ``j`` of the result is ``dft(time[w_j > 0], values[w_j > 0, j], freq,
    weights=weights[w_j > 0, j])``: each column has its own weights and its own
    weighted mean subtracted, and a zero weight marks a point the series does
    not have.  The cosines and sines of ``2 pi nu t`` are evaluated once for
    all columns (one matrix product instead of a DFT per series), so the
    numbers equal :func:`dft`'s to rounding (the sums are taken in another
    order).  On a uniform grid (64 frequencies or more) the complex
    exponentials are products of two factors, each evaluated as :func:`dft`
    does, so that only ~2 sqrt(n) of the n rows need cosines.

    Parameters
    ----------
    time : array_like
        Sample times [d], shape (N,).
    values, weights : array_like
        Shape (N, K): K series and their non-negative weights (0: no point).
    freq : array_like
        Frequencies [c/d], 1-d.

    Returns
    -------
    numpy.ndarray
        complex128, shape (len(freq), K).
    """
    func = "dft_columns"
    t = _as_1d("time", time, func)
    y = np.asarray(values, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    if y.ndim != 2 or y.shape != w.shape or y.shape[0] != t.size:
        raise ValueError(f"{func}: values and weights must both have shape ({t.size}, K), got {y.shape} and {w.shape}")
    if not (np.isfinite(w).all() and (w >= 0).all()):
        raise ValueError(f"{func}: weights must be finite and non-negative")
    nu = np.atleast_1d(np.asarray(freq, dtype=np.float64))
    coeff = np.zeros(y.shape)
    for j in range(y.shape[1]):
        keep = w[:, j] > 0
        if keep.sum() < 2:
            raise ValueError(f"{func}: column {j} has fewer than 2 points with positive weight")
        yj, wj = y[keep, j], w[keep, j]
        if not np.isfinite(yj).all():
            raise ValueError(f"{func}: column {j} has NaN or infinite values where its weight is positive")
        yj = yj - np.sum(wj * yj) / np.sum(wj)
        coeff[keep, j] = (2.0 / wj.sum()) * wj * yj
    out = np.empty((nu.size, y.shape[1]), dtype=np.complex128)
    step = (nu[-1] - nu[0]) / (nu.size - 1) if nu.size > 1 else 0.0
    uniform = nu.size >= 64 and step > 0 and np.all(
        np.abs(nu - (nu[0] + step * np.arange(nu.size))) <= 1e-12 * np.max(np.abs(nu)))
    if uniform:
        # A uniform grid: exp(-2 pi i (nu_J + k step) t) = exp(-2 pi i nu_J t) exp(-2 pi i k step t), with
        # nu_J every ``sub``-th frequency: ~2 sqrt(n) rows of cosines instead of n.  Each factor is
        # evaluated as the direct sum's are (cycles reduced first), so the phases agree with the
        # direct sum's to the rounding of nu t itself (~1e-12 cycles for t ~ 1e5 d).
        sub = max(1, int(np.sqrt(nu.size)))
        offsets = np.exp(-2j * np.pi * _reduce(np.outer(step * np.arange(sub), t)))
        rows = max(sub, (_DFT_BLOCK // max(t.size, 1)) // sub * sub)
        for start in range(0, nu.size, rows):
            stop = min(start + rows, nu.size)
            bases = nu[0] + step * np.arange(start, stop, sub)
            phasor = np.exp(-2j * np.pi * _reduce(np.outer(bases, t)))
            block = (phasor[:, None, :] * offsets[None, :, :]).reshape(-1, t.size)[: stop - start]
            out[start:stop] = block.real @ coeff + 1j * (block.imag @ coeff)
        return out
    block = max(1, _DFT_BLOCK // max(t.size, 1))
    for start in range(0, nu.size, block):
        phase = 2.0 * np.pi * _reduce(np.outer(nu[start : start + block], t))
        out[start : start + block] = np.cos(phase) @ coeff - 1j * (np.sin(phase) @ coeff)
    return out


def amplitude_at(time, values, freq, weights=None):
    """Amplitude A(nu) = |dft| at arbitrary frequencies (direct sum).

    Parameters
    ----------
    time, values, weights :
        As in :func:`dft`.
    freq : float or array_like
        Frequencies [c/d].

    Returns
    -------
    float or numpy.ndarray
        Amplitudes in the units of ``values``, shape of ``freq``.
    """
    a = np.abs(dft(time, values, freq, weights=weights))
    return float(a) if np.ndim(a) == 0 else a


# --------------------------------------------------------------------------
# noise level for signal-to-noise ratios
# --------------------------------------------------------------------------


def noise_level(freq, amp, at, width=1.0, statistic="mean"):
    """Local noise level of an amplitude spectrum: mean or median amplitude near ``at``.

    For each requested frequency nu, the mean (or median) of ``amp`` over the
    grid points with nu - width/2 <= freq <= nu + width/2 (the window is cut at
    the ends of the grid, so it is one-sided there).  The S/N of a peak is its
    amplitude divided by this level.

    Compute it on the residual spectrum, after prewhitening the significant
    peaks: a peak inside the window raises the mean (the median is more
    robust, but still biased by strong peaks and their window side lobes).
    For white Gaussian noise of standard deviation sigma and N points, the
    amplitude at each frequency is Rayleigh-distributed, with mean
    sqrt(pi / N) sigma and median sqrt(4 ln 2 / N) sigma, so the two statistics
    differ by a factor 1.064 and S/N thresholds must say which one they assume.

    Parameters
    ----------
    freq : array_like
        Strictly increasing frequencies [c/d], e.g. from :func:`amplitude_spectrum`.
    amp : array_like
        Amplitudes at ``freq``.
    at : float or array_like
        Frequencies [c/d] at which to evaluate the noise.
    width : float
        Full width of the window [c/d]; default 1 c/d, suitable for Kepler light
        curves.  For time-delay spectra (0-0.05 c/d) use a smaller width, e.g.
        a few hundredths of the range.
    statistic : {"mean", "median"}
        Local statistic.

    Returns
    -------
    float or numpy.ndarray
        Noise level in the units of ``amp``, shape of ``at``.

    Raises
    ------
    ValueError
        Mismatched lengths, non-increasing ``freq``, NaN, width <= 0, an unknown
        statistic, or a window that contains no grid point.
    """
    func = "noise_level"
    f, a = _checked_spectrum(freq, amp, func)
    if statistic not in ("mean", "median"):
        raise ValueError(f"{func}: statistic must be 'mean' or 'median', got {statistic!r}")
    if statistic == "mean":
        return LocalMean(f, a, checked=True)(at, width)
    nu, width = _checked_window(at, width, func)
    lo, hi = _window_bounds(f, nu.ravel(), width, func)
    level = np.array([np.median(a[i:j]) for i, j in zip(lo, hi)])
    level = level.reshape(nu.shape)
    return float(level) if level.ndim == 0 else level


def _checked_spectrum(freq, amp, func):
    f = _as_1d("freq", freq, func)
    a = _as_1d("amp", amp, func)
    if f.size != a.size:
        raise ValueError(f"{func}: freq and amp have different lengths ({f.size} and {a.size})")
    if f.size == 0:
        raise ValueError(f"{func}: freq is empty")
    if f.size > 1 and not (np.diff(f) > 0).all():
        raise ValueError(f"{func}: freq must be strictly increasing")
    return f, a


def _window_bounds(f, flat, width, func):
    """Index range [lo, hi) of the grid ``f`` within ``flat +- width / 2``; an error if a window is empty."""
    lo = np.searchsorted(f, flat - 0.5 * width, side="left")
    hi = np.searchsorted(f, flat + 0.5 * width, side="right")
    empty = hi <= lo
    if empty.any():
        raise ValueError(
            f"{func}: no grid point within width/2 = {0.5 * width} c/d of "
            f"{flat[empty][0]} c/d (grid {f[0]}..{f[-1]} c/d)"
        )
    return lo, hi


def _checked_window(at, width, func):
    nu = np.asarray(at, dtype=np.float64)
    if not np.isfinite(nu).all():
        raise ValueError(f"{func}: at contains NaN or infinite values")
    width = float(width)
    if not (np.isfinite(width) and width > 0):
        raise ValueError(f"{func}: width must be positive, got {width}")
    return nu, width


class LocalMean:
    """:func:`noise_level` (``statistic="mean"``) of one spectrum at many frequencies, set up once.

    The checks of the spectrum and its cumulative sum are done when it is
    made; each call then costs two binary searches (the prewhitening asks the
    S/N of several peaks of every residual spectrum).  The numbers are
    :func:`noise_level`'s, which uses it.

    Parameters
    ----------
    freq, amp : array_like
        As in :func:`noise_level`.
    """

    def __init__(self, freq, amp, checked=False):
        f, a = (freq, amp) if checked else _checked_spectrum(freq, amp, "LocalMean")
        self.freq = f
        self.csum = np.concatenate(([0.0], np.cumsum(a)))

    def __call__(self, at, width=1.0):
        """Mean amplitude within ``at +- width / 2`` [c/d] (float, or an array of the shape of ``at``)."""
        func = "noise_level"
        nu, width = _checked_window(at, width, func)
        lo, hi = _window_bounds(self.freq, nu.ravel(), width, func)
        level = ((self.csum[hi] - self.csum[lo]) / (hi - lo)).reshape(nu.shape)
        return float(level) if level.ndim == 0 else level
