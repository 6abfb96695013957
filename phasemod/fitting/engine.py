"""The fitting engine: one way to sample an orbit's posterior, for every kind of data (paper Sect 2.3, 3.2, 4).

One library call per kind of data::

    cfg = phasemod.config.settings(config)
    result = fit_orbit(delays, m1=cfg["m1"], seed=cfg["seed"], target="KIC 9651065")
    result.summary["porb"], result.summary["porb_err_minus"], result.converged
    joint = fit_joint(delays, rv1=rvs, m1=cfg["m1"], seed=cfg["seed"], target="KIC 6780873")

Both build a *problem* (:mod:`phasemod.fitting.problem`: the delays of one
star, compiled, or any mix of delays of one or two stars and RVs), find its
start (:mod:`phasemod.fitting.start`: period search, PM2, least squares) and
hand both to :func:`sample_posterior`, which runs every fit the same way:

1. dispersed starts around the least-squares solution, proposal covariance
   from its curvature;
2. :func:`phasemod.fitting.mcmc.sample` (Metropolis-Hastings, adapted during
   burn-in only; half the steps Gaussian in the sampled parameters, half in
   (e, varpi) for the eccentricity vector, :data:`ECC_MOVE_FRACTION`) until the
   split R-hat and ESS of every sampled parameter *and* of the reported
   functions of them (e, varpi, phi_p, t_p, mass function, ...) meet the
   targets, or ``max_steps`` (up to ``max_extension`` times that for a run
   whose ESS says it will meet them);
3. physical chains: tau0, gradient and gamma, integrated out analytically,
   drawn from their exact conditionals for every sample;
4. posterior summaries (medians and 15.9 / 84.1 per cent points), the same
   convergence check on the physical chains, honesty flags (prior bounds,
   periods longer than the data, alternative periods) and chi^2.

A delays-only fit is the joint fit with no RVs and one star:
``fit_joint(delays)`` is ``fit_orbit(delays)``, and every option
(``max_period_factor``, ``n_bins``, ``porb_fixed``, the convergence targets,
...) reaches every kind of fit.

Model and parameters
--------------------
The model is the segment-averaged delay of paper eq 12 (exactly, see
:mod:`phasemod.fitting.likelihood`) plus ``tau0 + gradient (t - t_ref)``.  The sampler
works in parameters chosen for mixing; each maps one-to-one to the reported
ones (:func:`phasemod.fitting.problem.orbit_from_sampled`), with unit
Jacobian for the amplitude and the phase, so the priors below are exactly the
stated ones:

=================  ==========================================  ==============================
sampled            meaning                                     prior (documented choice)
=================  ==========================================  ==============================
``ln_porb``        ln of the orbital period P [d]              P uniform on [porb_min, porb_max]
``ln_amp1``        ln of the first harmonic's amplitude,       asini ~ 1 / (asini + a0) on
                   a1 sin i / c x xi_1(e, varpi) [s]           (0, asini_max] (modified Jeffreys,
                                                               a0 = problem.asini_knee), or
                                                               uniform (``asini_prior``)
``sqrt_e_cos_w``   sqrt(e) cos(varpi)                          uniform on the unit disc, i.e.
``sqrt_e_sin_w``   sqrt(e) sin(varpi)                          e uniform on [0, e_max), varpi
                                                               uniform on [0, 2 pi) (periodic)
``psi1``           the first harmonic's phase, varpi - 2 pi    uniform (periodic), i.e. phi_p
                   phi_p + delta_1(e, varpi) [rad]: well       uniform on [0, 1) (periodic)
                   defined even at e = 0
``jitter``         extra white noise s [s] (optional)          uniform |s| on [0, jitter_max]
``ln_error_scale`` ln of the error scale k (optional)          uniform on [ln 0.1, ln 10]
``tau0``           offset [s]                                  flat (improper)
``gradient``       drift [s/d] (Sect 3.2)                      flat (improper)
=================  ==========================================  ==============================

The first harmonic (amplitude and phase, paper eqs 9-10 for n = 1:
:func:`phasemod.fitting.problem.first_harmonic`) is what the delays measure
best, at any e and even for undersampled orbits, where a1 sin i / c and e
alone trade off along a thin curved ridge (a random walk crawls along it;
measured in docs/performance/fitting.md).  The logarithms of P and the
amplitude straighten the banana-shaped P-asini ridge of constant mass
function that long orbits have; the Jacobian keeps the priors uniform in P
and asini.  Joint fits (:class:`phasemod.fitting.problem.JointProblem`)
sample the same (``ln_amp1``, ``psi1``, and ``ln_amp2`` for star 2).

``tau0`` and ``gradient`` enter linearly; by default they are integrated out
analytically (the sampler sees five or six parameters, not seven or eight)
and drawn afterwards from their exact conditional Gaussian for every sample,
which gives the same joint posterior (tested against the plain sampler).

Defaults of the data-supported ranges: ``porb_min`` = twice the median segment
length (or spacing), ``porb_max`` = ``max_period_factor`` (4) times the data
span, so orbits longer than the data are allowed (Sect 3.2) and fitted with
the gradient, never detrended by hand; ``asini_max`` = 20 times the peak-to-peak
range of the delays.  A posterior that presses against one of these bounds is
flagged in ``flags["prior_limited"]``; a median period longer than the data
sets ``flags["p_longer_than_data"]`` — such fits suffer from the P-e-gradient
degeneracy the paper describes and their errors are as wide as the posterior
says, no narrower.

Joint fits (paper Sect 4): :func:`fit_joint` adds radial velocities of one
or both stars (instantaneous model, shared systemic velocity gamma, optional
RV jitter) and the delays of a second pulsator (a2 sin i / c, varpi + pi) to
the same likelihood, sampler and summaries; with RVs alone it is an RV-only
fit.  :func:`phasemod.fitting.result.predicted_rv` turns any fit into an RV curve with its band.

Noise: the likelihood uses the delay errors it is given (the survey's are the
time-delay stage's effective errors, :mod:`phasemod.timedelays.noise`); with
``jitter=True`` a white-noise term ``s`` is added in quadrature and
marginalised (recommended for real stars, whose segment errors are often too
small: KIC 9651065 has reduced chi^2 ~ 7); with ``error_scale=True`` the
errors are multiplied by a factor k, ln k uniform on (0.1, 10), also
marginalised: the only way a fit can learn that the errors are too *large*
(measured on realistic simulated stars, docs/performance/fitting.md).  With
both, the data fix ``k^2 sigma^2 + s^2`` rather than k and s apart; their
rms (``noise_rms``) gates convergence in their place.
``flags["errors_underestimated"]`` reports a chi^2 with the given errors
that is improbable (p < 0.001).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from phasemod.config import defaults
from phasemod.fitting import mcmc
from phasemod.fitting.instruments import with_instrument_zero_points
from phasemod.fitting.likelihood import DelayData, RVData, phase_bin
from phasemod.fitting.problem import ANGLES, JointProblem, OrbitProblem, e_resolved, rv_k_factor
from phasemod.fitting.result import (
    CIRCULAR,
    JOINT_SUMMARY_COLUMNS,
    FitError,
    FitResult,
    JointFitResult,
    centre_circular,
    summarise_chains,
)
from phasemod.fitting.start import (
    initial_orbit,
    joint_candidate_starts,
    joint_start,
    least_squares,
    orbit_start,
)
from phasemod.seeding import target_rng

# The survey's default settings (phasemod/config_schema.yaml, the one place they are written).
FIT = defaults("fit")

#: Share of the sampler's steps taken in (e, varpi) instead of the sampled eccentricity vector
#: (:func:`phasemod.fitting.mcmc.sample`, ``ecc_fraction``): eccentric orbits whose varpi is poorly
#: measured have posteriors on an arc of nearly constant e, along which Cartesian steps crawl.
ECC_MOVE_FRACTION = 0.5

__all__ = ["Posterior", "dispersed_starts", "default_porb_range", "sample_posterior", "fit_orbit", "fit_joint",
           "fit_table"]


# --------------------------------------------------------------------------
# The engine: start -> dispersed chains -> sampler -> physical chains -> summaries
# --------------------------------------------------------------------------
@dataclass
class Posterior:
    """What :func:`sample_posterior` returns: the sampler's output and everything read off it."""

    sampler: mcmc.SamplerResult
    chains: np.ndarray
    summary: dict
    rhat: dict
    ess: dict
    rhat_max: float
    ess_min: float
    converged: bool
    message: str
    flags: dict
    fit_stats: dict


