"""The fit's time-delay model and likelihood against independent references.

References: paper eq 12 as the Bessel series of phasemod.orbit (scipy Bessel
functions), the exact eq 3 averaged numerically over a segment, brute-force
integration of the likelihood, and weighted least squares.
"""

import numpy as np
import pandas as pd
import pytest
from scipy import integrate

from phasemod import orbit
from phasemod.fitting import likelihood
from phasemod.constants import KEPLER_LC_CADENCE
from phasemod.fitting.likelihood import DelayData

P, ASINI, VARPI, TP = 200.0, 200.0, 5.0, 55010.3
TIMES = np.linspace(54950.0, 56450.0, 151)


@pytest.mark.parametrize("e", [0.0, 0.05, 0.4, 0.8])
@pytest.mark.parametrize("dt", [10.0, 50.0, 87.0, 150.0])
def test_segment_mean_equals_eq12_bessel_series(e, dt):
    """The closed-form segment mean is eq 12 summed to all orders (no truncation)."""
    series = orbit.time_delay_series(TIMES, P, ASINI, e, VARPI, TP, n_max=600, segment_length=dt)
    exact = likelihood.segment_mean_delay(TIMES, P, ASINI, e, VARPI, TP, dt)
    np.testing.assert_allclose(exact, series, rtol=0, atol=1e-9)
    # ... and the smearing is real: it differs from the instantaneous delay
    assert np.max(np.abs(exact - orbit.time_delay(TIMES, P, ASINI, e, VARPI, TP))) > 0.5


@pytest.mark.parametrize("e", [0.0, 0.3, 0.9, 0.99])
def test_zero_length_is_the_instantaneous_eq3(e):
    t = np.concatenate([TIMES, TP + np.linspace(-0.05, 0.05, 101)])  # dense around periastron
    got = likelihood.segment_mean_delay(t, P, ASINI, e, VARPI, TP, 0.0)
    np.testing.assert_allclose(got, orbit.time_delay(t, P, ASINI, e, VARPI, TP), rtol=0, atol=1e-10)


@pytest.mark.parametrize("e", [0.2, 0.7, 0.95])
def test_segment_mean_equals_numerical_average_of_eq3(e):
    """Mean of the exact eq 3 over each window, by adaptive quadrature (e = 0.95: a sharp periastron)."""
    dt = 23.0
    centres = TP + np.array([-60.0, -dt / 2, -3.0, 0.0, 4.5, 81.0])
    got = likelihood.segment_mean_delay(centres, P, ASINI, e, VARPI, TP, dt)
    for c, g in zip(centres, got):
        value, _ = integrate.quad(lambda t: float(orbit.time_delay(t, P, ASINI, e, VARPI, TP)),
                                  c - dt / 2, c + dt / 2, points=[TP], epsabs=1e-11, epsrel=1e-13, limit=400)
        assert g == pytest.approx(value / dt, abs=1e-8)


def test_segment_mean_matches_the_real_kepler_sampling():
    """Averaging eq 3 over 30-min cadences inside a 10-d segment equals the continuous mean.

    The discrete mean of points spaced delta t differs from the continuous one by
    O((2 pi delta t / P)^2 / 12) of the amplitude: < 0.01 s for P = 20 d here.
    """
    porb, e, dt = 20.0, 0.5, 10.0
    edges = 55000.0 + dt * np.arange(8)
    for start in edges:
        stamps = start + KEPLER_LC_CADENCE * (np.arange(int(dt / KEPLER_LC_CADENCE)) + 0.5)
        discrete = orbit.time_delay(stamps, porb, 50.0, e, 1.0, 55003.0).mean()
        centre, length = stamps.mean(), stamps.size * KEPLER_LC_CADENCE
        model = likelihood.segment_mean_delay(centre, porb, 50.0, e, 1.0, 55003.0, length)
        assert model == pytest.approx(discrete, abs=0.01)


def test_per_point_segment_lengths_and_shapes():
    lengths = np.array([0.0, 10.0, 40.0])
    t = TIMES[:3]
    got = likelihood.segment_mean_delay(t, P, ASINI, 0.4, VARPI, TP, lengths)
    for k in range(3):
        one = likelihood.segment_mean_delay(t[k], P, ASINI, 0.4, VARPI, TP, lengths[k])
        assert got[k] == pytest.approx(float(one))
    grid = TIMES[:150].reshape(3, -1)
    assert likelihood.segment_mean_delay(grid, P, ASINI, 0.4, VARPI, TP, 10.0).shape == (3, 50)
    with pytest.raises(ValueError, match="eccentricity"):
        likelihood.segment_mean_delay(t, P, ASINI, 1.0, VARPI, TP, 10.0)
    with pytest.raises(ValueError, match="segment lengths"):
        likelihood.segment_mean_delay(t, P, ASINI, 0.1, VARPI, TP, -1.0)


