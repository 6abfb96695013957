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
from phasemod.photometry.cadence import snap_cadence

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
    segments = []
    for k in range(n_seg):
        first, stop = int(bounds[k]), int(bounds[k + 1])
        if cadence is not None:
            step = cadence
        elif stop - first >= 2:
            step = snap_cadence(float(np.median(np.diff(time[first:stop]))))
        else:
            step = KEPLER_LC_CADENCE
        needed = min_coverage * segment_length / step
        if stop - first >= max(needed, 3):
            segments.append(Segment(starts[k], starts[k] + segment_length, first, stop))
    return segments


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
                        extra_freqs=()):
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

    Returns
    -------
    pandas.DataFrame
        Long format, one row per (mode, segment) plus the weighted mean:
        ``mode`` (mode index as a string, or ``"mean"``), ``frequency`` [c/d]
        (NaN for the mean), ``time`` (mean time of the segment's points) [d],
        ``segment_start``, ``segment_end`` [d], ``n_points``, ``tau`` [s],
        ``tau_err`` [s], ``amplitude`` [mmag] (NaN for the mean).
    """
    time = np.asarray(time, dtype=float)
    flux = np.asarray(flux, dtype=float)
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    t_ref = 0.5 * (time[0] + time[-1]) if t_ref is None else float(t_ref)
    if reference_phases is None:
        _, reference_phases, _, _ = fit_phases(time, flux, freqs, t_ref)
    segments = make_segments(time, segment_length, min_coverage)
    if not segments:
        raise ValueError("no segment has enough data for time delays")
    n_seg, m = len(segments), freqs.size
    extra = np.atleast_1d(np.asarray(extra_freqs, dtype=float))
    fitted = np.concatenate([freqs, extra])
    dphi = np.full((n_seg, m), np.nan)
    dphi_err = np.full((n_seg, m), np.nan)
    amp = np.full((n_seg, m), np.nan)
    mids = np.empty(n_seg)
    for k, seg in enumerate(segments):
        sl = slice(seg.first, seg.stop)
        mids[k] = time[sl].mean()
        try:
            a, ph, _, ph_err = fit_phases(time[sl], flux[sl], fitted, t_ref)
        except np.linalg.LinAlgError:
            continue
        amp[k], dphi[k], dphi_err[k] = a[:m], wrap_phase(ph[:m] - reference_phases), ph_err[:m]
    # Unwrap along time so that delays growing past half a pulsation cycle stay continuous.
    good = np.isfinite(dphi)
    for j in range(m):
        dphi[good[:, j], j] = np.unwrap(dphi[good[:, j], j])
    tau = -dphi / (TWO_PI * freqs) * DAY
    tau_err = dphi_err / (TWO_PI * freqs) * DAY
    mean_tau, mean_err = weighted_mean_delay(tau, tau_err, axis=1)

    base = {
        "time": mids,
        "segment_start": [s.start for s in segments],
        "segment_end": [s.end for s in segments],
        "n_points": [s.n_points for s in segments],
    }
    frames = [
        pd.DataFrame({"mode": str(j), "frequency": freqs[j], **base, "tau": tau[:, j], "tau_err": tau_err[:, j], "amplitude": amp[:, j]})
        for j in range(m)
    ]
    frames.append(pd.DataFrame({"mode": "mean", "frequency": np.nan, **base, "tau": mean_tau, "tau_err": mean_err, "amplitude": np.nan}))
    table = pd.concat(frames, ignore_index=True)
    table = table[np.isfinite(table["tau"])].reset_index(drop=True)
    table.attrs["t_ref"] = t_ref
    table.attrs["segment_length"] = float(segment_length)
    return table
