"""Tests of the hare simulator (phasemod.simulate) against physics and injected truths."""

from __future__ import annotations

import json
import time as clock
import types
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from astropy.io import fits
from scipy import stats

from phasemod import orbit
from phasemod.constants import C_LIGHT, DAY, KEPLER_LC_CADENCE, KEPLER_ORBITAL_PERIOD
from phasemod.io.canonical import validate_lightcurve
from phasemod.seeding import target_rng
from phasemod.simulate import (
    KEPLER_NYQUIST,
    HareDistributions,
    StarSpec,
    draw_star_spec,
    hare_catalogue,
    hares,
    kepler_timestamps,
    low_frequency_signal,
    make_spectrum,
    orbit_time_delay,
    pulsation_signal,
    red_noise,
    simulate_star,
    spacecraft_times,
    typical_spectrum,
    write_hare_catalogue,
)

CAD = KEPLER_LC_CADENCE


# --------------------------------------------------------------------------
# Small reference tools written here, independent of the package
# --------------------------------------------------------------------------
def dft_amplitude(t, y, freqs):
    """Plain direct DFT amplitude spectrum: (2/N) |sum y exp(-2 pi i nu t)|."""
    t = t - t.mean()
    y = y - y.mean()
    return np.array([2.0 / t.size * abs(np.sum(y * np.exp(-2j * np.pi * f * t))) for f in freqs])


def segment_phases(t, y, freqs, t_ref, seg_days):
    """Least-squares phases of fixed-frequency sinusoids in consecutive segments.

    Returns segment mid-times (mean time of the points) and phases phi of
    A cos(2 pi nu (t - t_ref) + phi), one column per frequency.
    """
    edges = np.arange(t[0], t[-1] + seg_days, seg_days)
    mids, phases = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (t >= a) & (t < b)
        if sel.sum() < 0.8 * seg_days / CAD:  # skip segments cut by gaps
            continue
        x = t[sel] - t_ref
        cols = []
        for f in freqs:
            cols += [np.cos(2 * np.pi * f * x), np.sin(2 * np.pi * f * x)]
        coef, *_ = np.linalg.lstsq(np.column_stack(cols), y[sel], rcond=None)
        # a cos + b sin = A cos(w x + phi) with a = A cos phi, b = -A sin phi
        phases.append([np.arctan2(-coef[2 * k + 1], coef[2 * k]) for k in range(len(freqs))])
        mids.append(t[sel].mean())
    return np.array(mids), np.array(phases)


def delays_from_phases(phases, phi0, nu):
    """tau = -(phi - phi0) / (2 pi nu), wrapped, in seconds (DESIGN.md sign convention)."""
    dphi = np.angle(np.exp(1j * (phases - phi0)))
    return -dphi / (2 * np.pi * nu) * DAY


def fit_sinusoid(t, y, period):
    """Amplitude and residual rms of a least-squares sinusoid (plus line) of given period."""
    w = 2 * np.pi / period
    X = np.column_stack([np.ones_like(t), t - t.mean(), np.sin(w * t), np.cos(w * t)])
    c, *_ = np.linalg.lstsq(X, y, rcond=None)
    return np.hypot(c[2], c[3]), np.std(y - X @ c)


# --------------------------------------------------------------------------
# Time stamps
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def full_stamps():
    return kepler_timestamps()


def test_cadence_span_and_quarters(full_stamps):
    t, q = full_stamps
    assert np.all(np.diff(t) > 0)
    assert np.median(np.diff(t)) == pytest.approx(CAD, abs=1e-8)
    assert 1470.0 <= t[-1] - t[0] <= 1500.0
    assert set(np.unique(q)) == set(range(18))
    assert 60_000 < t.size < 72_000
    # Real mission start (Q0, BKJD 120.54) and Q1 start (BKJD 131.51), within the barycentric offset.
    assert t[0] == pytest.approx(54953.539, abs=0.001)
    assert t[q == 1][0] == pytest.approx(54833.0 + 131.512, abs=0.001)


