"""The survey-scale validation report: tables, figures and Markdown of a scored hare-and-hounds survey.

The validation survey (``config/validation.yaml``) simulates every target from
its row of the targets table, so that row is the truth.
:mod:`phasemod.validation.scoring` joins the truth with the survey's
catalogues (``targets.parquet``: status, stage and reason of every target;
``candidates.parquet``: the orbit fits) and says what a binary, a detection,
a recovered period and a pull are; :mod:`phasemod.validation.summaries`
reduces that to completeness, false alarms, pulls, biases, convergence and
failures.  This module writes them as ``docs/validation.md`` with its
figures, plus the run's per-stage costs.  Nothing here is tuned to the
scores: every number is whatever the survey's catalogues say.

Run on a finished validation results folder::

    python -m phasemod.validation --targets config/validation_targets.csv \\
        --results results_validation --report docs/validation.md --figures docs/validation
"""

from __future__ import annotations

import argparse
import datetime as _dt
import platform
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from phasemod.survey.targets import read_targets
from phasemod.validation.scoring import (
    MIN_E_FOR_ANGLES,
    PARAMETERS,
    PERIOD_TOLERANCE,
    period_recovered,
    score_table,
    truth_table,
)
from phasemod.validation.summaries import (
    bias_summary,
    binned_completeness,
    convergence_summary,
    failure_summary,
    pull_summary,
    single_star_false_alarms,
)

__all__ = ["stage_costs", "write_report", "main"]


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
        rows.append(
            {
                "stage": stage,
                "jobs": len(bench),
                "wall": float(bench["s"].sum()),
                "cpu": float(bench["cpu_time"].sum()),
                "max_rss": float(bench["max_rss"].max()),
                "science": science,
            }
        )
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


def _figure(size) -> Figure:
    """A Figure drawn with Agg, outside pyplot (no global backend or figure state)."""
    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


def _figures(table: pd.DataFrame, comp_a: pd.DataFrame, comp_p: pd.DataFrame, mask, figdir: Path) -> dict:
    """The report's four figures (PNG) in ``figdir``; returns {name: path}."""
    figdir.mkdir(parents=True, exist_ok=True)
    out = {}
    fig = _figure((9, 3.4))
    axes = fig.subplots(1, 2)
    for ax, comp, label in ((axes[0], comp_a, r"$a_1\sin i/c$ [s]"), (axes[1], comp_p, r"$P_{\rm orb}$ [d]")):
        centre = np.sqrt(comp["lo"] * comp["hi"])
        ok = comp["n"] > 0
        ax.errorbar(
            centre[ok],
            comp["fraction"][ok],
            yerr=np.clip(
                [comp["fraction"][ok] - comp["err_lo"][ok], comp["err_hi"][ok] - comp["fraction"][ok]],
                0,
                None,
            ),  # rounding
            fmt="o-",
            capsize=2,
        )
        ax.set_xscale("log")
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel(label)
        ax.set_ylabel("fraction detected")
    fig.tight_layout()
    out["completeness"] = figdir / "completeness.png"
    fig.savefig(out["completeness"], dpi=110)

    fig = _figure((5.5, 4))
    ax = fig.subplots()
    b = table[table["is_binary"]]
    for flag, style, label in (
        (True, dict(c="C0", marker="o"), "detected"),
        (False, dict(c="C3", marker="x"), "missed"),
    ):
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

    fig = _figure((10, 5.6))
    axes = fig.subplots(2, 3)
    grid = np.linspace(-5, 5, 201)
    for ax, name in zip(axes.flat, PARAMETERS):
        x = table.loc[mask, f"{name}_pull"].to_numpy(float)
        x = x[np.isfinite(x)]
        n_out = int(np.sum(np.abs(x) > 5))
        ax.hist(np.clip(x, -5, 5), bins=np.linspace(-5, 5, 26), density=True, alpha=0.7)
        ax.plot(grid, np.exp(-(grid**2) / 2) / np.sqrt(2 * np.pi), "k-", lw=1)
        ax.set_title(f"{name} (n={x.size}, {n_out} beyond ±5 piled at the ends)", fontsize=8)
        ax.set_xlabel("pull")
    fig.tight_layout()
    out["pulls"] = figdir / "pulls.png"
    fig.savefig(out["pulls"], dpi=110)

    fig = _figure((9, 3.8))
    axes = fig.subplots(1, 2)
    f = table[table["is_binary"] & table["fitted"]]
    for ax, name, label in (
        (axes[0], "porb", r"$P_{\rm orb}$ [d]"),
        (axes[1], "asini", r"$a_1\sin i/c$ [s]"),
    ):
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
    return out


