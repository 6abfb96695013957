"""The Metropolis-Hastings sampler against known posteriors, and its diagnostics.

Tolerances come from the Monte Carlo error: a mean is good to sd / sqrt(ESS),
so every comparison allows a few of those and would fail for a sampler that
draws from the wrong distribution.
"""

import numpy as np
import pytest
from scipy import optimize, special, stats

from phasemod.fitting import mcmc
from phasemod.seeding import target_rng

MEAN = np.array([1.0, -2.0])
COV = np.array([[1.0, 1.8], [1.8, 4.0]])  # correlation 0.9
PREC = np.linalg.inv(COV)


def gaussian(x):
    d = x - MEAN
    return -0.5 * np.einsum("ij,jk,ik->i", d, PREC, d)


def rng(purpose="test"):
    return target_rng(7, "mcmc-tests", purpose)


@pytest.fixture(scope="module")
def gauss_run():
    r = rng("gauss")
    x0 = MEAN + 3.0 * r.standard_normal((4, 2))
    return mcmc.sample(gaussian, x0, np.eye(2), r, n_steps=4000, n_burn=2000)


def test_correlated_gaussian_moments_and_quantiles(gauss_run):
    res = gauss_run
    assert res.converged and res.rhat_max < 1.01 and res.ess_min > 400
    flat = res.flat()
    sd = np.sqrt(np.diag(COV))
    ess = res.ess_bulk
    np.testing.assert_array_less(np.abs(flat.mean(axis=0) - MEAN), 4 * sd / np.sqrt(ess))
    emp = np.cov(flat.T)
    # variance of a variance estimate ~ 2 sd^4 / ESS; of a covariance ~ (1 + rho^2) sd1^2 sd2^2 / ESS
    assert abs(emp[0, 0] - 1.0) < 4 * np.sqrt(2 / ess[0])
    assert abs(emp[1, 1] - 4.0) < 4 * 4 * np.sqrt(2 / ess[1])
    assert abs(emp[0, 1] - 1.8) < 4 * 2 * np.sqrt(1.81 / ess.min())
    for q in (0.159, 0.5, 0.841):
        z = stats.norm.ppf(q)
        se = np.sqrt(q * (1 - q) / ess) / stats.norm.pdf(z) * sd  # quantile error via the density
        np.testing.assert_array_less(np.abs(np.quantile(flat, q, axis=0) - (MEAN + z * sd)), 4 * se)


def test_production_acceptance_is_in_the_paper_range(gauss_run):
    assert np.all((gauss_run.acceptance > 0.15) & (gauss_run.acceptance < 0.5))
    assert 0.15 <= gauss_run.pilot_acceptance[-1] <= 0.5
    # the adapted proposal has learnt the correlation of the target
    c = gauss_run.proposal_cov
    assert c[0, 1] / np.sqrt(c[0, 0] * c[1, 1]) == pytest.approx(0.9, abs=0.05)


def test_banana_target():
    """x ~ N(0, 1), y | x ~ N(x^2 - 1, 0.5^2): E y = 0, var y = 0.25 + 2 = 2.25."""

    def banana(z):
        x, y = z[:, 0], z[:, 1]
        return -0.5 * x**2 - 0.5 * ((y - (x**2 - 1.0)) / 0.5) ** 2

    r = rng("banana")
    res = mcmc.sample(banana, r.standard_normal((4, 2)), np.eye(2), r, n_steps=6000, n_burn=3000,
                      max_steps=30000)
    assert res.converged, res.message
    flat = res.flat()
    ess = res.ess_bulk
    assert abs(flat[:, 0].mean()) < 4 / np.sqrt(ess[0])
    assert abs(flat[:, 1].mean()) < 4 * 1.5 / np.sqrt(ess[1])
    assert flat[:, 0].std() == pytest.approx(1.0, abs=4 * np.sqrt(0.5 / ess[0]))
    assert flat[:, 1].var() == pytest.approx(2.25, rel=4 * np.sqrt(2 / ess[1]) * 1.5)
    for q in (0.159, 0.841):  # x-marginal quantiles are the normal ones
        se = np.sqrt(q * (1 - q) / ess[0]) / stats.norm.pdf(stats.norm.ppf(q))
        assert abs(np.quantile(flat[:, 0], q) - stats.norm.ppf(q)) < 4 * se


