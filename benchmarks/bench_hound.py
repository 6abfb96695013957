"""Benchmark: the hound's first half (ingest -> filter -> frequencies -> time delays), per star, on one core.

Two modes:

* default: a 65,000-point, 4-year Kepler-like light curve with 10 modes
  (simulated binary), a simulated single with l <= 4, and the real
  KIC 9651065, each through the filter, frequency and time-delay functions;
* ``--survey N``: N realistic simulated Kepler stars of the survey benchmark
  (``bench_survey.survey_targets(N + 1, population="realistic")``, the first
  one only warms up) through the survey's own stage functions
  (:mod:`phasemod.survey.stages`: ingest, filter, frequencies, time delays),
  one star at a time, each stage's CPU time (``time.process_time``) the
  least of ``--repeats`` runs (the machine is shared: CPU time is what a
  stage costs, the least of a few runs what it costs without interference).

CPU and wall seconds are printed per stage.  BLAS, OpenMP and numba run one
thread (set below, before numpy is imported) and finufft runs one thread (its
default in :mod:`phasemod.photometry.spectrum`), as a workflow job does.

``--save FILE`` keeps the survey run's tables (light curves, high-passed
light curves, modes, delays, segment choices) and ``--compare FILE`` prints
how far this run's are from a saved one: the equality check of a change that
must not change the numbers (docs/performance/hound.md).

Run::

    python benchmarks/bench_hound.py
    python benchmarks/bench_hound.py --survey 15 --repeats 2 --save /tmp/hound_before.pkl
    python benchmarks/bench_hound.py --survey 15 --compare /tmp/hound_before.pkl
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import pickle  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_survey import survey_targets  # noqa: E402

import phasemod  # noqa: E402
from phasemod.config import defaults, settings  # noqa: E402
from phasemod.photometry import filtering, frequencies  # noqa: E402
from phasemod.simulate import simulate_star  # noqa: E402
from phasemod.survey import stages  # noqa: E402
from phasemod.timedelays.hound import target_time_delays  # noqa: E402

TD = defaults("timedelays")  # the survey's time-delay settings
DATA = Path(__file__).resolve().parents[1] / "data" / "examples" / "kic9651065_lc.txt.xz"
STAGES = ("ingest", "filter", "frequencies", "timedelays")


def timed(func):
    """``func()``, its CPU and its wall seconds."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = func()
    return out, time.process_time() - cpu, time.perf_counter() - wall


def hound(name, time_, flux):
    hp, c_filter, w_filter = timed(lambda: filtering.highpass_lightcurve(time_, flux))
    modes, c_freq, w_freq = timed(lambda: frequencies.extract_frequencies(time_, hp, max_modes=10))
    lc = pd.DataFrame({"time": time_, "flux": hp})
    (delays, info), c_td, w_td = timed(
        lambda: target_time_delays(lc["time"], lc["flux"], modes.assign(t_ref=modes.attrs["t_ref"]), TD))
    cpu, wall = c_filter + c_freq + c_td, w_filter + w_freq + w_td
    print(f"{name:28s} {time_.size:7d} {int(modes['use'].sum()):3d}/{len(modes):2d} "
          f"{c_filter:7.3f} {c_freq:7.3f} {c_td:7.3f} {cpu:7.3f} {wall:7.3f}")


def single_stars():
    print(f"{'star':28s} {'points':>7s} {'modes':>6s} {'filter':>7s} {'freqs':>7s} {'delays':>7s} "
          f"{'CPU':>7s} {'wall':>7s}  [s]")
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


