"""Figures of the detection step: detection limits (paper Fig limits), completeness maps, vetting figures.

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
from scipy import optimize, stats

from phasemod.config import settings
from phasemod.constants import MJUP_IN_MSUN
from phasemod.detection.classification import spurious_list
from phasemod.detection.completeness import completeness_contour
from phasemod.detection.config import DetectConfig
from phasemod.detection.search import (
    DelaySearch,
    legendre_basis,
    mean_delays,
    segment_length_of,
)
from phasemod.detection.signblind import sign_blind_spectrum
from phasemod.fitting.likelihood import linear_parameters, segment_mean_delay
from phasemod.fitting.result import predicted_rv
from phasemod.photometry.spectrum import amplitude_spectrum
from phasemod.timedelays.hound import partners_and_sidelobes

__all__ = [
    "BROWN_DWARF_MJUP",
    "MODE_ROLES",
    "mode_roles",
    "plot_completeness",
    "plot_detection_limit",
    "plot_orbit_rv",
    "plot_survey_limits",
    "vetting_figure",
]

#: Canonical brown-dwarf mass range [M_Jup] (paper Fig limits: shaded).
BROWN_DWARF_MJUP = (13.0, 80.0)


#: Fixed margins (left, right, bottom, top) of the per-target limit and completeness figures:
#: constrained layout measured every tick label of their log axes on each draw, two thirds of
#: their cost (issue 18); their labels are of fixed length, so fixed margins fit them.
_FIXED_MARGINS = (0.12, 0.86, 0.12, 0.92)


def _figure(size=(6.0, 4.2), margins=None) -> Figure:
    """An Agg-backed Figure: constrained layout, or fixed ``margins`` (left, right, bottom, top)."""
    fig = Figure(figsize=size, layout=None if margins else "constrained")
    FigureCanvasAgg(fig)
    if margins:
        left, right, bottom, top = margins
        fig.subplots_adjust(left=left, right=right, bottom=bottom, top=top)
    return fig


def _save(fig: Figure, path, dpi=120) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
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
    fig = _figure(margins=_FIXED_MARGINS)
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
    fig = _figure(margins=_FIXED_MARGINS)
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


#: Most targets :func:`plot_survey_limits` draws a line for (more only blot the figure and its memory:
#: 20,000 lines took 310 MB and 58 s); the median and band are always over every target.
SURVEY_LINES = 500


def plot_survey_limits(limits: pd.DataFrame, path, title: str | None = None, max_lines: int = SURVEY_LINES) -> Figure:
    """Detection limits of all targets of a survey, with their median and 16-84 per cent range.

    Parameters
    ----------
    limits : pandas.DataFrame
        :data:`phasemod.detection.limits.LIMIT_COLUMNS` rows of many targets;
        may be empty (every target failed or was unsuitable).
    path : str or Path
    title : str, optional
    max_lines : int, optional
        Most targets drawn as thin lines: beyond it, every k-th target of the
        sorted ids (the legend says how many); the median and the band use
        every target.

    Returns
    -------
    matplotlib.figure.Figure
        One thin line per target drawn (gid ``"target:<id>"``), the median line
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
    names = np.sort(limits["target"].unique())
    drawn = set(names[:: int(np.ceil(len(names) / max_lines))] if len(names) > max_lines else names)
    for target, rows in limits[limits["target"].isin(drawn)].groupby("target", sort=True):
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
        label=f"median of {len(names)} targets" + (f" (lines: {len(drawn)})" if len(drawn) < len(names) else ""),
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

    A middle panel shows the delays' residuals about the fitted model (each
    point averaged over its own window, the fit's linear terms removed) with
    their rms and chi^2 per point at the formal errors.

    Returns
    -------
    matplotlib.figure.Figure
        Artists labelled by ``gid``: ``delays1``/``delays2`` (points),
        ``residuals1``/``residuals2``,
        ``delay_model1``/``delay_model2``, ``rv1``/``rv2`` (points),
        ``rv_model1``/``rv_model2``, ``rv_band1``/``rv_band2``.
    """
    o = _best_orbit(result)
    porb, tp = o["porb"], o["t_p"]
    two = np.isfinite(o["asini2"])
    fig = _figure((7.0, 8.4))
    grid = fig.add_gridspec(3, 1, height_ratios=[3.0, 1.3, 3.0])
    ax_t, ax_p = fig.add_subplot(grid[0]), fig.add_subplot(grid[2])
    rv_t, rv_p = ax_t.twinx(), ax_p.twinx()
    ax_r = fig.add_subplot(grid[1], sharex=ax_t)  # residuals of the delays about the fitted model
    ax_r.axhline(0.0, color="0.5", lw=0.8)
    chi2_text = []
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
        # each point's own averaging window, as the fit's likelihood uses it
        resid = tau - segment_mean_delay(data.time, porb, asini, o["e"], varpi, tp, data.segment_length)
        ax_r.errorbar(data.time, resid, data.tau_err, fmt=".", ms=2, color=colour, alpha=0.5, lw=0.5,
                      gid=f"residuals{k}")
        chi2_text.append(f"star {k}: rms {np.sqrt(np.mean(resid**2)):.3g} s, "
                         f"chi2/N {np.mean((resid / data.tau_err) ** 2):.3g} (formal errors)")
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
    ax_r.set_xlabel("time [BJD - 2400000]")
    ax_r.set_ylabel("residual [s]")
    if chi2_text:
        ax_r.set_title("; ".join(chi2_text), fontsize=7)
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


# --------------------------------------------------------------------------
# Vetting figure of one target: what a referee asks to see before believing a detection
# --------------------------------------------------------------------------
#: Roles of a frequency-table pick in the time delays (:func:`mode_roles`), with their marker style.
MODE_ROLES = {
    "used": ("v", "C0", "mode used for the delays"),
    "left_out": ("v", "C1", "mode left out (short segments do not resolve it)"),
    "sidelobe": ("^", "C2", "orbital sidelobe (kept in the light curve)"),
    "partner": ("d", "C4", "unresolved partner (fitted per segment)"),
    "subtracted": ("x", "0.45", "other pick (subtracted)"),
}

#: Statuses whose figure draws the detection's model curve as a detection (else as the highest peak).
_DETECTED = ("binary", "long_period_candidate")


def mode_roles(modes: pd.DataFrame, delays: pd.DataFrame, span: float, timedelays: dict | None = None) -> pd.Series:
    """What the time-delay stage did with each pick of a frequency table.

    Parameters
    ----------
    modes : pandas.DataFrame
        The target's frequency table (:func:`phasemod.timedelays.hound.find_modes`):
        ``frequency`` [c/d], ``amplitude`` [mmag], ``use``.
    delays : pandas.DataFrame
        The target's time delays; a pick is ``used`` if its frequency has
        per-mode rows there.
    span : float
        Time span of the light curve [d] (the sidelobe tolerance, 1.5 / span).
    timedelays : dict, optional
        The ``timedelays`` settings (``segment_length`` [d],
        ``partner_min_ratio``, ``min_orbital_period`` [d]); defaults if omitted.

    Returns
    -------
    pandas.Series
        One of :data:`MODE_ROLES` per row of ``modes`` (same index):
        ``used``, ``left_out`` (``use`` but no delays: the orbit-adapted
        segments do not resolve it), ``sidelobe`` (a recognised
        phase-modulation sidelobe, as :func:`phasemod.timedelays.hound.target_time_delays`
        recognises it), ``partner`` (an unresolved partner fitted in every
        segment), ``subtracted``.
    """
    opts = settings({"timedelays": dict(timedelays or {})})["timedelays"]
    freq = modes["frequency"].to_numpy(dtype=float)
    use = modes["use"].to_numpy().astype(bool)
    per_mode = delays[delays["mode"].astype(str) != "mean"] if "mode" in delays else delays.iloc[:0]
    measured = np.unique(per_mode["frequency"].to_numpy(dtype=float)) if "frequency" in per_mode else np.array([])
    tol = 0.1 / span if span > 0 else 1e-6
    in_delays = np.array([measured.size > 0 and np.min(np.abs(measured - f)) < tol for f in freq], dtype=bool)
    near, sidelobe = partners_and_sidelobes(modes, opts, span)
    roles = np.where(
        use & in_delays, "used",
        np.where(use, "left_out", np.where(sidelobe, "sidelobe", np.where(near, "partner", "subtracted"))),
    )
    return pd.Series(roles, index=modes.index, name="role")


def _envelope(freq, amp, n_bins=3000):
    """The spectrum reduced to the maximum of each of ``n_bins`` bins (peaks kept) for drawing."""
    if freq.size <= 2 * n_bins:
        return freq, amp
    k = freq.size // n_bins
    m = (freq.size // k) * k
    blocks = amp[:m].reshape(-1, k)
    idx = np.argmax(blocks, axis=1) + np.arange(blocks.shape[0]) * k
    return freq[idx], amp[idx]


def _mark_modes(ax, modes, roles, lo=-np.inf, hi=np.inf, legend=True):
    """Markers at each pick's (frequency, amplitude), one artist per role; close pairs ringed."""
    f = modes["frequency"].to_numpy(dtype=float)
    a = modes["amplitude"].to_numpy(dtype=float)
    inside = (f >= lo) & (f <= hi)
    suffix = "" if legend else "_zoom"
    for role, (marker, colour, text) in MODE_ROLES.items():
        sel = inside & (roles.to_numpy() == role)
        if sel.any():
            ax.plot(f[sel], 1.08 * a[sel], marker, color=colour, ms=6, ls="none", gid=f"modes_{role}{suffix}",
                    label=f"{text} ({int(sel.sum())})" if legend else None)
    pair = inside & (modes["close_pair"].to_numpy() >= 0) if "close_pair" in modes else np.zeros(f.size, bool)
    if pair.any():
        ax.plot(f[pair], a[pair], "o", mfc="none", mec="C3", ms=9, ls="none", gid=f"close_pairs{suffix}",
                label=f"close pair, < 1/segment apart ({int(pair.sum())})" if legend else None)


