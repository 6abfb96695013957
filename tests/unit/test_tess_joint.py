"""Kepler + TESS joint time delays (phasemod.timedelays.joint, issue 17 item 4), against injected orbits."""

import numpy as np
import pytest

from phasemod import fitting
from phasemod.constants import DAY
from phasemod.simulate.tess import simulate_tess_star
from phasemod.timedelays.joint import cycle_shifts, joint_time_delays

ORBIT = dict(porb=3000.0, asini=300.0, e=0.2, varpi=1.0, phi_p=0.3)
#: sectors in which TESS observed the Kepler field (its FFIs: 30 min in 14-26, 10 min in 40-55)
KEPLER_FIELD_SECTORS = "14;15;26;40;41;53;54;55"


def test_cycle_shifts_recover_a_common_delay_from_wrapped_ones():
    freqs = np.array([15.3, 21.7, 27.1, 18.2])
    common = 7321.0  # s: more than a period of every mode (86400 / nu = 3190-5650 s)
    period = DAY / freqs
    wrapped = (common + 0.5 * period) % period - 0.5 * period + np.array([1.0, -2.0, 0.5, 1.5])
    shifts, mean, chi2, margin = cycle_shifts(wrapped, np.full(4, 2.0), freqs)
    assert mean == pytest.approx(common, abs=3.0)
    np.testing.assert_allclose(wrapped + shifts * period, common, atol=3.0)
    assert margin > 100
    # one mode alone fits any cycle count: never unambiguous
    assert cycle_shifts(wrapped[:1], [2.0], freqs[:1])[3] == 1.0


@pytest.fixture(scope="module")
def joint():
    spec = {**ORBIT, "n_modes": 8, "noise_mmag": 0.3}
    lc, truth = simulate_tess_star(spec, KEPLER_FIELD_SECTORS, "ffi", with_kepler=True, seed=1, target="joint")
    delays, modes, info = joint_time_delays(lc["time"], lc["flux"], lc["sector"])
    return lc, truth, delays, modes, info


def test_joint_delays_follow_the_orbit_across_the_gap(joint):
    lc, truth, delays, modes, info = joint
    assert info["cycle_count_unambiguous"] and info["n_modes_tess"] >= 4
    used = modes[modes["tess_kept"].eq(True)]
    assert (used["cycle_error"] < 0.01).all()  # frequency_err x gap << 1 cycle
    mean = delays[delays["mode"] == "mean"]
    tess = (mean["instrument"] == "tess").to_numpy()
    assert tess.sum() >= 10 and (~tess).sum() >= 100
    # injected delay per segment, against the measured: one zero point per instrument and a common gradient
    t, tau = lc["time"].to_numpy(), truth["tau1"]
    want = np.array([tau[(t >= a) & (t < b)].mean() for a, b in zip(mean["segment_start"], mean["segment_end"])])
    design = np.column_stack([~tess, tess, mean["time"] - mean["time"].mean()]).astype(float)
    coef, *_ = np.linalg.lstsq(design, mean["tau"].to_numpy() - want, rcond=None)
    resid = (mean["tau"].to_numpy() - want - design @ coef) / mean["tau_err"].to_numpy()
    assert np.sqrt(np.mean(resid[~tess] ** 2)) < 2.0 and np.sqrt(np.mean(resid[tess] ** 2)) < 3.0
    assert coef[0] == pytest.approx(coef[1], abs=5.0)  # same passband in the simulation: one zero point


def test_the_joint_orbit_beats_kepler_alone(joint):
    _, _, delays, _, _ = joint
    mean = delays[delays["mode"] == "mean"]
    fits = {name: fitting.fit_orbit(rows, m1=1.8, seed=1, target=name, n_steps=400, n_burn=400, max_steps=800).summary
            for name, rows in (("kepler", mean[mean["instrument"] == "kepler"]), ("joint", mean))}
    joint_fit, kepler_fit = fits["joint"], fits["kepler"]
    assert joint_fit["porb"] == pytest.approx(ORBIT["porb"], rel=0.01)
    assert joint_fit["asini"] == pytest.approx(ORBIT["asini"], rel=0.02)
    assert joint_fit["e"] == pytest.approx(ORBIT["e"], abs=0.02)
    width = {k: v["porb_err_minus"] + v["porb_err_plus"] for k, v in fits.items()}
    assert width["joint"] < 0.1 * width["kepler"]  # the 10-yr baseline pins the period down


def test_a_short_kepler_baseline_cannot_count_cycles_across_the_gap():
    spec = {**ORBIT, "n_modes": 6, "noise_mmag": 0.3, "quarters": [1]}
    lc, _ = simulate_tess_star(spec, "40;41", 600.0, with_kepler=True, seed=4, target="short")
    with pytest.raises(ValueError, match="precise enough to count cycles"):
        joint_time_delays(lc["time"], lc["flux"], lc["sector"])


def test_the_survey_stages_use_kepler_modes_and_joint_delays():
    """A kepler+tess simulate row through the survey's ingest, filter, frequencies and timedelays stages."""
    import pandas as pd

    from phasemod.survey import stages

    row = {"target": "jointhare", "source": "simulate", **{k: str(v) for k, v in ORBIT.items()}, "n_modes": "8",
           "noise_mmag": "0.3", "sectors": KEPLER_FIELD_SECTORS, "tess_cadence": "ffi", "mission": "kepler+tess",
           "quarters": "0-17"}
    config = {}
    lcs, _, _, status = stages.ingest_batch(pd.DataFrame([row]), config)
    assert set(lcs["sector"]) >= {-1, 14, 55}
    lcs, status = stages.filter_batch(lcs, status, config)
    modes, status = stages.frequencies_batch(lcs, status, config)
    delays, infos, status = stages.timedelays_batch(lcs, modes, status, config)
    assert (status["status"] != "failed").all(), status.to_dict("records")
    assert set(delays["instrument"]) == {"kepler", "tess"}
    assert "Kepler + TESS" in infos["segment_reason"].iloc[0] and "unambiguous" in infos["segment_reason"].iloc[0]
    # the frequencies are Kepler's: as precise as four years allow, not one fringe of a 10-yr window
    assert (modes.loc[modes["use"], "frequency_err"] < 1e-5).all()


def test_analyse_uses_the_joint_delays(joint):
    import phasemod

    lc = joint[0]
    star = phasemod.analyse(lc, target="joint", fit=False)
    assert set(star.delays["instrument"]) == {"kepler", "tess"}
    assert star.detection["status"] == "binary"
    kepler_only = phasemod.analyse(lc[lc["sector"] < 0].reset_index(drop=True), target="joint", fit=False)
    assert kepler_only.detection["status"] == "long_period_candidate"
