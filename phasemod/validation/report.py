"""Hare and hounds at survey scale: score a validation survey against its truth.

The validation survey (``config/validation.yaml``) simulates every target from
its row of the targets table, so that row is the truth.  This module joins the
truth with the survey's catalogues (``targets.parquet``: status, stage and
reason of every target; ``candidates.parquet``: the orbit fits) and computes

* detection completeness (binary found as ``binary`` or
  ``long_period_candidate``) in bins of a1 sin i / c and of P;
* the false-alarm rate on single stars;
* pulls (fit - truth) / (error bar on the side of the truth) per orbital
  element: mean, spread, median and the fractions inside 1 and 2 error bars
  (68 and 95 per cent expected for honest errors);
* biases: median fractional error of P, a1 sin i / c and f(M), median
  difference of e;
* the fraction of fits flagged unconverged;
* failures (``failed`` / ``unsuitable``) by stage and reason;

and writes ``docs/validation.md`` with its figures.  Nothing here is tuned to
the scores: every number is whatever the survey's catalogues say.

Run on a finished validation results folder::

    python -m phasemod.validation --targets config/validation_targets.csv \\
        --results results_validation --report docs/validation.md --figures docs/validation
"""

from __future__ import annotations

import argparse
import datetime as _dt
import platform
import re
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.orbit import mass_function
from phasemod.survey.targets import read_targets
from phasemod.validation.scoring import pull
from phasemod.tables import target_row

__all__ = [
    "PARAMETERS",
    "DETECTED_STATUSES",
    "group_of",
    "truth_table",
    "score_table",
    "wilson_interval",
    "binned_completeness",
    "false_alarm_rate",
    "pull_statistics",
    "pull_summary",
    "period_recovered",
    "bias_summary",
    "convergence_summary",
    "failure_summary",
    "stage_costs",
    "write_report",
    "main",
]

#: Orbital elements scored, with their period for wrapped differences (None: not periodic).
PARAMETERS = {"porb": None, "asini": None, "e": None, "varpi": 2 * np.pi, "phi_p": 1.0, "mass_function": None}

#: Catalogue statuses that count as a detection of a companion.
DETECTED_STATUSES = ("binary", "long_period_candidate")

#: Reference time of the simulator's phi_p [BJD - 2400000] (phasemod.simulate.lightcurve.DEFAULT_T_REF).
TRUTH_T_REF = 55000.0

#: Below this true e, varpi and phi_p are poorly defined and left out of their pulls.
MIN_E_FOR_ANGLES = 0.1


def group_of(target: str) -> str:
    """Experiment group of a validation target: its id up to the first ``_`` (``hare`` = random)."""
    return str(target).split("_", 1)[0]


def _num(row: dict, key: str) -> float:
    value = row.get(key, np.nan)
    try:
        value = float(value)
    except (TypeError, ValueError):
        return np.nan
    return value


def truth_table(targets: pd.DataFrame) -> pd.DataFrame:
    """Truth of every ``source = simulate`` row of a targets table.

    A row is a binary when it has a finite ``porb`` and ``asini > 0`` (as in
    :mod:`phasemod.validation.scoring`).  Missing e, varpi, phi_p take the simulator's
    defaults (0).

    Returns
    -------
    pandas.DataFrame
        target, group, is_binary, porb [d], asini [s], e, varpi [rad],
        phi_p, t_ref [BJD - 2400000], mass_function [Msun], noise_mmag,
        spectrum, pulsators, n_rv.
    """
    if "source" not in targets or "target" not in targets:
        raise ValueError("targets table: needs 'target' and 'source' columns")
    rows = []
    for r in targets[targets["source"] == "simulate"].to_dict("records"):
        porb, asini = _num(r, "porb"), _num(r, "asini")
        binary = bool(np.isfinite(porb) and np.isfinite(asini) and asini > 0)
        e, varpi, phi_p = (0.0 if not np.isfinite(_num(r, k)) else _num(r, k) for k in ("e", "varpi", "phi_p"))
        pulsators = _num(r, "pulsators")
        n_rv = _num(r, "n_rv")
        rows.append({
            "target": str(r["target"]), "group": group_of(r["target"]), "is_binary": binary,
            "porb": porb if binary else np.nan, "asini": asini if binary else np.nan,
            "e": e if binary else np.nan, "varpi": varpi if binary else np.nan,
            "phi_p": phi_p if binary else np.nan, "t_ref": TRUTH_T_REF,
            "mass_function": float(mass_function(porb, asini)) if binary else np.nan,
            "noise_mmag": _num(r, "noise_mmag"), "spectrum": r.get("spectrum", ""),
            "pulsators": int(pulsators) if np.isfinite(pulsators) else 1,
            "n_rv": int(n_rv) if np.isfinite(n_rv) else 0,
        })
    return pd.DataFrame(rows)