def _spectrum_panels(ax, ax_zoom, time, flux, modes, roles, frequencies, seg, peak_frequency, detected):
    """Panel (a): amplitude spectrum of the high-passed light curve with the picks marked, and a zoom."""
    f_modes = modes["frequency"].to_numpy(dtype=float)
    lo = min(float(frequencies["fmin"]), float(np.min(f_modes)) - 1.0) if len(modes) else float(frequencies["fmin"])
    hi = max(float(frequencies["fmax"]), float(np.max(f_modes)) + 1.0) if len(modes) else float(frequencies["fmax"])
    lo = max(lo, 0.0)
    grid, amp = amplitude_spectrum(time, flux, fmin=lo, fmax=hi, oversample=5)
    ef, ea = _envelope(grid, amp)
    ax.plot(ef, ea, "k-", lw=0.5, gid="lc_spectrum")
    _mark_modes(ax, modes, roles)
    nyquist = 0.5 / float(np.median(np.diff(np.sort(time)))) if time.size > 1 else np.nan
    if lo < nyquist < hi:  # peaks beyond it in long-cadence data are mostly reflections of the modes
        ax.axvline(nyquist, color="0.6", ls=":", lw=0.8, gid="nyquist", label=f"Nyquist {nyquist:.2f} c/d")
    ax.set_xlim(lo, hi)
    ax.set_ylim(0, 1.25 * max(float(np.max(amp)), float(modes["amplitude"].max()) if len(modes) else 0.0))
    ax.set_xlabel("frequency [c/d]")
    ax.set_ylabel("amplitude [mmag]")
    ax.legend(fontsize=6, loc="upper right", ncol=2)
    ax.set_title("(a) amplitude spectrum of the high-passed light curve", fontsize=8, loc="left")
    # zoom on the strongest used mode, one segment's resolution either side
    used = modes[roles.to_numpy() == "used"]
    ref = used if len(used) else modes
    if not len(ref):
        ax_zoom.set_axis_off()
        return
    f0 = float(ref.loc[ref["amplitude"].idxmax(), "frequency"])
    half = 1.5 / seg
    zg, za = amplitude_spectrum(time, flux, fmin=max(f0 - half, 0.0), fmax=f0 + half, oversample=10)
    ax_zoom.plot(zg - f0, za, "k-", lw=0.6, gid="lc_spectrum_zoom")
    shifted = modes.assign(frequency=modes["frequency"] - f0)
    _mark_modes(ax_zoom, shifted, roles, -half, half, legend=False)
    for k in (-1, 1):
        ax_zoom.axvline(k / seg, color="0.6", ls=":", lw=0.8)
    if detected and np.isfinite(peak_frequency) and peak_frequency < half:
        for k in (-1, 1):  # where the orbit's first sidelobes would be
            ax_zoom.axvline(k * peak_frequency, color="C2", ls="--", lw=0.8,
                            gid="expected_sidelobes" if k == 1 else None)
    ax_zoom.set_xlim(-half, half)
    ax_zoom.set_ylim(0, 1.25 * float(np.max(za)))
    ax_zoom.set_xlabel(f"frequency - {f0:.4f} [c/d]")
    ax_zoom.set_title("(a') strongest mode; dotted: 1/segment", fontsize=7, loc="left")