def dispersed_starts(centre, cov, log_prob, n_chains, rng, spread=2.0):
    """``n_chains`` starting points ~ N(centre, spread^2 cov), each with a finite posterior.

    A draw outside the prior is redrawn (after 100 tries ten times closer); a
    chain that finds none starts at the centre.
    """
    chol = np.linalg.cholesky(mcmc.regularise(cov, np.full(len(centre), 1e-12)))
    starts = []
    for _ in range(n_chains):
        for attempt in range(200):
            f = spread if attempt < 100 else spread * 0.1
            x = centre + f * chol @ rng.standard_normal(len(centre))
            lp = log_prob(x[None, :])
            lp = lp[0] if isinstance(lp, tuple) else lp
            if np.isfinite(lp[0]):
                break
        else:
            x = centre.copy()
        starts.append(x)
    return np.array(starts)


def _prior_limited(problem, chains):
    """Parameters with more than 0.5 per cent of the posterior beyond the problem's watch marks."""
    names = list(problem.physical_names)
    out = []
    for name, lo, hi in problem.limit_checks:
        x = chains[:, :, names.index(name)].ravel()
        if lo is None:
            if np.percentile(x, 99.5) > hi:
                out.append(name)
        else:
            p_lo, p_hi = np.percentile(x, [0.5, 99.5])
            if p_hi > hi or p_lo < lo:
                out.append(name)
    return out


def _alternative_periods(problem, start):
    """Other periods whose least-squares chi^2 is within 9 of the best.

    In units of the best fit's reduced chi^2 when that exceeds 1 (delays with
    too-small errors); periods within 5 per cent of the best are the same.
    """
    scale = max(start.chi2 / max(problem.n_scale, 1), 1.0)
    return sorted({round(c["porb"], 6) for c in start.candidates
                   if np.isfinite(c["chi2"]) and (c["chi2"] - start.chi2) / scale < 9.0
                   and abs(c["porb"] / start.porb - 1.0) > 0.05})