def test_bimodal_target_weights_and_quantiles():
    """0.3 N(-1.5, 0.6^2) + 0.7 N(1.5, 0.6^2): the chains must visit both modes in proportion."""
    w, mu, s = np.array([0.3, 0.7]), np.array([-1.5, 1.5]), 0.6

    def mixture(x):
        comps = np.log(w) + stats.norm.logpdf(x[:, :1], mu, s)
        return np.logaddexp(comps[:, 0], comps[:, 1])

    def cdf(v):
        return float(np.sum(w * stats.norm.cdf(v, mu, s)))

    r = rng("bimodal")
    res = mcmc.sample(mixture, r.normal(0, 2, (4, 1)), np.eye(1), r, n_steps=8000, n_burn=2000,
                      max_steps=40000)
    assert res.converged, res.message
    x = res.flat()[:, 0]
    ess = res.ess_min
    frac = np.mean(x > 0)
    assert frac == pytest.approx(cdf(np.inf) - cdf(0.0), abs=4 * np.sqrt(0.21 / ess))
    for q in (0.159, 0.5, 0.841):
        exact = optimize.brentq(lambda v: cdf(v) - q, -5, 5)
        dens = np.sum(w * stats.norm.pdf(exact, mu, s))
        assert abs(np.quantile(x, q) - exact) < 4 * np.sqrt(q * (1 - q) / ess) / dens


def test_rhat_and_ess_on_iid_and_autocorrelated_chains():
    r = rng("diag")
    iid = r.standard_normal((4, 2000))
    assert mcmc.split_rhat(iid) < 1.005
    assert mcmc.ess_bulk(iid) == pytest.approx(8000, rel=0.12)
    assert mcmc.ess_tail(iid) == pytest.approx(8000, rel=0.2)
    # AR(1) with phi = 0.9: integrated autocorrelation time (1 + phi) / (1 - phi) = 19
    phi, n = 0.9, 20000
    ar = np.empty((4, n))
    noise = r.standard_normal((4, n)) * np.sqrt(1 - phi**2)
    ar[:, 0] = r.standard_normal(4)
    for k in range(1, n):
        ar[:, k] = phi * ar[:, k - 1] + noise[:, k]
    assert mcmc.effective_sample_size(ar) == pytest.approx(4 * n / 19.0, rel=0.2)
    assert mcmc.split_rhat(ar) < 1.01
    # chains that disagree, or drift, are caught
    shifted = iid + np.array([0, 0, 0, 1.0])[:, None]
    assert mcmc.split_rhat(shifted) > 1.05
    drift = iid + np.linspace(0, 3, 2000)
    assert mcmc.split_rhat(drift) > 1.1  # split halves disagree even if chains agree
    stuck = np.vstack([iid[:3], np.zeros((1, 2000))])
    assert mcmc.split_rhat(stuck) > 1.01
    # a multi-chain ESS below the single-chain one when the chains disagree
    assert mcmc.ess_bulk(shifted) < 0.5 * mcmc.ess_bulk(iid)


def test_autocorrelation_of_ar1():
    r = rng("acf")
    phi, n = 0.7, 50000
    x = np.empty(n)
    x[0] = 0.0
    e = r.standard_normal(n)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + e[k]
    acf = mcmc.autocorrelation(x)
    np.testing.assert_allclose(acf[:5], phi ** np.arange(5), atol=0.02)


def test_reproducible_with_a_seed():
    def run(seed):
        r = target_rng(seed, "star", "mcmc")
        return mcmc.sample(gaussian, MEAN + r.standard_normal((3, 2)), np.eye(2), r, n_steps=500, n_burn=400,
                           ess_target=10, max_steps=500)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.chains, b.chains)
    np.testing.assert_array_equal(a.log_prob, b.log_prob)
    assert not np.array_equal(a.chains, c.chains)


