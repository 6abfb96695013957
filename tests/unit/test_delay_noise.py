"""The noise model of real time delays (phasemod.timedelays.noise) and what it does to detection.

Delay curves are built from known ingredients: a common orbit, white noise
whose formal errors may be understated, a red (Ornstein-Uhlenbeck) phase
wander or a beat confined to one mode.  The model must recover the white
scale and the wander's rms it was given, find the orbit shared (beta ~ 1, or
< 0 for the companion's modes of a PB2), and stop one mode's own signal from
passing as an orbit.
"""

import numpy as np
import pandas as pd
import pytest

from phasemod import detection, orbit, timedelays
from phasemod.timedelays import noise

SEG = 10.0


def ou_wander(rng, t, rms, tau_c):
    """Ornstein-Uhlenbeck process of stationary rms ``rms`` [s] and correlation time ``tau_c`` [d]."""
    x = np.empty(t.size)
    x[0] = rms * rng.standard_normal()
    for i in range(1, t.size):
        rho = np.exp(-(t[i] - t[i - 1]) / tau_c)
        x[i] = rho * x[i - 1] + rms * np.sqrt(1 - rho**2) * rng.standard_normal()
    return x


def table(t, tau, err):
    frames = [pd.DataFrame({"mode": str(j), "time": t, "tau": tau[j], "tau_err": err[j]}) for j in range(len(tau))]
    mean, mean_err = timedelays.weighted_mean_delay(np.array(tau), np.array(err), axis=0)
    frames.append(pd.DataFrame({"mode": "mean", "time": t, "tau": mean, "tau_err": mean_err}))
    d = pd.concat(frames, ignore_index=True)
    d.attrs["segment_length"] = SEG
    return d


@pytest.fixture(scope="module")
def star():
    """Six modes, one orbit; mode 0 has errors understated 2x, mode 1 an 8-s rms wander of its own."""
    rng = np.random.default_rng(4)
    t = 55000 + SEG * np.arange(147) + 5.0
    orb = orbit.time_delay_series(t, porb=300.0, asini=40.0, e=0.2, varpi=1.0, tp=55100.0, segment_length=SEG)
    formal = np.array([2.0, 3.0, 4.0, 5.0, 6.0, 8.0])
    truth_sigma = formal * np.array([2.0, 1, 1, 1, 1, 1])
    tau, err = [], []
    for j, s in enumerate(truth_sigma):
        y = orb + s * rng.standard_normal(t.size)
        if j == 1:
            y = y + ou_wander(rng, t, 8.0, 60.0)
        tau.append(y)
        err.append(np.full(t.size, formal[j]))
    return t, orb, table(t, tau, err)


def test_white_scale_and_excess_are_those_injected(star):
    t, orb, d = star
    noise = timedelays.mode_noise(d).set_index("mode")
    assert noise.loc["0", "white_scale"] == pytest.approx(2.0, rel=0.2)
    assert noise.loc["0", "excess"] < 2.0
    # the wander is red: successive differences see only its fast part, the variance all of it
    assert noise.loc["1", "white_scale"] < 1.9
    assert noise.loc["1", "excess"] == pytest.approx(8.0, rel=0.3)
    formal = {"2": 4.0, "3": 5.0, "4": 6.0, "5": 8.0}
    for m, sigma in formal.items():
        assert noise.loc[m, "white_scale"] < 1.25
        # an excess estimated from 147 segments scatters by ~sigma (2/147)^(1/4) ~ 0.34 sigma
        assert noise.loc[m, "excess"] < 0.5 * sigma
    # every mode shows the orbit of the others, with the same sign
    assert np.all(noise["beta"] > 0) or np.all(noise["beta"] < 0)


def test_the_mean_with_effective_errors_follows_the_orbit_better(star):
    t, orb, d = star
    model = timedelays.apply_noise_model(d)

    def rms(frame):
        mean = frame[frame["mode"] == "mean"]
        r = mean["tau"].to_numpy() - orb
        return np.std(r - r.mean())

    assert rms(model) < 0.85 * rms(d)
    assert "tau_err_formal" in model
    m0 = model[model["mode"] == "0"]
    assert np.allclose(m0["tau_err"], np.hypot(2.0 * m0["tau_err_formal"], 0) , rtol=0.25)