def sample_posterior(problem, start, rng, *, n_chains, n_steps, n_burn, max_steps, rhat_target, ess_target,
                     mixture=None, columns=(), de_fraction=FIT["de_fraction"], max_readapt=FIT["max_readapt"],
                     max_extension=FIT["max_extension"]):
    """Sample one problem's posterior from its start and read the result off the chains.

    Steps: dispersed starts around ``start`` (:func:`dispersed_starts`);
    :func:`phasemod.fitting.mcmc.sample` until the sampled parameters and the
    problem's derived quantities converge; physical chains (linear parameters
    drawn from their conditionals); summaries; R-hat and ESS of every reported
    parameter on top of the sampler's own check; honesty flags and chi^2.

    Parameters
    ----------
    problem : OrbitProblem or JointProblem
        The posterior (see :mod:`phasemod.fitting.problem`).
    start : phasemod.fitting.start.Start
        Centre and covariance of the starts; its candidates give the alternative periods.
    rng : numpy.random.Generator
        Source of every random draw, in a fixed order.
    n_chains, n_steps, n_burn, max_steps : int
        As :func:`fit_orbit`.
    rhat_target, ess_target : float
        Convergence criteria.
    mixture : sequence of (scale, probability), optional
        Proposal scale mixture (:func:`phasemod.fitting.mcmc.metropolis_hastings`).
    columns : sequence of str, optional
        Summary columns the result must have (NaN where the problem has no such parameter).
    de_fraction : float, optional
        Share of differential-evolution moves (:func:`phasemod.fitting.mcmc.sample`).
    max_readapt : int, optional
        Most production runs that may become burn-in (:func:`phasemod.fitting.mcmc.sample`).
    max_extension : float, optional
        A run short of the targets at ``max_steps`` goes on up to this many times
        ``max_steps`` while its ESS says it will get there (:func:`phasemod.fitting.mcmc.sample`).

    Returns
    -------
    Posterior

    Notes
    -----
    Convergence is judged on the quantities the data identify at any
    eccentricity: the sampled ln P, ln a1 sin i / c, sqrt(e) cos varpi,
    sqrt(e) sin varpi, psi (the first harmonic's phase), and P, a1 sin i / c,
    e, f(M), |jitter| (and K1, a2 sin i / c, q, gamma for joint fits), tau0
    and the gradient.  varpi, phi_p and t_p (:data:`phasemod.fitting.problem.ANGLES`)
    are reported with their R-hat and ESS but gate convergence only when the
    posterior excludes a circular orbit (:func:`phasemod.fitting.problem.e_resolved`;
    ``flags["e_consistent_with_zero"]``): for e consistent with 0 they are
    undefined in part of the posterior and their chains need not mix.
    """
    x0 = dispersed_starts(start.centre, start.cov, problem.log_prob, int(n_chains), rng)
    ecc = (problem.names.index("sqrt_e_cos_w"), problem.names.index("sqrt_e_sin_w")) \
        if {"sqrt_e_cos_w", "sqrt_e_sin_w"} <= set(problem.names) else None
    res = mcmc.sample(problem.log_prob, x0, start.cov, rng, n_steps=n_steps, n_burn=n_burn, max_steps=max_steps,
                      names=problem.names, periodic=problem.periodic, rhat_target=rhat_target,
                      ess_target=ess_target, floor=problem.floor, derived=problem.derived, mixture=mixture,
                      de_fraction=de_fraction, max_readapt=max_readapt, gate=problem.gate,
                      blob_derived=problem.blob_derived, ecc=ecc, ecc_fraction=ECC_MOVE_FRACTION,
                      max_extension=max_extension)
    chains = problem.physical(res, rng)
    names = list(problem.physical_names)
    summary = summarise_chains(chains, names, columns)

    # convergence of every reported quantity (circular ones centred), on top of the sampler's own check;
    # the angles of a circular orbit are reported but do not gate
    sampled = res.chains
    resolved = e_resolved(sampled[..., problem.names.index("sqrt_e_cos_w")],
                          sampled[..., problem.names.index("sqrt_e_sin_w")])
    rhat, ess = {}, {}
    for name in problem.report:
        x = chains[:, :, names.index(name)]
        if name in CIRCULAR:
            x = centre_circular(x, CIRCULAR[name])
        rhat[name], bulk, tail = mcmc.diagnose(x)
        ess[name] = min(bulk, tail)
    nongating = getattr(problem, "nongating", ())
    gating = [n for n in rhat if (resolved or n not in ANGLES) and n not in nongating]
    rhat_max = max([res.rhat_max] + [rhat[n] for n in gating])
    ess_min = min([res.ess_min] + [ess[n] for n in gating])
    converged = bool(rhat_max < rhat_target and ess_min >= ess_target)
    message = res.message
    if res.converged and not converged:  # the sampler's own criteria passed, a drawn quantity did not
        worst = max(gating, key=rhat.get)
        message = (f"NOT converged: {worst} R-hat {rhat[worst]:.4f}, ESS {min(ess[n] for n in gating):.0f} "
                   f"(sampler: {res.message})")
    if not resolved:
        message += "; e consistent with 0: varpi, phi_p, t_p reported but not required to converge"
    if not converged:
        message = "WARNING " + message

    fit_stats = problem.goodness(res, chains)
    alternatives = _alternative_periods(problem, start)
    d1 = problem.data if isinstance(problem, OrbitProblem) else problem.d1
    flags = {
        "p_longer_than_data": bool(summary["porb"] > problem.span),
        "prior_limited": _prior_limited(problem, chains),
        "period_ambiguous": bool(alternatives) and problem.porb_fixed is None,
        "period_alternatives": alternatives,
        "errors_underestimated": bool(fit_stats["p_value"] < 1e-3),
        "porb_fixed": problem.porb_fixed is not None,
        "binned": d1 is not None and "binned" in d1.meta,
        "jitter_fitted": bool(problem.jitter or getattr(problem, "rv_jitter", False)),
        "e_consistent_with_zero": not resolved,
        "convergence_parameters": [problem.names[k] for k in problem.gate] + sorted(res.derived_rhat)
        + [n for n in gating if n not in res.derived_rhat],
    }
    return Posterior(sampler=res, chains=chains, summary=summary, rhat=rhat, ess=ess, rhat_max=float(rhat_max),
                     ess_min=float(ess_min), converged=converged, message=message, flags=flags,
                     fit_stats=fit_stats)


