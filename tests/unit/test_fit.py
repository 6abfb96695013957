"""Orbit fits against injected truths, the paper's experiments and a real star.

* PM2 analytic inversion on exact and noisy harmonics across e;
* the undersampling experiment of paper Fig 7 (P = 200 d, asini = 200 s,
  varpi = 5 rad): recovered with the eq 12 correction, biased without it;
* the long-period binary of paper Sect 3.2 (P = 3017.1 d on 1500 d of data);
* pull statistics over a grid of simulated orbits (slow);
* KIC 9651065 from its real Kepler light curve against Murphy et al. (2018).

Simulated delay curves are eq 12 (phasemod.orbit.time_delay_series, the
scipy-Bessel series, independent of the fit's closed-form model) at segment
mid-times plus seeded Gaussian noise.  "Asimov" curves carry no noise but keep
the error bars: the posterior median of such a curve shows the bias of the
method free of the scatter of one noise draw.
"""

from pathlib import Path

import numpy as np
import pytest

from phasemod import fitting, orbit
from phasemod.config import defaults
from phasemod.fitting import pm2
from phasemod.fitting.likelihood import DelayData
from phasemod.seeding import target_rng
from phasemod.simulate.delays import SPAN, T0, delay_curve
from phasemod.simulate.lightcurve import simulate_star
from phasemod.timedelays.hound import star_time_delays
from phasemod.validation.scoring import pull

#: the survey's primary mass [Msun] (config schema default)
M1 = defaults()["m1"]

DATA = Path(__file__).resolve().parents[2] / "data" / "examples"



# --------------------------------------------------------------------------
# PM2 analytic start
# --------------------------------------------------------------------------
@pytest.mark.parametrize("e", [0.0, 0.02, 0.2, 0.5, 0.7, 0.9])
@pytest.mark.parametrize("varpi", [0.3, 2.5, 5.0])
def test_pm2_inverts_exact_harmonics(e, varpi):
    porb, phi_p, t_ref, dt = 200.0, 0.3, 55700.0, 37.0
    xi, vt = orbit.fourier_coefficients(e, varpi, 2)
    n = np.arange(1, 3)
    amp = 200.0 * xi * np.abs(np.sinc(n * dt / porb))
    phase = vt + np.pi / 2 - 2 * np.pi * n * phi_p
    got = pm2.orbit_from_harmonics(amp[0], phase[0], amp[1], phase[1], porb, t_ref, segment_length=dt)
    assert got["asini"] == pytest.approx(200.0, rel=1e-8)
    assert got["e"] == pytest.approx(e, abs=1e-8)
    if e > 0:  # varpi and phi_p are undefined for a circle; only varpi - 2 pi phi_p is
        assert np.angle(np.exp(1j * (got["varpi"] - varpi))) == pytest.approx(0.0, abs=1e-7)
        assert got["phi_p"] == pytest.approx(phi_p, abs=1e-8)
    assert np.angle(np.exp(1j * (got["varpi"] - 2 * np.pi * got["phi_p"] - varpi + 2 * np.pi * phi_p))) == \
        pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize("e", [0.1, 0.3, 0.5, 0.7])
def test_pm2_on_simulated_delay_curves(e):
    """From a noisy delay curve, PM2 lands near the truth (a start, not a result)."""
    table, _ = delay_curve(100.0, 150.0, e, 4.0, 0.6, sigma=3.0, seed=int(10 * e), name="pm2")
    d = DelayData.from_table(table)
    got = pm2.pm2_orbit(d.time, d.tau, d.tau_err, 100.0, d.t_ref, segment_length=10.0)
    assert got["asini"] == pytest.approx(150.0, rel=0.05)
    assert got["e"] == pytest.approx(e, abs=0.05)
    assert np.angle(np.exp(1j * (got["varpi"] - 4.0))) == pytest.approx(0.0, abs=0.2)
    assert ((got["phi_p"] - 0.6 + 0.5) % 1 - 0.5) == pytest.approx(0.0, abs=0.03)