def _model_basis(f0, spurious, mid, half_span, degree=None):
    """``basis(t)``: offset, gradient, prewhitened sinusoids and a sinusoid at ``f0`` (or a polynomial)."""

    def basis(tt):
        x = (np.asarray(tt, float) - mid) / half_span
        cols = [legendre_basis(x, 1 if degree is None else degree)]
        for f in spurious:
            cols.append(np.column_stack([np.cos(2 * np.pi * f * (tt - mid)), np.sin(2 * np.pi * f * (tt - mid))]))
        if degree is None and np.isfinite(f0):
            cols.append(np.column_stack([np.cos(2 * np.pi * f0 * (tt - mid)), np.sin(2 * np.pi * f0 * (tt - mid))]))
        return np.column_stack(cols)

    return basis


def _wls(basis, t, y, e):
    """Weighted least-squares coefficients of ``basis(t)`` to ``y`` with errors ``e``."""
    a = basis(t) / e[:, None]
    coef, *_ = np.linalg.lstsq(a, y / e, rcond=None)
    return coef


def _mode_groups(delays):
    """[(label, frequency, time, tau, tau_err)] of the per-mode delays, finite rows, sorted by time."""
    if "mode" not in delays:
        return []
    out = []
    per = delays[delays["mode"].astype(str) != "mean"]
    for label, g in per.groupby(per["mode"].astype(str), sort=True):
        t, y, e = (g[c].to_numpy(dtype=float) for c in ("time", "tau", "tau_err"))
        ok = np.isfinite(t) & np.isfinite(y) & np.isfinite(e) & (e > 0)
        order = np.argsort(t[ok], kind="stable")
        freq = float(g["frequency"].iloc[0]) if "frequency" in g else np.nan
        out.append((label, freq, t[ok][order], y[ok][order], e[ok][order]))
    return out


