"""Time delays from the phases of pulsation modes in light-curve segments.

Paper Sect 2.2.1 (after Murphy et al. 2014): the light curve is cut into
segments of length Delta t (default 10 d); in each, the amplitudes and phases
of all modes are fitted together at fixed frequencies by linear least squares;
a phase change Delta phi of mode j becomes the delay
``tau = -Delta phi / (2 pi nu_j)`` (DESIGN.md sign convention: tau > 0 means
the light arrives late), and the modes' delays are averaged with weights
``1 / sigma_tau^2``.

Phase model in every fit: ``A cos(2 pi nu (t - t_ref) + phi)``, with one
reference time ``t_ref`` for the whole light curve, so that the phases of all
segments are directly comparable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from phasemod.config import defaults
from phasemod.constants import DAY, KEPLER_LC_CADENCE
from phasemod.photometry.cadence import CADENCE_TOLERANCE, KNOWN_CADENCES, snap_cadence

# The survey's default settings (phasemod/config_schema.yaml, the one place they are written).
TIMEDELAYS = defaults("timedelays")

__all__ = [
    "Segment",
    "make_segments",
    "fit_phases",
    "wrap_phase",
    "weighted_mean_delay",
    "recompute_mean_delays",
    "measure_time_delays",
    "delay_table",
    "trig_columns",
    "segment_means",
    "fit_segments",
    "SEGMENT_BLOCK_ROWS",
    "TRIG_CACHE_POINTS",
]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Segment:
    """One light-curve segment: the slice of points it holds and its time range [d]."""

    start: float
    end: float
    first: int
    stop: int

    @property
    def n_points(self) -> int:
        return self.stop - self.first


def make_segments(time, segment_length=TIMEDELAYS["segment_length"], min_coverage=TIMEDELAYS["min_coverage"], cadence=None, origin=None):
    """Cut a sorted time series into consecutive segments of equal length.

    Parameters
    ----------
    time : array_like
        Sorted time stamps [d].
    segment_length : float, optional
        Delta t [d].
    min_coverage : float, optional
        Minimum fraction of the segment's cadences that must hold data;
        emptier segments (gaps, quarter ends) are skipped.
    cadence : float, optional
        Sampling interval [d], to turn a point count into coverage; by default each
        segment's own (its median time step as a known cadence,
        :func:`phasemod.photometry.cadence.snap_cadence`: Kepler long cadence for Kepler
        data, a TESS sector's 20 s to 30 min), so a mixed Kepler + TESS light curve
        counts each segment's coverage on its own grid.
    origin : float, optional
        Start of the first segment [d]; the first time stamp by default.

    Returns
    -------
    list of Segment
    """
    time = np.asarray(time, dtype=float)
    if segment_length <= 0:
        raise ValueError("segment length must be positive")
    origin = time[0] if origin is None else float(origin)
    n_seg = int(np.floor((time[-1] - origin) / segment_length)) + 1
    starts = origin + segment_length * np.arange(n_seg + 1)
    bounds = np.searchsorted(time, starts)
    # Which known cadence each time step is (within snap_cadence's tolerance), counted along the
    # light curve: where more than half of a segment's steps are one known cadence, their median
    # is that cadence too and snap_cadence(median) is it (the bands of the known cadences do not
    # overlap); only other segments need their median.
    steps = np.diff(time)
    known = [c for c in KNOWN_CADENCES]
    counts = np.zeros((len(known), steps.size + 1), dtype=np.int64)
    if cadence is None:
        for i, c in enumerate(known):
            counts[i, 1:] = np.cumsum(np.abs(steps / c - 1.0) < CADENCE_TOLERANCE)
    first, stop = bounds[:-1], bounds[1:]
    n_points = stop - first
    step = np.full(n_seg, KEPLER_LC_CADENCE if cadence is None else float(cadence))
    if cadence is None:
        multi = np.flatnonzero(n_points >= 2)
        in_band = counts[:, stop[multi] - 1] - counts[:, first[multi]]
        hit = in_band >= (n_points[multi] - 1) // 2 + 1
        found = hit.any(axis=0)
        step[multi[found]] = np.array(known)[np.argmax(hit[:, found], axis=0)]
        for k in multi[~found]:
            step[k] = snap_cadence(float(np.median(steps[first[k] : stop[k] - 1])))
    needed = min_coverage * segment_length / step
    keep = np.flatnonzero(n_points >= np.maximum(needed, 3))
    return [Segment(starts[k], starts[k] + segment_length, int(first[k]), int(stop[k])) for k in keep]


def fit_phases(time, flux, freqs, t_ref):
    """Fit all modes at fixed frequencies by linear least squares.

    Parameters
    ----------
    time, flux : array_like
        Times [d] and flux [mmag].
    freqs : array_like
        Mode frequencies [c/d].
    t_ref : float
        Phase reference time [d].

    Returns
    -------
    amp, phase, amp_err, phase_err : numpy.ndarray
        Amplitudes [mmag] and phases [rad] of ``A cos(2 pi nu (t - t_ref) + phi)``
        with 1-sigma errors from the least-squares covariance scaled by the
        residual variance.
    """
    time = np.asarray(time, dtype=float)
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    arg = TWO_PI * np.multiply.outer(time - t_ref, freqs)
    design = np.hstack([np.cos(arg), np.sin(arg), np.ones((time.size, 1))])
    coef, _, rank, _ = np.linalg.lstsq(design, flux, rcond=None)
    n_par = design.shape[1]
    if rank < n_par or time.size <= n_par:
        raise np.linalg.LinAlgError("segment cannot resolve the modes (rank-deficient fit)")
    resid = flux - design @ coef
    sigma2 = resid @ resid / (time.size - n_par)
    cov = np.linalg.inv(design.T @ design) * sigma2
    m = freqs.size
    a, b = coef[:m], coef[m : 2 * m]
    var_a, var_b = np.diag(cov)[:m], np.diag(cov)[m : 2 * m]
    cov_ab = cov[np.arange(m), m + np.arange(m)]
    # A cos(x + phi) = A cos(phi) cos(x) - A sin(phi) sin(x)  ->  a = A cos phi, b = -A sin phi
    amp = np.hypot(a, b)
    phase = np.arctan2(-b, a)
    amp_err = np.sqrt((a * a * var_a + b * b * var_b + 2 * a * b * cov_ab) / amp**2)
    phase_err = np.sqrt((b * b * var_a + a * a * var_b - 2 * a * b * cov_ab) / amp**4)
    return amp, phase, amp_err, phase_err


#: Points of the light curve whose segment fits are done at once (stacked, padded to the longest
#: segment): bounds the memory of :func:`fit_segments` (~10 MB of design for 20 frequencies)
#: whatever the length of the light curve.
SEGMENT_BLOCK_ROWS = 32_768
#: Light curves of at most this many points keep their frequencies' cosines and sines for every
#: segment length tried (:func:`trig_columns`; 16 bytes a point and frequency, ~20 MB for a
#: Kepler star and 20 frequencies); longer ones compute them block by block.
TRIG_CACHE_POINTS = 131_072

#: Largest condition number of a segment's normal matrix ``D^T D`` solved directly.  Its
#: solution then differs from the SVD least squares of :func:`fit_phases` by at most about
#: ``1e6 x 2.2e-16`` relative (a few 1e-10 rad); a segment above it (nearly degenerate columns)
#: is fitted by :func:`fit_phases` itself, so that its rank test decides as it always did.
MAX_NORMAL_CONDITION = 1.0e6


def trig_columns(time, freqs, t_ref, cache=None):
    """cos and sin of ``2 pi nu (t - t_ref)`` at every time for each frequency: a list of (cos, sin) pairs.

    ``cache`` (a dict) keeps each frequency's columns for later calls on the
    same ``time`` and ``t_ref`` (the segment lengths tried for one star).
    The numbers are those :func:`fit_phases` computes on any slice of ``time``.
    """
    time = np.asarray(time, dtype=float)
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    todo = [f for f in dict.fromkeys(freqs.tolist()) if cache is None or f not in cache]
    new = {}
    if todo:
        # one row per frequency (nu (t - t_ref) = (t - t_ref) nu: the numbers of fit_phases' columns)
        arg = TWO_PI * np.multiply.outer(np.array(todo), time - t_ref)
        cos, sin = np.cos(arg), np.sin(arg)
        new = {f: (cos[k], sin[k]) for k, f in enumerate(todo)}
        if cache is not None:
            cache.update(new)
    source = new if cache is None else cache
    return [source[f] for f in freqs.tolist()]


def segment_means(values, segments) -> np.ndarray:
    """Mean of ``values`` over each segment's points: ``values[first:stop].mean()``, bit for bit.

    Segments of one length are averaged together (rows of a 2-d array: numpy sums each row
    as it sums the 1-d slice).
    """
    values = np.asarray(values, dtype=float)
    first = np.array([s.first for s in segments], dtype=np.int64)
    count = np.array([s.n_points for s in segments], dtype=np.int64)
    out = np.empty(first.size)
    for n in np.unique(count):
        rows = np.flatnonzero(count == n)
        out[rows] = values[first[rows, None] + np.arange(n)].mean(axis=1)
    return out


def fit_segments(time, flux, segments, freqs, t_ref, columns=None):
    """:func:`fit_phases` of every segment at once: amplitudes, phases and phase errors, (n_seg, m) each.

    The segments are stacked (padded with zero rows to the longest, which
    change no sum) and each one's least squares is solved through its normal
    equations, all segments together: the design ``D`` holds the cosines and
    sines of the frequencies and a constant, exactly as in :func:`fit_phases`,
    and the covariance is ``(D^T D)^-1`` times the residual variance, the same
    formula.  Only the solver differs (normal equations instead of an SVD),
    so the numbers agree to rounding: the normal matrix of resolved modes is
    well conditioned (any segment whose ``D^T D`` has a condition number above
    :data:`MAX_NORMAL_CONDITION` is fitted by :func:`fit_phases` itself).
    A segment :func:`fit_phases` cannot fit (rank-deficient, or no more
    points than parameters) is a row of NaN.

    Parameters
    ----------
    time, flux : numpy.ndarray
        The whole light curve [d], [mmag].
    segments : list of Segment
        The segments (:func:`make_segments`).
    freqs : array_like
        Frequencies [c/d] fitted in every segment.
    t_ref : float
        Phase reference time [d].
    columns : list of (numpy.ndarray, numpy.ndarray), optional
        ``trig_columns(time, freqs, t_ref)`` if already computed.

    Returns
    -------
    amp, phase, phase_err : numpy.ndarray
        Shape (len(segments), len(freqs)).
    """
    time = np.asarray(time, dtype=float)
    flux = np.asarray(flux, dtype=float)
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    m, n_seg = freqs.size, len(segments)
    n_par = 2 * m + 1
    amp, phase, phase_err = (np.full((n_seg, m), np.nan) for _ in range(3))
    if n_seg == 0:
        return amp, phase, phase_err
    first = np.array([s.first for s in segments])
    count = np.array([s.n_points for s in segments])
    fit = np.flatnonzero(count > n_par)  # fit_phases refuses the others (no more points than parameters)
    chunks, start = [], 0
    while start < fit.size:  # consecutive segments of at most SEGMENT_BLOCK_ROWS padded rows
        stop, longest = start + 1, count[fit[start]]
        while stop < fit.size and max(longest, count[fit[stop]]) * (stop + 1 - start) <= SEGMENT_BLOCK_ROWS:
            longest = max(longest, count[fit[stop]])
            stop += 1
        chunks.append(fit[start:stop])
        start = stop
    for rows in chunks:
        width = int(count[rows].max())
        offset = np.arange(width)
        valid = offset < count[rows, None]
        index = np.where(valid, first[rows, None] + offset, first[rows, None])
        design = np.empty((rows.size, width, n_par))
        if columns is not None:
            for k, (cos, sin) in enumerate(columns):
                design[..., k], design[..., m + k] = cos[index], sin[index]
        else:
            arg = TWO_PI * ((time[index] - t_ref)[..., None] * freqs)
            design[..., :m], design[..., m : 2 * m] = np.cos(arg), np.sin(arg)
        design[..., -1] = 1.0
        design[~valid] = 0.0
        y = np.where(valid, flux[index], 0.0)
        dt = np.swapaxes(design, 1, 2)
        normal = dt @ design
        rhs = (dt @ y[..., None])[..., 0]
        try:
            inv_all = np.linalg.inv(normal)
        except np.linalg.LinAlgError:  # an exactly singular segment: its condition from the eigenvalues
            inv_all = None
        if inv_all is not None:
            # Frobenius condition number, an upper bound of the 2-norm one (so never more segments solved directly)
            cond = np.linalg.norm(normal, axis=(1, 2)) * np.linalg.norm(inv_all, axis=(1, 2))
            direct = np.isfinite(cond) & (cond < MAX_NORMAL_CONDITION)
        else:
            eig = np.linalg.eigvalsh(normal)
            direct = eig[:, 0] > eig[:, -1] / MAX_NORMAL_CONDITION
        if direct.any():
            g, d = normal[direct], design[direct]
            inv = inv_all[direct] if inv_all is not None else np.linalg.inv(g)
            coef = np.linalg.solve(g, rhs[direct][..., None])[..., 0]
            resid = y[direct] - (d @ coef[..., None])[..., 0]
            n = count[rows][direct]
            sigma2 = np.einsum("ij,ij->i", resid, resid) / (n - n_par)
            cov = inv * sigma2[:, None, None]
            a, b = coef[:, :m], coef[:, m : 2 * m]
            diag = np.diagonal(cov, axis1=1, axis2=2)
            var_a, var_b = diag[:, :m], diag[:, m : 2 * m]
            cov_ab = cov[:, np.arange(m), m + np.arange(m)]
            k = rows[direct]
            amp[k] = np.hypot(a, b)
            phase[k] = np.arctan2(-b, a)
            phase_err[k] = np.sqrt((b * b * var_a + a * a * var_b - 2 * a * b * cov_ab) / amp[k] ** 4)
        for k in rows[~direct]:  # nearly degenerate: the SVD fit and its rank test
            sl = slice(segments[k].first, segments[k].first + segments[k].n_points)
            try:
                amp[k], phase[k], _, phase_err[k] = fit_phases(time[sl], flux[sl], freqs, t_ref)
            except np.linalg.LinAlgError:
                continue
    return amp, phase, phase_err


def wrap_phase(phase):
    """Wrap angles [rad] to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(phase, dtype=float), TWO_PI)