def test_period_search_finds_the_orbit_and_ignores_a_drift():
    table, _ = delay_curve(83.0, 60.0, 0.2, 1.0, 0.1, sigma=8.0, gradient=0.3, seed=4, name="search")
    d = DelayData.from_table(table)
    peaks = fitting.period_search(d, 20.0, 6000.0)
    assert peaks[0]["porb"] == pytest.approx(83.0, rel=0.01)
    assert peaks[0]["amplitude"] == pytest.approx(60.0, rel=0.15)


# --------------------------------------------------------------------------
# Paper Fig 7: undersampling
# --------------------------------------------------------------------------
FIG7 = dict(porb=200.0, asini=200.0, varpi=5.0, phi_p=0.3)


@pytest.mark.parametrize("e, inv_eta", [(0.05, 2.3), (0.4, 3.3), (0.8, 5.3)])
def test_fig7_undersampling_correction(e, inv_eta):
    """eq 12 recovers asini, e, varpi and f(M) at any 1/eta; the instantaneous model does not."""
    dt = FIG7["porb"] / inv_eta
    sigma = 10.0 * np.sqrt(10.0 / dt)  # longer segments hold more cycles: smaller phase errors
    table, _ = delay_curve(FIG7["porb"], FIG7["asini"], e, FIG7["varpi"], FIG7["phi_p"], dt=dt, sigma=sigma,
                           noise=False)
    truth = {"asini": 200.0, "e": e, "mass_function": float(orbit.mass_function(200.0, 200.0))}
    corrected = fitting.fit_orbit(table, seed=1, target=f"fig7-{e}", m1=M1)
    plain = fitting.fit_orbit(table, seed=1, target=f"fig7-{e}", segment_length=0.0, m1=M1)
    assert corrected.converged, corrected.message
    for name, value in truth.items():
        assert abs(pull(corrected.summary, name, value)) < 1.0, name
    assert abs(pull(corrected.summary, "varpi", 5.0, 2 * np.pi)) < 1.0
    # without the correction the smeared amplitude is taken at face value: many sigma low
    assert pull(plain.summary, "asini", 200.0) < -5
    assert pull(plain.summary, "mass_function", truth["mass_function"]) < -5
    if e >= 0.4:
        assert pull(plain.summary, "e", e) < -3  # smearing rounds off the periastron passage


# --------------------------------------------------------------------------
# Paper Sect 3.2: an orbit twice as long as the data
# --------------------------------------------------------------------------
LONG = dict(porb=3017.1, asini=589.01, e=0.75, varpi=1.6179, phi_p=0.1699)


@pytest.mark.parametrize("noise", [True, False], ids=["noisy", "asimov"])
def test_long_period_orbit_with_gradient(noise):
    """Table 'data_set_length': within 2 sigma; f(M) within 1 sigma (noise-free: all within 1 sigma)."""
    table, line = delay_curve(**LONG, sigma=10.0, t_ref=T0, noise=noise, remove_line=True, seed=0,
                              name="long")
    res = fitting.fit_orbit(table, seed=2, target="long-period", m1=M1)
    s = res.summary
    assert res.converged, res.message
    assert res.flags["p_longer_than_data"]
    limit = 2.0 if noise else 1.0
    for name in ("porb", "asini", "e", "varpi", "phi_p"):
        period = {"varpi": 2 * np.pi, "phi_p": 1.0}.get(name)
        assert abs(pull(s, name, LONG[name], period)) < limit, name
    assert abs(pull(s, "mass_function", float(orbit.mass_function(LONG["porb"], LONG["asini"])))) < 1.0
    # the drift term took up the straight line that the frequency fit removed
    assert abs(pull(s, "gradient", -line[0])) < limit
    # t_p is reported in BJD - 2400000, one orbit after t_ref at most
    assert abs(s["t_p"] - (T0 + s["phi_p"] * s["porb"])) < s["t_p_err_minus"] + s["t_p_err_plus"]


# --------------------------------------------------------------------------
# Sampler variants that must agree
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def moderate():
    table, _ = delay_curve(130.0, 90.0, 0.3, 2.5, 0.45, sigma=6.0, gradient=0.02, seed=11, name="moderate")
    return table, fitting.fit_orbit(table, seed=5, target="moderate", m1=M1)