def test_companion_modes_of_a_pb2_show_the_orbit_in_antiphase():
    rng = np.random.default_rng(5)
    t = 55000 + SEG * np.arange(147) + 5.0
    orb = orbit.time_delay_series(t, porb=200.0, asini=50.0, e=0.1, varpi=0.5, tp=55050.0, segment_length=SEG)
    tau = [orb + 3 * rng.standard_normal(t.size) for _ in range(3)]
    tau += [-0.8 * orb + 3 * rng.standard_normal(t.size) for _ in range(3)]
    noise = timedelays.mode_noise(table(t, tau, [np.full(t.size, 3.0)] * 6)).set_index("mode")
    sign = np.sign(noise.loc["0", "beta"])
    assert np.all(sign * noise.loc[["0", "1", "2"], "beta"] > 0)
    assert np.all(sign * noise.loc[["3", "4", "5"], "beta"] < 0)
    # the orbit is explained by the other modes: no excess is charged to it
    assert np.all(noise["excess"] < 3.0)


def test_a_beat_in_the_most_precise_mode_is_not_an_orbit():
    # A 20-s beat in the one mode with small formal errors, nothing in six noisier modes: the
    # chi^2 over all modes dilutes it (p ~ 1e-2 here), the leave-one-out comparison does not.
    rng = np.random.default_rng(6)
    t = 55000 + SEG * np.arange(147) + 5.0
    formal = np.array([1.5, 6, 7, 8, 9, 10, 12])
    tau = [s * rng.standard_normal(t.size) for s in formal]
    tau[0] = tau[0] + 2.5 * np.sin(2 * np.pi * t / 43.0)
    d = table(t, tau, [np.full(t.size, s) for s in formal])
    basis = detection.sinusoid_basis(1 / 43.0, 0.5 * (t[0] + t[-1]))
    check = detection.mode_consistency(detection.mode_curves(d), basis, 0.5 * (t[0] + t[-1]), t[-1] - t[0])
    assert check["p_global"] > 1e-3  # what the old test alone concluded: "common to all modes"
    assert check["p_leave_one_out"] < 1e-3
    assert check["p"] < 1e-3
    assert detection.classify(d)["status"] == "not_detected"


def test_a_real_orbit_seen_within_twenty_per_cent_by_every_mode_is_consistent():
    rng = np.random.default_rng(7)
    t = 55000 + SEG * np.arange(147) + 5.0
    formal = np.array([1.5, 6, 7, 8, 9, 10, 12])
    orb = orbit.time_delay_series(t, porb=43.0, asini=6.0, e=0.0, varpi=0.0, tp=55010.0, segment_length=SEG)
    tau = [orb * rng.uniform(0.8, 1.2) + s * rng.standard_normal(t.size) for s in formal]
    d = table(t, tau, [np.full(t.size, s) for s in formal])
    row = detection.classify(timedelays.apply_noise_model(d))
    assert row["status"] == "binary" and abs(row["peak_period"] / 43.0 - 1) < 0.02


def test_pairwise_white_scales_find_formal_errors_several_times_too_large():
    # In a rich spectrum the segment fits' residuals hold the weak modes not prewhitened, so the
    # formal errors can be several times the real scatter (measured: 2-5x in realistic simulated
    # stars).  The successive differences of pairs of modes hold no orbit and give each mode's own.
    rng = np.random.default_rng(8)
    t = 55000 + SEG * np.arange(147) + 5.0
    orb = orbit.time_delay_series(t, porb=120.0, asini=30.0, e=0.3, varpi=2.0, tp=55020.0, segment_length=SEG)
    formal = np.array([4.0, 5.0, 6.0, 8.0, 10.0])
    true = formal * np.array([0.25, 0.5, 1.0, 1.0, 2.0])
    tau = [orb + s * rng.standard_normal(t.size) for s in true]
    d = table(t, tau, [np.full(t.size, s) for s in formal])
    y = np.array(tau).T
    e = np.array([np.full(t.size, s) for s in formal]).T
    ok = np.ones_like(y, dtype=bool)
    scales = timedelays.pairwise_white_scales(y, e, ok)
    np.testing.assert_allclose(scales[1:], (true / formal)[1:], rtol=0.2)
    # the most precise mode is compared only with noisier ones: its scale is uncertain, and is
    # never taken below that uncertainty (conservative: between the truth and twice the truth)
    assert 0.25 <= scales[0] <= 0.5
    # the effective errors follow them: the precise mode now dominates the mean
    model = timedelays.apply_noise_model(d)
    m0 = model[model["mode"] == "0"]
    assert 1.0 <= np.median(m0["tau_err"]) <= 2.0 < 4.0
    # two modes cannot be told apart: no pairwise estimate
    assert np.all(np.isnan(timedelays.pairwise_white_scales(y[:, :2], e[:, :2], ok[:, :2])))


