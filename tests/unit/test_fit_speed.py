"""The orbit fit's faster paths give the numbers of the plain ones (issue 18 item 2).

* the segment-mean model with each segment end's Kepler solution started from
  its neighbour's equals the model solved point by point from Danby's start;
* the likelihood from precomputed weights (no jitter) equals the general one;
* the least-squares start's exact Jacobian equals central differences of the model;
* the combined convergence diagnostics equal split R-hat, bulk and tail ESS
  one by one, and a production run is extended by what its ESS says is missing.
"""

import numpy as np
import pytest

from phasemod.fitting import likelihood, mcmc, start
from phasemod.fitting.likelihood import DelayData
from phasemod.seeding import target_rng


def _segments(rng, n=140, length=10.0):
    """Kepler-like segment times: contiguous 10-d windows with small gaps, some shortened."""
    t = 54950.0 + length * np.arange(n) + rng.uniform(-0.3, 0.3, n)
    seg = np.full(n, length) * np.where(rng.random(n) < 0.1, rng.uniform(0.3, 1.0, n), 1.0)
    return t, seg


def _orbits(rng, n):
    for k in range(n):
        porb = float(np.exp(rng.uniform(np.log(3.0), np.log(6000.0))))
        e = float(rng.uniform(0.9, 0.99) if k % 4 == 0 else rng.uniform(0.0, 0.9))
        asini, varpi = float(rng.uniform(5.0, 300.0)), float(rng.uniform(0, 2 * np.pi))
        yield porb, asini, e, varpi, 55000.0 + rng.uniform(0, porb)


def test_warm_started_model_equals_the_point_by_point_solution():
    rng = target_rng(0, "speed", "model")
    t, seg = _segments(rng)
    half = 0.5 * seg
    for order in (np.arange(t.size), rng.permutation(t.size)):  # time order and shuffled
        tt, hh = t[order], half[order]
        hh[::17] = 0.0  # instantaneous points break the chain of starts
        got = np.empty(t.size)
        for porb, asini, e, varpi, tp in _orbits(rng, 300):
            likelihood.orbit_model_kernel(tt, hh, porb, asini, e, varpi, tp, got)
            sq = np.sqrt(1 - e * e)
            ref = np.array([likelihood.segment_mean_point(tt[i], hh[i], porb, e, tp, sq)
                            for i in range(t.size)])
            want = -asini * (ref[:, 0] * np.sin(varpi) + ref[:, 1] * np.cos(varpi))
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * asini)


def test_segment_means_kernel_gives_the_model_and_its_partials():
    rng = target_rng(0, "speed", "partials")
    t, seg = _segments(rng, n=60)
    half = 0.5 * seg
    out, up, dn = np.empty((t.size, 8)), np.empty((t.size, 8)), np.empty((t.size, 8))
    for porb, asini, e, varpi, tp in _orbits(rng, 60):
        e = min(e, 0.95)
        likelihood.segment_means_kernel(t, half, porb, e, tp, True, out)
        model = np.empty(t.size)
        likelihood.orbit_model_kernel(t, half, porb, asini, e, varpi, tp, model)
        np.testing.assert_allclose(-asini * (out[:, 0] * np.sin(varpi) + out[:, 1] * np.cos(varpi)), model,
                                   rtol=0, atol=1e-10 * asini)
        h = 1e-6
        likelihood.segment_means_kernel(t, half, porb, e + h, tp, False, up)
        likelihood.segment_means_kernel(t, half, porb, e - h, tp, False, dn)
        np.testing.assert_allclose(out[:, 6:8], (up[:, :2] - dn[:, :2]) / (2 * h), rtol=1e-5, atol=1e-6)


