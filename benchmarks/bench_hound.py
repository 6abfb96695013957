"""Benchmark: the hound's first half for one star, stage by stage, on one core.

A 65,000-point, 4-year Kepler-like light curve with 10 modes (simulated), and
the real KIC 9651065.  Run:  python benchmarks/bench_hound.py
"""

import time
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.photometry import filtering, frequencies
from phasemod.simulate import simulate_star
from phasemod.config import defaults
from phasemod.timedelays.hound import target_time_delays

TD = defaults("timedelays")  # the survey's time-delay settings
DATA = Path(__file__).resolve().parents[1] / "data" / "examples" / "kic9651065_lc.txt.xz"


def timed(func):
    start = time.perf_counter()
    out = func()
    return out, time.perf_counter() - start


def hound(name, time_, flux):
    hp, t_filter = timed(lambda: filtering.highpass_lightcurve(time_, flux))
    modes, t_freq = timed(lambda: frequencies.extract_frequencies(time_, hp, max_modes=10))
    lc = pd.DataFrame({"time": time_, "flux": hp})
    (delays, info), t_td = timed(lambda: target_time_delays(lc["time"], lc["flux"], modes.assign(t_ref=modes.attrs["t_ref"]), TD))
    total = t_filter + t_freq + t_td
    print(
        f"{name:28s} {time_.size:7d} {int(modes['use'].sum()):3d}/{len(modes):2d} "
        f"{t_filter:7.3f} {t_freq:7.3f} {t_td:7.3f} {total:7.3f}"
    )


def main():
    print(f"{'star':28s} {'points':>7s} {'modes':>6s} {'filter':>7s} {'freqs':>7s} {'delays':>7s} {'total':>7s}  [s]")
    # warm-up: numba and finufft initialisation are not part of a star's cost
    lc, _ = simulate_star(dict(quarters="1", noise_mmag=0.2), seed=0, target="warm")
    hound("(warm-up, 1 quarter)", lc["time"].to_numpy(), lc["flux"].to_numpy())
    for target, spec in [
        ("simulated binary, 10 modes", dict(porb=272.0, asini=185.0, e=0.47, varpi=2.2, phi_p=0.3, n_modes=10, l_max=2)),
        ("simulated single, l<=4", dict(n_modes=None, l_max=4, noise_mmag=0.13)),
    ]:
        lc, _ = simulate_star(spec, seed=1, target=target)
        hound(target, lc["time"].to_numpy(), lc["flux"].to_numpy())
    if DATA.exists():
        data = np.loadtxt(DATA)
        hound("KIC 9651065 (real)", data[:, 0], -1e3 * (data[:, 1] - np.median(data[:, 1])))


if __name__ == "__main__":
    main()