def _wandering_single(rng, wander_rms):
    """Seven modes, no orbit; the most precise one (carrying most of the mean's weight) wanders in phase."""
    t = 55000 + SEG * np.arange(147) + 5.0
    formal = np.array([1.0, 4, 5, 6, 7, 8, 9])
    tau = [s * rng.standard_normal(t.size) for s in formal]
    tau[0] = tau[0] + ou_wander(rng, t, wander_rms, 150.0)
    return t, formal, tau


def test_red_wander_of_the_dominant_mode_is_not_an_orbit_but_a_common_orbit_is():
    # The weighted mean follows the wandering mode: against the median noise of its own spectrum
    # its long-period wander often passes S/N 4, while the mode check has
    # little power (the other modes are 4-9 times noisier).  The star's orbit-free curves carry
    # the same wander: against them the peak is not significant.  An orbit of the same size,
    # common to all modes, cancels in those curves and stays a detection.
    rng = np.random.default_rng(9)
    loud, flagged, found = 0, 0, 0
    for _ in range(12):
        t, formal, tau = _wandering_single(rng, 4.0)
        d = timedelays.apply_noise_model(table(t, tau, [np.full(t.size, s) for s in formal]))
        # (the peak search only: the curvature test of orbits longer than the data is a separate one)
        row = detection.classify(d, {"null_fap": 0.0})
        loud += row["detection_method"] == "coherent"
        row = detection.classify(d)
        flagged += row["detection_method"] == "coherent"
        orb = orbit.time_delay_series(t, porb=400.0, asini=4.0, e=0.0, varpi=0.0, tp=55010.0, segment_length=SEG)
        formal2 = np.array([1.0, 4, 5, 6, 7, 8, 9])
        tau2 = [orb + s * rng.standard_normal(t.size) for s in formal2]
        d2 = timedelays.apply_noise_model(table(t, tau2, [np.full(t.size, s) for s in formal2]))
        row2 = detection.classify(d2)
        found += row2["status"] in ("binary", "long_period_candidate") and row2["fap_null"] < 1e-2
    assert loud >= 4  # the problem is real (5 of 12 when this test was written)
    assert flagged <= loud // 3  # (1 of 12)
    assert found >= 11


# --- the rank-one orbit-free deviations (every mode's response to the orbit fitted at once) -------------

def _unequal_orbit_star(rng, responses, formal, porb, asini, with_orbit=True):
    """Modes that see one orbit with unequal responses (negative: the companion of a PB2), white noise."""
    t = 55000 + SEG * np.arange(147) + 5.0
    orb = orbit.time_delay_series(t, porb=porb, asini=asini, e=0.3, varpi=1.0, tp=55100.0, segment_length=SEG)
    tau = [(r * orb if with_orbit else 0.0) + s * rng.standard_normal(t.size) for r, s in zip(responses, formal)]
    return timedelays.apply_noise_model(table(t, tau, [np.full(t.size, s) for s in formal]))


@pytest.mark.parametrize("responses, formal, porb, asini", [
    ([1.0, 0.978, 1.0], [3.0, 4.0, 5.0], 87.0, 95.0),  # the injection lost by fitting one mode's response alone
    ([1.0, 0.85, 1.15, 0.7, 1.3], [2.0, 3.0, 4.0, 5.0, 6.0], 272.0, 180.0),
    ([1.0, 1.0, -0.8, -0.9, 1.0], [3.0, 3.0, 4.0, 4.0, 5.0], 150.0, 60.0),  # PB2: the companion's modes in antiphase
])
def test_an_orbit_seen_unequally_by_the_modes_does_not_leak_into_the_null_curves(responses, formal, porb, asini):
    # The same noise with and without the orbit: the orbit-free curves must be the same noise (their
    # highest peaks no higher), and the responses those injected (relative to each other).  Subtracting
    # the others' mean leaves (r_j - <r>) s in each deviation: 87 d, 95 s at responses 1/0.978/1 raised the
    # curves' highest peaks to an effective threshold of S/N 7.0 (6.1 for the PB2) against 4.0 without the orbit.
    for seed in (1, 2):
        with_orbit = _unequal_orbit_star(np.random.default_rng(seed), responses, formal, porb, asini)
        without = _unequal_orbit_star(np.random.default_rng(seed), responses, formal, porb, asini, with_orbit=False)
        a, b = detection.classify(with_orbit), detection.classify(without)
        assert a["status"] == "binary" and a["peak_period"] == pytest.approx(porb, rel=0.03)
        assert a["null_snr_mean"] < b["null_snr_mean"] + 0.5 and a["null_snr_std"] < 2 * b["null_snr_std"] + 0.3
        assert a["snr_threshold_effective"] < b["snr_threshold_effective"] + 0.5
        fit = noise.deviations_of(with_orbit)["responses"]
        truth = np.array(responses) / responses[0]
        assert fit["r"] / fit["r"][0] == pytest.approx(truth, abs=0.03)


