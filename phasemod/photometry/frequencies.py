"""Frequency extraction: iterative prewhitening, Nyquist aliases, joint refinement.

Paper Sect 2.2.1: pick the strongest peaks in 5-44 c/d from the amplitude
spectrum of the (high-passed) light curve; among each peak's Nyquist
reflections keep the highest (barycentric time stamps make the true peak the
tallest, Murphy, Shibahashi & Kurtz 2013); then refine all frequencies,
amplitudes and phases together by non-linear least squares on the full light
curve.

Extraction loop (Period04-style):

1. amplitude spectrum of the residuals over the search band;
2. the highest peak not within ``resolution_factor / T`` of an earlier pick
   (residual power next to a prewhitened peak is not a new mode), refined to
   the local maximum of the DFT;
3. compare it with its Nyquist reflections ``|k nu_s +- nu|``; move to the
   highest and flag it ``alias_ambiguous`` when the runner-up reaches
   ``alias_ratio`` of it;
4. stop when its S/N (against the local mean amplitude of the residual
   spectrum) drops below ``min_snr``, or after ``max_modes`` picks;
5. fit all picks to the data at once and subtract, so the next spectrum is
   free of their spectral windows.

Uncertainties follow Montgomery & O'Donoghue (1999):
``sigma_nu = sqrt(6) sigma / (pi sqrt(N) A T)``, ``sigma_A = sqrt(2/N) sigma``,
``sigma_phi = sigma_A / A``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import linalg

from phasemod.config import defaults
from phasemod.constants import DAY, KEPLER_LC_CADENCE
from phasemod.photometry.cadence import fastest_cadence
from phasemod.orbit import mass_function
from phasemod.photometry import spectrum

# The survey's default settings (phasemod/config_schema.yaml, the one place they are written).
FREQUENCIES = defaults("frequencies")
TIMEDELAYS = defaults("timedelays")

TWO_PI = 2.0 * np.pi


def nyquist_reflections(freq, sampling_frequency, fmax):
    """All ``|k nu_s +- nu|`` in (0, fmax], including ``freq`` itself [c/d]."""
    ks = np.arange(0, int(np.ceil(fmax / sampling_frequency)) + 2)
    cands = np.concatenate([ks * sampling_frequency + freq, ks * sampling_frequency - freq])
    cands = np.abs(cands)
    cands = cands[(cands > 0) & (cands <= fmax)]
    return np.unique(np.round(cands, 9))


#: Rows of a design matrix (or Jacobian) built at once.  Every fit below is
#: accumulated over blocks of this many points, so its memory is bounded by
#: ``BLOCK_ROWS x columns x 8`` bytes (65,536 x 61 x 8 = 32 MB for 30 picks)
#: whatever the length of the light curve; a light curve of at most this many
#: points (a 4-year Kepler long-cadence star has ~65,000) is one block, and its
#: numbers are those of a single full matrix, bit for bit.
BLOCK_ROWS = 131_072


def _blocks(n: int):
    """Slices of at most :data:`BLOCK_ROWS` rows covering ``range(n)``."""
    return [slice(start, min(start + BLOCK_ROWS, n)) for start in range(0, max(n, 1), BLOCK_ROWS)]


def sinusoids(time, freqs, amps, phases, t_ref, cache=None):
    """Sum of ``A cos(2 pi nu (t - t_ref) + phi)`` [mmag], in blocks of :data:`BLOCK_ROWS` times.

    Parameters
    ----------
    time : array_like
        Times [d] (1-d, or a scalar).
    freqs, amps, phases : array_like
        Frequencies [c/d], amplitudes [mmag] and phases [rad].
    t_ref : float
        Time origin of the phases [d].
    cache : dict, optional
        Keeps each (frequency, phase)'s cosine column for later calls on the
        same ``time`` and ``t_ref`` (light curves of one block only); the sum
        is then the same, bit for bit.

    Returns
    -------
    numpy.ndarray or float
        The sum at each time [mmag].
    """
    time, freqs = np.asarray(time), np.asarray(freqs)
    amps, phases = np.asarray(amps), np.asarray(phases)
    if time.ndim != 1:
        arg = TWO_PI * np.multiply.outer(time - t_ref, freqs) + phases
        return np.cos(arg) @ amps
    out = np.empty(time.size, dtype=np.result_type(time, freqs, amps, phases, float))
    if cache is not None and time.size <= BLOCK_ROWS and freqs.ndim == 1 and np.ndim(phases) == 1:
        keys = list(zip(freqs.tolist(), phases.tolist()))
        todo = [k for k in dict.fromkeys(keys) if k not in cache]
        if todo:
            f_new, p_new = (np.array(x, dtype=float) for x in zip(*todo))
            # one row per pick: (t - t_ref) nu = nu (t - t_ref), the same numbers as the columns below
            cos = np.cos(TWO_PI * np.multiply.outer(f_new, time - t_ref) + p_new[:, None])
            cache.update({k: cos[j] for j, k in enumerate(todo)})
        design = np.empty((time.size, len(keys)))
        for j, k in enumerate(keys):
            design[:, j] = cache[k]
        out[:] = design @ amps
        return out
    for sl in _blocks(time.size):
        arg = TWO_PI * np.multiply.outer(time[sl] - t_ref, freqs) + phases
        out[sl] = np.cos(arg) @ amps
    return out


def _design(time, freqs, t_ref, cache=None):
    """Columns cos(2 pi nu (t - t_ref)), sin(...) for each frequency, then a constant.

    ``cache`` (a dict) keeps each frequency's two columns, so that the
    prewhitening loop, which refits a growing list of fixed frequencies,
    evaluates every cosine only once.
    """
    freqs = np.asarray(freqs, dtype=float)
    m = freqs.size
    # column-major: the columns are written (and read) whole, contiguously
    design = np.empty((time.size, 2 * m + 1), order="F")
    todo = [k for k, f in enumerate(freqs) if cache is None or f not in cache]
    if todo:
        dt = time - t_ref
        for k in todo:  # each column written in place, contiguously (nu dt = dt nu: the same numbers)
            arg = TWO_PI * (freqs[k] * dt)
            np.cos(arg, out=design[:, k])
            np.sin(arg, out=design[:, m + k])
            if cache is not None:
                cache[freqs[k]] = (design[:, k].copy(), design[:, m + k].copy())
    for k in set(range(m)) - set(todo):
        design[:, k], design[:, m + k] = cache[freqs[k]]
    design[:, -1] = 1.0
    return design


def linear_fit(time, values, freqs, t_ref, return_residuals=False, cache=None):
    """Amplitudes, phases and offset at fixed frequencies (linear least squares).

    Solved through the normal equations with a Cholesky factorisation: the
    columns (cosines and sines of resolved frequencies) are close to
    orthogonal, and this is several times faster than an SVD for 65,000 points.
    The normal equations are summed over blocks of :data:`BLOCK_ROWS` points,
    so the design matrix is never held whole: memory is ~32 MB for 30
    frequencies at any length (it was 8 (2m + 1) bytes a point, ~1 GB for 2
    million points and 30 frequencies).

    Parameters
    ----------
    time, values : array_like
        Times [d] and values (e.g. flux [mmag]).
    freqs : array_like
        Fixed frequencies [c/d].
    t_ref : float
        Time origin of the phases [d].
    return_residuals : bool, optional
        Also return ``values`` minus the fitted model.
    cache : dict, optional
        Keeps each frequency's columns between calls (light curves of one
        block only: a longer one recomputes them, block by block).

    Returns
    -------
    amps, phases, offset[, residuals]
        Amplitudes [input units] and phases [rad] of
        ``A cos(2 pi nu (t - t_ref) + phi)``, the constant, and optionally
        ``values`` minus the fitted model.
    """
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    freqs = np.asarray(freqs, dtype=float)
    m = freqs.size
    blocks = _blocks(time.size)
    single = len(blocks) == 1
    normal = np.zeros((2 * m + 1, 2 * m + 1))
    rhs = np.zeros(2 * m + 1)
    for sl in blocks:
        design = _design(time[sl], freqs, t_ref, cache if single else None)
        normal += design.T @ design
        rhs += design.T @ values[sl]
    try:
        coef = linalg.cho_solve(linalg.cho_factor(normal), rhs)
    except linalg.LinAlgError:  # degenerate columns (e.g. a frequency given twice): least norm
        if single:
            coef = np.linalg.lstsq(design, values, rcond=None)[0]
        else:
            coef = np.linalg.lstsq(normal, rhs, rcond=None)[0]
    a, b = coef[:m], coef[m : 2 * m]
    out = (np.hypot(a, b), np.arctan2(-b, a), coef[-1])
    if not return_residuals:
        return out
    if single:
        return out + (values - design @ coef,)
    resid = np.empty(time.size)
    for sl in blocks:
        resid[sl] = values[sl] - _design(time[sl], freqs, t_ref) @ coef
    return out + (resid,)


def nonlinear_fit(time, values, freqs, amps, phases, t_ref, max_iter=20, tol=1e-10):
    """Refine frequencies, amplitudes and phases of all modes together.

    Gauss-Newton on ``sum A_j cos(2 pi nu_j (t - t_ref) + phi_j) + c`` with the
    normal equations (3m + 1 unknowns, so the 65,000-point Jacobian is never
    factorised), halving a step that does not lower chi^2.  The starting values
    from the prewhitening are close, so it converges in a few iterations.
    The normal equations and chi^2 are summed over blocks of
    :data:`BLOCK_ROWS` points: the Jacobian is never held whole, and memory
    is bounded whatever the length (one block gives the numbers of the full
    matrix, bit for bit).

    Parameters
    ----------
    time, values : array_like
        Times [d] and values (e.g. flux [mmag]).
    freqs, amps, phases : array_like
        Starting frequencies [c/d], amplitudes [input units] and phases [rad].
    t_ref : float
        Time origin of the phases [d].
    max_iter : int, optional
        Most Gauss-Newton steps.
    tol : float, optional
        Relative change of chi^2 at which it stops.

    Returns
    -------
    freqs, amps, phases, offset, residuals
    """
    time = np.asarray(time, dtype=float)
    values = np.asarray(values, dtype=float)
    m = len(freqs)
    w_dt = TWO_PI * (time - t_ref)
    blocks = _blocks(time.size)

    def model_parts(p, sl):
        arg = np.multiply.outer(w_dt[sl], p[:m]) + p[2 * m : 3 * m]
        c, s = np.cos(arg), np.sin(arg)
        return c, s, values[sl] - (c @ p[m : 2 * m] + p[-1])

    residuals = {}  # the residuals of the last point evaluated (one block): those of the result

    def normal_equations(p, parts):
        """J^T J and J^T r summed over the blocks, from each block's (slice, cos, sin, residuals)."""
        a = p[m : 2 * m]
        jtj, jtr = np.zeros((3 * m + 1, 3 * m + 1)), np.zeros(3 * m + 1)
        for sl, c, s, r in parts:
            jac = np.empty((c.shape[0], 3 * m + 1))
            np.multiply(-s * a, w_dt[sl, None], out=jac[:, :m])
            jac[:, m : 2 * m] = c
            np.multiply(-s, a, out=jac[:, 2 * m : 3 * m])
            jac[:, -1] = 1.0
            jtj += jac.T @ jac
            jtr += jac.T @ r
        return jtj, jtr

    def evaluate(p):
        """chi^2 at ``p``, and a function giving the normal equations there.

        One block: its model is kept and the normal equations are formed only
        if asked for (not for a rejected trial, nor for the last, converged,
        point).  Several blocks: chi^2 and the normal equations in one pass,
        so that no more than one block's Jacobian is held.
        """
        if len(blocks) == 1:
            c, s, r = model_parts(p, blocks[0])
            residuals["p"], residuals["r"] = p, r
            chi2 = 0.0
            chi2 += r @ r
            return chi2, lambda: normal_equations(p, [(blocks[0], c, s, r)])
        chi2, jtj, jtr = 0.0, 0.0, 0.0
        for sl in blocks:
            c, s, r = model_parts(p, sl)
            chi2 += r @ r
            block_jtj, block_jtr = normal_equations(p, [(sl, c, s, r)])
            jtj, jtr = jtj + block_jtj, jtr + block_jtr
        return chi2, lambda: (jtj, jtr)

    p = np.concatenate([freqs, amps, phases, [0.0]]).astype(float)
    chi2, normal = evaluate(p)
    jtj, jtr = normal()
    for _ in range(max_iter):
        step = linalg.solve(jtj, jtr, assume_a="pos")
        for _ in range(30):
            trial = p + step
            chi2_t, normal_t = evaluate(trial)
            if chi2_t <= chi2:
                break
            step = 0.5 * step
        else:
            break
        converged = abs(chi2 - chi2_t) <= tol * chi2
        p, chi2 = trial, chi2_t
        if converged:
            break
        jtj, jtr = normal_t()
    if residuals.get("p") is p:  # evaluated last (no rejected trial after it): its residuals
        r = residuals["r"]
    else:
        r = np.empty(time.size)
        for sl in blocks:
            r[sl] = model_parts(p, sl)[2]
    f, a, ph, off = p[:m], p[m : 2 * m], p[2 * m : 3 * m], p[-1]
    # keep amplitudes positive: A cos(x + phi) = -A cos(x + phi + pi)
    ph = np.where(a < 0, ph + np.pi, ph)
    return f, np.abs(a), np.mod(ph + np.pi, TWO_PI) - np.pi, off, r