def _true_phi_p(truth: dict, t_ref_fit: float) -> float:
    """True phi_p referred to the fit's t_ref (t_p = t_ref + phi_p P is the invariant)."""
    if not np.isfinite(t_ref_fit):
        return truth["phi_p"]
    tp = truth["t_ref"] + truth["phi_p"] * truth["porb"]
    return float(((tp - t_ref_fit) / truth["porb"]) % 1.0)


def score_table(truth: pd.DataFrame, catalogue: pd.DataFrame, candidates: pd.DataFrame) -> pd.DataFrame:
    """One row per simulated target: truth, status, detection, fit and pulls.

    Parameters
    ----------
    truth : pandas.DataFrame
        From :func:`truth_table`.
    catalogue : pandas.DataFrame
        The survey's ``targets.parquet`` (target, status, stage, reason, ...).
    candidates : pandas.DataFrame
        The survey's ``candidates.parquet`` (orbit fits with ``<p>_err_minus``
        / ``<p>_err_plus`` and ``converged``).

    Returns
    -------
    pandas.DataFrame
        The truth columns plus status, stage, reason, detected, correct,
        fitted, converged, and for every element of :data:`PARAMETERS`:
        ``<p>_fit``, ``<p>_pull``.  A target missing from the catalogue has
        status ``missing``.
    """
    rows = []
    for t in truth.to_dict("records"):
        cat = target_row(catalogue, t["target"])
        fit = target_row(candidates, t["target"]) if len(candidates) else {}
        status = cat.get("status", "missing") if cat else "missing"
        detected = status in DETECTED_STATUSES
        row = dict(t)
        row.update(status=status, stage=cat.get("stage", "") if cat else "",
                   reason=cat.get("reason", "") if cat else "", detected=detected,
                   segment_days=_num(cat, "segment_days") if cat else np.nan,
                   correct=detected if t["is_binary"] else status == "not_detected",
                   fitted=bool(fit) and np.isfinite(_num(fit, "porb")),
                   converged=bool(fit.get("converged", False)) if fit else False)
        for name, period in PARAMETERS.items():
            row[f"{name}_fit"] = _num(fit, name) if fit else np.nan
            row[f"{name}_pull"] = np.nan
            if not (t["is_binary"] and row["fitted"]):
                continue
            true = t[name]
            if name == "phi_p":
                true = _true_phi_p(t, _num(fit, "t_ref"))
            if name in ("varpi", "phi_p") and t["e"] < MIN_E_FOR_ANGLES:
                continue
            row[f"{name}_pull"] = pull(fit, name, true, period=period)
        rows.append(row)
    return pd.DataFrame(rows)


def wilson_interval(k: int, n: int, z: float = 1.0) -> tuple[float, float]:
    """Wilson score interval of a binomial fraction k / n (z = 1: the 68 per cent interval).

    Returns (nan, nan) for n = 0.
    """
    if n <= 0:
        return (np.nan, np.nan)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))


