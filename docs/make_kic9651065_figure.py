"""Make docs/figures/kic9651065_timedelays.png: the project's time delays of KIC 9651065.

Run from the repository root:  python docs/make_kic9651065_figure.py
Reads data/examples/kic9651065_lc.txt.xz (time BJD-2400000, relative magnitude).
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from phasemod import orbit
from phasemod.timedelays.hound import star_time_delays

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "examples" / "kic9651065_lc.txt.xz"
OUT = ROOT / "docs" / "figures" / "kic9651065_timedelays.png"
PUBLISHED = dict(porb=272.43, asini=184.6, e=0.467, varpi=2.199, tp=55128.3)  # Murphy et al. 2018


def main():
    data = np.loadtxt(DATA)
    time, flux = data[:, 0], -1e3 * (data[:, 1] - np.median(data[:, 1]))
    _, delays, info = star_time_delays(time, flux, {"frequencies": {"max_modes": 9}})
    mean = delays[delays["mode"] == "mean"]
    t_model = np.linspace(time[0], time[-1], 3000)
    model = orbit.time_delay_series(t_model, **PUBLISHED, segment_length=info["segment_length"])
    # the delays' zero point is arbitrary: align the published orbit by a weighted offset
    at_data = orbit.time_delay_series(mean["time"], **PUBLISHED, segment_length=info["segment_length"])
    w = 1 / mean["tau_err"] ** 2
    offset = np.sum(w * (mean["tau"] - at_data)) / np.sum(w)

    fig, ax = plt.subplots(figsize=(8, 3.6), constrained_layout=True)
    ax.errorbar(mean["time"], mean["tau"] - offset, mean["tau_err"], fmt="o", ms=3, lw=0.8, color="k", label="phasemod, 9 modes, 10-d segments")
    ax.plot(t_model, model, color="C3", lw=1.2, label="published orbit (Murphy et al. 2018), eq 12")
    ax.set_xlabel("time [BJD - 2400000]")
    ax.set_ylabel(r"time delay $\tau$ [s]")
    ax.set_title("KIC 9651065: light arrives late when $\\tau > 0$")
    ax.legend(loc="lower left", fontsize=8)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}; {len(mean)} segments, median error {np.median(mean['tau_err']):.1f} s")


if __name__ == "__main__":
    main()