def test_quarter_lengths_and_gaps(full_stamps):
    t, q = full_stamps
    lengths = {k: t[q == k][-1] - t[q == k][0] for k in range(18)}
    assert 8 < lengths[0] < 12 and 30 < lengths[1] < 36 and 29 < lengths[17] < 34
    assert all(60 < lengths[k] < 100 for k in range(2, 17))
    assert np.mean([lengths[k] for k in range(2, 17)]) == pytest.approx(90, abs=4)
    for k in range(17):  # a gap between every pair of quarters
        assert t[q == k + 1][0] - t[q == k][-1] > 0.5
    # Monthly downloads: two ~0.9-d gaps inside each ~90-d quarter, none inside Q1.
    for k in (3, 6, 14):
        gaps = np.diff(t[q == k])
        big = gaps[gaps > 10 * CAD]
        assert big.size == 2 and np.all((big > 0.7) & (big < 1.2))
    assert np.max(np.diff(t[q == 1])) < 1.5 * CAD
    # ... and a download gap roughly every month over the mission
    n_gaps = np.sum(np.diff(t) > 0.5)
    assert 40 <= n_gaps <= 60


def test_subset_of_quarters():
    t, q = kepler_timestamps([3, 1])
    assert set(np.unique(q)) == {1, 3}
    full_t, full_q = kepler_timestamps()
    np.testing.assert_array_equal(t, full_t[(full_q == 1) | (full_q == 3)])
    with pytest.raises(ValueError, match="0-17"):
        kepler_timestamps([18])


def test_barycentric_modulation_of_stamps():
    amp = 150.0
    t_sc, q = spacecraft_times()
    t, _ = kepler_timestamps(barycentric_amplitude=amp)
    # Spacecraft time is uniform: every cadence on one grid.
    n = np.round((t_sc - t_sc[0]) / CAD)
    assert np.max(np.abs(t_sc - t_sc[0] - n * CAD)) < 1e-8
    # BJD stamps minus that grid: a 372.5-d sinusoid of the chosen amplitude [s].
    offset = (t - t_sc[0] - n * CAD) * DAY
    a, rms = fit_sinusoid(t_sc, offset, KEPLER_ORBITAL_PERIOD)
    assert a == pytest.approx(amp, rel=1e-3) and rms < 1e-3
    assert fit_sinusoid(t_sc, offset, 300.0)[1] > 10.0  # another period does not fit
    # The spacing of consecutive stamps varies with the derivative: amplitude 2 pi A / P.
    d = np.diff(t)
    ok = np.diff(n) == 1
    a_spacing, _ = fit_sinusoid(t[1:][ok], (d[ok] - CAD) * DAY, KEPLER_ORBITAL_PERIOD)
    expected = CAD * 2 * np.pi * amp / KEPLER_ORBITAL_PERIOD  # seconds per cadence
    assert a_spacing == pytest.approx(expected, rel=0.01)
    # No correction: stamps are uniform.
    t0, _ = kepler_timestamps([1, 2], barycentric_amplitude=0.0)
    assert np.ptp(np.diff(t0)[np.diff(t0) < 1.5 * CAD]) < 1e-9


# --------------------------------------------------------------------------
# Spectra and noise
# --------------------------------------------------------------------------
def test_typical_spectrum_structure():
    rng = target_rng(5, "spec", "test")
    full = typical_spectrum(rng, n_modes=None, l_max=4)
    assert full["nu"].between(5, 44).all()
    assert set(full["l"]) == {0, 1, 2, 3, 4}
    assert (full["nu"] > KEPLER_NYQUIST).sum() >= 5
    # l = 2 modes cluster within 0.01-0.1 c/d of radial modes.
    radial = full.loc[full.l == 0, "nu"].to_numpy()
    l2 = full.loc[full.l == 2, "nu"].to_numpy()
    dist = np.min(np.abs(l2[:, None] - radial[None, :]), axis=1)
    assert np.mean((dist >= 0.01) & (dist <= 0.1)) > 0.8
    # Amplitudes fall with degree.
    mean_amp = full.groupby("l")["amp"].median()
    assert mean_amp[0] > mean_amp[2] > mean_amp[3] and mean_amp[1] > mean_amp[4]
    # l_max = 1 is a subset of the same star's modes (the crowding experiment).
    low = typical_spectrum(target_rng(5, "spec", "test"), n_modes=None, l_max=1)
    assert set(low["l"]) == {0, 1}
    assert set(np.round(low["nu"], 9)) <= set(np.round(full["nu"], 9))
    # n_modes keeps the strongest, with at least one above the Nyquist frequency.
    sel = typical_spectrum(target_rng(5, "spec", "test"), n_modes=8)
    assert len(sel) == 8 and (sel["nu"] > KEPLER_NYQUIST).any()
    r3 = make_spectrum("radial3", rng)
    assert len(r3) == 3 and np.min(np.diff(np.sort(r3["nu"]))) > 1.0


