"""The survey's population tables: binary fractions, the sample's completeness, the systems and their distributions.

:func:`population_tables` turns the catalogues of a finished survey
(``targets``, ``candidates``, ``completeness``, ``detection_limits``; the
chain files where they exist) into the tables of :mod:`phasemod.population.columns`:

* ``fraction_period`` / ``fraction_mass``: the completeness-corrected binary
  fraction per period bin (companions of m2 in ``m2_range``) and per
  companion-mass bin (periods over the whole period range), with its
  posterior (:mod:`phasemod.population.fraction`): each searched target's
  completeness is averaged over the bin (log-uniform periods, the ``m2_prior``,
  isotropic inclinations) for its own m1, and the candidates' bins are drawn
  from their posteriors and isotropic inclinations (:mod:`phasemod.population.draws`);
* ``survey_completeness``: the whole sample's completeness against period and
  against companion mass (mean and spread over the targets);
* ``systems``: one row per candidate with f(M), m2 (and q) over isotropic
  inclinations or from the measured q of a PB2, and its completeness weight;
* ``histograms``: the distributions of P, e, f(M) and q, with Poisson errors,
  the spread over the posterior draws and the completeness-weighted counts;
* ``summary``: counts by status and the headline numbers.

Searched targets are those with status ``binary``, ``long_period_candidate``
or ``not_detected``; ``unsuitable`` and ``failed`` ones were not searched and
count nowhere.  A candidate is a ``binary`` or ``long_period_candidate``
target with a row in ``candidates``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from phasemod import orbit
from phasemod.config import defaults
from phasemod.population.columns import (
    FRACTION_COLUMNS,
    HISTOGRAM_COLUMNS,
    SUMMARY_COLUMNS,
    SURVEY_COMPLETENESS_COLUMNS,
    SYSTEM_COLUMNS,
)
from phasemod.population.config import PopulationConfig
from phasemod.population.draws import draw_catalogue
from phasemod.population.eccentricity import EccentricCompleteness
from phasemod.population.fraction import fraction_posterior, summarise_posterior
from phasemod.population.joint import bin_weights, joint_fraction_samples, summarise_samples
from phasemod.population.sensitivity import cell_nodes, cell_points, completeness_functions, mean_completeness
from phasemod.seeding import target_rng

__all__ = ["SEARCHED", "DETECTED", "Sample", "sample", "completeness_matrix", "fraction_table", "bin_prior_mass",
           "joint_fraction_table", "total_fraction",
           "long_period_row", "ep_completeness",
           "survey_completeness", "systems_table", "histograms", "summary_table", "population_tables"]

#: Statuses of targets that were searched for an orbit.
SEARCHED = ("binary", "long_period_candidate", "not_detected")
#: Statuses of targets whose candidate row counts as a detection.
DETECTED = ("binary", "long_period_candidate")
#: The injections' eccentricity distribution where the survey's settings are not given (the schema default).
INJECTED_ECCENTRICITY = defaults("completeness")["eccentricity"]
#: Status values listed in the summary, in order.
STATUSES = ("binary", "long_period_candidate", "not_detected", "unsuitable", "failed")


class Sample:
    """The searched targets with their completeness functions and m1, and the candidates counted.

    Attributes
    ----------
    targets : list of str
        Searched targets that have a completeness (the denominator).
    m1 : numpy.ndarray
        Their primary masses [Msun].
    functions : dict
        ``{target: completeness function}``.
    candidates : pandas.DataFrame
        Candidate rows of DETECTED targets (converged only if configured).
    counted : set of str
        Candidates that are among ``targets``.
    n_searched_without_completeness : int
        Searched targets left out for want of injections and limits.
    """

    def __init__(self, targets, m1, functions, candidates, counted, n_without):
        self.targets, self.m1, self.functions = targets, m1, functions
        self.candidates, self.counted = candidates, counted
        self.n_searched_without_completeness = n_without
        self.index = {t: i for i, t in enumerate(targets)}


def _m1_of(targets: pd.DataFrame, default_m1: float) -> dict:
    out = {}
    if "m1" in targets:
        for t, m in zip(targets["target"], targets["m1"]):
            m = float(m) if m is not None and pd.notna(m) else np.nan
            out[t] = m if np.isfinite(m) and m > 0 else default_m1
    return out


def sample(targets: pd.DataFrame, candidates: pd.DataFrame, completeness: pd.DataFrame, limits: pd.DataFrame,
           cfg: PopulationConfig, default_m1: float = 1.8, injected_eccentricity: dict | None = None) -> Sample:
    """Select the searched targets, their completeness functions and m1, and the candidates to count.

    Each target's completeness is an :class:`~phasemod.population.eccentricity.EccentricCompleteness`:
    its injection grid (whose eccentricities were drawn from ``injected_eccentricity``, the
    ``completeness.eccentricity`` setting; default: the schema's) or its circular detection limits,
    taking e, and averaging over ``cfg.eccentricity`` (None: the injected distribution) where e is unknown.
    """
    injected = injected_eccentricity if injected_eccentricity is not None else INJECTED_ECCENTRICITY
    status = targets.set_index("target")["status"] if len(targets) else pd.Series(dtype=str)
    searched = [t for t in targets["target"]] if len(targets) else []
    searched = [t for t in searched if status.get(t) in SEARCHED]
    functions = {t: EccentricCompleteness(f, injected, cfg.eccentricity, cfg.n_ecc)
                 for t, f in completeness_functions(searched, completeness, limits).items()}
    kept = [t for t in searched if t in functions]
    m1_map = _m1_of(targets, default_m1)
    m1 = np.array([m1_map.get(t, default_m1) for t in kept], dtype=float)
    cands = candidates if len(candidates) and "target" in candidates else pd.DataFrame({"target": pd.Series(dtype=str)})
    detected = [t for t, st in status.items() if st in DETECTED]
    cands = cands[cands["target"].isin(detected)]
    if cfg.converged_only and "converged" in cands:
        cands = cands[cands["converged"].fillna(False).astype(bool)]
    cands = cands.drop_duplicates("target").reset_index(drop=True)
    counted = set(cands["target"]) & set(kept)
    return Sample(kept, m1, {t: functions[t] for t in kept}, cands, counted, len(searched) - len(kept))


def _m2_nodes(lo, hi, cfg):
    return cell_nodes(lo, hi, cfg.n_sub, log=cfg.m2_prior == "log_uniform")


def period_cells(cfg: PopulationConfig):
    """(period nodes, m2 nodes) of each period bin (m2 over ``m2_range``)."""
    edges = np.asarray(cfg.porb_bins, float)
    m_nodes = _m2_nodes(*cfg.m2_range, cfg)
    return [(cell_nodes(lo, hi, cfg.n_sub), m_nodes) for lo, hi in zip(edges[:-1], edges[1:])]


def mass_cells(cfg: PopulationConfig):
    """(period nodes, m2 nodes) of each mass bin (periods over every period bin)."""
    p_edges = np.asarray(cfg.porb_bins, float)
    p_nodes = np.concatenate([cell_nodes(lo, hi, cfg.n_sub) for lo, hi in zip(p_edges[:-1], p_edges[1:])])
    edges = np.asarray(cfg.m2_bins, float)
    return [(p_nodes, _m2_nodes(lo, hi, cfg)) for lo, hi in zip(edges[:-1], edges[1:])]


def completeness_matrix(smp: Sample, cells, n_cosi: int) -> np.ndarray:
    """Bin-averaged completeness of every target of ``smp`` in every cell, shape (n_targets, n_cells)."""
    out = np.zeros((len(smp.targets), len(cells)))
    points = {}  # the nodes depend on m1 alone
    for i, t in enumerate(smp.targets):
        m1 = float(smp.m1[i])
        if m1 not in points:
            points[m1] = cell_points(m1, cells, n_cosi)
        out[i] = mean_completeness(smp.functions[t], m1, cells, n_cosi, points=points[m1])
    return out


def _bin_of(x, edges):
    """Bin index of each value (-1 outside the edges)."""
    k = np.searchsorted(edges, x, side="right") - 1
    return np.where((x >= edges[0]) & (x < edges[-1]) & np.isfinite(x), k, -1)


def fraction_table(smp: Sample, cmat: np.ndarray, draws: pd.DataFrame, medians: pd.DataFrame, axis: str,
                   cfg: PopulationConfig) -> pd.DataFrame:
    """The binary fraction of every bin of one axis (``"porb"`` or ``"m2"``), one row per bin.

    Parameters
    ----------
    smp : Sample
    cmat : numpy.ndarray
        :func:`completeness_matrix` of the axis's cells.
    draws : pandas.DataFrame
        :func:`phasemod.population.draws.draw_catalogue` of the counted candidates.
    medians : pandas.DataFrame
        One row per counted candidate: ``target``, ``porb``, ``m2`` (medians).
    axis : {"porb", "m2"}
    cfg : PopulationConfig
    """
    p_edges, m_edges = np.asarray(cfg.porb_bins, float), np.asarray(cfg.m2_bins, float)
    if axis == "porb":
        edges, other, other_edges = p_edges, "m2", np.asarray(cfg.m2_range, float)
        rows_lo_hi = [(lo, hi, cfg.m2_range[0], cfg.m2_range[1]) for lo, hi in zip(edges[:-1], edges[1:])]
    else:
        edges, other, other_edges = m_edges, "porb", p_edges[[0, -1]]
        rows_lo_hi = [(p_edges[0], p_edges[-1], lo, hi) for lo, hi in zip(edges[:-1], edges[1:])]
    n_t, n_bins = len(smp.targets), len(edges) - 1
    n_draws = int(draws["draw"].max()) + 1 if len(draws) else 1
    detected = np.zeros((n_bins, n_draws, n_t), dtype=bool)
    if len(draws):
        idx = draws["target"].map(smp.index).to_numpy()
        inside = _bin_of(draws[other].to_numpy(float), other_edges) == 0
        k = _bin_of(draws[axis].to_numpy(float), edges)
        ok = inside & (k >= 0)
        detected[k[ok], draws["draw"].to_numpy()[ok], idx[ok].astype(int)] = True
    point = np.zeros(n_bins, dtype=int)
    if len(medians):
        inside = _bin_of(medians[other].to_numpy(float), other_edges) == 0
        k = _bin_of(medians[axis].to_numpy(float), edges)
        np.add.at(point, k[inside & (k >= 0)], 1)
    rows = []
    for b, (plo, phi, mlo, mhi) in enumerate(rows_lo_hi):
        c = cmat[:, b].copy() if n_t else np.zeros(0)
        det_any = detected[b].any(axis=0)
        floored = det_any & (c < cfg.min_completeness)
        c[floored] = cfg.min_completeness
        counts = detected[b].sum(axis=1)
        post = summarise_posterior(fraction_posterior(c, detected[b]))
        rows.append({
            "porb_lo": plo, "porb_hi": phi, "m2_lo": mlo, "m2_hi": mhi,
            "n_targets": n_t, "n_detected": int(point[b]),
            "n_detected_mean": float(counts.mean()), "n_detected_std": float(counts.std()),
            "completeness_mean": float(c.mean()) if n_t else np.nan, "n_effective": float(c.sum()),
            "fraction_raw": point[b] / n_t if n_t else np.nan, **post, "n_floored": int(floored.sum()),
            "kind": "corrected",
        })
    return pd.DataFrame(rows, columns=list(FRACTION_COLUMNS))


def bin_prior_mass(edges, log: bool) -> np.ndarray:
    """Prior probability of each bin under a log-uniform (``log``) or uniform prior over the edges' range."""
    edges = np.asarray(edges, float)
    x = np.log(edges) if log else edges
    return np.diff(x) / (x[-1] - x[0])


def joint_fraction_table(smp: Sample, cmat: np.ndarray, draws: pd.DataFrame, medians: pd.DataFrame, axis: str,
                         cfg: PopulationConfig, seed: int = 0, per_bin: pd.DataFrame | None = None) -> pd.DataFrame:
    """The binary fractions of every bin of one axis inferred together (:mod:`phasemod.population.joint`).

    Same inputs and columns as :func:`fraction_table`, ``kind`` = ``joint``.  Against m2 the
    candidates' inclinations are then deconvolved by the population (the per-bin rows keep the
    isotropic-prior weights of each candidate); the prior mass of each bin is that of the draws:
    ``m2_prior`` over the m2 bins' range, log-uniform periods over the period bins'.  ``per_bin``:
    :func:`fraction_table` of the same inputs where the caller has it (its counts are reused).
    """
    if per_bin is None:
        per_bin = fraction_table(smp, cmat, draws, medians, axis, cfg)
    p_edges, m_edges = np.asarray(cfg.porb_bins, float), np.asarray(cfg.m2_bins, float)
    if axis == "porb":
        edges, other, other_edges, log = p_edges, "m2", np.asarray(cfg.m2_range, float), True
    else:
        edges, other, other_edges, log = m_edges, "porb", p_edges[[0, -1]], cfg.m2_prior == "log_uniform"
    n_t, n_bins = len(smp.targets), len(edges) - 1
    if not n_t:
        return per_bin.assign(kind="joint")
    n_draws = int(draws["draw"].max()) + 1 if len(draws) else 1
    if len(draws):
        idx = draws["target"].map(smp.index)
        keep = idx.notna().to_numpy()
        inside = _bin_of(draws[other].to_numpy(float), other_edges) == 0
        w = bin_weights(draws[axis].to_numpy(float)[keep], idx[keep].to_numpy(int), n_t, edges,
                        bin_prior_mass(edges, log), n_draws, inside=inside[keep])
    else:
        w = np.zeros((n_t, n_bins))
    detected = w.sum(axis=1) > 0
    rng = target_rng(seed, f"joint_{axis}", "population")
    samples = joint_fraction_samples(cmat, w, detected, rng, min_completeness=cfg.min_completeness)
    rows = per_bin.to_dict("records")
    for b, row in enumerate(rows):
        row.update(summarise_samples(samples[:, b]))
        row["kind"] = "joint"
    return pd.DataFrame(rows, columns=list(FRACTION_COLUMNS))


def long_period_row(smp: Sample, targets: pd.DataFrame, span_days: float, min_cycles: float = 1.5) -> dict:
    """The fraction-against-period row of orbits longer than the data: a lower limit.

    A ``long_period_candidate`` target (a peak with fewer than ``detect.min_cycles_binary``
    cycles in the data, i.e. P > span / min_cycles, or curvature) has no period to bin unless it
    was fitted (``fit.include_long_period``).  The row counts every such target among the
    searched targets with a completeness, with every target's completeness taken as 1 (what
    such orbits need is not measured), so its fraction is a lower limit on the fraction of
    targets with a companion of P > span / min_cycles (``porb_lo``); ``kind`` is
    ``lower_limit``.  Fitted ones are also in the period bin of their fit.

    Parameters
    ----------
    smp : Sample
    targets : pandas.DataFrame
        The targets catalogue (``target``, ``status``).
    span_days : float
        The median span of the delays [d].
    min_cycles : float
        ``detect.min_cycles_binary``: the row's lower period edge is ``span_days / min_cycles``.
    """
    status = targets.set_index("target")["status"] if len(targets) else pd.Series(dtype=str)
    detected = np.array([status.get(t) == "long_period_candidate" for t in smp.targets], dtype=bool)
    n_t = len(smp.targets)
    post = summarise_posterior(fraction_posterior(np.ones(n_t), detected)) if n_t else {
        k: np.nan for k in ("fraction", "fraction_err_minus", "fraction_err_plus", "fraction_mode", "fraction_upper95")}
    n = int(detected.sum())
    return {"porb_lo": span_days / min_cycles, "porb_hi": np.inf, "m2_lo": np.nan, "m2_hi": np.nan, "n_targets": n_t,
            "n_detected": n, "n_detected_mean": float(n), "n_detected_std": 0.0, "completeness_mean": np.nan,
            "n_effective": np.nan, "fraction_raw": n / n_t if n_t else np.nan, **post, "n_floored": 0,
            "kind": "lower_limit"}


#: Eccentricities of the e-P diagram's completeness map (axis porb_e of survey_completeness).
EP_ECCENTRICITIES = np.round(np.r_[np.arange(0.0, 0.91, 0.1), 0.95], 2)


def _row(axis, col, porb=np.nan, m2=np.nan, e=np.nan):
    q = np.percentile(col, [15.9, 50, 84.1]) if col.size else [np.nan] * 3
    return {"axis": axis, "porb": porb, "m2": m2, "e": e,
            "completeness_mean": float(col.mean()) if col.size else np.nan,
            "completeness_p16": q[0], "completeness_p50": q[1], "completeness_p84": q[2], "n_targets": int(col.size)}


def ep_completeness(smp: Sample, cfg: PopulationConfig, periods, eccentricities=EP_ECCENTRICITIES) -> np.ndarray:
    """Each target's completeness at every (P, e) for companions of m2 in ``m2_range`` (isotropic).

    Returns
    -------
    numpy.ndarray, shape (n_targets, len(periods), len(eccentricities))
    """
    # a figure's quadrature: half the m2 and a third of the cos i nodes of the bins'
    m_nodes = cell_nodes(*cfg.m2_range, max(2, cfg.n_sub // 2), log=cfg.m2_prior == "log_uniform")
    cells = [(np.array([p]), m_nodes) for p in periods]
    n_cosi = max(4, cfg.n_cosi // 3)
    ecc = np.asarray(eccentricities, float)
    out = np.zeros((len(smp.targets), len(periods), ecc.size))
    points = {}
    for i, t in enumerate(smp.targets):
        m1 = float(smp.m1[i])
        if m1 not in points:
            porb, asini, sizes = cell_points(m1, cells, n_cosi)
            points[m1] = (np.tile(porb, ecc.size), np.tile(asini, ecc.size), np.repeat(ecc, porb.size), sizes[0])
        porb, asini, e, size = points[m1]  # every period cell has the same number of nodes
        values = smp.functions[t](porb, asini, e).reshape(ecc.size, len(periods), size)
        out[i] = values.mean(axis=2).T
    return out


def survey_completeness(smp: Sample, cfg: PopulationConfig, n_points: int = 30, n_ep: int = 20) -> pd.DataFrame:
    """The sample's completeness against period (m2 over m2_range), against m2 (periods over the bins), over (P, e).

    The axes porb and m2 average over the assumed eccentricities (``population.eccentricity``);
    axis porb_e gives it at each e of :data:`EP_ECCENTRICITIES` on ``n_ep`` periods (the e-P
    diagram's boundary).
    """
    p_edges, m_edges = np.asarray(cfg.porb_bins, float), np.asarray(cfg.m2_bins, float)
    periods = np.geomspace(p_edges[0], p_edges[-1], n_points)
    masses = np.geomspace(m_edges[0], m_edges[-1], n_points)
    m_nodes = _m2_nodes(*cfg.m2_range, cfg)
    p_edges_all = np.asarray(cfg.porb_bins, float)
    p_nodes = np.concatenate([cell_nodes(lo, hi, max(2, cfg.n_sub // 2)) for lo, hi in zip(p_edges_all[:-1], p_edges_all[1:])])
    cells = [(np.array([p]), m_nodes) for p in periods] + [(p_nodes, np.array([m])) for m in masses]
    cm = completeness_matrix(smp, cells, cfg.n_cosi)
    rows = [_row("porb", cm[:, j], porb=p) for j, p in enumerate(periods)]
    rows += [_row("m2", cm[:, len(periods) + j], m2=m) for j, m in enumerate(masses)]
    ep_periods = np.geomspace(p_edges[0], p_edges[-1], n_ep)
    ep = ep_completeness(smp, cfg, ep_periods)
    rows += [_row("porb_e", ep[:, j, k], porb=p, e=e) for j, p in enumerate(ep_periods)
             for k, e in enumerate(EP_ECCENTRICITIES)]
    return pd.DataFrame(rows, columns=list(SURVEY_COMPLETENESS_COLUMNS))


def _quantiles(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not x.size:
        return np.nan, np.nan, np.nan
    lo, med, hi = np.percentile(x, [15.9, 50, 84.1])
    return med, med - lo, hi - med


def systems_table(smp: Sample, targets: pd.DataFrame, draws: pd.DataFrame, sources: dict) -> pd.DataFrame:
    """One row per candidate: orbit, f(M), m2 and q over the draws, completeness weight."""
    status = targets.set_index("target")["status"] if len(targets) else pd.Series(dtype=str)
    by_target = dict(tuple(draws.groupby("target"))) if len(draws) else {}
    own = {}
    if len(smp.candidates) and smp.targets:  # the sample's mean completeness at each candidate's own orbit
        p, a = smp.candidates["porb"].to_numpy(float), smp.candidates["asini"].to_numpy(float)
        e = smp.candidates["e"].to_numpy(float) if "e" in smp.candidates else np.full(p.size, np.nan)
        total = sum(smp.functions[s](p, a, e) for s in smp.targets) / len(smp.targets)
        own = dict(zip(smp.candidates["target"], total))
    rows = []
    for row in smp.candidates.to_dict("records"):
        t = row["target"]
        d = by_target.get(t)
        out = {"target": t, "status": status.get(t), "pulsators": int(row.get("pulsators", 1) or 1)
               if pd.notna(row.get("pulsators", 1)) else 1}
        for name in ("porb", "asini", "e"):
            out[name] = float(row.get(name, np.nan))
            out[f"{name}_err_minus"] = float(row.get(f"{name}_err_minus", np.nan))
            out[f"{name}_err_plus"] = float(row.get(f"{name}_err_plus", np.nan))
        fm = d["mass_function"].to_numpy() if d is not None else np.array([np.nan])
        m1 = float(d["m1"].iloc[0]) if d is not None else np.nan
        out["mass_function"], out["mass_function_err_minus"], out["mass_function_err_plus"] = _quantiles(fm)
        out["m1"] = m1
        out["m2_min"] = float(np.median(orbit.min_companion_mass(np.maximum(fm[np.isfinite(fm)], 0), m1))) \
            if d is not None and np.isfinite(fm).any() else np.nan
        q_meas = d["q"].to_numpy() if d is not None else np.array([np.nan])
        measured = bool(np.isfinite(q_meas).any())
        out["q_measured"], out["q_measured_err_minus"], out["q_measured_err_plus"] = (
            _quantiles(q_meas) if measured else (np.nan, np.nan, np.nan))
        m2 = d["m2"].to_numpy() if d is not None else np.array([np.nan])
        out["m2"], out["m2_err_minus"], out["m2_err_plus"] = _quantiles(m2)
        out["q"], out["q_err_minus"], out["q_err_plus"] = _quantiles(m2 / m1)
        out["m2_source"] = "q" if measured else "isotropic"
        out["draws_from"] = sources.get(t, "")
        out["completeness_own"] = float(own.get(t, np.nan))
        out["weight"] = 1.0 / out["completeness_own"] if out["completeness_own"] > 0 else np.inf
        conv = row.get("converged", np.nan)
        out["converged"] = bool(conv) if conv is not None and pd.notna(conv) else False
        out["counted"] = t in smp.counted
        rows.append(out)
    frame = pd.DataFrame(rows, columns=list(SYSTEM_COLUMNS))
    return frame.astype({"pulsators": int, "converged": bool, "counted": bool})


#: Histogram bins of each quantity (porb, mass_function: log-spaced).
HISTOGRAM_BINS = {
    "porb": None,  # the period bins
    "e": np.linspace(0.0, 1.0, 11),
    "mass_function": np.geomspace(1e-7, 10.0, 17),
    "q_measured": np.linspace(0.0, 1.6, 9),
    "q_min": np.linspace(0.0, 1.6, 9),
    "q": np.linspace(0.0, 1.6, 9),
}


def _poisson_interval(n):
    n = np.asarray(n, float)
    lo = np.where(n > 0, stats.chi2.ppf(0.159, 2 * n) / 2, 0.0)
    hi = stats.chi2.ppf(0.841, 2 * n + 2) / 2
    return n - lo, hi - n


def histograms(systems: pd.DataFrame, draws: pd.DataFrame, cfg: PopulationConfig) -> pd.DataFrame:
    """Distributions of P, e, f(M) and q of the counted candidates (long form)."""
    counted = systems[systems["counted"]] if len(systems) else systems
    d = draws[draws["target"].isin(set(counted["target"]))] if len(draws) else draws
    n_draws = int(d["draw"].max()) + 1 if len(d) else 1
    rows = []
    for quantity, edges in HISTOGRAM_BINS.items():
        edges = np.asarray(cfg.porb_bins, float) if edges is None else edges
        if quantity == "q_min":
            values = (counted["m2_min"] / counted["m1"]).to_numpy(float)
            dv = None
        elif quantity == "q_measured":
            values = counted["q_measured"].to_numpy(float)
            dv = d["q"].to_numpy(float) if len(d) else np.zeros(0)
        elif quantity == "q":
            values = counted["q"].to_numpy(float)
            dv = (d["m2"] / d["m1"]).to_numpy(float) if len(d) else np.zeros(0)
        else:
            values = counted[quantity].to_numpy(float)
            dv = d[quantity].to_numpy(float) if len(d) else np.zeros(0)
        k = _bin_of(values, edges)
        n = np.bincount(k[k >= 0], minlength=len(edges) - 1)
        w = counted["weight"].to_numpy(float)
        corrected = np.bincount(k[k >= 0], weights=w[k >= 0], minlength=len(edges) - 1)
        if dv is not None and len(d):
            kd = _bin_of(dv, edges)
            per = np.zeros((n_draws, len(edges) - 1))
            ok = kd >= 0
            np.add.at(per, (d["draw"].to_numpy()[ok], kd[ok]), 1)
            mean, std = per.mean(axis=0), per.std(axis=0)
        else:
            mean = std = np.full(len(edges) - 1, np.nan)
        err_lo, err_hi = _poisson_interval(n)
        for b in range(len(edges) - 1):
            rows.append({"quantity": quantity, "lo": edges[b], "hi": edges[b + 1], "n": int(n[b]),
                         "n_err_minus": float(err_lo[b]), "n_err_plus": float(err_hi[b]),
                         "n_draws_mean": float(mean[b]), "n_draws_std": float(std[b]),
                         "n_corrected": float(corrected[b])})
    return pd.DataFrame(rows, columns=list(HISTOGRAM_COLUMNS))


def summary_table(targets: pd.DataFrame, smp: Sample, systems: pd.DataFrame, total: dict, sources: dict
                  ) -> pd.DataFrame:
    """Counts by status and the headline numbers, one row per item."""
    status = targets["status"].value_counts() if len(targets) else pd.Series(dtype=int)
    status_of = targets.set_index("target")["status"].to_dict() if len(targets) else {}
    fitted = set(smp.candidates["target"]) if len(smp.candidates) else set()
    items = [("targets", len(targets), "targets in the catalogue")]
    items += [(f"status_{s}", int(status.get(s, 0)), f"targets with status {s}") for s in STATUSES]
    items += [
        ("searched_with_completeness", len(smp.targets), "searched targets with injections or detection limits"),
        ("searched_without_completeness", smp.n_searched_without_completeness, "searched targets left out (no completeness)"),
        ("candidates", len(systems), "candidate rows of binary / long_period_candidate targets"),
        ("candidates_counted", int(systems["counted"].sum()) if len(systems) else 0, "candidates in the fractions"),
        ("pb2", int((systems["pulsators"] == 2).sum()) if len(systems) else 0, "PB2 systems"),
        ("long_period_counted", sum(status_of.get(t) == "long_period_candidate" for t in smp.targets),
         "long_period_candidate targets among the searched (fraction_period's lower_limit row)"),
        ("long_period_unfitted", sum(status_of.get(t) == "long_period_candidate" and t not in fitted
                                     for t in smp.targets),
         "of those, without a fit: in no period or mass bin"),
        ("draws_from_chains", sum(v == "chains" for v in sources.values()), "candidates drawn from their chain files"),
    ]
    seg = targets["segment_days"] if "segment_days" in targets else pd.Series(dtype=float)
    span = seg * targets["n_segments"] if "n_segments" in targets else pd.Series(dtype=float)
    searched = targets["status"].isin(SEARCHED) if len(targets) else pd.Series(dtype=bool)
    seg_med = float(np.nanmedian(seg[searched])) if searched.any() and seg[searched].notna().any() else np.nan
    span_med = float(np.nanmedian(span[searched])) if searched.any() and span[searched].notna().any() else np.nan
    items += [("median_segment_days", seg_med, "median time-delay segment length [d]; P < 2x this is unsampled"),
              ("median_span_days", span_med, "median span of the time delays (segments x length) [d]")]
    for key in ("fraction", "fraction_err_minus", "fraction_err_plus", "fraction_upper95"):
        items.append((f"total_{key}", total.get(key, np.nan),
                      f"binary fraction over every period bin and m2_range: {key.replace('fraction', '').strip('_') or 'median'}"))
    return pd.DataFrame([{"item": i, "value": float(v) if v is not None else np.nan, "text": t} for i, v, t in items],
                        columns=list(SUMMARY_COLUMNS))


def total_fraction(smp: Sample, cfg: PopulationConfig, draws: pd.DataFrame, medians: pd.DataFrame) -> dict:
    """The survey's headline binary fraction: the whole period range and ``m2_range`` as one bin.

    Parameters are those of :func:`fraction_table`; returns its one row as a dict.
    """
    total_cfg = PopulationConfig(**{**cfg.as_dict(), "porb_bins": [cfg.porb_bins[0], cfg.porb_bins[-1]]})
    c_total = completeness_matrix(smp, [(mass_cells(cfg)[0][0], _m2_nodes(*cfg.m2_range, cfg))], cfg.n_cosi)
    return fraction_table(smp, c_total, draws, medians, "porb", total_cfg).iloc[0].to_dict()


def population_tables(targets: pd.DataFrame, candidates: pd.DataFrame, completeness: pd.DataFrame,
                      limits: pd.DataFrame, config=None, chains=None, seed: int = 0, default_m1: float = 1.8,
                      injected_eccentricity: dict | None = None, min_cycles_binary: float | None = None) -> dict:
    """Every population table of a survey.

    Parameters
    ----------
    targets, candidates, completeness, limits : pandas.DataFrame
        The survey's ``targets``, ``candidates``, ``completeness`` and
        ``detection_limits`` catalogues (any may be empty).
    config : mapping or PopulationConfig, optional
        The ``population`` settings (or a whole config).
    chains : dict, optional
        ``{target: chain file}`` (:func:`phasemod.population.draws.chain_files`).
    seed : int
        The survey seed.
    default_m1 : float
        m1 [Msun] where neither the targets nor the candidates give one.
    injected_eccentricity : dict, optional
        The ``completeness.eccentricity`` setting the injections were drawn with (default: the schema's).
    min_cycles_binary : float, optional
        ``detect.min_cycles_binary`` (default: the schema's): the P > span / min_cycles row.

    Returns
    -------
    dict
        ``{name: (DataFrame, column metadata)}`` for ``fraction_period``,
        ``fraction_mass``, ``survey_completeness``, ``systems``,
        ``histograms`` and ``summary``; plus ``"draws"``: the candidates'
        posterior draws (a DataFrame, not written by the rule).
    """
    cfg = PopulationConfig.from_any(config)
    if min_cycles_binary is None:
        min_cycles_binary = float(defaults("detect")["min_cycles_binary"])
    targets = targets if len(targets) else pd.DataFrame({"target": pd.Series(dtype=str), "status": pd.Series(dtype=str)})
    smp = sample(targets, candidates, completeness, limits, cfg, default_m1, injected_eccentricity)
    m1_map = dict(zip(smp.targets, smp.m1)) | {t: m for t, m in _m1_of(targets, default_m1).items() if t not in smp.index}
    draws, sources = draw_catalogue(smp.candidates, m1_map, cfg.n_draws, seed, chains if cfg.use_chains else None,
                                    cfg.m2_prior, default_m1, support=(cfg.m2_bins[0], cfg.m2_bins[-1]))
    counted_draws = draws[draws["target"].isin(smp.counted)] if len(draws) else draws
    systems = systems_table(smp, targets, draws, sources)
    medians = systems.loc[systems["counted"], ["target", "porb", "m2"]] if len(systems) else \
        pd.DataFrame(columns=["target", "porb", "m2"])
    c_period = completeness_matrix(smp, period_cells(cfg), cfg.n_cosi)
    c_mass = completeness_matrix(smp, mass_cells(cfg), cfg.n_cosi)
    total = total_fraction(smp, cfg, counted_draws, medians)
    f_period = fraction_table(smp, c_period, counted_draws, medians, "porb", cfg)
    f_mass = fraction_table(smp, c_mass, counted_draws, medians, "m2", cfg)
    summary = summary_table(targets, smp, systems, total, sources)
    if cfg.long_period:
        span = float(summary.set_index("item")["value"].get("median_span_days", np.nan))
        row = long_period_row(smp, targets, span, min_cycles_binary)
        f_period = pd.concat([f_period, pd.DataFrame([row])], ignore_index=True)
        f_period = f_period.astype({"kind": str})
    out = {
        "fraction_period": (f_period, FRACTION_COLUMNS),
        "fraction_mass": (pd.concat([f_mass, joint_fraction_table(smp, c_mass, counted_draws, medians, "m2", cfg,
                                                                  seed, per_bin=f_mass)],
                                    ignore_index=True), FRACTION_COLUMNS),
        "survey_completeness": (survey_completeness(smp, cfg), SURVEY_COMPLETENESS_COLUMNS),
        "systems": (systems, SYSTEM_COLUMNS),
        "histograms": (histograms(systems, draws, cfg), HISTOGRAM_COLUMNS),
    }
    out["summary"] = (summary, SUMMARY_COLUMNS)
    out["draws"] = draws
    return out
