"""The jointly inferred binary fractions (phasemod.population.joint, issue 19).

Known answers: with one bin and exact detections the Gibbs sampler must give
the analytic posterior ``p(f) ∝ f^d (1 - f C)^(N - d)``; candidates that are
ambiguous between two bins go where the precise ones say the population is;
and a synthetic survey with no companion below 0.08 Msun must not find brown
dwarfs, which the bin-by-bin estimate (with its fixed isotropic m2 prior) does.
"""

import numpy as np

from phasemod.population.fraction import FRACTION_GRID, fraction_posterior
from phasemod.population.joint import bin_weights, joint_fraction_samples, summarise_samples
from phasemod.population.statistics import bin_prior_mass, population_tables
from phasemod.population.synthetic import synthetic_survey, true_fraction

FAST = {"n_sub": 4, "n_cosi": 12, "n_draws": 40}


def test_one_bin_with_exact_detections_is_the_analytic_posterior():
    n, d, c = 400, 60, 0.6
    completeness = np.full((n, 1), c)
    detected = np.arange(n) < d
    weights = detected[:, None].astype(float)
    s = joint_fraction_samples(completeness, weights, detected, np.random.default_rng(1), n_samples=20000)[:, 0]
    density = fraction_posterior(np.full(n, c), detected)  # the analytic binomial posterior on a grid
    step = FRACTION_GRID[1] - FRACTION_GRID[0]
    mean = float((FRACTION_GRID * density).sum() * step)
    sd = float(np.sqrt(((FRACTION_GRID - mean) ** 2 * density).sum() * step))
    assert abs(s.mean() - mean) < 0.05 * sd  # Monte Carlo error ~0.02 sd for 20000 well-mixed sweeps
    assert abs(s.std() - sd) < 0.05 * sd
    assert abs(mean - d / n / c) < 0.5 * sd  # and both sit where d / (N C) says


def test_ambiguous_candidates_go_where_the_population_is():
    # 300 targets, completeness 1: 60 companions measured in bin 2, 30 that could be in either bin
    # (equal weights).  Bin 1 has no precise member, so the joint posterior puts it near zero,
    # f1 / (f1 + f2) ~ Beta(1, 61); counting each ambiguous one half in each bin would give 15 / 300.
    n = 300
    w = np.zeros((n, 2))
    w[:60, 1] = 1.0
    w[60:90] = 1.0
    detected = np.arange(n) < 90
    s = joint_fraction_samples(np.ones((n, 2)), w, detected, np.random.default_rng(2), n_samples=8000)
    assert np.percentile(s[:, 0], 95) < 0.02 < 15 / n
    assert abs(np.median(s.sum(axis=1)) - 90 / n) < 0.03  # the total is what was found


def test_bin_weights_are_shares_over_prior_mass():
    edges = [0.01, 0.1, 1.0]
    prior = bin_prior_mass(edges, log=True)
    np.testing.assert_allclose(prior, [0.5, 0.5])
    values = np.array([0.05, 0.05, 0.5, 5.0])  # the last draw is outside every bin
    w = bin_weights(values, np.zeros(4, int), 1, edges, prior, n_draws=4)
    np.testing.assert_allclose(w, [[2 / 4 / 0.5, 1 / 4 / 0.5]])
    assert summarise_samples(np.linspace(0, 1, 1001))["fraction"] == 0.5


def test_a_survey_without_brown_dwarfs_finds_none_jointly():
    # companions of 0.08-2 Msun only, analysed in the default bins from 0.0125 Msun: unknown
    # inclinations put part of each low-f(M) candidate below 0.08 Msun in the bin-by-bin estimate
    s = synthetic_survey(1000, 0.5, seed=3, m2_range=(0.08, 2.0))
    mass = population_tables(s.targets, s.candidates, s.completeness, s.limits, FAST, seed=5)["fraction_mass"][0]
    assert list(mass["kind"]) == ["corrected"] * 5 + ["joint"] * 5
    per_bin, joint = mass.iloc[:5].reset_index(drop=True), mass.iloc[5:].reset_index(drop=True)
    assert per_bin.loc[0, "m2_hi"] == 0.08 and true_fraction(s, 10.0, 3000.0, 0.0125, 0.08) == 0
    assert per_bin.loc[0, "fraction"] > 2.5 * per_bin.loc[0, "fraction_err_minus"]  # the bias being fixed
    assert joint.loc[0, "fraction"] < 2.0 * joint.loc[0, "fraction_err_minus"]
    assert joint.loc[0, "fraction"] < 0.5 * per_bin.loc[0, "fraction"]
    for r in joint.iloc[1:].itertuples():  # the stellar bins hold their truth
        truth = true_fraction(s, r.porb_lo, r.porb_hi, r.m2_lo, r.m2_hi)
        err = r.fraction_err_minus if r.fraction > truth else r.fraction_err_plus
        assert abs(r.fraction - truth) < 3 * err, (r, truth)
    # the total over the stellar bins is the survey's
    total = joint["fraction"].iloc[1:].sum()
    assert abs(total - true_fraction(s, 10.0, 3000.0, 0.08, 2.0)) < 0.06