def _grid_peak(grid, amp, k):
    """Parabolic interpolation of a grid maximum: (frequency, amplitude)."""
    if 0 < k < grid.size - 1:
        a, b, c = amp[k - 1], amp[k], amp[k + 1]
        denom = a - 2 * b + c
        if denom < 0:
            shift = 0.5 * (a - c) / denom
            return grid[k] + shift * (grid[1] - grid[0]), b - 0.25 * (a - c) * shift
    return grid[k], amp[k]


def _local_max(grid, amp, freq, half_width):
    """Highest grid point within ``freq +- half_width``, interpolated: (frequency, amplitude)."""
    lo, hi = np.searchsorted(grid, [freq - half_width, freq + half_width])
    if hi <= lo:
        return freq, 0.0
    return _grid_peak(grid, amp, lo + int(np.argmax(amp[lo:hi])))


def extract_frequencies(
    time,
    flux,
    fmin=FREQUENCIES["fmin"],
    fmax=FREQUENCIES["fmax"],
    max_modes=FREQUENCIES["max_modes"],
    min_snr=FREQUENCIES["min_snr"],
    noise_width=FREQUENCIES["noise_width"],
    oversample=5,
    cadence=None,
    alias_ratio=0.9,
    resolution_factor=1.5,
    segment_length=TIMEDELAYS["segment_length"],
    max_picks=30,
    picks_per_pass=8,
    sidelobe_period=TIMEDELAYS["min_orbital_period"],
):
    """Extract pulsation modes from a high-passed light curve.

    Parameters
    ----------
    time, flux : array_like
        Times [d] and flux [mmag].
    fmin, fmax : float, optional
        Search band [c/d] (paper: 5-44).
    max_modes : int, optional
        At most this many modes are *used* for time delays (the strongest
        resolvable ones).  Extraction goes on below them, to the S/N limit or
        ``max_picks``, so that weaker modes can be subtracted from the light
        curve before the segment fits instead of inflating their residuals.
    min_snr : float, optional
        Minimum amplitude signal-to-noise ratio of a pick, the noise being the
        mean amplitude of the residual spectrum within ``noise_width`` of it.
    noise_width : float, optional
        Width [c/d] of the noise window.
    oversample : int, optional
        Oversampling of the search spectrum (1/T steps); grid peaks are
        interpolated, and the final non-linear fit refines them fully.
    cadence : float, optional
        Sampling interval [d]; sets the Nyquist frequency for the alias check.
        By default the fastest cadence of the data
        (:func:`phasemod.photometry.cadence.fastest_cadence`: Kepler long cadence,
        or TESS's 20 s to 30 min); where its Nyquist frequency lies above
        ``fmax`` (TESS 2-min and 20-s data) no reflection of the band can be a
        mode and the spectrum is searched up to ``fmax`` only.
    alias_ratio : float, optional
        Runner-up / highest amplitude ratio above which an alias choice is
        flagged as ambiguous.
    resolution_factor : float, optional
        Picks closer than this many 1/T to an earlier one are not new modes.
    segment_length : float, optional
        Segment length [d] of the later time-delay stage; pairs closer than
        1 / segment_length are unresolved in a segment (they beat).
    max_picks : int, optional
        Cap on the number of prewhitened peaks.
    picks_per_pass : int, optional
        Peaks taken from one spectrum (each at least half as high as the
        highest and 3/T from the others) before recomputing it.
    sidelobe_period : float, optional
        Shortest orbital period [d] whose phase-modulation sidelobes are
        recognised among the picks (out to ``1 / sidelobe_period`` from a mode,
        :func:`used_sidelobes`): such a pick is never used as a mode.

    Returns
    -------
    pandas.DataFrame
        One row per pick, strongest first: ``frequency`` [c/d],
        ``frequency_err``, ``amplitude`` [mmag], ``amplitude_err``, ``phase``
        [rad] (of ``A cos(2 pi nu (t - t_ref) + phi)``), ``phase_err``,
        ``snr``, ``alias_ambiguous``, ``alias_ratio``, ``use`` (True for the
        ``max_modes`` strongest picks that have no stronger pick, nor a Nyquist
        reflection of one, within 1 / segment_length, and are not a stronger
        used pick's orbital sidelobe), ``close_pair`` (index of the nearest unresolved
        partner or -1).  ``attrs``: ``t_ref``, ``noise`` (residual rms, mmag),
        ``n_points``, ``time_span``.
    """
    time = np.asarray(time, dtype=float)
    flux = np.asarray(flux, dtype=float)
    t_ref = 0.5 * (time[0] + time[-1])
    span = time[-1] - time[0]
    resolution = 1.0 / span
    inferred = cadence is None
    cadence = fastest_cadence(time) if inferred else cadence
    nu_s = 1.0 / cadence
    # The spectrum must reach every Nyquist reflection of the search band (none lies in it
    # when the Nyquist frequency is above the band: TESS 2-min data).
    f_hi = fmax + 1.0 if inferred and 0.5 * nu_s > fmax + 1.0 else max(fmax, nu_s - fmin) + 1.0
    resid = flux - flux.mean()
    freqs, flags, ratios = [], [], []
    amps = phases = np.array([])
    trig = {}  # cos/sin columns of the picks, computed once
    known = {}  # the Nyquist reflections of each frequency asked for, computed once

    def reflections(f):
        if f not in known:
            known[f] = nyquist_reflections(f, nu_s, f_hi)
        return known[f]

    done = False
    while not done and len(freqs) < max_picks:
        grid, amp = spectrum.amplitude_spectrum(time, resid, fmin=0.0, fmax=f_hi, oversample=oversample)
        local_mean = spectrum.LocalMean(grid, amp)
        band = (grid >= fmin) & (grid <= fmax)
        # Neither an earlier pick nor any of its Nyquist reflections is a new mode.
        for f in freqs:
            for c in reflections(f):
                lo, hi = np.searchsorted(grid, [c - resolution_factor * resolution, c + resolution_factor * resolution])
                band[lo:hi] = False
        if not band.any():
            break
        # the loop below stops at the first peak under half the highest: only those above are sorted
        order = np.flatnonzero(band)
        top = amp[order].max()
        order = order[amp[order] >= 0.5 * top]
        order = order[np.argsort(-amp[order])]
        taken = 0
        for k in order:
            if amp[k] < 0.5 * top or taken == picks_per_pass or len(freqs) == max_picks:
                break
            if taken and any(abs(grid[k] - f) < 3 * resolution for f in freqs[-taken:]):
                continue
            f0, a0 = _grid_peak(grid, amp, k)
            # Nyquist ambiguity: the true frequency has the tallest peak.
            cands = [_local_max(grid, amp, c, 2 * resolution) for c in reflections(f0)]
            cands = sorted(cands, key=lambda fa: -fa[1])
            f_best, a_best = cands[0]
            ratio = cands[1][1] / a_best if len(cands) > 1 else 0.0
            if not fmin <= f_best <= fmax:
                f_best, a_best = f0, a0
            if any(
                np.any(np.abs(reflections(f) - f_best) < resolution_factor * resolution) for f in freqs
            ):
                continue  # leftover power of an earlier pick or of its alias
            if a_best / local_mean(f_best, width=noise_width) < min_snr:
                done = taken == 0
                break
            freqs.append(f_best)
            flags.append(ratio >= alias_ratio)
            ratios.append(ratio)
            taken += 1
        if taken == 0:
            break
        amps, phases, offset, resid = linear_fit(
            time, flux, np.array(freqs), t_ref, return_residuals=True, cache=trig
        )
    columns = [
        "frequency", "frequency_err", "amplitude", "amplitude_err", "phase", "phase_err",
        "snr", "alias_ambiguous", "alias_ratio", "use", "close_pair",
    ]
    if not freqs:
        out = pd.DataFrame(columns=columns)
        out.attrs.update(t_ref=t_ref, noise=float(np.std(resid)), n_points=int(time.size), time_span=span)
        return out
    freqs = np.array(freqs)
    # Strongest resolvable picks are the modes; refine those non-linearly with
    # the weaker picks held at their linear fit.
    by_amp = np.argsort(-amps)

    def modes_to_use(exclude):
        use = np.zeros(freqs.size, bool)
        for rank, i in enumerate(by_amp):
            # A segment must tell this pick from every stronger one *and from their
            # Nyquist reflections*: within a segment a pick near the alias of a
            # stronger one (e.g. the alias of its orbital sidelobe) is degenerate with it.
            resolvable = all(
                np.min(np.abs(reflections(freqs[j]) - freqs[i])) >= 1.0 / segment_length
                for j in by_amp[:rank]
            )
            use[i] = resolvable and not exclude[i] and use.sum() < max_modes
        return use

    # An orbit shorter than the segments has its sidelobes more than 1 / segment_length
    # from their mode, resolved in long data (a year of TESS CVZ sectors, 10-d orbit):
    # they would pass for modes, and then be measured or subtracted, taking the orbit's
    # phase modulation with them (issue 17).  They are not modes; the places they free
    # under ``max_modes`` go to the next picks, which are tested in turn.
    orbit_sidelobe = np.zeros(freqs.size, bool)
    while True:
        use = modes_to_use(orbit_sidelobe)
        found = used_sidelobes(freqs, amps, use, sidelobe_period, 1.5 / span, cadence)
        if not (found & ~orbit_sidelobe).any():
            break
        orbit_sidelobe |= found
    others = ~use
    base = flux - flux.mean() - (sinusoids(time, freqs[others], amps[others], phases[others], t_ref) if others.any() else 0.0)
    f_u, a_u, ph_u, _, _ = nonlinear_fit(time, base, freqs[use], amps[use], phases[use], t_ref)
    freqs[use] = f_u
    # the picks the non-linear fit did not move keep their columns of the prewhitening
    a, ph, offset, resid = linear_fit(time, flux, freqs, t_ref, return_residuals=True, cache=trig)
    n = time.size
    sigma = np.std(resid, ddof=3 * len(freqs) + 1)
    grid, amp = spectrum.amplitude_spectrum(
        time, resid, fmin=max(fmin - noise_width, 0.0), fmax=fmax + noise_width, oversample=oversample
    )
    noise = spectrum.noise_level(grid, amp, freqs, width=noise_width)
    a_err = np.sqrt(2.0 / n) * sigma
    out = pd.DataFrame(
        {
            "frequency": freqs,
            "frequency_err": np.sqrt(6.0) * sigma / (np.pi * np.sqrt(n) * a * span),
            "amplitude": a,
            "amplitude_err": a_err,
            "phase": ph,
            "phase_err": a_err / a,
            "snr": a / noise,
            "alias_ambiguous": flags,
            "alias_ratio": ratios,
            "use": use,
        }
    )
    out = out.sort_values("amplitude", ascending=False, ignore_index=True)
    out["close_pair"] = close_pairs(out["frequency"].to_numpy(), 1.0 / segment_length)
    out.attrs.update(t_ref=t_ref, noise=float(sigma), n_points=int(n), time_span=span)
    return out


