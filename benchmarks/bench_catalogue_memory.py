"""Benchmark: peak memory of the catalogue merge against the number of targets (issue 18 item 5).

A survey's batch tables are made from one real batch of a finished run (default:
the default survey's 7 hares), copied ``--copies`` times under new target ids
to make one batch of ``7 x copies`` targets, then written as ``K`` batches.
Each merge runs in a fresh Python process and reports its wall time and peak
resident memory (``ru_maxrss``); a process that only imports phasemod is
measured first.  Two ways:

* ``stream``: :func:`phasemod.survey.catalogue.merge_batches` (what the
  workflow runs: one batch in memory at a time);
* ``memory``: every batch read, then ``gather`` + ``write_catalogues`` (the
  merge before issue 18).

Run::

    python benchmarks/bench_catalogue_memory.py RESULTS --batches 5 41 408 --copies 7

(RESULTS: a finished survey, e.g. ``results`` of the default survey.)  The
408-batch case writes ~20,000 targets' tables (~2 GB under a temporary folder).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from phasemod.tables import read_table, write_table

#: Batch table name (the catalogue rule's input names) -> file stem in a batch folder.
BATCH_FILES = {"status": "status_fit", "stars": "star_info", "candidates": "candidates", "frequencies": "frequencies",
               "timedelays": "timedelays", "info": "timedelay_info", "detections": "detections",
               "limits": "detection_limits", "completeness": "completeness", "injections": "injections"}

CHILD = r"""
import json, resource, sys, time
from pathlib import Path
how, root, out = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
from phasemod.survey import catalogue
from phasemod.provenance import provenance
from phasemod.tables import read_table
files = json.loads(sys.argv[4])
batches = sorted(p.name for p in root.iterdir())
paths = {name: [root / b / f"{stem}.parquet" for b in batches] for name, stem in files.items()}
outputs = {name: out / f"{name}.parquet" for name in ["targets", *catalogue.STACKED]}
start = time.perf_counter()
if how == "import":
    pass
elif how == "stream":
    catalogue.merge_batches(paths, outputs, provenance(stage="catalogue"), figure=out / "survey_limits.png")
else:
    tables = catalogue.gather({name: [read_table(p) for p in ps] for name, ps in paths.items()})
    catalogue.write_catalogues(tables, outputs, provenance(stage="catalogue"), figure=out / "survey_limits.png")
seconds = time.perf_counter() - start
print(json.dumps({"seconds": seconds, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def make_batch(results: Path, copies: int) -> dict:
    """One batch's tables: the first batch of ``results``, its targets copied ``copies`` times."""
    first = sorted((results / "batches").iterdir())[0]
    tables = {}
    for name, stem in BATCH_FILES.items():
        frame = read_table(first / f"{stem}.parquet")
        if "target" in frame and len(frame):
            frame = pd.concat([frame.assign(target=frame["target"] + f"_c{c}") for c in range(copies)],
                              ignore_index=True)
        tables[name] = frame
    return tables


def write_batches(tables: dict, root: Path, n_batches: int) -> int:
    """``n_batches`` copies of ``tables`` under ``root/<batch>/``, each with its own target ids; targets written."""
    for k in range(n_batches):
        folder = root / f"{k:04d}"
        for name, frame in tables.items():
            if "target" in frame and len(frame):
                frame = frame.assign(target=frame["target"] + f"_b{k}")
            write_table(frame, folder / f"{BATCH_FILES[name]}.parquet")
    return n_batches * len(tables["status"])


def measure(how: str, root: Path, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    run = subprocess.run([sys.executable, "-c", CHILD, how, str(root), str(out), json.dumps(BATCH_FILES)],
                         capture_output=True, text=True, check=True)
    return json.loads(run.stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    parser.add_argument("--batches", type=int, nargs="+", default=[5, 41])
    parser.add_argument("--copies", type=int, default=7)
    parser.add_argument("--memory-up-to", type=int, default=50,
                        help="largest number of batches also merged the old way (all in memory)")
    args = parser.parse_args(argv)
    batch = make_batch(args.results, args.copies)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = measure("import", tmp, tmp / "import_out")
        for n_batches in args.batches:
            root = tmp / f"b{n_batches}"
            n_targets = write_batches(batch, root, n_batches)
            for how in ("stream", "memory"):
                if how == "memory" and n_batches > args.memory_up_to:
                    continue
                got = measure(how, root, tmp / f"out_{how}_{n_batches}")
                size = sum(p.stat().st_size for p in (tmp / f"out_{how}_{n_batches}").glob("*.parquet")) / 2**20
                rows.append({"how": how, "batches": n_batches, "targets": n_targets, "seconds": got["seconds"],
                             "peak_mb": got["peak_mb"], "above_import_mb": got["peak_mb"] - base["peak_mb"],
                             "catalogue_mb": size})
                print(json.dumps(rows[-1]), flush=True)
            for p in sorted(root.rglob("*"), reverse=True):  # free the disk before the next size
                p.unlink() if p.is_file() else p.rmdir()
    print(f"import only: {base['peak_mb']:.0f} MB")
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.1f}"))


if __name__ == "__main__":
    main()
