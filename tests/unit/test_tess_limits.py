"""Issue 17 (c): TESS detection limits checked by injection into a simulated TESS star.

:func:`phasemod.detection.limits.detection_limits` defines the limit at a period as the a1 sin i / c at
which half of all circular orbits (over orbital phase) are detected.  Here circular orbits are put into
the light curve of a simulated single star with one year in the continuous viewing zone (sectors 1-13,
10-min FFIs, 8 modes, 1 mmag per point), at evenly spaced orbital phases, and the whole hound and the
detection run again (the survey's own settings, :func:`phasemod.detection.injection.inject_orbit`).

Measured (docs/tess.md, 16 phases, P = 30 d, limit 3.70 s): recovered 0/16 at the limit, 1/16 at 1.15x,
9/16 at 1.3x, 15/16 at 1.5x; the same orbits added to the star's delays instead (the detection alone):
3/16, 6/16, 14/16, 16/16.  The limit is optimistic by ~30 per cent for the whole hound on a TESS year.
"""

import numpy as np
import pytest

from phasemod.config import settings
from phasemod.detection import DetectConfig, classify
from phasemod.detection.injection import inject_orbit
from phasemod.detection.limits import circular_curves, detection_limits
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.simulate.tess import simulate_tess_star
from phasemod.timedelays.hound import filtered_star_delays
from phasemod.timedelays.joint import joint_time_delays

N_PHASES = 16
PERIOD = 30.0  # [d]: three segments of 10 d, well inside the year


@pytest.fixture(scope="module")
def tess_single():
    lc, truth = simulate_tess_star({"porb": None, "asini": 0.0, "n_modes": 8, "noise_mmag": 1.0}, "1-13", 600.0,
                                   seed=11, target="single")
    assert not truth["is_binary"]
    cfg = settings(None)
    f = cfg["filter"]
    t = lc["time"].to_numpy()
    flux = highpass_lightcurve(t, lc["flux"].to_numpy(), f["cutoff"], f["width"], f["n_protect"])
    modes, delays, _ = filtered_star_delays(t, flux, cfg)
    dc = DetectConfig.from_mapping(cfg["detect"])
    row = classify(delays, dc, target="single")
    assert row["status"] == "not_detected", row["reason"]
    limit = float(detection_limits(delays, porb=[PERIOD], config=dc, detection=row)["asini_limit"].iloc[0])
    return t, flux, modes, cfg, dc, limit


def _recovered(tess_single, factor):
    """Fraction of circular orbits at ``factor`` x the limit that the whole hound finds at their period."""
    t, flux, modes, cfg, dc, limit = tess_single
    found = 0
    for k in range(N_PHASES):
        tp = t[0] + (k + 0.5) / N_PHASES * PERIOD
        injected = inject_orbit(t, flux, modes, PERIOD, factor * limit, 0.0, 0.0, tp)
        _, delays, _ = filtered_star_delays(t, injected, cfg)
        row = classify(delays, dc, target="single")
        found += row["status"] == "binary" and abs(row["peak_period"] / PERIOD - 1.0) < 0.05
    return found / N_PHASES


@pytest.mark.slow
def test_the_tess_limit_is_right_within_a_factor_of_one_and_a_half(tess_single):
    """Half of the orbits are found somewhere between 2/3 and 3/2 of the claimed limit."""
    assert 0.5 < tess_single[-1] < 20.0  # a few seconds for 1 mmag, 8 modes, a year
    assert _recovered(tess_single, 1.5) >= 0.75
    assert _recovered(tess_single, 1.0 / 1.5) <= 0.25


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 17 (c): at the claimed TESS limit the whole hound finds 0/16 circular "
                                       "orbits (50 per cent at ~1.3x the limit; docs/tess.md)")
def test_half_of_the_orbits_at_the_tess_limit_are_found(tess_single):
    # 16 phases: 8 expected, binomial sd 2; 3 sd either side
    assert 2 / 16 <= _recovered(tess_single, 1.0) <= 14 / 16


# --- Kepler + TESS: the joint limits (phasemod.fitting.instruments.tess_gain) against injections into the joint
# delays (the detection alone; the whole hound would cost a Kepler star's hound per injection).  Measured
# (docs/tess.md, 16 phases, the TESS segments' other picks fitted or subtracted since 2026-12-24): P = 3000 d,
# limit 1.25 s: detected 6/16 at the limit, 11/16 at 1.5x, 12/16 at 2x; P = 10,000 d, limit 2.66 s: 7/16, 11/16,
# 14/16 (before: 1.94 s, 5/16, 11/16, 12/16; 4.72 s, 4/16, 9/16, 11/16).  The peak is never the period: a 3000-d
# orbit peaks at 2,804-2,828 d or 1,699-1,771 d, a 10,000-d one at 2,160-2,800 d.  The same noise-free curve on the
# same times and errors does that in DelaySearch's spectrum (the line fitted first, then the sinusoid: 2,817 or
# 1,753 d by orbital phase), while fitting the line and the sinusoid together peaks at 3,003 d at every phase.

JOINT_SECTORS = "14;15;26;40;41;53;54;55;74;75;80;81;82"


@pytest.fixture(scope="module")
def joint_single():
    lc, truth = simulate_tess_star({"porb": None, "asini": 0.0, "n_modes": 8, "noise_mmag": 0.3}, JOINT_SECTORS, "ffi",
                                   with_kepler=True, seed=1, target="joint_single")
    delays, _, info = joint_time_delays(lc["time"], lc["flux"], lc["sector"])
    assert info["cycle_count_unambiguous"]
    dc = DetectConfig.from_mapping(settings(None)["detect"])
    row = classify(delays, dc, target="j")
    assert row["status"] == "not_detected", row["reason"]
    return delays, dc, row, float(info["segment_length"])


def _joint_injections(joint_single, porb, factor):
    """(detected, at the right period) fractions of circular orbits at ``factor`` x the joint limit."""
    delays, dc, row, seg = joint_single
    limit = float(detection_limits(delays, porb=[porb], config=dc, detection=row)["asini_limit"].iloc[0])
    detected = right = 0
    for k in range(N_PHASES):
        injected = delays.copy()
        injected["tau"] += circular_curves(injected["time"].to_numpy(), porb, (k + 0.5) / N_PHASES, seg)[:, 0] * (
            factor * limit)
        r = classify(injected, dc, target="j")
        detected += r["status"] != "not_detected"
        right += r["status"] != "not_detected" and abs(r["peak_period"] / porb - 1.0) < 0.05
    return detected / N_PHASES, right / N_PHASES


@pytest.mark.slow
@pytest.mark.parametrize("porb", [3000.0, 10_000.0])
def test_the_joint_limit_is_right_within_a_factor_of_two(joint_single, porb):
    assert _joint_injections(joint_single, porb, 2.0)[0] >= 0.6
    assert _joint_injections(joint_single, porb, 0.5)[0] <= 0.25


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 17 (c): the joint detection's peak for a 3000-d orbit at twice the joint "
                                       "limit is at ~2,810 d or ~1,750 d (0/16 within 5 per cent): the search's spectrum "
                                       "subtracts the line before the sinusoid (phasemod.detection.search; docs/tess.md)")
def test_the_joint_detection_finds_the_period_of_a_3000_day_orbit(joint_single):
    assert _joint_injections(joint_single, 3000.0, 2.0)[1] >= 0.5
