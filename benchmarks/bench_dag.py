"""Benchmark: Snakemake dry run (DAG construction) for a 5000-target survey.

Run from the repository root:  python benchmarks/bench_dag.py [n_targets] [batch_size]
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from phasemod.survey.targets import batch_members

REPO = Path(__file__).resolve().parents[1]


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    batch = int(sys.argv[2]) if len(sys.argv) > 2 else 25
    with tempfile.TemporaryDirectory() as tmp:
        targets = Path(tmp) / "targets.csv"
        table = pd.DataFrame({"target": [f"hare{i:05d}" for i in range(n)], "source": "simulate"})
        table.to_csv(targets, index=False)
        cmd = [str(Path(sys.executable).parent / "snakemake"), "-n", "--quiet", "all", "--config",
               f"targets={targets}", f"results={tmp}/results", f"batch_size={batch}"]
        start = time.perf_counter()
        proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
        elapsed = time.perf_counter() - start
    if proc.returncode:
        sys.exit(proc.stderr)
    n_batches = len(batch_members(table, batch))  # keyed by target id: those that hold a target
    # six per-batch stages (ingest, filter, frequencies, time delays, detect, fit) + catalogue, recovery, all
    print(f"{n} targets, batch size {batch}: {n_batches} batches, {6 * n_batches + 3} jobs; dry run {elapsed:.1f} s")


if __name__ == "__main__":
    main()