def test_rank_one_fit_is_not_used_for_a_single_star_whose_dominant_mode_wanders():
    # one mode's own wander is not a signal common to several modes: the others' estimate lacks it
    rng = np.random.default_rng(3)
    for _ in range(5):
        t, formal, tau = _wandering_single(rng, 8.0)
        d = timedelays.apply_noise_model(table(t, tau, [np.full(t.size, s) for s in formal]))
        assert noise.deviations_of(d)["responses"] is None


def test_null_fap_of_single_stars_with_wandering_modes_is_not_piled_up_near_zero():
    # single stars, several modes wandering on their own: the FAP of the highest peak against the star's
    # own orbit-free curves is ~uniform (conservative at most): no more of them below 0.05 than 3 sigma
    # above 5 per cent
    rng = np.random.default_rng(11)
    faps = []
    for _ in range(60):
        t = 55000 + SEG * np.arange(147) + 5.0
        formal = rng.uniform(2.0, 8.0, 5)
        tau = [s * rng.standard_normal(t.size) for s in formal]
        for j in rng.choice(5, 2, replace=False):
            tau[j] = tau[j] + ou_wander(rng, t, rng.uniform(2.0, 8.0), 100.0)
        d = timedelays.apply_noise_model(table(t, tau, [np.full(t.size, s) for s in formal]))
        faps.append(detection.classify(d)["fap_null"])
    faps = np.array(faps)
    assert np.isfinite(faps).all()
    assert np.sum(faps < 0.05) <= 3 + 3 * np.sqrt(60 * 0.05)
    assert np.sum(faps < 0.5) >= 15  # not all pushed to 1 either


def test_two_modes_that_beat_with_each_other_keep_one_sign_in_the_null_curves():
    # Used modes 1/60 c/d apart beat: each one's phase swings at 60 d because of the other, in antiphase,
    # and with the mean's weights the swings cancel in the mean.  Beside an orbit (the signal common to
    # the modes, which the deviations remove) the beat stays in the two modes' deviations, and with
    # random signs it would add up in half of the orbit-free curves (a 4.9-d binary at S/N 49 got
    # curves at FAP 6e-3).
    rng = np.random.default_rng(5)
    t = 55000 + SEG * np.arange(147) + 5.0
    formal = np.array([2.0, 4.0, 5.0, 6.0])
    beat = np.sin(2 * np.pi * t / 60.0)
    orb = orbit.time_delay_series(t, porb=300.0, asini=60.0, e=0.1, varpi=1.0, tp=55100.0, segment_length=SEG)
    tau = [orb + s * rng.standard_normal(t.size) for s in formal]
    tau[0] = tau[0] + 20.0 * beat
    tau[1] = tau[1] - 20.0 * (formal[1] / formal[0]) ** 2 * beat  # w0 b0 = w1 b1
    d = table(t, tau, [np.full(t.size, s) for s in formal])
    freq = {"0": 12.0, "1": 12.0 + 1 / 60.0, "2": 15.3, "3": 18.7}
    d["frequency"] = d["mode"].map(freq)
    assert list(noise.tied_sign_groups(d)) == [0, 0, 2, 3]
    x = np.column_stack([np.sin(2 * np.pi * t / 60.0), np.cos(2 * np.pi * t / 60.0)])

    def beat_amplitude(table_):
        tn, curves = timedelays.null_delays(table_, n_draws=200)
        return np.sqrt(np.mean(np.sum(np.linalg.lstsq(x, curves, rcond=None)[0] ** 2, axis=0)))

    tied, free = beat_amplitude(d), beat_amplitude(d.drop(columns="frequency"))
    noise_level = beat_amplitude(table(t, [s * rng.standard_normal(t.size) for s in formal],
                                       [np.full(t.size, s) for s in formal]))
    assert free > 5 * noise_level  # the problem is real
    assert tied < 2 * noise_level
