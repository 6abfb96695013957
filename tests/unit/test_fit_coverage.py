"""Error bars that cover the truth when the delays' errors are off (issue 15 item 2).

The time-delay stage's errors can be too large as well as too small for a
star (measured on realistic simulated stars: docs/performance/fitting.md).
The fit's error scale k (``error_scale=True``: errors ``sqrt(k^2 sigma^2 +
s^2)``, ln k uniform) must recover a known scale and give posteriors whose
central intervals hold the truth as often as they claim.

The curves are eq 12 (the scipy-Bessel series of
:func:`phasemod.simulate.delays.delay_curve`) with seeded Gaussian noise of
rms ``k sigma`` while ``tau_err`` says ``sigma``.  The coverage test samples
each posterior with the survey's engine (:func:`phasemod.fitting.engine.sample_posterior`)
from the least-squares orbit found from the truth, skipping the period
search (the expensive part of a fit, tested elsewhere), on short chains.
"""

import numpy as np
import pytest

from phasemod import fitting, orbit
from phasemod.config import defaults
from phasemod.fitting.engine import sample_posterior
from phasemod.fitting.likelihood import DelayData
from phasemod.fitting.problem import OrbitProblem, orbit_from_sampled
from phasemod.fitting.start import least_squares, noise_start, orbit_start
from phasemod.seeding import target_rng
from phasemod.simulate.delays import delay_curve
from phasemod.validation.scoring import pull

M1 = defaults()["m1"]
ELEMENTS = ("porb", "asini", "e", "mass_function")


def _orbit_draw(rng):
    return {"porb": float(np.exp(rng.uniform(np.log(40.0), np.log(500.0)))), "asini": rng.uniform(40.0, 150.0),
            "e": rng.uniform(0.1, 0.6), "varpi": rng.uniform(0, 2 * np.pi), "phi_p": rng.uniform(0, 1)}


def _cheap_fit(table, truth, seed, error_scale=True, n_steps=500):
    """The survey's posterior (marginal tau0 and gradient, uniform priors) sampled from the true orbit's least squares."""
    d = DelayData.from_table(table)
    data = DelayData(d.time, d.tau, d.tau_err, d.segment_length, float(np.mean(d.time)))
    prob = OrbitProblem(data, 2.0 * 20.0, 4.0 * data.span, 20.0 * np.ptp(data.tau), 0.99, 10.0 * np.std(data.tau),
                        False, True, True, None, error_scale=error_scale, asini_prior=defaults("fit")["asini_prior"])
    tp = table.attrs["t_ref"] + truth["phi_p"] * truth["porb"]
    r = np.sqrt(truth["e"])
    psi = truth["varpi"] - 2 * np.pi * (tp - data.t_ref) / truth["porb"]
    q0 = [truth["porb"], truth["asini"], r * np.cos(truth["varpi"]), r * np.sin(truth["varpi"]), psi, 0.0, 0.0]
    q, chi2, jac = least_squares(q0, data, prob, data.tau_err)
    best = noise_start({"q": q, "chi2": chi2, "jac": jac, "pm2": None, "porb": float(q[0])}, data, prob)
    start = orbit_start(best, prob, [], [])
    post = sample_posterior(prob, start, target_rng(seed, "coverage", "fit"), n_chains=2, n_steps=n_steps,
                            n_burn=300, max_steps=n_steps, rhat_target=1.01, ess_target=400)
    return post.summary


def _truth_elements(truth):
    return {**truth, "mass_function": float(orbit.mass_function(truth["porb"], truth["asini"]))}