def test_injected_orbit_and_gradient_recovered(moderate):
    _, res = moderate
    s = res.summary
    for name, value in {"porb": 130.0, "asini": 90.0, "e": 0.3, "gradient": 0.02}.items():
        assert abs(pull(s, name, value)) < 3, name
    assert abs(pull(s, "varpi", 2.5, 2 * np.pi)) < 3
    assert abs(pull(s, "phi_p", 0.45, 1.0)) < 3
    assert res.converged and 0.15 < res.acceptance.mean() < 0.5
    assert not res.flags["p_longer_than_data"] and not res.flags["prior_limited"]
    assert 0.7 < res.fit_stats["chi2_red"] < 1.4
    assert s["k1"] == pytest.approx(float(orbit.semi_amplitude(s["porb"], s["asini"], s["e"])), rel=0.02)
    assert s["m2_min"] == pytest.approx(float(orbit.min_companion_mass(s["mass_function"], 1.8)), rel=0.02)


def test_plain_sampler_agrees_with_marginalised(moderate):
    """tau0 and the gradient sampled explicitly give the same posterior as integrating them out."""
    table, marg = moderate
    plain = fitting.fit_orbit(table, seed=6, target="moderate", marginalise_linear=False, m1=M1)
    assert plain.converged, plain.message
    for name in ("porb", "asini", "e", "varpi", "phi_p", "tau0", "gradient", "mass_function"):
        a, b = marg.summary, plain.summary
        sd = 0.5 * (a[name + "_err_minus"] + a[name + "_err_plus"])
        # MC error of a median with ESS >= 400 is <~ 0.06 sd per run
        assert abs(a[name] - b[name]) < 0.3 * sd, name
        assert b[name + "_err_minus"] == pytest.approx(a[name + "_err_minus"], rel=0.15), name
        assert b[name + "_err_plus"] == pytest.approx(a[name + "_err_plus"], rel=0.15), name


def test_phase_binning_gives_equal_results():
    """Paper Sect 2.3.5: folded and binned delays, same orbit and same error bars (P fixed, no drift)."""
    table, _ = delay_curve(47.3, 80.0, 0.5, 1.0, 0.2, sigma=12.0, seed=3, name="binning")
    full = fitting.fit_orbit(table, seed=1, target="bin", porb_fixed=47.3, gradient=False, m1=M1)
    binned = fitting.fit_orbit(table, seed=1, target="bin", porb_fixed=47.3, n_bins=40, m1=M1)
    assert binned.flags["binned"] and binned.data.n == 40 and full.data.n == 150
    for name in ("asini", "e", "varpi", "phi_p", "mass_function"):
        a, b = full.summary, binned.summary
        sd = 0.5 * (a[name + "_err_minus"] + a[name + "_err_plus"])
        assert abs(a[name] - b[name]) < 0.3 * sd, name
        assert b[name + "_err_minus"] + b[name + "_err_plus"] == pytest.approx(
            a[name + "_err_minus"] + a[name + "_err_plus"], rel=0.15), name


def test_jitter_absorbs_underestimated_errors():
    """Delays scattered 2x more than their error bars: the jitter term restores honest errors."""
    table, _ = delay_curve(70.0, 60.0, 0.3, 3.0, 0.7, sigma=10.0, seed=8, name="jitter")
    table["tau_err"] = 5.0  # quoted errors half the true scatter
    formal = fitting.fit_orbit(table, seed=1, target="jitter", m1=M1)
    jit = fitting.fit_orbit(table, seed=1, target="jitter", jitter=True, m1=M1)
    assert formal.flags["errors_underestimated"] and formal.fit_stats["chi2_red"] > 2
    assert jit.flags["jitter_fitted"] and jit.converged
    assert jit.summary["jitter"] == pytest.approx(np.sqrt(10.0**2 - 5.0**2), rel=0.2)
    for name in ("asini", "e"):
        width = jit.summary[name + "_err_minus"] + jit.summary[name + "_err_plus"]
        formal_width = formal.summary[name + "_err_minus"] + formal.summary[name + "_err_plus"]
        assert width / formal_width == pytest.approx(2.0, rel=0.2), name
        # this noise draw puts e 3.0 sigma high under any correct sampler (random walk before the
        # first-harmonic parametrisation and after it, sampler seeds 1-3: pulls 2.92-3.03), so the bound
        # is 3.5: at 3 it tested the Monte Carlo scatter of the median, not the error bars
        assert abs(pull(jit.summary, name, {"asini": 60.0, "e": 0.3}[name])) < 3.5


