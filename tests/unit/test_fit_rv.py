"""Joint time-delay + RV fits (paper Sect 4) against injected truths and KIC 6780873 (paper Table 3).

Also: the RV model and its gamma-marginal likelihood (against c dtau/dt and a
numerical integral), predicted RV curves and the orbit figure, the fit stage
reading RV files named in the targets table (the Snakemake workflow with RV
files: tests/e2e/test_workflow_rv.py).

Simulated delays are eq 12 (phasemod.simulate.delays, the Bessel series) with
seeded noise; simulated RVs are phasemod.orbit.radial_velocity at random
epochs with seeded noise (phasemod.simulate.lightcurve.rv_epochs).
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import integrate

from phasemod import fitting, orbit
from phasemod.config import defaults
from phasemod.fitting.likelihood import (
    DelayData,
    RVData,
    joint_log_likelihood,
    log_likelihood_marginal,
    rv_log_likelihood_marginal,
    rv_model,
)
from phasemod.io import read_lightcurve
from phasemod.io.rv import read_rv
from phasemod.seeding import target_rng
from phasemod.simulate.delays import delay_curve
from phasemod.simulate.lightcurve import draw_rv_times, rv_epochs, simulate_star
from phasemod.survey.plots import plot_orbit_rv
from phasemod.survey.stages import fit_batch, ingest_batch
from phasemod.timedelays.hound import star_time_delays

#: the survey's primary mass [Msun] (config schema default)
M1 = defaults()["m1"]

DATA = Path(__file__).resolve().parents[2] / "data" / "examples"
FAST = dict(n_chains=4, n_steps=1000, n_burn=1000, max_steps=4000, ess_target=200)

#: the short binary of the tests: KIC 6780873-like (P = 9.15 d, a1 sin i / c = 16.3 s)
TRUTH = dict(porb=9.1547, asini=16.3, e=0.1, varpi=2.0, phi_p=0.3)


def within(summary, name, truth, n_sigma):
    err = summary[name + "_err_minus"] if summary[name] > truth else summary[name + "_err_plus"]
    return abs(summary[name] - truth) <= n_sigma * err


def simulated(n_rv=9, rv_err=0.2, gamma=-12.0, sigma=30.0):
    table, _ = delay_curve(**TRUTH, dt=2.3, sigma=sigma, seed=3, name="sb1")
    tp = orbit.periastron_time(TRUTH["phi_p"], TRUTH["porb"], table.attrs["t_ref"])
    rng = target_rng(3, "sb1", "rv")
    times = draw_rv_times(rng, n_rv, 56500.0, 57000.0)  # after the delays, as for KIC 6780873
    rv = rv_epochs(times, TRUTH["porb"], TRUTH["asini"], TRUTH["e"], TRUTH["varpi"], tp, rv_err, gamma, rng)
    return table, rv, tp


# --------------------------------------------------------------------------
# The RV model and its likelihood
# --------------------------------------------------------------------------
@pytest.mark.parametrize("e", [0.0, 0.3, 0.9])
def test_rv_model_is_c_dtau_dt(e):
    t = np.linspace(55000.0, 55030.0, 301)
    args = (9.15, 16.3, e, 1.2, 55003.0)
    v = rv_model(t, *args, gamma=3.0)
    np.testing.assert_allclose(v, orbit.radial_velocity(t, *args, gamma=3.0), atol=1e-10)
    h = 1e-4  # numerical derivative of the exact delay, c dtau/dt in km/s
    dtau = (orbit.time_delay(t + h, *args) - orbit.time_delay(t - h, *args)) / (2 * h * 86400.0)
    np.testing.assert_allclose(v - 3.0, 299792.458 * dtau, atol=2e-4 * (1 + 10 * e))
    # star 2: a2 sin i and varpi + pi, i.e. the opposite direction scaled by a2 / a1
    v2 = rv_model(t, *args, gamma=3.0, component=2, asini2=20.0)
    np.testing.assert_allclose(v2 - 3.0, -(v - 3.0) * 20.0 / 16.3, atol=1e-9)


def test_rv_likelihood_is_integrated_over_gamma():
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(55000, 55100, 12))
    rv = RVData(t, orbit.radial_velocity(t, 9.15, 16.3, 0.2, 1.0, 55003.0, 5.0) + rng.normal(0, 0.5, 12),
                np.full(12, 0.5), 1)
    ll, g_mean, g_sd = rv_log_likelihood_marginal(rv, 9.15, 16.3, 0.2, 1.0, 55003.0, jitter=0.3)
    s2 = 0.5**2 + 0.3**2
    model = orbit.radial_velocity(t, 9.15, 16.3, 0.2, 1.0, 55003.0)

    def like(g):
        r = rv.rv - model - g
        return np.exp(-0.5 * np.sum(r * r / s2 + np.log(2 * np.pi * s2)))

    num, _ = integrate.quad(like, -20, 30, points=[g_mean], epsabs=0, epsrel=1e-10)
    assert ll == pytest.approx(np.log(num), abs=1e-7)
    assert g_mean == pytest.approx(np.mean(rv.rv - model), abs=1e-10)
    assert g_sd == pytest.approx(np.sqrt(s2 / 12), rel=1e-10)


def test_joint_likelihood_adds_delays_and_rvs():
    table, rv, tp = simulated()
    d = DelayData.from_table(table)
    r = RVData.from_tables(rv)
    args = (TRUTH["porb"], TRUTH["asini"], TRUTH["e"], TRUTH["varpi"], tp)
    total = joint_log_likelihood(*args, delays=d, rv=r)
    assert total == pytest.approx(log_likelihood_marginal(d, *args) + rv_log_likelihood_marginal(r, *args)[0])


# --------------------------------------------------------------------------
# Fits of simulated data
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sb1_fits():
    table, rv, tp = simulated()
    pm = fitting.fit_joint(table, target="sb1", **FAST, m1=M1)
    joint = fitting.fit_joint(table, rv1=rv, target="sb1", **FAST, m1=M1)
    return table, rv, tp, pm, joint


def test_joint_fit_recovers_the_injected_orbit(sb1_fits):
    table, rv, tp, pm, joint = sb1_fits
    s = joint.summary
    assert joint.rhat_max < 1.05, joint.message  # short chains (FAST): near, not always at, R-hat < 1.01
    for name in ("porb", "asini", "e", "varpi"):
        assert within(s, name, TRUTH[name], 3.0), (name, s[name], s[name + "_err_minus"])
    assert within(s, "gamma", -12.0, 3.0)
    assert within(s, "k1", float(orbit.semi_amplitude(TRUTH["porb"], TRUTH["asini"], TRUTH["e"])), 3.0)
    assert joint.row()["used_rv"] and joint.row()["n_rv"] == 9


def test_rvs_refine_the_pm_orbit_by_large_factors(sb1_fits):
    # paper Sect 4.2: a few RVs of a short binary shrink the errors of the PM solution a lot
    _, _, _, pm, joint = sb1_fits
    for name in ("asini", "porb"):
        w_pm = pm.summary[name + "_err_minus"] + pm.summary[name + "_err_plus"]
        w_joint = joint.summary[name + "_err_minus"] + joint.summary[name + "_err_plus"]
        assert w_joint < w_pm / 3.0, (name, w_pm, w_joint)


def test_rv_only_fit_recovers_the_orbit():
    rng = target_rng(5, "rvonly", "rv")
    truth = dict(porb=15.3, asini=45.0, e=0.45, varpi=6.0)
    tp = 55782.2
    rv = rv_epochs(draw_rv_times(rng, 24, 55700.0, 56500.0), truth["porb"], truth["asini"], truth["e"],
                   truth["varpi"], tp, 0.3, -23.0, rng)
    res = fitting.fit_joint(rv1=rv, porb_range=(10.0, 20.0), target="rvonly", **FAST, m1=M1)
    assert res.rhat_max < 1.05, res.message
    for name, value in truth.items():
        assert within(res.summary, name, value, 3.0), (name, res.summary[name])
    phase = (res.summary["t_p"] - tp) / truth["porb"]
    assert abs(phase - np.round(phase)) < 3 * res.summary["t_p_err_plus"] / truth["porb"]
    assert res.row()["n_segments"] == 0 and res.data is None


def test_predicted_rv_band_covers_the_true_curve(sb1_fits):
    table, rv, tp, pm, joint = sb1_fits
    t = np.linspace(56500.0, 56520.0, 200)
    true = orbit.radial_velocity(t, TRUTH["porb"], TRUTH["asini"], TRUTH["e"], TRUTH["varpi"], tp)
    med, lo, hi = fitting.predicted_rv(pm, t)  # PM only: gamma unknown, = 0
    inside = np.mean((true >= lo - 1e-9) & (true <= hi + 1e-9))
    assert 0.4 < inside <= 1.0
    half_range = 0.5 * (med.max() - med.min())
    assert half_range == pytest.approx(pm.summary["k1"], rel=0.25)  # K1 of the summary is the curve's
    med_j, lo_j, hi_j = fitting.predicted_rv(joint, t)
    assert np.median(hi_j - lo_j) < np.median(hi - lo) / 3.0  # RVs narrow the band
    np.testing.assert_allclose(med_j, true - 12.0, atol=5 * np.max(hi_j - lo_j) + 0.5)


def test_save_chains_of_an_rv_only_fit(tmp_path):
    rng = target_rng(5, "rvonly2", "rv")
    rv = rv_epochs(draw_rv_times(rng, 15, 55700.0, 55800.0), 10.0, 30.0, 0.1, 1.0, 55705.0, 0.3, 0.0, rng)
    res = fitting.fit_joint(rv1=rv, porb_range=(5.0, 20.0), target="rvonly2", n_steps=500, n_burn=500,
                        max_steps=500, m1=M1)
    out = fitting.load_chains(fitting.save_chains(res, tmp_path / "c.npz"))
    assert out["chains"].shape[-1] == len(fitting.JOINT_PHYSICAL) and out["time"].size == 0


# --------------------------------------------------------------------------
# KIC 6780873 (paper Table 3)
# --------------------------------------------------------------------------
#: paper Table 3, PM + RV column: value, err_minus, err_plus
TABLE3_PMRV = {"porb": (9.1547, 0.0003, 0.0003), "asini": (16.278, 0.045, 0.042),
               "mass_function": (0.0553, 0.0004, 0.0004), "k1": (38.77, 0.06, 0.06)}


@pytest.fixture(scope="module")
def kic6780873():
    lc_path, rv_path = DATA / "kic6780873_lc.txt.xz", DATA / "kic6780873_JDrv.txt"
    lc = read_lightcurve(lc_path)
    _, delays, _ = star_time_delays(lc["time"], lc["flux"], {"frequencies": {"max_modes": 2}})
    return delays, read_rv(rv_path)


def test_published_kic6780873_orbit_does_not_fit_these_rvs(kic6780873):
    """Data check behind the Table 3 discrepancy: the published PM+RV orbit (kic6780873_orbit.csv)
    misses these 9 RVs by ~20 km/s (chi^2 ~ 5e4 with gamma free), and no time shift of the RVs
    brings chi^2 below 200 with its K1 = 38.77 km/s and e = 0.0004."""
    _, rv = kic6780873
    pub = pd.read_csv(DATA / "kic6780873_orbit.csv", skipinitialspace=True).iloc[0]
    w = 1 / rv["rv_err"].to_numpy() ** 2

    def chi2(shift):
        m = orbit.radial_velocity(rv["time"].to_numpy() + shift, pub["Porb"], pub["a1sini/c"], pub["e"],
                                  pub["varpi"], pub["t_p"])
        r = rv["rv"].to_numpy() - m
        return float(np.sum(w * (r - np.sum(w * r) / np.sum(w)) ** 2))

    assert chi2(0.0) > 1e4
    assert min(chi2(s) for s in np.arange(-4.6, 4.6, 0.002)) > 200


def test_kic6780873_pm_rv(kic6780873):
    """PM + RV of KIC 6780873 with an RV jitter term (the RVs scatter by ~1.3 km/s about any orbit)."""
    delays, rv = kic6780873
    res = fitting.fit_joint(delays, rv1=rv, rv_jitter=True, target="KIC 6780873", **FAST, m1=M1)
    s = res.summary
    # the published values within 2 sigma (ours and theirs in quadrature)
    for name in ("asini", "mass_function", "k1"):
        v, lo, hi = TABLE3_PMRV[name]
        sig = np.hypot(s[name + "_err_minus"] if s[name] > v else s[name + "_err_plus"], max(lo, hi))
        assert abs(s[name] - v) < 2 * sig, (name, s[name], sig)
    assert abs(s["porb"] - 9.1547) < 3 * np.hypot(s["porb_err_minus"], 0.0003), s["porb"]
    assert s["e"] < 0.2
    # the joint period is far better than the PM-only one of Table 3 (+0.025 / -0.013 d)
    assert s["porb_err_minus"] + s["porb_err_plus"] < 0.038 / 5


@pytest.mark.xfail(strict=True, reason="the RVs in data/examples do not support the paper's PM+RV precision: "
                   "see test_published_kic6780873_orbit_does_not_fit_these_rvs and docs/rv_pb2.md")
def test_kic6780873_table3_to_the_letter(kic6780873):
    delays, rv = kic6780873
    res = fitting.fit_joint(delays, rv1=rv, target="KIC 6780873", **FAST, m1=M1)
    s = res.summary
    for name, (v, lo, hi) in TABLE3_PMRV.items():
        err = 0.5 * (s[name + "_err_minus"] + s[name + "_err_plus"])
        assert abs(s[name] - v) < 2 * np.hypot(err, max(lo, hi)), name
        assert 0.5 < err / (0.5 * (lo + hi)) < 2.0, name


# --------------------------------------------------------------------------
# The fit stage: RV files in the targets table switch the joint fit on
# --------------------------------------------------------------------------
def test_fit_batch_reads_rv_files_and_fits_jointly(tmp_path):
    spec = dict(porb=30.0, asini=60.0, e=0.2, varpi=2.0, phi_p=0.3, n_modes=3, spectrum="radial3",
                noise_mmag=0.5, n_rv=12, rv_err=0.5, gamma=7.0, quarters=tuple(range(1, 9)))
    lc, truth = simulate_star(spec, seed=2, target="sb1")
    _, delays, _ = star_time_delays(lc["time"], lc["flux"], {"frequencies": {"max_modes": 3}})
    rv_file = tmp_path / "sb1_rv.csv"
    truth["rv1"].to_csv(rv_file, index=False, header=False)  # time, rv, rv_err, as users provide them
    status = pd.DataFrame({"target": ["sb1", "sb1b"], "status": "binary", "stage": "detect", "reason": "",
                           "seconds": 0.0})
    detections = pd.DataFrame({"target": ["sb1", "sb1b"], "snr": [20.0, 20.0]})
    both = pd.concat([delays.assign(target="sb1"), delays.assign(target="sb1b")], ignore_index=True)
    config = {"seed": 2, "m1": 1.8, "fit": dict(FAST, jitter=True, rv_jitter=False, pb2="auto")}
    cands, st = fit_batch(both, detections, status, config, rv_paths={"sb1": {"rv_path": str(rv_file)}},
                          chains_dir=tmp_path / "chains")
    assert (st["status"] == "binary").all(), st
    rows = cands.set_index("target")
    joint, pm = rows.loc["sb1"], rows.loc["sb1b"]
    assert bool(joint["used_rv"]) and joint["n_rv"] == 12 and not bool(pm["used_rv"])
    assert joint["pulsators"] == 1 and pm["pulsators"] == 1  # one pulsator: auto PB2 stays off
    assert abs(joint["gamma"] - 7.0) < 3 * joint["gamma_err_plus"] + 0.05
    for name in ("porb", "asini", "e"):
        assert abs(joint[name] - spec[name]) < 3 * max(joint[name + "_err_minus"], joint[name + "_err_plus"])
    assert joint["asini_err_plus"] < pm["asini_err_plus"]  # the RVs sharpen the orbit
    assert (tmp_path / "chains" / "sb1.npz").exists()
    # a broken RV file is a clear per-target failure, not a crash of the batch
    bad = tmp_path / "bad_rv.txt"
    bad.write_text("55000 1\n")
    _, st2 = fit_batch(both[both["target"] == "sb1"], detections, status[status["target"] == "sb1"], config,
                       rv_paths={"sb1": {"rv_path": str(bad)}})
    assert st2["status"].iloc[0] == "failed" and "bad_rv.txt" in st2["reason"].iloc[0]


def test_orbit_figure_shows_delays_rvs_and_the_solution(sb1_fits, tmp_path):
    table, rv, tp, pm, joint = sb1_fits
    fig = plot_orbit_rv(joint, tmp_path / "sb1.png")
    assert (tmp_path / "sb1.png").stat().st_size > 10_000
    gids = {a.get_gid() for ax in fig.axes for a in ax.get_children()}
    assert {"delays1", "delay_model1", "rv1", "rv_model1", "rv_band1"} <= gids
    # the folded RV model is the fitted orbit: its extremes are gamma -/+ K1
    ax_p_rv = fig.axes[3]
    line = [l for l in ax_p_rv.get_lines() if l.get_gid() == "rv_model1"][0]
    y = line.get_ydata()
    s = joint.summary
    assert 0.5 * (y.max() - y.min()) == pytest.approx(s["k1"], rel=0.02)
    assert 0.5 * (y.max() + y.min()) == pytest.approx(s["gamma"] - s["k1"] * s["e"] * np.cos(s["varpi"]), abs=0.5)
    # the residual panel: about the fitted orbit the simulated delays scatter as their errors say
    # (without the orbit, or with the fit's offsets left in, chi2 per point would be >> 1)
    res = [c for ax in fig.axes for c in ax.get_children() if c.get_gid() == "residuals1"][0]
    r = np.asarray(res.get_ydata(), float)
    assert 0.5 < np.mean((r / joint.data.tau_err) ** 2) < 2.0
    # and they no longer follow the orbit (if it were not subtracted, the correlation would be ~0.35 here)
    d = joint.data
    model = orbit.time_delay(d.time, s["porb"], s["asini"], s["e"], s["varpi"], s["t_p"])
    assert abs(np.corrcoef(r, model)[0, 1]) < 3 / np.sqrt(r.size)
    fig_pm = plot_orbit_rv(pm, tmp_path / "sb1_pm.png")  # PM only: the predicted RV curve, no RV points
    gids = {a.get_gid() for ax in fig_pm.axes for a in ax.get_children()}
    assert "rv_band1" in gids and "rv1" not in gids


def test_simulated_targets_observe_their_rvs_and_the_fit_uses_them():
    """Hare and hounds with RVs: ingest hands the simulator's RVs (never its orbit) to the fit stage."""
    targets = pd.DataFrame([
        dict(target="rv_hare", source="simulate", porb=30.0, asini=60.0, e=0.2, varpi=2.0, phi_p=0.3, n_modes=3,
             spectrum="radial3", noise_mmag=0.5, n_rv=12, rv_err=0.5, gamma=7.0, quarters="1-8"),
        dict(target="no_rv_hare", source="simulate", porb=30.0, asini=60.0, e=0.2, varpi=2.0, phi_p=0.3, n_modes=3,
             spectrum="radial3", noise_mmag=0.5, n_rv=0, rv_err=0.5, gamma=7.0, quarters="1-8"),
    ])
    lcs, rvs, _, status = ingest_batch(targets, {"seed": 2})
    assert (status["status"] == "ok").all(), status
    assert set(rvs["target"]) == {"rv_hare"} and len(rvs) == 12 and (rvs["component"] == 1).all()
    lc = lcs[lcs["target"] == "rv_hare"]
    assert rvs["time"].between(lc["time"].min(), lc["time"].max()).all()
    _, delays, _ = star_time_delays(lc["time"].to_numpy(), lc["flux"].to_numpy(), {"frequencies": {"max_modes": 3}})
    both = pd.concat([delays.assign(target=t) for t in ("rv_hare", "no_rv_hare")], ignore_index=True)
    st = pd.DataFrame({"target": ["rv_hare", "no_rv_hare"], "status": "binary", "stage": "detect", "reason": "",
                       "seconds": 0.0})
    config = {"seed": 2, "m1": 1.8, "fit": dict(FAST, jitter=True, rv_jitter=False, pb2="auto")}
    cands, _ = fit_batch(both, pd.DataFrame({"target": ["rv_hare", "no_rv_hare"], "snr": 20.0}), st, config,
                         simulated_rvs=rvs)
    rows = cands.set_index("target")
    assert bool(rows.loc["rv_hare", "used_rv"]) and rows.loc["rv_hare", "n_rv"] == 12
    assert not bool(rows.loc["no_rv_hare", "used_rv"])
    assert abs(rows.loc["rv_hare", "gamma"] - 7.0) < 3 * rows.loc["rv_hare", "gamma_err_plus"] + 0.05
