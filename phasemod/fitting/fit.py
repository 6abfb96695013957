"""Orbit fitting of time delays: period search, analytic start, MCMC, posterior summary.

The hound's second half (paper Sect 2.2.2, 2.3, 3.2), one library call::

    result = fit_orbit(delays, seed=config_seed, target="KIC 9651065")
    result.summary["porb"], result.summary["porb_err_minus"], result.converged
    save_chains(result, "chains/KIC9651065.npz")

Steps
-----
1. **Period search**: amplitude spectrum of the weighted delays (after a
   weighted straight line is taken out, so a drift cannot masquerade as a long
   period) over the allowed period range; its highest peaks, the periods
   twice theirs (a peak may be the second harmonic of an eccentric orbit),
   and, where the range reaches beyond the data, a few periods longer than the
   data are all tried.
2. **Analytic start** (:mod:`phasemod.fitting.pm2`) at each candidate period, refined
   by weighted least squares (Levenberg-Marquardt) of the full model; the
   lowest chi^2 wins.  For periods longer than about the data, whose harmonics
   mean little, and again at the winning period (whose shape may sit in a
   local minimum, e.g. at the e bound when periastron falls between sparse
   segments), a compiled grid over (P, e, varpi, phi_p) with asini, tau0 and
   the gradient solved linearly at each node supplies further starts.
   Candidates with other periods within ``delta chi^2 < 9`` (in units of the
   best reduced chi^2 if that exceeds 1) are reported (``period_ambiguous``).
3. **MCMC** (:mod:`phasemod.fitting.mcmc`): Metropolis-Hastings chains from dispersed
   starts around that solution, proposal covariance from its curvature,
   adapted during burn-in only, convergence checked (split R-hat, ESS).
4. **Posterior summary**: medians and 15.9 / 84.1 per cent points of every
   parameter and of the derived mass function, K1 and minimum companion mass.

Model and parameters
--------------------
The model is the segment-averaged delay of paper eq 12 (exactly, see
:mod:`phasemod.fitting.likelihood`) plus ``tau0 + gradient (t - t_ref)``.  The sampler
works in parameters chosen for mixing (logarithms of P and asini straighten
the banana-shaped P-asini ridge of constant mass function that long orbits
have; the Jacobian keeps the priors uniform in P and asini); each maps
one-to-one to the reported ones:

=================  ==========================================  ==============================
sampled            meaning                                     prior (documented choice)
=================  ==========================================  ==============================
``ln_porb``        ln of the orbital period P [d]              P uniform on [porb_min, porb_max]
``ln_asini``       ln of a1 sin i / c [s]                      asini uniform on (0, asini_max]
``sqrt_e_cos_w``   sqrt(e) cos(varpi)                          uniform on the unit disc, i.e.
``sqrt_e_sin_w``   sqrt(e) sin(varpi)                          e uniform on [0, e_max), varpi
                                                               uniform on [0, 2 pi) (periodic)
``psi``            varpi - 2 pi phi_p [rad], the phase of the  uniform (periodic), i.e. phi_p
                   first harmonic: well defined even at e = 0  uniform on [0, 1) (periodic)
``jitter``         extra white noise s [s] (optional)          uniform |s| on [0, jitter_max]
``tau0``           offset [s]                                  flat (improper)
``gradient``       drift [s/d] (Sect 3.2)                      flat (improper)
=================  ==========================================  ==============================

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
fit.  :func:`predicted_rv` turns any fit into an RV curve with its band.

Noise: the likelihood uses the formal delay errors; with ``jitter=True`` a
white-noise term ``s`` is added in quadrature and marginalised (recommended
for real stars, whose segment errors are often too small: KIC 9651065 has
reduced chi^2 ~ 7).  ``flags["errors_underestimated"]`` reports a formal
chi^2 with p < 0.001 at the best fit.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
import pandas as pd
from scipy import optimize, stats

from phasemod import orbit
from phasemod.fitting import mcmc, pm2
from phasemod.photometry import spectrum
from phasemod.fitting.likelihood import (
    DelayData,
    RVData,
    loglike_kernel,
    loglike_marginal_kernel,
    orbit_model_kernel,
    phase_bin,
    rv_loglike_marginal_kernel,
    rv_shape_kernel,
)
from phasemod.seeding import target_rng

TWO_PI = 2.0 * np.pi

__all__ = [
    "FitResult",
    "FitError",
    "fit_orbit",
    "period_search",
    "initial_orbit",
    "save_chains",
    "load_chains",
    "fit_table",
    "SUMMARY_COLUMNS",
    "fit_joint",
    "JointFitResult",
    "predicted_rv",
    "JOINT_PHYSICAL",
    "JOINT_SUMMARY_COLUMNS",
]

#: Names of the full sampling vector (see the module docstring).
SAMPLED = ("ln_porb", "ln_asini", "sqrt_e_cos_w", "sqrt_e_sin_w", "psi", "jitter", "tau0", "gradient")
_P, _A, _X, _Y, _PSI, _JIT, _TAU0, _GRAD = range(8)

#: Reported parameters, in the order of ``FitResult.chains``.
PHYSICAL = ("porb", "asini", "e", "varpi", "phi_p", "t_p", "tau0", "gradient", "jitter",
            "mass_function", "k1", "m2_min")

#: Parameters summarised with ``_err_minus`` / ``_err_plus`` in the catalogue row.
SUMMARY_COLUMNS = ("porb", "asini", "e", "varpi", "phi_p", "t_p", "gradient", "tau0", "jitter",
                   "mass_function", "k1", "m2_min")

#: Periodic reported parameters and their periods.
_CIRCULAR = {"varpi": TWO_PI, "phi_p": 1.0}

#: Percentiles of the summaries (DESIGN.md: 15.9 / 84.1 per cent points).
PERCENTILES = (15.9, 50.0, 84.1)


class FitError(ValueError):
    """The delays cannot be fitted (too few points, no usable period range, ...)."""


# --------------------------------------------------------------------------
# The compiled log-posterior over the sampling parameters
# --------------------------------------------------------------------------
@numba.njit(cache=True)
def _log_post_kernel(theta, free, template, t, tau, err, half, t_ref, bounds, marginal, use_gradient,
                     out, blobs):
    """ln posterior (up to a constant) of each row of ``theta``; blobs get (tau0, grad) conditionals."""
    work = np.empty(t.size)
    lin = np.zeros(5)
    full = template.copy()
    for c in range(theta.shape[0]):
        for j in range(free.size):
            full[free[j]] = theta[c, j]
        porb, asini, x, y, psi, jitter = np.exp(full[0]), np.exp(full[1]), full[2], full[3], full[4], full[5]
        e = x * x + y * y
        inside = (bounds[0] <= porb <= bounds[1]) and (0.0 < asini <= bounds[2]) and e < bounds[3] \
            and abs(jitter) <= bounds[4]
        if not inside:
            out[c] = -np.inf
            continue
        varpi = np.arctan2(y, x)
        tp = t_ref + (varpi - psi) / (2.0 * np.pi) * porb
        # uniform priors in P and asini: the Jacobian of the log parameters is P * asini
        log_jac = full[0] + full[1]
        if marginal:
            out[c] = log_jac + loglike_marginal_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp,
                                                       jitter, use_gradient, work, lin)
            for k in range(5):
                blobs[c, k] = lin[k]
        else:
            grad = full[7] if use_gradient else 0.0
            out[c] = log_jac + loglike_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp, full[6],
                                              grad, jitter, work)


@numba.njit(cache=True)
def _grid_kernel(t, tau, err, half, t_ref, porbs, es, varpis, phips, use_gradient, out, amp):
    """Chi^2 on a grid of (P, e, varpi, phi_p), profiled over asini, tau0 (and gradient).

    Given the four nonlinear elements the model is linear,
    ``asini * f(t) + tau0 + gradient (t - t_ref)``, so each grid point costs one
    unit-amplitude model and a 3 x 3 weighted least-squares solve.
    """
    f = np.empty(t.size)
    k = 3 if use_gradient else 2
    for ip in range(porbs.size):
        for ie in range(es.size):
            for iw in range(varpis.size):
                for jp in range(phips.size):
                    tp = t_ref + phips[jp] * porbs[ip]
                    orbit_model_kernel(t, half, porbs[ip], 1.0, es[ie], varpis[iw], tp, f)
                    a = np.zeros((3, 3))
                    b = np.zeros(3)
                    rr = 0.0
                    for i in range(t.size):
                        w = 1.0 / (err[i] * err[i])
                        x0, x1, x2 = f[i], 1.0, t[i] - t_ref
                        a[0, 0] += w * x0 * x0
                        a[0, 1] += w * x0 * x1
                        a[0, 2] += w * x0 * x2
                        a[1, 1] += w
                        a[1, 2] += w * x2
                        a[2, 2] += w * x2 * x2
                        b[0] += w * x0 * tau[i]
                        b[1] += w * tau[i]
                        b[2] += w * x2 * tau[i]
                        rr += w * tau[i] * tau[i]
                    a[1, 0], a[2, 0], a[2, 1] = a[0, 1], a[0, 2], a[1, 2]
                    sol = np.linalg.solve(a[:k, :k] + 1e-12 * np.eye(k) * a[1, 1], b[:k])
                    out[ip, ie, iw, jp] = rr - np.dot(b[:k], sol)
                    amp[ip, ie, iw, jp] = sol[0]


def _grid_starts(data: DelayData, prob, porbs, n_best=3):
    """Best points of a coarse (P, e, varpi, phi_p) grid as physical start dicts."""
    es = np.array([0.1, 0.4, 0.7, 0.9])
    varpis = np.arange(8) * (TWO_PI / 8)
    phips = np.arange(16) / 16.0
    porbs = np.asarray(porbs, dtype=float)
    out = np.empty((porbs.size, es.size, varpis.size, phips.size))
    amp = np.empty_like(out)
    _grid_kernel(data.time, data.tau, data.tau_err, data.half_window, data.t_ref, porbs, es, varpis, phips,
                 prob.gradient, out, amp)
    starts = []
    for flat in np.argsort(out, axis=None)[: 4 * n_best]:
        ip, ie, iw, jp = np.unravel_index(flat, out.shape)
        a, w = amp[ip, ie, iw, jp], varpis[iw]
        if a < 0:  # a negative amplitude is the orbit with varpi + pi
            a, w = -a, w + np.pi
        start = {"porb": porbs[ip], "asini": min(a, 0.9 * prob.asini_max), "e": es[ie],
                 "varpi": np.mod(w, TWO_PI), "phi_p": phips[jp], "tau0": 0.0, "gradient": 0.0}
        if all(abs(start["porb"] / s["porb"] - 1) > 0.01 or abs(start["e"] - s["e"]) > 0.01 for s in starts):
            starts.append(start)
        if len(starts) == n_best:
            break
    return starts


@dataclass
class _Problem:
    """Data, bounds and which parameters are sampled: the pieces the kernels need."""

    data: DelayData
    porb_min: float
    porb_max: float
    asini_max: float
    e_max: float
    jitter_max: float
    jitter: bool
    gradient: bool
    marginal: bool
    porb_fixed: float | None

    def __post_init__(self):
        free = [_A, _X, _Y, _PSI] if self.porb_fixed is not None else [_P, _A, _X, _Y, _PSI]
        if self.jitter:
            free.append(_JIT)
        if not self.marginal:
            free.append(_TAU0)
            if self.gradient:
                free.append(_GRAD)
        self.free = np.array(free, dtype=np.int64)
        self.names = [SAMPLED[k] for k in free]
        self.bounds = np.array([self.porb_min, self.porb_max, self.asini_max, self.e_max, self.jitter_max])
        self.template = np.zeros(8)
        if self.porb_fixed is not None:
            self.template[_P] = np.log(self.porb_fixed)
            # exp(log(P)) need not give P back to the last bit
            self.bounds[0], self.bounds[1] = self.porb_fixed * (1 - 1e-12), self.porb_fixed * (1 + 1e-12)

    def full(self, theta):
        """(n, k) sampled -> (n, 8) full vectors."""
        theta = np.atleast_2d(theta)
        out = np.tile(self.template, (theta.shape[0], 1))
        out[:, self.free] = theta
        return out

    def log_prob(self, theta):
        """Vectorised ln posterior for :func:`phasemod.fitting.mcmc.sample`; blobs: tau0/gradient conditionals."""
        theta = np.ascontiguousarray(np.atleast_2d(theta), dtype=np.float64)
        out = np.empty(theta.shape[0])
        blobs = np.zeros((theta.shape[0], 5))
        d = self.data
        _log_post_kernel(theta, self.free, self.template, d.time, d.tau, d.tau_err, d.half_window, d.t_ref,
                         self.bounds, self.marginal, self.gradient, out, blobs)
        return (out, blobs) if self.marginal else out


# --------------------------------------------------------------------------
# Start: period search, PM2, least squares
# --------------------------------------------------------------------------
def _weighted_line(data: DelayData):
    """Weighted straight-line fit (offset, slope [s/d]) of the delays about t_ref."""
    w = 1.0 / data.tau_err**2
    u = data.time - data.t_ref
    design = np.column_stack([np.ones_like(u), u]) * np.sqrt(w)[:, None]
    coef, *_ = np.linalg.lstsq(design, data.tau * np.sqrt(w), rcond=None)
    return coef


def period_search(data: DelayData, porb_min, porb_max, n_peaks=3, oversample=10, detrend=True):
    """Highest peaks of the amplitude spectrum of the weighted delays.

    Parameters
    ----------
    data : DelayData
        The delays.
    porb_min, porb_max : float
        Allowed period range [d].
    n_peaks : int, optional
        How many local maxima to return, highest first (at least 1/T apart).
    oversample : float, optional
        Grid points per 1/T; each peak is then refined to the local maximum.
    detrend : bool, optional
        Take out a weighted straight line first.

    Returns
    -------
    list of dict
        ``frequency`` [c/d], ``porb`` [d], ``amplitude`` [s], highest first.
    """
    tau = data.tau
    if detrend:
        c0, c1 = _weighted_line(data)
        tau = tau - c0 - c1 * (data.time - data.t_ref)
    w = 1.0 / data.tau_err**2
    fmin, fmax = 1.0 / porb_max, 1.0 / porb_min
    freq, amp = spectrum.amplitude_spectrum(data.time, tau, fmin=fmin, fmax=fmax, oversample=oversample,
                                            weights=w)
    # local maxima (the grid ends count when they are the highest point)
    inner = np.flatnonzero((amp[1:-1] >= amp[:-2]) & (amp[1:-1] >= amp[2:])) + 1
    cands = np.concatenate([inner, [0, amp.size - 1]])
    cands = cands[np.argsort(amp[cands])[::-1]]
    span = data.time.max() - data.time.min()
    picked = []
    for k in cands:
        if all(abs(freq[k] - freq[j]) > 1.0 / span for j in picked):
            picked.append(k)
        if len(picked) == n_peaks:
            break
    out = []
    step = freq[1] - freq[0] if freq.size > 1 else 1.0 / (oversample * span)
    for k in picked:
        lo, hi = max(freq[k] - step, fmin), min(freq[k] + step, fmax)
        if hi > lo:
            res = optimize.minimize_scalar(lambda f: -spectrum.amplitude_at(data.time, tau, f, weights=w),
                                           bounds=(lo, hi), method="bounded", options={"xatol": step * 1e-3})
            f0, a0 = float(res.x), float(-res.fun)
        else:
            f0, a0 = float(freq[k]), float(amp[k])
        out.append({"frequency": f0, "porb": 1.0 / f0, "amplitude": a0})
    return out


def _to_q(porb, asini, e, varpi, phi_p, tau0, gradient):
    """Physical start -> least-squares vector [P, a, x, y, psi, tau0, gradient]."""
    r = np.sqrt(max(e, 0.0))
    psi = varpi - TWO_PI * phi_p
    return np.array([porb, asini, r * np.cos(varpi), r * np.sin(varpi), psi, tau0, gradient])


def _q_model(q, data: DelayData, e_max):
    """Model delays [s] of a least-squares vector (e clipped below e_max)."""
    porb, asini, x, y, psi, tau0, grad = q
    e = x * x + y * y
    if e >= e_max:
        f = np.sqrt((e_max - 1e-9) / e)
        x, y, e = x * f, y * f, e_max - 1e-9
    varpi = np.arctan2(y, x)
    tp = data.t_ref + (varpi - psi) / TWO_PI * porb
    out = np.empty(data.n)
    orbit_model_kernel(data.time, data.half_window, porb, asini, e, varpi, tp, out)
    return out + tau0 + grad * (data.time - data.t_ref)


def _least_squares(q0, data: DelayData, prob: _Problem, err):
    """Weighted least squares from q0 (P and gradient held if not free). Returns (q, chi2, J).

    Levenberg-Marquardt (MINPACK) without box constraints, which is several
    times faster here than a bounded trust-region method; the bounds act inside
    the model instead: P is clipped to its range, e to below e_max (in
    :func:`_q_model`), and a negative amplitude is the same orbit with
    varpi + pi, folded back at the end.
    """
    free = np.array([prob.porb_fixed is None, True, True, True, True, True, prob.gradient])
    q0 = np.array(q0, dtype=float)
    if prob.porb_fixed is not None:
        q0[0] = prob.porb_fixed
    if not prob.gradient:
        q0[6] = 0.0
    q0[0] = np.clip(q0[0], prob.porb_min, prob.porb_max)

    def full(p):
        q = q0.copy()
        q[free] = p
        q[0] = min(max(q[0], prob.porb_min), prob.porb_max)
        return q

    def resid(p):
        return (data.tau - _q_model(full(p), data, prob.e_max)) / err

    try:
        sol = optimize.least_squares(resid, q0[free], method="lm", x_scale="jac", max_nfev=20 * free.sum())
    except ValueError:
        return q0, np.inf, None
    q = full(sol.x)
    if q[1] < 0:  # -a sin(f + w) = a sin(f + w + pi): same orbit, varpi + pi (psi moves with it)
        q[1], q[2], q[3], q[4] = -q[1], -q[2], -q[3], q[4] + np.pi
    e = q[2] ** 2 + q[3] ** 2
    if e >= prob.e_max:
        q[2:4] *= np.sqrt((prob.e_max - 1e-9) / e)
    if not (np.all(np.isfinite(q)) and q[1] <= prob.asini_max):
        return q0, np.inf, None
    r = resid(q[free])
    jac = np.zeros((data.n, 7))
    jac[:, free] = sol.jac
    return q, float(r @ r), jac


def _pm2_start(data: DelayData, porb, gradient):
    """PM2 at one period -> physical start dict (falls back to a circular orbit)."""
    try:
        s = pm2.pm2_orbit(data.time, data.tau, data.tau_err, porb, data.t_ref,
                          segment_length=float(np.median(data.segment_length)), gradient=gradient)
        e = min(s["e"], 0.9)
        return {"porb": porb, "asini": s["asini"], "e": e, "varpi": s["varpi"], "phi_p": s["phi_p"],
                "tau0": s["offset"], "gradient": s["gradient"]}
    except (ValueError, np.linalg.LinAlgError):
        c0, c1 = _weighted_line(data)
        return {"porb": porb, "asini": 0.5 * np.ptp(data.tau), "e": 0.1, "varpi": np.pi, "phi_p": 0.0,
                "tau0": c0, "gradient": c1 if gradient else 0.0}


def _jitter_estimate(resid, err, n_par):
    """s >= 0 with sum r^2 / (sigma^2 + s^2) = N - n_par (0 if chi^2 is already small enough)."""
    dof = max(resid.size - n_par, 1)
    if np.sum((resid / err) ** 2) <= dof:
        return 0.0
    f = lambda s: np.sum(resid**2 / (err**2 + s * s)) - dof  # noqa: E731
    hi = np.std(resid) * 10 + 1e-9
    return float(optimize.brentq(f, 0.0, hi)) if f(hi) < 0 else float(hi)


def initial_orbit(data: DelayData, prob: _Problem, n_peaks=3):
    """Best least-squares orbit over the candidate periods (module docstring, steps 1-2).

    Returns
    -------
    best : dict
        ``q`` (least-squares vector), ``chi2``, ``jac``, ``jitter`` (estimate
        [s]), ``pm2`` (the analytic start), ``porb``.
    candidates : list of dict
        Every candidate tried: ``porb_start``, ``porb``, ``chi2``, ``source``.
    peaks : list of dict
        The period search's peaks.
    """
    span = data.time.max() - data.time.min()
    peaks = []
    if prob.porb_fixed is not None:
        trials = [(prob.porb_fixed, "fixed")]
    else:
        peaks = period_search(data, prob.porb_min, prob.porb_max, n_peaks=n_peaks)
        trials = []
        for p in peaks:
            trials += [(p["porb"], "peak"), (2.0 * p["porb"], "2 x peak")]
        kept = []
        for p, src in trials:
            if prob.porb_min <= p <= prob.porb_max and all(abs(p / k - 1) > 0.02 for k, _ in kept):
                kept.append((p, src))
        trials = kept
        if prob.porb_max > 0.67 * span:  # a denser grid of long periods for the grid search
            trials += [(p, "long") for p in np.geomspace(max(prob.porb_min, 0.67 * span), prob.porb_max, 6)]
    if not trials:
        raise FitError("no candidate period inside the allowed range")
    candidates, best = [], None
    starts = []
    for p, src in trials:
        if src == "long":
            continue
        starts.append((_pm2_start(data, p, prob.gradient), src))
    long_periods = [p for p, src in trials if src == "long"]
    if long_periods:  # the harmonics of a fraction of an orbit say little: search a grid instead
        starts += [(g, "long") for g in _grid_starts(data, prob, long_periods)]
    for start, src in starts:
        q, chi2, jac = _least_squares(_to_q(**start), data, prob, data.tau_err)
        candidates.append({"porb_start": float(start["porb"]), "porb": float(q[0]), "chi2": chi2,
                           "source": src})
        if jac is not None and (best is None or chi2 < best["chi2"]):
            best = {"q": q, "chi2": chi2, "jac": jac, "pm2": start if src != "long" else None,
                    "porb": float(q[0])}
    if best is None:
        raise FitError("the least-squares fit failed at every candidate period")
    # the shape at the winning period can still sit in a local minimum (e.g. at the
    # e bound when periastron falls between sparse segments): try a shape grid there
    for start in _grid_starts(data, prob, [best["porb"]]):
        q, chi2, jac = _least_squares(_to_q(**start), data, prob, data.tau_err)
        candidates.append({"porb_start": float(start["porb"]), "porb": float(q[0]), "chi2": chi2,
                           "source": "shape"})
        if jac is not None and chi2 < best["chi2"] - 1e-6:
            best.update(q=q, chi2=chi2, jac=jac, porb=float(q[0]))
    n_par = 6 + int(prob.gradient) - int(prob.porb_fixed is not None)
    resid = data.tau - _q_model(best["q"], data, prob.e_max)
    best["jitter"] = _jitter_estimate(resid, data.tau_err, n_par) if prob.jitter else 0.0
    if best["jitter"] > 0:  # refit with the inflated errors: a better centre and curvature
        err = np.sqrt(data.tau_err**2 + best["jitter"] ** 2)
        q, chi2, jac = _least_squares(best["q"], data, prob, err)
        if jac is not None:
            best.update(q=q, jac=jac, porb=float(q[0]))
    return best, candidates, peaks


def _start_covariance(best, prob: _Problem):
    """Covariance guess of the sampled parameters from the least-squares curvature.

    ``(J^T J + R)^-1`` with a weak ridge R (the prior widths) so that
    directions the data do not constrain (varpi at e = 0) stay finite.
    """
    d = prob.data
    tau_width = 10 * np.ptp(d.tau) + 1.0
    widths = np.array([0.5 * (prob.porb_max - prob.porb_min) + 1e-3 * prob.porb_max, 0.5 * prob.asini_max,
                       0.5, 0.5, np.pi, tau_width, tau_width / max(d.span, 1.0)])
    jac = best["jac"]
    jtj = jac.T @ jac + np.diag(1.0 / widths**2)
    cov_q = np.linalg.pinv(jtj)
    # P and asini are sampled as logarithms: d ln x = dx / x
    dlog = np.ones(7)
    dlog[0], dlog[1] = 1.0 / best["q"][0], 1.0 / max(best["q"][1], 1e-6)
    cov_q = cov_q * np.outer(dlog, dlog)
    # q index -> sampled index
    q_index = {_P: 0, _A: 1, _X: 2, _Y: 3, _PSI: 4, _TAU0: 5, _GRAD: 6}
    k = len(prob.free)
    cov = np.zeros((k, k))
    for i, fi in enumerate(prob.free):
        for j, fj in enumerate(prob.free):
            if fi in q_index and fj in q_index:
                cov[i, j] = cov_q[q_index[fi], q_index[fj]]
    if prob.jitter:
        i = list(prob.free).index(_JIT)
        sd = best["jitter"] / np.sqrt(2.0 * d.n) * 2.0 + 0.05 * np.median(d.tau_err)
        cov[i, i] = sd**2
    return cov


def _dispersed_starts(centre, cov, prob: _Problem, n_chains, rng, spread=2.0):
    """n_chains starting points ~ N(centre, spread^2 cov) with finite posterior."""
    chol = np.linalg.cholesky(mcmc._regularise(cov, np.full(len(centre), 1e-12)))
    starts = []
    for _ in range(n_chains):
        for attempt in range(200):
            f = spread if attempt < 100 else spread * 0.1
            x = centre + f * chol @ rng.standard_normal(len(centre))
            lp = prob.log_prob(x[None, :])
            lp = lp[0] if isinstance(lp, tuple) else lp
            if np.isfinite(lp[0]):
                break
        else:
            x = centre.copy()
        starts.append(x)
    return np.array(starts)


# --------------------------------------------------------------------------
# Posterior summaries
# --------------------------------------------------------------------------
def _centre_circular(x, period):
    """Samples of a periodic quantity unwrapped around their circular mean (mean in [0, period))."""
    ang = TWO_PI / period * np.asarray(x, dtype=float)
    mean = np.mod(np.arctan2(np.mean(np.sin(ang)), np.mean(np.cos(ang))), TWO_PI)
    return (mean + np.mod(ang - mean + np.pi, TWO_PI) - np.pi) * period / TWO_PI


def _summarise(name, x):
    """Median and the 15.9 / 84.1 per cent points as (value, err_minus, err_plus)."""
    x = np.asarray(x, dtype=float).ravel()
    if name in _CIRCULAR:
        x = _centre_circular(x, _CIRCULAR[name])
    lo, med, hi = np.percentile(x, PERCENTILES)
    if name in _CIRCULAR:
        shift = np.mod(med, _CIRCULAR[name]) - med
        lo, med, hi = lo + shift, med + shift, hi + shift
    return float(med), float(med - lo), float(hi - med)


@dataclass
class FitResult:
    """Outcome of :func:`fit_orbit`.

    Attributes
    ----------
    target : str
        Target id.
    summary : dict
        ``<col>``, ``<col>_err_minus``, ``<col>_err_plus`` for every
        :data:`SUMMARY_COLUMNS` entry (units as DESIGN.md: porb [d], asini [s],
        varpi [rad], phi_p [0, 1), t_p [BJD - 2400000], gradient [s/d], tau0
        [s], jitter [s], mass_function [Msun], k1 [km/s], m2_min [Msun]).
    t_ref : float
        Reference time [d] of phi_p and of the gradient term.
    chains : numpy.ndarray, shape (n_chains, n_steps, len(PHYSICAL))
        Posterior samples of the reported parameters, per chain.
    names : tuple of str
        :data:`PHYSICAL`, the last axis of ``chains``.
    sampler : phasemod.fitting.mcmc.SamplerResult
        The raw sampler output (sampling parameters) and its diagnostics.
    converged : bool
        R-hat < target and ESS >= target for every sampled and reported parameter.
    rhat_max, ess_min : float
        Worst R-hat and smallest ESS over those parameters.
    rhat, ess : dict
        Per reported parameter.
    acceptance : numpy.ndarray
        Production acceptance rate of each chain.
    flags : dict
        ``p_longer_than_data``, ``prior_limited`` (list), ``period_ambiguous``,
        ``period_alternatives`` (list of periods [d]), ``errors_underestimated``,
        ``porb_fixed``, ``binned``, ``jitter_fitted``.
    fit_stats : dict
        ``chi2`` (formal errors) and ``chi2_red`` at the best sample, ``n_data``,
        ``n_par``, ``p_value``.
    start : dict
        The analytic (PM2) start, the least-squares solution and the period search.
    settings : dict
        Every option of the fit.
    data : DelayData
        The delays that were fitted.
    message : str
        The sampler's convergence message plus any warnings.
    """

    target: str
    summary: dict
    t_ref: float
    chains: np.ndarray
    names: tuple
    sampler: mcmc.SamplerResult
    converged: bool
    rhat_max: float
    ess_min: float
    rhat: dict
    ess: dict
    acceptance: np.ndarray
    flags: dict
    fit_stats: dict
    start: dict
    settings: dict
    data: DelayData
    message: str = ""
    seconds: float = 0.0

    def samples(self, name) -> np.ndarray:
        """All chains pooled for one reported parameter."""
        return self.chains[:, :, self.names.index(name)].ravel()

    def row(self) -> dict:
        """One catalogue row (DESIGN.md candidates columns plus fit diagnostics)."""
        out = {"target": self.target}
        out.update(self.summary)
        out.update(
            t_ref=self.t_ref,
            m1=self.settings["m1"],
            rhat_max=self.rhat_max,
            ess_min=self.ess_min,
            converged=self.converged,
            acceptance=float(np.mean(self.acceptance)),
            n_segments=int(self.data.n),
            segment_days=float(np.median(self.data.segment_length)),
            chi2_red=self.fit_stats["chi2_red"],
            p_longer_than_data=self.flags["p_longer_than_data"],
            period_ambiguous=self.flags["period_ambiguous"],
            prior_limited=";".join(self.flags["prior_limited"]),
            errors_underestimated=self.flags["errors_underestimated"],
            jitter_fitted=self.flags["jitter_fitted"],
            fit_message=self.message,
        )
        return out


# --------------------------------------------------------------------------
# The library call
# --------------------------------------------------------------------------
def fit_orbit(
    delays,
    porb_range=None,
    seed=0,
    target="",
    n_chains=4,
    n_steps=2500,
    n_burn=2000,
    max_steps=20000,
    m1=1.8,
    segment_length=None,
    t_ref=None,
    jitter=False,
    gradient=True,
    marginalise_linear=True,
    porb_fixed=None,
    n_bins=None,
    max_period_factor=4.0,
    asini_max=None,
    e_max=0.99,
    rhat_target=1.01,
    ess_target=400,
    mixture=None,
):
    """Fit a Keplerian orbit to time delays: period search, PM2 start, MCMC.

    Parameters
    ----------
    delays : pandas.DataFrame or DelayData
        A :func:`phasemod.timedelays.timedelay.measure_time_delays` table (the rows with
        ``mode == "mean"`` are used) or a :class:`~phasemod.fitting.likelihood.DelayData`.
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
        Production steps per chain before the first convergence check (and per
        extension).
    n_burn : int, optional
        Burn-in steps per chain (pilot blocks).
    max_steps : int, optional
        Most production steps per chain; a run still unconverged then is flagged.
    m1 : float, optional
        Primary mass [Msun] for ``m2_min``.
    segment_length : float or array_like, optional
        Averaging window [d] of each delay; default from the table
        (:meth:`DelayData.from_table`).  0 switches the undersampling
        correction off (instantaneous model).
    t_ref : float, optional
        Reference time [d] of phi_p and of the gradient; default the table's
        ``attrs["t_ref"]`` (mid-point of the light curve).
    jitter : bool, optional
        Fit an extra white-noise term (see the module docstring).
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

    Returns
    -------
    FitResult

    Raises
    ------
    FitError
        Too few delays, an empty period range, or no least-squares solution.
    """
    import time as _time

    clock = _time.perf_counter()
    if isinstance(delays, DelayData):
        data = delays if t_ref is None else DelayData(delays.time, delays.tau, delays.tau_err,
                                                      delays.segment_length, t_ref, delays.meta)
        if segment_length is not None:
            data = DelayData(data.time, data.tau, data.tau_err, segment_length, data.t_ref, data.meta)
    else:
        data = DelayData.from_table(delays, segment_length=segment_length, t_ref=t_ref,
                                    name=f"delays of {target!r}")
    # The sampler measures phases and the drift from the weighted mean time of the
    # data, where they are least correlated with P; results are converted back to t_ref.
    t_report = data.t_ref
    w = 1.0 / data.tau_err**2
    t_inner = float(np.sum(w * data.time) / np.sum(w))
    report_data = data
    data = DelayData(data.time, data.tau, data.tau_err, data.segment_length, t_inner, data.meta)
    n_min = 8 + int(jitter)
    if data.n < n_min:
        raise FitError(f"{target}: {data.n} time delays are too few for an orbit fit (need {n_min})")
    span = data.span
    seg = float(np.median(data.segment_length))
    spacing = float(np.median(np.diff(data.time)))
    if porb_range is None:
        porb_range = (2.0 * max(seg, spacing), max_period_factor * span)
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
                    rhat_target=rhat_target, ess_target=ess_target, segment_length_median=seg)
    jitter_max = 10.0 * np.std(data.tau) + 10.0 * np.median(data.tau_err)
    prob = _Problem(data, pmin, pmax, float(asini_max), float(e_max), jitter_max, bool(jitter),
                    bool(gradient), bool(marginalise_linear), porb_fixed)
    best, candidates, peaks = initial_orbit(data, prob)

    if n_bins is not None:  # paper Sect 2.3.5: fold on the best period, bin, fit the shape
        if jitter:
            raise FitError(f"{target}: jitter cannot be fitted to phase-binned delays (it acts per segment)")
        p_fold = float(porb_fixed if porb_fixed is not None else best["porb"])
        data = phase_bin(data, p_fold, n_bins)
        report_data = DelayData(data.time, data.tau, data.tau_err, data.segment_length, t_report, data.meta)
        prob = _Problem(data, pmin, pmax, float(asini_max), float(e_max), jitter_max, False, False,
                        bool(marginalise_linear), p_fold)
        q = best["q"].copy()
        q[0], q[6] = p_fold, 0.0
        q, chi2, jac = _least_squares(q, data, prob, data.tau_err)
        best = dict(best, q=q, chi2=chi2, jac=jac, porb=p_fold)

    rng = target_rng(seed, target, "fit")
    q = best["q"]
    full0 = np.array([np.log(q[0]), np.log(max(q[1], 1e-6)), q[2], q[3], q[4], best["jitter"], q[5],
                      q[6] if prob.gradient else 0.0])
    if prob.porb_fixed is not None:
        full0[_P] = np.log(prob.porb_fixed)
    centre = full0[prob.free]
    cov = _start_covariance(best, prob)
    x0 = _dispersed_starts(centre, cov, prob, int(n_chains), rng)
    floor = np.array([{_P: 1e-9, _A: 1e-8, _X: 1e-5, _Y: 1e-5, _PSI: 1e-5, _JIT: 1e-4, _TAU0: 1e-6,
                       _GRAD: 1e-9}[k] for k in prob.free])
    periodic = {prob.names.index("psi"): TWO_PI}

    def derived(ch):  # every reported function of the sampled parameters must converge too
        full = prob.full(ch.reshape(-1, ch.shape[-1])).reshape(ch.shape[:2] + (8,))
        porb, asini = np.exp(full[..., _P]), np.exp(full[..., _A])
        x, y, psi = full[..., _X], full[..., _Y], full[..., _PSI]
        varpi = np.arctan2(y, x)
        phi_c = _centre_circular((data.t_ref - t_report) / porb + (varpi - psi) / TWO_PI, 1.0)
        out = {"asini": asini, "e": x * x + y * y, "varpi": _centre_circular(varpi, TWO_PI), "phi_p": phi_c,
               "t_p": t_report + phi_c * porb, "mass_function": orbit.mass_function(porb, asini)}
        if prob.porb_fixed is None:
            out["porb"] = porb
        return out

    res = mcmc.sample(prob.log_prob, x0, cov, rng, n_steps=n_steps, n_burn=n_burn, max_steps=max_steps,
                      names=prob.names, periodic=periodic, rhat_target=rhat_target, ess_target=ess_target,
                      floor=floor, derived=derived, mixture=mixture)

    chains = _physical_chains(res, prob, float(m1), rng, t_report)
    names = PHYSICAL
    summary = {}
    for k, name in enumerate(names):
        v, lo, hi = _summarise(name, chains[:, :, k])
        summary[name], summary[name + "_err_minus"], summary[name + "_err_plus"] = v, lo, hi

    # convergence of every reported quantity (circular ones centred), on top of the sampler's own check
    report = ["asini", "e", "varpi", "phi_p", "t_p", "tau0", "mass_function"]
    if prob.porb_fixed is None:
        report.append("porb")
    if prob.gradient:
        report.append("gradient")
    if jitter:
        report.append("jitter")
    rhat, ess = {}, {}
    for name in report:
        x = chains[:, :, names.index(name)]
        if name in _CIRCULAR:
            x = _centre_circular(x, _CIRCULAR[name])
        rhat[name] = mcmc.split_rhat(x)
        ess[name] = min(mcmc.ess_bulk(x), mcmc.ess_tail(x))
    rhat_max = max(res.rhat_max, max(rhat.values()))
    ess_min = min(res.ess_min, min(ess.values()))
    converged = bool(rhat_max < rhat_target and ess_min >= ess_target)

    flags, fit_stats = _flags_and_stats(res, prob, chains, names, summary, candidates, best, span,
                                        report_data)
    message = res.message
    if res.converged and not converged:  # the sampler's own criteria passed, a drawn quantity did not
        worst = max(rhat, key=rhat.get)
        message = (f"NOT converged: {worst} R-hat {rhat[worst]:.4f}, ESS {min(ess.values()):.0f} "
                   f"(sampler: {res.message})")
    if not converged:
        message = "WARNING " + message
    lsq_names = ("porb", "asini", "sqrt_e_cos_w", "sqrt_e_sin_w", "psi", "tau0", "gradient")
    start = {"pm2": best["pm2"], "least_squares": dict(zip(lsq_names, map(float, best["q"]))),
             "chi2": best["chi2"], "jitter": best["jitter"], "peaks": peaks, "candidates": candidates}
    return FitResult(target=str(target), summary=summary, t_ref=t_report, chains=chains, names=names,
                     sampler=res, converged=converged, rhat_max=float(rhat_max), ess_min=float(ess_min),
                     rhat=rhat, ess=ess, acceptance=res.acceptance, flags=flags, fit_stats=fit_stats,
                     start=start, settings=settings, data=report_data, message=message,
                     seconds=_time.perf_counter() - clock)


def _physical_chains(res: mcmc.SamplerResult, prob: _Problem, m1, rng, t_report):
    """Sampled chains -> (n_chains, n_steps, len(PHYSICAL)) reported parameters (phases about t_report)."""
    full = prob.full(res.flat()).reshape(res.chains.shape[:2] + (8,))
    porb, asini = np.exp(full[..., _P]), np.exp(full[..., _A])
    x, y, psi, jit = (full[..., k] for k in (_X, _Y, _PSI, _JIT))
    e = x * x + y * y
    varpi = np.mod(np.arctan2(y, x), TWO_PI)
    t_inner = prob.data.t_ref
    if prob.marginal:
        # exact conditional Gaussian of (tau0, gradient) given each sample's orbit
        b = res.blobs
        z1, z2 = rng.standard_normal(b.shape[:2]), rng.standard_normal(b.shape[:2])
        sd0 = np.sqrt(b[..., 2])
        tau0 = b[..., 0] + sd0 * z1
        sd1 = np.sqrt(np.maximum(b[..., 4] - b[..., 3] ** 2 / b[..., 2], 0.0))  # gradient given tau0
        grad = b[..., 1] + b[..., 3] / sd0 * z1 + sd1 * z2
    else:
        tau0, grad = full[..., _TAU0], full[..., _GRAD]
    tau0 = tau0 + grad * (t_report - t_inner)  # offset of the drift line at t_report
    # periastron: t_p = t_inner + phi_inner P; phi_p about t_report, unwrapped around its
    # circular mean so that t_p = t_report + phi_p P is continuous
    t_p_inner = t_inner + (varpi - psi) / TWO_PI * porb
    phi_c = _centre_circular((t_p_inner - t_report) / porb, 1.0)
    phi_p = np.mod(phi_c, 1.0)
    t_p = t_report + phi_c * porb
    fm = orbit.mass_function(porb, asini)
    k1 = orbit.semi_amplitude(porb, asini, e)
    m2 = orbit.min_companion_mass(fm, m1)
    return np.stack([porb, asini, e, varpi, phi_p, t_p, tau0, grad, np.abs(jit), fm, k1, m2], axis=-1)


def _flags_and_stats(res, prob: _Problem, chains, names, summary, candidates, best, span, d):
    """Honesty flags (bounds, long periods, ambiguous periods) and goodness of fit.

    ``d`` is the data with the reported t_ref, as in ``chains``.
    """

    def col(n):
        return chains[:, :, names.index(n)].ravel()

    limited = []
    if prob.porb_fixed is None:  # more than 0.5 per cent of the posterior within 2 per cent of a bound
        p_lo, p_hi = np.percentile(col("porb"), [0.5, 99.5])
        if p_hi > prob.porb_max / 1.02 or p_lo < prob.porb_min * 1.02:
            limited.append("porb")
    if np.percentile(col("asini"), 99.5) > 0.98 * prob.asini_max:
        limited.append("asini")
    if np.percentile(col("e"), 99.5) > prob.e_max - 0.01:
        limited.append("e")
    if prob.jitter and np.percentile(col("jitter"), 99.5) > 0.98 * prob.jitter_max:
        limited.append("jitter")
    # alternatives: other periods whose least-squares chi^2 is within 9 of the best
    # (in units of the best fit's reduced chi^2, for delays with too-small errors)
    scale = max(best["chi2"] / max(d.n - 7, 1), 1.0)
    alternatives = sorted({round(c["porb"], 6) for c in candidates
                           if np.isfinite(c["chi2"]) and (c["chi2"] - best["chi2"]) / scale < 9.0
                           and abs(c["porb"] / best["porb"] - 1.0) > 0.05})
    # goodness of fit at the best sample, with the formal errors
    k = int(np.argmax(res.log_prob.ravel()))
    row = chains.reshape(-1, chains.shape[-1])[k]
    model = np.empty(d.n)
    orbit_model_kernel(d.time, d.half_window, row[0], row[1], row[2], row[3], d.t_ref + row[4] * row[0],
                       model)
    tau0, grad = row[6], row[7]
    if prob.marginal:  # the best linear parameters for that orbit, not the random draw
        blob = res.blobs.reshape(-1, res.blobs.shape[-1])[k]
        tau0, grad = blob[0] + blob[1] * (d.t_ref - prob.data.t_ref), blob[1]
    model += tau0 + grad * (d.time - d.t_ref)
    chi2 = float(np.sum(((d.tau - model) / d.tau_err) ** 2))
    n_par = 4 + int(prob.porb_fixed is None) + 1 + int(prob.gradient)  # orbit, tau0, gradient
    dof = max(d.n - n_par, 1)
    p_value = float(stats.chi2.sf(chi2, dof))
    flags = {
        "p_longer_than_data": bool(summary["porb"] > span),
        "prior_limited": limited,
        "period_ambiguous": bool(alternatives) and prob.porb_fixed is None,
        "period_alternatives": alternatives,
        "errors_underestimated": bool(p_value < 1e-3),
        "porb_fixed": prob.porb_fixed is not None,
        "binned": "binned" in d.meta,
        "jitter_fitted": bool(prob.jitter),
    }
    stats_out = {"chi2": chi2, "chi2_red": chi2 / dof, "n_data": int(d.n), "n_par": int(n_par),
                 "p_value": p_value}
    return flags, stats_out


# --------------------------------------------------------------------------
# Chains on disk
# --------------------------------------------------------------------------
def save_chains(result: FitResult, path) -> Path:
    """Write a fit's chains and context to a compressed ``.npz`` file.

    Contents: ``chains`` (n_chains, n_steps, n_par) of the reported
    parameters with their ``names``; ``sampled_chains``, ``sampled_names``,
    ``log_prob``; the fitted data (``time``, ``tau``, ``tau_err``,
    ``segment_length``); ``t_ref``, ``target``; and JSON strings ``summary``,
    ``settings``, ``flags``, ``diagnostics``.  Read it back with
    :func:`load_chains` or ``numpy.load``.

    Parameters
    ----------
    result : FitResult
    path : str or pathlib.Path
        Output file; ``.npz`` is appended by numpy if missing.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    diagnostics = {"rhat": result.rhat, "ess": result.ess, "rhat_max": result.rhat_max,
                   "ess_min": result.ess_min,
                   "converged": result.converged, "acceptance": result.acceptance.tolist(),
                   "message": result.message, "fit_stats": result.fit_stats,
                   "sampler_rhat": dict(zip(result.sampler.names, result.sampler.rhat.tolist())),
                   "pilot_acceptance": result.sampler.pilot_acceptance, "n_burn": result.sampler.n_burn}
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(
        tmp,
        chains=result.chains.astype(np.float64),
        names=np.array(result.names),
        sampled_chains=result.sampler.chains,
        sampled_names=np.array(result.sampler.names),
        log_prob=result.sampler.log_prob,
        time=result.data.time if result.data is not None else np.zeros(0),
        tau=result.data.tau if result.data is not None else np.zeros(0),
        tau_err=result.data.tau_err if result.data is not None else np.zeros(0),
        segment_length=result.data.segment_length if result.data is not None else np.zeros(0),
        t_ref=np.float64(result.t_ref),
        target=np.array(result.target),
        summary=np.array(json.dumps(result.summary)),
        settings=np.array(json.dumps(result.settings, default=str)),
        flags=np.array(json.dumps(result.flags, default=str)),
        diagnostics=np.array(json.dumps(diagnostics, default=float)),
    )
    tmp.replace(path)  # atomic: a reader never sees half a file
    return path