def _delay_panel(ax, groups, t, y, e, row, cfg):
    """Panel (b): each mode's delays, the weighted mean with errors, the detection's model curve."""
    for k, (label, freq, tm, ym, _) in enumerate(groups):
        ax.plot(tm, ym, "-", marker=".", ms=2, lw=0.5, alpha=0.45, color=f"C{k % 10}", gid=f"mode_delays:{label}",
                label=f"{freq:.3f} c/d" if np.isfinite(freq) else label)
    points, _, (bars,) = ax.errorbar(t, y, e, fmt="ko", ms=2.5, lw=0.7, label="weighted mean", zorder=5)
    points.set_gid("mean_delays")
    bars.set_gid("mean_delay_errors")
    status, method = str(row.get("status", "")), str(row.get("detection_method", ""))
    f0 = float(row.get("peak_frequency", np.nan))
    spurious = spurious_list(row)
    mid, half = 0.5 * (t[0] + t[-1]), 0.5 * (t[-1] - t[0])
    fine = np.linspace(t[0], t[-1], 2000)
    if method == "curvature":
        basis = _model_basis(np.nan, spurious, mid, half, degree=cfg.curvature_degree)
        text, gid = f"degree-{cfg.curvature_degree} polynomial (curvature)", "curvature_fit"
    else:
        basis = _model_basis(f0, spurious, mid, half)
        what = "detection" if status in _DETECTED else "highest peak, not significant"
        text, gid = f"sinusoid at P = {1 / f0:.4g} d ({what})", "peak_sinusoid"
    if np.isfinite(f0) or method == "curvature":
        coef = _wls(basis, t, y, e)
        ax.plot(fine, basis(fine) @ coef, "r-" if status in _DETECTED else "r:", lw=1.5, gid=gid, label=text,
                zorder=6)
    if method == "sign_blind" and np.isfinite(f0):  # the mean cancels: each mode's own fit shows the two signs
        for k, (label, _, tm, ym, em) in enumerate(groups):
            if tm.size > 6:
                b = _model_basis(f0, spurious, mid, half)
                ax.plot(fine, b(fine) @ _wls(b, tm, ym, em), "-", lw=1.0, color=f"C{k % 10}", gid=f"mode_fit:{label}")
    ax.set_xlabel("time [BJD - 2400000]")
    ax.set_ylabel("time delay [s]")
    ax.legend(fontsize=6, loc="upper right", ncol=min(6, len(groups) + 2), framealpha=0.6)
    ax.set_title("(b) time delays: each mode, their weighted mean, and the detection's curve", fontsize=8,
                 loc="left")