# --------------------------------------------------------------------------
# Summaries, results on disk, reproducibility, errors
# --------------------------------------------------------------------------
def test_circular_summary_straddling_zero():
    rng = np.random.default_rng(1)
    varpi = np.mod(rng.normal(0.05, 0.1, 20000), 2 * np.pi)
    value, lo, hi = fitting.summarise("varpi", varpi)
    assert value == pytest.approx(0.05, abs=0.01)
    assert lo == pytest.approx(0.1, rel=0.05) and hi == pytest.approx(0.1, rel=0.05)
    phi = np.mod(rng.normal(0.99, 0.02, 20000), 1.0)
    value, lo, hi = fitting.summarise("phi_p", phi)
    assert value == pytest.approx(0.99, abs=0.002) and lo == pytest.approx(0.02, rel=0.05)


def test_chains_saved_and_catalogue_row(moderate, tmp_path):
    _, res = moderate
    path = fitting.save_chains(res, tmp_path / "chains" / "moderate")
    assert path.name == "moderate.npz" and path.exists()
    back = fitting.load_chains(path)
    np.testing.assert_array_equal(back["chains"], res.chains)
    assert back["names"] == list(fitting.PHYSICAL) and back["target"] == "moderate"
    assert back["summary"]["porb"] == res.summary["porb"]
    assert back["diagnostics"]["converged"] == res.converged
    np.testing.assert_array_equal(back["tau"], res.data.tau)
    row = res.row()
    for col in ("porb", "asini", "e", "varpi", "phi_p", "t_p", "gradient", "mass_function", "k1", "m2_min"):
        assert row[col + "_err_minus"] > 0 and row[col + "_err_plus"] > 0, col
    for col in ("rhat_max", "ess_min", "converged", "n_segments", "segment_days", "t_ref",
                "p_longer_than_data"):
        assert col in row
    assert row["n_segments"] == 150 and row["segment_days"] == 10.0


def test_fit_is_reproducible_with_a_seed():
    table, _ = delay_curve(67.0, 40.0, 0.2, 1.0, 0.3, sigma=5.0, seed=2, name="repro")
    table = table.iloc[::3].reset_index(drop=True)
    table.attrs.update(segment_length=10.0, t_ref=T0 + SPAN / 2)
    kw = dict(n_steps=600, n_burn=600, max_steps=600)
    a = fitting.fit_orbit(table, seed=9, target="r", **kw, m1=M1)
    b = fitting.fit_orbit(table, seed=9, target="r", **kw, m1=M1)
    c = fitting.fit_orbit(table, seed=10, target="r", **kw, m1=M1)
    np.testing.assert_array_equal(a.chains, b.chains)
    assert a.summary == b.summary
    assert not np.array_equal(a.chains, c.chains)


def test_too_few_delays_and_bad_ranges_are_errors():
    table, _ = delay_curve(60.0, 40.0, 0.2, 1.0, 0.3)
    with pytest.raises(fitting.FitError, match="too few"):
        fitting.fit_orbit(table.iloc[:6], m1=M1)
    with pytest.raises(fitting.FitError, match="period range"):
        fitting.fit_orbit(table, porb_range=(100.0, 50.0), m1=M1)