def load_chains(path) -> dict:
    """Read a :func:`save_chains` file: arrays as numpy, JSON fields as dicts."""
    with np.load(path, allow_pickle=False) as f:
        out = {k: f[k] for k in f.files}
    for k in ("summary", "settings", "flags", "diagnostics"):
        out[k] = json.loads(str(out[k]))
    out["target"] = str(out["target"])
    out["t_ref"] = float(out["t_ref"])
    out["names"] = [str(n) for n in out["names"]]
    out["sampled_names"] = [str(n) for n in out["sampled_names"]]
    return out


def fit_table(delays: pd.DataFrame, **kwargs) -> pd.DataFrame:
    """:func:`fit_orbit` as a one-row DataFrame (the catalogue row)."""
    return pd.DataFrame([fit_orbit(delays, **kwargs).row()])


# --------------------------------------------------------------------------
# Joint fits: time delays + radial velocities, and two pulsators (paper Sect 4)
# --------------------------------------------------------------------------
#: Reported parameters of :func:`fit_joint`, in the order of its chains.
JOINT_PHYSICAL = ("porb", "asini", "e", "varpi", "phi_p", "t_p", "gamma", "jitter", "rv_jitter",
                  "mass_function", "k1", "m2_min", "asini2", "q", "k2", "mass_function2", "varpi2",
                  "m1_sin3i", "m2_sin3i")

