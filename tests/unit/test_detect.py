"""Detection statistic, false alarms and classification (phasemod.detection).

Single (non-binary) stars are white Gaussian time delays on a Kepler-like
sampling (~147 ten-day segments over 1470 d, per-segment errors log-normal);
the claims tested are the ones the catalogue makes: fewer than 1 per cent of
single stars flagged, beats of unresolved modes rejected, orbits longer than
the data labelled long_period_candidate, a straight-line drift never a
detection, and the published binary KIC 9651065 found at its period.
"""

import warnings

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from conftest import load_magnitude_lightcurve, published_modes

from phasemod import detection, orbit, timedelays
from phasemod.config import defaults
from phasemod.detection.search import running_median
from phasemod.photometry import spectrum

SEG = 10.0


def sampling(seed, **kw):
    return detection.simulated_sampling(np.random.default_rng(seed), **kw)


def mean_table(t, tau, err):
    d = pd.DataFrame({"time": t, "tau": tau, "tau_err": err})
    d.attrs["segment_length"] = SEG
    return d


def multimode_star(rng, t, beat_amp=0.0, orbit_kw=None, n_modes=10):
    """Per-mode and weighted-mean delays of a star with ten modes.

    Per-mode errors span 4-25 s (strong to weak modes), so the mean has ~2 s.
    A beat (sinusoid at a random frequency 0.002-0.1 c/d) goes into one of
    the three most precise modes only; an orbit into every mode.
    """
    sig = np.geomspace(4.0, 25.0, n_modes)
    err = sig[:, None] * np.exp(0.3 * rng.standard_normal((n_modes, t.size)))
    tau = err * rng.standard_normal(err.shape)
    if beat_amp:
        j = rng.integers(0, 3)
        tau[j] += beat_amp * np.sin(2 * np.pi * rng.uniform(0.002, 0.1) * t + rng.uniform(0, 2 * np.pi))
    if orbit_kw:
        tau += orbit.time_delay_series(t, segment_length=SEG, **orbit_kw)
    mean, mean_err = timedelays.weighted_mean_delay(tau, err, axis=0)
    frames = [
        pd.DataFrame({"mode": str(j), "time": t, "tau": tau[j], "tau_err": err[j]}) for j in range(n_modes)
    ]
    frames.append(pd.DataFrame({"mode": "mean", "time": t, "tau": mean, "tau_err": mean_err}))
    d = pd.concat(frames, ignore_index=True)
    d.attrs["segment_length"] = SEG
    return d


@pytest.fixture(scope="module")
def kepler_like():
    t, err = sampling(1)
    return t, err, detection.DelaySearch(t, err, SEG)


def test_search_range_runs_from_one_cycle_to_below_the_segment_nyquist(kepler_like):
    t, _, s = kepler_like
    assert s.fmin == pytest.approx(1.0 / (t[-1] - t[0]))
    assert s.fmax == pytest.approx(0.5 / SEG - 1.0 / (t[-1] - t[0]))
    assert s.freq[0] == s.fmin and s.freq[-1] <= s.fmax
    assert 140 <= s.n <= 147  # 3 per cent of 147 segments missing


def test_line_subtracted_spectrum_equals_phasemod_spectrum(kepler_like):
    t, err, s = kepler_like
    rng = np.random.default_rng(2)
    y = err * rng.standard_normal(t.size) + 0.05 * (t - t[0]) + 3.0
    resid = s.residuals(y)[:, 0]
    # the weighted line fit leaves no weighted mean or gradient behind
    w = 1 / err**2
    assert abs(np.sum(w * resid)) < 1e-9 * np.sum(w * np.abs(resid))
    assert abs(np.sum(w * resid * (t - t.mean()))) < 1e-9 * np.sum(w * np.abs(resid * (t - t.mean())))
    f, a = spectrum.amplitude_spectrum(t, resid, s.fmin, s.fmax, df=s.freq[1] - s.freq[0], weights=w)
    np.testing.assert_allclose(f, s.freq, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a, s.amplitudes(y)[:, 0], rtol=0, atol=1e-7 * a.max())