def _periodogram_panel(ax, t, y, e, seg, row, cfg):
    """Panel (c): the time-delay amplitude spectrum (as the detection searched it) with threshold, peak and FAP."""
    spurious = spurious_list(row)
    search = DelaySearch(t, e, seg, cfg, prewhiten=spurious)
    amp = search.amplitudes(y)[:, 0]
    if spurious:
        raw = DelaySearch(t, e, seg, cfg)
        ax.plot(raw.freq, raw.amplitudes(y)[:, 0], "-", color="0.7", lw=0.6, gid="td_spectrum_raw",
                label="before prewhitening")
        for k, f in enumerate(spurious):
            ax.axvline(f, color="C1", ls="--", lw=0.8, gid="spurious", label="prewhitened (not common to all modes)"
                       if k == 0 else None)
    ax.plot(search.freq, amp, "k-", lw=0.8, gid="td_spectrum", label="amplitude spectrum of the mean delays")
    noise = float(row.get("noise", np.nan))
    thr = float(row.get("snr_threshold", cfg.snr_threshold))
    if np.isfinite(noise):
        ax.axhline(noise, color="0.4", ls=":", lw=0.8, gid="noise", label=f"noise {noise:.3g} s")
        ax.axhline(thr * noise, color="C3", ls="--", lw=1.0, gid="threshold", label=f"threshold: S/N {thr:g}")
    f0 = float(row.get("peak_frequency", np.nan))
    if np.isfinite(f0):
        a0 = float(search.amplitude_at(y, [f0])[0, 0])
        ax.plot([f0], [a0], "v", color="C3", ms=8, gid="peak", label=f"peak, P = {1 / f0:.4g} d")
    text = f"S/N = {row.get('snr', np.nan):.2f}, FAP = {row.get('fap', np.nan):.2g}"
    if str(row.get("detection_method", "")) == "sign_blind":
        text = f"coherent search: {text}; {row.get('status', '')} by the sign-blind search (d)"
    else:
        text = f"{text}: {row.get('status', '')} ({row.get('detection_method', '')})"
    ax.set_xlim(0, search.fmax * 1.02)
    ax.set_ylim(0, 1.3 * max(float(np.max(amp)), thr * noise if np.isfinite(noise) else 0.0))
    ax.set_xlabel("orbital frequency [c/d]")
    ax.set_ylabel("amplitude [s]")
    legend = ax.legend(fontsize=6, loc="upper right", title=text, title_fontsize=8, framealpha=0.85)
    legend.get_title().set_gid("fap_text")
    ax.set_title("(c) time-delay periodogram (weighted-mean delays, as searched)", fontsize=8, loc="left")


def _sign_blind_threshold(n, bandwidth, fap):
    """S at which the sign-blind FAP (W sqrt(S) trials of a Gamma(n) tail) equals ``fap``."""

    def excess(s):
        p = stats.gamma.sf(s, n)
        return -np.expm1(bandwidth * np.sqrt(max(s, 1.0)) * np.log1p(-min(p, 1.0 - 1e-16))) - fap

    lo, hi = float(n), float(n)
    while excess(hi) > 0 and hi < 1e4:
        hi *= 2.0
    return float(optimize.brentq(excess, lo, hi)) if excess(lo) > 0 > excess(hi) else np.nan