def close_pairs(freqs, min_separation):
    """Index of the nearest other frequency closer than ``min_separation``, else -1."""
    freqs = np.asarray(freqs, dtype=float)
    out = np.full(freqs.size, -1)
    for i, f in enumerate(freqs):
        d = np.abs(freqs - f)
        d[i] = np.inf
        j = int(np.argmin(d)) if freqs.size > 1 else -1
        if j >= 0 and d[j] < min_separation:
            out[i] = j
    return out


def combination_picks(freqs, amplitudes, tolerance: float, cadence: float = KEPLER_LC_CADENCE) -> np.ndarray:
    """Which picks are combination frequencies of two stronger picks.

    A pick is flagged when it, or one of its Nyquist reflections, lies within
    ``tolerance`` [c/d] of ``nu_a + nu_b``, ``|nu_a - nu_b|`` or ``2 nu_a``
    for picks ``a``, ``b`` of larger amplitude (a combination is weaker than
    its parents).  Super-Nyquist combinations of long-cadence data are seen
    at their reflections.

    Parameters
    ----------
    freqs, amplitudes : array_like
        Frequencies [c/d] and amplitudes of the picks.
    tolerance : float
        Frequency match [c/d], e.g. 1.5 / time span.
    cadence : float, optional
        Sampling interval [d] (its inverse is the sampling frequency).

    Returns
    -------
    numpy.ndarray of bool
        One flag per pick.
    """
    f = np.asarray(freqs, dtype=float)
    amp = np.asarray(amplitudes, dtype=float)
    nu_s = 1.0 / cadence
    out = np.zeros(f.size, bool)
    for i in range(f.size):
        parents = np.flatnonzero(amp > amp[i])
        if parents.size == 0:
            continue
        pa, pb = np.meshgrid(f[parents], f[parents])
        combos = np.concatenate([(pa + pb).ravel(), np.abs(pa - pb).ravel()])
        combos = combos[combos > 0]
        images = nyquist_reflections(f[i], nu_s, 2.0 * nu_s + combos.max(initial=0.0))
        out[i] = bool(np.any(np.abs(images[:, None] - combos[None, :]) < tolerance))
    return out


