"""Benchmark: start-up of each workflow job, and the job on a tiny batch, side by side for several checkouts.

Every Snakemake job of the survey is a fresh Python process running one of
``scripts/*.py``; at 2000 stars (388 jobs) the start-up of those processes
(imports, module-level work, numba caches) was ~35 per cent of the job wall
time (docs/performance/README.md).  This benchmark runs, for each checkout
given with ``--repo LABEL=PATH`` (e.g. a ``git worktree`` of the commit before
a change, and this one), each stage script of one tiny batch in a fresh
process, as Snakemake does (without Snakemake's own preamble: unpickling the
job and importing ``snakemake.logging`` / ``snakemake.iocontainers``, ~0.2 CPU
s, the same for every checkout), and records from the child's ``wait4``
resource usage:

* **import**: the script's own top-level imports only (what every job pays
  before reading its first table);
* **job**: the whole script on the tiny batch (imports, reading and writing
  its Parquet tables, the science of ``--n`` stars).

The checkouts alternate script by script and repeat ``--repeats`` times; the
table gives the least CPU seconds (user + system) and the largest peak
resident memory of the repeats.  Each child gets the environment its
checkout's workflow gives its jobs (``JOB_ENVIRONMENT`` in rules/common.smk:
one BLAS / OpenMP thread, and since issue 18 a fixed glibc mmap threshold).  The first repeat also compiles or loads each checkout's numba cache,
so use at least 2.  Each checkout runs its own chain of stages on the same
targets table, and the benchmark compares every table the checkouts wrote
(``pandas.testing.assert_frame_equal``, exact), so it also checks that a
start-up change did not change a result.

Run::

    git worktree add --detach /tmp/before <commit>
    python benchmarks/bench_startup.py --repo before=/tmp/before --repo after=. --out docs/performance/startup.md
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STAGES = ("ingest", "filter", "frequencies", "timedelays", "detect", "fit")
# Each rule's params: the sections of the settings its rule passes (rules/<stage>.smk).
PARAMS = {
    "ingest": ("seed", "simulate", "ingest"),
    "filter": ("filter",),
    "frequencies": ("frequencies", "timedelays"),
    "timedelays": ("timedelays",),
    "detect": ("seed", "m1", "detect", "limits", "completeness", "injections", "frequencies", "timedelays",
               "figures"),
    "fit": ("seed", "m1", "fit"),
}


def _io(stage: str, batch: Path, results: Path) -> tuple[dict, dict]:
    """Input and output paths of one stage's job on ``batch`` (as rules/<stage>.smk names them)."""
    b = lambda name: str(batch / name)  # noqa: E731 - a path in the batch folder
    inputs = {
        "ingest": {"targets": b("targets.csv")},
        "filter": {"lightcurves": b("lightcurves.parquet"), "status": b("status_ingest.parquet")},
        "frequencies": {"lightcurves": b("filtered.parquet"), "status": b("status_filter.parquet")},
        "timedelays": {"lightcurves": b("filtered.parquet"), "frequencies": b("frequencies.parquet"),
                       "status": b("status_frequencies.parquet")},
        "detect": {"targets": b("targets.csv"), "timedelays": b("timedelays.parquet"),
                   "status": b("status_timedelays.parquet"), "lightcurves": b("filtered.parquet"),
                   "frequencies": b("frequencies.parquet")},
        "fit": {"targets": b("targets.csv"), "timedelays": b("timedelays.parquet"),
                "detections": b("detections.parquet"), "status": b("status_detect.parquet"),
                "simulated_rvs": b("simulated_rvs.parquet")},
    }[stage]
    outputs = {
        "ingest": {"lightcurves": b("lightcurves.parquet"), "rvs": b("simulated_rvs.parquet"),
                   "star_info": b("star_info.parquet"), "status": b("status_ingest.parquet")},
        "filter": {"lightcurves": b("filtered.parquet"), "status": b("status_filter.parquet")},
        "frequencies": {"frequencies": b("frequencies.parquet"), "status": b("status_frequencies.parquet")},
        "timedelays": {"timedelays": b("timedelays.parquet"), "info": b("timedelay_info.parquet"),
                       "status": b("status_timedelays.parquet")},
        "detect": {"detections": b("detections.parquet"), "limits": b("detection_limits.parquet"),
                   "completeness": b("completeness.parquet"), "injections": b("injections.parquet"),
                   "status": b("status_detect.parquet"), "figure_status": b("status_figures.parquet"),
                   "figures": str(results / "figures"), "vetting": str(results / "vetting")},
        "fit": {"candidates": b("candidates.parquet"), "status": b("status_fit.parquet"),
                "chains": str(results / "chains"), "figures": str(results / "orbits")},
    }[stage]
    return inputs, outputs