def binned_completeness(table: pd.DataFrame, column: str, edges) -> pd.DataFrame:
    """Fraction of true binaries detected in bins of ``column`` (e.g. asini, porb).

    Bins are [edges[i], edges[i+1]); targets outside every bin are left out.
    Failed targets count as not detected.

    Returns
    -------
    pandas.DataFrame
        lo, hi, n, n_detected, fraction, err_lo, err_hi (Wilson 68 per cent).
    """
    edges = np.asarray(edges, dtype=float)
    binaries = table[table["is_binary"]]
    values = binaries[column].to_numpy(float)
    detected = binaries["detected"].to_numpy(bool)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (values >= lo) & (values < hi)
        n, k = int(inside.sum()), int(detected[inside].sum())
        ci = wilson_interval(k, n)
        rows.append({"lo": lo, "hi": hi, "n": n, "n_detected": k, "fraction": k / n if n else np.nan,
                     "err_lo": ci[0], "err_hi": ci[1]})
    return pd.DataFrame(rows)


def false_alarm_rate(table: pd.DataFrame) -> dict:
    """False alarms on true single stars: those the survey calls binary or long-period candidate.

    Targets that failed are left out of the denominator (they were never tested).

    Returns
    -------
    dict
        n_single, n_tested, n_false, rate, ci_lo, ci_hi (Wilson 68 per cent), false_targets.
    """
    singles = table[~table["is_binary"]]
    tested = singles[singles["status"].isin(("binary", "long_period_candidate", "not_detected"))]
    false = tested[tested["detected"]]
    n, k = len(tested), len(false)
    lo, hi = wilson_interval(k, n)
    return {"n_single": len(singles), "n_tested": n, "n_false": k, "rate": k / n if n else np.nan,
            "ci_lo": lo, "ci_hi": hi, "false_targets": list(false["target"])}


def pull_statistics(pulls) -> dict:
    """Summary of a set of pulls: n, mean, std, median, cover68 (|pull| < 1), cover95 (|pull| < 1.96).

    NaNs are dropped.  For honest Gaussian errors mean 0, std 1, cover68 0.683 and cover95 0.95.
    """
    x = np.asarray(pulls, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0, "mean": np.nan, "std": np.nan, "median": np.nan, "cover68": np.nan, "cover95": np.nan}
    return {"n": int(x.size), "mean": float(x.mean()), "std": float(x.std(ddof=1)) if x.size > 1 else np.nan,
            "median": float(np.median(x)), "cover68": float(np.mean(np.abs(x) < 1.0)),
            "cover95": float(np.mean(np.abs(x) < 1.96))}


def period_recovered(table: pd.DataFrame, tolerance: float = 0.05) -> np.ndarray:
    """Fitted binaries whose fitted P lies within ``tolerance`` (fractional) of the true P."""
    return (table["is_binary"] & table["fitted"]
            & (np.abs(table["porb_fit"] / table["porb"] - 1.0) < tolerance)).to_numpy(bool)


def pull_summary(table: pd.DataFrame, mask=None) -> pd.DataFrame:
    """:func:`pull_statistics` per element of :data:`PARAMETERS` over the rows in ``mask`` (default all)."""
    sub = table if mask is None else table[np.asarray(mask, dtype=bool)]
    rows = [{"parameter": name, **pull_statistics(sub[f"{name}_pull"])} for name in PARAMETERS]
    return pd.DataFrame(rows)


