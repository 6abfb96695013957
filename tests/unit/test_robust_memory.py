"""A target too large for its stage ends as ``failed`` with the reason before the job runs out of memory (issue 20).

An out-of-memory kill takes a whole batch job, which no per-target isolation can catch. The attack:
a huge star in a batch with a normal one. Every test uses a small ``job_memory_mb`` (a config cap),
never a real out-of-memory condition, and stays far below 1 GB.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from phasemod.config import settings
from phasemod.survey import memory, stages
from phasemod.survey.memory import MemoryGuard, TooLarge

ROOT = Path(__file__).resolve().parents[2]


def _kepler_hare(target):
    return {"target": target, "source": "simulate", "quarters": "1", "n_modes": 3}


def _ok(target):
    return {"target": target, "status": "ok", "stage": "ingest", "reason": "", "seconds": 0.0}


def _white(target, n, seed):
    """A light curve of ``n`` points at Kepler short cadence (white noise and one mode), long format."""
    rng = np.random.default_rng(seed)
    t = 55000.0 + np.arange(n) * 58.85 / 86400
    return pd.DataFrame({"target": target, "time": t, "flux": np.cos(2 * np.pi * 15.3 * t) + rng.normal(0, 0.3, n),
                         "flux_err": 0.3, "quarter": np.int16(2)})


def test_a_huge_simulated_star_fails_before_it_is_simulated_and_its_batch_mate_survives():
    # 4 TESS sectors at 20 s: ~0.47 million points. With a 600-MB job the frequency stage could not hold
    # it; before issue 20 it was simulated whole and went on until the job was killed.
    huge = {"target": "huge", "source": "simulate", "sectors": "1-4", "tess_cadence": "20", "n_modes": 3}
    targets = pd.DataFrame([huge, _kepler_hare("normal")])
    config = {"seed": 5, "job_memory_mb": 600}
    lightcurves, _, _, status = stages.ingest_batch(targets, config)
    by = status.set_index("target")
    assert by.loc["normal", "status"] == "ok", by.loc["normal", "reason"]
    assert by.loc["huge", "status"] == "failed"
    reason = by.loc["huge", "reason"]
    assert reason.startswith("ingest: TooLarge: up to ") and "job_memory_mb = 600" in reason, reason
    assert "mem_mb" in reason and "batch_size" in reason  # what to do about it
    assert by.loc["huge", "seconds"] < 0.5  # refused from its sectors and cadence, not simulated
    assert set(lightcurves["target"]) == {"normal"}
    # the same batch with room for it: the star is simulated (the guard, not the star, made the difference)
    _, _, _, status = stages.ingest_batch(targets, {"seed": 5, "job_memory_mb": 1500})
    assert (status["status"] == "ok").all(), status["reason"].tolist()


def test_a_tess_hare_certainly_over_max_points_is_refused_unsimulated_even_without_a_memory_check():
    huge = {"target": "huge", "source": "simulate", "sectors": "1-40", "tess_cadence": "20"}  # ~4.7 million
    start = time.perf_counter()
    _, _, _, status = stages.ingest_batch(pd.DataFrame([huge]), {"job_memory_mb": None})
    assert time.perf_counter() - start < 2
    assert status.loc[0, "status"] == "failed"
    assert re.search(r"at least \d+ points, more than ingest.max_points = 2500000", status.loc[0, "reason"])


def test_text_files_of_a_batch_fill_the_job_and_the_next_is_refused_by_its_reader(tmp_path):
    # Three 60,000-point files; the job has room for the light curves of two: the third is read only up
    # to the points that still fit, then refused with the reason, and the first two go on.
    n = 60_000
    paths = []
    for k in range(3):
        lc = _white(f"f{k}", n, seed=k)
        path = tmp_path / f"f{k}.txt"
        np.savetxt(path, np.column_stack([lc["time"], 1 + 1e-3 * lc["flux"], np.full(n, 1e-4)]), fmt="%.8f %.9f %.2e",
                   header="time flux flux_err")
        paths.append(path)
    need_two = memory.survey_need_mb(n, 2 * n)[0]
    need_three = memory.survey_need_mb(n, 3 * n)[0]
    job = (need_two + need_three) / 2
    targets = pd.DataFrame({"target": ["f0", "f1", "f2"], "source": "file", "path": [str(p) for p in paths]})
    lightcurves, _, _, status = stages.ingest_batch(targets, {"job_memory_mb": job, "ingest": {"min_span_days": 0}})
    by = status.set_index("target")
    assert list(by["status"]) == ["ok", "ok", "failed"], by["reason"].tolist()
    assert "fit in job_memory_mb" in by.loc["f2", "reason"] and "120000 light-curve rows" in by.loc["f2", "reason"]
    assert set(lightcurves["target"]) == {"f0", "f1"}


def test_each_later_stage_refuses_the_huge_star_and_runs_the_normal_one():
    # a batch table from a run with a larger job (or an older version): every stage checks again
    normal, huge = _white("normal", 20_000, 1), _white("huge", 400_000, 2)
    lightcurves = pd.concat([huge, normal], ignore_index=True)
    status = pd.DataFrame([_ok("huge"), _ok("normal")])
    rows = len(lightcurves)
    job = (memory.stage_need_mb("filter", 20_000, rows) + memory.stage_need_mb("filter", 400_000, rows)) / 2
    config = {"job_memory_mb": job}
    start = time.perf_counter()
    filtered, st = stages.filter_batch(lightcurves, status, config)
    by = st.set_index("target")
    assert by.loc["normal", "status"] == "ok" and by.loc["huge", "status"] == "failed"
    assert "400000 points would need" in by.loc["huge", "reason"] and "in the filter stage" in by.loc["huge", "reason"]
    assert by.loc["huge", "seconds"] < 0.1 and set(filtered["target"]) == {"normal"}
    assert time.perf_counter() - start < 30
    # the frequency stage likewise, on a table that holds both
    freq_job = (memory.stage_need_mb("frequencies", 20_000, rows)
                + memory.stage_need_mb("frequencies", 400_000, rows)) / 2
    guard = MemoryGuard("frequencies", settings({"job_memory_mb": freq_job}), rows)
    guard.check(20_000)
    with pytest.raises(TooLarge, match="in the frequencies stage"):
        guard.check(400_000)


def test_a_full_kepler_short_cadence_star_fits_the_default_job_and_the_profile_gives_that_memory():
    config = settings({})
    job = config["job_memory_mb"]
    need, stage = memory.survey_need_mb(2_000_000, 2_000_000)
    assert need < job, f"a 2-million-point star needs ~{need:.0f} MB ({stage}), the default job {job} MB"
    assert memory.points_that_fit(job, 0) >= 2_000_000
    # the SLURM profile gives every per-batch stage at least that much
    profile = yaml.safe_load((ROOT / "profiles" / "slurm" / "config.yaml").read_text())
    for rule in ("ingest", "filter", "frequencies", "timedelays", "detect", "fit"):
        mem = profile["set-resources"].get(rule, {}).get("mem_mb", profile["default-resources"]["mem_mb"])
        assert mem >= job, f"profile gives {rule} {mem} MB, job_memory_mb is {job}"


PEAK = """
import sys, tracemalloc
import numpy as np, pandas as pd
from phasemod.survey import stages
from phasemod.survey.memory import MARGIN, STAGE_COST