def test_noise_level_is_the_mean_rayleigh_amplitude_of_white_noise(kepler_like):
    # For weights 1/sigma^2 the amplitude of white noise is Rayleigh with mean sqrt(pi / sum w).
    t, err, s = kepler_like
    y = err[:, None] * np.random.default_rng(3).standard_normal((t.size, 500))
    noise = s.peak_statistics(y)["noise"]
    expected = np.sqrt(np.pi / np.sum(1 / err**2))
    assert np.mean(noise) / expected == pytest.approx(1.0, abs=0.03)
    assert 0.05 < np.std(noise / expected) < 0.12  # the median of ~70 independent amplitudes


def test_single_stars_are_flagged_less_than_one_percent_of_the_time():
    t, err = sampling(4)
    res = detection.simulated_false_alarm_rate(t, err, SEG, n_trials=2000, rng=np.random.default_rng(5))
    assert res["flagged"] < 0.01, res["flagged"]  # measured: ~0.3 per cent
    # ...and the test can fail: a threshold of 3 would flag far more
    assert np.mean(res["snr"] >= 3.0) > 0.1
    # the analytic FAP describes the simulated tail (conservatively, within a factor 1.6)
    s = detection.DelaySearch(t, err, SEG)
    n_noise = detection.NOISE_EFFICIENCY * 0.85 * s.freq.size / s.config.oversample
    for thr in (3.4, 3.8):
        sim = np.mean(res["snr"] >= thr)
        ana = detection.analytic_fap(thr, s.bandwidth, n_noise)
        assert sim < ana * 1.15 + 0.003 and ana < 1.6 * sim + 0.003, (thr, sim, ana)
    # curvature test: the F-test probability is uniform under the null
    assert np.mean(res["curvature_fap"] < 0.05) == pytest.approx(0.05, abs=0.015)


def test_shorter_and_denser_samplings_stay_below_one_percent():
    for kw in ({"span": 700.0}, {"span": 1470.0, "segment_length": 5.0}):
        t, err = sampling(6, **kw)
        res = detection.simulated_false_alarm_rate(
            t, err, kw.get("segment_length", SEG), n_trials=1000, rng=np.random.default_rng(7)
        )
        assert res["flagged"] < 0.01, (kw, res["flagged"])


def test_analytic_fap_limits_and_inverse():
    # Known noise, high S/N: FAP -> (1 + W sqrt(z)) exp(-z) with z = pi snr^2 / 4 (Baluev 2008).
    z = np.pi * 5.0**2 / 4
    assert detection.analytic_fap(5.0, 70.0) == pytest.approx((1 + 70 * np.sqrt(z)) * np.exp(-z), rel=1e-5)
    # An estimated noise level makes a given S/N less significant.
    assert detection.analytic_fap(4.0, 70.0, 140.0) > detection.analytic_fap(4.0, 70.0)
    s = detection.snr_for_fap(0.01, 70.0, 140.0)
    assert detection.analytic_fap(s, 70.0, 140.0) == pytest.approx(0.01, rel=1e-4)


def test_beats_in_one_mode_are_rejected_but_would_be_flagged_in_the_mean_alone():
    rng = np.random.default_rng(8)
    t, _ = sampling(9)
    n = 200
    flagged, means = 0, []
    for _ in range(n):
        d = multimode_star(rng, t, beat_amp=15.0)
        flagged += detection.classify(d)["status"] != "not_detected"
        means.append(d.loc[d["mode"] == "mean", ["tau", "tau_err"]].to_numpy())
    assert flagged <= 2, flagged  # < 1 per cent (measured 0-0.5 per cent)
    # the same curves without the per-mode check: the beat passes as an orbit
    tau = np.column_stack([m[:, 0] for m in means])
    s = detection.DelaySearch(t, means[0][:, 1], SEG)
    assert np.mean(s.evaluate(tau)["status"] != "not_detected") > 0.6