def test_model_adds_offset_and_gradient_about_t_ref():
    base = likelihood.segment_mean_delay(TIMES, P, ASINI, 0.3, VARPI, TP, 10.0)
    full = likelihood.time_delay_model(TIMES, P, ASINI, 0.3, VARPI, TP, tau0=7.0, gradient=0.02,
                                       t_ref=55700.0, segment_length=10.0)
    np.testing.assert_allclose(full - base, 7.0 + 0.02 * (TIMES - 55700.0), atol=1e-10)


def _data(seed=3, n=40, sigma=8.0, jitter=0.0):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(54950, 56450, n))
    err = sigma * rng.uniform(0.7, 1.3, n)
    tau = likelihood.time_delay_model(t, P, ASINI, 0.3, VARPI, TP, 5.0, 0.01, 55700.0, 10.0)
    tau = tau + rng.normal(0, np.hypot(err, jitter))
    return DelayData(t, tau, err, 10.0, 55700.0)


def test_log_likelihood_is_the_gaussian_formula():
    d = _data()
    for jitter in (0.0, 6.0):
        model = likelihood.time_delay_model(d.time, 201.0, 190.0, 0.35, 4.9, TP + 3, 4.0, 0.012, d.t_ref,
                                            10.0)
        var = d.tau_err**2 + jitter**2
        expected = -0.5 * np.sum((d.tau - model) ** 2 / var + np.log(2 * np.pi * var))
        got = likelihood.log_likelihood(d, 201.0, 190.0, 0.35, 4.9, TP + 3, 4.0, 0.012, jitter)
        assert got == pytest.approx(expected, rel=1e-12)
        assert likelihood.chi2(d, 201.0, 190.0, 0.35, 4.9, TP + 3, 4.0, 0.012, jitter) == pytest.approx(
            np.sum((d.tau - model) ** 2 / var), rel=1e-12)


@pytest.mark.parametrize("scale", [0.3, 2.5])
def test_error_scale_multiplies_the_errors(scale):
    """Variance (k sigma_i)^2 + s^2: the Gaussian formula, and the same as errors k sigma_i with the jitter."""
    d = _data()
    orb = (201.0, 190.0, 0.35, 4.9, TP + 3)
    for jitter in (0.0, 6.0):
        model = likelihood.time_delay_model(d.time, *orb, 4.0, 0.012, d.t_ref, 10.0)
        var = (scale * d.tau_err) ** 2 + jitter**2
        expected = -0.5 * np.sum((d.tau - model) ** 2 / var + np.log(2 * np.pi * var))
        got = likelihood.log_likelihood(d, *orb, 4.0, 0.012, jitter, error_scale=scale)
        assert got == pytest.approx(expected, rel=1e-12)
        scaled = d.with_errors(scale * d.tau_err)
        assert got == pytest.approx(likelihood.log_likelihood(scaled, *orb, 4.0, 0.012, jitter), rel=1e-12)
        assert likelihood.log_likelihood_marginal(d, *orb, jitter=jitter, error_scale=scale) == pytest.approx(
            likelihood.log_likelihood_marginal(scaled, *orb, jitter=jitter), rel=1e-12)
        assert likelihood.chi2(d, *orb, 4.0, 0.012, jitter, error_scale=scale) == pytest.approx(
            np.sum((d.tau - model) ** 2 / var), rel=1e-12)
        m1, c1 = likelihood.linear_parameters(d, *orb, jitter=jitter, error_scale=scale)
        m2, c2 = likelihood.linear_parameters(scaled, *orb, jitter=jitter)
        np.testing.assert_allclose(m1, m2, rtol=1e-10)
        np.testing.assert_allclose(c1, c2, rtol=1e-10)


@pytest.mark.parametrize("jitter", [0.0, 5.0])
def test_marginal_likelihood_equals_brute_force_integral(jitter):
    """ln int int L dtau0 dgradient, by a 2-D quadrature around the peak."""
    d = _data(n=25)
    orb = (200.5, 195.0, 0.32, 5.05, TP + 1.0)
    mean, cov = likelihood.linear_parameters(d, *orb, jitter=jitter)
    sd = np.sqrt(np.diag(cov))
    peak = likelihood.log_likelihood(d, *orb, mean[0], mean[1], jitter)

    def integrand(g, t0):
        return np.exp(likelihood.log_likelihood(d, *orb, t0, g, jitter) - peak)

    value, _ = integrate.dblquad(integrand, mean[0] - 9 * sd[0], mean[0] + 9 * sd[0],
                                 mean[1] - 9 * sd[1], mean[1] + 9 * sd[1], epsabs=1e-12, epsrel=1e-10)
    expected = peak + np.log(value)
    assert likelihood.log_likelihood_marginal(d, *orb, jitter=jitter) == pytest.approx(expected, abs=1e-6)
    # tau0 only (gradient fixed at zero): a 1-D integral
    value1, _ = integrate.quad(lambda t0: np.exp(likelihood.log_likelihood(d, *orb, t0, 0.0, jitter) - peak),
                               mean[0] - 200, mean[0] + 200, epsabs=1e-14, limit=400)
    assert likelihood.log_likelihood_marginal(d, *orb, jitter=jitter, gradient=False) == pytest.approx(
        peak + np.log(value1), abs=1e-6)