def test_white_noise_level():
    sigma = 0.5
    lc, _ = simulate_star(StarSpec(modes=[], noise_mmag=sigma, quarters=(1, 2, 3)), seed=2, target="noise")
    validate_lightcurve(lc)
    assert lc["flux"].std() == pytest.approx(sigma, rel=0.03)
    assert np.all(lc["flux_err"] == sigma)
    # White: neighbouring points uncorrelated.
    f = lc["flux"].to_numpy()
    assert abs(np.corrcoef(f[1:], f[:-1])[0, 1]) < 0.03


def test_red_noise_ar1():
    t, _ = kepler_timestamps([1, 2, 3])
    x = red_noise(np.random.default_rng(4), t, amplitude=0.8, timescale=0.5)
    assert x.std() == pytest.approx(0.8, rel=0.15)
    lag = np.round(0.5 / CAD).astype(int)  # one timescale apart
    r = np.corrcoef(x[lag:], x[:-lag])[0, 1]
    assert r == pytest.approx(np.exp(-lag * CAD / 0.5), abs=0.1)


def test_low_frequency_signal_stays_below_5_cd():
    t, _ = kepler_timestamps([1])
    y, comps = low_frequency_signal(np.random.default_rng(3), t, n_sinusoids=3, amplitude=2.0,
                                    nu_range=(0.1, 3.0))
    assert comps["nu"].between(0.1, 3.0).all()
    high = dft_amplitude(t, y, np.linspace(5.0, 24.0, 400))
    assert high.max() < 0.02 * comps["amp"].min()
    peaks = dft_amplitude(t, y, comps["nu"].to_numpy())
    np.testing.assert_allclose(peaks, comps["amp"], rtol=0.15)  # short data: neighbours leak a little


def test_dft_finds_injected_modes():
    modes = [(12.345, 3.0, 0.5), (17.9, 1.5, -1.0), (21.7, 0.8, 2.0)]
    lc, truth = simulate_star(StarSpec(modes=modes, noise_mmag=0.1, quarters=(1, 2)), seed=1, target="dft")
    t, y = lc["time"].to_numpy(), lc["flux"].to_numpy()
    for nu, amp, _ in modes:
        grid = np.arange(nu - 0.02, nu + 0.02, 1e-4)
        spec = dft_amplitude(t, y, grid)
        assert grid[np.argmax(spec)] == pytest.approx(nu, abs=1e-3)
        assert spec.max() == pytest.approx(amp, rel=0.01)
    assert truth["modes"][["nu", "amp"]].to_numpy().tolist() == [[m[0], m[1]] for m in modes]


def test_super_nyquist_peak_beats_its_alias():
    """Barycentric stamps make the true super-Nyquist peak higher than its alias."""
    nu = 31.2
    alias = 2 * KEPLER_NYQUIST - nu
    spec = StarSpec(modes=[(nu, 1.0, 0.0)], noise_mmag=0.0)
    lc, _ = simulate_star(spec, seed=0, target="sn")
    t, y = lc["time"].to_numpy(), lc["flux"].to_numpy()
    true_peak = dft_amplitude(t, y, [nu])[0]
    alias_peak = dft_amplitude(t, y, alias + np.arange(-2e-4, 2.1e-4, 2e-5)).max()
    assert true_peak == pytest.approx(1.0, rel=0.01)
    assert alias_peak < 0.95 * true_peak
    # Without the barycentric correction the two are indistinguishable.
    spec0 = StarSpec(modes=[(nu, 1.0, 0.0)], noise_mmag=0.0, barycentric_amplitude=0.0, quarters=(1, 2, 3))
    lc0, _ = simulate_star(spec0, seed=0, target="sn")
    t0, y0 = lc0["time"].to_numpy(), lc0["flux"].to_numpy()
    assert dft_amplitude(t0, y0, [alias])[0] == pytest.approx(dft_amplitude(t0, y0, [nu])[0], rel=1e-3)


# --------------------------------------------------------------------------
# Orbits: delays, exact vs series, PB2, RVs
# --------------------------------------------------------------------------
ORBIT = dict(porb=60.0, asini=100.0, e=0.3, varpi=1.0, phi_p=0.2)