# --------------------------------------------------------------------------
# Data and prior ranges
# --------------------------------------------------------------------------
def _delay_data(delays, segment_length, t_ref, name):
    """A delay table or DelayData as DelayData (with the given averaging window and t_ref)."""
    if delays is None:
        return None
    if isinstance(delays, DelayData):
        data = delays if t_ref is None else DelayData(delays.time, delays.tau, delays.tau_err,
                                                      delays.segment_length, t_ref, delays.meta)
        if segment_length is not None:
            data = DelayData(data.time, data.tau, data.tau_err, segment_length, data.t_ref, data.meta)
        return data
    return DelayData.from_table(delays, segment_length=segment_length, t_ref=t_ref, name=name)


def _with_t_ref(d, t_ref):
    return None if d is None else DelayData(d.time, d.tau, d.tau_err, d.segment_length, t_ref, d.meta)


def default_porb_range(d, max_period_factor=FIT["max_period_factor"]):
    """The prior range of P [d] of one delay set: (2 x the longer of segment length and spacing, max_period_factor x span).

    Parameters
    ----------
    d : DelayData
    max_period_factor : float, optional
        Longest period in units of the data span.
    """
    seg = float(np.median(d.segment_length))
    spacing = float(np.median(np.diff(d.time)))
    return (2.0 * max(seg, spacing), max_period_factor * d.span)


def _check_options(target, jitter, n_bins):
    if n_bins is not None and jitter:
        raise FitError(f"{target}: jitter cannot be fitted to phase-binned delays (it acts per segment)")