class Names:
    """A stand-in for Snakemake's named lists: ``x.name``, ``x["name"]``, ``x[0]``, ``x.items()``."""

    def __init__(self, mapping: dict):
        self._mapping = dict(mapping)

    def __getattr__(self, name):
        try:
            return self.__dict__["_mapping"][name]
        except KeyError:
            raise AttributeError(name) from None

    def __getitem__(self, key):
        return list(self._mapping.values())[key] if isinstance(key, int) else self._mapping[key]

    def __iter__(self):
        return iter(self._mapping.values())

    def items(self):
        return self._mapping.items()

    def keys(self):
        return self._mapping.keys()


class Job:
    """The ``snakemake`` object a script sees: input, output, params, wildcards, log, config."""

    def __init__(self, spec: dict):
        self.input, self.output = Names(spec["input"]), Names(spec["output"])
        self.params, self.wildcards = Names(spec["params"]), Names({"batch": spec["batch"]})
        self.log, self.config = Names({"log": spec["log"]}), spec["config"]


def child(mode: str, script: str, spec_path: str) -> None:
    """In the child process: the script's top-level imports (``imports``) or the whole script (``job``)."""
    source = Path(script).read_text()
    if mode == "imports":
        tree = ast.parse(source)
        body = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        exec(compile(ast.Module(body=body, type_ignores=[]), script, "exec"), {"__name__": "__main__"})
        return
    spec = json.loads(Path(spec_path).read_text())
    exec(compile(source, script, "exec"), {"__name__": "__main__", "__file__": script, "snakemake": Job(spec)})


def job_environment(repo: Path) -> dict:
    """The environment the checkout's workflow gives its jobs (``JOB_ENVIRONMENT`` of rules/common.smk).

    Checkouts from before that dictionary set only one BLAS / OpenMP thread.
    """
    text = (repo / "rules" / "common.smk").read_text()
    start = text.find("JOB_ENVIRONMENT = {")
    if start < 0:
        return {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return ast.literal_eval(text[text.index("{", start):text.index("}", start) + 1])


def measure(repo: Path, mode: str, stage: str, spec_path: Path) -> dict:
    """CPU seconds and peak memory of one child process running ``stage``'s script from ``repo``."""
    env = {**os.environ, "PYTHONPATH": str(repo), "MPLBACKEND": "Agg", **job_environment(repo)}
    script = repo / "scripts" / f"{stage}.py"
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--child", mode, str(script),
                             str(spec_path)], cwd=repo, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    err = proc.stderr.read().decode()[-2000:]
    proc.stdout.close()
    proc.stderr.close()
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"bench_startup: {stage} ({mode}) from {repo} failed:\n{err}")
    return {"cpu_s": usage.ru_utime + usage.ru_stime, "max_rss_mb": usage.ru_maxrss / 1024.0, "wall_s": wall}


def prepare(repo: Path, work: Path, targets) -> dict:
    """Each stage's job spec (paths under ``work``) for a checkout; the targets table written."""
    # imported here, not at the top: the child processes must start from nothing
    from phasemod.config import settings  # noqa: E402

    config = settings({"seed": 1})
    batch, results = work / "batches" / "b000", work / "results"
    batch.mkdir(parents=True, exist_ok=True)
    targets.to_csv(batch / "targets.csv", index=False)
    specs = {}
    for stage in STAGES:
        inputs, outputs = _io(stage, batch, results)
        params = {k: config[k] for k in PARAMS[stage]}
        spec = {"input": inputs, "output": outputs, "params": params, "batch": "b000",
                "log": str(work / "logs" / f"{stage}.log"), "config": {"mast": config["mast"]}}
        (work / "logs").mkdir(parents=True, exist_ok=True)
        path = work / f"{stage}.json"
        path.write_text(json.dumps(spec, default=float))
        specs[stage] = path
    return specs