def test_linear_parameters_are_the_weighted_least_squares_solution():
    d = _data()
    orb = (200.0, 200.0, 0.3, VARPI, TP)
    mean, cov = likelihood.linear_parameters(d, *orb)
    resid = d.tau - likelihood.segment_mean_delay(d.time, *orb, 10.0)
    design = np.column_stack([np.ones(d.n), d.time - d.t_ref]) / d.tau_err[:, None]
    coef, *_ = np.linalg.lstsq(design, resid / d.tau_err, rcond=None)
    np.testing.assert_allclose(mean, coef, rtol=1e-9)
    np.testing.assert_allclose(cov, np.linalg.inv(design.T @ design), rtol=1e-9)
    assert mean[0] == pytest.approx(5.0, abs=5 * np.sqrt(cov[0, 0]))  # the injected offset and drift
    assert mean[1] == pytest.approx(0.01, abs=5 * np.sqrt(cov[1, 1]))


def test_delay_data_from_a_measure_time_delays_table():
    n = 12
    t = 55000.0 + 10.0 * np.arange(n) + 5.0
    base = {"time": t, "segment_start": t - 5.0, "segment_end": t + 5.0, "n_points": np.full(n, 489)}
    base["n_points"][3] = 200  # a quarter end: only part of the segment holds data
    table = pd.concat([
        pd.DataFrame({"mode": "0", **base, "tau": np.arange(n) * 1.0, "tau_err": np.full(n, 9.0)}),
        pd.DataFrame({"mode": "mean", **base, "tau": np.arange(n) * 2.0, "tau_err": np.full(n, 3.0)}),
    ])
    table.attrs.update(t_ref=55050.0, segment_length=10.0)
    d = DelayData.from_table(table)
    np.testing.assert_allclose(d.tau, np.arange(n) * 2.0)
    assert d.t_ref == 55050.0
    assert d.segment_length[3] == pytest.approx(200 * KEPLER_LC_CADENCE)
    assert d.segment_length[0] == pytest.approx(489 * KEPLER_LC_CADENCE)  # 9.99 d: the points' extent
    assert DelayData.from_table(table, mode="0").tau_err[0] == 9.0
    assert np.all(DelayData.from_table(table, segment_length=0.0).segment_length == 0.0)
    plain = pd.DataFrame({"time": t, "tau": t * 0, "tau_err": t * 0 + 1})
    with pytest.raises(ValueError, match="segment length"):
        DelayData.from_table(plain)
    with pytest.raises(ValueError, match="lacks column"):
        DelayData.from_table(plain.drop(columns="tau_err"), segment_length=10)
    with pytest.raises(ValueError, match="tau_err must be positive"):
        DelayData(t, t, np.zeros(n), 10.0, 0.0)


def test_phase_bin_weighted_means_and_effective_window():
    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(54950, 56450, 300))
    err = rng.uniform(2, 4, t.size)
    tau = rng.normal(0, 10, t.size)
    d = DelayData(t, tau, err, 10.0, 55000.0)
    b = likelihood.phase_bin(d, 97.0, n_bins=20)
    assert b.n == 20 and b.meta["binned"]["porb"] == 97.0
    phase = np.mod((t - 55000.0) / 97.0, 1.0)
    sel = (phase >= 0.15) & (phase < 0.2)
    w = 1 / err[sel] ** 2
    k = int(np.argmin(np.abs(b.time - (55000.0 + 97.0 * np.sum(w * phase[sel]) / w.sum()))))
    assert b.tau[k] == pytest.approx(np.sum(w * tau[sel]) / w.sum())
    assert b.tau_err[k] == pytest.approx(1 / np.sqrt(w.sum()))
    # window: the segments' own 10 d plus the spread of the folded times inside the bin
    spread = np.sum(w * ((phase[sel] * 97.0 + 55000.0) - b.time[k]) ** 2) / w.sum()
    assert b.segment_length[k] == pytest.approx(np.sqrt(12 * (spread + 100.0 / 12)))
    assert 10.0 < b.segment_length[k] < 10.0 + 97.0 / 20