#: Catalogue columns a joint fit adds to :data:`SUMMARY_COLUMNS`.
JOINT_SUMMARY_COLUMNS = ("gamma", "rv_jitter", "asini2", "q", "k2", "mass_function2", "varpi2",
                         "m1_sin3i", "m2_sin3i")


def _as_delay_data(delays, segment_length, t_ref, name):
    if delays is None or isinstance(delays, DelayData):
        return delays
    return DelayData.from_table(delays, segment_length=segment_length, t_ref=t_ref, name=name)


class _JointProblem:
    """Sampled vector [ln P, ln a1, sqrt(e) cos w, sqrt(e) sin w, psi, (ln a2), (jitter), (rv_jitter)].

    ``psi = varpi - 2 pi (t_p - t_ref) / P`` as in :func:`fit_orbit`.  The
    delays' tau0 and gradient (per delay set) and the systemic velocity gamma
    are integrated out analytically; their conditional Gaussians are returned
    as blobs ``[tau0, gradient, c00, c01, c11, gamma, var_gamma]`` (star 1's
    delays; zeros where absent).
    """

    def __init__(self, d1, d2, rv, t_ref, bounds, jitter, rv_jitter, gradient, porb_fixed=None):
        self.d1, self.d2, self.rv, self.t_ref = d1, d2, rv, float(t_ref)
        self.two = d2 is not None or (rv is not None and rv.has_secondary)
        self.jitter = bool(jitter) and (d1 is not None or d2 is not None)
        self.rv_jitter = bool(rv_jitter) and rv is not None
        self.gradient = bool(gradient)
        self.porb_fixed = porb_fixed
        self.bounds = bounds  # porb_min, porb_max, asini_max, e_max, jitter_max, rv_jitter_max
        names = ["ln_porb", "ln_asini", "sqrt_e_cos_w", "sqrt_e_sin_w", "psi"]
        if self.two:
            names.append("ln_asini2")
        if self.jitter:
            names.append("jitter")
        if self.rv_jitter:
            names.append("rv_jitter")
        self.names = names
        # delay sets re-referenced to the common t_ref (the gradient pivot)
        for attr in ("d1", "d2"):
            d = getattr(self, attr)
            if d is not None:
                setattr(self, attr, DelayData(d.time, d.tau, d.tau_err, d.segment_length, self.t_ref, d.meta))
        self._w1 = np.empty(self.d1.n) if self.d1 is not None else None
        self._w2 = np.empty(self.d2.n) if self.d2 is not None else None
        self._wr = np.empty(rv.n) if rv is not None else None

    def unpack(self, x):
        """Sampled vector -> dict of physical parameters."""
        k = 5
        porb = np.exp(x[0]) if self.porb_fixed is None else self.porb_fixed
        out = {"porb": porb, "asini": np.exp(x[1]), "e": x[2] ** 2 + x[3] ** 2,
               "varpi": np.arctan2(x[3], x[2]), "psi": x[4]}
        out["tp"] = self.t_ref + (out["varpi"] - out["psi"]) / TWO_PI * porb
        out["asini2"] = 0.0
        if self.two:
            out["asini2"] = np.exp(x[k])
            k += 1
        out["jitter"] = abs(x[k]) if self.jitter else 0.0
        k += int(self.jitter)
        out["rv_jitter"] = abs(x[k]) if self.rv_jitter else 0.0
        return out

    def log_prob_one(self, x, blob):
        p = self.unpack(x)
        b = self.bounds
        if not (b[0] <= p["porb"] <= b[1] and 0 < p["asini"] <= b[2] and p["asini2"] <= b[2] and p["e"] < b[3]
                and p["jitter"] <= b[4] and p["rv_jitter"] <= b[5]):
            return -np.inf
        porb, e, varpi, tp = p["porb"], p["e"], p["varpi"], p["tp"]
        # uniform priors in P, asini (and asini2): Jacobians of the log parameters
        lp = (np.log(porb) if self.porb_fixed is None else 0.0) + np.log(p["asini"])
        if self.two:
            lp += np.log(p["asini2"])
        lin = np.zeros(5)
        if self.d1 is not None:
            d = self.d1
            lp += loglike_marginal_kernel(d.time, d.tau, d.tau_err, d.half_window, d.t_ref, porb, p["asini"], e,
                                          varpi, tp, p["jitter"], self.gradient, self._w1, lin)
            blob[:5] = lin
        if self.d2 is not None:
            d = self.d2
            lp += loglike_marginal_kernel(d.time, d.tau, d.tau_err, d.half_window, d.t_ref, porb, p["asini2"], e,
                                          varpi + np.pi, tp, p["jitter"], self.gradient, self._w2, lin)
        if self.rv is not None:
            r, lin2 = self.rv, np.zeros(2)
            lp += rv_loglike_marginal_kernel(r.time, r.rv, r.rv_err, r.component, porb, p["asini"], p["asini2"],
                                             e, varpi, tp, p["rv_jitter"], self._wr, lin2)
            blob[5:7] = lin2
        return lp

    def log_prob(self, theta):
        theta = np.atleast_2d(theta)
        out = np.empty(theta.shape[0])
        blobs = np.zeros((theta.shape[0], 7))
        for i in range(theta.shape[0]):
            out[i] = self.log_prob_one(theta[i], blobs[i])
        return out, blobs

    # ---- least squares with explicit linear parameters (for the start and its curvature) ----
    def residuals(self, z, inflate=(0.0, 0.0)):
        """Residuals of the vector [nonlinear (no jitters), tau0_1, grad_1, tau0_2, grad_2, gamma]."""
        n_nl = 6 if self.two else 5
        x = np.concatenate([z[:n_nl], np.zeros(len(self.names) - n_nl)])
        lin = z[n_nl:]
        p = self.unpack(x)
        e = p["e"]
        if e >= self.bounds[3]:
            p["e"] = e = self.bounds[3] - 1e-9
        porb = min(max(p["porb"], self.bounds[0]), self.bounds[1])
        parts = []
        j = 0
        for d, a, w in ((self.d1, p["asini"], p["varpi"]), (self.d2, p["asini2"], p["varpi"] + np.pi)):
            if d is None:
                continue
            m = np.empty(d.n)
            orbit_model_kernel(d.time, d.half_window, porb, a, e, w, p["tp"], m)
            m += lin[j] + (lin[j + 1] * (d.time - d.t_ref) if self.gradient else 0.0)
            j += 2
            parts.append((d.tau - m) / np.sqrt(d.tau_err**2 + inflate[0] ** 2))
        if self.rv is not None:
            r = self.rv
            g = np.empty(r.n)
            rv_shape_kernel(r.time, porb, e, p["varpi"], p["tp"], g)
            kf = rv_k_factor(porb, e)
            amp = np.where(r.component == 1, kf * p["asini"], -kf * p["asini2"])
            parts.append((r.rv - (lin[j] - amp * g)) / np.sqrt(r.rv_err**2 + inflate[1] ** 2))
        return np.concatenate(parts)

    def n_linear(self):
        return 2 * ((self.d1 is not None) + (self.d2 is not None)) + (self.rv is not None)