# --------------------------------------------------------------------------
# The library calls
# --------------------------------------------------------------------------
def fit_orbit(
    delays,
    *,
    m1,
    porb_range=None,
    seed=0,
    target="",
    n_chains=FIT["n_chains"],
    n_steps=FIT["n_steps"],
    n_burn=FIT["n_burn"],
    max_steps=FIT["max_steps"],
    segment_length=None,
    t_ref=None,
    jitter=False,
    gradient=FIT["gradient"],
    marginalise_linear=True,
    porb_fixed=None,
    n_bins=None,
    max_period_factor=FIT["max_period_factor"],
    asini_max=None,
    e_max=0.99,
    rhat_target=FIT["rhat_target"],
    ess_target=FIT["ess_target"],
    mixture=None,
    de_fraction=FIT["de_fraction"],
    max_readapt=FIT["max_readapt"],
    max_extension=FIT["max_extension"],
    error_scale=False,
    asini_prior=FIT["asini_prior"],
    instrument_zero_points=FIT["instrument_zero_points"],
    zero_point_width=FIT["zero_point_width"],
):
    """Fit a Keplerian orbit to time delays: period search, PM2 start, MCMC.

    Parameters
    ----------
    delays : pandas.DataFrame or DelayData
        A delay table (the rows with ``mode == "mean"`` are used) or a
        :class:`~phasemod.fitting.likelihood.DelayData`.
    m1 : float
        Primary mass [Msun] for ``m2_min`` (the survey's is the ``m1`` setting,
        :func:`phasemod.config.defaults`).
    porb_range : (float, float), optional
        Allowed orbital periods [d]; default (2 x segment length,
        ``max_period_factor`` x data span).
    seed : int, optional
        The survey's config seed; with ``target`` it fixes every random draw
        (:func:`phasemod.seeding.target_rng`, purpose ``"fit"``).
    target : str, optional
        Target id.
    n_chains : int, optional
        Number of chains (>= 2).
    n_steps : int, optional
        Production steps per chain before the first convergence check (and the
        longest extension: each adds what the ESS so far says is missing,
        :func:`phasemod.fitting.mcmc.sample`).
    n_burn : int, optional
        Burn-in steps per chain (pilot blocks).
    max_steps : int, optional
        Most production steps per chain; a run still unconverged then is flagged.
    segment_length : float or array_like, optional
        Averaging window [d] of each delay; default from the table
        (:meth:`DelayData.from_table`).  0 switches the undersampling
        correction off (instantaneous model).
    t_ref : float, optional
        Reference time [d] of phi_p and of the gradient; default the table's
        ``attrs["t_ref"]`` (mid-point of the light curve).
    jitter : bool, optional
        Fit an extra white-noise term (see the module docstring).  Off here
        (the paper's model: formal errors only); the survey turns it on for
        real delays with its ``fit.jitter`` setting.
    gradient : bool, optional
        Fit the linear drift (Sect 3.2); False fixes it at 0.
    marginalise_linear : bool, optional
        Integrate tau0 and gradient out analytically (default) or sample them.
    porb_fixed : float, optional
        Hold the period at this value [d].
    n_bins : int, optional
        Fit phase-binned delays (Sect 2.3.5): fold on ``porb_fixed`` (or the
        best least-squares period), bin, and fit with P fixed and no gradient.
    max_period_factor : float, optional
        Default longest period, in units of the data span.
    asini_max : float, optional
        Upper bound of a1 sin i / c [s]; default 20 x peak-to-peak delay range.
    e_max : float, optional
        Upper bound of the eccentricity prior (numerical safety, < 1).
    rhat_target, ess_target : float, optional
        Convergence criteria.
    mixture : sequence of (scale, probability), optional
        Scale mixture of the Gaussian proposal (:func:`phasemod.fitting.mcmc.metropolis_hastings`).
    de_fraction : float, optional
        Share of the steps that are differential-evolution moves from the
        burn-in archive (:func:`phasemod.fitting.mcmc.sample`; 0: Gaussian random walk only).
    max_readapt : int, optional
        Most unconverged production runs whose chains outgrew the proposal
        that become burn-in, the proposal adapted again on them.
    max_extension : float, optional
        A run not converged at ``max_steps`` whose chains agree and whose ESS,
        growing with its steps, would meet the target within ``max_extension x
        max_steps`` goes on up to that (:func:`phasemod.fitting.mcmc.sample`).
    error_scale : bool, optional
        Fit an error scale k of the delays beside the jitter: errors
        ``sqrt(k^2 sigma^2 + s^2)``, ln k uniform on
        :data:`phasemod.fitting.problem.ERROR_SCALE_RANGE` (the survey turns
        it on with its ``fit.error_scale`` setting; off here, as the jitter).
        Unlike the jitter it also acts on phase-binned delays.
    asini_prior : {"modified_jeffreys", "uniform"}, optional
        Prior of a1 sin i / c: ``1 / (asini + a0)`` (log-uniform above the
        knee a0 = median error x sqrt(2 / n), :func:`phasemod.fitting.problem.asini_knee`;
        the default) or uniform on (0, asini_max].
    instrument_zero_points : bool, optional
        A delay table with an ``instrument`` column of several values (joint Kepler + TESS
        delays) gets one zero point per instrument, integrated out like tau0
        (:mod:`phasemod.fitting.instruments`); False: one zero point for all.
    zero_point_width : float, optional
        Gaussian prior width [s] of those offsets; None: flat (unknown passband offset).

    Returns
    -------
    FitResult

    Raises
    ------
    FitError
        Too few delays, an empty period range, or no least-squares solution.
    """
    clock = time.perf_counter()
    problem, start, post, settings, report_data = _fit_one_star(
        delays, m1=m1, porb_range=porb_range, seed=seed, target=target, n_chains=n_chains, n_steps=n_steps,
        n_burn=n_burn, max_steps=max_steps, segment_length=segment_length, t_ref=t_ref, jitter=jitter,
        gradient=gradient, marginalise_linear=marginalise_linear, porb_fixed=porb_fixed, n_bins=n_bins,
        max_period_factor=max_period_factor, asini_max=asini_max, e_max=e_max, rhat_target=rhat_target,
        ess_target=ess_target, mixture=mixture, de_fraction=de_fraction, max_readapt=max_readapt,
        max_extension=max_extension, error_scale=error_scale, asini_prior=asini_prior,
        zero_points=(delays if instrument_zero_points and n_bins is None else None, zero_point_width))
    return FitResult(**_result_fields(target, problem, start, post, settings, report_data),
                     seconds=time.perf_counter() - clock)


def _result_fields(target, problem, start, post, settings, data):
    """The :class:`FitResult` fields every kind of fit fills alike."""
    return dict(target=str(target), summary=post.summary, t_ref=problem.t_report, chains=post.chains,
                names=problem.physical_names, sampler=post.sampler, converged=post.converged,
                rhat_max=post.rhat_max, ess_min=post.ess_min, rhat=post.rhat, ess=post.ess,
                acceptance=post.sampler.acceptance, flags=post.flags, fit_stats=post.fit_stats, start=start.info,
                settings=settings, data=data, message=post.message)