def test_binary_with_a_beat_in_one_mode_is_found_at_its_period():
    rng = np.random.default_rng(10)
    t, _ = sampling(11)
    found = 0
    for k in range(10):
        orb = {"porb": 173.0, "asini": 4.0, "e": 0.2, "varpi": 1.0, "tp": t[0] + 20.0 * k}
        d = multimode_star(rng, t, beat_amp=30.0, orbit_kw=orb)
        row = detection.classify(d)
        found += row["status"] == "binary" and abs(row["peak_period"] / 173.0 - 1) < 0.05
    # 4 s against mean errors of ~2 s: S/N ~5-7 against the median noise, ~15 % lower against the
    # star's own orbit-free noise (detect.null_noise), which the beat's leakage raises a little.
    # Measured 2026-12-24: 8 at null_fap 1e-2 (10 of 10 without the beat), 7 at 3e-3, 5 at 1e-3.
    assert found >= 8, found


def test_pb2_orbit_in_antiphase_is_common_to_all_modes():
    # Two pulsators: the companion's modes show the orbit with varpi + pi.
    rng = np.random.default_rng(12)
    t, _ = sampling(13)
    orb = {"porb": 120.0, "asini": 30.0, "e": 0.3, "varpi": 2.0, "tp": t[0] + 5.0}
    d = multimode_star(rng, t, orbit_kw=orb, n_modes=6)
    flip = d["mode"].isin(["3", "4", "5"])
    d.loc[flip, "tau"] = -d.loc[flip, "tau"] + 2 * orbit.time_delay_mean(30.0, 0.3, 2.0)
    modes = detection.mode_curves(d)
    basis = detection.sinusoid_basis(1 / 120.0, 0.5 * (t[0] + t[-1]))
    assert detection.mode_consistency(modes, basis, 0.5 * (t[0] + t[-1]), t[-1] - t[0])["p"] > 1e-3
    strict = detection.mode_consistency(modes, basis, 0.5 * (t[0] + t[-1]), t[-1] - t[0], antiphase=False)
    assert strict["p"] < 1e-6


def test_two_equal_pulsators_cancel_in_the_mean_and_are_found_by_the_sign_blind_search():
    # PB2 with q = 1 and balanced weights (each mode of star 1 has a twin of equal errors in star 2):
    # the weighted mean of the delays is flat, the modes are not.
    rng = np.random.default_rng(21)
    t, _ = sampling(22)
    orb = {"porb": 120.0, "asini": 12.0, "e": 0.2, "varpi": 1.0, "tp": t[0] + 15.0}
    curve = orbit.time_delay_series(t, segment_length=SEG, **orb)
    sig = np.repeat([4.0, 7.0, 12.0, 20.0], 2)
    found, coherent_only = 0, 0
    for _ in range(10):
        err = sig[:, None] * np.ones(t.size)
        tau = err * rng.standard_normal(err.shape) + np.where(np.arange(8) % 2 == 0, 1.0, -1.0)[:, None] * curve
        mean, mean_err = timedelays.weighted_mean_delay(tau, err, axis=0)
        frames = [pd.DataFrame({"mode": str(j), "time": t, "tau": tau[j], "tau_err": err[j]}) for j in range(8)]
        frames.append(pd.DataFrame({"mode": "mean", "time": t, "tau": mean, "tau_err": mean_err}))
        d = pd.concat(frames, ignore_index=True)
        d.attrs["segment_length"] = SEG
        row = detection.classify(d)
        found += (row["status"] == "binary" and row["detection_method"] == "sign_blind"
                  and abs(row["peak_period"] / 120.0 - 1) < 0.03)
        coherent_only += detection.classify(d, {"sign_blind_fap": 0.0})["status"] == "binary"
    assert found >= 9, found
    assert coherent_only <= 1, coherent_only  # what the mean alone sees


def test_the_sign_blind_search_flags_few_single_stars():
    rng = np.random.default_rng(23)
    t, _ = sampling(24)
    rows = [detection.classify(multimode_star(rng, t, n_modes=6)) for _ in range(150)]
    assert sum(r["status"] != "not_detected" for r in rows) <= 2
    faps = np.array([r["sign_blind_fap"] for r in rows])
    # white noise: the FAP of the highest sign-blind peak is roughly uniform (not piled up near 0)
    assert np.mean(faps < 0.1) < 0.2