def rv_k_factor(porb, e):
    """K / asini [km/s per s] = 2 pi c / (P sqrt(1 - e^2))."""
    return orbit.semi_amplitude(porb, 1.0, e)


def _rv_period_search(rv: RVData, porb_min, porb_max, n_grid=20000, n_best=1):
    """Best period of a sinusoid (+ gamma) fitted to star 1's RVs (star 2's with opposite sign) on a grid."""
    sign = np.where(rv.component == 1, 1.0, -1.0)
    w = 1.0 / rv.rv_err**2
    span = np.ptp(rv.time) if rv.n > 1 else porb_max
    n = int(min(max(n_grid, 20 * span * (1 / porb_min - 1 / porb_max)), 500000))
    freqs = np.linspace(1 / porb_max, 1 / porb_min, n)
    chi2 = np.empty(n)
    coefs = np.empty((n, 3))
    sw = np.sqrt(w)
    for i, f in enumerate(freqs):
        ph = TWO_PI * f * rv.time
        design = np.column_stack([np.ones(rv.n), sign * np.cos(ph), sign * np.sin(ph)]) * sw[:, None]
        coef, *_ = np.linalg.lstsq(design, rv.rv * sw, rcond=None)
        coefs[i] = coef
        chi2[i] = float(np.sum((design @ coef - rv.rv * sw) ** 2))
    # local minima, best first, at least 1 / (4 span) apart in frequency
    inner = np.flatnonzero((chi2[1:-1] <= chi2[:-2]) & (chi2[1:-1] <= chi2[2:])) + 1
    order = np.concatenate([inner, [0, n - 1]])
    order = order[np.argsort(chi2[order])]
    out = []
    for i in order:
        if all(abs(freqs[i] - 1 / o["porb"]) > 0.25 / max(span, 1e-3) for o in out):
            g, c, s = coefs[i]
            # v - gamma = c cos(2 pi t / P) + s sin(2 pi t / P) = -K cos(f + varpi) for e = 0, t_p = 0 (mod P)
            out.append({"porb": float(1 / freqs[i]), "k": float(np.hypot(c, s)), "gamma": float(g),
                        "varpi": float(np.mod(np.arctan2(s, -c), TWO_PI)), "chi2": float(chi2[i])})
        if len(out) == n_best:
            break
    return out


