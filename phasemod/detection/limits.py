"""Detection limits: the smallest orbit, and companion mass, that each target would reveal.

Paper Sect 3.1.4 and Fig limits: for white time-delay noise the smallest
detectable a1 sin i / c is about the same at all periods, and the mass
function (eq 36) turns it into a minimum companion mass that falls with
period.  Here the limit is computed for the target's own sampling, errors
and noise level, and includes what the paper's figure leaves out:

* the smearing of the segment averages, a factor sinc(pi Delta t / P) on a
  circular orbit (eq 12): the limit diverges at P = Delta t;
* the segment Nyquist limit: periods between Delta t and 2 Delta t are seen
  at alias frequencies (the search sees whatever the sampled curve shows);
* the loss for P > T: only an arc of the orbit is seen, and the gradient
  fitted out of the null model (paper Sect 3.2) absorbs part of it; the
  curvature test (:mod:`phasemod.detection.search`) takes over there.

The limit at one period is the a1 sin i / c at which half of all circular
orbits (over orbital phase) are detected: for each of ``n_phase`` phases the
noiseless, segment-averaged curve gives the peak height per second of
a1 sin i / c, ``r``, and the chi^2 its curvature adds, ``q``; a peak of
expected power ``a^2 r^2 + (2/pi) noise^2`` reaches the threshold
``snr_threshold x noise`` at ``a = noise sqrt(snr^2 - 2/pi) / r`` (the
median of a Rice-distributed amplitude), and the curvature F test fires
at ``a = sqrt(k (F_crit - 1) s^2 / q)``; the smaller of the two counts, and
the limit is the median over phase.  Injection and recovery
(:mod:`phasemod.detection.completeness`) checks it for eccentric orbits and gives the
50 per cent completeness contour as an alternative column.

Masses: m2 from the mass function of (P, a1 sin i / c) with m1 from the
target (the survey setting ``m1``, 1.8 Msun as in the paper, where the
target gives none) and sin i = 1:
:func:`phasemod.orbit.mass_function` and :func:`phasemod.orbit.min_companion_mass`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod import orbit
from phasemod.config import defaults
from phasemod.detection.classification import classify, spurious_list
from phasemod.detection.config import DetectConfig
from phasemod.detection.search import DelaySearch, mean_delays, segment_length_of

__all__ = [
    "LIMIT_COLUMNS",
    "period_grid",
    "mass_limit",
    "circular_curves",
    "circular_response",
    "asini_limits",
    "detection_limits",
    "add_completeness_limits",
]

#: Column metadata {column: (unit, description)} of detection_limits.parquet (long form).
LIMIT_COLUMNS = {
    "target": ("", "target id"),
    "porb": ("d", "orbital period of the grid point"),
    "asini_limit": (
        "s",
        "minimum detectable a1 sin i / c (half of circular orbits detected; inf: undetectable)",
    ),
    "m2_limit": (
        "Msun",
        "minimum detectable companion mass for sin i = 1 and primary mass m1 (inf: undetectable)",
    ),
    "asini_limit_peak": ("s", "minimum a1 sin i / c for the time-delay peak test alone"),
    "asini_limit_curvature": ("s", "minimum a1 sin i / c for the curvature (long-period) test alone"),
    "asini_limit_c50": (
        "s",
        "a1 sin i / c of 50 per cent completeness from injection and recovery "
        "(NaN: not computed or not reached)",
    ),
    "m2_limit_c50": ("Msun", "companion mass at asini_limit_c50 (sin i = 1, primary mass m1)"),
    "td_noise": ("s", "median 1-sigma error of the weighted-mean time delays"),
    "noise": ("s", "noise level (mean amplitude) of the time-delay spectrum"),
    "snr_threshold": ("", "S/N threshold of a detection (the target's effective one: its own orbit-free noise can raise it)"),
    "m1": ("Msun", "primary (pulsator) mass used"),
}


def period_grid(pmin=None, pmax=None, n=None) -> np.ndarray:
    """Log-spaced orbital periods [d] from ``pmin`` to ``pmax`` [d], ``n`` points.

    Each argument left None is the survey's ``limits`` setting
    (``porb_min``, ``porb_max``, ``n_porb``: 10-3000 d, 40 points).
    """
    schema = defaults("limits")
    pmin = schema["porb_min"] if pmin is None else pmin
    pmax = schema["porb_max"] if pmax is None else pmax
    n = schema["n_porb"] if n is None else n
    if not (0 < pmin < pmax) or int(n) < 2:
        raise ValueError(f"period_grid: need 0 < pmin < pmax and n >= 2, got {pmin}, {pmax}, {n}")
    return np.geomspace(float(pmin), float(pmax), int(n))


def mass_limit(porb, asini, m1, sin_i=1.0):
    """Companion mass m2 [Msun] of an orbit of period ``porb`` [d] and a1 sin i / c = ``asini`` [s].

    ``m1`` is the primary mass [Msun] and ``sin_i`` the sine of the inclination.

    The real root of ``(m2 sin i)^3 = f (m1 + m2)^2`` with the mass function f
    of paper eq 36; infinite ``asini`` gives infinite mass, NaN gives NaN.
    """
    porb, asini, m1 = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (porb, asini, m1)))
    out = np.full(porb.shape, np.nan)
    ok = np.isfinite(asini) & (asini >= 0)
    if ok.any():
        fm = orbit.mass_function(porb[ok], asini[ok])
        out[ok] = orbit.min_companion_mass(fm, m1[ok], sin_i)
    out[np.isposinf(asini)] = np.inf
    return out[()] if out.ndim == 0 else out


def circular_curves(time, porb, phase, segment_length):
    """Segment-averaged delays [s] of circular orbits with a1 sin i / c = 1 s.

    ``-sinc(Delta t / P) sin(2 pi (t - t_p) / P)`` with ``t_p = t[0] + phase P``:
    :func:`phasemod.orbit.time_delay_series` for e = 0, vectorised.

    Parameters
    ----------
    time : array_like, shape (N,)
        Segment times [d].
    porb, phase : array_like, broadcastable to shape (B,)
        Periods [d] and periastron phases [0, 1).
    segment_length : float
        Delta t [d].

    Returns
    -------
    numpy.ndarray, shape (N, B)
    """
    t = np.asarray(time, dtype=float)
    porb, phase = np.broadcast_arrays(
        np.asarray(porb, dtype=float).ravel(), np.asarray(phase, dtype=float).ravel()
    )
    cycles = np.mod((t[:, None] - t[0]) / porb[None, :] - phase[None, :], 1.0)
    return -np.sinc(segment_length / porb)[None, :] * np.sin(2.0 * np.pi * cycles)


def circular_response(search: DelaySearch, porb, n_phase=16):
    """Peak height and curvature chi^2 of noiseless unit circular orbits on a target's sampling.

    Parameters
    ----------
    search : phasemod.detection.search.DelaySearch
    porb : array_like, shape (P,)
        Periods [d].
    n_phase : int
        Orbital phases, evenly spaced in [0, 1).

    Returns
    -------
    r : numpy.ndarray, shape (P, n_phase)
        Highest amplitude [s per s of a1 sin i / c] of the spectrum in the
        search range (masked frequencies excluded).
    q : numpy.ndarray, shape (P, n_phase)
        Decrease of chi^2 (in units of the weights) from line to polynomial,
        per (s of a1 sin i / c)^2.
    """
    porb = np.asarray(porb, dtype=float)
    phase = (np.arange(n_phase) + 0.5) / n_phase
    pp, ph = np.meshgrid(porb, phase, indexing="ij")
    curves = circular_curves(search.time, pp, ph, search.segment_length)
    keep = search.frequency_mask()
    amp = search.amplitudes(curves)
    r = np.max(amp[keep], axis=0).reshape(pp.shape)
    q = search.curvature_statistics(curves)["delta_chi2"].reshape(pp.shape)
    return r, q


def asini_limits(search: DelaySearch, noise, reduced_chi2, porb, n_phase=16) -> dict:
    """Minimum detectable a1 sin i / c [s] of circular orbits at each period.

    Parameters
    ----------
    search : phasemod.detection.search.DelaySearch
        The target's search (its config gives the thresholds).
    noise : float
        Noise level (mean amplitude) of the target's time-delay spectrum [s].
    reduced_chi2 : float
        Reduced chi^2 of the target's delays about the polynomial null model
        (the noise scale of the F test; 1 if the errors are right).
    porb : array_like
        Periods [d].
    n_phase : int
        Orbital phases averaged over (median).

    Returns
    -------
    dict of numpy.ndarray
        ``asini_limit``, ``asini_limit_peak``, ``asini_limit_curvature`` [s];
        ``inf`` where the orbit leaves no trace (e.g. P = Delta t).
    """
    cfg = search.config
    r, q = circular_response(search, porb, n_phase)
    k = cfg.curvature_degree - 1
    with np.errstate(divide="ignore", invalid="ignore"):
        a_peak = np.where(r > 1e-9, noise * np.sqrt(max(cfg.snr_threshold**2 - 2.0 / np.pi, 0.0)) / r, np.inf)
        f_crit = search.curvature_threshold()
        a_curv = np.where(q > 1e-12, np.sqrt(k * max(f_crit - 1.0, 0.0) * reduced_chi2 / q), np.inf)
    both = np.minimum(a_peak, a_curv)
    return {
        "asini_limit": np.median(both, axis=1),
        "asini_limit_peak": np.median(a_peak, axis=1),
        "asini_limit_curvature": np.median(a_curv, axis=1),
    }


def detection_limits(
    delays: pd.DataFrame,
    porb=None,
    m1=None,
    config=None,
    target: str = "",
    detection: dict | None = None,
    segment_length=None,
    n_phase: int = 16,
) -> pd.DataFrame:
    """Detection limits of one target on a period grid (long form, :data:`LIMIT_COLUMNS`).

    Parameters
    ----------
    delays : pandas.DataFrame
        The target's time-delay table (as for :func:`phasemod.detection.classification.classify`).
    porb : array_like, optional
        Periods [d]; :func:`period_grid` by default (the ``limits`` settings).
    m1 : float, optional
        Primary mass [Msun]; the survey setting ``m1`` (1.8) if None or NaN.
    config : DetectConfig or dict, optional
        Detection settings (thresholds); the same as for classification.
    target : str
    detection : dict, optional
        The target's :func:`phasemod.detection.classification.classify` row; computed if not
        given.  Its noise level and prewhitened spurious frequencies are used.
    segment_length : float, optional
        Delta t [d]; from the table if not given.
    n_phase : int
        Orbital phases per period.

    Returns
    -------
    pandas.DataFrame
        One row per period; empty (with the columns) if the target is unsuitable.
    """
    cfg = DetectConfig.from_any(config)
    porb = period_grid() if porb is None else np.asarray(porb, dtype=float)
    m1 = float(defaults()["m1"]) if m1 is None or not np.isfinite(m1) else float(m1)
    if detection is None:
        detection = classify(delays, cfg, target=target, segment_length=segment_length)
    cfg = cfg.for_target(detection)  # the target's own S/N threshold (red noise raises it)
    if detection["status"] == "unsuitable":
        return pd.DataFrame({c: pd.Series(dtype=str if c == "target" else float) for c in LIMIT_COLUMNS})
    t, y, e = mean_delays(delays)
    seg = float(segment_length) if segment_length is not None else segment_length_of(delays)
    search = DelaySearch(t, e, seg, cfg, prewhiten=spurious_list(detection))
    red = float(search.curvature_statistics(y)["reduced_chi2_poly"][0])
    lim = asini_limits(search, float(detection["noise"]), red, porb, n_phase)
    return pd.DataFrame(
        {
            "target": str(target),
            "porb": porb,
            "asini_limit": lim["asini_limit"],
            "m2_limit": mass_limit(porb, lim["asini_limit"], m1),
            "asini_limit_peak": lim["asini_limit_peak"],
            "asini_limit_curvature": lim["asini_limit_curvature"],
            "asini_limit_c50": np.full(porb.size, np.nan),
            "m2_limit_c50": np.full(porb.size, np.nan),
            "td_noise": float(np.median(e)),
            "noise": float(detection["noise"]),
            "snr_threshold": cfg.snr_threshold,
            "m1": m1,
        },
        columns=list(LIMIT_COLUMNS),
    )


def add_completeness_limits(limits: pd.DataFrame, contour: pd.DataFrame) -> pd.DataFrame:
    """Fill ``asini_limit_c50`` / ``m2_limit_c50`` from a completeness contour.

    Parameters
    ----------
    limits : pandas.DataFrame
        :func:`detection_limits` rows (one target or several).
    contour : pandas.DataFrame
        :func:`phasemod.detection.completeness.completeness_contour` rows: ``target``,
        ``porb`` [d], ``asini`` [s] (NaN where the level is not reached).

    Returns
    -------
    pandas.DataFrame
        A copy of ``limits``; the contour is interpolated linearly in
        (log P, log a1 sin i / c) and left NaN outside its period range or
        next to a NaN.
    """
    out = limits.copy()
    out["asini_limit_c50"] = out["asini_limit_c50"].astype(float)
    out["m2_limit_c50"] = out["m2_limit_c50"].astype(float)
    for target, rows in out.groupby("target", sort=False):
        c = contour[contour["target"] == target].sort_values("porb")
        if len(c) < 2:
            continue
        logp = np.log(c["porb"].to_numpy())
        loga = np.log(c["asini"].to_numpy())
        x = np.log(rows["porb"].to_numpy())
        val = np.exp(np.interp(x, logp, loga, left=np.nan, right=np.nan))
        out.loc[rows.index, "asini_limit_c50"] = val
        out.loc[rows.index, "m2_limit_c50"] = mass_limit(rows["porb"].to_numpy(), val, rows["m1"].to_numpy())
    return out