def _sign_blind_panel(ax, groups, seg, row, cfg):
    """Panel (d): the sign-blind statistic (two pulsating stars) with its peak, expectation and threshold."""
    curves = [(tm, ym, em) for _, _, tm, ym, em in groups]
    freq, power, n, bandwidth = sign_blind_spectrum(curves, seg, cfg, spurious_list(row))
    shown = np.where(np.isfinite(power), power, np.nan)
    ax.plot(freq, shown, "k-", lw=0.8, gid="sign_blind", label=f"S(f), {n} modes' powers added")
    ax.axhline(n, color="0.4", ls=":", lw=0.8, gid="sign_blind_mean", label=f"white-noise mean ({n})")
    s_thr = _sign_blind_threshold(n, bandwidth, cfg.sign_blind_fap) if n >= 2 else np.nan
    if np.isfinite(s_thr):
        ax.axhline(s_thr, color="C3", ls="--", lw=1.0, gid="sign_blind_threshold",
                   label=f"threshold: FAP {cfg.sign_blind_fap:g}")
    p_sb = float(row.get("sign_blind_period", np.nan))
    if np.isfinite(p_sb):
        ax.plot([1 / p_sb], [float(row.get("sign_blind_power", np.nan))], "v", color="C3", ms=8,
                gid="sign_blind_peak", label=f"peak, P = {p_sb:.4g} d")
    if freq.size:
        ax.set_xlim(0, freq[-1] * 1.02)
    ax.set_xlabel("orbital frequency [c/d]")
    ax.set_ylabel("sign-blind power S")
    legend = ax.legend(fontsize=6, loc="upper right", title=f"sign-blind FAP = {row.get('sign_blind_fap', np.nan):.2g}",
                       title_fontsize=8, framealpha=0.85)
    legend.get_title().set_gid("sign_blind_text")
    ax.set_title("(d) sign-blind statistic: the modes' delay powers added (two pulsating stars)", fontsize=8,
                 loc="left")