def _joint_candidate_starts(prob, d1, rv, t_inner, pmin, pmax, asini_max, jit_max):
    """Physical starts for the joint least squares: the delays' best orbit, and circular RV orbits.

    For the delays, :func:`initial_orbit`'s best solution; its period (and the
    RVs' best periods) also seed circular orbits fitted to the RVs alone,
    which keeps a sparse-periastron spike of the delays (a spurious e ~ 1)
    from being the only start.
    """
    starts, periods = [], []
    if d1 is not None:
        single = _Problem(DelayData(d1.time, d1.tau, d1.tau_err, d1.segment_length, t_inner, d1.meta),
                          pmin, pmax, asini_max, prob.bounds[3], jit_max, False, prob.gradient, True,
                          prob.porb_fixed)
        best, cands, _ = initial_orbit(single.data, single)
        q = best["q"]
        w0 = float(np.arctan2(q[3], q[2]))
        starts.append({"porb": q[0], "asini": q[1], "e": q[2] ** 2 + q[3] ** 2, "varpi": w0,
                       "t_p": t_inner + (w0 - q[4]) / TWO_PI * q[0]})
        # the same first-harmonic phase with a near-circular shape
        starts.append({"porb": q[0], "asini": min(q[1], 0.5 * np.ptp(d1.tau)), "e": 0.01, "varpi": w0,
                       "t_p": t_inner + (w0 - q[4]) / TWO_PI * q[0]})
        periods = sorted({round(c["porb"], 6) for c in cands if np.isfinite(c["chi2"])},
                         key=lambda p: min(c["chi2"] for c in cands if round(c["porb"], 6) == p))[:3]
    if rv is not None:
        windows = [(p * 0.995, p * 1.005) for p in periods] or [(pmin, pmax)]
        if d1 is None:
            windows = [(pmin, pmax)]
        for lo, hi in windows:
            lo, hi = max(lo, pmin), min(hi, pmax)
            if prob.porb_fixed is not None:
                lo, hi = prob.porb_fixed * (1 - 1e-9), prob.porb_fixed * (1 + 1e-9)
            for srv in _rv_period_search(rv, lo, hi, n_best=3):
                kf = rv_k_factor(srv["porb"], 0.0)
                # t_p at the orbit nearest t_inner keeps psi small
                for e0 in (0.02, 0.3):
                    starts.append({"porb": srv["porb"], "asini": srv["k"] / kf, "e": e0, "varpi": srv["varpi"],
                                   "t_p": t_inner - np.mod(t_inner, srv["porb"]), "gamma": srv["gamma"]})
    return starts


