"""Binaries in which both stars pulsate (PB2): which mode belongs to which star (paper Sect 2.1.2, 4).

Both stars orbit the barycentre in antiphase, so the time delays of the
companion's modes are those of the primary's turned upside down and scaled by
the mass ratio: ``tau_2(t) = -(a2 / a1) tau_1(t) = -tau_1(t) / q`` with
``q = m2 / m1 = a1 sin i / a2 sin i``.

Assignment
----------
From the per-mode delay table (:mod:`phasemod.timedelays.segments`: rows ``mode`` =
"0", "1", ... ), on the segments all used modes share:

1. each mode's delays are centred (weighted mean removed: the phase zero
   point of a mode is arbitrary);
2. the common orbital signal ``u(t)`` is the first principal component of
   the modes' delays, each mode weighted by its inverse typical error;
3. each mode is regressed on ``u``: ``tau_j = beta_j u``, with error
   ``sigma_beta``.  Modes with ``|beta_j| / sigma_beta >= min_significance``
   are assigned by the sign of ``beta``, the others are left unassigned
   (star 0: too noisy to tell);
4. star 1 is the group of the mode with the highest amplitude (or the one
   named by ``primary_mode``), so ``beta`` of star 1 > 0.

The ratio of the groups' weighted mean ``|beta|`` estimates
``a2 / a1 = 1 / q``; :func:`group_delays` then gives the weighted mean
delays of each star, ready for :func:`phasemod.fitting.engine.fit_joint`
(``delays`` = star 1, ``delays2`` = star 2).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.config import defaults
from phasemod.fitting.engine import default_porb_range, fit_joint
from phasemod.fitting.likelihood import DelayData, RVData
from phasemod.fitting.problem import JointProblem
from phasemod.fitting.result import JointFitResult
from phasemod.fitting.start import joint_candidate_starts, joint_least_squares, weighted_line
from phasemod.photometry import spectrum
from phasemod.timedelays import periodicity

__all__ = ["assign_modes", "sign_blind_period", "group_delays", "fit_pb2", "PB2Error"]

FIT = defaults("fit")


class PB2Error(ValueError):
    """The per-mode delays cannot be split into two stars."""


def _harmonic_fit(t, tau, err, porb, t_ref, n_harm):
    """Weighted fit tau = c0 + c1 (t - t_ref) + sum_k [a_k cos(k w t) + b_k sin(k w t)]: (a, b) and their inverse cov."""
    u = t - t_ref
    ph = 2.0 * np.pi * u / porb
    cols = [np.ones_like(u), u]
    for k in range(1, n_harm + 1):
        cols += [np.cos(k * ph), np.sin(k * ph)]
    design = np.column_stack(cols)
    w = 1.0 / err**2
    ata = design.T @ (design * w[:, None])
    atb = design.T @ (w * tau)
    coef = np.linalg.solve(ata, atb)
    resid = tau - design @ coef
    chi2_red = float(np.sum(w * resid**2) / max(t.size - design.shape[1], 1))
    cov = np.linalg.inv(ata) * max(chi2_red, 1.0)  # errors scaled up when the scatter exceeds them
    return coef[2:], np.linalg.inv(cov[2:, 2:])


def sign_blind_period(per_mode, t_ref, max_period_factor=FIT["max_period_factor"], oversample=10, n_peaks=5,
                      min_shared=0.5):
    """The orbital period from all modes' delays at once, blind to which star each mode belongs to.

    The two stars' delays have opposite signs, so their mean can cancel; the
    *powers* of the modes' spectra do not.  Each mode's delays (a weighted
    straight line removed: a slightly wrong pulsation frequency) are combined
    sign-blind (:func:`phasemod.timedelays.periodicity.incoherent_spectrum`:
    every mode's amplitude spectrum over its own mean, squared, averaged), and
    of its ``n_peaks`` highest maxima the first that every mode shares
    (:func:`phasemod.timedelays.periodicity.shared_by_modes` >= ``min_shared``:
    not one mode's beat or red noise) is taken, refined on a 50 times finer
    grid.  Periods from 2.5 times the median spacing of the delays up to
    ``max_period_factor`` times the span are searched: the fit's own prior
    range, so orbits as long as the data or longer are found (a partial orbit
    gives a start, which the least squares then moves).

    Parameters
    ----------
    per_mode : dict
        ``{mode: DataFrame}`` with ``time`` [d], ``tau``, ``tau_err`` [s].
    t_ref : float
        Reference time [d] of the straight lines.
    max_period_factor : float, optional
        Longest period, in units of the span of all delays.
    oversample : float, optional
        Frequency grid points per 1/span.
    n_peaks : int, optional
        Maxima tried, highest first.
    min_shared : float, optional
        Smallest :func:`~phasemod.timedelays.periodicity.shared_by_modes` ratio of an orbit.

    Returns
    -------
    float
        The period [d] (that of the highest maximum if none is shared).
    """
    parts = []
    for m, r in per_mode.items():
        d = DelayData(r["time"], r["tau"], r["tau_err"], 0.0, t_ref)
        c0, c1 = weighted_line(d)
        parts.append(pd.DataFrame({"mode": str(m), "time": d.time, "tau": d.tau - c0 - c1 * (d.time - t_ref),
                                   "tau_err": d.tau_err}))
    table = pd.concat(parts, ignore_index=True)
    times = table["time"].to_numpy(float)
    span = float(np.ptp(times))
    spacing = float(np.median([np.median(np.diff(np.sort(p["time"].to_numpy(float)))) for p in parts]))
    fmin, fmax = 1.0 / (max_period_factor * span), 1.0 / (2.5 * spacing)
    grid, z, noise = periodicity.incoherent_spectrum(table, fmin, fmax, oversample=oversample)
    inner = np.flatnonzero(np.r_[z[0] > z[1], (z[1:-1] > z[:-2]) & (z[1:-1] >= z[2:]), z[-1] > z[-2]])
    peaks = inner[np.argsort(-z[inner])][:n_peaks]
    pick = next((k for k in peaks if periodicity.shared_by_modes(table, grid[k], mode_noise=noise) >= min_shared),
                peaks[0])
    step = grid[1] - grid[0] if grid.size > 1 else fmin
    fine = np.linspace(max(grid[pick] - step, fmin), min(grid[pick] + step, fmax), 101)
    power = np.zeros(fine.size)
    for m in noise:
        rows = table[table["mode"] == m]
        amp = spectrum.amplitude_at(rows["time"].to_numpy(), rows["tau"].to_numpy(), fine,
                                    weights=1.0 / rows["tau_err"].to_numpy() ** 2)
        power += (np.atleast_1d(amp) / noise[m]) ** 2
    return float(1.0 / fine[int(np.argmax(power))])


def assign_modes(delays: pd.DataFrame, porb=None, modes=None, amplitudes=None, min_significance=4.0,
                 primary_mode=None, n_harm=3, name="delays", max_period_factor=FIT["max_period_factor"]) -> pd.DataFrame:
    """Assign each mode to star 1 or star 2 from its time delays (see the module docstring).

    Every mode's delays are fitted with a straight line (the phase drift of a
    slightly wrong frequency) plus ``n_harm`` harmonics of the orbital
    frequency; modes of one star share the harmonic coefficients up to a
    positive factor, the other star's modes up to a negative one.  The common
    shape is estimated from all modes (weighted), and ``beta_j`` is each
    mode's scale along it, normalised to 1 for the primary mode.

    Parameters
    ----------
    delays : pandas.DataFrame
        Per-mode delay table: ``mode``, ``time`` [d], ``tau``, ``tau_err`` [s].
    porb : float, optional
        Orbital period [d]; default :func:`sign_blind_period` of all modes'
        delays (the mean delay of a PB2 can cancel; powers do not).
    modes : list of str, optional
        Modes to consider (default every row's mode except "mean").
    amplitudes : dict, optional
        ``{mode: amplitude}``; the highest-amplitude mode defines star 1.
        Default: the mode with the smallest median delay error.
    min_significance : float, optional
        Smallest ``|beta| / sigma_beta`` for an assignment.
    primary_mode : str, optional
        Force this mode into star 1.
    n_harm : int, optional
        Orbital harmonics fitted (3 follow an eccentric orbit's shape).
    name : str, optional
        For error messages.
    max_period_factor : float, optional
        Longest period searched, in units of the span (as the fit's prior).

    Returns
    -------
    pandas.DataFrame
        One row per mode: ``mode``, ``star`` (1, 2, or 0 = unassigned),
        ``beta`` (delay scale relative to the primary mode; > 0 for star 1),
        ``beta_err``, ``significance`` (= |beta| / beta_err),
        ``amplitude`` [s] (first-harmonic amplitude of its delays),
        ``tau_err_median`` [s].  ``attrs``: ``porb``, ``ratio`` (a2/a1
        estimate = weighted mean |beta| of star 2 over star 1), ``q``
        (= 1 / ratio), ``primary_mode``.
    """
    if "mode" not in delays.columns:
        raise PB2Error(f"{name}: the delay table has no 'mode' column (per-mode delays are needed)")
    delays = delays.assign(mode=delays["mode"].astype(str))
    if modes is None:
        modes = [m for m in pd.unique(delays["mode"]) if m != "mean"]
    modes = [str(m) for m in modes]
    if len(modes) < 2:
        raise PB2Error(f"{name}: need at least 2 modes to assign them to two stars, got {len(modes)}")
    per = {}
    for m in modes:
        r = delays[(delays["mode"] == m) & np.isfinite(delays["tau"]) & np.isfinite(delays["tau_err"])
                   & (delays["tau_err"] > 0)]
        if len(r) < 2 * n_harm + 4:
            raise PB2Error(f"{name}: mode {m} has only {len(r)} delays")
        per[m] = r
    scale = np.array([float(np.median(per[m]["tau_err"])) for m in modes])
    if primary_mode is None:
        if amplitudes:
            primary_mode = max(modes, key=lambda m: amplitudes.get(m, -np.inf))
        else:
            primary_mode = modes[int(np.argmin(scale))]
    primary_mode = str(primary_mode)
    t_ref = float(delays.attrs.get("t_ref", np.median(delays["time"])))
    if porb is None:
        porb = sign_blind_period(per, t_ref, max_period_factor=max_period_factor)
    coefs, infos = [], []
    for m in modes:
        r = per[m]
        c, info = _harmonic_fit(r["time"].to_numpy(float), r["tau"].to_numpy(float),
                                r["tau_err"].to_numpy(float), porb, t_ref, n_harm)
        coefs.append(c)
        infos.append(info)
    ip = modes.index(primary_mode)
    shape = coefs[ip].copy()
    for _ in range(5):  # alternate: scales given the shape, shape given the scales
        beta = np.array([(c @ w @ shape) / (shape @ w @ shape) for c, w in zip(coefs, infos)])
        num = sum(b * (w @ c) for b, c, w in zip(beta, coefs, infos))
        den = sum(b * b * w for b, w in zip(beta, infos))
        shape = np.linalg.solve(den, num)
        shape *= beta[ip] if beta[ip] != 0 else 1.0  # keep the primary's scale at 1
    beta = np.array([(c @ w @ shape) / (shape @ w @ shape) for c, w in zip(coefs, infos)])
    beta_err = np.array([1.0 / np.sqrt(shape @ w @ shape) for w in infos])
    sig = np.abs(beta) / beta_err
    star = np.where(sig >= min_significance, np.where(beta > 0, 1, 2), 0)
    amp1 = np.array([float(np.hypot(c[0], c[1])) for c in coefs])
    out = pd.DataFrame({"mode": modes, "star": star.astype(int), "beta": beta, "beta_err": beta_err,
                        "significance": sig, "amplitude": amp1, "tau_err_median": scale})

    def mean_abs(s):
        sel = star == s
        if not sel.any():
            return np.nan
        wb = 1.0 / beta_err[sel] ** 2
        return float(np.sum(wb * np.abs(beta[sel])) / np.sum(wb))

    ratio = mean_abs(2) / mean_abs(1)
    out.attrs.update(porb=float(porb), ratio=ratio, q=1.0 / ratio if np.isfinite(ratio) else np.nan,
                     primary_mode=primary_mode)
    return out


def group_delays(delays: pd.DataFrame, assignment: pd.DataFrame, star: int) -> pd.DataFrame:
    """Weighted mean delays of one star's modes, per segment (a ``mode == "mean"`` table).

    Parameters
    ----------
    delays : pandas.DataFrame
        Per-mode delay table (with ``segment_start``/``segment_end`` if known).
    assignment : pandas.DataFrame
        :func:`assign_modes` output.
    star : {1, 2}

    Returns
    -------
    pandas.DataFrame
        ``mode`` = "mean", ``time``, ``tau``, ``tau_err`` and the segment
        columns, with the input's ``attrs``.  Each mode's own weighted mean
        is removed first (its phase zero point is arbitrary).
    """
    modes = assignment.loc[assignment["star"] == star, "mode"].astype(str).tolist()
    if not modes:
        raise PB2Error(f"no mode is assigned to star {star}")
    rows = delays[delays["mode"].astype(str).isin(modes)].copy()
    rows = rows[np.isfinite(rows["tau"]) & np.isfinite(rows["tau_err"]) & (rows["tau_err"] > 0)]
    w = 1.0 / rows["tau_err"] ** 2
    offset = (rows["tau"] * w).groupby(rows["mode"]).sum() / w.groupby(rows["mode"]).sum()
    rows["tau"] = rows["tau"] - rows["mode"].map(offset)
    rows["w"] = w
    rows["wt"] = w * rows["tau"]
    keys = ["segment_start", "segment_end"] if {"segment_start", "segment_end"} <= set(rows.columns) else ["time"]
    agg = {"w": "sum", "wt": "sum", "time": "mean"}
    for extra in ("n_points", "time_rms"):
        if extra in rows.columns:
            agg[extra] = "max"
    g = rows.groupby(keys, as_index=False).agg({k: v for k, v in agg.items() if k not in keys})
    out = pd.DataFrame({"mode": "mean", "time": g["time"], "tau": g["wt"] / g["w"], "tau_err": 1.0 / np.sqrt(g["w"])})
    for k in keys:
        if k != "time":
            out[k] = g[k]
    for extra in ("n_points", "time_rms"):
        if extra in g.columns:
            out[extra] = g[extra]
    out = out.sort_values("time").reset_index(drop=True)
    out.attrs.update(delays.attrs)
    out.attrs["modes"] = modes
    return out


def _pairing_chi2(d1, d2, rv1, rv2, porb_range):
    """Least-squares chi^2 of the joint PB2 problem (no MCMC): used to pair delay groups with RV files."""
    dd1, dd2 = DelayData.from_table(d1), DelayData.from_table(d2)
    rv = RVData.from_tables(rv1, rv2)
    w = 1.0 / dd1.tau_err**2
    t_inner = float(np.sum(w * dd1.time) / np.sum(w))
    pmin, pmax = porb_range
    bounds = (pmin, pmax, 1e5, 0.99, 1e4, 1e3)
    prob = JointProblem(dd1, dd2, rv, t_inner, bounds, False, False, True)
    best = np.inf
    for cand in joint_candidate_starts(prob, None, rv, t_inner, pmin, pmax, 1e5, 1e4):
        cand.setdefault("asini2", cand["asini"])
        try:
            best = min(best, joint_least_squares(prob, cand)[1])
        except (ValueError, np.linalg.LinAlgError):
            continue
    return best


def fit_pb2(delays: pd.DataFrame, rv1=None, rv2=None, amplitudes=None, porb=None, min_significance=4.0,
            primary_mode=None, porb_range=None, **fit_options) -> tuple[JointFitResult, pd.DataFrame]:
    """Assign the modes to the two stars and fit both stars' delays (and RVs) together.

    Parameters
    ----------
    delays : pandas.DataFrame
        Per-mode delay table.
    rv1, rv2 : pandas.DataFrame, optional
        RVs of the two components (time, rv, rv_err [km/s]).  With RVs, the
        delay groups are paired with the RV files by the better joint
        least-squares chi^2 (the paper's "associating the correct RV curve with
        the corresponding time-delay curve"), so star 1 is the star of ``rv1``.
    amplitudes : dict, optional
        ``{mode: amplitude}`` (the strongest mode defines star 1 without RVs).
    porb, min_significance, primary_mode
        As :func:`assign_modes`.
    porb_range : (float, float), optional
        Allowed periods [d]; default the normal prior range of star 1's delays
        (:func:`phasemod.fitting.engine.default_porb_range`: twice the segment
        length to ``max_period_factor`` times the span).
    **fit_options
        Passed to :func:`phasemod.fitting.engine.fit_joint`.

    Returns
    -------
    result : JointFitResult
        ``pulsators = 2``; ``summary`` has asini2, q = a1 / a2, both mass functions.
    assignment : pandas.DataFrame
        :func:`assign_modes` output, ``star`` relabelled to the RV pairing;
        ``attrs["swapped"]`` tells whether the groups were swapped.
    """
    factor = float(fit_options.get("max_period_factor", FIT["max_period_factor"]))
    assignment = assign_modes(delays, porb=porb, amplitudes=amplitudes, min_significance=min_significance,
                              primary_mode=primary_mode, max_period_factor=factor)
    if not ((assignment["star"] == 1).any() and (assignment["star"] == 2).any()):
        raise PB2Error("the delays show modes of only one star: not a PB2 at this significance "
                       f"({assignment[['mode', 'beta', 'significance']].to_dict('records')})")
    d1, d2 = group_delays(delays, assignment, 1), group_delays(delays, assignment, 2)
    if porb_range is None:  # the normal prior range of the delays (as one star's fit has)
        porb_range = default_porb_range(DelayData.from_table(d1), factor)
    swapped = False
    if rv1 is not None and rv2 is not None:
        swapped = _pairing_chi2(d2, d1, rv1, rv2, porb_range) < _pairing_chi2(d1, d2, rv1, rv2, porb_range)
    elif rv1 is not None or rv2 is not None:
        # one RV file: it belongs to the star whose delays it agrees with
        one = rv1 if rv1 is not None else rv2
        swapped = _pairing_chi2(d2, d1, one, None, porb_range) < _pairing_chi2(d1, d2, one, None, porb_range)
        if rv2 is not None:
            swapped = not swapped
    if swapped:
        d1, d2 = d2, d1
        assignment = assignment.assign(star=assignment["star"].map({0: 0, 1: 2, 2: 1}))
    assignment.attrs["swapped"] = bool(swapped)
    result = fit_joint(d1, delays2=d2, rv1=rv1, rv2=rv2, porb_range=porb_range, **fit_options)
    result.settings["assignment"] = assignment[["mode", "star", "beta", "significance"]].to_dict("records")
    return result, assignment