def vetting_figure(modes: pd.DataFrame, time, flux, delays: pd.DataFrame, row, config=None, path=None,
                   target: str | None = None) -> Figure:
    """The vetting figure of one target: spectrum with the modes, delays with the curve, the search.

    What a referee asks to see before believing a candidate (issue 14):

    (a) the amplitude spectrum [mmag] of the high-passed light curve against
        frequency [c/d], each pick of the frequency table marked by its role
        (:func:`mode_roles`: used for the delays, left out, recognised
        orbital sidelobe, fitted partner, subtracted), close pairs (closer
        than 1/segment) ringed; beside it a zoom of one segment's resolution
        about the strongest used mode, with the detection's first sidelobes
        ``nu +- 1/P`` dashed;
    (b) each mode's time delays [s] against time [BJD - 2400000], their
        weighted mean with errors, and the detection's curve fitted to the
        mean by weighted least squares (offset + gradient + prewhitened
        spurious sinusoids + a sinusoid at the peak period; a polynomial of
        ``curvature_degree`` for a curvature detection; dotted for the
        highest peak of a non-detection); for a sign-blind detection each
        mode's own sinusoid too;
    (c) the amplitude spectrum [s] of the weighted-mean delays against
        orbital frequency [c/d], exactly as
        :class:`phasemod.detection.search.DelaySearch` searched it
        (prewhitened frequencies fitted out; the curve before that in grey),
        with the noise, the threshold ``snr_threshold x noise``, the peak
        and the S/N and FAP written on it;
    (d) only when ``row["detection_method"] == "sign_blind"``: the
        sign-blind statistic S(f) (:func:`phasemod.detection.signblind.sign_blind_spectrum`) with its
        white-noise mean, the threshold of ``detect.sign_blind_fap`` and the peak.

    Parameters
    ----------
    modes : pandas.DataFrame
        The target's frequency table (``frequency`` [c/d], ``amplitude``
        [mmag], ``use``, ``close_pair``).
    time, flux : array_like
        The high-passed light curve: BJD - 2400000 [d] and flux [mmag].
    delays : pandas.DataFrame
        The target's time delays (per-mode and ``mean`` rows: ``time`` [d],
        ``tau`` [s], ``tau_err`` [s], ``frequency`` [c/d]).
    row : mapping
        The target's detection row (:func:`phasemod.detection.classify`).
    config : mapping, optional
        Survey settings (``frequencies``, ``timedelays``, ``detect``; any
        subset, :func:`phasemod.config.settings`); must be those the
        detection ran with for panel (c) to be its search.
    path : str or Path, optional
        Output file (format from the suffix); not written if omitted.
    target : str, optional
        For the title (default ``row["target"]``).

    Returns
    -------
    matplotlib.figure.Figure
        Artists labelled by ``gid``: ``lc_spectrum``, ``modes_<role>`` (x
        data: the picks' frequencies [c/d]), ``close_pairs``,
        ``lc_spectrum_zoom``, ``expected_sidelobes``; ``mode_delays:<mode>``,
        ``mean_delays`` (points; ``mean_delay_errors`` their bars), ``peak_sinusoid`` or ``curvature_fit``,
        ``mode_fit:<mode>``; ``td_spectrum``, ``td_spectrum_raw``,
        ``spurious``, ``noise``, ``threshold`` (y: snr_threshold x noise
        [s]), ``peak`` (x: peak frequency [c/d]), ``fap_text``;
        ``sign_blind``, ``sign_blind_mean``, ``sign_blind_threshold``,
        ``sign_blind_peak``, ``sign_blind_text``.  Axes are labelled by
        ``gid`` too: ``ax:spectrum``, ``ax:zoom``, ``ax:delays``,
        ``ax:periodogram``, ``ax:sign_blind``.
    """
    cfg_all = settings(config)
    cfg = DetectConfig.from_mapping(cfg_all["detect"])
    row = dict(row)
    time, flux = np.asarray(time, dtype=float), np.asarray(flux, dtype=float)
    seg = segment_length_of(delays, float(cfg_all["timedelays"]["segment_length"]))
    span = float(time.max() - time.min()) if time.size else 0.0
    roles = mode_roles(modes, delays, span, cfg_all["timedelays"])
    sign_blind = str(row.get("detection_method", "")) == "sign_blind"
    # fixed margins, not the constrained layout: half the drawing time of a figure made per target
    fig = Figure(figsize=(10.0, 12.5 if sign_blind else 10.0))
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(4 if sign_blind else 3, 4, left=0.07, right=0.985, bottom=0.05,
                            top=0.935 if sign_blind else 0.92, hspace=0.38, wspace=0.3)
    ax_spec, ax_zoom = fig.add_subplot(grid[0, :3], gid="ax:spectrum"), fig.add_subplot(grid[0, 3], gid="ax:zoom")
    ax_delay = fig.add_subplot(grid[1, :], gid="ax:delays")
    ax_pgram = fig.add_subplot(grid[2, :], gid="ax:periodogram")
    periodic = str(row.get("status", "")) in _DETECTED and str(row.get("detection_method", "")) != "curvature"
    _spectrum_panels(ax_spec, ax_zoom, time, flux, modes, roles, cfg_all["frequencies"], seg,
                     float(row.get("peak_frequency", np.nan)), periodic)
    t, y, e = mean_delays(delays)
    groups = _mode_groups(delays)
    if t.size >= 2:
        _delay_panel(ax_delay, groups, t, y, e, row, cfg)
    try:
        _periodogram_panel(ax_pgram, t, y, e, seg, row, cfg)
    except ValueError as exc:  # too few segments for a search: say so on the panel
        ax_pgram.text(0.5, 0.5, f"no time-delay search: {exc}", transform=ax_pgram.transAxes, ha="center",
                      fontsize=8, gid="note")
    if sign_blind:
        _sign_blind_panel(fig.add_subplot(grid[3, :], gid="ax:sign_blind"), groups, seg, row, cfg)
    name = target or str(row.get("target", ""))
    reason = str(row.get("reason", ""))
    fig.suptitle(f"{name}: {row.get('status', '')}\n{reason[:160] + ('...' if len(reason) > 160 else '')}",
                 fontsize=9)
    if path is not None:  # 1000 x 1000 pixels: ~0.2 MB a figure, one per candidate
        _save(fig, path, dpi=100)
    return fig
