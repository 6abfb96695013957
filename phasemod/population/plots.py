"""Figures of the population tables (:mod:`phasemod.population.statistics`).

Each function draws one figure from the tables alone (no survey state) on a
:class:`matplotlib.figure.Figure` with the Agg canvas, and writes it to
``path``; an empty table gives a figure with a note, never an error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from phasemod.constants import MJUP_IN_MSUN

__all__ = ["plot_fraction", "plot_ep", "plot_mass_function", "plot_mass_ratio", "population_figures"]

BROWN_DWARF = (13.0 * MJUP_IN_MSUN, 0.08)


def _save(fig, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def _note(ax, text):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=9, color="0.4")


def plot_fraction(table: pd.DataFrame, axis: str, path, completeness: pd.DataFrame | None = None):
    """Binary fraction per bin (posterior median, 68 per cent interval; 95 per cent bound where nothing was found).

    Parameters
    ----------
    table : pandas.DataFrame
        ``fraction_period`` (``axis="porb"``) or ``fraction_mass`` (``axis="m2"``).
    axis : {"porb", "m2"}
    path : path
        Output PNG.
    completeness : pandas.DataFrame, optional
        ``survey_completeness``: the sample's mean completeness drawn on a second axis.
    """
    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot(111)
    limit = table[table["kind"] == "lower_limit"] if "kind" in table else table.iloc[:0]
    joint = table[table["kind"] == "joint"].reset_index(drop=True) if "kind" in table else table.iloc[:0]
    table = table[~table["kind"].isin(["lower_limit", "joint"])] if "kind" in table else table
    lo, hi = (table["porb_lo"], table["porb_hi"]) if axis == "porb" else (table["m2_lo"], table["m2_hi"])
    if len(table):
        lo, hi = lo.to_numpy(float), hi.to_numpy(float)
        mid = np.sqrt(lo * hi)
        found = (table["n_detected_mean"] > 0).to_numpy()
        table = table.reset_index(drop=True)
        ax.errorbar(mid[found], table["fraction"][found],
                    yerr=[table["fraction_err_minus"][found], table["fraction_err_plus"][found]],
                    xerr=[(mid - lo)[found], (hi - mid)[found]], fmt="o", color="C0", capsize=2,
                    label="completeness-corrected (median, 68%)")
        if (~found).any():
            ax.errorbar(mid[~found], table["fraction_upper95"][~found], xerr=[(mid - lo)[~found], (hi - mid)[~found]],
                        yerr=0.03 * max(float(table["fraction_upper95"].max()), 0.1), uplims=True, fmt="none",
                        color="C0", label="none found: 95% upper bound")
        if len(joint) == len(table):  # the bins inferred together, drawn a little to the right
            jx = mid * (hi / lo) ** 0.12
            ax.errorbar(jx, joint["fraction"], yerr=[joint["fraction_err_minus"], joint["fraction_err_plus"]],
                        fmt="s", ms=4, color="C1", capsize=2, label="all bins jointly (inclinations deconvolved)")
        ax.step(np.r_[lo, hi[-1]], np.r_[table["fraction_raw"].to_numpy(), table["fraction_raw"].iloc[-1]],
                where="post", color="0.5", lw=1, label="detected / searched (raw)")
        for x, n in zip(mid, table["n_detected"]):
            ax.annotate(f"{n}", (float(x), 0), xytext=(0, 3), textcoords="offset points", ha="center", fontsize=7, color="0.3")
        if len(limit):  # orbits longer than the data: a lower limit, drawn right of the bins
            x = float(hi[-1]) * 1.8
            ax.errorbar([x], limit["fraction"].to_numpy(), yerr=0.03 * max(float(table["fraction_upper95"].max()), 0.1),
                        lolims=True, fmt="^", color="C2", label=f"P > {limit['porb_lo'].iloc[0]:.0f} d (span / min cycles): "
                        f"{int(limit['n_detected'].iloc[0])} long-period, lower limit")
            ax.annotate(f"{int(limit['n_detected'].iloc[0])}", (x, 0), xytext=(0, 3), textcoords="offset points",
                        ha="center", fontsize=7, color="C2")
            ax.set_xlim(float(lo[0]) / 1.3, x * 1.5)
        ax.set_xscale("log")
        top = np.nanmax(np.r_[table["fraction"] + table["fraction_err_plus"], table["fraction_upper95"],
                              joint["fraction"] + joint["fraction_err_plus"],
                              limit["fraction"] + limit["fraction_err_plus"], 0.05])
        ax.set_ylim(0, 1.45 * top)  # room for the legend
    else:
        _note(ax, "no bins")
    if axis == "m2":
        ax.axvspan(*BROWN_DWARF, color="0.9", zorder=0, label="brown dwarfs")
        ax.set_xlabel("companion mass m2 [Msun] (isotropic inclinations)")
        span = f"P = {table['porb_lo'].iloc[0]:g}-{table['porb_hi'].iloc[0]:g} d" if len(table) else ""
        ax.set_title(f"binary fraction against companion mass ({span})", fontsize=10)
    else:
        ax.set_xlabel("orbital period [d]")
        rng = f"m2 = {table['m2_lo'].iloc[0]:g}-{table['m2_hi'].iloc[0]:g} Msun" if len(table) else ""
        ax.set_title(f"binary fraction against period ({rng})", fontsize=10)
    ax.set_ylabel("fraction of searched targets per bin")
    if completeness is not None and len(completeness):
        c = completeness[(completeness["axis"] == axis) & np.isfinite(completeness["completeness_mean"])]
        if len(c):
            ax2 = ax.twinx()
            ax2.plot(c[axis], c["completeness_mean"], color="C3", lw=1, ls="--", label="mean completeness")
            ax2.fill_between(c[axis], c["completeness_p16"], c["completeness_p84"], color="C3", alpha=0.1, lw=0)
            ax2.set_ylim(0, 1.05)
            ax2.set_ylabel("completeness (mean, 16-84% of targets)", color="C3", fontsize=8)
    ax.legend(fontsize=7, loc="upper left", ncol=2, framealpha=0.8)
    fig.tight_layout()
    return _save(fig, path)


def plot_ep(systems: pd.DataFrame, completeness: pd.DataFrame, summary: pd.DataFrame, path):
    """The e-P diagram of the candidates, over the sample's completeness against period and eccentricity.

    The grey shade is 1 - the sample's mean completeness at (P, e) for
    companions in ``m2_range`` (darker: fewer companions would have been
    found; an eccentric orbit's first harmonic is smaller), with its 50 and
    90 per cent contours; where the table has no (P, e) map (axis porb_e),
    the shade is the e-averaged completeness against period.  The dotted lines
    are twice the median segment length (shorter orbits are not sampled by the
    time delays) and the median span of the delays (longer ones show less than
    a cycle).
    """
    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot(111)
    c = completeness[np.isfinite(completeness["completeness_mean"])] if len(completeness) else completeness
    ep = c[c["axis"] == "porb_e"] if len(c) else c
    c = c[c["axis"] == "porb"] if len(c) else c
    if len(ep):
        grid = ep.pivot_table(index="e", columns="porb", values="completeness_mean")
        p, e = grid.columns.to_numpy(float), grid.index.to_numpy(float)
        ax.pcolormesh(p, e, 1.0 - grid.to_numpy(), cmap="Greys", vmin=0, vmax=1 / 0.35, shading="gouraud")
        lines = ax.contour(p, e, grid.to_numpy(), levels=[0.5, 0.9], colors=["C3", "C1"], linewidths=1)
        ax.clabel(lines, fmt={0.5: "50%", 0.9: "90%"}, fontsize=7)
    elif len(c):
        p = c["porb"].to_numpy()
        edges = np.sqrt(p[:-1] * p[1:])
        edges = np.r_[p[0], edges, p[-1]]
        for k in range(len(p)):
            ax.axvspan(edges[k], edges[k + 1], color="0.5", alpha=0.35 * (1 - float(c["completeness_mean"].iloc[k])), lw=0)
    items = summary.set_index("item")["value"] if len(summary) else pd.Series(dtype=float)
    for key, label in (("median_segment_days", "2 x segment"), ("median_span_days", "span")):
        v = items.get(key, np.nan)
        if np.isfinite(v):
            x = 2 * v if key == "median_segment_days" else v
            ax.axvline(x, color="k", ls=":", lw=1)
            ax.text(x, 0.97, label, rotation=90, va="top", ha="right", fontsize=7)
    if len(systems):
        for pulsators, marker, label in ((1, "o", "PB1"), (2, "s", "PB2")):
            s = systems[systems["pulsators"] == pulsators]
            if len(s):
                v = {k: s[k].to_numpy(float) for k in ("porb", "e", "porb_err_minus", "porb_err_plus",
                                                         "e_err_minus", "e_err_plus")}
                ax.errorbar(v["porb"], v["e"], xerr=[v["porb_err_minus"], v["porb_err_plus"]],
                            yerr=[v["e_err_minus"], v["e_err_plus"]], fmt=marker, ms=4, capsize=1.5, label=label)
        ax.legend(fontsize=7, loc="upper left")
    else:
        _note(ax, "no candidates")
    ax.set_xscale("log")
    span = ep if len(ep) else c
    if len(span):
        ax.set_xlim(span["porb"].min(), span["porb"].max())
    ax.set_ylim(0, 1)
    ax.set_xlabel("orbital period [d]")
    ax.set_ylabel("eccentricity")
    ax.set_title("e-P diagram (shade: 1 - mean completeness at (P, e); contours 50, 90%)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def _hist(ax, h, quantity, color, label, log=False):
    rows = h[h["quantity"] == quantity]
    if not len(rows):
        return
    x = np.sqrt(rows["lo"] * rows["hi"]) if log else (rows["lo"] + rows["hi"]) / 2
    ax.stairs(rows["n"], np.r_[rows["lo"].to_numpy(), rows["hi"].iloc[-1]], color=color, label=label)
    show = rows["n"] > 0
    show = show.to_numpy()
    ax.errorbar(np.asarray(x)[show], rows["n"].to_numpy()[show],
                yerr=[rows["n_err_minus"].to_numpy()[show], rows["n_err_plus"].to_numpy()[show]], fmt="none",
                color=color, capsize=1.5, lw=0.8)


def _histogram_figure(path, draw, xlabel: str, title: str, log: bool = False):
    """A distribution figure: ``draw(ax)`` draws it and returns False where there is nothing to draw."""
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.add_subplot(111)
    if draw(ax):
        ax.legend(fontsize=7)
    else:
        _note(ax, "no candidates")
    if log:
        ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("systems per bin")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_mass_function(histograms: pd.DataFrame, path):
    """Distribution of f(M) (counts at the medians with Poisson errors, and completeness-weighted)."""
    h = histograms[histograms["quantity"] == "mass_function"] if len(histograms) else histograms

    def draw(ax):
        if not (len(h) and h["n"].sum()):
            return False
        _hist(ax, histograms, "mass_function", "C0", "candidates (Poisson 68%)", log=True)
        ax.stairs(h["n_corrected"], np.r_[h["lo"].to_numpy(), h["hi"].iloc[-1]], color="C1", ls="--",
                  label="weighted by 1 / completeness")
        return True

    return _histogram_figure(path, draw, "mass function f(M) [Msun]", "mass functions", log=True)


def plot_mass_ratio(histograms: pd.DataFrame, path):
    """Distribution of q: measured (PB2), minimum (sin i = 1) and over isotropic inclinations."""

    def draw(ax):
        if not (len(histograms) and histograms[histograms["quantity"] == "q"]["n"].sum()):
            return False
        _hist(ax, histograms, "q_min", "0.5", "q_min = m2_min / m1 (sin i = 1)")
        _hist(ax, histograms, "q", "C0", "q over isotropic inclinations (median)")
        _hist(ax, histograms, "q_measured", "C3", "q measured (PB2)")
        rows = histograms[histograms["quantity"] == "q"]
        x = (rows["lo"] + rows["hi"]) / 2
        ax.errorbar(x + 0.02, rows["n_draws_mean"], yerr=rows["n_draws_std"], fmt=".", color="C0", ms=3, lw=0.6,
                    label="q: mean and spread over posterior draws")
        return True

    return _histogram_figure(path, draw, "mass ratio q = m2 / m1", "mass ratios")


def population_figures(tables: dict, folder, prefix: str = "") -> dict:
    """Every population figure of :func:`phasemod.population.statistics.population_tables` into ``folder``.

    Parameters
    ----------
    tables : dict
        The tables (each a DataFrame or a (DataFrame, columns) pair).
    folder : path
        Output folder.
    prefix : str
        Prepended to every file name (``{prefix}{name}.png``).

    Returns
    -------
    dict
        ``{name: path}`` for ``fraction_period``, ``fraction_mass``, ``ep_diagram``,
        ``mass_function`` and ``mass_ratio`` (PNG).
    """
    folder = Path(folder)
    t = {k: v[0] if isinstance(v, tuple) else v for k, v in tables.items()}
    c = t["survey_completeness"]
    return {
        "fraction_period": plot_fraction(t["fraction_period"], "porb", folder / f"{prefix}fraction_period.png", c),
        "fraction_mass": plot_fraction(t["fraction_mass"], "m2", folder / f"{prefix}fraction_mass.png", c),
        "ep_diagram": plot_ep(t["systems"], c, t["summary"], folder / f"{prefix}ep_diagram.png"),
        "mass_function": plot_mass_function(t["histograms"], folder / f"{prefix}mass_function.png"),
        "mass_ratio": plot_mass_ratio(t["histograms"], folder / f"{prefix}mass_ratio.png"),
    }
