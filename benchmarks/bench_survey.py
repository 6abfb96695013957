"""Survey performance benchmark: N simulated Kepler-like stars through the whole workflow.

Each star: Kepler quarters 1-17 (about 65,000 long-cadence points over 4
years), a "typical" delta Scuti spectrum of 5-12 modes (l <= 2), white noise
0.05-0.5 mmag; about 15 per cent are binaries (P 10-1500 d, a1 sin i / c
10-300 s, e 0-0.7).  All draws come from ``target_rng(seed, target, ...)``.

The default population (``--population realistic``) adds what real delta
Scuti stars do (issue 14), to singles and binaries alike and independently
of each other, from draws of their own (so every star's orbit, noise and
spectrum are those of the ``plain`` population, which the performance
figures in docs/ were measured on):

* 25 per cent have the ``realistic`` spectrum instead: every mode of
  l <= 4 with Kepler-like amplitudes (tens of modes, two decades of
  amplitude below the dominant one);
* 50 per cent have intrinsic mode wander: a fraction U(0.1, 0.5) of the
  modes, each its own Ornstein-Uhlenbeck process of rms log-uniform
  1-10 s equivalent delay and correlation time log-uniform 20-300 d, with
  amplitude wander of rms U(0, 0.1);
* 30 per cent have unresolved close pairs: U(0.05, 0.3) of the modes with
  a partner 0.001-0.05 c/d away (log-uniform) at a log-uniform 0.05-0.5 of
  the mode's amplitude;
* 30 per cent have combination frequencies of their 2-4 strongest modes,
  coupling log-uniform 0.003-0.03 / mmag.

The ranges are :class:`phasemod.simulate.HareDistributions`' (the
validation's random hares use the same); the fractions are
:data:`REALISM`.

The run is ``snakemake all --cores C`` with the default config and the
targets / results / batch size overridden.  Measured:

* total wall time of the snakemake command;
* CPU seconds per star per stage (Snakemake benchmark files) and the science
  seconds per star the stages record in their status tables;
* workflow overhead: job wall time minus the science inside it, per star and
  as a fraction of the job wall time;
* peak memory per job (benchmark ``max_rss``) and of the scheduler process
  (its ``VmHWM`` from /proc, sampled until it exits);
* progress: when each batch's last stage finished (targets done against wall
  time, ``survey_<N>_progress.csv``), i.e. cost against number of targets;
* side by side, after the survey in the same run (``--side-by-side``): the
  spectrum of one of the survey's own light curves with phasemod and with
  astropy LombScargle, and phasemod's sampler against emcee on the orbit
  likelihood of one of the survey's own fitted binaries (effective samples
  per second), via ``bench_spectrum.compare_on`` and
  ``bench_fit.compare_samplers``.

Figures spent drawing per-target PNGs are measured as their own stage
(``status_figures``: the detect jobs draw them) and count as science, not as
workflow overhead.

Run (N = 150 takes ~10 min on 2 cores; the issue's target is N = 2000 in < 2 h)::

    python benchmarks/bench_survey.py --n 150 --cores 2 --out docs/performance
    python benchmarks/bench_survey.py --n 2000 --cores 2 --batch-size 25 --out docs/performance

``--analyse-only`` re-reads a finished results folder without running;
``--summarise`` collects every ``survey_<N>.json`` in ``--out`` into
``survey_cost_vs_n.csv`` and ``survey_cost.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.seeding import target_rng
from phasemod.simulate import HareDistributions, draw_realism

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_spectrum, bench_fit
STAGES = ["ingest", "filter", "frequencies", "timedelays", "detect", "fit"]

#: Fractions of the stars with each real-star effect (``--population realistic``; see the module docstring).
REALISM = dict(fraction_wander=0.5, fraction_pairs=0.3, fraction_combinations=0.3)
#: Fraction of the stars with the ``realistic`` (l <= 4, every mode) spectrum.
FRACTION_REALISTIC_SPECTRUM = 0.25
#: The populations :func:`survey_targets` builds.
POPULATIONS = ("realistic", "plain")
#: Real-star columns of the targets table (empty where a star lacks the effect).
REALISM_COLUMNS = ["wander_fraction", "wander_delay_rms", "wander_timescale", "wander_amp_frac", "pair_fraction",
                   "pair_amp_ratio", "pair_separation_min", "pair_separation_max", "combinations", "comb_coupling"]


def survey_targets(n: int, seed: int = 2016, fraction_binary: float = 0.15,
                   population: str = "realistic") -> pd.DataFrame:
    """Targets table of ``n`` Kepler-like simulated stars (see the module docstring).

    Parameters
    ----------
    n : int
        Number of stars.
    seed : int, optional
        Seed of the draws.
    fraction_binary : float, optional
        Fraction of binaries.
    population : {"realistic", "plain"}, optional
        ``plain``: the population the performance figures were measured on;
        ``realistic``: the same stars, with the real-star effects of
        :data:`REALISM` and :data:`FRACTION_REALISTIC_SPECTRUM` added.

    Returns
    -------
    pandas.DataFrame
        One ``source = simulate`` row per star.
    """
    if population not in POPULATIONS:
        raise ValueError(f"population must be one of {POPULATIONS}, got {population!r}")
    effects = HareDistributions(**REALISM)
    rows = []
    for i in range(n):
        target = f"kepsim{i:05d}"
        rng = target_rng(seed, target, "bench_survey/draw")
        row = {"target": target, "source": "simulate", "quarters": "1-17", "spectrum": "typical",
               "n_modes": int(rng.integers(5, 13)), "l_max": 2,
               "noise_mmag": float(np.exp(rng.uniform(np.log(0.05), np.log(0.5)))),
               "amp_max": float(np.exp(rng.uniform(np.log(1.0), np.log(10.0)))),
               "porb": np.nan, "asini": 0.0, "e": np.nan, "varpi": np.nan, "phi_p": np.nan}
        binary = rng.uniform() < fraction_binary
        porb = float(np.exp(rng.uniform(np.log(10.0), np.log(1500.0))))
        asini = float(np.exp(rng.uniform(np.log(10.0), np.log(300.0))))
        e, varpi, phi_p = float(rng.uniform(0, 0.7)), float(rng.uniform(0, 2 * np.pi)), float(rng.uniform())
        if binary:
            row.update(porb=porb, asini=asini, e=e, varpi=varpi, phi_p=phi_p)
        if population == "realistic":  # own streams: the draws above stay those of the plain population
            if target_rng(seed, target, "bench_survey/spectrum").uniform() < FRACTION_REALISTIC_SPECTRUM:
                row.update(spectrum="realistic", l_max=4, n_modes=np.nan)
            row.update(draw_realism(seed, target, effects))
        rows.append(row)
    table = pd.DataFrame(rows)
    if population == "realistic":
        table = table.reindex(columns=[*table.columns.drop(REALISM_COLUMNS, errors="ignore"), *REALISM_COLUMNS])
        table["combinations"] = table["combinations"].astype("Int64")
        table["n_modes"] = table["n_modes"].astype("Int64")
    return table


def _vm_hwm_mb(pid: int) -> float:
    """Peak resident memory [MB] of a live process from /proc (nan if gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _own_cpu_s(pid: int) -> float:
    """CPU seconds (user + system) a live process has used itself, not its children (nan if gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def run_survey(targets_csv: Path, results: Path, cores: int, batch_size: int, extra: str = "") -> dict:
    """Run snakemake on the targets; returns wall time [s], scheduler peak memory [MB] and CPU [s].

    ``extra``: more snakemake options (e.g. ``"--scheduler ilp"`` against the profile's).
    """
    cmd = [sys.executable, "-m", "snakemake", "all", "--cores", str(cores), *shlex.split(extra), "--config",
           f"targets={targets_csv}", f"results={results}", f"batch_size={batch_size}"]
    log = open(results / "bench_snakemake.log", "w")
    epoch = time.time()
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
    hwm, scheduler_cpu = 0.0, float("nan")
    while proc.poll() is None:
        value, cpu = _vm_hwm_mb(proc.pid), _own_cpu_s(proc.pid)
        if np.isfinite(value):
            hwm = max(hwm, value)
        if np.isfinite(cpu):  # the last reading before it exits
            scheduler_cpu = cpu
        time.sleep(0.5)
    wall = time.perf_counter() - start
    log.close()
    if proc.returncode != 0:
        raise SystemExit(f"bench_survey: snakemake failed (exit {proc.returncode}); see {log.name}")
    return {"wall_s": wall, "scheduler_peak_rss_mb": hwm, "scheduler_cpu_s": scheduler_cpu, "command": " ".join(cmd), "start_epoch": epoch,
            "load_average_after": os.getloadavg()}


def progress(results: Path, start_epoch: float) -> pd.DataFrame:
    """Targets finished against wall time: one row per batch, by when its fit stage wrote its status."""
    rows = []
    for f in (results / "batches").glob("*/status_fit.parquet"):
        rows.append({"batch": f.parent.name, "finished_s": f.stat().st_mtime - start_epoch,
                     "n": len(pd.read_parquet(f, columns=["target"]))})
    out = pd.DataFrame(rows).sort_values("finished_s", ignore_index=True)
    out["targets_done"] = out["n"].cumsum()
    return out


def side_by_side(results: Path, seed: int = 0) -> dict:
    """Spectrum and sampler comparisons on one light curve and one fitted binary of this survey."""
    import bench_fit
    import bench_spectrum

    from phasemod.fitting import load_chains
    from phasemod.fitting.likelihood import DelayData

    lc = pd.read_parquet(sorted((results / "batches").glob("*/filtered.parquet"))[0])
    star = lc["target"].iloc[0]
    lc = lc[lc["target"] == star]
    out = {"spectrum_target": star,
           "spectrum": bench_spectrum.compare_on(lc["time"].to_numpy(), lc["flux"].to_numpy())}
    cands = pd.read_parquet(results / "catalogue" / "candidates.parquet")
    cands = cands[cands["converged"].astype(bool)] if "converged" in cands and cands["converged"].any() else cands
    if len(cands):
        target = cands.sort_values("target")["target"].iloc[0]
        ch = load_chains(next((results / "chains").glob(f"*/{target}.npz")))
        data = DelayData(ch["time"], ch["tau"], ch["tau_err"], ch["segment_length"], ch["t_ref"])
        seg = float(np.median(data.segment_length))
        out["sampler_target"] = target
        out["sampler"] = bench_fit.compare_samplers(data, seed, porb_range=(max(2 * seg, 1.0), 4 * data.span))
    return out


def analyse(results: Path) -> tuple[pd.DataFrame, dict]:
    """Per-stage cost table and totals from a finished results folder."""
    rows = []
    for stage in STAGES:
        for bench in sorted((results / "benchmarks" / stage).glob("*.tsv")):
            b = pd.read_csv(bench, sep="\t").iloc[0]
            status = pd.read_parquet(results / "batches" / bench.stem / f"status_{stage}.parquet")
            science = float(status.loc[status["stage"] == stage, "seconds"].sum())
            figures = results / "batches" / bench.stem / "status_figures.parquet"
            drawing = float(pd.read_parquet(figures)["seconds"].sum()) if stage == "detect" and figures.exists() else 0.0
            rows.append({"stage": stage, "batch": bench.stem, "wall": float(b["s"]), "cpu": float(b["cpu_time"]),
                         "max_rss": float(b["max_rss"]), "science": science + drawing, "figures": drawing,
                         "n": len(status)})
    jobs = pd.DataFrame(rows)
    n = int(jobs[jobs["stage"] == "ingest"]["n"].sum())
    table = jobs.groupby("stage", sort=False).agg(jobs=("wall", "size"), wall=("wall", "sum"), cpu=("cpu", "sum"),
                                                   science=("science", "sum"), max_rss_mb=("max_rss", "max"))
    table["overhead"] = table["wall"] - table["science"]
    for col in ("wall", "cpu", "science", "overhead"):
        table[f"{col}_per_star"] = table[col] / n
    for other in ("catalogue", "recovery"):
        f = results / "benchmarks" / f"{other}.tsv"
        if f.exists():
            b = pd.read_csv(f, sep="\t").iloc[0]
            table.loc[other] = {"jobs": 1, "wall": b["s"], "cpu": b["cpu_time"], "science": np.nan,
                                "max_rss_mb": b["max_rss"], "overhead": np.nan, "wall_per_star": b["s"] / n,
                                "cpu_per_star": b["cpu_time"] / n, "science_per_star": np.nan,
                                "overhead_per_star": np.nan}
    cat = pd.read_parquet(results / "catalogue" / "targets.parquet")
    totals = {"n_stars": n, "job_wall_s": float(table["wall"].sum()), "cpu_s": float(table["cpu"].sum()),
              "science_s": float(jobs["science"].sum()),
              "overhead_s": float(jobs["wall"].sum() - jobs["science"].sum()),
              "figures_s": float(jobs["figures"].sum()),
              "max_job_rss_mb": float(table["max_rss_mb"].max()),
              "status_counts": cat["status"].value_counts().to_dict()}
    totals["overhead_fraction_of_job_wall"] = totals["overhead_s"] / float(jobs["wall"].sum())
    return table, totals


def summarise(out: Path) -> pd.DataFrame:
    """Cost against number of targets from every ``survey_<N>.json`` in ``out`` (table and figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [json.loads(f.read_text()) for f in sorted(out.glob("survey_*.json")) if f.stem[7:].isdigit()]
    table = pd.DataFrame([{"n_stars": r["n_stars"], "wall_s": r.get("wall_s", np.nan),
                           "wall_per_star_s": r.get("wall_per_star_s", np.nan),
                           "science_per_star_s": r["science_s"] / r["n_stars"],
                           "overhead_fraction": r["overhead_fraction_of_job_wall"], "batch_size": r.get("batch_size"),
                           "date": r.get("date")} for r in runs]).sort_values("n_stars", ignore_index=True)
    table.to_csv(out / "survey_cost_vs_n.csv", index=False)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    ax.loglog(table["n_stars"], table["wall_s"], "o-", label="measured wall time")
    n = np.array([table["n_stars"].min(), table["n_stars"].max()])
    k = table["wall_s"].iloc[-1] / table["n_stars"].iloc[-1]
    ax.loglog(n, k * n, "k:", label="linear in N (through the largest run)")
    ax.set_xlabel("targets N")
    ax.set_ylabel("survey wall time [s]")
    ax.legend(fontsize=8)
    largest = out / f"survey_{int(table['n_stars'].iloc[-1])}_progress.csv"
    if largest.exists():
        prog = pd.read_csv(largest)
        ax2.plot(prog["finished_s"] / 60, prog["targets_done"], ".-")
        ax2.set_title(f"progress of the N = {int(table['n_stars'].iloc[-1])} run", fontsize=9)
    ax2.set_xlabel("wall time [min]")
    ax2.set_ylabel("targets finished (all stages)")
    fig.savefig(out / "survey_cost.png", dpi=110)
    print(table.to_string())
    return table


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=150)
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--batch-size", type=int, default=50, help="targets per batch (the config default, 50)")
    parser.add_argument("--fraction-binary", type=float, default=0.15,
                        help="fraction of binaries (0.15: the Kepler-like survey; ~0.75: a mix like the blind suite's)")
    parser.add_argument("--snakemake-args", default="", help="more snakemake options, e.g. '--scheduler ilp'")
    parser.add_argument("--label", default="", help="suffix of the output files (survey_<N><label>.json ...)")
    parser.add_argument("--seed", type=int, default=2016)
    parser.add_argument("--population", choices=POPULATIONS, default="realistic",
                        help="realistic: with mode wander, close pairs, combinations and l<=4 spectra (issue 14); "
                             "plain: the population of the performance figures in docs/")
    parser.add_argument("--results", default=None, help="results folder (default results_bench_<N>)")
    parser.add_argument("--out", default="docs/performance", help="folder for the JSON and Markdown summary")
    parser.add_argument("--analyse-only", action="store_true")
    parser.add_argument("--side-by-side", action="store_true",
                        help="after the survey, compare spectrum and sampler with astropy / emcee on its own stars")
    parser.add_argument("--summarise", action="store_true", help="only collect the survey_<N>.json files in --out")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out = out if out.is_absolute() else REPO / out
    out.mkdir(parents=True, exist_ok=True)
    if args.summarise:
        summarise(out)
        return
    results = Path(args.results or f"results_bench_{args.n}")
    results = results if results.is_absolute() else REPO / results
    targets_csv = results / "bench_targets.csv"  # inside the (git-ignored) results folder
    run = {}
    if not args.analyse_only:
        results.mkdir(parents=True, exist_ok=True)
        survey_targets(args.n, args.seed, fraction_binary=args.fraction_binary, population=args.population).to_csv(targets_csv, index=False)
        run = run_survey(targets_csv, results, args.cores, args.batch_size, args.snakemake_args)
    table, totals = analyse(results)
    totals.update(run)
    if "wall_s" in totals:
        totals["wall_per_star_s"] = totals["wall_s"] / totals["n_stars"]
        totals["extrapolated_2000_wall_h"] = 2000 * totals["wall_per_star_s"] / 3600
        progress(results, run["start_epoch"]).to_csv(out / f"survey_{totals['n_stars']}{args.label}_progress.csv",
                                                    index=False)
    if args.side_by_side:
        totals["side_by_side"] = side_by_side(results, args.seed)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout
    totals.update(commit=commit.strip(), cores=args.cores, batch_size=args.batch_size, population=args.population,
                  fraction_binary=args.fraction_binary, snakemake_args=args.snakemake_args,
                  date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                  machine=f"{platform.node()} {platform.processor() or platform.machine()}, "
                          f"{os.cpu_count()} CPUs")
    pd.set_option("display.width", 200)
    print(table.round(3).to_string())
    print(json.dumps(totals, indent=1, default=str))
    (out / f"survey_{totals['n_stars']}{args.label}.json").write_text(json.dumps(totals, indent=1, default=str))
    table.round(4).to_csv(out / f"survey_{totals['n_stars']}{args.label}_stages.csv")


if __name__ == "__main__":
    main()
