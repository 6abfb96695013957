"""Profile: where each survey stage's seconds go, per star, in one process.

Runs N stars of the survey benchmark's population (``bench_survey.survey_targets``,
realistic by default) through the same stage functions the workflow scripts call
(:mod:`phasemod.survey.stages`: ingest, filter, frequencies, time delays,
detect with limits, completeness and whole-hound injections, vetting and
limit figures, fit with chains and orbit figures), each stage under
``cProfile``.  CPU seconds (``time.process_time``) are recorded beside wall
seconds because this 2-core machine is often shared: CPU time is what a stage
costs, wall time what it took.

For each stage it prints the seconds per star and the functions with the most
cumulative time (phasemod's own, then the libraries'), and writes

* ``profile_stages.csv``: stage, wall and CPU seconds, targets;
* ``profile_<stage>.txt``: the cProfile table sorted by cumulative time;
* ``profile_fit_targets.csv``: the fit stage's seconds per fitted binary.

Run::

    python benchmarks/profile_stages.py --n 20 --fraction-binary 0.3 --out docs/performance/profile

Numba compilation and finufft planning are not a star's cost: a one-star
warm-up batch runs every stage first and is not counted.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_survey import survey_targets  # noqa: E402

from phasemod.config import settings  # noqa: E402
from phasemod.survey import stages  # noqa: E402

STAGES = ("ingest", "filter", "frequencies", "timedelays", "detect", "figures", "fit")


def run_batch(targets: pd.DataFrame, config: dict, workdir: Path, profile: dict | None = None) -> dict:
    """Every stage of one batch in this process; returns (wall, cpu) seconds per stage.

    ``profile``: stage -> cProfile.Profile to run that stage under (None: no profiling).
    """
    seconds = {}

    def timed(stage, func):
        prof = profile.get(stage) if profile else None
        w0, c0 = time.perf_counter(), time.process_time()
        if prof is not None:
            prof.enable()
        try:
            return func()
        finally:
            if prof is not None:
                prof.disable()
            seconds[stage] = (time.perf_counter() - w0, time.process_time() - c0)

    lcs, rvs, _, status = timed("ingest", lambda: stages.ingest_batch(targets, config))
    hp, status = timed("filter", lambda: stages.filter_batch(lcs, status, config))
    modes, status = timed("frequencies", lambda: stages.frequencies_batch(hp, status, config))
    out = timed("timedelays", lambda: stages.timedelays_batch(hp, modes, status, config))
    delays, status = out[0], out[-1]

    def detect():
        det, lim, cells, _, st = stages.detect_batch(delays, status, config, lightcurves=hp, modes=modes)
        det, _ = stages.vetting_batch(det, delays, modes, hp, config, workdir / "vetting")
        return det, lim, cells, st

    det, lim, cells, status = timed("detect", detect)
    timed("figures", lambda: stages.figures_batch(lim, cells, workdir / "figures", detections=det, config=config))
    cands, fit_status = timed("fit", lambda: stages.fit_batch(
        delays, det, status, config, chains_dir=workdir / "chains", figures_dir=workdir / "orbits",
        simulated_rvs=rvs))
    seconds["_fit_status"] = fit_status
    seconds["_status"] = status
    return seconds


def top_functions(prof: cProfile.Profile, n: int = 25) -> str:
    """The profile's table sorted by cumulative time, first ``n`` rows."""
    out = io.StringIO()
    pstats.Stats(prof, stream=out).strip_dirs().sort_stats("cumulative").print_stats(n)
    return out.getvalue()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20)
    parser.add_argument("--fraction-binary", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=2016)
    parser.add_argument("--population", default="realistic")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--top", type=int, default=30)
    args = parser.parse_args(argv)
    config = settings({"seed": 42})
    targets = survey_targets(args.n + 1, seed=args.seed, fraction_binary=args.fraction_binary,
                             population=args.population)
    warm, survey = targets.iloc[:1], targets.iloc[1:]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # a warm-up batch that reaches the fit stage: a binary if there is one
        binaries = survey[survey["asini"] > 0]
        if len(binaries):
            warm = binaries.iloc[:1]
        run_batch(warm, config, tmp / "warm")
        profiles = {s: cProfile.Profile() for s in STAGES}
        seconds = run_batch(survey, config, tmp / "survey", profiles)
    n = len(survey)
    fit_status = seconds.pop("_fit_status")
    status = seconds.pop("_status")
    rows = [{"stage": s, "wall_s": seconds[s][0], "cpu_s": seconds[s][1], "targets": n,
             "wall_per_star": seconds[s][0] / n, "cpu_per_star": seconds[s][1] / n} for s in STAGES]
    table = pd.DataFrame(rows)
    fitted = fit_status[fit_status["stage"] == "fit"] if "stage" in fit_status else fit_status
    print(f"{n} stars ({int((survey['asini'] > 0).sum())} simulated binaries), "
          f"{int(status['status'].isin(['binary', 'long_period_candidate']).sum())} candidates fitted")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print(f"total per star: wall {table['wall_per_star'].sum():.2f} s, CPU {table['cpu_per_star'].sum():.2f} s")
    if "seconds" in fitted:
        print("fit seconds per fitted target:", fitted["seconds"].describe().round(2).to_dict())
    for stage in STAGES:
        text = top_functions(profiles[stage], args.top)
        print(f"\n===== {stage} =====\n{text}")
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / f"profile_{stage}.txt").write_text(text)
    if args.out is not None:
        table.to_csv(args.out / "profile_stages.csv", index=False)
        fitted.to_csv(args.out / "profile_fit_targets.csv", index=False)


if __name__ == "__main__":
    main()