def tiny_batch(n: int, mix: str = "half"):
    """``n`` stars of the survey benchmark's realistic population.

    ``mix="half"``: half binaries (at least one), the rest single; ``"survey"``:
    the benchmark's first ``n`` stars (15 per cent binaries, as a survey batch).
    """
    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_survey import survey_targets  # noqa: E402 - the survey benchmark's population

    if mix == "survey":
        return survey_targets(n)
    table = survey_targets(200)
    binaries = table[table["asini"] > 0].head(max(1, n // 2))
    singles = table[table["asini"] == 0].head(n - len(binaries))
    return table.loc[sorted([*binaries.index, *singles.index])].reset_index(drop=True)


def same_tables(works: dict) -> list:
    """Which Parquet tables differ between the checkouts' batches (exact comparison)."""
    import pandas as pd  # noqa: E402

    labels = list(works)
    first = works[labels[0]] / "batches" / "b000"
    differ = []
    for path in sorted(first.glob("*.parquet")):
        a = pd.read_parquet(path).drop(columns=["seconds", "completeness_seconds"], errors="ignore")
        for label in labels[1:]:
            b = pd.read_parquet(works[label] / "batches" / "b000" / path.name)
            b = b.drop(columns=["seconds", "completeness_seconds"], errors="ignore")
            try:
                pd.testing.assert_frame_equal(a, b, check_exact=True)
            except AssertionError as exc:
                differ.append(f"{path.name} ({labels[0]} vs {label}): {str(exc).splitlines()[0]}")
    return differ


def markdown(rows: list, labels: list, meta: dict, differ: list, stages=STAGES) -> str:
    """The side-by-side table: imports (unless a ``--jobs-only`` run) and jobs, per script."""
    modes = [m for m in ("imports", "job") if any(r["mode"] == m for r in rows)]
    columns = [(m, key) for m in modes for key in ("cpu_s", "max_rss_mb")]
    title = {("imports", "cpu_s"): "import CPU s", ("imports", "max_rss_mb"): "import MB",
             ("job", "cpu_s"): "job CPU s", ("job", "max_rss_mb"): "job MB"}
    lines = [
        "# Job start-up and memory (issue 18): each workflow script's job on one batch, side by side",
        "",
        f"Measured {meta['date']} on `{meta['machine']}` ({meta['cpus']} CPUs, shared with other developers' "
        f"jobs: load average {meta['load']}), {meta['n']} stars ({meta['binaries']} binaries) of the survey "
        f"benchmark's realistic population, least CPU seconds (user + system) and largest peak resident memory "
        f"of {meta['repeats']} repeat(s), one BLAS thread.  Checkouts: "
        + ", ".join(f"**{k}** = {v}" for k, v in meta["repos"].items()) + ".",
        "",
        "    " + meta["command"],
        "",
        "| script | " + " | ".join(f"{title[c]}: {k}" for c in columns for k in labels) + " |",
        "|---" * (1 + len(columns) * len(labels)) + "|",
    ]
    totals = {(m, k): 0.0 for m in modes for k in labels}
    for stage in stages:
        cells = []
        for mode, key in columns:
            for label in labels:
                r = [x for x in rows if x["stage"] == stage and x["mode"] == mode and x["repo"] == label]
                value = min(x[key] for x in r) if key == "cpu_s" else max(x[key] for x in r)
                if key == "cpu_s":
                    totals[(mode, label)] += value
                cells.append(f"{value:.2f}" if key == "cpu_s" else f"{value:.0f}")
        lines.append(f"| {stage} | " + " | ".join(cells) + " |")
    total_cells = []
    for mode, key in columns:
        for label in labels:
            total_cells.append(f"**{totals[(mode, label)]:.2f}**" if key == "cpu_s" else "")
    lines.append(f"| **sum of the {len(stages)} jobs** | " + " | ".join(total_cells) + " |")
    lines += ["", "Outputs: " + ("every Parquet table of the batch identical between the checkouts (exact, "
                                 "ignoring the timing columns)." if not differ else "DIFFER: " + "; ".join(differ)), ""]
    return "\n".join(lines)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        child(*argv[1:4])
        return
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repo", action="append", default=None,
                        help="LABEL=PATH of a checkout (repeat; default: this one, 'now=.')")
    parser.add_argument("--n", type=int, default=2, help="stars in the tiny batch (default 2: a binary and a single)")
    parser.add_argument("--mix", choices=("half", "survey"), default="half",
                        help="half binaries (default), or the survey benchmark's first N stars")
    parser.add_argument("--stages", nargs="+", choices=STAGES, default=list(STAGES),
                        help="the first stages of the chain to run (default: all six)")
    parser.add_argument("--jobs-only", action="store_true", help="measure the jobs only, not the imports alone")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--work", default="/tmp/phasemod_bench_startup", help="scratch folder")
    parser.add_argument("--out", default=None, help="Markdown file for the table (e.g. docs/performance/startup.md)")
    args = parser.parse_args(argv)
    repos = dict(r.split("=", 1) for r in (args.repo or ["now=."]))
    repos = {k: Path(v).resolve() for k, v in repos.items()}
    targets = tiny_batch(args.n, args.mix)
    stages = [s for s in STAGES if s in args.stages]
    works = {label: Path(args.work) / label for label in repos}
    specs = {label: prepare(repos[label], works[label], targets) for label in repos}
    rows = []
    for repeat in range(args.repeats):
        for stage in stages:  # each stage's job needs the previous stage's tables
            for mode in ("job",) if args.jobs_only else ("imports", "job"):
                for label, repo in repos.items():
                    r = measure(repo, mode, stage, specs[label][stage])
                    rows.append({"repeat": repeat, "stage": stage, "mode": mode, "repo": label, **r})
                    print(json.dumps(rows[-1]), flush=True)
    differ = same_tables(works)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": platform.node(),
            "cpus": os.cpu_count(), "load": load, "n": len(targets), "binaries": int((targets["asini"] > 0).sum()),
            "repeats": args.repeats, "repos": {k: str(v) for k, v in repos.items()},
            "command": "python benchmarks/bench_startup.py " + " ".join(argv)}
    text = markdown(rows, list(repos), meta, differ, stages)
    print(text)
    if args.out:
        Path(args.out).write_text(text)
        Path(args.out).with_suffix(".json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
