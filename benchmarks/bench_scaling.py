"""How one star's cost grows with light-curve length and number of modes (library, no workflow).

One simulated binary (P = 20 d, a1 sin i / c = 30 s, e = 0.2, 0.2 mmag noise),
timed through ``phasemod.timedelays.hound.star_time_delays`` (filter + frequencies + time delays)
and ``fitting.fit_orbit`` (MCMC), stage by stage:

* length: 1, 2, 4, 8, 12 quarters from Q2 (Q1 is only 34 d), and Q1-17, with 8 modes;
* modes: 3, 6, 10, 15 modes (``max_modes`` equal) on quarters 1-17.

The log-log slope of each curve is the measured exponent (cost ~ N^slope).
The number of targets enters only linearly (one star at a time per batch
process; see bench_survey.py for the per-star cost at survey scale).

Run::

    python benchmarks/bench_scaling.py --out docs/performance
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.config import defaults
from phasemod import fitting
from phasemod.simulate import simulate_star
from phasemod.timedelays.hound import star_time_delays

#: the survey's primary mass [Msun] (config schema default)
M1 = defaults()["m1"]

REPO = Path(__file__).resolve().parents[1]
ORBIT = dict(porb=20.0, asini=30.0, e=0.2, varpi=1.0, phi_p=0.3, noise_mmag=0.2, spectrum="typical", l_max=1)


def time_star(quarters: str, n_modes: int, seed: int = 1) -> dict:
    """Seconds of each step for one simulated star."""
    lc, _ = simulate_star(dict(ORBIT, quarters=quarters, n_modes=n_modes), seed=seed, target=f"scal_{quarters}")
    t0 = time.perf_counter()
    modes, delays, info = star_time_delays(lc["time"].to_numpy(), lc["flux"].to_numpy(), {"frequencies": {"max_modes": n_modes}})
    t1 = time.perf_counter()
    result = fitting.fit_orbit(delays, seed=seed, target="scaling", jitter=True, m1=M1)
    t2 = time.perf_counter()
    return {"quarters": quarters, "n_points": len(lc), "span_d": float(lc["time"].iloc[-1] - lc["time"].iloc[0]),
            "n_modes": n_modes, "n_used": int(modes["use"].sum()), "delays_s": t1 - t0, "fit_s": t2 - t1,
            "porb_fit": float(result.summary["porb"]), "converged": bool(result.converged)}


def slope(x, y) -> float:
    """Log-log slope (exponent of a power law through the points)."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="docs/performance")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out = out if out.is_absolute() else REPO / out
    out.mkdir(parents=True, exist_ok=True)
    time_star("2-3", 4)  # warm up numba / imports
    # Q1 is only 34 d long, so the 1..12-quarter curves start at Q2 (full quarters of ~90 d).
    length = pd.DataFrame([time_star(q, 8) for q in ("2", "2-3", "2-5", "2-9", "2-13", "1-17")])
    modes = pd.DataFrame([time_star("1-17", m) for m in (3, 6, 10, 15)])
    pd.set_option("display.width", 200)
    print(length.round(3).to_string())
    print(modes.round(3).to_string())
    fits = {"delays_vs_points": slope(length["n_points"], length["delays_s"]),
            "fit_vs_points": slope(length["n_points"], length["fit_s"]),
            "delays_vs_modes": slope(modes["n_used"], modes["delays_s"]),
            "fit_vs_modes": slope(modes["n_used"], modes["fit_s"])}
    print(json.dumps(fits, indent=1))
    length.to_csv(out / "scaling_length.csv", index=False)
    modes.to_csv(out / "scaling_modes.csv", index=False)
    (out / "scaling_slopes.json").write_text(json.dumps(fits, indent=1))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, df, x, label in ((axes[0], length, "n_points", "light-curve points (1-17 quarters)"),
                             (axes[1], modes, "n_used", "modes used")):
        ax.loglog(df[x], df["delays_s"], "o-", label=f"filter+frequencies+delays (slope "
                  f"{slope(df[x], df['delays_s']):.2f})")
        ax.loglog(df[x], df["fit_s"], "s-", label=f"MCMC fit (slope {slope(df[x], df['fit_s']):.2f})")
        ax.set_xlabel(label)
        ax.set_ylabel("seconds, one core")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=110)


if __name__ == "__main__":
    main()