def bias_summary(table: pd.DataFrame, mask=None) -> pd.DataFrame:
    """Biases of the fitted elements over fitted binaries (in ``mask``, default all).

    porb, asini, mass_function: fractional error fit / true - 1; e: fit - true.
    Gives the median and the 16/84 per cent points of the error over targets.
    """
    sub = table[table["is_binary"] & table["fitted"]]
    if mask is not None:
        sub = table[np.asarray(mask, dtype=bool) & table["is_binary"] & table["fitted"]]
    rows = []
    for name, kind in (("porb", "fractional"), ("asini", "fractional"), ("mass_function", "fractional"),
                       ("e", "difference")):
        fit, true = sub[f"{name}_fit"].to_numpy(float), sub[name].to_numpy(float)
        err = fit / true - 1.0 if kind == "fractional" else fit - true
        err = err[np.isfinite(err)]
        q = np.percentile(err, [15.9, 50, 84.1]) if err.size else [np.nan] * 3
        rows.append({"parameter": name, "kind": kind, "n": int(err.size), "median": float(q[1]),
                     "p16": float(q[0]), "p84": float(q[2])})
    return pd.DataFrame(rows)


def convergence_summary(table: pd.DataFrame) -> dict:
    """Number of orbit fits and the fraction flagged unconverged."""
    fits = table[table["fitted"]]
    n = len(fits)
    n_bad = int((~fits["converged"].astype(bool)).sum())
    return {"n_fits": n, "n_unconverged": n_bad, "fraction_unconverged": n_bad / n if n else np.nan}


def _reason_kind(reason: str) -> str:
    """A reason with its numbers blanked, so that like failures group together."""
    text = re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", str(reason))
    return text[:90]