def _fit_one_star(delays, *, m1, porb_range, seed, target, n_chains, n_steps, n_burn, max_steps, segment_length,
                  t_ref, jitter, gradient, marginalise_linear, porb_fixed, n_bins, max_period_factor, asini_max,
                  e_max, rhat_target, ess_target, mixture, columns=(), de_fraction=FIT["de_fraction"],
                  max_readapt=FIT["max_readapt"], max_extension=FIT["max_extension"], error_scale=False,
                  asini_prior=FIT["asini_prior"],
                  zero_points=(None, None)):
    """One star's delays: the compiled problem, its start (period search, PM2, grid) and the engine."""
    _check_options(target, jitter, n_bins)
    data = _delay_data(delays, segment_length, t_ref, f"delays of {target!r}")
    # The sampler measures phases and the drift from the weighted mean time of the
    # data, where they are least correlated with P; results are converted back to t_ref.
    t_report = data.t_ref
    w = 1.0 / data.tau_err**2
    t_inner = float(np.sum(w * data.time) / np.sum(w))
    report_data = data
    data = _with_t_ref(data, t_inner)
    n_min = 8 + int(jitter)
    if data.n < n_min:
        raise FitError(f"{target}: {data.n} time delays are too few for an orbit fit (need {n_min})")
    seg = float(np.median(data.segment_length))
    if porb_range is None:
        porb_range = default_porb_range(data, max_period_factor)
    pmin, pmax = float(porb_range[0]), float(porb_range[1])
    if not (0 < pmin < pmax):
        raise FitError(f"{target}: invalid period range {porb_range}")
    if porb_fixed is not None and not pmin <= porb_fixed <= pmax:
        pmin, pmax = min(pmin, porb_fixed), max(pmax, porb_fixed)
    if asini_max is None:
        asini_max = 20.0 * np.ptp(data.tau) + 10.0 * np.median(data.tau_err)
    settings = dict(porb_range=(pmin, pmax), seed=int(seed), n_chains=int(n_chains), n_steps=int(n_steps),
                    n_burn=int(n_burn), max_steps=int(max_steps), m1=float(m1), jitter=bool(jitter),
                    gradient=bool(gradient), marginalise_linear=bool(marginalise_linear),
                    porb_fixed=porb_fixed, n_bins=n_bins, asini_max=float(asini_max), e_max=float(e_max),
                    rhat_target=rhat_target, ess_target=ess_target, segment_length_median=seg,
                    de_fraction=float(de_fraction), max_readapt=int(max_readapt),
                    max_extension=float(max_extension), error_scale=bool(error_scale),
                    asini_prior=str(asini_prior))
    jitter_max = 10.0 * np.std(data.tau) + 10.0 * np.median(data.tau_err)
    common = dict(t_report=t_report, m1=float(m1), error_scale=bool(error_scale), asini_prior=str(asini_prior))
    prob = OrbitProblem(data, pmin, pmax, float(asini_max), float(e_max), jitter_max, bool(jitter),
                        bool(gradient), bool(marginalise_linear), porb_fixed, **common)
    prob = with_instrument_zero_points(prob, zero_points[0], width=zero_points[1])  # joint Kepler + TESS delays
    best, candidates, peaks = initial_orbit(data, prob)

    if n_bins is not None:  # paper Sect 2.3.5: fold on the best period, bin, fit the shape
        p_fold = float(porb_fixed if porb_fixed is not None else best["porb"])
        data = phase_bin(data, p_fold, n_bins)
        report_data = _with_t_ref(data, t_report)
        prob = OrbitProblem(data, pmin, pmax, float(asini_max), float(e_max), jitter_max, False, False,
                            bool(marginalise_linear), p_fold, **common)
        q = best["q"].copy()
        q[0], q[6] = p_fold, 0.0
        q, chi2, jac = least_squares(q, data, prob, data.tau_err)
        best = dict(best, q=q, chi2=chi2, jac=jac, porb=p_fold)

    rng = target_rng(seed, target, "fit")
    start = orbit_start(best, prob, candidates, peaks)
    post = sample_posterior(prob, start, rng, n_chains=n_chains, n_steps=n_steps, n_burn=n_burn,
                            max_steps=max_steps, rhat_target=rhat_target, ess_target=ess_target, mixture=mixture,
                            columns=columns, de_fraction=de_fraction, max_readapt=max_readapt,
                            max_extension=max_extension)
    return prob, start, post, settings, report_data