def test_injected_delays_recovered_from_segment_phases():
    nu, phi0 = 15.0, 0.7
    spec = StarSpec(**ORBIT, modes=[(nu, 1.0, phi0)], noise_mmag=0.0, quarters=(1, 2, 3))
    lc, truth = simulate_star(spec, seed=0, target="td")
    t, y = lc["time"].to_numpy(), lc["flux"].to_numpy()
    mids, ph = segment_phases(t, y, [nu], spec.t_ref, seg_days=0.5)
    tau = delays_from_phases(ph[:, 0], phi0, nu)
    expected = orbit.time_delay(mids, 60.0, 100.0, 0.3, 1.0, truth["tp"])
    assert len(mids) > 250 and np.ptp(expected) > 150  # the orbit is well covered
    np.testing.assert_allclose(tau, expected, atol=0.2)  # seconds; sign errors would give ~200 s
    assert truth["tp"] == pytest.approx(spec.t_ref + 0.2 * 60.0)
    np.testing.assert_allclose(truth["tau1"], orbit.time_delay(t, 60.0, 100.0, 0.3, 1.0, truth["tp"]))


@pytest.mark.parametrize("e", [0.0, 0.5, 0.8])
def test_exact_and_series_injection_agree(e):
    params = dict(porb=25.0, asini=200.0, e=e, varpi=5.0, phi_p=0.4)
    t, _ = kepler_timestamps([1, 2])
    tp = 55000.0 + 0.4 * 25.0
    exact = orbit_time_delay(t, 25.0, 200.0, e, 5.0, tp, method="exact")
    series = orbit_time_delay(t, 25.0, 200.0, e, 5.0, tp, method="series", n_max=100)
    assert np.max(np.abs(series - exact)) < 1e-6 * 200.0
    modes = [(20.0, 2.0, 0.1), (33.0, 1.0, 1.0)]
    lc_e, _ = simulate_star(StarSpec(**params, modes=modes, noise_mmag=0, quarters=(1, 2)), 0, "s")
    lc_s, _ = simulate_star(StarSpec(**params, modes=modes, noise_mmag=0, quarters=(1, 2),
                                     tau_method="series"), 0, "s")
    # Phase error 2 pi nu dtau bounds the flux difference.
    bound = 2 * np.pi * 33.0 * 1e-6 * 200.0 / DAY * 3.0
    assert np.max(np.abs(lc_e["flux"] - lc_s["flux"])) < bound
    assert np.max(np.abs(lc_e["flux"])) > 1.0  # the signal is there


def test_pb2_delays_opposite_and_scaled():
    q = 0.8
    nu1, nu2 = 12.0, 17.3
    spec = StarSpec(**ORBIT, pulsators=2, q=q, modes=[(nu1, 2.0, 0.3)], modes2=[(nu2, 1.5, -0.7)],
                    noise_mmag=0.0, quarters=(1, 2, 3))
    lc, truth = simulate_star(spec, seed=0, target="pb2")
    t, y = lc["time"].to_numpy(), lc["flux"].to_numpy()
    mids, ph = segment_phases(t, y, [nu1, nu2], spec.t_ref, seg_days=1.0)
    tau1 = delays_from_phases(ph[:, 0], 0.3, nu1)
    tau2 = delays_from_phases(ph[:, 1], -0.7, nu2)
    assert np.corrcoef(tau1, tau2)[0, 1] < -0.99
    np.testing.assert_allclose(tau2, -tau1 / q, atol=0.5)
    expected2 = orbit.time_delay(mids, 60.0, 100.0 / q, 0.3, 1.0 + np.pi, truth["tp"])
    np.testing.assert_allclose(tau2, expected2, atol=0.5)
    assert truth["asini2"] == pytest.approx(125.0) and truth["varpi2"] == pytest.approx(1.0 + np.pi)
    np.testing.assert_allclose(truth["tau2"], -truth["tau1"] / q, atol=1e-9)
    assert sorted(truth["modes"]["star"]) == [1, 2]