def weighted_mean_delay(tau, tau_err, axis=0):
    """Inverse-variance weighted mean of per-mode delays and its error [s].

    NaN entries (modes not measured in a segment) carry no weight.
    """
    w = np.where(np.isfinite(tau) & np.isfinite(tau_err) & (tau_err > 0), 1.0 / tau_err**2, 0.0)
    tau = np.where(w > 0, tau, 0.0)
    wsum = np.sum(w, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum(w * tau, axis=axis) / wsum, 1.0 / np.sqrt(wsum)


def recompute_mean_delays(delays: pd.DataFrame) -> pd.DataFrame:
    """The table with its ``mode == "mean"`` rows recomputed from the per-mode rows (same segments)."""
    modes = delays[delays["mode"] != "mean"]
    mean = delays[delays["mode"] == "mean"].set_index("time")
    label, time = modes["mode"].to_numpy(), modes["time"].to_numpy(dtype=float)
    names = sorted(set(label)) if all(isinstance(v, str) for v in label) else None
    times, row = np.unique(time, return_inverse=True)
    col = np.searchsorted(np.array(names, dtype=object), label) if names is not None else None
    if names is not None and np.unique(row * len(names) + col).size == row.size:
        # the pivot of the per-mode rows (sorted times x sorted modes) as arrays
        tau = np.full((times.size, len(names)), np.nan)
        err = np.full((times.size, len(names)), np.nan)
        tau[row, col] = modes["tau"].to_numpy(dtype=float)
        err[row, col] = modes["tau_err"].to_numpy(dtype=float)
        m, e = weighted_mean_delay(tau, err, axis=1)
        at = mean.index.to_numpy(dtype=float)
        if times.size:  # each mean row's segment in the pivot's index (NaN where no mode has it)
            k = np.clip(np.searchsorted(times, at), 0, times.size - 1)
            found = times[k] == at
            mean = mean.assign(tau=np.where(found, m[k], np.nan), tau_err=np.where(found, e[k], np.nan))
        else:
            mean = mean.assign(tau=np.full(at.size, np.nan), tau_err=np.full(at.size, np.nan))
    else:
        tau = modes.pivot(index="time", columns="mode", values="tau")
        err = modes.pivot(index="time", columns="mode", values="tau_err")
        m, e = weighted_mean_delay(tau.to_numpy(), err.to_numpy(), axis=1)
        mean = mean.assign(tau=pd.Series(m, index=tau.index).reindex(mean.index).to_numpy(),
                           tau_err=pd.Series(e, index=tau.index).reindex(mean.index).to_numpy())
    out = pd.concat([modes, mean.reset_index()[delays.columns]], ignore_index=True)
    out.attrs.update(delays.attrs)
    return out


def measure_time_delays(time, flux, freqs, segment_length=TIMEDELAYS["segment_length"],
                        min_coverage=TIMEDELAYS["min_coverage"], t_ref=None, reference_phases=None,
                        extra_freqs=(), columns=None):
    """Per-mode and weighted-mean time delays of a light curve.

    Parameters
    ----------
    time, flux : array_like
        High-passed light curve: times [d], flux [mmag], sorted by time.
    freqs : array_like
        Mode frequencies [c/d] (from the full light curve, kept fixed).
    segment_length : float, optional
        Delta t [d].
    min_coverage : float, optional
        See :func:`make_segments`.
    t_ref : float, optional
        Phase reference time [d]; the mid-point of the data by default.
    reference_phases : array_like, optional
        Phases [rad] of the modes over the full light curve (same ``t_ref``);
        fitted here if not given.  Delays are measured against them, so each
        mode's delays scatter about zero when there is no orbit.
    extra_freqs : array_like, optional
        Frequencies [c/d] fitted in every segment alongside the modes but not
        reported: unresolved partners of the modes, whose own phases follow
        the orbit too, so that they neither leak into the modes' phases nor
        must be subtracted with a fixed phase.
    columns : dict, optional
        A cache of the frequencies' cosines and sines on ``time``
        (:func:`trig_columns`), shared by calls on the same time stamps and
        ``t_ref`` (the segment lengths tried for one star); None computes
        them segment by segment.

    Returns
    -------
    pandas.DataFrame
        Long format, one row per (mode, segment) plus the weighted mean:
        ``mode`` (mode index as a string, or ``"mean"``), ``frequency`` [c/d]
        (NaN for the mean), ``time`` (mean time of the segment's points) [d],
        ``segment_start``, ``segment_end`` [d], ``n_points``, ``time_rms``
        (rms of the segment's time stamps about ``time`` [d]: the orbit fit
        averages its model over the uniform window of the same mean and
        variance, ``sqrt(12) time_rms`` long, which is how the delays of a
        segment with gaps and missing cadences average the orbit), ``tau`` [s],
        ``tau_err`` [s], ``amplitude`` [mmag] (NaN for the mean).
    """
    time = np.asarray(time, dtype=float)
    flux = np.asarray(flux, dtype=float)
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    t_ref = 0.5 * (time[0] + time[-1]) if t_ref is None else float(t_ref)
    if reference_phases is None:
        _, reference_phases, _, _ = fit_phases(time, flux, freqs, t_ref)
    reference_phases = np.asarray(reference_phases, dtype=float)
    segments = make_segments(time, segment_length, min_coverage)
    if not segments:
        raise ValueError("no segment has enough data for time delays")
    n_seg, m = len(segments), freqs.size
    extra = np.atleast_1d(np.asarray(extra_freqs, dtype=float))
    fitted = np.concatenate([freqs, extra])
    cols = trig_columns(time, fitted, t_ref, columns) if columns is not None else None
    a, ph, ph_err = fit_segments(time, flux, segments, fitted, t_ref, cols)
    amp, dphi_err = a[:, :m], ph_err[:, :m]
    dphi = np.where(np.isfinite(ph[:, :m]), wrap_phase(ph[:, :m] - reference_phases), np.nan)
    return delay_table(time, segments, freqs, dphi, dphi_err, amp, t_ref, segment_length)


def delay_table(time, segments, freqs, dphi, dphi_err, amp, t_ref, segment_length) -> pd.DataFrame:
    """The long time-delay table of :func:`measure_time_delays` from per-segment phase shifts.

    Parameters
    ----------
    time : numpy.ndarray
        The light curve's time stamps [d] (the segments index them).
    segments : list of Segment
    freqs : numpy.ndarray
        Mode frequencies [c/d], shape (m,).
    dphi, dphi_err : numpy.ndarray
        Phase shift against the reference phases, wrapped to (-pi, pi], and its error [rad],
        shape (n_segments, m); NaN where a segment gave no phase.
    amp : numpy.ndarray
        Amplitude [mmag] per segment and mode.
    t_ref : float
        Phase reference time [d].
    segment_length : float
        Delta t [d].

    Returns
    -------
    pandas.DataFrame
        As :func:`measure_time_delays`.
    """
    n_seg, m = len(segments), freqs.size
    # Unwrap along time so that delays growing past half a pulsation cycle stay continuous.
    dphi = np.array(dphi, dtype=float)
    good = np.isfinite(dphi)
    for j in range(m):
        dphi[good[:, j], j] = np.unwrap(dphi[good[:, j], j])
    tau = -dphi / (TWO_PI * freqs) * DAY
    tau_err = dphi_err / (TWO_PI * freqs) * DAY
    mean_tau, mean_err = weighted_mean_delay(tau, tau_err, axis=1)
    mids = segment_means(time, segments)
    # rms of the time stamps per segment, about their mean (relative to t_ref: no cancellation worth the name)
    spread = np.sqrt(np.maximum(segment_means((time - t_ref) ** 2, segments) - (mids - t_ref) ** 2, 0.0))

    # one block of rows per mode, then the mean (built at once: the table a concat of one frame per mode gave)
    blocks = m + 1
    table = pd.DataFrame({
        "mode": np.repeat(np.array([str(j) for j in range(m)] + ["mean"], dtype=object), n_seg),
        "frequency": np.repeat(np.concatenate([freqs, [np.nan]]), n_seg),
        "time": np.tile(mids, blocks),
        "segment_start": np.tile(np.array([s.start for s in segments], dtype=float), blocks),
        "segment_end": np.tile(np.array([s.end for s in segments], dtype=float), blocks),
        "n_points": np.tile(np.array([s.n_points for s in segments], dtype=np.int64), blocks),
        "time_rms": np.tile(spread, blocks),
        "tau": np.concatenate([tau.T.ravel(), mean_tau]),
        "tau_err": np.concatenate([tau_err.T.ravel(), mean_err]),
        "amplitude": np.concatenate([amp.T.ravel(), np.full(n_seg, np.nan)]),
    })
    table = table[np.isfinite(table["tau"].to_numpy())].reset_index(drop=True)
    table.attrs["t_ref"] = float(t_ref)
    table.attrs["segment_length"] = float(segment_length)
    return table
