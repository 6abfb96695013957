"""Compare the catalogues of two survey runs, table by table and column by column.

The check of a change that must not move the science (e.g. a refactor):
run the same survey before and after it and compare::

    python benchmarks/compare_catalogues.py results_before results_after

Columns that measure the machine rather than the star (``seconds``,
``*_seconds``) are left out; every other value must agree to ``--rtol``
(default 0: identical).  Exit status 1 when any table differs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

TIMING = ("seconds",)


def _is_timing(column: str) -> bool:
    return column in TIMING or column.endswith("_seconds")


def compare_tables(a: pd.DataFrame, b: pd.DataFrame, rtol: float = 0.0) -> list[str]:
    """Differences between two catalogue tables, as readable lines (empty when they agree)."""
    out = []
    cols_a, cols_b = set(a.columns), set(b.columns)
    if cols_a != cols_b:
        out.append(f"columns only before: {sorted(cols_a - cols_b)}; only after: {sorted(cols_b - cols_a)}")
    if len(a) != len(b):
        return out + [f"{len(a)} rows before, {len(b)} after"]
    for c in sorted(cols_a & cols_b):
        if _is_timing(c):
            continue
        x, y = a[c].reset_index(drop=True), b[c].reset_index(drop=True)
        if pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y):
            xv, yv = x.to_numpy(float), y.to_numpy(float)
            same = np.isclose(xv, yv, rtol=rtol, atol=0.0, equal_nan=True) | (xv == yv)
        else:
            same = ((x.astype(str) == y.astype(str)) | (x.isna() & y.isna())).to_numpy()
        if not same.all():
            k = int(np.flatnonzero(~same)[0])
            label = a["target"].iloc[k] if "target" in a else k
            out.append(f"{c}: {int((~same).sum())} of {len(same)} rows differ (first: {label}: {x.iloc[k]!r} -> {y.iloc[k]!r})")
    return out


def compare_runs(before: Path, after: Path, rtol: float = 0.0) -> dict[str, list[str]]:
    """``{table: differences}`` for every Parquet file of ``before/catalogue``."""
    report = {}
    for path in sorted((Path(before) / "catalogue").glob("*.parquet")):
        other = Path(after) / "catalogue" / path.name
        if not other.exists():
            report[path.stem] = ["missing after"]
            continue
        report[path.stem] = compare_tables(pd.read_parquet(path), pd.read_parquet(other), rtol)
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--rtol", type=float, default=0.0)
    args = parser.parse_args(argv)
    report = compare_runs(args.before, args.after, args.rtol)
    for table, diffs in report.items():
        print(f"{table}: {'identical' if not diffs else ''}")
        for line in diffs:
            print(f"  {line}")
    return int(any(report.values()))


if __name__ == "__main__":
    sys.exit(main())