def failure_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Targets that ended ``failed``, ``unsuitable`` or ``missing``, counted by status, stage and reason."""
    bad = table[table["status"].isin(("failed", "unsuitable", "missing"))]
    if bad.empty:
        return pd.DataFrame(columns=["status", "stage", "reason", "n", "targets"])
    bad = bad.assign(reason_kind=bad["reason"].map(_reason_kind))
    out = (bad.groupby(["status", "stage", "reason_kind"])["target"]
           .agg(n="count", targets=lambda s: ", ".join(list(s)[:6]) + (" ..." if len(s) > 6 else ""))
           .reset_index().rename(columns={"reason_kind": "reason"}))
    return out.sort_values("n", ascending=False).reset_index(drop=True)


def stage_costs(results) -> pd.DataFrame:
    """Per-stage cost of a finished survey from its Snakemake benchmark files.

    Returns per stage: jobs, wall [s] (sum of job wall times), cpu [s],
    max_rss [MB] (largest job), and science [s] from the status tables where
    present.
    """
    results = Path(results)
    rows = []
    for stage_dir in sorted((results / "benchmarks").glob("*")):
        files = sorted(stage_dir.glob("*.tsv")) if stage_dir.is_dir() else [stage_dir]
        if not files:
            continue
        bench = pd.concat([pd.read_csv(f, sep="\t") for f in files], ignore_index=True)
        stage = stage_dir.stem
        science = np.nan
        status = sorted(results.glob(f"batches/*/status_{stage}.parquet"))
        if status:
            st = pd.concat([pd.read_parquet(f) for f in status], ignore_index=True)
            if "seconds" in st:
                science = float(st.loc[st["stage"] == stage, "seconds"].sum())
        rows.append({"stage": stage, "jobs": len(bench), "wall": float(bench["s"].sum()),
                     "cpu": float(bench["cpu_time"].sum()), "max_rss": float(bench["max_rss"].max()),
                     "science": science})
    return pd.DataFrame(rows)


# ---------------------------------------------------------------- report

def _md_table(df: pd.DataFrame, floatfmt: str = "{:.3g}") -> str:
    """A DataFrame as a Markdown table (no tabulate dependency)."""
    def fmt(v):
        if isinstance(v, (float, np.floating)):
            return "" if not np.isfinite(v) else floatfmt.format(v)
        return str(v).replace("|", "/")
    lines = ["| " + " | ".join(map(str, df.columns)) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


def _figures(table: pd.DataFrame, comp_a: pd.DataFrame, comp_p: pd.DataFrame, mask, figdir: Path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figdir.mkdir(parents=True, exist_ok=True)
    out = {}
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for ax, comp, label in ((axes[0], comp_a, r"$a_1\sin i/c$ [s]"), (axes[1], comp_p, r"$P_{\rm orb}$ [d]")):
        centre = np.sqrt(comp["lo"] * comp["hi"])
        ok = comp["n"] > 0
        ax.errorbar(centre[ok], comp["fraction"][ok],
                    yerr=np.clip([comp["fraction"][ok] - comp["err_lo"][ok],
                                  comp["err_hi"][ok] - comp["fraction"][ok]], 0, None),  # rounding
                    fmt="o-", capsize=2)
        ax.set_xscale("log")
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel(label)
        ax.set_ylabel("fraction detected")
    fig.tight_layout()
    out["completeness"] = figdir / "completeness.png"
    fig.savefig(out["completeness"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(5.5, 4))
    b = table[table["is_binary"]]
    for flag, style, label in ((True, dict(c="C0", marker="o"), "detected"),
                               (False, dict(c="C3", marker="x"), "missed")):
        s = b[b["detected"] == flag]
        ax.scatter(s["porb"], s["asini"], s=14, label=f"{label} ({len(s)})", **style)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$P_{\rm orb}$ [d]")
    ax.set_ylabel(r"$a_1\sin i/c$ [s]")
    ax.legend()
    fig.tight_layout()
    out["detections"] = figdir / "detections.png"
    fig.savefig(out["detections"], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(2, 3, figsize=(10, 5.6))
    grid = np.linspace(-5, 5, 201)
    for ax, name in zip(axes.flat, PARAMETERS):
        x = table.loc[mask, f"{name}_pull"].to_numpy(float)
        x = x[np.isfinite(x)]
        n_out = int(np.sum(np.abs(x) > 5))
        ax.hist(np.clip(x, -5, 5), bins=np.linspace(-5, 5, 26), density=True, alpha=0.7)
        ax.plot(grid, np.exp(-grid ** 2 / 2) / np.sqrt(2 * np.pi), "k-", lw=1)
        ax.set_title(f"{name} (n={x.size}, {n_out} beyond ±5 piled at the ends)", fontsize=8)
        ax.set_xlabel("pull")
    fig.tight_layout()
    out["pulls"] = figdir / "pulls.png"
    fig.savefig(out["pulls"], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    f = table[table["is_binary"] & table["fitted"]]
    for ax, name, label in ((axes[0], "porb", r"$P_{\rm orb}$ [d]"), (axes[1], "asini", r"$a_1\sin i/c$ [s]")):
        c = np.where(f["converged"], "C0", "C1")
        ax.scatter(f[name], f[f"{name}_fit"], s=12, c=c)
        lim = [np.nanmin(f[[name, f"{name}_fit"]].to_numpy()), np.nanmax(f[[name, f"{name}_fit"]].to_numpy())]
        ax.plot(lim, lim, "k-", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"true {label}")
        ax.set_ylabel(f"fitted {label}")
    axes[0].set_title("blue: converged, orange: unconverged", fontsize=8)
    fig.tight_layout()
    out["fit_vs_true"] = figdir / "fit_vs_true.png"
    fig.savefig(out["fit_vs_true"], dpi=110)
    plt.close(fig)
    return out


def _experiment_table(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for r in table[table["group"] != "hare"].to_dict("records"):
        rows.append({
            "target": r["target"], "true": (f"P {r['porb']:g} d, a {r['asini']:g} s, e {r['e']:g}"
                                            if r["is_binary"] else "single"),
            "status": r["status"],
            "1/eta": r["porb"] / r["segment_days"] if r["is_binary"] else np.nan,
            "fit P [d]": r["porb_fit"], "fit a1sini/c [s]": r["asini_fit"], "fit e": r["e_fit"],
            "pull P": r["porb_pull"], "pull a": r["asini_pull"], "pull e": r["e_pull"],
            "converged": ("yes" if r["converged"] else "no") if r["fitted"] else "",
        })
    return pd.DataFrame(rows)


def write_report(table: pd.DataFrame, report, figures, results=None, run_info: str = "") -> str:
    """Write the Markdown validation report and its figures; returns the text.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`score_table`.
    report : str or Path
        Markdown file to write (e.g. ``docs/validation.md``).
    figures : str or Path
        Folder of the figures (e.g. ``docs/validation``); linked relative to the report.
    results : str or Path, optional
        Results folder, for the per-stage costs from its benchmark files.
    run_info : str, optional
        Extra lines (how the run was made, wall time).
    """
    report, figdir = Path(report), Path(figures)
    binaries = table[table["is_binary"]]
    a_edges = np.geomspace(1.0, 1000.0, 10)
    p_edges = np.geomspace(4.0, 4000.0, 10)
    comp_a = binned_completeness(table, "asini", a_edges)
    comp_p = binned_completeness(table, "porb", p_edges)
    far = false_alarm_rate(table)
    recovered = period_recovered(table)
    pulls_all = pull_summary(table, table["is_binary"] & table["fitted"])
    pulls_rec = pull_summary(table, recovered)
    pulls_conv = pull_summary(table, recovered & table["converged"].to_numpy(bool))
    bias = bias_summary(table, recovered)
    bias_all = bias_summary(table)
    conv = convergence_summary(table)
    fails = failure_summary(table)
    status_counts = table.groupby(["is_binary", "status"]).size().rename("n").reset_index()
    status_counts["is_binary"] = status_counts["is_binary"].map({True: "binary", False: "single"})
    figs = _figures(table, comp_a, comp_p, recovered, figdir)
    rel = {k: Path(v).relative_to(report.parent) if report.parent in Path(v).parents else Path(v)
           for k, v in figs.items()}

    n_rand = int((table["group"] == "hare").sum())
    lines = [
        "# Validation: hare and hounds at survey scale",
        "",
        f"Generated by `python -m phasemod.validation` on {_dt.date.today().isoformat()} "
        f"({platform.node() or 'unknown host'}, {platform.machine()}). "
        "Every number below is what the survey's catalogues contain; nothing is tuned to the scorer.",
        "",
        "Reproduce (2 cores):",
        "",
        "```bash",
        "python benchmarks/make_validation_targets.py --n-random 300 --out config/validation_targets.csv",
        ".venv/bin/snakemake all validation --cores 2 --configfile config/validation.yaml",
        "```",
        "",
        f"{len(table)} simulated targets: {len(table) - n_rand} in the paper's experiments and {n_rand} "
        f"random hares; {int(table['is_binary'].sum())} binaries, {int((~table['is_binary']).sum())} single "
        "stars. A binary counts as detected when its status is `binary` or `long_period_candidate`; "
        "a pull is (fit - truth) / (the posterior error bar on the side of the truth).",
    ]
    if run_info:
        lines += ["", run_info]
    lines += [
        "", "## Outcome by truth", "", _md_table(status_counts),
        "", "## Detection completeness", "",
        f"Over all {len(binaries)} binaries: {int(binaries['detected'].sum())} detected "
        f"({100 * binaries['detected'].mean():.1f} per cent). Errors are Wilson 68 per cent intervals; "
        "failed targets count as missed.",
        "", "By a1 sin i / c [s]:", "", _md_table(comp_a), "", "By P [d]:", "", _md_table(comp_p), "",
        f"![completeness]({rel['completeness']})", "", f"![detections]({rel['detections']})",
        "", "## False alarms on single stars", "",
        f"{far['n_false']} of {far['n_tested']} tested single stars ({far['n_single']} in all) were called "
        f"binary or long-period candidate: rate {far['rate']:.3f} (68 per cent interval "
        f"{far['ci_lo']:.3f}-{far['ci_hi']:.3f})"
        + (f"; they are {', '.join(far['false_targets'])}." if far["false_targets"] else "."),
        "", "## Pulls", "",
        f"Fitted binaries whose fitted P is within 5 per cent of the truth ({int(recovered.sum())} of "
        f"{int((table['is_binary'] & table['fitted']).sum())} fitted); cover68 / cover95 are the fractions "
        "with |pull| < 1 and < 1.96 (0.683 and 0.95 for honest errors). varpi and phi_p only where the "
        f"true e >= {MIN_E_FOR_ANGLES}.", "", _md_table(pulls_rec),
        "", "Same, converged fits only:", "", _md_table(pulls_conv),
        "", "All fitted binaries (period aliases and wrong orbits included):", "", _md_table(pulls_all),
        "", f"![pulls]({rel['pulls']})",
        "", "## Biases", "",
        "Median and 16/84 per cent points over targets of fit / true - 1 (e: fit - true), "
        "for the period-recovered fits:", "", _md_table(bias), "", "All fitted binaries:", "",
        _md_table(bias_all), "", f"![fit vs true]({rel['fit_vs_true']})",
        "", "## Convergence", "",
        f"{conv['n_unconverged']} of {conv['n_fits']} orbit fits flagged unconverged "
        f"(fraction {conv['fraction_unconverged']:.3f}).",
        "", "## Failures by reason", "",
        _md_table(fails) if len(fails) else "No target failed or was unsuitable.",
        "", "## The paper's experiments, target by target", "",
        "Groups: `under` undersampling (Fig 7; set as 1/eta = P / 10 d, the column 1/eta is the true P "
        "over the segment length the survey chose), `noise` three radial modes "
        "with 0 / 0.2 / 2 mmag, `crowd` single stars with all modes up to l_max, `detlim` the "
        "detection-limit single star (0.13 mmag, l <= 4), `period` P = 5-3000 d on the 1500-d light "
        "curve, `pb2` both stars pulsate (the hound decides blind whether to fit two stars; which star it "
        "calls 1 is its choice, so a PB2 fitted with the labels swapped shows large a1 sin i / c pulls "
        "here), `rv` binaries simulated with 20 RV epochs that the fit uses with the delays.", "",
        _md_table(_experiment_table(table), floatfmt="{:.4g}"),
    ]
    if results is not None:
        costs = stage_costs(results)
        if len(costs):
            lines += ["", "## Cost of this run", "",
                      "Sums over jobs from the Snakemake benchmark files (wall and CPU seconds), the largest "
                      "job's resident memory [MB], and the science seconds the stages record per target:",
                      "", _md_table(costs, floatfmt="{:.1f}")]
    text = "\n".join(lines) + "\n"
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(text)
    return text


def main(argv=None):
    """Command line: score a finished validation results folder and write the report."""
    parser = argparse.ArgumentParser(description="Score a validation survey and write docs/validation.md")
    parser.add_argument("--targets", required=True, help="targets table (CSV) of the validation survey")
    parser.add_argument("--results", required=True, help="its results folder")
    parser.add_argument("--report", default="docs/validation.md")
    parser.add_argument("--figures", default="docs/validation")
    parser.add_argument("--run-info", default="", help="extra text for the report (e.g. wall time)")
    args = parser.parse_args(argv)
    results = Path(args.results)
    for name in ("targets", "candidates"):
        if not (results / "catalogue" / f"{name}.parquet").exists():
            raise SystemExit(f"validation: {results / 'catalogue' / (name + '.parquet')} is missing; "
                             "run the survey first")
    targets = read_targets(args.targets)
    table = score_table(truth_table(targets), pd.read_parquet(results / "catalogue" / "targets.parquet"),
                        pd.read_parquet(results / "catalogue" / "candidates.parquet"))
    (results / "validation").mkdir(parents=True, exist_ok=True)
    table.to_parquet(results / "validation" / "scores.parquet", index=False)
    text = write_report(table, args.report, args.figures, results=results, run_info=args.run_info)
    print(text)


if __name__ == "__main__":
    main()
