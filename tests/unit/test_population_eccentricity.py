"""Eccentricity-dependent completeness (phasemod.population.eccentricity) against injected truths."""

import numpy as np
import pandas as pd
import pytest

from phasemod import detection, orbit
from phasemod.detection import completeness
from phasemod.population.eccentricity import EccentricCompleteness, first_harmonic, harmonic_scale
from phasemod.population.sensitivity import GridCompleteness, LimitCompleteness
from phasemod.population.config import PopulationConfig
from phasemod.population.draws import draw_catalogue
from phasemod.population.statistics import sample, total_fraction
from phasemod.population.synthetic import synthetic_survey, true_completeness, true_fraction

FAST = {"n_draws": 40, "n_sub": 4, "n_cosi": 12}
FIXED0 = {"distribution": "fixed", "value": 0.0}
UNIFORM08 = {"distribution": "uniform", "low": 0.0, "high": 0.8}


def test_first_harmonic_is_the_orbit_module_s_xi_1():
    varpi = np.linspace(0.0, 2 * np.pi, 8, endpoint=False) + np.pi / 8
    for e in (0.0, 0.37, 0.8):
        direct = orbit.fourier_coefficients(e, varpi, n_max=1)[0]
        np.testing.assert_allclose(first_harmonic(e), direct, rtol=2e-3)
    assert harmonic_scale(None) == 1.0 and harmonic_scale(FIXED0) == pytest.approx(1.0)
    assert 0.8 < harmonic_scale(UNIFORM08) < 0.9  # e uniform on 0-0.8 keeps ~85 per cent of the first harmonic


def test_the_circular_limit_becomes_the_first_harmonic_s_step():
    lim = LimitCompleteness(pd.DataFrame({"porb": [10.0, 1000.0], "asini_limit": [5.0, 5.0]}))
    f = EccentricCompleteness(lim)  # limits: circular orbits, no reference scale
    assert f.reference == 1.0
    xi = first_harmonic(0.8)
    for a in (4.9, 5.0 / xi.max() * 1.001, 5.0 / np.median(xi), 5.0 / xi.min() * 1.001):
        assert f(100.0, a, 0.8) == pytest.approx(np.mean(a * xi >= 5.0))
    assert f(100.0, 5.1, 0.0) == 1.0 and f(100.0, 4.9, 0.0) == 0.0


def test_an_e_averaged_synthetic_grid_gives_the_true_completeness_at_each_e():
    s = synthetic_survey(6, 0.0, seed=2)
    varpi = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    p, a = np.meshgrid(np.geomspace(30, 1000, 9), np.geomspace(1, 200, 25), indexing="ij")
    for target, thr in zip(s.truth["target"], s.truth["threshold"]):
        grid = GridCompleteness(s.completeness[s.completeness["target"] == target])
        f = EccentricCompleteness(grid, s.injected_eccentricity)
        for e in (0.0, 0.5, 0.9):
            xi = np.array([orbit.fourier_coefficients(e, v, n_max=1)[0][0] for v in varpi])
            truth = true_completeness(p[..., None], a[..., None] * xi, thr).mean(axis=-1)
            aware = np.abs(f(p, a, np.full(p.shape, e)) - truth)
            blind = np.abs(grid(p, a) - truth)  # the injections' e mixture, whatever the orbit's e
            assert aware.mean() < 0.02 and aware.max() < 0.08, (target, e, aware.mean(), aware.max())
            if e == 0.9:
                assert blind.mean() > 3 * aware.mean(), (blind.mean(), aware.mean())


@pytest.fixture(scope="module")
def single_star():
    rng = np.random.default_rng(1)
    t, err = detection.simulated_sampling(rng)
    d = pd.DataFrame({"time": t, "tau": err * rng.standard_normal(t.size), "tau_err": err})
    d.attrs["segment_length"] = 10.0
    return d, detection.classify(d, target="s1")


GRID = {"porb_min": 50.0, "porb_max": 500.0, "n_porb": 3, "n_per_cell": 60, "n_asini": 12,
        "asini_min_factor": 0.3, "asini_max_factor": 3.0}


def _injected(star, spec):
    d, row = star
    cells, _ = completeness.inject_and_recover(d, config={**GRID, "eccentricity": spec}, detection=row, target="s1")
    return cells


@pytest.mark.parametrize("injected", [FIXED0, UNIFORM08], ids=["circular", "uniform_0_0.8"])
def test_injections_at_high_e_are_predicted_from_the_injection_grid(single_star, injected):
    # The survey's own search on one star's delays: a grid of circular (or e ~ U(0, 0.8)) injections,
    # rescaled by the first harmonic, predicts what injections of e = 0.85 recover, to the binomial
    # error of the cells; the grid used as it is (no e) is wrong by several times that.
    base = GridCompleteness(_injected(single_star, injected))
    ecc = _injected(single_star, {"distribution": "fixed", "value": 0.85})
    measured = ecc["fraction"].to_numpy()
    aware = EccentricCompleteness(base, injected)(ecc["porb"], ecc["asini"], np.full(len(ecc), 0.85))
    blind = base(ecc["porb"], ecc["asini"])
    err = ecc["fraction_err"].mean()
    assert np.abs(aware - measured).mean() < 1.5 * err, (np.abs(aware - measured).mean(), err)
    assert np.abs(blind - measured).mean() > 3 * np.abs(aware - measured).mean()


def test_fractions_of_eccentric_companions_need_their_eccentricities():
    # Companions with e = 0.7-0.95 around targets whose injections drew e = 0-0.8: assuming the
    # companions' eccentricities recovers the binary fraction, assuming the injections' does not.
    s = synthetic_survey(1500, 0.5, seed=5, e_range=(0.7, 0.95), threshold_range=(5.0, 60.0))
    truth = true_fraction(s, 10, 3000, 0.08, 2.0)
    z = {}
    for label, assumed in (("aware", {"distribution": "uniform", "low": 0.7, "high": 0.95}), ("blind", None)):
        cfg = PopulationConfig.from_any({**FAST, "eccentricity": assumed})
        smp = sample(s.targets, s.candidates, s.completeness, s.limits, cfg,
                     injected_eccentricity=s.injected_eccentricity)
        draws, _ = draw_catalogue(smp.candidates, {}, cfg.n_draws, 1, prior=cfg.m2_prior, support=(0.0125, 2.0))
        medians = draws.groupby("target")[["porb", "m2"]].median().reset_index()
        tot = total_fraction(smp, cfg, draws, medians)
        err = tot["fraction_err_plus"] if tot["fraction"] < truth else tot["fraction_err_minus"]
        z[label] = (tot["fraction"] - truth) / err
    assert abs(z["aware"]) < 2.0, z
    assert z["blind"] < -2.5, z  # measured -3.4 sigma: the e-blind completeness is too high