def phase_modulation_sidelobes(
    modes: pd.DataFrame,
    segment_length: float,
    tolerance: float,
    max_mass_function: float = 100.0,
    cadence: float = KEPLER_LC_CADENCE,
    max_harmonic: int = 5,
) -> np.ndarray:
    """Which picks look like the orbit's phase-modulation sidelobes of a used mode.

    A binary orbit splits every mode into a multiplet ``nu +- k nu_orb``, with
    the same spacing for all modes and first sidelobes of relative amplitude
    ``J1(alpha)/J0(alpha) ~ alpha/2``, ``alpha = 2 pi nu (a1 sin i / c)``.  An
    unused pick that lies, itself or through one of its Nyquist reflections
    (a sidelobe is often picked at its alias), within 1 / segment_length of a
    used mode, at offset ``d``, is taken for a sidelobe if

    * the same mode also has a pick (or a pick's reflection) at ``-d`` (a
      symmetric triplet), or another used mode has one at ``+-d`` (a shared
      spacing), within ``tolerance`` [c/d]; and
    * the orbit it implies (P = 1/|d|, a1 sin i / c from the amplitude ratio)
      has a mass function below ``max_mass_function`` [Msun]: a partner of
      half the mode's amplitude a tenth of a c/d away would need thousands of
      solar masses, and is a mode (e.g. l = 2 next to a radial mode).  The
      cap is generous (100 Msun) because no rule may delete a star's own
      orbit: a 40-d orbit with a1 sin i / c = 200 s already has f(M) = 5.4 Msun.

    A plausible pick that fails the first test but lies at ``k`` times (2 to
    ``max_harmonic``) the spacing of a sidelobe found that way is taken for a
    higher-order sidelobe (an eccentric orbit has power at every harmonic of
    the orbital frequency).

    A pick that is, itself or through a Nyquist reflection, a combination
    frequency of two stronger picks (``nu_a + nu_b``, ``nu_a - nu_b``,
    ``2 nu_a``, within ``tolerance``) is never a sidelobe: when
    ``nu_a + nu_b + nu_c`` of three parents lies near the sampling frequency,
    the reflections of their sums sit at the same offset from all three
    (a "shared spacing", in phase in all three modes' delays), which segments
    short enough not to resolve them turn into a common beat that passes as
    an orbit (:func:`combination_picks`).

    Such picks must stay in the light curve for the time-delay fits (they *are*
    the orbit's signal); other unresolved partners are better subtracted.

    Returns
    -------
    numpy.ndarray of bool
        One flag per row of ``modes``.
    """
    f = modes["frequency"].to_numpy()
    amp = modes["amplitude"].to_numpy() if "amplitude" in modes else np.ones(f.size)
    use = modes["use"].to_numpy().astype(bool)
    used = np.flatnonzero(use)
    nu_s = 1.0 / cadence
    f_hi = 2.0 * nu_s
    reflections = [nyquist_reflections(x, nu_s, f_hi) for x in f]
    window = 1.0 / segment_length
    # every pick's (reflected) offset from each used mode, within a segment's resolution
    near = {}
    for j in used:
        offs = np.concatenate([r - f[j] for k, r in enumerate(reflections) if k != j])
        near[j] = offs[(np.abs(offs) > 0) & (np.abs(offs) < window)]
    out = np.zeros(f.size, bool)
    spacings = set()  # |d| of the sidelobes found: the orbital frequency
    candidates = []
    combination = combination_picks(f, amp, tolerance, cadence)
    for i in np.flatnonzero(~use & ~combination):
        for j in used:
            for d in reflections[i][np.abs(reflections[i] - f[j]) < window] - f[j]:
                if d == 0:
                    continue
                asini = (amp[i] / amp[j]) * DAY / (np.pi * f[j])  # [s], from alpha ~ 2 x amplitude ratio
                if mass_function(1.0 / abs(d), asini) > max_mass_function:
                    continue
                mirrored = np.any(np.abs(near[j] + d) < tolerance)
                shared = any(np.any(np.abs(np.abs(near[k]) - abs(d)) < tolerance) for k in used if k != j)
                if mirrored or shared:
                    out[i] = True
                    spacings.add(abs(float(d)))
                else:
                    candidates.append((i, abs(float(d))))
    # An eccentric orbit puts sidelobes at every harmonic k nu_orb: a lone pick at an integer
    # multiple (2..max_harmonic) of a sidelobe spacing found above is one of them.
    for i, d in candidates:
        for base in spacings:
            k = round(d / base)
            if 2 <= k <= max_harmonic and abs(d - k * base) < tolerance:
                out[i] = True
    return out


