"""The survey workflow, blind, on the real Kepler stars of data/examples (config/kepler_examples.csv).

What a user gets from ``snakemake --config targets=config/kepler_examples.csv``: every star classified
from its light curve alone, the RV files switching on the joint fits, the PB2 split found from the
per-mode delays, and the published orbits reproduced (paper Tables 3 and 4; Murphy et al. 2018).
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from phasemod.tables import read_table

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"

pytestmark = [pytest.mark.slow, pytest.mark.realdata]

#: Murphy et al. (2018): (value, 1 sigma)
KIC9651065 = {"porb": (272.43, 0.30), "asini": (184.6, 2.5), "e": (0.467, 0.021), "varpi": (2.199, 0.043)}
#: paper Table 4 (PM + RV) in our labels: star 1 = component a (varpi = 6.0187), whose a sin i / c is 45.02 s
KIC10080943 = {"porb": (15.33619, 0.00004), "asini": (45.02, 0.02), "asini2": (43.22, 0.02), "e": (0.4539, 0.0003),
               "varpi": (6.0187, 0.0009), "q": (1 / 0.960, 0.001 / 0.960**2)}


def _err(row, name, truth):
    return row[name + "_err_minus"] if row[name] > truth else row[name + "_err_plus"]


@pytest.fixture(scope="module")
def catalogue(tmp_path_factory):
    results = tmp_path_factory.mktemp("kepler")
    cmd = [str(SNAKEMAKE), "--cores", "2", "--config", "targets=config/kepler_examples.csv", f"results={results}"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    targets = read_table(results / "catalogue" / "targets.parquet").set_index("target")
    candidates = read_table(results / "catalogue" / "candidates.parquet").set_index("target")
    return targets, candidates, results


def test_every_star_classified_blind(catalogue):
    targets, candidates, results = catalogue
    assert (targets.loc[["KIC9651065", "KIC6780873", "KIC10080943"], "status"] == "binary").all()
    # the non-pulsating 2010-layout FITS file is a row with its reason, not a crash
    assert targets.loc["KIC757076", "status"] == "failed" and "span" in targets.loc["KIC757076", "reason"]
    # the 9.15-d and 15.3-d orbits need short segments, chosen from the delays themselves
    assert targets.loc["KIC6780873", "segment_days"] < 9.1547 / 3
    assert targets.loc["KIC10080943", "segment_days"] < 15.336 / 3
    for star in ("KIC9651065", "KIC6780873", "KIC10080943"):
        assert (results / "figures" / "orbits" / "0000" / f"{star}_orbit.png").stat().st_size > 0


def test_kic9651065_matches_murphy_2018(catalogue):
    _, cand, _ = catalogue
    row = cand.loc["KIC9651065"]
    assert row["pulsators"] == 1 and not row["used_rv"]
    for name, (value, sigma) in KIC9651065.items():
        assert abs(row[name] - value) < 2 * np.hypot(_err(row, name, value), sigma), (name, row[name], value)


def test_kic10080943_pb2_sb2_matches_table4(catalogue):
    """Issue criterion: P, e, varpi, both a sin i / c and q within 3 sigma or 1 per cent, whichever is wider."""
    _, cand, results = catalogue
    row = cand.loc["KIC10080943"]
    assert row["pulsators"] == 2 and row["used_rv"] and row["n_rv"] == 48
    for name, (value, sigma) in KIC10080943.items():
        tol = max(3 * np.hypot(_err(row, name, value), sigma), 0.01 * abs(value))
        assert abs(row[name] - value) <= tol, (name, row[name], value, tol)
    # the strongest mode (13.95 c/d) pulsates in component a, the 15.68- and 12.89-c/d ones in component b
    delays = read_table(results / "catalogue" / "timedelays.parquet")
    delays = delays[(delays["target"] == "KIC10080943") & (delays["mode"] != "mean")]
    freq = delays.groupby("mode")["frequency"].first()
    star1 = {round(freq[m], 2) for m in row["modes_star1"].split(";")}
    star2 = {round(freq[m], 2) for m in row["modes_star2"].split(";")}
    assert 13.95 in star1 and {15.68, 12.89} <= star2, (star1, star2)


def test_kic6780873_joint_fit_uses_its_rvs(catalogue):
    """PM + RV: the published a1 sin i / c, f(M) and K1 within 2 sigma (see docs/rv_pb2.md)."""
    _, cand, _ = catalogue
    row = cand.loc["KIC6780873"]
    assert row["used_rv"] and row["n_rv"] == 9
    for name, (value, sigma) in {"asini": (16.278, 0.045), "mass_function": (0.0553, 0.0004),
                                 "k1": (38.77, 0.06)}.items():
        assert abs(row[name] - value) < 2 * np.hypot(_err(row, name, value), sigma), (name, row[name], value)


@pytest.mark.xfail(strict=False, reason=(
    "issue 15: our PM + RV P is 9.1579 +- 0.0008 d against the published 9.1547 +- 0.0003 d (3.6 sigma). Not the "
    "delays: alone they give 9.1579 +- 0.0020 (fit_target, e free) and a circular orbit's chi^2 is lowest at "
    "9.1567 with 9.1547 at delta chi^2 = 1.0 with the error scale k = 0.56 (2026-12-18); the two modes have no "
    "neighbour, so the new neighbour handling changes nothing. The 9 RVs of data/examples set the error bar "
    "(0.0020 -> 0.0008 d) and are not the published orbit's (docs/rv_pb2.md: it misses them by ~20 km/s)"))
def test_kic6780873_period_within_three_sigma(catalogue):
    _, cand, _ = catalogue
    row = cand.loc["KIC6780873"]
    assert abs(row["porb"] - 9.1547) < 3 * np.hypot(_err(row, "porb", 9.1547), 0.0003)