def test_rv_epochs_are_derivative_of_delays():
    q = 0.9
    spec = StarSpec(**ORBIT, pulsators=2, q=q, modes=[(12.0, 1.0, 0.0)], modes2=[(17.0, 1.0, 0.0)],
                    noise_mmag=0.0, quarters=(1, 2), n_rv=30, n_rv2=20, rv_err=0.0)
    _, truth = simulate_star(spec, seed=0, target="rv")
    tp = truth["tp"]
    for key, asini, varpi, n in (("rv1", 100.0, 1.0, 30), ("rv2", 100.0 / q, 1.0 + np.pi, 20)):
        rv = truth[key]
        assert list(rv.columns) == ["time", "rv", "rv_err"] and len(rv) == n
        np.testing.assert_allclose(rv["rv"], orbit.radial_velocity(rv["time"], 60.0, asini, 0.3, varpi, tp))
        h = 1e-3  # d; c dtau/dt by central differences of the injected delay, in km/s
        dtau = orbit_time_delay(rv["time"] + h, 60.0, asini, 0.3, varpi, tp) - orbit_time_delay(
            rv["time"] - h, 60.0, asini, 0.3, varpi, tp)
        np.testing.assert_allclose(rv["rv"], C_LIGHT * dtau / (2 * h * DAY) / 1e3, atol=1e-3)
        assert np.ptp(rv["rv"]) > 30  # K1 ~ 38 km/s: a real signal
    # With errors, the RVs scatter by rv_err about the orbit.
    noisy = StarSpec(**ORBIT, modes=[(12.0, 1.0, 0.0)], quarters=(1,), n_rv=400, rv_err=2.0)
    _, tr = simulate_star(noisy, seed=3, target="rv")
    resid = tr["rv1"]["rv"] - orbit.radial_velocity(tr["rv1"]["time"], 60.0, 100.0, 0.3, 1.0, tr["tp"])
    assert resid.std() == pytest.approx(2.0, rel=0.15) and np.all(tr["rv1"]["rv_err"] == 2.0)


def test_single_star_has_no_delays():
    spec = StarSpec(porb=None, modes=[(14.0, 1.0, 0.0)], noise_mmag=0, quarters=(1,))
    lc, truth = simulate_star(spec, 0, "s")
    assert not truth["is_binary"] and np.isnan(truth["porb"]) and np.all(truth["tau1"] == 0)
    _, truth0 = simulate_star(StarSpec(porb=50.0, asini=0.0, modes=[(14.0, 1.0, 0.0)], quarters=(1,)), 0, "s")
    assert not truth0["is_binary"]


# --------------------------------------------------------------------------
# Reproducibility, the friendly API, speed
# --------------------------------------------------------------------------
def test_same_seed_same_output_and_provenance():
    spec = dict(**ORBIT, noise_mmag=0.3, n_modes=6, quarters=(1,), pulsators=2, q=0.9, red_noise_mmag=0.1,
                lowfreq_n=2, lowfreq_mmag=0.5, n_rv=3)
    lc_a, tr_a = simulate_star(spec, seed=7, target="KIC1")
    lc_b, tr_b = simulate_star(spec, seed=7, target="KIC1")
    pd.testing.assert_frame_equal(lc_a, lc_b)
    pd.testing.assert_frame_equal(tr_a["modes"], tr_b["modes"])
    pd.testing.assert_frame_equal(tr_a["rv1"], tr_b["rv1"])
    lc_c, tr_c = simulate_star(spec, seed=8, target="KIC1")
    lc_d, tr_d = simulate_star(spec, seed=7, target="KIC2")
    for lc, tr in ((lc_c, tr_c), (lc_d, tr_d)):
        assert not np.allclose(lc["flux"], lc_a["flux"])
        assert not np.allclose(tr["modes"]["nu"], tr_a["modes"]["nu"])
    prov = lc_a.attrs["provenance"]
    assert prov["seed"] == 7 and prov["target"] == "KIC1" and prov["simulator_version"]
    assert prov["parameters"]["porb"] == 60.0 and prov["parameters"]["quarters"] == [1]
    json.dumps(prov)  # serialisable
    # Changing the noise level does not change the modes (separate random streams).
    _, tr_e = simulate_star({**spec, "noise_mmag": 1.0}, seed=7, target="KIC1")
    pd.testing.assert_frame_equal(tr_e["modes"], tr_a["modes"])