def test_weighted_likelihood_equals_the_general_one():
    rng = target_rng(0, "speed", "weighted")
    t, seg = _segments(rng)
    err = rng.uniform(1.0, 8.0, t.size)
    tau = rng.normal(0.0, 30.0, t.size)
    w0, log_var0 = 1.0 / err**2, float(np.sum(np.log(err**2)))
    work, lin1, lin2 = np.empty(t.size), np.zeros(5), np.zeros(5)
    for k, (porb, asini, e, varpi, tp) in enumerate(_orbits(rng, 100)):
        scale, grad = float(np.exp(rng.uniform(-2, 2))), bool(k % 2)
        orb = (porb, asini, e, varpi, tp)
        a = likelihood.loglike_marginal_scaled_kernel(t, tau, err, 0.5 * seg, 55700.0, *orb, scale, 0.0, grad,
                                                      work, lin1)
        b = likelihood.loglike_marginal_weighted_kernel(t, tau, w0, log_var0, 0.5 * seg, 55700.0, *orb, scale, grad,
                                                        work, lin2)
        assert b == pytest.approx(a, rel=1e-11, abs=1e-9)
        np.testing.assert_allclose(lin2, lin1, rtol=1e-9, atol=1e-15)


def test_least_squares_jacobian_equals_central_differences():
    rng = target_rng(0, "speed", "jacobian")
    t, seg = _segments(rng)
    d = DelayData(t, np.zeros(t.size), np.ones(t.size), seg, 55650.0)
    n = d.n
    buf, model, jac = np.empty((n, 8)), np.empty(n), np.empty((n, 7))
    for porb, asini, e, varpi, tp in _orbits(rng, 80):
        e = min(e, 0.95)
        q = np.array([porb, asini, np.sqrt(e) * np.cos(varpi), np.sqrt(e) * np.sin(varpi),
                      rng.uniform(-3, 3), 2.0, 0.01])
        start.q_model_jac_kernel(q, d.time, d.half_window, d.t_ref, 0.99, buf, model, jac)
        np.testing.assert_allclose(model, start.q_model(q, d, 0.99), rtol=0, atol=1e-10 * asini)
        fd = np.empty_like(jac)
        for j in range(7):
            h = 1e-7 * abs(q[j]) if j < 2 else 1e-5 * max(abs(q[j]), 0.1)
            hi, lo = q.copy(), q.copy()
            hi[j] += h
            lo[j] -= h
            fd[:, j] = (start.q_model(hi, d, 0.99) - start.q_model(lo, d, 0.99)) / (2 * h)
        tol = 1e-4 * np.max(np.abs(fd), axis=0) + 1e-9  # per column: the differences' own error
        assert np.all(np.abs(jac - fd) <= tol), (porb, e, np.max(np.abs(jac - fd), axis=0) / tol)


def test_diagnose_equals_the_three_diagnostics():
    rng = target_rng(0, "speed", "diagnose")
    for k in range(40):
        m, n, rho = int(rng.integers(2, 6)), int(rng.integers(4, 2000)), float(rng.uniform(0, 0.99))
        x = np.zeros((m, n))
        x[:, 0] = rng.standard_normal(m)
        for i in range(1, n):
            x[:, i] = rho * x[:, i - 1] + rng.standard_normal(m)
        if k % 3 == 0:
            x = np.round(x, 1)  # ties, as rejected steps make
        got = mcmc.diagnose(x)
        want = (mcmc.split_rhat(x), mcmc.ess_bulk(x), mcmc.ess_tail(x))
        np.testing.assert_allclose(got, want, rtol=1e-12)


def test_extension_follows_the_ess():
    assert mcmc.extension_steps(2500, 200.0, 400, 2500) == 2500  # far short: at most n_steps more
    assert mcmc.extension_steps(2500, 300.0, 400, 2500) == int(np.ceil(1.1 * 2500 * 400 / 300)) - 2500
    assert mcmc.extension_steps(2500, 380.0, 400, 2500) == 500  # at least a fifth of n_steps
    assert mcmc.extension_steps(2500, 900.0, 400, 2500) == 500  # R-hat failed: the shortest extension
    assert mcmc.extension_steps(2500, np.nan, 400, 2500) == 2500


def test_average_ranks_equal_scipy():
    from scipy import stats

    rng = target_rng(0, "speed", "ranks")
    for k in range(60):
        x = rng.standard_normal(int(rng.integers(1, 3000)))
        if k % 2:
            x = np.round(x, int(rng.integers(0, 3)))  # many ties
        np.testing.assert_array_equal(mcmc.average_ranks(x), stats.rankdata(x, method="average"))
