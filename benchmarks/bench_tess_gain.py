"""Detection limits of a Kepler + TESS single star with and without TESS, 10-10,000 d (issue 17).

The docs' single star (docs/tess.md "The gain from TESS"): Kepler Q0-17 and 13 Kepler-field FFI
sectors up to sector 82, 8 modes, 0.3 mmag, seed 2, no orbit.  Its joint delays
(:func:`phasemod.timedelays.joint.joint_time_delays`) go through
:func:`phasemod.fitting.instruments.tess_gain` (the survey's detection and limits), once as the
survey makes them now and once with the TESS segments' other picks left in the light curve
(``other_picks=False``: the TESS delay errors before 2026-12-24's fix), side by side.

    .venv/bin/python benchmarks/bench_tess_gain.py [--seed 2] [--target single] [--figure docs/tess/tess_gain.png]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from phasemod.fitting.instruments import tess_gain
from phasemod.simulate.tess import simulate_tess_star
from phasemod.survey.tess_gain import plot_gain
from phasemod.timedelays.joint import joint_time_delays

SECTORS = "14;15;26;40;41;53;54;55;74;75;80;81;82"
SHOWN = (100.0, 412.0, 1000.0, 2424.0, 3455.0, 4924.0, 7017.0, 10_000.0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", help="PNG of the limits now")
    parser.add_argument("--seed", type=int, default=2, help="the star's seed (2: the docs' table)")
    parser.add_argument("--target", default="single", help="its name, which also seeds its draws (seed 1 and "
                        "'joint_single': test_tess_limits' star, with a 1.4-mmag mode beside a used one)")
    args = parser.parse_args(argv)
    lc, _ = simulate_tess_star({"asini": 0.0, "porb": 1000.0, "n_modes": 8, "noise_mmag": 0.3}, SECTORS, "ffi",
                               with_kepler=True, seed=args.seed, target=args.target)
    tables = {}
    for label, other in (("before", False), ("now", True)):
        start = time.process_time()
        delays, _, info = joint_time_delays(lc["time"], lc["flux"], lc["sector"], other_picks=other)
        tables[label] = tess_gain(delays, target="single")
        tess = delays[(delays["instrument"] == "tess") & (delays["mode"] == "mean")]
        print(f"{label}: TESS mean-delay error median {tess['tau_err'].median():.2f} s, "
              f"{time.process_time() - start:.1f} CPU s")
    porb = tables["now"]["porb"].to_numpy()
    rows = [int(np.argmin(np.abs(np.log(porb / p)))) for p in SHOWN]
    print("| P [d] | " + " | ".join(f"{porb[k]:,.0f}" for k in rows) + " |")
    print("|---" * (len(rows) + 1) + "|")
    now, before = tables["now"], tables["before"]
    for name, table, col, fmt in (("Kepler alone [s]", now, "asini_limit_kepler", "{:.2f}"),
                                  ("Kepler + TESS, before [s]", before, "asini_limit_joint", "{:.2f}"),
                                  ("Kepler + TESS [s]", now, "asini_limit_joint", "{:.2f}"),
                                  ("Kepler + TESS, free TESS zero point (estimate) [s]", now,
                                   "asini_limit_joint_offset", "{:.2f}"),
                                  ("m2 limit, Kepler alone [Msun]", now, "m2_limit_kepler", "{:.4f}"),
                                  ("m2 limit, Kepler + TESS [Msun]", now, "m2_limit_joint", "{:.4f}")):
        print(f"| {name} | " + " | ".join(fmt.format(table[col].iloc[k]) for k in rows) + " |")
    if args.figure:
        plot_gain(now.assign(target="single"), args.figure, "single")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
