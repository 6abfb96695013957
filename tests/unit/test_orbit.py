"""Orbit physics against independent references, identities and published numbers."""

import numpy as np
import pytest
from scipy import special

from phasemod import orbit
from phasemod.constants import C_LIGHT, DAY, MJUP_IN_MSUN

ECCENTRICITIES = [0.0, 1e-6, 0.05, 0.4, 0.8, 0.9, 0.95, 0.99]


def kepler_bisection_longdouble(mean_anom, e):
    """Reference solution of Kepler's equation: bisection in extended precision.

    E - e sin E - l is monotonic in E and E - l lies in [-e, e], so 120 halvings
    of [l - 1, l + 1] pin E down far below float64 resolution.
    """
    m = np.asarray(mean_anom, dtype=np.longdouble)
    e = np.longdouble(e)
    lo, hi = m - 1, m + 1
    for _ in range(120):
        mid = (lo + hi) / 2
        below = mid - e * np.sin(mid) - m < 0
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return (lo + hi) / 2


@pytest.mark.parametrize("e", ECCENTRICITIES)
def test_kepler_solver_matches_extended_precision_reference(e):
    rng = np.random.default_rng(1)
    mean_anom = np.concatenate(
        [
            rng.uniform(-np.pi, np.pi, 5000),
            np.linspace(-1e-3, 1e-3, 501),  # the hard region near periastron at high e
            rng.uniform(-200.0, 200.0, 1000),  # many orbits away from t_p
            [-np.pi, np.pi, 0.0],
        ]
    )
    ecc_anom = orbit.solve_kepler(mean_anom, e)
    reference = kepler_bisection_longdouble(mean_anom, e)
    assert np.max(np.abs(ecc_anom - reference)) < 1e-12


def test_kepler_solver_rejects_unbound_orbits():
    with pytest.raises(ValueError):
        orbit.solve_kepler(np.zeros(3), 1.0)
    with pytest.raises(ValueError):
        orbit.solve_kepler(np.zeros(3), -0.1)


def test_true_anomaly_satisfies_the_geometric_relations():
    e = 0.7
    ecc_anom = np.linspace(-3.0, 3.0, 101)
    f = orbit.true_anomaly(ecc_anom, e)
    # cos f = (cos E - e) / (1 - e cos E)
    np.testing.assert_allclose(np.cos(f), (np.cos(ecc_anom) - e) / (1 - e * np.cos(ecc_anom)), atol=1e-14)
    assert np.all(np.sign(f) == np.sign(ecc_anom))


@pytest.mark.parametrize("e", [0.0, 0.05, 0.4, 0.8])
@pytest.mark.parametrize("varpi", [0.3, 2.0, 5.0])
def test_series_of_eq8_equals_exact_time_delay(e, varpi):
    t = np.linspace(54950.0, 56450.0, 4001)
    exact = orbit.time_delay(t, 200.0, 200.0, e, varpi, 55001.3)
    series = orbit.time_delay_series(t, 200.0, 200.0, e, varpi, 55001.3, n_max=100)
    assert np.max(np.abs(series - exact)) / 200.0 < 1e-6


def test_eq3_in_its_own_form_with_the_true_anomaly():
    # tau = -asini (1 - e^2)/(1 + e cos f) sin(f + varpi), written out literally.
    t = np.linspace(0.0, 300.0, 777)
    porb, asini, e, varpi, tp = 87.0, 120.0, 0.6, 4.1, 13.0
    f = orbit.true_anomaly(orbit.solve_kepler(orbit.mean_anomaly(t, porb, tp), e), e)
    literal = -asini * (1 - e**2) / (1 + e * np.cos(f)) * np.sin(f + varpi)
    np.testing.assert_allclose(orbit.time_delay(t, porb, asini, e, varpi, tp), literal, atol=1e-10)


def test_fourier_coefficients_tend_to_a_single_sinusoid_for_circular_orbits():
    xi, vartheta = orbit.fourier_coefficients(0.0, 1.2, 10)
    assert xi[0] == pytest.approx(1.0)
    assert np.all(xi[1:] == 0)
    assert vartheta[0] == pytest.approx(1.2)