def fit_joint(
    delays=None,
    rv1=None,
    rv2=None,
    delays2=None,
    *,
    m1,
    start=None,
    porb_range=None,
    seed=0,
    target="",
    n_chains=FIT["n_chains"],
    n_steps=FIT["n_steps"],
    n_burn=FIT["n_burn"],
    max_steps=FIT["max_steps"],
    segment_length=None,
    t_ref=None,
    jitter=False,
    rv_jitter=False,
    gradient=FIT["gradient"],
    marginalise_linear=True,
    porb_fixed=None,
    n_bins=None,
    max_period_factor=FIT["max_period_factor"],
    asini_max=None,
    e_max=0.99,
    rhat_target=FIT["rhat_target"],
    ess_target=FIT["ess_target"],
    mixture=None,
    de_fraction=FIT["de_fraction"],
    max_readapt=FIT["max_readapt"],
    max_extension=FIT["max_extension"],
    error_scale=False,
    asini_prior=FIT["asini_prior"],
    instrument_zero_points=False,
    zero_point_width=None,
):
    """Fit one orbit to time delays and/or RVs of one or both stars (paper Sect 4).

    chi^2 = chi^2(delays of star 1, segment-averaged, eq 12, for every proposed
    orbit) + chi^2(delays of star 2 with a2 sin i / c and varpi + pi: PB2) +
    chi^2(RVs of star 1 and star 2, instantaneous, shared systemic velocity
    gamma: SB1/SB2).  Any subset may be given (RVs alone: an RV-only fit with
    the same sampler).  Shared P, e, t_p; varpi2 = varpi1 + pi; q = m2/m1 =
    a1 sin i / a2 sin i.  tau0 and gradient of each delay set and gamma are
    integrated out analytically (flat priors) and drawn from their
    conditionals afterwards; optional white-noise terms for the delays
    (``jitter`` [s]) and the RVs (``rv_jitter`` [km/s]) are sampled.

    The delays of one star alone (no ``delays2``, no RVs, no ``start``) are
    :func:`fit_orbit`'s fit: the same problem, start and random numbers.

    Parameters
    ----------
    delays, delays2 : pandas.DataFrame or DelayData, optional
        Time delays of star 1 and of star 2 (``mode == "mean"`` rows of a
        delay table, as :func:`fit_orbit`).
    rv1, rv2 : pandas.DataFrame, optional
        RVs of star 1 and star 2: ``time`` [BJD - 2400000], ``rv``, ``rv_err`` [km/s].
    m1 : float
        Primary mass [Msun] for ``m2_min``.
    start : dict, optional
        ``porb, asini, e, varpi, t_p`` (and ``asini2``, ``gamma``); default from
        :func:`fit_orbit`'s period search on the delays, else an RV period search.
    porb_range : (float, float), optional
        Allowed periods [d]; default as :func:`fit_orbit` for delays
        (``max_period_factor`` x the delays' span), else (1, span) of the RVs.
    n_bins : int, optional
        Phase-bin the delays on ``porb_fixed`` (or the best least-squares
        period) and fit them with that period fixed and no gradient; RVs are
        fitted as they are.
    jitter, rv_jitter : bool, optional
        Fit extra white noise of the delays [s] and of the RVs [km/s].
    error_scale : bool, optional
        Fit one error scale k of the delays (both stars'), as :func:`fit_orbit`.
    asini_prior : {"modified_jeffreys", "uniform"}, optional
        Prior of a1 sin i / c (and a2 sin i / c), as :func:`fit_orbit`; the knee
        of each star from its delays (uniform for an RV-only fit).
    instrument_zero_points, zero_point_width : optional
        Accepted so that every fit setting reaches every fit; joint fits have one zero point per
        delay set (a zero point per instrument is :func:`fit_orbit`'s only).
    other parameters
        As :func:`fit_orbit`; ``marginalise_linear=False`` (sampled tau0 and
        gradient) exists for one star's delays only.

    Returns
    -------
    JointFitResult
        With ``summary`` holding every :data:`SUMMARY_COLUMNS` and
        :data:`JOINT_SUMMARY_COLUMNS` entry (gamma, k2 [km/s]; asini2 [s];
        q; mass_function2 [Msun]; m1_sin3i, m2_sin3i [Msun] for SB2/PB2);
        those a fit has no parameter for are NaN.

    Raises
    ------
    FitError
        Nothing to fit, star 2's delays without star 1's, an option the data
        cannot take, or no least-squares start.
    """
    clock = time.perf_counter()
    run = dict(seed=seed, target=target, n_chains=n_chains, n_steps=n_steps, n_burn=n_burn, max_steps=max_steps,
               rhat_target=rhat_target, ess_target=ess_target, mixture=mixture, de_fraction=de_fraction,
               max_readapt=max_readapt, max_extension=max_extension)
    if delays is not None and delays2 is None and rv1 is None and rv2 is None and start is None:
        # one star's delays: the delays-only fit, reported with the joint columns
        problem, st, post, settings, data = _fit_one_star(
            delays, m1=m1, porb_range=porb_range, segment_length=segment_length, t_ref=t_ref, jitter=jitter,
            gradient=gradient, marginalise_linear=marginalise_linear, porb_fixed=porb_fixed, n_bins=n_bins,
            max_period_factor=max_period_factor, asini_max=asini_max, e_max=e_max, columns=JOINT_SUMMARY_COLUMNS,
            error_scale=error_scale, asini_prior=asini_prior, **run)
        settings["rv_jitter"] = False
        return JointFitResult(**_result_fields(target, problem, st, post, settings, data),
                              seconds=time.perf_counter() - clock, pulsators=1)
    if not marginalise_linear:
        raise FitError(f"{target}: sampled tau0 and gradient (marginalise_linear=False) need one star's delays "
                       "alone; joint fits integrate them out")
    _check_options(target, jitter and (delays is not None or delays2 is not None), n_bins)
    d1 = _delay_data(delays, segment_length, t_ref, f"delays of {target!r}")
    d2 = _delay_data(delays2, segment_length, t_ref, f"delays of star 2 of {target!r}")
    rv = RVData.from_tables(rv1, rv2) if (rv1 is not None or rv2 is not None) else None
    if d1 is None and d2 is None and rv is None:
        raise FitError(f"{target}: nothing to fit (no delays and no RVs)")
    if d1 is None and d2 is not None:
        raise FitError(f"{target}: star 2's delays need star 1's delays (swap them)")
    times, weights = [], []
    for d in (d1, d2):
        if d is not None:
            times.append(d.time)
            weights.append(1.0 / d.tau_err**2 / np.sum(1.0 / d.tau_err**2))
    if rv is not None:
        times.append(rv.time)
        weights.append(1.0 / rv.rv_err**2 / np.sum(1.0 / rv.rv_err**2))
    all_t = np.concatenate(times)
    # phases and drifts pivot on the weighted mean time of all the data; reported about star 1's t_ref
    t_inner = float(np.sum(np.concatenate(weights) * all_t) / np.sum(np.concatenate(weights)))
    t_report = float(d1.t_ref if d1 is not None else 0.5 * (all_t.min() + all_t.max()))
    span = float(np.ptp(all_t))
    if porb_range is None:
        porb_range = default_porb_range(d1, max_period_factor) if d1 is not None else (1.0, max(span, 2.0))
    pmin, pmax = float(porb_range[0]), float(porb_range[1])
    if not (0 < pmin < pmax):
        raise FitError(f"{target}: invalid period range {porb_range}")
    if porb_fixed is not None:
        pmin, pmax = min(pmin, porb_fixed * (1 - 1e-12)), max(pmax, porb_fixed * (1 + 1e-12))
    if asini_max is None:
        amax = 0.0
        if d1 is not None:
            amax = 20.0 * np.ptp(d1.tau) + 10.0 * np.median(d1.tau_err)
        if rv is not None:  # asini from K: a = K P sqrt(1-e^2) / (2 pi c) with K < range of RVs
            amax = max(amax, 20.0 * (np.ptp(rv.rv) + 10 * np.median(rv.rv_err)) / rv_k_factor(pmax, 0.0))
        asini_max = amax
    jit_max = 10.0 * (np.std(d1.tau) + np.median(d1.tau_err)) if d1 is not None else 1.0
    rvj_max = 10.0 * (np.std(rv.rv) + np.median(rv.rv_err)) if rv is not None else 1.0
    bounds = (pmin, pmax, float(asini_max), float(e_max), jit_max, rvj_max)
    common = dict(t_report=t_report, m1=float(m1), error_scale=bool(error_scale), asini_prior=str(asini_prior))
    prob = JointProblem(d1, d2, rv, t_inner, bounds, jitter, rv_jitter, gradient, porb_fixed, **common)

    # ---- start: the best joint least-squares solution from several starts ----
    starts = [dict(start)] if start is not None else joint_candidate_starts(prob, d1, rv, t_inner, pmin, pmax,
                                                                           float(asini_max), jit_max)
    try:
        st = joint_start(prob, starts)
    except FitError as exc:
        raise FitError(f"{target}: {exc}") from None
    if n_bins is not None and d1 is not None:  # paper Sect 2.3.5: fold the delays on the best period, bin
        p_fold = float(porb_fixed if porb_fixed is not None else st.porb)
        d1 = phase_bin(prob.d1, p_fold, n_bins)
        d2 = phase_bin(prob.d2, p_fold, n_bins) if d2 is not None else None
        prob = JointProblem(d1, d2, rv, t_inner, bounds, False, rv_jitter, False, p_fold, **common)
        st = joint_start(prob, [dict(st.info["start"], porb=p_fold)])
    settings = dict(porb_range=(pmin, pmax), seed=int(seed), n_chains=int(n_chains), n_steps=int(n_steps),
                    n_burn=int(n_burn), max_steps=int(max_steps), m1=float(m1), jitter=bool(prob.jitter),
                    rv_jitter=bool(prob.rv_jitter), gradient=bool(prob.gradient), marginalise_linear=True,
                    porb_fixed=prob.porb_fixed, n_bins=n_bins, max_period_factor=float(max_period_factor),
                    asini_max=float(asini_max), e_max=float(e_max), rhat_target=rhat_target,
                    ess_target=ess_target, t_inner=t_inner, de_fraction=float(de_fraction),
                    max_readapt=int(max_readapt), max_extension=float(max_extension),
                    error_scale=bool(prob.error_scale), asini_prior=str(asini_prior))
    rng = target_rng(seed, target, "fit")
    post = sample_posterior(prob, st, rng, n_chains=n_chains, n_steps=n_steps, n_burn=n_burn, max_steps=max_steps,
                            rhat_target=rhat_target, ess_target=ess_target, mixture=mixture,
                            columns=JOINT_SUMMARY_COLUMNS + ("tau0", "gradient"), de_fraction=de_fraction,
                            max_readapt=max_readapt, max_extension=max_extension)
    data = _with_t_ref(prob.d1, t_report)
    return JointFitResult(**_result_fields(target, prob, st, post, settings, data),
                          seconds=time.perf_counter() - clock, data2=d2, rv=rv, pulsators=2 if d2 is not None else 1)


def fit_table(delays: pd.DataFrame, **kwargs) -> pd.DataFrame:
    """:func:`fit_orbit` as a one-row DataFrame (the catalogue row)."""
    return pd.DataFrame([fit_orbit(delays, **kwargs).row()])