def used_sidelobes(freqs, amplitudes, use, min_period: float, tolerance: float,
                   cadence: float = KEPLER_LC_CADENCE, max_mass_function: float = 100.0,
                   max_asini_ratio: float = 2.0) -> np.ndarray:
    """Which used picks are the orbit's phase-modulation sidelobes of a stronger used pick.

    :func:`phase_modulation_sidelobes` looks only at unused picks, those within a
    segment's resolution of a mode.  An orbit shorter than the segments puts its
    sidelobes ``+- 1/P`` further out than ``1 / segment_length`` (a 10-d orbit,
    0.1 c/d, in a year of TESS data), where the extraction takes them for resolved
    modes.  Since such a pick would otherwise be a mode, the evidence asked for is
    stricter than for an unused pick: a used pick ``i`` at offset ``d`` from a
    stronger used pick ``j`` (itself, or a Nyquist reflection, out to
    ``1 / min_period`` [c/d]) is a sidelobe when

    * another used mode ``k`` has a pick at ``+-d`` too (within ``tolerance``: one
      orbit, one spacing for all modes), and
    * both imply the same orbit: a1 sin i / c from the amplitude ratios
      (``alpha = 2 pi nu a1 sin i / c ~ 2 A_side / A_mode``) within
      ``max_asini_ratio`` of each other, and a mass function below
      ``max_mass_function`` [Msun].

    A symmetric triplet about one mode alone is not enough here (a rotationally
    split multiplet is one), nor is a combination of two stronger picks
    (:func:`combination_picks`).  Picks are tested strongest first, against the
    stronger used picks not found to be sidelobes.

    Parameters
    ----------
    freqs, amplitudes : array_like
        Frequencies [c/d] and amplitudes [mmag] of all picks.
    use : array_like of bool
        The picks used as modes so far.
    min_period : float
        Shortest orbital period looked for [d].
    tolerance : float
        Frequency match [c/d] of the shared spacing (1.5 / time span).
    cadence : float, optional
        Sampling interval [d] (Nyquist reflections of the picks).
    max_mass_function, max_asini_ratio : float, optional
        The plausibility limits above.

    Returns
    -------
    numpy.ndarray of bool
        One flag per pick (only used picks can be flagged).
    """
    f = np.asarray(freqs, dtype=float)
    amp = np.asarray(amplitudes, dtype=float)
    use = np.asarray(use, dtype=bool)
    nu_s = 1.0 / cadence
    images = [nyquist_reflections(x, nu_s, 2.0 * nu_s) for x in f]
    window = 1.0 / min_period
    combination = combination_picks(f, amp, tolerance, cadence)

    known = {}

    def lobes(j):
        """(pick, offset [c/d], implied a1 sin i / c [s]) of every weaker pick near mode j."""
        if j not in known:
            known[j] = [(m, r - f[j], amp[m] / amp[j] * DAY / (np.pi * f[j]))
                        for m in range(f.size) if m != j and amp[m] < amp[j] and not combination[m]
                        for r in images[m] if 0 < abs(r - f[j]) < window]
        return known[j]

    flagged = np.zeros(f.size, bool)
    for i in np.flatnonzero(use & ~combination)[np.argsort(-amp[use & ~combination])]:
        parents = np.flatnonzero(use & ~flagged & (amp > amp[i]))
        for j in parents:
            for m, d, asini in lobes(j):
                if m != i or mass_function(1.0 / abs(d), asini) > max_mass_function:
                    continue
                # the same spacing, and the same orbit, at another mode
                flagged[i] = any(abs(abs(dk) - abs(d)) < tolerance and max(ak, asini) < max_asini_ratio * min(ak, asini)
                                 for k in parents if k != j for mk, dk, ak in lobes(k) if mk not in (i, j))
                if flagged[i]:
                    break
            if flagged[i]:
                break
    return flagged