def _joint_start(prob: _JointProblem, start, delays_start):
    """Least-squares solution of the joint problem from a physical start."""
    s = dict(start)
    r = np.sqrt(max(s["e"], 1e-6))
    psi = s["varpi"] - TWO_PI * (s["t_p"] - prob.t_ref) / s["porb"]
    psi = np.mod(psi + np.pi, TWO_PI) - np.pi
    z = [np.log(s["porb"]), np.log(max(s["asini"], 1e-3)), r * np.cos(s["varpi"]), r * np.sin(s["varpi"]), psi]
    if prob.two:
        z.append(np.log(max(s.get("asini2", s["asini"]), 1e-3)))
    lin = [0.0, 0.0] * ((prob.d1 is not None) + (prob.d2 is not None)) + [s.get("gamma", 0.0)] * (prob.rv is not None)
    z = np.array(z + lin, dtype=float)
    free = np.ones(z.size, bool)
    if prob.porb_fixed is not None:
        free[0] = False
    if not prob.gradient:
        j = 5 + int(prob.two)
        for k in range((prob.d1 is not None) + (prob.d2 is not None)):
            free[j + 2 * k + 1] = False

    def full(p):
        out = z.copy()
        out[free] = p
        return out

    best = None
    for inflate in [(0.0, 0.0)]:
        sol = optimize.least_squares(lambda p: prob.residuals(full(p), inflate), z[free], method="lm",
                                     x_scale="jac", max_nfev=200 * free.sum())
        best = sol
    zf = full(best.x)
    jac = np.zeros((best.fun.size, z.size))
    jac[:, free] = best.jac
    return zf, float(best.fun @ best.fun), jac