def test_unconverged_run_is_flagged():
    """Two far-apart narrow modes with chains started in each: R-hat exposes it."""

    def two_modes(x):
        return np.logaddexp(-0.5 * ((x[:, 0] + 10) / 0.1) ** 2, -0.5 * ((x[:, 0] - 10) / 0.1) ** 2)

    r = rng("stuck")
    x0 = np.array([[-10.0], [10.0], [-10.0], [10.0]])
    res = mcmc.sample(two_modes, x0, np.eye(1) * 0.01, r, n_steps=500, n_burn=400, max_steps=1000,
                      restart_threshold=np.inf)
    assert not res.converged
    assert res.rhat_max > 1.5
    assert res.message.startswith("NOT converged")


def test_blobs_follow_the_accepted_states_and_derived_diagnostics():
    def with_blobs(x):
        return gaussian(x), np.column_stack([x[:, 0] ** 2, x[:, 1] * 3])

    r = rng("blobs")
    res = mcmc.sample(with_blobs, MEAN + r.standard_normal((4, 2)), COV, r, n_steps=1500, n_burn=1000,
                      derived=lambda ch: {"sum": ch[..., 0] + ch[..., 1]})
    np.testing.assert_allclose(res.blobs[..., 0], res.chains[..., 0] ** 2)
    np.testing.assert_allclose(res.blobs[..., 1], res.chains[..., 1] * 3)
    assert set(res.derived_rhat) == {"sum"} and res.derived_ess["sum"] > 100


def test_periodic_parameter_centred_for_diagnostics():
    """An angle that straddles 0 / 2 pi is a single mode once centred."""
    r = rng("angle")
    ang = np.mod(r.normal(0.0, 0.3, (4, 2000)), 2 * np.pi)  # half near 0, half near 2 pi
    raw = mcmc.split_rhat(ang)
    centred = mcmc.centre_periodic(ang[..., None], {0: 2 * np.pi})[..., 0]
    assert mcmc.split_rhat(centred) < 1.01
    assert np.std(centred) == pytest.approx(0.3, rel=0.05)
    assert np.std(ang) > 2.0 and raw >= 1.0


def test_mixture_proposal_is_still_exact():
    r = rng("mixture")
    res = mcmc.sample(gaussian, MEAN + r.standard_normal((4, 2)), np.eye(2), r, n_steps=4000, n_burn=2000,
                      mixture=((1.0, 0.8), (3.0, 0.1), (1 / 3, 0.1)))
    flat = res.flat()
    se = np.sqrt(np.diag(COV)) / np.sqrt(res.ess_bulk)
    np.testing.assert_array_less(np.abs(flat.mean(axis=0) - MEAN), 4 * se)
    assert np.var(flat[:, 1]) == pytest.approx(4.0, rel=4 * np.sqrt(2 / res.ess_bulk[1]))


def test_bad_start_is_an_error():
    with pytest.raises(ValueError, match="zero probability"):
        mcmc.sample(lambda x: np.where(x[:, 0] > 0, 0.0, -np.inf), np.array([[1.0], [-1.0]]), np.eye(1),
                    rng())


KAPPA, E_ARC, E_SD = 1.0, 0.5, 0.03


def arc(z):
    """Eccentricity vector (x, y) = sqrt(e) (cos w, sin w) on the unit disc, a third N(0, 1) parameter.

    With ``dx dy = de dw / 2`` the density in (e, w) is that in (x, y): e ~ N(0.5, 0.03) (its truncation
    at 0 and 1 is negligible), w ~ von Mises(0, kappa = 1): a crescent of nearly constant e, the shape of
    an eccentric orbit whose periastron the data place poorly.
    """
    x, y = z[:, 0], z[:, 1]
    e = x * x + y * y
    lp = -0.5 * ((e - E_ARC) / E_SD) ** 2 + KAPPA * np.cos(np.arctan2(y, x)) - 0.5 * z[:, 2] ** 2
    return np.where(e < 1.0, lp, -np.inf)


def arc_run(fraction):
    r = rng("arc")
    x0 = np.array([[0.7, 0.0, 0.0], [0.6, 0.3, 0.5], [0.6, -0.3, -0.5], [0.7, 0.1, 0.0]])
    return mcmc.sample(arc, x0, np.eye(3) * 0.01, r, n_steps=3000, n_burn=2000, max_steps=3000, ecc=(0, 1),
                       ecc_fraction=fraction)