@pytest.mark.parametrize("varpi", [0.4, 2.0, 3.5, 5.5])
def test_fourier_phase_quadrants_follow_eq10(varpi):
    e, n = 0.5, np.arange(1, 6)
    _, vartheta = orbit.fourier_coefficients(e, varpi, 5)
    base = np.arctan(e / np.sqrt(1 - e**2) * special.jvp(n, n * e) / special.jv(n, n * e) * np.tan(varpi))
    if varpi < np.pi / 2:
        expected = base
    elif varpi < 3 * np.pi / 2:
        expected = base + np.pi
    else:
        expected = base + 2 * np.pi
    np.testing.assert_allclose(np.mod(vartheta, 2 * np.pi), np.mod(expected, 2 * np.pi), atol=1e-12)


@pytest.mark.parametrize("e", [0.05, 0.4, 0.8])
@pytest.mark.parametrize("segment_length", [10.0, 40.0, 100.0])
def test_eq12_equals_numerical_average_of_exact_delay(e, segment_length):
    porb, asini, varpi, tp = 200.0, 200.0, 5.0, 55010.0
    mids = np.linspace(55000.0, 55400.0, 23)
    offsets = np.linspace(-0.5, 0.5, 20001) * segment_length
    grid = mids[:, None] + offsets[None, :]
    exact = orbit.time_delay(grid.ravel(), porb, asini, e, varpi, tp).reshape(grid.shape)
    numeric = np.trapezoid(exact, offsets, axis=1) / segment_length
    smeared = orbit.time_delay_series(mids, porb, asini, e, varpi, tp, segment_length=segment_length)
    assert np.max(np.abs(smeared - numeric)) / asini < 2e-6
    # and the smearing is real: the instantaneous delay differs at this eta
    instant = orbit.time_delay(mids, porb, asini, e, varpi, tp)
    assert np.max(np.abs(instant - numeric)) > 100 * np.max(np.abs(smeared - numeric))


def test_radial_velocity_is_c_times_the_derivative_of_the_delay():
    porb, asini, e, varpi, tp = 33.0, 60.0, 0.55, 2.5, 7.0
    t = np.linspace(0.0, 70.0, 1401)
    h = 1e-4  # d
    dtau_dt = (orbit.time_delay(t + h, porb, asini, e, varpi, tp) - orbit.time_delay(t - h, porb, asini, e, varpi, tp)) / (
        2 * h * DAY
    )
    v = orbit.radial_velocity(t, porb, asini, e, varpi, tp)
    np.testing.assert_allclose(v, C_LIGHT * dtau_dt / 1e3, atol=2e-5)


def test_k1_is_half_the_peak_to_peak_velocity_and_matches_the_mass_function_form():
    porb, asini, e, varpi, tp = 15.33619, 43.22, 0.4539, 6.0187, 55782.242
    t = tp + np.linspace(0.0, porb, 200001)
    v = orbit.radial_velocity(t, porb, asini, e, varpi, tp, gamma=-12.0)
    k1 = orbit.semi_amplitude(porb, asini, e)
    assert (v.max() - v.min()) / 2 == pytest.approx(k1, rel=1e-6)
    assert np.mean(v) == pytest.approx(-12.0, abs=1e-2 * k1)  # gamma is the time average
    fm = orbit.mass_function(porb, asini)
    assert orbit.semi_amplitude_from_mass_function(fm, porb, e) == pytest.approx(k1, rel=1e-12)


def test_mass_function_hand_worked_value():
    # 4 pi^2 (c * 1 s)^3 / (G Msun (1 d)^2) = 1.0737e-3 Msun
    assert orbit.mass_function(1.0, 1.0) == pytest.approx(1.0737e-3, rel=1e-3)
    # scales as asini^3 / P^2
    assert orbit.mass_function(2.0, 3.0) == pytest.approx(orbit.mass_function(1.0, 1.0) * 27 / 4)