def survey_stars(n: int, repeats: int, save: Path | None, compare: Path | None):
    """The survey's stages, star by star: the least CPU (and wall) seconds of ``repeats`` runs, per stage."""
    print(f"phasemod from {Path(phasemod.__file__).parent}")
    config = settings({"seed": 42})
    targets = survey_targets(n + 1, population="realistic")
    cpu = {s: {} for s in STAGES}
    wall = {s: {} for s in STAGES}
    tables = {}

    def one(rows):
        out = {}
        (lcs, _, _, status), c, w = timed(lambda: stages.ingest_batch(rows, config))
        out["ingest"] = (c, w)
        (hp, status), c, w = timed(lambda: stages.filter_batch(lcs, status, config))
        out["filter"] = (c, w)
        (modes, status), c, w = timed(lambda: stages.frequencies_batch(hp, status, config))
        out["frequencies"] = (c, w)
        (delays, info, status), c, w = timed(lambda: stages.timedelays_batch(hp, modes, status, config))
        out["timedelays"] = (c, w)
        return out, dict(lcs=lcs, hp=hp, modes=modes, delays=delays, info=info, status=status)

    one(targets.iloc[:1])  # warm-up
    for _ in range(repeats):
        for k in range(1, len(targets)):
            seconds, result = one(targets.iloc[k : k + 1])
            target = targets["target"].iloc[k]
            tables[target] = result
            for s, (c, w) in seconds.items():
                cpu[s][target] = min(cpu[s].get(target, np.inf), c)
                wall[s][target] = min(wall[s].get(target, np.inf), w)
    print(f"{n} realistic simulated Kepler stars, least of {repeats} run(s) per star and stage, one thread")
    print(f"{'stage':12s} {'CPU s/star':>10s} {'wall s/star':>11s}")
    for s in STAGES:
        print(f"{s:12s} {np.mean(list(cpu[s].values())):10.3f} {np.mean(list(wall[s].values())):11.3f}")
    print(f"{'total':12s} {sum(np.mean(list(cpu[s].values())) for s in STAGES):10.3f} "
          f"{sum(np.mean(list(wall[s].values())) for s in STAGES):11.3f}")
    merged = {key: pd.concat([tables[t][key] for t in tables], ignore_index=True) for key in next(iter(tables.values()))}
    if save is not None:
        with open(save, "wb") as fh:
            pickle.dump(merged, fh)
    if compare is not None:
        with open(compare, "rb") as fh:
            differences(merged, pickle.load(fh))


def differences(new: dict, old: dict):
    """Largest differences of this run's tables from a saved run's (same stars)."""
    def most(a, b, relative=False):
        a, b = np.asarray(a, float), np.asarray(b, float)
        if a.shape != b.shape or not np.array_equal(np.isfinite(a), np.isfinite(b)):
            return np.inf
        ok = np.isfinite(a)
        d = np.abs(a[ok] - b[ok]) / (np.abs(b[ok]) if relative else 1.0)
        return float(d.max(initial=0.0))

    print("status the same:", new["status"][["target", "status"]].equals(old["status"][["target", "status"]]))
    print(f"high-passed flux: max |difference| {most(new['hp']['flux'], old['hp']['flux']):.2e} mmag")
    m1, m0 = new["modes"], old["modes"]
    same_picks = len(m1) == len(m0) and (m1["use"].to_numpy() == m0["use"].to_numpy()).all()
    print("modes: the same picks and modes used:", same_picks)
    if same_picks:
        for c in ("frequency", "amplitude", "phase", "snr"):
            print(f"  {c:10s} max relative difference {most(m1[c], m0[c], relative=True):.2e}")
    for c in ("segment_length", "period_estimate", "segment_reason", "modes_left_out", "beats"):
        print(f"segments: {c} the same:", (new["info"][c].astype(str).to_numpy() == old["info"][c].astype(str).to_numpy()).all())
    d1, d0 = new["delays"], old["delays"]
    same_rows = len(d1) == len(d0) and (d1[["target", "mode", "segment_start"]].astype(str).to_numpy()
                                        == d0[["target", "mode", "segment_start"]].astype(str).to_numpy()).all()
    print("delays: the same rows:", same_rows)
    if same_rows:
        print(f"  tau max |difference| {most(d1['tau'], d0['tau']):.2e} s, tau_err {most(d1['tau_err'], d0['tau_err']):.2e} s "
              f"(median tau_err {float(np.median(d0['tau_err'])):.3g} s)")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--survey", type=int, default=0, help="N realistic survey stars through the survey's stages")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--save", type=Path, default=None)
    parser.add_argument("--compare", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.survey:
        survey_stars(args.survey, args.repeats, args.save, args.compare)
    else:
        single_stars()


if __name__ == "__main__":
    main()
