"""Calibration of the detection threshold on simulated single (non-binary) stars.

:func:`simulated_sampling` draws a Kepler-like segment sampling and
per-segment errors; :func:`simulated_false_alarm_rate` puts white Gaussian
delays on a sampling and counts how often the search of
:mod:`phasemod.detection.search` flags them (the numbers quoted in
:mod:`phasemod.detection.classification` come from here).  This is the false
alarm rate *of the detection statistic*; the false alarms of a whole survey
against its simulated truth are scored by
:func:`phasemod.validation.summaries.single_star_false_alarms`.
:func:`near_limit_asini` sizes an injected orbit to a chosen S/N on a real
(or simulated) star's own delays, for a calibration population of binaries
near the detection limit.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from phasemod.detection.classification import classify, spurious_list
from phasemod.detection.config import DetectConfig
from phasemod.detection.limits import asini_limits
from phasemod.detection.search import DelaySearch, mean_delays, segment_length_of

__all__ = ["simulated_sampling", "simulated_false_alarm_rate", "near_limit_asini"]


def simulated_sampling(rng, span=1470.0, segment_length=10.0, missing=0.03, err=2.0, err_scatter=0.3):
    """Segment times and errors of a simulated Kepler-like time-delay curve.

    Parameters
    ----------
    rng : numpy.random.Generator
    span : float
        Data length [d] (Kepler: ~1470 d, i.e. 147 ten-day segments).
    segment_length : float
        Delta t [d].
    missing : float
        Fraction of segments dropped at random (data gaps).
    err : float
        Median 1-sigma delay error [s].
    err_scatter : float
        Log-normal scatter (natural log) of the per-segment errors.

    Returns
    -------
    time, tau_err : numpy.ndarray
        Segment mean times [d] (mid-points jittered by up to 0.5 d, as the
        mean time of a segment's points is) and errors [s].
    """
    n = int(round(span / segment_length))
    mids = segment_length * (np.arange(n) + 0.5) + rng.uniform(-0.5, 0.5, n)
    keep = rng.random(n) >= missing
    keep[[0, -1]] = True  # keep the span
    t = mids[keep]
    return t, err * np.exp(err_scatter * rng.standard_normal(t.size))


def simulated_false_alarm_rate(
    time, tau_err, segment_length, config=None, n_trials=1000, rng=None, chunk=500
) -> dict:
    """Fraction of simulated single stars (white Gaussian delays) that the search flags.

    Each trial is a curve of white Gaussian delays with the given errors;
    the flags are those of :meth:`phasemod.detection.search.DelaySearch.evaluate`
    on the mean curve alone (the per-mode consistency check of
    :func:`phasemod.detection.classification.classify` needs per-mode delays
    and is not part of it).

    Parameters
    ----------
    time, tau_err : array_like
        The sampling [d] and per-segment errors [s] to simulate on.
    segment_length : float
        Delta t [d].
    config : phasemod.detection.config.DetectConfig or dict, optional
    n_trials : int
        Simulated curves.
    rng : numpy.random.Generator, optional
        Default ``numpy.random.default_rng(0)``.
    chunk : int
        Curves per vectorised batch (memory ~ chunk x frequencies x 8 bytes x 3).

    Returns
    -------
    dict
        ``binary``, ``long_period_candidate``, ``flagged`` (rates), ``n_trials``,
        ``snr`` (the max S/N of every trial, for quantiles) and
        ``curvature_fap`` (every trial's curvature probability).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    search = DelaySearch(time, tau_err, segment_length, config)
    status, snr, cfap = [], [], []
    for start in range(0, n_trials, chunk):
        b = min(chunk, n_trials - start)
        y = search.tau_err[:, None] * rng.standard_normal((search.n, b))
        out = search.evaluate(y)
        status.append(out["status"])
        snr.append(out["snr"])
        cfap.append(out["curvature_fap"])
    status = np.concatenate(status)
    return {
        "n_trials": int(n_trials),
        "binary": float(np.mean(status == "binary")),
        "long_period_candidate": float(np.mean(status == "long_period_candidate")),
        "flagged": float(np.mean(status != "not_detected")),
        "snr": np.concatenate(snr),
        "curvature_fap": np.concatenate(cfap),
    }


def near_limit_asini(delays, porb, snr, config=None, detection=None, segment_length=None, n_phase=16) -> np.ndarray:
    """The a1 sin i / c [s] of circular orbits whose time-delay peak has S/N ``snr`` on this star.

    The amplitude at which the median circular orbit (over orbital phase)
    reaches ``snr`` times the noise of the star's own time-delay spectrum,
    with the segment smearing and the search's sampling of the star's
    delays (:func:`phasemod.detection.limits.asini_limits` at a threshold of
    ``snr``).  It is the detection limit scaled to another S/N: drawing
    ``snr`` from 4-10 puts a calibration binary near the limit by
    construction, whatever the star's noise.

    Parameters
    ----------
    delays : pandas.DataFrame
        The star's time-delay table without an orbit (effective errors in ``tau_err``).
    porb : array_like
        Orbital periods [d].
    snr : float or array_like
        Wanted S/N of the peak (one per period, or one for all); must exceed sqrt(2/pi).
    config : DetectConfig or dict, optional
        Detection settings (the search's frequency grid).
    detection : dict, optional
        The star's :func:`~phasemod.detection.classification.classify` row (its noise level and
        prewhitened frequencies); computed if not given.
    segment_length : float, optional
        Delta t [d]; from the table if not given.
    n_phase : int
        Orbital phases per period.

    Returns
    -------
    numpy.ndarray
        a1 sin i / c [s] per period; ``inf`` where the orbit leaves no trace (P = Delta t).
    """
    cfg = DetectConfig.from_any(config)
    porb = np.atleast_1d(np.asarray(porb, dtype=float))
    snr = np.broadcast_to(np.asarray(snr, dtype=float), porb.shape)
    if detection is None:
        detection = classify(delays, cfg, segment_length=segment_length)
    t, _, e = mean_delays(delays)
    seg = float(segment_length) if segment_length is not None else segment_length_of(delays)
    out = np.empty(porb.size)
    for i, (p, x) in enumerate(zip(porb, snr)):
        search = DelaySearch(t, e, seg, replace(cfg, snr_threshold=float(x)), prewhiten=spurious_list(detection))
        out[i] = asini_limits(search, float(detection["noise"]), 1.0, [p], n_phase)["asini_limit_peak"][0]
    return out