def test_published_kic6780873_and_kic10080943_derived_quantities():
    # Paper Table 3 (PM+RV): P = 9.1547 d, a1 sin i/c = 16.278 s -> f(M) = 0.0553, K1 = 38.77 km/s
    assert orbit.mass_function(9.1547, 16.278) == pytest.approx(0.0553, abs=0.0004)
    assert orbit.semi_amplitude(9.1547, 16.278, 0.0004) == pytest.approx(38.77, abs=0.06)
    # Paper Table 4 (PM+RV): f(M) = 0.3687 +- 0.0006, q = 0.960 +- 0.001
    assert orbit.mass_function(15.33619, 43.22) == pytest.approx(0.3687, abs=0.0006)
    assert orbit.mass_ratio(43.22, 45.02) == pytest.approx(0.960, abs=0.001)
    # Murphy et al. 2018: KIC 9651065 f(M) = 0.0909 Msun
    assert orbit.mass_function(272.43, 184.6) == pytest.approx(0.0909, abs=0.0005)


def test_minimum_companion_mass_published_examples():
    # 1.8 Msun primary, P = 1000 d, 5 s -> about 8 Jupiter masses (paper Fig limits)
    m2 = orbit.min_companion_mass(orbit.mass_function(1000.0, 5.0), 1.8)
    assert m2 / MJUP_IN_MSUN == pytest.approx(8.0, abs=0.3)
    # "0.07 Msun (75 MJup) detectable ... if the orbital period exceeds 300 d" at 20 s
    assert orbit.min_companion_mass(orbit.mass_function(300.0, 20.0), 1.8) == pytest.approx(0.07, abs=0.004)


def test_minimum_companion_mass_solves_the_cubic():
    rng = np.random.default_rng(5)
    fm = 10 ** rng.uniform(-10, 1, 500)
    m1 = rng.uniform(0.5, 3.0, 500)
    sin_i = rng.uniform(0.2, 1.0, 500)
    m2 = orbit.min_companion_mass(fm, m1, sin_i)
    np.testing.assert_allclose((m2 * sin_i) ** 3 / (m1 + m2) ** 2, fm, rtol=1e-10)
    assert np.all(m2 > 0)
    assert orbit.min_companion_mass(0.0, 1.8) == 0.0


def test_pb2_helpers_are_consistent_with_the_centre_of_mass():
    q = 0.9
    a1 = 100.0
    a2 = orbit.secondary_asini(a1, q)
    assert orbit.mass_ratio(a1, a2) == pytest.approx(q)
    # the two stars sit on opposite sides of the barycentre: tau2 = -tau1 / q
    t = np.linspace(0, 300, 301)
    tau1 = orbit.time_delay(t, 100.0, a1, 0.8, 1.0, 5.0)
    tau2 = orbit.time_delay(t, 100.0, a2, 0.8, orbit.secondary_varpi(1.0), 5.0)
    np.testing.assert_allclose(tau2, -tau1 / q, atol=1e-9)
    # Kepler's third law: m1 sin^3 i / m2 sin^3 i = 1/q
    m1s, m2s = orbit.minimum_masses(100.0, a1, a2, 0.8)
    assert m2s / m1s == pytest.approx(q)
    # and m2 sin^3 i reproduces the mass function of star 1
    assert (m2s**3 / (m1s + m2s) ** 2) == pytest.approx(orbit.mass_function(100.0, a1), rel=1e-10)


def test_periastron_phase_round_trip():
    tp = orbit.periastron_time(0.1699, 3017.1, 54953.0)
    assert orbit.periastron_phase(tp, 3017.1, 54953.0) == pytest.approx(0.1699)
    assert orbit.periastron_phase(tp + 5 * 3017.1, 3017.1, 54953.0) == pytest.approx(0.1699)


def test_mean_anomaly_wraps_without_losing_precision():
    # 10^5 orbits after t_p the wrapped mean anomaly is still exact to ~1e-9 rad
    porb = 0.7
    t = 1e5 * porb + np.array([0.0, porb / 4, -porb / 4])
    np.testing.assert_allclose(orbit.mean_anomaly(t, porb, 0.0), [0.0, np.pi / 2, -np.pi / 2], atol=1e-9)