def test_orbit_longer_than_the_data_is_a_long_period_candidate():
    # Paper Table 3: P = 3017.1 d, a1 sin i / c = 589 s, e = 0.75 on a 1500-d data set.
    t, err = sampling(14, span=1500.0)
    rng = np.random.default_rng(15)
    for phi_p in (0.1699, 0.5, 0.8):
        tau = orbit.time_delay_series(
            t, 3017.1, 589.01, 0.75, 1.6179, t[0] + phi_p * 3017.1, segment_length=SEG
        )
        row = detection.classify(mean_table(t, tau + err * rng.standard_normal(t.size), err))
        assert row["status"] in ("long_period_candidate", "binary"), row["reason"]
    # a small circular orbit with P = 2 x span shows only as curvature
    hits = 0
    for k in range(20):
        tau = orbit.time_delay_series(t, 3000.0, 20.0, 0.0, 0.0, t[0] + 150.0 * k, segment_length=SEG)
        row = detection.classify(mean_table(t, tau + err * rng.standard_normal(t.size), err))
        hits += row["status"] == "long_period_candidate"
    assert hits >= 19


def test_a_straight_line_drift_alone_is_not_a_detection():
    # Paper Sect 3.2: a wrong pulsation frequency gives a gradient, not an orbit.
    t, err = sampling(16)
    s = detection.DelaySearch(t, err, SEG)
    rng = np.random.default_rng(17)
    slopes = rng.uniform(-1.0, 1.0, 1000)  # s/d: up to 1500 s of drift over the data
    y = 50.0 + slopes * (t[:, None] - t[0]) + err[:, None] * rng.standard_normal((t.size, 1000))
    out = s.evaluate(y)
    assert np.mean(out["status"] != "not_detected") < 0.01
    assert np.mean(out["status"] == "long_period_candidate") < 0.005
    row = detection.classify(mean_table(t, y[:, 0], err))
    assert row["status"] == "not_detected"


def test_classify_row_is_documented_and_typed():
    t, err = sampling(18)
    rng = np.random.default_rng(19)
    tau = orbit.time_delay_series(
        t, 300.0, 10.0, 0.1, 1.0, t[0], segment_length=SEG
    ) + err * rng.standard_normal(t.size)
    row = detection.classify(mean_table(t, tau, err), target="hare1", config={"n_permutations": 200})
    assert set(row) == set(detection.DETECTION_COLUMNS)
    assert row["status"] == "binary" and row["target"] == "hare1"
    assert row["peak_period"] == pytest.approx(300.0, rel=0.03)
    assert row["peak_amplitude"] == pytest.approx(10.0, rel=0.1)
    assert row["fap"] == pytest.approx(1 / 201)  # no permutation comes close
    assert row["fap_analytic"] < 1e-10
    frame = pd.DataFrame([row])
    assert frame["snr"].dtype == float and pd.api.types.is_string_dtype(frame["status"])
    assert frame["n_segments"].dtype.kind == "i" and frame["n_spurious"].dtype.kind == "i"


def test_permutation_fap_agrees_with_the_analytic_one_for_gaussian_noise():
    t, err = sampling(20)
    rng = np.random.default_rng(21)
    s = detection.DelaySearch(t, err, SEG)
    y = err[:, None] * rng.standard_normal((t.size, 40))
    st = s.peak_statistics(y)
    k = int(np.argmin(np.abs(st["snr"] - 3.3)))  # a typical, moderately high noise peak
    perm = detection.permutation_fap(s, y[:, k], st["snr"][k], 3000, rng)
    assert perm == pytest.approx(st["fap_analytic"][k], rel=0.5)


def test_too_few_segments_are_unsuitable_and_bad_config_is_rejected():
    t, err = sampling(22, span=80.0)
    row = detection.classify(mean_table(t, err, err))
    assert row["status"] == "unsuitable" and "segments" in row["reason"]
    with pytest.raises(ValueError, match="unknown key"):
        detection.DetectConfig.from_mapping({"snr_treshold": 4})
    with pytest.raises(ValueError, match="lacks column"):
        detection.classify(pd.DataFrame({"time": [1.0], "tau": [0.0]}))