def _experiment_table(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for r in table[table["group"] != "hare"].to_dict("records"):
        rows.append(
            {
                "target": r["target"],
                "true": (
                    f"P {r['porb']:g} d, a {r['asini']:g} s, e {r['e']:g}" if r["is_binary"] else "single"
                ),
                "status": r["status"],
                "1/eta": r["porb"] / r["segment_days"] if r["is_binary"] else np.nan,
                "fit P [d]": r["porb_fit"],
                "fit a1sini/c [s]": r["asini_fit"],
                "fit e": r["e_fit"],
                "pull P": r["porb_pull"],
                "pull a": r["asini_pull"],
                "pull e": r["e_pull"],
                "converged": ("yes" if r["converged"] else "no") if r["fitted"] else "",
            }
        )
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
    far = single_star_false_alarms(table)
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
    rel = {
        k: Path(v).relative_to(report.parent) if report.parent in Path(v).parents else Path(v)
        for k, v in figs.items()
    }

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
        "",
        "## Outcome by truth",
        "",
        _md_table(status_counts),
        "",
        "## Detection completeness",
        "",
        f"Over all {len(binaries)} binaries: {int(binaries['detected'].sum())} detected "
        f"({100 * binaries['detected'].mean():.1f} per cent). Errors are Wilson 68 per cent intervals; "
        "failed targets count as missed.",
        "",
        "By a1 sin i / c [s]:",
        "",
        _md_table(comp_a),
        "",
        "By P [d]:",
        "",
        _md_table(comp_p),
        "",
        f"![completeness]({rel['completeness']})",
        "",
        f"![detections]({rel['detections']})",
        "",
        "## False alarms on single stars",
        "",
        f"{far['n_false']} of {far['n_tested']} tested single stars ({far['n_single']} in all) were called "
        f"binary or long-period candidate: rate {far['rate']:.3f} (68 per cent interval "
        f"{far['ci_lo']:.3f}-{far['ci_hi']:.3f})"
        + (f"; they are {', '.join(far['false_targets'])}." if far["false_targets"] else "."),
        "",
        "## Pulls",
        "",
        f"Fitted binaries whose fitted P is within {100 * PERIOD_TOLERANCE:g} per cent of the truth ({int(recovered.sum())} of "
        f"{int((table['is_binary'] & table['fitted']).sum())} fitted); cover68 / cover95 are the fractions "
        "with |pull| < 1 and < 1.96 (0.683 and 0.95 for honest errors). varpi and phi_p only where the "
        f"true e >= {MIN_E_FOR_ANGLES}.",
        "",
        _md_table(pulls_rec),
        "",
        "Same, converged fits only:",
        "",
        _md_table(pulls_conv),
        "",
        "All fitted binaries (period aliases and wrong orbits included):",
        "",
        _md_table(pulls_all),
        "",
        f"![pulls]({rel['pulls']})",
        "",
        "## Biases",
        "",
        "Median and 16/84 per cent points over targets of fit / true - 1 (e: fit - true), "
        "for the period-recovered fits:",
        "",
        _md_table(bias),
        "",
        "All fitted binaries:",
        "",
        _md_table(bias_all),
        "",
        f"![fit vs true]({rel['fit_vs_true']})",
        "",
        "## Convergence",
        "",
        f"{conv['n_unconverged']} of {conv['n_fits']} orbit fits flagged unconverged "
        f"(fraction {conv['fraction_unconverged']:.3f}).",
        "",
        "## Failures by reason",
        "",
        _md_table(fails) if len(fails) else "No target failed or was unsuitable.",
        "",
        "## The paper's experiments, target by target",
        "",
        "Groups: `under` undersampling (Fig 7; set as 1/eta = P / 10 d, the column 1/eta is the true P "
        "over the segment length the survey chose), `noise` three radial modes "
        "with 0 / 0.2 / 2 mmag, `crowd` single stars with all modes up to l_max, `detlim` the "
        "detection-limit single star (0.13 mmag, l <= 4), `period` P = 5-3000 d on the 1500-d light "
        "curve, `pb2` both stars pulsate (the hound decides blind whether to fit two stars; which star it "
        "calls 1 is its choice, so a PB2 fitted with the labels swapped shows large a1 sin i / c pulls "
        "here), `rv` binaries simulated with 20 RV epochs that the fit uses with the delays.",
        "",
        _md_table(_experiment_table(table), floatfmt="{:.4g}"),
    ]
    if results is not None:
        costs = stage_costs(results)
        if len(costs):
            lines += [
                "",
                "## Cost of this run",
                "",
                "Sums over jobs from the Snakemake benchmark files (wall and CPU seconds), the largest "
                "job's resident memory [MB], and the science seconds the stages record per target:",
                "",
                _md_table(costs, floatfmt="{:.1f}"),
            ]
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
            raise SystemExit(
                f"validation: {results / 'catalogue' / (name + '.parquet')} is missing; run the survey first"
            )
    targets = read_targets(args.targets)
    table = score_table(
        truth_table(targets),
        pd.read_parquet(results / "catalogue" / "targets.parquet"),
        pd.read_parquet(results / "catalogue" / "candidates.parquet"),
    )
    (results / "validation").mkdir(parents=True, exist_ok=True)
    table.to_parquet(results / "validation" / "scores.parquet", index=False)
    text = write_report(table, args.report, args.figures, results=results, run_info=args.run_info)
    print(text)


if __name__ == "__main__":
    main()