def test_star_spec_validation():
    with pytest.raises(ValueError, match="eccentricity"):
        StarSpec(porb=10.0, asini=10.0, e=1.2)
    with pytest.raises(ValueError, match="unknown parameters"):
        StarSpec.from_dict({"porb": 10.0, "periood": 3})
    spec = StarSpec.from_dict({"porb": float("nan"), "asini": 5.0, "quarters": "1-3", "target": "x"},
                              ignore_unknown=True)
    assert spec.porb is None and spec.quarters == (1, 2, 3) and not spec.is_binary


def test_synthesis_speed(full_stamps):
    t, _ = full_stamps
    modes = typical_spectrum(np.random.default_rng(0), n_modes=12)
    tau = orbit_time_delay(t, 100.0, 100.0, 0.5, 1.0, 55000.0)
    start = clock.perf_counter()
    pulsation_signal(t, modes, tau)
    assert clock.perf_counter() - start < 1.0  # typically ~0.03 s


# --------------------------------------------------------------------------
# Hare catalogues
# --------------------------------------------------------------------------
def test_catalogue_draws_from_distributions():
    dists = HareDistributions(porb_range=(10.0, 1000.0), asini_range=(5.0, 50.0), e_range=(0.0, 0.5),
                              fraction_single=0.2, fraction_pb2=0.25, q_range=(0.7, 0.9))
    n = 400
    table = hare_catalogue(n, seed=3, distributions=dists)
    assert len(table) == n and table["target"].is_unique
    binary = table[table["is_binary"]]
    single = table[~table["is_binary"]]
    pb2 = table[table["pulsators"] == 2]
    for frac, part in ((0.2, single), (0.25, pb2)):
        assert abs(len(part) / n - frac) < 4 * np.sqrt(frac * (1 - frac) / n)
    assert single["porb"].isna().all() and (single["asini"] == 0).all()
    logp = (np.log10(binary["porb"]) - 1.0) / 2.0  # log-uniform on [10, 1000] -> U(0, 1)
    assert stats.kstest(logp, "uniform").pvalue > 1e-3
    assert stats.kstest(binary["e"] / 0.5, "uniform").pvalue > 1e-3
    assert stats.kstest(binary["varpi"] / (2 * np.pi), "uniform").pvalue > 1e-3
    assert stats.kstest(binary["phi_p"], "uniform").pvalue > 1e-3
    assert binary["asini"].between(5.0, 50.0).all()
    assert pb2["q"].between(0.7, 0.9).all()
    np.testing.assert_allclose(pb2["asini2"], pb2["asini"] / pb2["q"])
    np.testing.assert_allclose(binary["tp"], binary["t_ref"] + binary["phi_p"] * binary["porb"])
    assert table["noise_mmag"].between(0.02, 2.0).all()
    # Reproducible from the seed; another seed differs.
    pd.testing.assert_frame_equal(table, hare_catalogue(n, seed=3, distributions=dists))
    assert not np.allclose(table["noise_mmag"], hare_catalogue(n, seed=4, distributions=dists)["noise_mmag"])


def test_fixing_a_parameter_keeps_the_other_draws():
    free = draw_star_spec(1, "hare0007")
    row = {"porb": 123.0, "noise_mmag": float("nan"), "source": "simulate"}  # a targets-table row
    fixed = draw_star_spec(1, "hare0007", fixed=row)
    assert fixed.porb == 123.0 and fixed.noise_mmag == free.noise_mmag and fixed.e == free.e
    # A system drawn as single becomes a binary when an orbital element is fixed.
    dists = HareDistributions(fraction_single=1.0, fraction_pb2=0.0)
    assert not draw_star_spec(1, "x", dists).is_binary
    made = draw_star_spec(1, "x", dists, fixed={"porb": 50.0})
    assert made.is_binary and made.porb == 50.0 and made.asini > 0
    assert not draw_star_spec(1, "hare0007", fixed={"asini": 0.0}).is_binary