n = int(sys.argv[2])
rng = np.random.default_rng(4)
t = 55000.0 + np.arange(n) * 58.85 / 86400
freqs = np.array([12.1, 14.7, 17.3, 19.9, 22.6, 25.2, 27.9, 31.4, 35.1, 38.8])  # a delta Scuti's ten modes
amps = np.array([5.0, 3.0, 2.0, 1.5, 1.0, 0.8, 0.6, 0.5, 0.4, 0.3])
flux = sum(a * np.cos(2 * np.pi * f * t + f) for f, a in zip(freqs, amps)) + rng.normal(0, 0.3, n)
lc = pd.DataFrame({"target": "s", "time": t, "flux": flux, "flux_err": 0.3, "quarter": np.int16(2)})
status = pd.DataFrame([{"target": "s", "status": "ok", "stage": "ingest", "reason": "", "seconds": 0.0}])
stage = {"filter": stages.filter_batch, "frequencies": stages.frequencies_batch}[sys.argv[1]]
tracemalloc.start()  # numpy's arrays are traced too
held, _ = tracemalloc.get_traced_memory()
out, st = stage(lc, status, {"job_memory_mb": None})
_, peak = tracemalloc.get_traced_memory()
assert st.loc[0, "status"] == "ok", st.loc[0, "reason"]
fixed, per_point = STAGE_COST[sys.argv[1]]
print((peak - held) / 1e6, MARGIN * (fixed + per_point * n / 1e6))
"""


@pytest.mark.parametrize("stage,n", [("filter", 200_000), ("frequencies", 100_000)])
def test_the_estimate_bounds_the_measured_peak(stage, n):
    """What the stage allocates at its peak (Python and numpy, traced) stays below its estimated working memory.

    Traced allocations, not the resident memory: that also moves with the pages other processes of a
    shared machine make the kernel drop and reload (up to +60 MB between two runs of the same stage here).
    """
    out = subprocess.run([sys.executable, "-c", PEAK, stage, str(n)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    used_mb, estimate_mb = map(float, out.stdout.split()[-2:])
    assert used_mb < estimate_mb, f"{stage}, {n} points: used {used_mb:.0f} MB, estimated {estimate_mb:.0f}"


def test_the_guard_is_deterministic_and_needs_no_measurement():
    # counts only: the same batch gives the same decision on any machine, in any run
    a = memory.stage_need_mb("filter", 123_456, 654_321)
    assert a == memory.stage_need_mb("filter", 123_456, 654_321)
    assert memory.stage_need_mb("filter", 2 * 123_456, 654_321) > a
    assert memory.stage_need_mb("filter", 123_456, 2 * 654_321) > a