# --------------------------------------------------------------------------
# Calibration over many orbits (slow)
# --------------------------------------------------------------------------
@pytest.mark.slow
def test_pull_statistics_over_a_grid_of_orbits():
    """Pulls have mean ~0, spread ~1 and 68 per cent coverage; error bars 1.5x off would fail."""
    rng = target_rng(0, "pull-grid", "truths")
    pulls = []
    for k in range(36):
        truth = {"porb": float(np.exp(rng.uniform(np.log(30.0), np.log(600.0)))),
                 "asini": rng.uniform(60, 200), "e": rng.uniform(0.15, 0.7),
                 "varpi": rng.uniform(0, 2 * np.pi), "phi_p": rng.uniform(0, 1)}
        table, _ = delay_curve(**truth, sigma=10.0, seed=k, name="pulls")
        res = fitting.fit_orbit(table, seed=k, target=f"pull-{k}", m1=M1)
        assert res.converged, res.message
        s = res.summary
        pulls += [pull(s, "porb", truth["porb"]), pull(s, "asini", truth["asini"]), pull(s, "e", truth["e"]),
                  pull(s, "varpi", truth["varpi"], 2 * np.pi), pull(s, "phi_p", truth["phi_p"], 1.0)]
    pulls = np.array(pulls)

    def calibrated(z):
        return abs(np.mean(z)) < 0.2 and 0.82 < np.std(z) < 1.2 and 0.60 < np.mean(np.abs(z) < 1) < 0.76

    assert calibrated(pulls), (np.mean(pulls), np.std(pulls), np.mean(np.abs(pulls) < 1))
    # the same test rejects error bars that are 1.5 times too large or too small
    assert not calibrated(pulls * 1.5) and not calibrated(pulls / 1.5)


# --------------------------------------------------------------------------
# End to end: simulated light curve -> frequencies -> delays -> orbit
# --------------------------------------------------------------------------
def test_end_to_end_from_a_simulated_light_curve():
    """The hare: a Kepler-like light curve (Q1-16, three radial modes), analysed like a real star."""
    spec = dict(porb=120.0, asini=150.0, e=0.35, varpi=2.0, phi_p=0.4, spectrum="radial3", noise_mmag=1.0,
                quarters="1-16")
    lc, truth = simulate_star(spec, seed=3, target="e2e")
    _, delays, _ = star_time_delays(lc["time"], lc["flux"], {"frequencies": {"max_modes": 3}})
    res = fitting.fit_orbit(delays, seed=3, target="e2e", m1=M1)
    assert res.converged, res.message
    s = res.summary
    for name in ("porb", "asini", "e", "mass_function"):
        assert abs(pull(s, name, truth[name])) < 3, name
    assert abs(pull(s, "varpi", truth["varpi"], 2 * np.pi)) < 3
    dtp = (s["t_p"] - truth["tp"] + 60.0) % 120.0 - 60.0  # same periastron, modulo whole orbits
    assert abs(dtp) < 3 * max(s["t_p_err_minus"], s["t_p_err_plus"])
    assert 0.7 < res.fit_stats["chi2_red"] < 1.4  # the measured delay errors are right


# --------------------------------------------------------------------------
# Real data: KIC 9651065 (Murphy et al. 2018, PM V)
# --------------------------------------------------------------------------
@pytest.mark.realdata
def test_kic9651065_orbit_matches_murphy_2018():
    path = DATA / "kic9651065_lc.txt.xz"

    raw = np.loadtxt(path)
    time, flux = raw[:, 0], -1e3 * (raw[:, 1] - np.median(raw[:, 1]))
    _, delays, _ = star_time_delays(time, flux, {"frequencies": {"max_modes": 9}})  # as the survey makes them
    res = fitting.fit_orbit(delays, seed=0, target="KIC 9651065", jitter=True, m1=M1)
    assert res.converged, res.message
    s = res.summary
    # the delays carry each mode's measured excess scatter (the time-delay stage's noise model): the errors
    # are honest (reduced chi^2 ~ 1, jitter a few s); the formal segment errors alone gave reduced chi^2 ~ 7
    assert not res.flags["errors_underestimated"] and 0.7 < res.fit_stats["chi2_red"] < 1.4
    assert s["jitter"] < 10
    published = {"porb": (272.43, 0.30), "asini": (184.6, 2.5), "e": (0.467, 0.021), "varpi": (2.199, 0.043)}
    for name, (value, err) in published.items():
        ours = 0.5 * (s[name + "_err_minus"] + s[name + "_err_plus"])
        assert abs(s[name] - value) < 3 * np.hypot(ours, err), name
    # periastron 55128.3 +- 1.8 (BJD - 2400000), modulo whole orbits
    dtp = (s["t_p"] - 55128.3 + s["porb"] / 2) % s["porb"] - s["porb"] / 2
    assert abs(dtp) < 3 * np.hypot(0.5 * (s["t_p_err_minus"] + s["t_p_err_plus"]), 1.8)
    assert s["mass_function"] == pytest.approx(0.0909, rel=0.25)