def test_eccentricity_coordinates_round_trip():
    r = rng("ecc-coords")
    z = r.uniform(-0.7, 0.7, (50, 3))
    u = mcmc.to_eccentricity_coordinates(z, (0, 1))
    np.testing.assert_allclose(u[:, 0], z[:, 0] ** 2 + z[:, 1] ** 2)
    np.testing.assert_allclose(mcmc.from_eccentricity_coordinates(u, (0, 1)), z, atol=1e-14)
    np.testing.assert_array_equal(u[:, 2], z[:, 2])
    assert np.isnan(mcmc.from_eccentricity_coordinates(np.array([[-0.1, 0.3, 0.0]]), (0, 1))[0, :2]).all()


def test_eccentricity_moves_sample_an_arc_exactly_and_mix_where_cartesian_steps_crawl():
    res = arc_run(0.5)
    assert res.converged, res.message
    assert 0.15 < res.move_acceptance["ecc"] < 0.5
    flat = res.flat()
    e = flat[:, 0] ** 2 + flat[:, 1] ** 2
    w = np.arctan2(flat[:, 1], flat[:, 0])
    n = res.ess_min
    assert abs(e.mean() - E_ARC) < 4 * E_SD / np.sqrt(n)
    assert e.std() == pytest.approx(E_SD, rel=4 * np.sqrt(0.5 / n))
    mean_cos = special.i1(KAPPA) / special.i0(KAPPA)  # E cos w of the von Mises distribution
    assert abs(np.cos(w).mean() - mean_cos) < 4 * 0.7 / np.sqrt(n)
    assert stats.kstest(w, stats.vonmises(KAPPA).cdf).statistic < 1.63 / np.sqrt(n)  # 1 per cent level
    assert flat[:, 2].std() == pytest.approx(1.0, rel=4 * np.sqrt(0.5 / n))
    # the same run with Cartesian steps only has not mixed along the arc
    plain = arc_run(0.0)
    assert not plain.converged and plain.ess_bulk[:2].max() < 0.1 * res.ess_bulk[:2].min()


def test_a_run_close_to_its_targets_goes_on_past_max_steps():
    """A correlated Gaussian whose ESS at max_steps is half the target: extended only when allowed."""
    prec = np.linalg.inv(np.array([[1.0, 0.995], [0.995, 1.0]]))

    def narrow(x):
        return -0.5 * np.einsum("ij,jk,ik->i", x, prec, x)

    out = {}
    for factor in (1.0, 3.0):
        r = rng("extend")
        out[factor] = mcmc.sample(narrow, r.standard_normal((4, 2)), np.eye(2), r, n_steps=300, n_burn=200,
                                  n_pilot=1, max_steps=600, ess_target=400, max_readapt=0, max_extension=factor)
    assert not out[1.0].converged and out[1.0].chains.shape[1] == 600 and out[1.0].ess_min < 400
    long = out[3.0]
    assert long.converged and 600 < long.chains.shape[1] <= 1800 and "beyond max_steps" in long.message
    se = 1.0 / np.sqrt(long.ess_bulk)
    np.testing.assert_array_less(np.abs(long.flat().mean(axis=0)), 4 * se)


def test_a_stuck_run_is_not_extended():
    def two_modes(x):
        return np.logaddexp(-0.5 * ((x[:, 0] + 10) / 0.1) ** 2, -0.5 * ((x[:, 0] - 10) / 0.1) ** 2)

    r = rng("stuck")
    x0 = np.array([[-10.0], [10.0], [-10.0], [10.0]])
    res = mcmc.sample(two_modes, x0, np.eye(1) * 0.01, r, n_steps=500, n_burn=400, max_steps=1000,
                      restart_threshold=np.inf, max_extension=3.0)
    assert not res.converged and res.chains.shape[1] <= 1000


def test_needed_steps():
    assert mcmc.needed_steps(1000, 200.0, 400, 500) == 1200  # 1.1 x 2000 - 1000
    assert mcmc.needed_steps(1000, 440.0, 400, 500) == 100  # at least a fifth of n_steps (R-hat failed)
    assert mcmc.needed_steps(1000, 0.0, 400, 500) == np.inf
