"""Synthetic survey catalogues with known answers, for testing the population statistics.

:func:`synthetic_survey` writes, without any light curve, the four catalogues
the population rule reads (``targets``, ``candidates``, ``completeness``,
``detection_limits``) for a survey whose truth is known:

* every target has its own detection threshold a_thr [s] (log-uniform in
  ``threshold_range``) and a completeness of circular orbits that is a
  logistic function of log(a1 sin i / c / a_thr(P)), with a_thr(P) rising at
  short periods (segment smearing) and beyond the data span (too few
  cycles): :func:`true_completeness`; an eccentric orbit is found as a
  circular one of a1 sin i / c times its first harmonic xi_1(e, varpi)
  (:func:`true_detection_probability`);
* its injection-recovery table is that function at the centres of a
  (P, a1 sin i / c) grid like the survey's own (``completeness`` settings),
  averaged over injected eccentricities uniform on ``injected_e`` and
  uniform varpi (as the survey's injections draw them); its detection limits
  are those of circular orbits (the 50 per cent point);
* with probability ``fraction`` a target has a companion: P log-uniform over
  ``porb_range``, m2 from ``m2_prior`` over ``m2_range``, isotropic
  inclination, e uniform on ``e_range``, varpi uniform; it is detected with
  probability :func:`true_detection_probability` at its (P, a1 sin i / c, e,
  varpi) (the continuous function, not the grid);
* a detected binary's catalogue row has P, a1 sin i / c and e scattered by
  their relative errors ``rel_error`` (and q for a ``pb2_fraction`` of them).

:func:`true_fraction` is the fraction a bin should return.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from phasemod import orbit
from phasemod.population.eccentricity import eccentricity_nodes, first_harmonic
from phasemod.population.geometry import asini_of_masses
from phasemod.seeding import target_rng

__all__ = ["SyntheticSurvey", "true_completeness", "true_detection_probability", "synthetic_survey",
           "true_fraction"]

#: The injection grid of the synthetic targets (as the completeness defaults: 12 x 10 cells).
GRID_PORB = (10.0, 3000.0, 12)
GRID_ASINI_FACTORS = (0.25, 25.0, 10)


def true_completeness(porb, asini, threshold, segment_days=10.0, span_days=1450.0, width=0.35):
    """Completeness of a synthetic target: a logistic in ln(a1 sin i / c / a_thr(P)).

    ``a_thr(P) = threshold * (1 + (2.5 segment / P)^4 + (P / span)^2)``.

    Parameters
    ----------
    porb, asini : array_like
        Period [d] and a1 sin i / c [s].
    threshold : float
        The target's threshold a1 sin i / c [s] at the best periods.
    segment_days, span_days : float
        Segment length and data span [d].
    width : float
        Width of the logistic in ln(a1 sin i / c).
    """
    porb, asini = np.asarray(porb, float), np.asarray(asini, float)
    a_thr = threshold * (1.0 + (2.5 * segment_days / porb) ** 4 + (porb / span_days) ** 2)
    x = (np.log(np.maximum(asini, 1e-300)) - np.log(a_thr)) / width
    return 1.0 / (1.0 + np.exp(-x))


def true_detection_probability(porb, asini, e, varpi, threshold):
    """Detection probability of a synthetic target's orbit: :func:`true_completeness` at a1 sin i / c x xi_1(e, varpi).

    Parameters
    ----------
    porb, asini : array_like
        Period [d] and a1 sin i / c [s].
    e, varpi : array_like
        Eccentricity and argument of periastron [rad].
    threshold : array_like
        The target's threshold [s].
    """
    porb, asini, e, varpi, threshold = np.broadcast_arrays(*(np.asarray(x, float) for x in (porb, asini, e, varpi,
                                                                                            threshold)))
    xi = np.array([orbit.fourier_coefficients(ee, vv, n_max=1)[0][0] for ee, vv in zip(e.ravel(), varpi.ravel())])
    return true_completeness(porb, asini * xi.reshape(porb.shape), threshold)


@dataclass
class SyntheticSurvey:
    """Catalogues of a synthetic survey and its truth.

    Attributes
    ----------
    targets, candidates, completeness, limits : pandas.DataFrame
        As the survey's catalogues (the columns the population rule reads).
    truth : pandas.DataFrame
        One row per target: ``target``, ``threshold`` [s], ``has_companion``,
        ``porb``, ``m2``, ``cos_i``, ``asini``, ``e``, ``varpi`` [rad], ``detected``.
    fraction : float
        The binary fraction drawn from.
    porb_range, m2_range : tuple
        Ranges the companions were drawn over.
    m2_prior : str
    injected_eccentricity : dict
        The injections' eccentricity distribution (``completeness.eccentricity``).
    """

    targets: pd.DataFrame
    candidates: pd.DataFrame
    completeness: pd.DataFrame
    limits: pd.DataFrame
    truth: pd.DataFrame
    fraction: float
    porb_range: tuple
    m2_range: tuple
    m2_prior: str
    injected_eccentricity: dict


def _grid_rows(ids, thresholds, injected):
    """The injection-recovery rows of every target (the true completeness at the cell centres, e-averaged)."""
    n_p, n_a = GRID_PORB[2], GRID_ASINI_FACTORS[2]
    p_edges = np.geomspace(GRID_PORB[0], GRID_PORB[1], n_p + 1)
    f_edges = np.geomspace(GRID_ASINI_FACTORS[0], GRID_ASINI_FACTORS[1], n_a + 1)
    p_c, f_c = np.sqrt(p_edges[:-1] * p_edges[1:]), np.sqrt(f_edges[:-1] * f_edges[1:])
    thr = np.repeat(thresholds, n_p * n_a)
    porb = np.tile(np.repeat(p_c, n_a), len(ids))
    asini = np.tile(np.tile(f_c, n_p), len(ids)) * thr
    xi = first_harmonic(eccentricity_nodes(injected)).ravel()  # injected e x uniform varpi
    frac = np.zeros(porb.size)
    for x in xi:
        frac += true_completeness(porb, asini * x, thr)
    frac /= xi.size
    return pd.DataFrame({
        "target": np.repeat(np.asarray(ids, dtype=object), n_p * n_a),
        "porb_lo": np.tile(np.repeat(p_edges[:-1], n_a), len(ids)), "porb_hi": np.tile(np.repeat(p_edges[1:], n_a), len(ids)),
        "porb": porb, "asini_lo": np.tile(np.tile(f_edges[:-1], n_p), len(ids)) * thr,
        "asini_hi": np.tile(np.tile(f_edges[1:], n_p), len(ids)) * thr, "asini": asini,
        "n_injected": 1000, "n_recovered": np.round(frac * 1000).astype(int), "fraction": frac, "fraction_err": 0.0,
    })


def synthetic_survey(n_targets: int, fraction: float, seed: int = 0, porb_range=(10.0, 3000.0),
                     m2_range=(0.0125, 2.0), m2_prior: str = "log_uniform", m1: float = 1.8,
                     threshold_range=(2.0, 40.0), rel_error: float = 0.02, pb2_fraction: float = 0.0,
                     n_unsearched: int = 0, layout_seed: int | None = None, e_range=(0.0, 0.8),
                     injected_e=(0.0, 0.8), long_period_beyond: float | None = None) -> SyntheticSurvey:
    """Draw a synthetic survey of ``n_targets`` searched targets (plus ``n_unsearched`` unsuitable ones).

    Parameters
    ----------
    n_targets : int
        Searched targets.
    fraction : float
        Probability that a target has a companion (in ``porb_range`` x ``m2_range``).
    seed : int
        Seeds the companions and the measurement errors.
    porb_range : tuple
        Periods [d] of the companions (log-uniform).
    m2_range : tuple
        Companion masses [Msun].
    m2_prior : {"log_uniform", "uniform"}
        Distribution of m2.
    m1 : float
        Primary mass [Msun] of every target.
    threshold_range : tuple
        Range of the targets' thresholds [s] (log-uniform).
    rel_error : float
        Relative 1-sigma error of the catalogue's P, a1 sin i / c (and absolute of e).
    pb2_fraction : float
        Fraction of detected binaries that are PB2 with a measured q (error ``rel_error``).
    n_unsearched : int
        Extra targets with status ``unsuitable`` (they must count nowhere).
    layout_seed : int, optional
        Seeds the targets' thresholds (default: ``seed``); the same
        ``layout_seed`` with other ``seed`` values redraws the companions
        around the same targets (the same completeness tables).
    e_range : tuple
        Eccentricities of the companions (uniform).
    injected_e : tuple
        Eccentricities of the injections (uniform) that the completeness grid averages over.
    long_period_beyond : float, optional
        Detected companions with a true P [d] above this become ``long_period_candidate``
        targets without a candidate row (as the survey leaves them with ``fit.include_long_period: false``).
    """
    n = int(n_targets)
    ids = np.array([f"syn{i:05d}" for i in range(n)], dtype=object)
    layout = target_rng(seed if layout_seed is None else layout_seed, "", "synthetic_layout")
    rng = target_rng(seed, "", "synthetic_population")
    thr = np.exp(layout.uniform(*np.log(threshold_range), n))
    has = rng.uniform(size=n) < fraction
    porb = np.exp(rng.uniform(*np.log(porb_range), n))
    m2 = np.exp(rng.uniform(*np.log(m2_range), n)) if m2_prior == "log_uniform" else rng.uniform(*m2_range, n)
    cos_i = rng.uniform(size=n)
    asini = asini_of_masses(porb, m1, m2, np.sqrt(1.0 - cos_i**2))
    e = rng.uniform(*e_range, n)
    varpi = rng.uniform(0.0, 2.0 * np.pi, n)
    detected = has & (rng.uniform(size=n) < true_detection_probability(porb, asini, e, varpi, thr))
    truth = pd.DataFrame({"target": ids, "threshold": thr, "has_companion": has, "porb": porb, "m2": m2,
                          "cos_i": cos_i, "asini": asini, "e": e, "varpi": varpi, "detected": detected})
    p_grid = np.geomspace(10.0, 3000.0, 40)
    a50 = thr[:, None] * (1.0 + (25.0 / p_grid) ** 4 + (p_grid / 1450.0) ** 2)  # 50 per cent completeness
    limits = pd.DataFrame({"target": np.repeat(ids, p_grid.size), "porb": np.tile(p_grid, n), "asini_limit": a50.ravel()})
    lpc = detected & (porb > long_period_beyond) if long_period_beyond is not None else np.zeros(n, dtype=bool)
    k = np.flatnonzero(detected & ~lpc)
    cands = pd.DataFrame({"target": ids[k]})
    for name, value, err in (("porb", porb[k], rel_error * porb[k]), ("asini", asini[k], rel_error * asini[k]),
                             ("e", e[k], np.full(k.size, rel_error))):
        obs = value + err * rng.standard_normal(k.size)
        cands[name] = np.clip(obs, 0.0, 0.99) if name == "e" else np.abs(obs)
        cands[f"{name}_err_minus"] = err
        cands[f"{name}_err_plus"] = err
    pb2 = rng.uniform(size=k.size) < pb2_fraction
    q = m2[k] / m1
    cands["q"] = np.where(pb2, np.abs(q + rel_error * q * rng.standard_normal(k.size)), np.nan)
    cands["q_err_minus"] = cands["q_err_plus"] = np.where(pb2, rel_error * q, np.nan)
    cands["mass_function"] = orbit.mass_function(cands["porb"].to_numpy(), cands["asini"].to_numpy())
    cands["m2_min"] = orbit.min_companion_mass(cands["mass_function"].to_numpy(), m1) if k.size else []
    cands["m1"] = m1
    cands["pulsators"] = np.where(pb2, 2, 1)
    cands["converged"] = True
    status = np.where(lpc, "long_period_candidate", np.where(detected, "binary", "not_detected"))
    targets = pd.DataFrame({"target": ids, "status": status, "m1": m1,
                            "segment_days": 10.0, "n_segments": 145})
    if n_unsearched:
        extra = pd.DataFrame({"target": [f"uns{i:05d}" for i in range(n_unsearched)], "status": "unsuitable",
                              "m1": m1, "segment_days": np.nan, "n_segments": 0})
        targets = pd.concat([targets, extra], ignore_index=True)
    injected = {"distribution": "uniform", "low": float(injected_e[0]), "high": float(injected_e[1])}
    return SyntheticSurvey(targets, cands, _grid_rows(ids, thr, injected), limits, truth, fraction,
                           tuple(porb_range), tuple(m2_range), m2_prior, injected)


def _share(lo, hi, rng_lo, rng_hi, log):
    lo, hi = max(lo, rng_lo), min(hi, rng_hi)
    if hi <= lo:
        return 0.0
    if log:
        return (np.log(hi) - np.log(lo)) / (np.log(rng_hi) - np.log(rng_lo))
    return (hi - lo) / (rng_hi - rng_lo)


def true_fraction(survey: SyntheticSurvey, porb_lo, porb_hi, m2_lo, m2_hi) -> float:
    """The fraction of targets with a companion of P in [porb_lo, porb_hi) and m2 in [m2_lo, m2_hi) (expected)."""
    return survey.fraction * _share(porb_lo, porb_hi, *survey.porb_range, True) * _share(
        m2_lo, m2_hi, *survey.m2_range, survey.m2_prior == "log_uniform")
