"""One zero point per instrument in the orbit fit (phasemod.fitting.instruments) and the gain from TESS as
detection limits (tess_gain, phasemod.analyse, phasemod.survey.tess_gain), issue 17 items 4 and the acceptance."""

import numpy as np
import pandas as pd
import pytest

from phasemod import analyse, fitting
from phasemod.fitting.instruments import (
    InstrumentProblem,
    instrument_offsets,
    offset_factor,
    tess_gain,
    with_instrument_zero_points,
)
from phasemod.fitting.likelihood import DelayData, log_likelihood_marginal, time_delay_model
from phasemod.fitting.problem import OrbitProblem, sampled_from_orbit
from phasemod.simulate.tess import simulate_tess_star
from phasemod.survey import tess_gain as gain_command
from phasemod.timedelays.joint import joint_time_delays

ORBIT = dict(porb=3000.0, asini=300.0, e=0.2, varpi=1.0, phi_p=0.3)
KEPLER_FIELD_SECTORS = "14;15;26;40;41;53;54;55"
#: a passband phase offset of the TESS delays against Kepler's [s] (1.7 degrees at 20 c/d)
OFFSET = 20.0


def _toy(shift=0.0, seed=1):
    """Delays of a 3000-d orbit: 60 Kepler segments, 20 TESS segments 6-10 yr later, TESS shifted by ``shift``."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([np.linspace(55000, 56400, 60), np.linspace(58700, 60400, 20)])
    inst = np.array(["kepler"] * 60 + ["tess"] * 20)
    tau = time_delay_model(t, 3000.0, 300.0, 0.2, 1.0, 55500.0, segment_length=10.0) + rng.normal(0, 2, t.size)
    tau = tau + shift * (inst == "tess")
    table = pd.DataFrame({"mode": "mean", "time": t, "tau": tau, "tau_err": 2.0, "segment_start": t - 5,
                          "segment_end": t + 5, "instrument": inst})
    data = DelayData.from_table(table)
    data = DelayData(data.time, data.tau, data.tau_err, data.segment_length, float(t.mean()))
    base = OrbitProblem(data, 100, 20000, 5000, 0.99, 100, False, True, True, None)
    return table, data, base, with_instrument_zero_points(base, table)


def _theta(data, porb=3000.0, asini=300.0, e=0.2, varpi=1.0, tp=55500.0):
    psi = varpi - 2 * np.pi * (tp - data.t_ref) / porb
    return np.atleast_2d(sampled_from_orbit(porb, asini, np.sqrt(e) * np.cos(varpi), np.sqrt(e) * np.sin(varpi), psi))


def test_the_offset_is_integrated_out_exactly():
    table, data, base, prob = _toy()
    assert isinstance(prob, InstrumentProblem) and prob.instruments == ("kepler", "tess")
    theta = _theta(data)
    lp_base, _ = base.log_prob(theta)
    lp, _ = prob.log_prob(theta)
    # brute force: the one-zero-point marginal likelihood of the delays with the TESS ones shifted by d,
    # integrated over d (flat prior)
    grid = np.linspace(-40, 40, 2001)
    tp = 55500.0
    ll = np.array([log_likelihood_marginal(DelayData(data.time, data.tau - d * (table["instrument"] == "tess"),
                                                     data.tau_err, data.segment_length, data.t_ref),
                                           3000.0, 300.0, 0.2, 1.0, tp) for d in grid])
    brute = ll.max() + np.log(np.trapezoid(np.exp(ll - ll.max()), grid))
    assert lp[0] - lp_base[0] == pytest.approx(brute - log_likelihood_marginal(data, 3000.0, 300.0, 0.2, 1.0, tp),
                                               abs=1e-6)
    # any offset of the TESS delays: the same posterior, the offset moves into the instrument zero point
    _, _, _, shifted = _toy(shift=37.0)
    lp2, blobs2 = shifted.log_prob(theta)
    assert lp2[0] == pytest.approx(lp[0], abs=1e-8)
    (off,), (off_err,) = shifted.offsets_at(shifted.full(theta))
    (off0,), _ = prob.offsets_at(prob.full(theta))
    assert off[0] - off0[0] == pytest.approx(37.0, abs=1e-8) and abs(off0[0]) < 3 * off_err[0]
    # one instrument, or no instrument column: the one-zero-point problem unchanged
    assert with_instrument_zero_points(base, table.assign(instrument="kepler")) is base
    assert with_instrument_zero_points(base, table.drop(columns="instrument")) is base


def test_offset_factor_is_one_where_the_shape_fixes_the_orbit_and_large_at_long_periods():
    table, *_ = _toy()
    f = offset_factor(table, [20.0, 200.0, 20000.0])
    assert f[0] == pytest.approx(1.0, abs=0.05) and f[2] > 2.0
    assert np.all(offset_factor(table.assign(instrument="kepler"), [20.0, 20000.0]) == 1.0)


@pytest.fixture(scope="module")
def joint():
    spec = {**ORBIT, "n_modes": 8, "noise_mmag": 0.3}
    lc, _ = simulate_tess_star(spec, KEPLER_FIELD_SECTORS, "ffi", with_kepler=True, seed=1, target="joint")
    delays, _, info = joint_time_delays(lc["time"], lc["flux"], lc["sector"])
    assert info["cycle_count_unambiguous"]
    mean = delays[delays["mode"] == "mean"]
    return mean.assign(tau=mean["tau"] + OFFSET * (mean["instrument"] == "tess"))


def _pull(summary, name, truth):
    s = summary
    return (s[name] - truth) / (s[name + "_err_plus"] if s[name] < truth else s[name + "_err_minus"])


def test_a_passband_offset_is_absorbed_by_the_tess_zero_point(joint):
    kw = dict(m1=1.8, seed=1, target="joint", n_steps=600, n_burn=600, max_steps=1200)
    per = fitting.fit_orbit(joint, **kw)
    one = fitting.fit_orbit(joint, instrument_zero_points=False, **kw)
    for name in ("porb", "asini", "e"):
        assert abs(_pull(per.summary, name, ORBIT[name])) < 2.0, (name, per.summary[name])
    # one zero point for both missions takes the offset for orbit: a1 sin i / c pulled away from the truth
    assert abs(_pull(one.summary, "asini", ORBIT["asini"])) > abs(_pull(per.summary, "asini", ORBIT["asini"])) + 1
    offsets = instrument_offsets(per, joint)
    assert list(offsets["instrument"]) == ["tess"]
    assert abs(offsets["offset"].iloc[0] - OFFSET) < 3 * offsets["offset_err"].iloc[0]
    assert per.fit_stats["chi2_red"] < 2.0


@pytest.fixture(scope="module")
def single():
    """A single star (no orbit): Kepler Q0-17 and 13 Kepler-field FFI sectors up to sector 82."""
    lc, _ = simulate_tess_star({"asini": 0.0, "porb": 1000.0, "n_modes": 8, "noise_mmag": 0.3},
                               "14;15;26;40;41;53;54;55;74;75;80;81;82", "ffi", with_kepler=True, seed=2,
                               target="single")
    return lc


def test_the_gain_from_tess_as_detection_limits(single, tmp_path):
    result = analyse(single, target="single", fit=False)
    gain = result.tess_gain
    assert gain is not None and result.delays["instrument"].eq("tess").any()
    by_p = gain.set_index("porb")
    long = by_p.index.max()
    assert long == pytest.approx(10_000.0)
    # beyond Kepler's 4 yr the TESS years lower the limit, even with the TESS zero point free
    assert by_p.loc[long, "asini_limit_kepler"] > 3.0 * by_p.loc[long, "asini_limit_joint_offset"]
    assert by_p.loc[long, "offset_factor"] > 1.5
    # well inside Kepler's span the limit is Kepler's sampling and noise: TESS changes it little
    mid = by_p.index[np.argmin(np.abs(np.log(by_p.index / 100.0)))]
    assert 0.5 < by_p.loc[mid, "gain"] < 2.0 and by_p.loc[mid, "offset_factor"] < 1.1
    assert np.all(by_p["best"] <= by_p["asini_limit_kepler"])
    # the command on a survey's delay catalogue: only the Kepler + TESS target gets rows
    folder = tmp_path / "results" / "catalogue"
    folder.mkdir(parents=True)
    kepler_only = result.delays[result.delays["instrument"] == "kepler"].assign(instrument=None, target="kepler_only")
    pd.concat([result.delays.assign(target="single"), kepler_only]).to_parquet(folder / "timedelays.parquet")
    assert gain_command.main([str(tmp_path / "results"), "--figure", str(tmp_path / "gain.png")]) == 0
    table = pd.read_csv(folder / "tess_gain.csv")
    assert set(table["target"]) == {"single"}
    np.testing.assert_allclose(table["asini_limit_joint"], gain["asini_limit_joint"], rtol=1e-9)
    assert (tmp_path / "gain.png").stat().st_size > 1000
    with pytest.raises(ValueError, match="Kepler and TESS"):
        tess_gain(result.delays[result.delays["instrument"] == "kepler"])