def fit_joint(
    delays=None,
    rv1=None,
    rv2=None,
    delays2=None,
    start=None,
    porb_range=None,
    seed=0,
    target="",
    n_chains=4,
    n_steps=2500,
    n_burn=2000,
    max_steps=20000,
    m1=1.8,
    segment_length=None,
    t_ref=None,
    jitter=False,
    rv_jitter=False,
    gradient=True,
    porb_fixed=None,
    asini_max=None,
    e_max=0.99,
    rhat_target=1.01,
    ess_target=400,
    mixture=None,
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

    Parameters
    ----------
    delays, delays2 : pandas.DataFrame or DelayData, optional
        Time delays of star 1 and of star 2 (``mode == "mean"`` rows of a
        delay table, as :func:`fit_orbit`).
    rv1, rv2 : pandas.DataFrame, optional
        RVs of star 1 and star 2: ``time`` [BJD - 2400000], ``rv``, ``rv_err`` [km/s].
    start : dict, optional
        ``porb, asini, e, varpi, t_p`` (and ``asini2``, ``gamma``); default from
        :func:`fit_orbit`'s period search on the delays, else an RV period search.
    porb_range : (float, float), optional
        Allowed periods [d]; default as :func:`fit_orbit` for delays, else
        (1, span) of the RVs.
    jitter, rv_jitter : bool, optional
        Fit extra white noise of the delays [s] and of the RVs [km/s].
    other parameters
        As :func:`fit_orbit`.

    Returns
    -------
    JointFitResult
        With ``summary`` holding every :data:`SUMMARY_COLUMNS` and
        :data:`JOINT_SUMMARY_COLUMNS` entry (gamma, k2 [km/s]; asini2 [s];
        q; mass_function2 [Msun]; m1_sin3i, m2_sin3i [Msun] for SB2/PB2).
    """
    import time as _time

    clock = _time.perf_counter()
    d1 = _as_delay_data(delays, segment_length, t_ref, f"delays of {target!r}")
    d2 = _as_delay_data(delays2, segment_length, t_ref, f"delays of star 2 of {target!r}")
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
    t_inner = float(np.sum(np.concatenate(weights) * all_t) / np.sum(np.concatenate(weights)))
    t_report = float(d1.t_ref if d1 is not None else 0.5 * (all_t.min() + all_t.max()))
    span = float(np.ptp(all_t))
    if porb_range is None:
        if d1 is not None:
            seg = float(np.median(d1.segment_length))
            porb_range = (2.0 * max(seg, float(np.median(np.diff(d1.time)))), 4.0 * d1.span)
        else:
            porb_range = (1.0, max(span, 2.0))
    pmin, pmax = float(porb_range[0]), float(porb_range[1])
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
    prob = _JointProblem(d1, d2, rv, t_inner, bounds, jitter, rv_jitter, gradient, porb_fixed)

    # ---- start: the best joint least-squares solution from several starts ----
    starts = [dict(start)] if start is not None else _joint_candidate_starts(prob, d1, rv, t_inner, pmin, pmax,
                                                                            float(asini_max), jit_max)
    best_z = None
    for cand in starts:
        if porb_fixed is not None:
            cand["porb"] = porb_fixed
        if prob.two and "asini2" not in cand:
            cand["asini2"] = cand["asini"]
        if rv is not None and "gamma" not in cand:
            cand["gamma"] = float(np.average(rv.rv, weights=1 / rv.rv_err**2))
        try:
            zc, chi2c, jacc = _joint_start(prob, cand, None)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if np.isfinite(chi2c) and (best_z is None or chi2c < best_z[1]):
            best_z = (zc, chi2c, jacc, cand)
    if best_z is None:
        raise FitError(f"{target}: the joint least-squares fit failed from every start")
    z, chi2_start, jac, start = best_z
    # a negative amplitude is the same orbit turned by pi: the parameterisation keeps asini > 0
    n_nl = 6 if prob.two else 5
    resid = prob.residuals(z)
    jit0 = rvj0 = 0.0
    off = 0
    if d1 is not None or d2 is not None:
        nd = (d1.n if d1 is not None else 0) + (d2.n if d2 is not None else 0)
        errs = np.concatenate([d.tau_err for d in (d1, d2) if d is not None])
        if prob.jitter:
            jit0 = _jitter_estimate(resid[:nd] * errs, errs, 4)
        off = nd
    if rv is not None and prob.rv_jitter:
        rvj0 = _jitter_estimate(resid[off:] * rv.rv_err, rv.rv_err, 1)
    if jit0 > 0 or rvj0 > 0:  # refit with inflated errors: a better centre and curvature
        free_z = z.copy()
        sol = optimize.least_squares(lambda p: prob.residuals(p, (jit0, rvj0)), free_z, method="lm",
                                     x_scale="jac", max_nfev=200 * z.size)
        z, jac = sol.x, sol.jac
        if prob.porb_fixed is not None:
            jac[:, 0] = 0.0
    # marginal covariance of the nonlinear block, with a weak ridge
    jtj = jac.T @ jac + np.diag(np.full(z.size, 1e-10))
    cov_full = np.linalg.pinv(jtj)
    cov = cov_full[:n_nl, :n_nl].copy()
    if prob.porb_fixed is not None:
        cov[0, :] = cov[:, 0] = 0.0
    e_c = z[2] ** 2 + z[3] ** 2
    if e_c >= 0.999 * e_max:  # keep the centre strictly inside the prior
        z[2:4] *= np.sqrt(0.99 * e_max / e_c)
    centre = list(z[:n_nl])
    ndim = len(prob.names)
    big = np.zeros((ndim, ndim))
    big[:n_nl, :n_nl] = cov
    k = n_nl
    if prob.jitter:
        centre.append(jit0)
        big[k, k] = (jit0 / np.sqrt(2.0 * d1.n) * 2.0 + 0.05 * np.median(d1.tau_err)) ** 2
        k += 1
    if prob.rv_jitter:
        centre.append(rvj0)
        big[k, k] = (rvj0 / np.sqrt(2.0 * rv.n) * 2.0 + 0.05 * np.median(rv.rv_err)) ** 2
    centre = np.array(centre)
    keep = np.ones(ndim, bool)
    if prob.porb_fixed is not None:
        keep[0] = False
    names = [n for n, kk in zip(prob.names, keep) if kk]
    sub_centre, sub_cov = centre[keep], big[np.ix_(keep, keep)]
    template = centre.copy()

    def to_full(theta):
        theta = np.atleast_2d(theta)
        out = np.tile(template, (theta.shape[0], 1))
        out[:, keep] = theta
        return out

    def log_prob(theta):
        return prob.log_prob(to_full(theta))

    rng = target_rng(seed, target, "fit")
    chol = np.linalg.cholesky(mcmc._regularise(sub_cov, np.full(sub_centre.size, 1e-12)))
    x0 = []
    for _ in range(int(n_chains)):
        for attempt in range(200):
            f = 2.0 if attempt < 100 else 0.2
            x = sub_centre + f * chol @ rng.standard_normal(sub_centre.size)
            if np.isfinite(log_prob(x)[0][0]):
                break
        else:
            x = sub_centre.copy()
        x0.append(x)
    x0 = np.array(x0)
    floor = np.array([{"ln_porb": 1e-10, "ln_asini": 1e-8, "ln_asini2": 1e-8, "sqrt_e_cos_w": 1e-6,
                       "sqrt_e_sin_w": 1e-6, "psi": 1e-6, "jitter": 1e-5, "rv_jitter": 1e-5}[n] for n in names])
    periodic = {names.index("psi"): TWO_PI}
    res = mcmc.sample(log_prob, x0, sub_cov, rng, n_steps=n_steps, n_burn=n_burn, max_steps=max_steps,
                      names=names, periodic=periodic, rhat_target=rhat_target, ess_target=ess_target,
                      floor=floor, mixture=mixture)
    res_full = to_full(res.flat())
    chains = _joint_physical(res_full, res.blobs.reshape(-1, 7), prob, float(m1), rng, t_report)
    chains = chains.reshape(res.chains.shape[:2] + (len(JOINT_PHYSICAL),))
    summary = {}
    for j, name in enumerate(JOINT_PHYSICAL):
        v, lo, hi = _summarise(name if name != "varpi2" else "varpi", chains[:, :, j])
        summary[name], summary[name + "_err_minus"], summary[name + "_err_plus"] = v, lo, hi
    for name in ("tau0", "gradient"):  # conditional means at the median orbit are not sampled here
        summary.setdefault(name, np.nan)
        summary.setdefault(name + "_err_minus", np.nan)
        summary.setdefault(name + "_err_plus", np.nan)
    report = ["asini", "e", "varpi", "phi_p", "t_p", "mass_function", "k1"] + \
        (["porb"] if porb_fixed is None else []) + (["asini2", "q"] if prob.two else [])
    rhat, ess = {}, {}
    for name in report:
        x = chains[:, :, JOINT_PHYSICAL.index(name)]
        if name in _CIRCULAR:
            x = _centre_circular(x, _CIRCULAR[name])
        rhat[name] = mcmc.split_rhat(x)
        ess[name] = min(mcmc.ess_bulk(x), mcmc.ess_tail(x))
    rhat_max = max(res.rhat_max, max(rhat.values()))
    ess_min = min(res.ess_min, min(ess.values()))
    converged = bool(rhat_max < rhat_target and ess_min >= ess_target)
    # goodness of fit at the best sample
    kbest = int(np.argmax(res.log_prob.ravel()))
    xb = res_full[kbest]
    pb = prob.unpack(xb)
    chi2_parts = _joint_chi2(prob, pb)
    n_data = sum(v[1] for v in chi2_parts.values())
    n_par = n_nl - int(porb_fixed is not None) + prob.n_linear()
    chi2 = sum(v[0] for v in chi2_parts.values())
    dof = max(n_data - n_par, 1)
    fit_stats = {"chi2": chi2, "chi2_red": chi2 / dof, "n_data": int(n_data), "n_par": int(n_par),
                 "p_value": float(stats.chi2.sf(chi2, dof)),
                 "chi2_parts": {k: v[0] for k, v in chi2_parts.items()}}
    flags = {"p_longer_than_data": bool(summary["porb"] > span), "prior_limited": [],
             "period_ambiguous": False, "period_alternatives": [],
             "errors_underestimated": bool(fit_stats["p_value"] < 1e-3), "porb_fixed": porb_fixed is not None,
             "binned": False, "jitter_fitted": bool(prob.jitter or prob.rv_jitter)}
    if np.percentile(chains[:, :, JOINT_PHYSICAL.index("e")], 99.5) > e_max - 0.01:
        flags["prior_limited"].append("e")
    message = res.message if converged else "WARNING " + res.message
    settings = dict(porb_range=(pmin, pmax), seed=int(seed), n_chains=int(n_chains), n_steps=int(n_steps),
                    n_burn=int(n_burn), max_steps=int(max_steps), m1=float(m1), jitter=bool(prob.jitter),
                    rv_jitter=bool(prob.rv_jitter), gradient=bool(gradient), porb_fixed=porb_fixed,
                    asini_max=float(asini_max), e_max=float(e_max), rhat_target=rhat_target,
                    ess_target=ess_target, t_inner=t_inner)
    start_info = {"start": {k: float(v) for k, v in start.items()}, "least_squares_chi2": chi2_start}
    data = d1 if d1 is not None else None
    if data is not None:
        data = DelayData(data.time, data.tau, data.tau_err, data.segment_length, t_report, data.meta)
    return JointFitResult(target=str(target), summary=summary, t_ref=t_report, chains=chains,
                          names=JOINT_PHYSICAL, sampler=res, converged=converged, rhat_max=float(rhat_max),
                          ess_min=float(ess_min), rhat=rhat, ess=ess, acceptance=res.acceptance, flags=flags,
                          fit_stats=fit_stats, start=start_info, settings=settings, data=data, message=message,
                          seconds=_time.perf_counter() - clock, data2=d2, rv=rv,
                          pulsators=2 if d2 is not None else 1)


def _joint_chi2(prob: _JointProblem, p):
    """chi^2 (formal errors) and number of points of each data set at the orbit ``p`` (linear parts solved)."""
    out = {}
    for key, d, a, w in (("delays", prob.d1, p["asini"], p["varpi"]),
                         ("delays2", prob.d2, p["asini2"], p["varpi"] + np.pi)):
        if d is None:
            continue
        m = np.empty(d.n)
        orbit_model_kernel(d.time, d.half_window, p["porb"], a, p["e"], w, p["tp"], m)
        u = d.time - d.t_ref
        design = np.column_stack([np.ones(d.n), u] if prob.gradient else [np.ones(d.n)]) / d.tau_err[:, None]
        coef, *_ = np.linalg.lstsq(design, (d.tau - m) / d.tau_err, rcond=None)
        r = (d.tau - m) / d.tau_err - design @ coef
        out[key] = (float(r @ r), d.n)
    if prob.rv is not None:
        r = prob.rv
        g = np.empty(r.n)
        rv_shape_kernel(r.time, p["porb"], p["e"], p["varpi"], p["tp"], g)
        kf = rv_k_factor(p["porb"], p["e"])
        model = -np.where(r.component == 1, kf * p["asini"], -kf * p["asini2"]) * g
        w = 1 / r.rv_err**2
        gamma = np.sum(w * (r.rv - model)) / np.sum(w)
        out["rv"] = (float(np.sum(w * (r.rv - model - gamma) ** 2)), r.n)
    return out


def _joint_physical(full, blobs, prob: _JointProblem, m1, rng, t_report):
    """Flat sampled vectors -> (n, len(JOINT_PHYSICAL)) reported parameters."""
    porb = np.exp(full[:, 0]) if prob.porb_fixed is None else np.full(full.shape[0], prob.porb_fixed)
    asini = np.exp(full[:, 1])
    x, y, psi = full[:, 2], full[:, 3], full[:, 4]
    e = x * x + y * y
    varpi = np.mod(np.arctan2(y, x), TWO_PI)
    k = 5
    asini2 = np.exp(full[:, k]) if prob.two else np.full(full.shape[0], np.nan)
    k += int(prob.two)
    jit = np.abs(full[:, k]) if prob.jitter else np.zeros(full.shape[0])
    k += int(prob.jitter)
    rvj = np.abs(full[:, k]) if prob.rv_jitter else np.zeros(full.shape[0])
    tp_inner = prob.t_ref + (np.arctan2(y, x) - psi) / TWO_PI * porb
    phi_c = _centre_circular((tp_inner - t_report) / porb, 1.0)
    phi_p, t_p = np.mod(phi_c, 1.0), t_report + phi_c * porb
    if prob.rv is not None:
        gamma = blobs[:, 5] + np.sqrt(np.maximum(blobs[:, 6], 0.0)) * rng.standard_normal(full.shape[0])
    else:
        gamma = np.full(full.shape[0], np.nan)
    fm = orbit.mass_function(porb, asini)
    k1 = orbit.semi_amplitude(porb, asini, e)
    m2 = orbit.min_companion_mass(fm, m1)
    if prob.two:
        q = asini / asini2
        k2 = orbit.semi_amplitude(porb, asini2, e)
        fm2 = orbit.mass_function(porb, asini2)
        varpi2 = np.mod(varpi + np.pi, TWO_PI)
        m1s, m2s = orbit.minimum_masses(porb, asini, asini2, e)
    else:
        q = k2 = fm2 = varpi2 = m1s = m2s = np.full(full.shape[0], np.nan)
    return np.column_stack([porb, asini, e, varpi, phi_p, t_p, gamma, jit, rvj, fm, k1, m2, asini2, q, k2, fm2,
                            varpi2, m1s, m2s])


@dataclass
class JointFitResult(FitResult):
    """Outcome of :func:`fit_joint`: a :class:`FitResult` (``data`` = star 1's delays or None) plus

    ``data2`` (star 2's delays or None), ``rv`` (:class:`~phasemod.fitting.likelihood.RVData` or None) and
    ``pulsators`` (1 or 2).
    """

    data2: DelayData | None = None
    rv: RVData | None = None
    pulsators: int = 1

    def row(self) -> dict:
        out = {"target": self.target}
        out.update(self.summary)
        out.update(
            t_ref=self.t_ref, m1=self.settings["m1"], rhat_max=self.rhat_max, ess_min=self.ess_min,
            converged=self.converged, acceptance=float(np.mean(self.acceptance)),
            n_segments=int(self.data.n) if self.data is not None else 0,
            segment_days=float(np.median(self.data.segment_length)) if self.data is not None else np.nan,
            chi2_red=self.fit_stats["chi2_red"], p_longer_than_data=self.flags["p_longer_than_data"],
            period_ambiguous=self.flags["period_ambiguous"], prior_limited=";".join(self.flags["prior_limited"]),
            errors_underestimated=self.flags["errors_underestimated"], jitter_fitted=self.flags["jitter_fitted"],
            fit_message=self.message, pulsators=int(self.pulsators), used_rv=self.rv is not None,
            n_rv=int(self.rv.n) if self.rv is not None else 0,
            n_segments2=int(self.data2.n) if self.data2 is not None else 0,
        )
        return out


def predicted_rv(result: FitResult, t, component=1, n_draws=400, seed=0):
    """RV curve implied by a fitted orbit, with its 68 per cent band (paper Sect 4, eq K1).

    Works for PM-only fits (:func:`fit_orbit`) and joint fits alike: each of
    ``n_draws`` posterior samples gives ``v(t) = gamma - K g(t)`` (gamma = 0
    where no RVs were fitted), and the band is the 15.9 / 84.1 per cent
    points at every time.

    Parameters
    ----------
    result : FitResult or JointFitResult
    t : array_like
        Times [d] (BJD - 2400000).
    component : {1, 2}
        The star (2 needs ``asini2``: a PB2 or SB2 fit).
    n_draws : int, optional
        Posterior samples used.
    seed : int, optional
        Seeds the choice of samples.

    Returns
    -------
    median, lower, upper : numpy.ndarray
        RV [km/s] at ``t``.
    """
    from phasemod.fitting.likelihood import rv_model

    t = np.asarray(t, dtype=float)
    names = list(result.names)
    flat = result.chains.reshape(-1, result.chains.shape[-1])
    rng = np.random.default_rng(seed)
    pick = rng.choice(flat.shape[0], size=min(int(n_draws), flat.shape[0]), replace=False)
    curves = np.empty((pick.size, t.size))
    for i, k in enumerate(pick):
        row = dict(zip(names, flat[k]))
        gamma = row.get("gamma", 0.0)
        gamma = 0.0 if not np.isfinite(gamma) else gamma
        a2 = row.get("asini2", np.nan)
        if component == 2 and not np.isfinite(a2):
            raise ValueError("predicted_rv: component 2 needs a fit with asini2 (PB2 or SB2)")
        curves[i] = rv_model(t, row["porb"], row["asini"], row["e"], row["varpi"], row["t_p"], gamma, component,
                             a2)
    lo, med, hi = np.percentile(curves, [15.9, 50.0, 84.1], axis=0)
    return med, lo, hi