@pytest.mark.parametrize("k", [0.4, 3.0])
def test_error_scale_recovered_and_widths_follow_it(k):
    """Errors 2.5x too large or 3x too small: k comes back within its error, and the widths follow it."""
    truth = {"porb": 150.0, "asini": 80.0, "e": 0.3, "varpi": 1.0, "phi_p": 0.3}
    table, _ = delay_curve(**truth, dt=10.0, sigma=10.0 * k, seed=3, name="scale")
    table["tau_err"] = 10.0
    s = _cheap_fit(table, truth, 1, n_steps=2000)
    assert abs(pull(s, "error_scale", k)) < 3 and s["error_scale"] == pytest.approx(k, rel=0.2)
    # the spread of a1 sin i / c follows k: the same curve fitted with errors of k-hat x the quoted ones
    ref = _cheap_fit(table.assign(tau_err=10.0 * s["error_scale"]), truth, 1, error_scale=False, n_steps=2000)
    for name in ("asini", "e"):
        width = s[name + "_err_minus"] + s[name + "_err_plus"]
        assert width / (ref[name + "_err_minus"] + ref[name + "_err_plus"]) == pytest.approx(1.0, rel=0.12), name
        assert abs(pull(s, name, truth[name])) < 3
    # without the scale the same curve's error bars are off by k
    raw = _cheap_fit(table, truth, 1, error_scale=False, n_steps=2000)
    ratio = (raw["asini_err_minus"] + raw["asini_err_plus"]) / (s["asini_err_minus"] + s["asini_err_plus"])
    assert ratio == pytest.approx(1.0 / s["error_scale"], rel=0.15)


def test_coverage_of_100_fits_with_wrong_errors():
    """1-sigma coverage of P, a1 sin i / c, e, f(M) in 0.56-0.80 over 100 curves whose errors are off by 0.4-3x.

    Without the error scale the same curves cover ~0.4 (errors too small) or
    ~1 (too large); the check rejects pulls 1.5x too wide or too narrow.
    """
    rng = target_rng(0, "coverage", "truths")
    pulls = []
    for i in range(100):
        truth = _orbit_draw(rng)
        k = float(np.exp(rng.uniform(np.log(0.4), np.log(3.0))))
        table, _ = delay_curve(**truth, dt=20.0, sigma=10.0 * k, seed=i, name="coverage")
        table["tau_err"] = 10.0
        s = _cheap_fit(table, truth, i)
        t = _truth_elements(truth)
        pulls.append([pull(s, name, t[name]) for name in ELEMENTS])
    pulls = np.array(pulls)
    assert np.all(np.isfinite(pulls))

    def calibrated(z):
        # 0.683 +- 2.6 binomial sd of 100 fits (99 per cent for each parameter): honest pulls pass,
        # pulls 1.5x too wide (coverage ~0.50) or too narrow (~0.87) do not
        cover = np.mean(np.abs(z) < 1, axis=0)
        return bool(np.all((cover > 0.56) & (cover < 0.80)) and np.all(np.abs(np.median(z, axis=0)) < 0.25))

    assert calibrated(pulls), (np.mean(np.abs(pulls) < 1, axis=0), np.median(pulls, axis=0))
    assert not calibrated(pulls * 1.5) and not calibrated(pulls / 1.5)
    # 2 sigma too
    assert np.all(np.mean(np.abs(pulls) < 2, axis=0) > 0.88)


def test_modified_jeffreys_prior_of_asini():
    """ln posterior(modified Jeffreys) - ln posterior(uniform) = -ln(asini + a0) at any point, a0 = median sigma sqrt(2/n)."""
    table, _ = delay_curve(150.0, 80.0, 0.3, 1.0, 0.3, dt=10.0, sigma=5.0, seed=1, name="prior")
    d = DelayData.from_table(table)
    probs = [OrbitProblem(d, 20.0, 6000.0, 2000.0, 0.99, 100.0, False, True, True, None, asini_prior=name)
             for name in ("uniform", "modified_jeffreys")]
    a0 = probs[1].asini_knee
    assert a0 == pytest.approx(5.0 * np.sqrt(2.0 / d.n))
    rng = np.random.default_rng(4)
    theta = np.column_stack([np.log(rng.uniform(30, 3000, 50)), np.log(rng.uniform(0.1, 500, 50)),
                             rng.uniform(-0.6, 0.6, (50, 2)), rng.uniform(-np.pi, np.pi, 50)])
    (lu, _), (lj, _) = probs[0].log_prob(theta), probs[1].log_prob(theta)
    asini = probs[0].full(theta)
    from_sampled = [orbit_from_sampled(*row[:5])[1] for row in asini]
    np.testing.assert_allclose(lj - lu, -np.log(np.array(from_sampled) + a0), rtol=1e-9)
    with pytest.raises(ValueError, match="asini_prior"):
        OrbitProblem(d, 20.0, 6000.0, 2000.0, 0.99, 100.0, False, True, True, None, asini_prior="flat")
