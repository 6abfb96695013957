"""Issue 17 acceptance: TESS-only binaries in the continuous viewing zone (P 10-300 d) recovered by the hound,
and a Kepler + TESS hare with P = 10,000 d recovered with P and a1 sin i / c within their errors where Kepler
alone gives only a long-period candidate."""

import numpy as np
import pytest

from phasemod import analyse, fitting
from phasemod.detection import DetectConfig, classify
from phasemod.simulate.tess import simulate_tess_star
from phasemod.timedelays.adaptive import SHORT_DATA_POINTS_PER_PARAMETER, short_data_floor
from phasemod.timedelays.joint import joint_time_delays


def _pull(summary, name, truth):
    s = summary
    return (s[name] - truth) / (s[name + "_err_plus"] if s[name] < truth else s[name + "_err_minus"])


def _hare(porb, asini, sectors, cadence=600.0, target="cvz"):
    spec = {"porb": porb, "asini": asini, "e": 0.1, "varpi": 1.0, "phi_p": 0.3, "n_modes": 8, "noise_mmag": 1.0}
    return simulate_tess_star(spec, sectors, cadence, seed=3, target=target)


@pytest.mark.parametrize("porb, asini, sectors", [
    # P = 10 d: found with 2.5-d segments; its sidelobes (nu +- 0.1 c/d) are not used as modes
    # (tests/unit/test_tess_sidelobes.py: they had been, and a1 sin i / c came out 17 per cent low)
    (10.0, 60.0, "1-13"),
    (20.0, 60.0, "1-13"),         # one year in the southern CVZ (sectors 1-13), 10-min FFIs
    (100.0, 100.0, "1-13"),
    (300.0, 150.0, "1-13;27-39"),  # two yearly visits, two years apart
])
def test_tess_only_cvz_binaries_are_recovered(porb, asini, sectors):
    lc, truth = _hare(porb, asini, sectors, target=f"cvz{porb:g}")
    result = analyse(lc, target=f"cvz{porb:g}")
    assert result.status == "binary", result.detection["reason"]
    s = result.fit.summary
    assert abs(_pull(s, "porb", porb)) < 3.0, (s["porb"], s["porb_err_minus"], s["porb_err_plus"])
    assert abs(_pull(s, "asini", asini)) < 3.0, (s["asini"], s["asini_err_minus"], s["asini_err_plus"])


def test_a_kepler_plus_tess_hare_of_ten_thousand_days():
    orbit = dict(porb=10_000.0, asini=600.0, e=0.2, varpi=1.0, phi_p=0.3)
    lc, _ = simulate_tess_star({**orbit, "n_modes": 8, "noise_mmag": 0.3},
                               "14;15;26;40;41;53;54;55;74;75;80;81;82", "ffi", with_kepler=True, seed=1,
                               target="joint10k")
    delays, _, info = joint_time_delays(lc["time"], lc["flux"], lc["sector"])
    assert info["cycle_count_unambiguous"]
    mean = delays[delays["mode"] == "mean"]
    kepler = mean[mean["instrument"] == "kepler"]
    # Kepler alone (4 yr, 15 per cent of the orbit): no period, a long-period candidate at best
    row = classify(delays[delays["instrument"] == "kepler"].reset_index(drop=True), DetectConfig(), target="k")
    assert row["status"] == "long_period_candidate", row["reason"]
    kw = dict(m1=1.8, seed=1, n_steps=600, n_burn=600, max_steps=1200)
    alone = fitting.fit_orbit(kepler, target="k", **kw).summary
    joint = fitting.fit_orbit(mean, target="j", **kw).summary  # one zero point per instrument (the default)
    for name in ("porb", "asini"):
        assert abs(_pull(joint, name, orbit[name])) < 2.0, (name, joint[name])
    assert abs(_pull(alone, "porb", orbit["porb"])) > 3.0  # Kepler alone: the period is not there
    width = {k: v["porb_err_minus"] + v["porb_err_plus"] for k, v in (("kepler", alone), ("joint", joint))}
    assert width["joint"] < width["kepler"]
    assert np.isfinite(joint["e"]) and abs(joint["e"] - orbit["e"]) < 0.1


def test_short_data_floor_follows_the_cadence():
    """Short data are cut no finer than 8 points per fitted parameter at their cadence (1 d for 2-min data)."""
    for cadence_s, n_modes in ((120.0, 8), (1800.0, 8), (600.0, 4)):
        t = np.arange(0.0, 27.0, cadence_s / 86400.0)
        want = SHORT_DATA_POINTS_PER_PARAMETER * (2 * n_modes + 1) * cadence_s / 86400.0
        assert short_data_floor(t, n_modes) == pytest.approx(want, rel=1e-6)


@pytest.mark.parametrize("sectors, cadence, porb, asini", [
    ("14", 120.0, 8.0, 60.0),      # one 2-min sector: before, 2.5-d segments (11 delays) and not_detected
    ("14", 120.0, 12.0, 150.0),
    ("14-15", 120.0, 10.0, 100.0),  # two sectors: before, e = 0.38 for a truth of 0.1
])
def test_one_or_two_sectors_find_short_orbits(sectors, cadence, porb, asini):
    lc, _ = _hare(porb, asini, sectors, cadence, target="short")
    result = analyse(lc, target="short")
    assert result.status == "binary", result.detection["reason"]
    assert result.segments["segment_length"] <= 2.5  # from 10 d
    assert (result.delays["mode"] == "mean").sum() >= 20
    s = result.fit.summary
    assert abs(_pull(s, "porb", porb)) < 3.0 and abs(_pull(s, "asini", asini)) < 3.0, (s["porb"], s["asini"])
    assert abs(s["e"] - 0.1) < 0.15