def test_detect_defaults_are_the_config_schema():
    # One place for defaults: a library call without a config detects as the survey does.
    assert detection.DetectConfig().as_dict() == defaults("detect")
    assert detection.DetectConfig.from_any(None) == detection.DetectConfig.from_mapping({})
    cfg = detection.DetectConfig.from_mapping({"snr_threshold": 5.0})
    assert detection.DetectConfig.from_any(cfg) is cfg
    assert detection.DetectConfig.from_any({"snr_threshold": 5.0}) == cfg
    with pytest.raises(ValueError, match="curvature_degree"):
        detection.DetectConfig.from_mapping({"curvature_degree": 1})


def test_frequency_mask_excludes_one_resolution_element_around_each_frequency(kepler_like):
    _, _, s = kepler_like
    f0 = s.freq[len(s.freq) // 2]
    keep = s.frequency_mask([f0])
    assert not keep.all() and s.frequency_mask().all()
    assert np.all(np.abs(s.freq[~keep] - f0) < 1.0 / s.span)


@pytest.mark.realdata
def test_kic9651065_is_a_binary_at_its_published_period():
    # Murphy et al. 2018 (PM V): P = 272.43 +- 0.30 d, a1 sin i / c = 184.6 s, e = 0.467.
    time, flux = load_magnitude_lightcurve("kic9651065_lc.txt.xz")
    freqs = published_modes("kic9651065_metadata.csv")[:, 0]
    delays = timedelays.measure_time_delays(time, flux, freqs, segment_length=SEG)
    row = detection.classify(delays, target="KIC 9651065")
    assert row["status"] == "binary", row["reason"]
    assert row["peak_period"] == pytest.approx(272.4, rel=0.03)
    assert row["n_spurious"] == 0 and row["consistency_p"] > 0.01
    # Its nine modes see the orbit unequally (160-280 s): with each deviation taken from the others'
    # mean the orbit leaked into the star's orbit-free curves (FAP 4.2e-3 on these formal-error
    # delays); with every mode's response fitted at once, 6e-7.
    assert row["fap_null"] < 1e-4


def test_running_median_is_numpy_nanmedian_of_the_windows_bit_for_bit():
    rng = np.random.default_rng(5)
    for size, half, holes in [(715, 100, 0.05), (50, 3, 0.3), (7, 10, 0.0), (40, 2, 0.9), (1, 1, 0.0)]:
        v = rng.rayleigh(size=size)
        v[rng.random(size) < holes] = np.nan
        v[: min(5, size)] = np.nan if holes > 0.5 else v[: min(5, size)]
        padded = np.pad(v, half, constant_values=np.nan)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows
            want = np.nanmedian(np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1), axis=1)
        assert np.array_equal(running_median(v, half), want, equal_nan=True), (size, half, holes)


# --- Combination beats of modes summing near a multiple of the sampling frequency, at barycentric times ---
# Kepler's time stamps are barycentric: the spacecraft's orbit (372.5 d) moves them by up to ~300 s, which
# phase modulates a reflected combination (order k of the sampling frequency) with index 2 pi k fs A ~ 1.4
# at k = 2 and A = 200 s; its beat with the third mode then has sidelobes at n / 372.5 d as strong as the
# centre (J_1(1.4) ~ J_0(1.4)) and at n = 2 still 0.4 of it.  The three strongest modes of the calibration
# single cal00770 (seed 2026), summing to 2 fs + 0.0458 c/d, were called a 24.7-d binary at S/N 8.5
# (null FAP 6e-8): the beat's n = -2 sidelobe, which the triple test did not match.
from phasemod.constants import DAY, KEPLER_LC_CADENCE, KEPLER_ORBITAL_PERIOD  # noqa: E402

FS = 1.0 / KEPLER_LC_CADENCE
TRIPLE_2FS = [(34.527242, 2.98, 1.27), (30.513190, 2.72, -0.42), (32.883366, 2.53, 0.22)]  # nu, mmag, rad
OTHER_MODES = [(37.574974, 2.10, -1.44), (19.811607, 1.30, 2.00), (13.708449, 1.26, 1.99),
               (22.777730, 1.07, -1.32), (24.789217, 0.74, 2.91)]
