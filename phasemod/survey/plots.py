"""Figures of the detection step: detection limits (paper Fig limits) and completeness maps.

Figures are built on :class:`matplotlib.figure.Figure` objects with the Agg
canvas, not through pyplot, so nothing depends on a display or on global
pyplot state, and figures are freed when dropped.  Every function writes its
file (the format follows the suffix: .png, .pdf, .svg) and returns the
Figure, whose artists carry ``gid`` labels (``"m2_limit"``, ``"m2_limit_c50"``,
``"completeness"``, ...) so that tests and users can read the plotted data
back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from phasemod.detection.completeness import completeness_contour
from phasemod.constants import MJUP_IN_MSUN
from phasemod.fitting.likelihood import linear_parameters, segment_mean_delay
from phasemod.fitting.result import predicted_rv

__all__ = ["BROWN_DWARF_MJUP", "plot_detection_limit", "plot_completeness", "plot_survey_limits", "plot_orbit_rv"]

#: Canonical brown-dwarf mass range [M_Jup] (paper Fig limits: shaded).
BROWN_DWARF_MJUP = (13.0, 80.0)


def _figure(size=(6.0, 4.2)) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def _mass_axes(ax):
    """Brown-dwarf band, log axes, and a right-hand axis in solar masses."""
    ax.axhspan(
        *BROWN_DWARF_MJUP,
        color="0.85",
        zorder=0,
        gid="brown_dwarfs",
        label="brown dwarfs (13-80 $M_{\\rm Jup}$)",
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("orbital period [d]")
    ax.set_ylabel("minimum detectable companion mass [$M_{\\rm Jup}$]")
    sec = ax.secondary_yaxis("right", functions=(lambda m: m * MJUP_IN_MSUN, lambda m: m / MJUP_IN_MSUN))
    sec.set_ylabel("[$M_\\odot$]")


def _finite(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (y > 0)
    return x[ok], y[ok]


def plot_detection_limit(
    limits: pd.DataFrame, path, target: str | None = None, title: str | None = None
) -> Figure:
    """Minimum detectable companion mass against orbital period for one target.

    Parameters
    ----------
    limits : pandas.DataFrame
        :data:`phasemod.detection.limits.LIMIT_COLUMNS` rows (several targets allowed
        if ``target`` picks one).
    path : str or Path
        Output file.
    target : str, optional
        Which target to plot; required if ``limits`` holds several.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Lines with gid ``"m2_limit"`` (analytic limit) and, where the table
        has them, ``"m2_limit_c50"`` (50 per cent completeness), in M_Jup.
    """
    rows = _one_target(limits, target)
    rows = rows.sort_values("porb")
    fig = _figure()
    ax = fig.add_subplot()
    _mass_axes(ax)
    x, y = _finite(rows["porb"], rows["m2_limit"] / MJUP_IN_MSUN)
    ax.plot(x, y, "k-", lw=2, gid="m2_limit", label="detection limit (circular orbits)")
    if "m2_limit_c50" in rows and np.isfinite(rows["m2_limit_c50"]).any():
        x, y = _finite(rows["porb"], rows["m2_limit_c50"] / MJUP_IN_MSUN)
        ax.plot(x, y, "C3--", lw=1.5, gid="m2_limit_c50", label="50% completeness (injections)")
    m1 = float(rows["m1"].iloc[0]) if "m1" in rows else np.nan
    name = str(rows["target"].iloc[0]) if "target" in rows else ""
    noise = float(rows["td_noise"].iloc[0]) if "td_noise" in rows else np.nan
    ax.set_title(
        title or f"{name}: $m_1$ = {m1:.2f} $M_\\odot$, sin i = 1, td noise {noise:.2g} s", fontsize=9
    )
    ax.legend(fontsize=8, loc="upper right")
    _save(fig, path)
    return fig


def plot_completeness(
    cells: pd.DataFrame, path, target: str | None = None, limits: pd.DataFrame | None = None, level=0.5
) -> Figure:
    """Recovered fraction over the (P, a1 sin i / c) grid of one target.

    Parameters
    ----------
    cells : pandas.DataFrame
        :data:`phasemod.detection.completeness.COMPLETENESS_COLUMNS` rows.
    path : str or Path
    target : str, optional
        Which target, if ``cells`` holds several.
    limits : pandas.DataFrame, optional
        The target's detection limits: their ``asini_limit`` is overplotted.
    level : float
        Completeness level drawn as a contour (default 0.5).

    Returns
    -------
    matplotlib.figure.Figure
        A mesh with gid ``"completeness"`` (its array is the fraction,
        period-major), lines ``"contour"`` and ``"asini_limit"``.
    """
    c = _one_target(cells, target)
    p_edges = np.unique(np.concatenate([c["porb_lo"], c["porb_hi"]]))
    a_edges = np.unique(np.concatenate([c["asini_lo"], c["asini_hi"]]))
    grid = np.full((a_edges.size - 1, p_edges.size - 1), np.nan)
    ip = np.searchsorted(p_edges, c["porb_lo"].to_numpy())
    ia = np.searchsorted(a_edges, c["asini_lo"].to_numpy())
    grid[ia, ip] = c["fraction"].to_numpy()
    fig = _figure()
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(p_edges, a_edges, grid, vmin=0.0, vmax=1.0, cmap="viridis", gid="completeness")
    fig.colorbar(mesh, ax=ax, label="recovered fraction")
    con = completeness_contour(c, level)
    x, y = _finite(con["porb"], con["asini"])
    ax.plot(x, y, "w-o", ms=3, lw=1.5, gid="contour", label=f"{level:.0%} completeness")
    if limits is not None:
        lim = _one_target(limits, str(c["target"].iloc[0])).sort_values("porb")
        x, y = _finite(lim["porb"], lim["asini_limit"])
        ax.plot(x, y, "r--", lw=1.5, gid="asini_limit", label="detection limit (circular)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(p_edges[0], p_edges[-1])
    ax.set_ylim(a_edges[0], a_edges[-1])
    ax.set_xlabel("orbital period [d]")
    ax.set_ylabel("$a_1 \\sin i / c$ [s]")
    ax.set_title(f"{c['target'].iloc[0]}: injection and recovery", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    _save(fig, path)
    return fig


def plot_survey_limits(limits: pd.DataFrame, path, title: str | None = None) -> Figure:
    """Detection limits of all targets of a survey, with their median and 16-84 per cent range.

    Parameters
    ----------
    limits : pandas.DataFrame
        :data:`phasemod.detection.limits.LIMIT_COLUMNS` rows of many targets;
        may be empty (every target failed or was unsuitable).
    path : str or Path
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        One thin line per target (gid ``"target:<id>"``), the median line
        (gid ``"median"``, per period over the targets with a finite limit)
        and the 16-84 per cent band (gid ``"band"``), in M_Jup.  With no
        finite limit at all, empty axes and a note (gid ``"note"``) saying
        so: the survey's catalogues are written all the same.
    """
    fig = _figure((6.5, 4.5))
    ax = fig.add_subplot()
    _mass_axes(ax)
    ax.set_title(title or "survey detection limits ($\\sin i$ = 1)", fontsize=9)
    has = {"target", "porb", "m2_limit"} <= set(limits.columns)
    mj = limits.assign(mjup=limits["m2_limit"] / MJUP_IN_MSUN) if has else pd.DataFrame()
    mj = mj[np.isfinite(mj["mjup"])] if len(mj) else mj
    if not len(mj):
        n = limits["target"].nunique() if "target" in limits else 0
        ax.text(0.5, 0.5, f"no finite detection limit in {n} targets" if n else
                "no detection limits: no target reached the detection stage",
                transform=ax.transAxes, ha="center", va="center", fontsize=9, gid="note")
        _save(fig, path)
        return fig
    for target, rows in limits.groupby("target", sort=True):
        rows = rows.sort_values("porb")
        x, y = _finite(rows["porb"], rows["m2_limit"] / MJUP_IN_MSUN)
        ax.plot(x, y, "-", color="C0", lw=0.6, alpha=0.35, gid=f"target:{target}")
    stats = mj.groupby("porb")["mjup"].quantile([0.16, 0.5, 0.84]).unstack()
    ax.fill_between(
        stats.index, stats[0.16], stats[0.84], color="C0", alpha=0.25, gid="band", label="16-84 per cent"
    )
    ax.plot(
        stats.index,
        stats[0.5],
        "k-",
        lw=2,
        gid="median",
        label=f"median of {limits['target'].nunique()} targets",
    )
    ax.legend(fontsize=8, loc="upper right")
    _save(fig, path)
    return fig


def _one_target(frame: pd.DataFrame, target):
    if frame.empty:
        raise ValueError("plots: the table is empty")
    if target is None:
        names = frame["target"].unique() if "target" in frame else [None]
        if len(names) > 1:
            raise ValueError(f"plots: the table holds {len(names)} targets; say which one (target=...)")
        return frame
    rows = frame[frame["target"] == target]
    if rows.empty:
        raise ValueError(f"plots: no rows for target {target!r}")
    return rows


# --------------------------------------------------------------------------
# Orbit figures: time delays and RVs against time and orbital phase (paper Sect 4)
# --------------------------------------------------------------------------
def _best_orbit(result):
    """Posterior medians of the orbit of a fit result as a dict (t_p continuous)."""
    s = result.summary
    out = {k: s[k] for k in ("porb", "asini", "e", "varpi", "t_p")}
    out["asini2"] = s.get("asini2", np.nan)
    out["gamma"] = s.get("gamma", np.nan)
    return out


def _delay_offsets(data, orbit_pars, asini, varpi):
    """Weighted tau0 + gradient line of delays about the orbit model [s] (the fit's linear part)."""
    lin, _ = linear_parameters(data, orbit_pars["porb"], asini, orbit_pars["e"], varpi, orbit_pars["t_p"])
    return lin[0] + lin[1] * (data.time - data.t_ref)


def plot_orbit_rv(result, path, title=None, n_phase_bins=20, n_draws=200) -> Figure:
    """Time delays (left axis) and RVs (right axis) against time and orbital phase, with the orbit.

    As the paper's figures of KIC 5705575, 6780873 and 10080943: top panel
    against time, bottom panel folded on the period (phase 0 = periastron),
    the delays binned in phase for clarity.  Works for PM-only fits (the RV
    curve predicted from the orbit, with its 68 per cent band: Sect 4's RV
    curves "for familiarity"), joint fits, and PB2/SB2 fits (both stars).

    Parameters
    ----------
    result : phasemod.fitting.FitResult or JointFitResult
    path : str or pathlib.Path
        Output file.
    title : str, optional
        Default: the target id.
    n_phase_bins : int, optional
        Phase bins of the folded delays.
    n_draws : int, optional
        Posterior samples for the RV band.

    Returns
    -------
    matplotlib.figure.Figure
        Artists labelled by ``gid``: ``delays1``/``delays2`` (points),
        ``delay_model1``/``delay_model2``, ``rv1``/``rv2`` (points),
        ``rv_model1``/``rv_model2``, ``rv_band1``/``rv_band2``.
    """
    o = _best_orbit(result)
    porb, tp = o["porb"], o["t_p"]
    two = np.isfinite(o["asini2"])
    fig = _figure((7.0, 7.0))
    ax_t, ax_p = fig.subplots(2, 1)
    rv_t, rv_p = ax_t.twinx(), ax_p.twinx()
    sets = [(1, getattr(result, "data", None), o["asini"], o["varpi"], "C0")]
    if two:
        sets.append((2, getattr(result, "data2", None), o["asini2"], o["varpi"] + np.pi, "C3"))
    t_all = []
    for k, data, asini, varpi, colour in sets:
        if data is None:
            continue
        tau = data.tau - _delay_offsets(data, o, asini, varpi)
        t_all.append(data.time)
        ax_t.errorbar(data.time, tau, data.tau_err, fmt=".", ms=2, color=colour, alpha=0.4, lw=0.5,
                      gid=f"delays{k}", label=f"time delays, star {k}")
        phase = np.mod((data.time - tp) / porb, 1.0)
        idx = np.minimum((phase * n_phase_bins).astype(int), n_phase_bins - 1)
        w = 1 / data.tau_err**2
        ph_b, tau_b, err_b = [], [], []
        for b in range(n_phase_bins):
            sel = idx == b
            if sel.any():
                ph_b.append(np.sum(w[sel] * phase[sel]) / w[sel].sum())
                tau_b.append(np.sum(w[sel] * tau[sel]) / w[sel].sum())
                err_b.append(1 / np.sqrt(w[sel].sum()))
        ax_p.errorbar(ph_b, tau_b, err_b, fmt="o", ms=4, color=colour, gid=f"delays{k}")
        seg = float(np.median(data.segment_length))
        tm = np.linspace(data.time.min(), data.time.max(), 4000)
        ax_t.plot(tm, segment_mean_delay(tm, porb, asini, o["e"], varpi, tp, seg), color=colour, lw=0.8,
                  gid=f"delay_model{k}")
        ph = np.linspace(0, 1, 400)
        ax_p.plot(ph, segment_mean_delay(tp + ph * porb, porb, asini, o["e"], varpi, tp, 0.0), color=colour,
                  lw=1.2, gid=f"delay_model{k}")
    rv = getattr(result, "rv", None)
    if rv is not None:
        t_all.append(rv.time)
    t_all = np.concatenate(t_all) if t_all else np.array([tp, tp + porb])
    tm = np.linspace(t_all.min(), t_all.max(), 3000)
    ph = np.linspace(0, 1, 400)
    for k, _, _, _, colour in sets:
        rv_colour = "C1" if k == 1 else "C2"
        med, lo, hi = predicted_rv(result, tp + ph * porb, component=k, n_draws=n_draws)
        rv_p.plot(ph, med, color=rv_colour, lw=1.2, gid=f"rv_model{k}")
        rv_p.fill_between(ph, lo, hi, color=rv_colour, alpha=0.25, gid=f"rv_band{k}")
        med_t, _, _ = predicted_rv(result, tm, component=k, n_draws=50)
        rv_t.plot(tm, med_t, color=rv_colour, lw=0.5, alpha=0.6, gid=f"rv_model{k}")
        if rv is not None and np.any(rv.component == k):
            sel = rv.component == k
            rv_t.errorbar(rv.time[sel], rv.rv[sel], rv.rv_err[sel], fmt="s", ms=3, color=rv_colour,
                          gid=f"rv{k}", label=f"RV, star {k}")
            rv_p.errorbar(np.mod((rv.time[sel] - tp) / porb, 1.0), rv.rv[sel], rv.rv_err[sel], fmt="s", ms=3,
                          color=rv_colour, gid=f"rv{k}")
    ax_t.set_xlabel("time [BJD - 2400000]")
    ax_p.set_xlabel("orbital phase (0 = periastron)")
    for ax in (ax_t, ax_p):
        ax.set_ylabel("time delay [s]")
    for ax in (rv_t, rv_p):
        ax.set_ylabel("RV [km/s]" + ("" if np.isfinite(o["gamma"]) else " (predicted, gamma = 0)"))
    s = result.summary
    text = f"P = {porb:.5g} d, a1 sin i/c = {o['asini']:.4g} s, e = {o['e']:.3g}, K1 = {s['k1']:.4g} km/s"
    if two:
        text += f", q = {s['q']:.4g}"
    ax_t.set_title(title or f"{result.target}: {text}", fontsize=8)
    _save(fig, path)
    return fig