def test_catalogue_writer_with_stub_writers(tmp_path, monkeypatch):
    """The catalogue's own files (truth, modes, targets, RVs), with stand-in light-curve writers."""
    calls = []

    def write_text_lightcurve(lc, path, time_format="bjd-2400000", flux_type="mmag"):
        validate_lightcurve(lc)
        calls.append(("text", time_format, flux_type, len(lc)))
        lc.to_csv(path, index=False)
        return path

    def write_kepler_fits(lc, directory, kic, **kwargs):
        calls.append(("fits", kic, sorted(set(lc["quarter"]))))
        directory.mkdir(parents=True, exist_ok=True)
        files = [directory / f"kplr{kic:09d}-q{q}_llc.fits" for q in sorted(set(lc["quarter"]))]
        for f in files:
            f.write_bytes(b"")
        return files

    stub = types.SimpleNamespace(write_text_lightcurve=write_text_lightcurve,
                                 write_kepler_fits=write_kepler_fits)
    monkeypatch.setattr(hares, "writers", stub)  # the module write_hare_catalogue writes through
    dists = {"quarters": (1,), "n_rv": 4, "fraction_pb2": 0.5, "fraction_single": 0.2}
    table = write_hare_catalogue(tmp_path / "text", n=4, seed=11, distributions=dists)
    truth = pd.read_parquet(tmp_path / "text" / "truth.parquet")
    pd.testing.assert_frame_equal(truth, table, check_dtype=False)
    drawn = hare_catalogue(4, seed=11, distributions=dists)
    np.testing.assert_allclose(truth["porb"], drawn["porb"])  # same systems as the drawn table
    assert [c[0] for c in calls] == ["text"] * 4 and calls[0][1:3] == ("bjd-2400000", "mmag")
    assert (truth["n_points"] == [c[3] for c in calls]).all()
    lc = pd.read_csv(truth["path"][0])
    assert set(lc["quarter"]) == {1}
    targets = pd.read_csv(tmp_path / "text" / "targets.csv", keep_default_na=False)
    assert list(targets["target"]) == list(truth["target"]) and set(targets["source"]) == {"file"}
    for row, rv_path in zip(truth.itertuples(), targets["rv_path"]):
        rv = pd.read_csv(rv_path, header=None, names=["time", "rv", "err"])
        assert len(rv) == 4 and np.all(rv["err"] == 1.0)
        if row.is_binary:
            model = orbit.radial_velocity(rv["time"], row.porb, row.asini, row.e, row.varpi, row.tp)
            assert np.std(rv["rv"] - model) < 3.0
    modes = pd.read_parquet(tmp_path / "text" / "modes.parquet")
    assert set(modes["target"]) == set(truth["target"])
    assert (modes.groupby("target").size() == truth.set_index("target")["n_modes"] + truth.set_index(
        "target")["n_modes2"]).all()
    calls.clear()
    fits_truth = write_hare_catalogue(tmp_path / "fits", n=2, seed=11, distributions=dists, lc_format="fits")
    assert [c[1] for c in calls] == [100_000_001, 100_000_002]
    assert fits_truth["path"].str.endswith("_llc.fits").all()


def test_write_hare_catalogue(tmp_path):
    dists = {"quarters": (1,), "n_rv": 4, "fraction_pb2": 0.5, "fraction_single": 0.0}
    table = write_hare_catalogue(tmp_path, n=3, seed=11, distributions=dists)
    truth = pd.read_parquet(tmp_path / "truth.parquet")
    pd.testing.assert_frame_equal(truth, table.reset_index(drop=True), check_dtype=False)
    meta = json.loads(pq.read_schema(tmp_path / "truth.parquet").metadata[b"phasemod"])
    assert meta["seed"] == 11
    expected = hare_catalogue(3, seed=11, distributions=dists)
    np.testing.assert_allclose(truth["porb"], expected["porb"])
    for path in truth["path"]:
        assert all(p and Path(p).exists() for p in path.split(";"))
    targets = pd.read_csv(tmp_path / "targets.csv")
    assert list(targets["target"]) == list(truth["target"])
    modes = pd.read_parquet(tmp_path / "modes.parquet")
    assert set(modes["target"]) == set(truth["target"])
    rv = pd.read_csv(targets["rv_path"][0], header=None)
    assert rv.shape == (4, 3)
    fits_table = write_hare_catalogue(tmp_path / "fits", n=1, seed=11, distributions=dists, lc_format="fits")
    with fits.open(fits_table["path"][0]) as hdul:
        assert hdul[0].header["KEPLERID"] == 100_000_001 and hdul[0].header["QUARTER"] == 1
        bkjd = hdul[1].data["TIME"]
    lc, _ = simulate_star(draw_star_spec(11, "hare0001", dists), 11, "hare0001")
    np.testing.assert_allclose(bkjd, lc["time"] - 54833.0, atol=1e-7)