DELTA_2FS = sum(nu for nu, _, _ in TRIPLE_2FS) - 2 * FS  # 0.0458 c/d


def barycentric_times(span=1400.0, light_time=200.0):
    """Kepler long-cadence stamps [d] (uniform on the spacecraft) moved to the barycentre by a 372.5-d orbit."""
    t = np.arange(0.0, span, KEPLER_LC_CADENCE)
    t = t[(t % 93.0) > 1.5]
    return t + light_time / DAY * np.sin(2 * np.pi * t / KEPLER_ORBITAL_PERIOD)


def combination_star(t, rng, coupling=0.0, tau=None, noise=0.25):
    """Delays (noise model applied) of the triple and five other modes; combinations of the triple at ``coupling`` / mmag."""
    modes = TRIPLE_2FS + OTHER_MODES
    combos = [(modes[a][0] + modes[b][0], coupling * modes[a][1] * modes[b][1], modes[a][2] + modes[b][2])
              for a, b in ((0, 1), (0, 2), (1, 2))] if coupling else []
    shift = 0.0 if tau is None else tau / DAY
    flux = sum(a * np.cos(2 * np.pi * nu * (t - shift) + p) for nu, a, p in modes + combos)
    flux = flux + noise * rng.standard_normal(t.size)
    delays = timedelays.measure_time_delays(t, flux, [m[0] for m in modes], segment_length=SEG, t_ref=0.0)
    return timedelays.apply_noise_model(delays)


def test_reflected_combinations_match_every_barycentric_sidelobe_that_holds_power():
    freqs = [nu for nu, _, _ in TRIPLE_2FS] + [37.574974]
    tol = 1.5 / 1400.0
    for n in (-2, -1, 0, 1, 2):  # Carson's rule at k = 2 (index up to 2.1 for 300 s): |n| <= 3
        f = DELTA_2FS + n / KEPLER_ORBITAL_PERIOD
        assert (0, 1, 2) in timedelays.combination_beat_modes(freqs, f, tol, KEPLER_LC_CADENCE), n
    # far beyond the sidelobes, and without sampling (k = 0 has no barycentric modulation): nothing
    assert timedelays.combination_beat_modes(freqs, DELTA_2FS + 6 / KEPLER_ORBITAL_PERIOD, tol, KEPLER_LC_CADENCE) == []
    resonant = [10.0, 12.5, 22.55]  # nu_c - nu_a - nu_b = 0.05 c/d
    assert timedelays.combination_beat_modes(resonant, 0.05 + 2 / KEPLER_ORBITAL_PERIOD, 1e-3, None) == []


def test_a_combination_beat_at_its_second_barycentric_sidelobe_is_not_an_orbit():
    t = barycentric_times()
    f = DELTA_2FS - 2 / KEPLER_ORBITAL_PERIOD  # P = 24.7 d
    for seed in (0, 1):
        delays = combination_star(t, np.random.default_rng(seed), coupling=0.01)
        # the beat test alone (no null FAP): before, a binary at 24.7 d with S/N 5.6-7.1
        row = detection.classify(delays, {"null_fap": 0.0})
        assert row["status"] == "not_detected", (seed, row["reason"])
        assert timedelays.beat_signature(delays, f)["fraction"] > 0.5
        # an orbit at that very period, in the same star without combinations, stays a binary
        orbit_delays = combination_star(t, np.random.default_rng(seed), tau=3.0 * np.sin(2 * np.pi * f * t))
        row = detection.classify(orbit_delays)
        assert row["status"] == "binary" and row["peak_period"] == pytest.approx(1 / f, rel=0.02), row["reason"]
        assert timedelays.beat_signature(orbit_delays, f)["fraction"] < 0.5


