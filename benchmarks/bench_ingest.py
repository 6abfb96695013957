"""Benchmark: reading and cleaning one star's whole Kepler light curve.

Two inputs:

* FITS: a synthetic 17-quarter (Q1-Q17) long-cadence star of ~65,000 points,
  written by :func:`phasemod.simulate.writers.write_kepler_fits` (1 % of
  cadences flagged, 0.5 % NaN), read back from its folder;
* text: the real ``kic9651065_lc.txt.xz`` (64,028 rows, BJD-2400000 + relative
  magnitude) from ``data/examples``.

For each: the median wall time of ``read_lightcurve`` over several repeats,
and a cProfile of one read listing what dominates.

Run from the repository root::

    .venv/bin/python benchmarks/bench_ingest.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from phasemod.io import read_lightcurve, write_lightcurve_parquet
from phasemod.io.quarters import KEPLER_QUARTERS_BKJD
from phasemod.io.canonical import make_lightcurve
from phasemod.seeding import target_rng
from phasemod.simulate.writers import write_kepler_fits

ROOT = Path(__file__).resolve().parents[1]
TEXT_FILE = ROOT / "data" / "examples" / "kic9651065_lc.txt.xz"
CADENCE = 1765.4629 / 86400.0
MODES = [(19.4777, 1.928), (21.7121, 0.850), (30.8019, 0.699), (17.6994, 0.609), (22.6943, 0.543)]


def synthetic_star(n_target: int = 65_000, seed: int = 0):
    """Q1-Q17 long cadences (monthly download gaps of ~1 d), five modes plus noise."""
    rng = target_rng(seed, "bench-ingest", "lightcurve")
    times, quarters = [], []
    for q in range(1, 18):
        start, end = KEPLER_QUARTERS_BKJD[q]
        t = 54833.0 + start + CADENCE * np.arange(int((end - start) / CADENCE) + 1)
        month = np.floor((t - t[0]) / 30.5)
        keep = (t - t[0]) - 30.5 * month > 1.0  # first day of each month lost to downloads
        keep[: int(1.0 / CADENCE)] = True
        times.append(t[keep])
        quarters.append(np.full(keep.sum(), q))
    t, q = np.concatenate(times), np.concatenate(quarters)
    if t.size > n_target:  # thin to the target size, as real stars lose cadences
        pick = np.sort(rng.choice(t.size, n_target, replace=False))
        t, q = t[pick], q[pick]
    flux = sum(a * np.cos(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi)) for f, a in MODES)
    flux = flux + rng.normal(0.0, 0.05, t.size)
    return make_lightcurve(t, flux, np.full(t.size, 0.05), q)


def timed(label: str, func, repeats: int):
    func()  # warm up (imports, caches)
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = func()
        runs.append(time.perf_counter() - start)
    print(f"{label:<44s} median {1e3 * statistics.median(runs):8.1f} ms   "
          f"(min {1e3 * min(runs):.1f}, max {1e3 * max(runs):.1f}; {repeats} runs)")
    return result


def profile(label: str, func, top: int = 14) -> None:
    """Print the functions that take the most time, by cumulative time (what dominates)."""
    profiler = cProfile.Profile()
    profiler.enable()
    func()
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("cumulative").print_stats(top)
    lines = [line for line in out.getvalue().splitlines() if line.strip()]
    start = next(i for i, line in enumerate(lines) if "ncalls" in line)
    print(f"\n--- profile: {label} (top {top} by cumulative time) ---")
    for line in lines[start : start + top + 1]:
        print(line.replace(str(ROOT / ".venv" / "lib"), "...")[:160])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "kplr"
        lc = synthetic_star()
        start = time.perf_counter()
        paths = write_kepler_fits(lc, folder, 1234567, flag_fraction=0.01, flag_bits=(1, 32),
                                  nan_fraction=0.005)
        print(f"wrote {len(paths)} FITS files, {len(lc)} points, in {time.perf_counter() - start:.2f} s")

        fits_lc = timed("FITS, 17 quarters (read + clean)", lambda: read_lightcurve(folder), args.repeats)
        timed("FITS, 17 quarters, no clipping", lambda: read_lightcurve(folder, clip_sigma=None),
              args.repeats)
        prov = fits_lc.attrs["provenance"]
        print(f"  -> {prov['n_points']} points kept of {prov['n_input_rows']}; dropped {prov['dropped']}")

        pq = write_lightcurve_parquet(fits_lc, Path(tmp) / "lc.parquet")
        timed("Parquet, canonical (read + clean)", lambda: read_lightcurve(pq), args.repeats)

        if TEXT_FILE.is_file():
            text_lc = timed("text, kic9651065_lc.txt.xz (read + clean)", lambda: read_lightcurve(TEXT_FILE),
                            args.repeats)
            prov = text_lc.attrs["provenance"]
            print(f"  -> {prov['n_points']} points kept of {prov['n_input_rows']}; dropped {prov['dropped']}")
        else:
            print(f"text benchmark skipped: {TEXT_FILE} not found")

        profile("FITS folder", lambda: read_lightcurve(folder))
        if TEXT_FILE.is_file():
            profile("text file", lambda: read_lightcurve(TEXT_FILE))


if __name__ == "__main__":
    main()
