"""Benchmark: peak memory of each survey stage on one simulated 1-min Kepler star, against the guard's estimate.

The numbers behind :data:`phasemod.survey.memory.STAGE_COST` (docs/robustness.md). Each stage runs in
a fresh Python process on the previous stage's output, as a batch job does; it prints the resident
memory before the stage (imports and the input table), the peak, and the estimate of
:func:`phasemod.survey.memory.stage_need_mb`.

    python benchmarks/bench_stage_memory.py QUARTERS [STAGE ...]

QUARTERS: Kepler quarters of 1-min data (``2-2``: 0.13 million points, ``2-5``: 0.52 million,
``1-17``: 2.04 million; the last takes ~12 min on 2 cores). STAGE: ingest, filter, frequencies,
timedelays (default: all four, in order).

A whole batch, as the survey's jobs see it (issue 18: the largest job must stay within 1 GB)::

    python benchmarks/bench_stage_memory.py --batch 50 --repo before=/tmp/before --repo after=. \
        --out docs/performance/memory/stages_50.md

runs each stage's workflow script on one batch of the survey benchmark's first N realistic
stars (15 per cent binaries, Kepler Q1-17 long cadence) in a fresh process per job, for each
checkout side by side, with the environment its workflow gives its jobs, and records each job's
peak resident memory and CPU seconds (:mod:`bench_startup`, which also checks that the
checkouts' tables are identical).  Every option after ``--batch N`` goes to
``bench_startup.py``.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.config import settings
from phasemod.simulate.lightcurve import simulate_star
from phasemod.simulate.timestamps import kepler_timestamps
from phasemod.simulate.writers import KEPLER_SC_CADENCE
from phasemod.survey import stages
from phasemod.survey.memory import stage_need_mb

WORK = Path(os.environ.get("PHASEMOD_BENCH_DIR", tempfile.gettempdir())) / "phasemod_bench_stage_memory"
STAGES = ("ingest", "filter", "frequencies", "timedelays")


def _rss_mb() -> float:
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 / 1e6 for line in fh if line.startswith("VmRSS"))


def make(quarters: str, folder: Path) -> int:
    """Write the star's text light curve (a binary, P = 30 d, a1 sin i / c = 100 s); its number of points."""
    first, last = (int(q) for q in quarters.split("-"))
    t, q = kepler_timestamps(range(first, last + 1), cadence=KEPLER_SC_CADENCE)
    lc, _ = simulate_star({"porb": 30.0, "asini": 100.0}, seed=1, target="sc", timestamps=(t, q))
    np.savetxt(folder / "lc.txt", np.column_stack([lc["time"], 1 + 1e-3 * lc["flux"], np.full(len(lc), 1e-4)]),
               fmt="%.8f %.9f %.2e")
    return len(lc)


def run(stage: str, folder: Path) -> dict:
    """One stage in this process (call in a fresh one); what it measured."""
    config = settings({"seed": 1, "ingest": {"min_span_days": 0}, "job_memory_mb": None})
    ok = pd.DataFrame([{"target": "sc", "status": "ok", "stage": "x", "reason": "", "seconds": 0.0}])
    start = time.perf_counter()
    if stage == "ingest":
        before = _rss_mb()
        out, _, _, status = stages.ingest_batch(pd.DataFrame([{"target": "sc", "source": "file",
                                                                "path": str(folder / "lc.txt")}]), config)
        out.to_parquet(folder / "lightcurves.parquet")
        n, held = len(out), len(out)
    else:
        lcs = pd.read_parquet(folder / ("lightcurves.parquet" if stage == "filter" else "filtered.parquet"))
        n = held = len(lcs)
        if stage == "timedelays":
            modes = pd.read_parquet(folder / "modes.parquet")
        before = _rss_mb()
        if stage == "filter":
            out, status = stages.filter_batch(lcs, ok, config)
            out.to_parquet(folder / "filtered.parquet")
        elif stage == "frequencies":
            out, status = stages.frequencies_batch(lcs, ok, config)
            out.to_parquet(folder / "modes.parquet")
        else:
            _, _, status = stages.timedelays_batch(lcs, modes, ok, config)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6
    return {"stage": stage, "points": n, "before_mb": round(before), "peak_mb": round(peak),
            "added_mb": round(peak - before), "estimate_mb": round(stage_need_mb(stage, n, held)),
            "seconds": round(time.perf_counter() - start, 1), "status": str(status.loc[0, "status"])}


def batch(argv) -> None:
    """``--batch N [bench_startup options]``: the workflow's jobs on one batch of N survey stars."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_startup  # noqa: E402 - the job harness, a sibling benchmark

    bench_startup.main(["--n", argv[0], "--mix", "survey", "--repeats", "1", "--work",
                        str(WORK / f"batch_{argv[0]}"), "--stages", "ingest", "filter", "frequencies", "timedelays",
                        "detect", *argv[1:]])


def main(argv) -> None:
    if argv and argv[0] == "--batch":
        batch(argv[1:])
        return
    if argv and argv[0] == "--stage":  # the child process
        print(json.dumps(run(argv[1], Path(argv[2]))))
        return
    quarters, chosen = argv[0], argv[1:] or list(STAGES)
    folder = WORK / quarters
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "lc.txt").exists():
        print(f"{make(quarters, folder)} points written to {folder / 'lc.txt'}")
    for stage in chosen:
        proc = subprocess.run([sys.executable, __file__, "--stage", stage, str(folder)], capture_output=True, text=True)
        print(proc.stdout.strip().splitlines()[-1] if proc.returncode == 0 else proc.stderr[-500:], flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