def test_amplitude_noise_of_a_beat_leaves_out_its_own_barycentric_sidelobes():
    # one mode and three weak neighbours at nu - delta + n / 372.5 (n = -1, 0, 1): a beat spread over its
    # sidelobes; its amplitude modulation at the n = -1 line measured against the spectrum around it
    rng = np.random.default_rng(3)
    t = barycentric_times()
    nu, delta, year = 15.0, 0.025, KEPLER_ORBITAL_PERIOD
    lines = [(nu, 1.5, 0.0)] + [(nu - delta + n / year, r, 1.0 + n) for n, r in ((-1, 0.01), (0, 0.03), (1, 0.01))]
    flux = sum(a * np.cos(2 * np.pi * f * t + p) for f, a, p in lines) + 0.03 * rng.standard_normal(t.size)
    delays = timedelays.measure_time_delays(t, flux, [nu], segment_length=SEG, t_ref=0.0)
    f = delta + 1 / year  # the beat of the n = -1 neighbour
    plain = timedelays.modulation_at(delays, f)["am_snr"].iloc[0]
    comb = timedelays.modulation_at(delays, f, comb=1 / year)["am_snr"].iloc[0]
    # the centre line (3x stronger) sits 3.9 resolution elements away, inside the plain noise window
    assert comb > 1.5 * plain and comb > 4.0, (plain, comb)


def ou_delays(rng, t, rms, tau_c):
    """Ornstein-Uhlenbeck phase wander [s] of stationary rms ``rms`` [s] and correlation time ``tau_c`` [d]."""
    x = np.empty(t.size)
    x[0] = rms * rng.standard_normal()
    rho = np.exp(-np.diff(t) / tau_c)
    kicks = rms * np.sqrt(1 - rho**2) * rng.standard_normal(t.size - 1)
    for i in range(1, t.size):
        x[i] = rho[i - 1] * x[i - 1] + kicks[i - 1]
    return x


def test_single_star_rate_at_the_default_null_fap_is_within_a_binomial_bound_of_it():
    # A seeded small calibration of single stars whose delays are not white: eight modes with formal
    # errors off by 0.5-1.5x, three wandering on their own (OU, rms 2-8 s, 30-200 d), one with a beat of
    # an unresolved partner (10 s at 0.002-0.1 c/d).  The default threshold is a false-alarm probability
    # against the star's own orbit-free curves: the singles flagged must not exceed it beyond chance
    # (binomial, 99.9 %), and nor may the FAPs below 0.02 (the tail that sets the rate).
    cfg = defaults()["detect"]
    rng = np.random.default_rng(2026)
    n, flagged, faps = 150, 0, []
    t = 55000 + SEG * np.arange(147) + 5.0
    for _ in range(n):
        formal = np.geomspace(2.0, 10.0, 8) * np.exp(0.2 * rng.standard_normal(8))
        tau = [s * rng.uniform(0.5, 1.5) * rng.standard_normal(t.size) for s in formal]
        for j in rng.choice(8, 3, replace=False):
            tau[j] = tau[j] + ou_delays(rng, t, rng.uniform(2.0, 8.0), rng.uniform(30.0, 200.0))
        j = rng.integers(8)
        tau[j] = tau[j] + 10.0 * np.sin(2 * np.pi * rng.uniform(0.002, 0.1) * t + rng.uniform(0, 2 * np.pi))
        frames = [pd.DataFrame({"mode": str(k), "time": t, "tau": tau[k], "tau_err": formal[k]}) for k in range(8)]
        mean, mean_err = timedelays.weighted_mean_delay(np.array(tau), np.array([np.full(t.size, s) for s in formal]),
                                                        axis=0)
        frames.append(pd.DataFrame({"mode": "mean", "time": t, "tau": mean, "tau_err": mean_err}))
        d = pd.concat(frames, ignore_index=True)
        d.attrs["segment_length"] = SEG
        row = detection.classify(timedelays.apply_noise_model(d))
        flagged += row["status"] != "not_detected"
        faps.append(row["fap_null"])
    faps = np.asarray(faps, dtype=float)
    assert np.isfinite(faps).all()
    assert flagged <= stats.binom.ppf(0.999, n, cfg["null_fap"]), flagged
    assert np.sum(faps < 0.02) <= stats.binom.ppf(0.999, n, 0.02), np.sort(faps)[:10]
