"""High-pass filtering of light curves (paper Sect 2.2.1: attenuate < 5 c/d).

Kepler long-cadence data are uniform in cadence number, with gaps.  The
low-frequency part of the signal is estimated with a Blackman-windowed sinc
low-pass kernel applied on the cadence grid by *normalised convolution*
(``conv(y m, K) / conv(m, K)`` with ``m`` the mask of present cadences), and
subtracted.  The kernel's transfer function is ~1 below ``cutoff - width/2``
and below 1e-3 above ``cutoff + width/2``, so the high-pass keeps delta Scuti
modes to far better than 1 per cent and removes slow variability.

At the ends of each piece of data (quarter boundaries, long gaps) the series
is extended by point reflection about its end value, so that a slow signal
continues smoothly under the kernel.  Inside short gaps the normalised
convolution sees an incomplete kernel, and near any edge a strong pulsation
would leak into the low-pass estimate and make the filtered light curve ring.  :func:`highpass` therefore accepts a
model of the strong pulsations (``protect``): the low-pass is estimated from
the data minus that model, where it has almost no high-frequency power left,
and only subtracted from the data.  :func:`highpass_lightcurve` builds that
model itself from a first pass (the strongest peaks above the cut-off).

Because the filter works on the cadence grid, a super-Nyquist mode is treated
as the alias it appears at in the samples; modes whose alias falls below the
cut-off are in the band the paper ignores anyway (within 5 c/d of the sampling
frequency).
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from phasemod.config import defaults
from phasemod.constants import KEPLER_LC_CADENCE
from phasemod.photometry.cadence import fastest_cadence, piece_bounds, piece_cadences
from phasemod.photometry import spectrum
from phasemod.photometry.frequencies import linear_fit

# The survey's default settings (phasemod/config_schema.yaml, the one place they are written).
FILTER = defaults("filter")


def lowpass_kernel(cutoff, width, cadence=KEPLER_LC_CADENCE):
    """Blackman-windowed sinc low-pass kernel on a uniform grid.

    Parameters
    ----------
    cutoff : float
        Frequency of half transmission [c/d].
    width : float
        Full transition width [c/d]; the kernel spans ``5.5 / width`` days
        (the Blackman window's transition width).
    cadence : float, optional
        Sampling interval [d].

    Returns
    -------
    numpy.ndarray
        Odd-length kernel normalised to unit sum (unit gain at zero frequency).
    """
    if not 0 < cutoff < 0.5 / cadence:
        raise ValueError(f"cutoff {cutoff} c/d must lie between 0 and the Nyquist frequency")
    if width <= 0:
        raise ValueError("transition width must be positive")
    half = int(np.ceil(0.5 * 5.5 / width / cadence))
    lag = np.arange(-half, half + 1) * cadence
    kernel = 2 * cutoff * np.sinc(2 * cutoff * lag) * np.blackman(2 * half + 3)[1:-1]
    return kernel / kernel.sum()


def transfer_function(freq, cutoff=5.0, width=2.0, cadence=KEPLER_LC_CADENCE):
    """Amplitude transfer function of :func:`highpass` for uninterrupted data.

    Parameters
    ----------
    freq : array_like
        Frequencies [c/d] as seen in the samples (aliases folded by the caller).

    Returns
    -------
    numpy.ndarray
        ``|1 - H_lowpass(freq)|``.
    """
    kernel = lowpass_kernel(cutoff, width, cadence)
    half = kernel.size // 2
    lag = np.arange(-half, half + 1) * cadence
    response = np.cos(2 * np.pi * np.multiply.outer(np.asarray(freq, dtype=float), lag)) @ kernel
    return np.abs(1.0 - response)


def cadence_index(time, cadence=KEPLER_LC_CADENCE):
    """Integer cadence numbers of time stamps (relative to the first).

    Barycentric time stamps wander by at most a few hundred seconds around the
    spacecraft clock, far less than a cadence, so rounding recovers the grid.
    """
    time = np.asarray(time, dtype=float)
    return np.rint((time - time[0]) / cadence).astype(np.int64)


def _edge_value(index, values):
    """Value at the first point of a straight line fitted to the given points.

    Points that all share one cadence number (data sampled faster than the
    grid) give their mean: a straight line through one abscissa is undefined,
    and ``numpy.polyfit`` turned it into NaN and then "SVD did not converge"
    (issue 20: every 1-min light curve failed this way).
    """
    if index.size < 2 or np.all(index == index[0]):
        return float(np.mean(values))
    # the least-squares line in closed form (numpy.polyfit's, to rounding, without its SVD)
    x = (index - index[0]).astype(float)
    y = np.asarray(values, dtype=float)
    dx = x - x.mean()
    slope = float(dx @ (y - y.mean())) / float(dx @ dx)
    return float(y.mean() - slope * x.mean())


def grid_step(time, cadence):
    """The cadence grid [d] a piece of a light curve is filtered on.

    The piece's cadence (:func:`phasemod.photometry.cadence.piece_cadences`)
    unless the data are sampled more than twice as fast: a cadence that is not
    one of :data:`phasemod.photometry.cadence.KNOWN_CADENCES` (1-min ground or
    space photometry at exactly 60 s, irregular time stamps) is taken there
    for Kepler long cadence, and filtering 1-min data on a 29.4-min grid
    would average ~30 points into each cell.  Such a piece is filtered on its
    own median time step instead, at least its span over four times its
    points (so the grid never has more than ~4 cells per point, whatever
    the time stamps).  Kepler and TESS pieces keep their cadence exactly.

    Parameters
    ----------
    time : numpy.ndarray
        Time stamps of one piece [d], increasing.
    cadence : float
        Its cadence [d].

    Returns
    -------
    float
        The grid step [d].
    """
    steps = np.diff(time)
    if steps.size == 0:
        return cadence
    median = float(np.median(steps))
    if not 0 < median < 0.5 * cadence:
        return cadence
    return max(median, float(time[-1] - time[0]) / (4.0 * time.size))


#: Kernels up to this many taps are applied by direct convolution (Kepler long cadence: 137 taps;
#: 5x faster than overlap-add on a quarter's pieces, and exact to rounding), longer ones (TESS
#: 2-min and 20-s data: thousands of taps) by overlap-add FFTs.
DIRECT_KERNEL_TAPS = 512


def _convolve(values, kernel):
    """``values`` convolved with the odd-length ``kernel``, centred ("same" length)."""
    if kernel.size <= DIRECT_KERNEL_TAPS:
        return np.convolve(values, kernel, mode="same")
    return signal.oaconvolve(values, kernel, mode="same")


def _normalised_lowpass(values, index, kernel, n_edge=5):
    n_grid = int(index[-1]) + 1
    filled = np.zeros(n_grid)
    mask = np.zeros(n_grid)
    np.add.at(filled, index, values)
    np.add.at(mask, index, 1.0)
    # Odd (point-symmetric) extension about each end keeps the value and slope
    # of a slow signal continuous, so the kernel is never one-sided at the ends.
    half = kernel.size // 2
    pad = min(half, n_grid - 1)
    head = _edge_value(index[:n_edge], values[:n_edge])
    tail = _edge_value(index[-n_edge:][::-1], values[-n_edge:][::-1])
    left = (2 * head * mask[1 : pad + 1] - filled[1 : pad + 1])[::-1]
    right = (2 * tail * mask[-pad - 1 : -1] - filled[-pad - 1 : -1])[::-1]
    filled = np.concatenate([left, filled, right])
    mask = np.concatenate([mask[1 : pad + 1][::-1], mask, mask[-pad - 1 : -1][::-1]])
    num, den = _convolve(filled, kernel), _convolve(mask, kernel)
    return num[index + pad] / den[index + pad]


def highpass(time, flux, cutoff=FILTER["cutoff"], width=FILTER["width"], protect=None, cadence=None, max_gap=0.5):
    """Remove variability below ``cutoff`` from a light curve.

    Parameters
    ----------
    time : array_like
        Time stamps [d], increasing.
    flux : array_like
        Flux [mmag].
    cutoff : float, optional
        Half-transmission frequency [c/d] (paper: 5 c/d).
    width : float, optional
        Transition width [c/d]: transmission ~0 below ``cutoff - width/2`` and
        within 1e-3 of 1 above ``cutoff + width/2``.
    protect : array_like, optional
        A model of the strong pulsations on the same time stamps [mmag]; the
        low-pass is estimated from ``flux - protect`` so it cannot ring at gaps.
    cadence : float, optional
        Sampling interval [d]; by default each piece's own
        (:func:`phasemod.photometry.cadence.piece_cadences`: Kepler long cadence,
        or a TESS sector's 20 s to 30 min; data sampled faster than any known
        cadence on their own median step, :func:`grid_step`), so a
        mixed-cadence light curve is filtered piece by piece on its own grid.
    max_gap : float, optional
        Gaps longer than this [d] split the light curve into pieces filtered
        separately, so that nothing leaks across quarter boundaries.

    Returns
    -------
    numpy.ndarray
        The high-passed flux [mmag].
    """
    time = np.asarray(time, dtype=float)
    flux = np.asarray(flux, dtype=float)
    if time.shape != flux.shape or time.ndim != 1:
        raise ValueError("time and flux must be 1-d arrays of the same length")
    if time.size < 3:
        raise ValueError("need at least 3 points to filter")
    bad = int(np.count_nonzero(~np.isfinite(time)) + np.count_nonzero(~np.isfinite(flux)))
    if bad:
        raise ValueError(f"{bad} time or flux values are NaN or infinite (drop them before filtering)")
    if np.any(np.diff(time) < 0):
        raise ValueError("time stamps must be increasing")
    residual = flux if protect is None else flux - np.asarray(protect, dtype=float)
    pieces = piece_bounds(time, max_gap)
    if cadence is not None:
        steps = [cadence] * len(pieces)
    else:
        steps = [grid_step(time[piece], step) for piece, step in zip(pieces, piece_cadences(time, max_gap))]
    kernels = {}
    out = np.empty_like(flux)
    for piece, step in zip(pieces, steps):
        if step not in kernels:
            kernels[step] = lowpass_kernel(cutoff, width, step)
        index = cadence_index(time[piece], step)
        out[piece] = flux[piece] - _normalised_lowpass(residual[piece], index, kernels[step])
    return out


def sinusoid_model(time, freqs):
    """Least-squares fit of sinusoids at fixed frequencies; returns the model.

    A thin wrapper of :func:`phasemod.photometry.frequencies.linear_fit` (the same fit the
    frequency stage uses), without the constant.

    Parameters
    ----------
    time : array_like
        Time stamps [d].
    freqs : array_like
        Frequencies [c/d].

    Returns
    -------
    callable
        ``model(flux) -> fitted sum of sinusoids`` on ``time``.
    """
    time = np.asarray(time, dtype=float)
    freqs = np.asarray(freqs, dtype=float)

    def model(flux):
        flux = np.asarray(flux, dtype=float)
        _, _, offset, resid = linear_fit(time, flux, freqs, float(np.mean(time)), return_residuals=True)
        return flux - resid - offset

    return model


def strongest_peaks(time, flux, n_peaks, fmin, fmax, min_separation):
    """Frequencies [c/d] of the ``n_peaks`` highest local maxima of the amplitude spectrum.

    A quick pick for :func:`highpass_lightcurve`'s protection model: no
    prewhitening, peaks at least ``min_separation`` apart.
    """
    grid, amp = spectrum.amplitude_spectrum(time, flux, fmin=fmin, fmax=fmax, oversample=2)
    is_max = np.r_[False, (amp[1:-1] > amp[:-2]) & (amp[1:-1] >= amp[2:]), False]
    order = np.flatnonzero(is_max)[np.argsort(-amp[is_max])]
    picks = []
    for k in order:
        if all(abs(grid[k] - p) >= min_separation for p in picks):
            picks.append(grid[k])
        if len(picks) == n_peaks:
            break
    return np.array(picks)


#: Highest frequency [c/d] searched for the protection model's peaks when the Nyquist frequency is
#: higher (TESS 2-min and 20-s data): delta Scuti modes lie below it.
PROTECT_FMAX = 100.0


def highpass_lightcurve(time, flux, cutoff=FILTER["cutoff"], width=FILTER["width"], n_protect=FILTER["n_protect"], cadence=None, max_gap=0.5):
    """High-pass filter with an automatic protection model of the strong modes.

    A first pass (:func:`highpass`) gives a light curve whose spectrum shows the
    pulsations; the ``n_protect`` strongest peaks between ``cutoff + width/2``
    and the Nyquist frequency (every sampled sinusoid has an alias there) are
    fitted to the data, and the second pass estimates the low-pass from the
    data minus that fit.

    Parameters
    ----------
    time, flux : array_like
        Times [d] and flux [mmag].
    cutoff, width, cadence, max_gap
        As in :func:`highpass` (by default each piece's own cadence; the
        peaks are searched up to the Nyquist frequency of the fastest piece,
        at most :data:`PROTECT_FMAX`).
    n_protect : int, optional
        Number of modes in the protection model (0 = a single pass).

    Returns
    -------
    numpy.ndarray
        The high-passed flux [mmag].
    """
    time = np.asarray(time, dtype=float)
    flux = np.asarray(flux, dtype=float)
    first = highpass(time, flux, cutoff, width, cadence=cadence, max_gap=max_gap)
    if n_protect <= 0:
        return first
    span = time[-1] - time[0]
    nyquist = 0.5 / (cadence if cadence is not None else fastest_cadence(time, max_gap))
    picks = strongest_peaks(time, first, n_protect, cutoff + width / 2, min(nyquist, max(PROTECT_FMAX, 0.5 / KEPLER_LC_CADENCE)), 3.0 / span)
    if picks.size == 0:
        return first
    protect = sinusoid_model(time, picks)(flux)
    return highpass(time, flux, cutoff, width, protect=protect, cadence=cadence, max_gap=max_gap)
