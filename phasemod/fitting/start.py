"""Where the sampler starts: period search, analytic (PM2) start, least squares, start covariance.

Delays of one star (paper Sect 2.2.2, 2.3; :func:`initial_orbit`)
-----------------------------------------------------------------
1. **Period search** (:func:`period_search`): amplitude spectrum of the
   weighted delays (after a weighted straight line is taken out, so a drift
   cannot masquerade as a long period) over the allowed period range; its
   highest peaks, the periods twice theirs (a peak may be the second harmonic
   of an eccentric orbit), and, where the range reaches beyond the data, a
   few periods longer than the data are all tried.
2. **Analytic start** (:mod:`phasemod.fitting.pm2`) at each candidate period,
   refined by weighted least squares (Levenberg-Marquardt) of the full model;
   the lowest chi^2 wins.  For periods longer than about the data, whose
   harmonics mean little, and again at the winning period (whose shape may
   sit in a local minimum, e.g. at the e bound when periastron falls between
   sparse segments), a compiled grid over (P, e, varpi, phi_p) with asini,
   tau0 and the gradient solved linearly at each node supplies further starts.
3. The sampler's centre and covariance (:func:`orbit_start`) come from that
   solution and its curvature.

Delays and RVs (paper Sect 4; :func:`joint_start`)
--------------------------------------------------
The one-star solution of star 1's delays and circular orbits fitted to the RVs
(:func:`rv_period_search`) seed a joint least-squares fit
(:func:`joint_least_squares`); the best one, with jitters estimated and its
curvature, is the start.

Both return a :class:`Start`, which the engine
(:func:`phasemod.fitting.engine.sample_posterior`) disperses into chains.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from scipy import optimize

from phasemod.fitting import pm2
from phasemod.fitting.likelihood import DelayData, RVData, orbit_model_kernel, segment_means_kernel
from phasemod.fitting.problem import (
    ERROR_SCALE_RANGE,
    ESC,
    GRAD,
    JIT,
    PSI,
    TAU0,
    A,
    JointProblem,
    OrbitProblem,
    P,
    X,
    Y,
    rv_k_factor,
    sampled_from_orbit,
)
from phasemod.fitting.result import FitError
from phasemod.photometry import spectrum

TWO_PI = 2.0 * np.pi

__all__ = [
    "Start",
    "period_search",
    "weighted_line",
    "pm2_start",
    "grid_starts",
    "least_squares",
    "jitter_estimate",
    "noise_start",
    "initial_orbit",
    "start_covariance",
    "orbit_start",
    "rv_period_search",
    "joint_candidate_starts",
    "joint_bounds",
    "joint_least_squares",
    "joint_start",
]


@dataclass
class Start:
    """Where the chains start.

    Attributes
    ----------
    centre : numpy.ndarray
        The sampled vector of the best least-squares solution.
    cov : numpy.ndarray
        Guess of the posterior covariance of the sampled parameters there.
    chi2 : float
        Least-squares chi^2 (formal errors) of the best solution.
    porb : float
        Its period [d].
    candidates : list of dict
        Every start tried: ``porb`` [d] and ``chi2`` after least squares (and ``porb_start``, ``source``).
    info : dict
        What :attr:`phasemod.fitting.FitResult.start` reports.
    """

    centre: np.ndarray
    cov: np.ndarray
    chi2: float
    porb: float
    candidates: list = field(default_factory=list)
    info: dict = field(default_factory=dict)


# --------------------------------------------------------------------------
# Delays of one star
# --------------------------------------------------------------------------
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


def grid_starts(data: DelayData, prob, porbs, n_best=3):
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


def weighted_line(data: DelayData):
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
        c0, c1 = weighted_line(data)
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


def q_model(q, data: DelayData, e_max):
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


@numba.njit(cache=True)
def q_model_jac_kernel(q, t, half, t_ref, e_max, seg, model, jac):
    """Model delays [s] of a least-squares vector (as :func:`q_model`) and their exact Jacobian.

    ``jac[i, k]`` = d model_i / d q_k for q = (P, asini, x, y, psi, tau0, gradient), from the
    segment means and their partials (:func:`phasemod.fitting.likelihood.segment_means_kernel`):
    with l = 2 pi (t - t_ref) / P - varpi + psi the centre mean anomaly, dl = 2 pi half / P,
    e = x^2 + y^2 and varpi = atan2(y, x).  Where e is clipped below e_max (as in :func:`q_model`)
    it is held there: only varpi moves with x and y.
    """
    porb, asini, x, y, psi, tau0, grad = q[0], q[1], q[2], q[3], q[4], q[5], q[6]
    e = x * x + y * y
    clipped = e >= e_max
    if clipped:
        f = np.sqrt((e_max - 1e-9) / e)
        x, y, e = x * f, y * f, e_max - 1e-9
    varpi = np.arctan2(y, x)
    tp = t_ref + (varpi - psi) / TWO_PI * porb
    segment_means_kernel(t, half, porb, e, tp, True, seg)
    sw, cw = np.sin(varpi), np.cos(varpi)
    if clipped:
        de_dx = de_dy = 0.0
    else:
        de_dx, de_dy = 2.0 * x, 2.0 * y
    dw_dx = -y / e if e > 1e-300 else 0.0
    dw_dy = x / e if e > 1e-300 else 0.0
    for i in range(t.size):
        c, s = seg[i, 0], seg[i, 1]
        shape = c * sw + s * cw
        g_l = seg[i, 2] * sw + seg[i, 3] * cw
        g_dl = seg[i, 4] * sw + seg[i, 5] * cw
        g_e = seg[i, 6] * sw + seg[i, 7] * cw
        u = t[i] - t_ref
        dl = TWO_PI * half[i] / porb
        d_w = -asini * ((c * cw - s * sw) - g_l)
        d_e = -asini * g_e
        model[i] = -asini * shape + tau0 + grad * u
        jac[i, 0] = asini * (g_l * TWO_PI * u / (porb * porb) + g_dl * dl / porb)
        jac[i, 1] = -shape
        jac[i, 2] = d_e * de_dx + d_w * dw_dx
        jac[i, 3] = d_e * de_dy + d_w * dw_dy
        jac[i, 4] = -asini * g_l
        jac[i, 5] = 1.0
        jac[i, 6] = u


def least_squares(q0, data: DelayData, prob: OrbitProblem, err):
    """Weighted least squares from q0 (P and gradient held if not free). Returns (q, chi2, J).

    Levenberg-Marquardt (MINPACK) without box constraints, which is several
    times faster here than a bounded trust-region method; the bounds act inside
    the model instead: P is clipped to its range, e to below e_max (in
    :func:`q_model`), and a negative amplitude is the same orbit with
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
        return (data.tau - q_model(full(p), data, prob.e_max)) / err

    seg, model, jac_q = np.empty((data.n, 8)), np.empty(data.n), np.empty((data.n, 7))
    inv_err = -1.0 / err

    def jacobian(p):  # exact: one pass over the segments instead of 1 + (free parameters) models
        q_model_jac_kernel(full(p), data.time, data.half_window, data.t_ref, prob.e_max, seg, model, jac_q)
        out = jac_q[:, free] * inv_err[:, None]
        if free[0] and not prob.porb_min <= p[0] <= prob.porb_max:
            out[:, 0] = 0.0  # P clipped to its range
        return out

    try:
        sol = optimize.least_squares(resid, q0[free], jac=jacobian, method="lm", x_scale="jac",
                                     max_nfev=20 * free.sum())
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


def pm2_start(data: DelayData, porb, gradient):
    """PM2 at one period -> physical start dict (falls back to a circular orbit)."""
    try:
        s = pm2.pm2_orbit(data.time, data.tau, data.tau_err, porb, data.t_ref,
                          segment_length=float(np.median(data.segment_length)), gradient=gradient)
        e = min(s["e"], 0.9)
        return {"porb": porb, "asini": s["asini"], "e": e, "varpi": s["varpi"], "phi_p": s["phi_p"],
                "tau0": s["offset"], "gradient": s["gradient"]}
    except (ValueError, np.linalg.LinAlgError):
        c0, c1 = weighted_line(data)
        return {"porb": porb, "asini": 0.5 * np.ptp(data.tau), "e": 0.1, "varpi": np.pi, "phi_p": 0.0,
                "tau0": c0, "gradient": c1 if gradient else 0.0}


def jitter_estimate(resid, err, n_par):
    """s >= 0 with sum r^2 / (sigma^2 + s^2) = N - n_par (0 if chi^2 is already small enough)."""
    dof = max(resid.size - n_par, 1)
    if np.sum((resid / err) ** 2) <= dof:
        return 0.0
    f = lambda s: np.sum(resid**2 / (err**2 + s * s)) - dof  # noqa: E731
    hi = np.std(resid) * 10 + 1e-9
    return float(optimize.brentq(f, 0.0, hi)) if f(hi) < 0 else float(hi)


def initial_orbit(data: DelayData, prob: OrbitProblem, n_peaks=3):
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
        starts.append((pm2_start(data, p, prob.gradient), src))
    long_periods = [p for p, src in trials if src == "long"]
    if long_periods:  # the harmonics of a fraction of an orbit say little: search a grid instead
        starts += [(g, "long") for g in grid_starts(data, prob, long_periods)]
    for start, src in starts:
        q, chi2, jac = least_squares(_to_q(**start), data, prob, data.tau_err)
        candidates.append({"porb_start": float(start["porb"]), "porb": float(q[0]), "chi2": chi2,
                           "source": src})
        if jac is not None and (best is None or chi2 < best["chi2"]):
            best = {"q": q, "chi2": chi2, "jac": jac, "pm2": start if src != "long" else None,
                    "porb": float(q[0])}
    if best is None:
        raise FitError("the least-squares fit failed at every candidate period")
    # the shape at the winning period can still sit in a local minimum (e.g. at the
    # e bound when periastron falls between sparse segments): try a shape grid there
    for start in grid_starts(data, prob, [best["porb"]]):
        q, chi2, jac = least_squares(_to_q(**start), data, prob, data.tau_err)
        candidates.append({"porb_start": float(start["porb"]), "porb": float(q[0]), "chi2": chi2,
                           "source": "shape"})
        if jac is not None and chi2 < best["chi2"] - 1e-6:
            best.update(q=q, chi2=chi2, jac=jac, porb=float(q[0]))
    return noise_start(best, data, prob), candidates, peaks


def noise_start(best, data: DelayData, prob: OrbitProblem):
    """The start's noise terms at the least-squares orbit ``best`` (a dict with ``q``, ``jac``): updated in place.

    With an error scale: ``k`` such that chi^2 = degrees of freedom (below
    or above 1), the jitter at 0 and the curvature scaled by 1 / k; else the
    jitter that makes chi^2 = dof (:func:`jitter_estimate`), with the orbit
    refitted at the inflated errors.  Returns ``best``.
    """
    n_par = 6 + int(prob.gradient) - int(prob.porb_fixed is not None)
    resid = data.tau - q_model(best["q"], data, prob.e_max)
    best["error_scale"] = 1.0
    if prob.error_scale:  # the scale that makes chi^2 = dof (errors too large or too small alike)
        lo, hi = ERROR_SCALE_RANGE
        chi2_red = np.sum((resid / data.tau_err) ** 2) / max(resid.size - n_par, 1)
        best["error_scale"] = float(np.clip(np.sqrt(chi2_red), 1.05 * lo, hi / 1.05))
        best["jac"] = best["jac"] / best["error_scale"]  # the curvature with the scaled errors
        best["jitter"] = 0.0  # on the ridge k^2 sigma^2 + s^2 = const: start at s = 0, the sampler explores it
        return best
    best["jitter"] = jitter_estimate(resid, data.tau_err, n_par) if prob.jitter else 0.0
    if best["jitter"] > 0:  # refit with the inflated errors: a better centre and curvature
        err = np.sqrt(data.tau_err**2 + best["jitter"] ** 2)
        q, chi2, jac = least_squares(best["q"], data, prob, err)
        if jac is not None:
            best.update(q=q, jac=jac, porb=float(q[0]))
    return best


def start_covariance(best, prob: OrbitProblem):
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
    # to the sampled (ln P, ln amp1, x, y, psi1, tau0, gradient): J cov J^T, the Jacobian by central differences
    q = np.array(best["q"], dtype=float)
    q[1] = max(q[1], 1e-6)
    d_map = np.eye(7)
    for j in range(5):
        h = 1e-6 * max(abs(q[j]), 1.0) if j in (0, 1) else 1e-6
        up, down = q.copy(), q.copy()
        up[j] += h
        down[j] -= h
        d_map[:5, j] = (np.array(sampled_from_orbit(*up[:5])) - np.array(sampled_from_orbit(*down[:5]))) / (2 * h)
    cov_q = d_map @ cov_q @ d_map.T
    # q index -> sampled index
    q_index = {P: 0, A: 1, X: 2, Y: 3, PSI: 4, TAU0: 5, GRAD: 6}
    k = len(prob.free)
    cov = np.zeros((k, k))
    for i, fi in enumerate(prob.free):
        for j, fj in enumerate(prob.free):
            if fi in q_index and fj in q_index:
                cov[i, j] = cov_q[q_index[fi], q_index[fj]]
    if prob.jitter:
        i = list(prob.free).index(JIT)
        sd = best["jitter"] / np.sqrt(2.0 * d.n) * 2.0 + 0.05 * np.median(d.tau_err) * best.get("error_scale", 1.0)
        cov[i, i] = sd**2
    if prob.error_scale:  # ln k of n points: sd ~ 1 / sqrt(2 n)
        i = list(prob.free).index(ESC)
        cov[i, i] = 2.0 / d.n
    return cov


def orbit_start(best, prob: OrbitProblem, candidates, peaks):
    """:class:`Start` of an :class:`OrbitProblem` from :func:`initial_orbit`'s best solution."""
    q = best["q"]
    lnp, lna1, x, y, psi1 = sampled_from_orbit(q[0], max(q[1], 1e-6), q[2], q[3], q[4])
    full0 = np.array([lnp, lna1, x, y, psi1, best["jitter"], q[5], q[6] if prob.gradient else 0.0,
                      np.log(best.get("error_scale", 1.0))])
    if prob.porb_fixed is not None:
        full0[P] = np.log(prob.porb_fixed)
    lsq_names = ("porb", "asini", "sqrt_e_cos_w", "sqrt_e_sin_w", "psi", "tau0", "gradient")
    info = {"pm2": best["pm2"], "least_squares": dict(zip(lsq_names, map(float, q))),
            "chi2": best["chi2"], "jitter": best["jitter"], "error_scale": best.get("error_scale", 1.0),
            "peaks": peaks, "candidates": candidates}
    return Start(centre=full0[prob.free], cov=start_covariance(best, prob), chi2=best["chi2"],
                 porb=best["porb"], candidates=candidates, info=info)



# --------------------------------------------------------------------------
# Delays and RVs
# --------------------------------------------------------------------------
def rv_period_search(rv: RVData, porb_min, porb_max, n_grid=20000, n_best=1):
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


def joint_candidate_starts(prob, d1, rv, t_inner, pmin, pmax, asini_max, jit_max):
    """Physical starts for the joint least squares: the delays' best orbit, and circular RV orbits.

    For the delays, :func:`initial_orbit`'s best solution; its period (and the
    RVs' best periods) also seed circular orbits fitted to the RVs alone,
    which keeps a sparse-periastron spike of the delays (a spurious e ~ 1)
    from being the only start.
    """
    starts, periods = [], []
    if d1 is not None:
        single = OrbitProblem(DelayData(d1.time, d1.tau, d1.tau_err, d1.segment_length, t_inner, d1.meta),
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
            for srv in rv_period_search(rv, lo, hi, n_best=3):
                kf = rv_k_factor(srv["porb"], 0.0)
                # t_p at the orbit nearest t_inner keeps psi small
                for e0 in (0.02, 0.3):
                    starts.append({"porb": srv["porb"], "asini": srv["k"] / kf, "e": e0, "varpi": srv["varpi"],
                                   "t_p": t_inner - np.mod(t_inner, srv["porb"]), "gamma": srv["gamma"]})
    return starts


def joint_bounds(prob: JointProblem, size):
    """Bounds of the joint least-squares vector: ln P inside the prior range, ln a1 (ln a2) below ln asini_max.

    The bounds sit a hair inside the prior's, so that the solution is a valid
    start of the sampler (a least-squares period outside the prior range was a
    start of zero probability: hare_0266, kepsim00826).

    Returns
    -------
    lo, hi : numpy.ndarray
        Of length ``size`` (-inf / inf for the unbounded entries).
    """
    lo, hi = np.full(size, -np.inf), np.full(size, np.inf)
    b = prob.bounds
    if prob.porb_fixed is None:
        lo[0], hi[0] = np.log(b[0]) + 1e-9, np.log(b[1]) - 1e-9
    hi[1] = np.log(b[2]) - 1e-9
    if prob.two:
        hi[5] = np.log(b[2]) - 1e-9
    return lo, hi


def joint_least_squares(prob: JointProblem, start):
    """Least-squares solution of the joint problem from a physical start.

    Parameters
    ----------
    prob : JointProblem
    start : dict
        ``porb`` [d], ``asini`` [s], ``e``, ``varpi`` [rad], ``t_p`` [d] (and ``asini2`` [s], ``gamma`` [km/s]).

    Returns
    -------
    z : numpy.ndarray
        The solution as :meth:`JointProblem.residuals` takes it.
    chi2 : float
        Its chi^2 (formal errors).
    jac : numpy.ndarray
        The Jacobian of the residuals (zero columns for held parameters).
    """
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

    lo, hi = joint_bounds(prob, z.size)
    z = np.clip(z, lo, hi)
    best = optimize.least_squares(lambda p: prob.residuals(full(p)), z[free], method="trf", bounds=(lo[free], hi[free]),
                                  x_scale="jac", max_nfev=200 * free.sum())
    zf = full(best.x)
    jac = np.zeros((best.fun.size, z.size))
    jac[:, free] = best.jac
    return zf, float(best.fun @ best.fun), jac


def _jitter_sd(jit0, n, err):
    """Start width [s or km/s] of a jitter term: its rough error plus a small floor."""
    return jit0 / np.sqrt(2.0 * n) * 2.0 + 0.05 * np.median(err)


def joint_start(prob: JointProblem, starts):
    """:class:`Start` of a :class:`JointProblem`: the best joint least squares over ``starts``.

    Parameters
    ----------
    prob : JointProblem
    starts : list of dict
        Physical starts (:func:`joint_candidate_starts`, or the caller's own).

    Raises
    ------
    FitError
        The least squares failed from every start.
    """
    d1, d2, rv, e_max = prob.d1, prob.d2, prob.rv, prob.bounds[3]
    best, candidates = None, []
    for cand in starts:
        cand = dict(cand)
        if prob.porb_fixed is not None:
            cand["porb"] = prob.porb_fixed
        if prob.two and "asini2" not in cand:
            cand["asini2"] = cand["asini"]
        if rv is not None and "gamma" not in cand:
            cand["gamma"] = float(np.average(rv.rv, weights=1 / rv.rv_err**2))
        try:
            zc, chi2c, jacc = joint_least_squares(prob, cand)
        except (ValueError, np.linalg.LinAlgError):
            continue
        porb_c = float(np.exp(zc[0])) if prob.porb_fixed is None else float(prob.porb_fixed)
        inside = _joint_inside(prob, zc)
        candidates.append({"porb_start": float(cand["porb"]), "porb": porb_c, "chi2": chi2c, "source": "joint",
                           "inside_prior": inside})
        if np.isfinite(chi2c) and inside and (best is None or chi2c < best[1]):
            best = (zc, chi2c, jacc, cand)
    if best is None:
        raise FitError("the joint least-squares fit failed from every start (or left the prior range: "
                       f"{[(round(c['porb'], 3), c['inside_prior']) for c in candidates]})")
    z, chi2_start, jac, start = best
    n_nl = prob.n_nonlinear
    resid = prob.residuals(z)
    jit0 = rvj0 = 0.0
    k0 = 1.0
    off = 0
    if d1 is not None or d2 is not None:
        nd = (d1.n if d1 is not None else 0) + (d2.n if d2 is not None else 0)
        errs = np.concatenate([d.tau_err for d in (d1, d2) if d is not None])
        if prob.error_scale:  # chi^2 = dof with scaled errors; the jitter starts at 0 (see initial_orbit)
            lo_k, hi_k = ERROR_SCALE_RANGE
            k0 = float(np.clip(np.sqrt(np.sum(resid[:nd] ** 2) / max(nd - 4, 1)), 1.05 * lo_k, hi_k / 1.05))
        elif prob.jitter:
            jit0 = jitter_estimate(resid[:nd] * errs, errs, 4)
        off = nd
    if rv is not None and prob.rv_jitter:
        rvj0 = jitter_estimate(resid[off:] * rv.rv_err, rv.rv_err, 1)
    if jit0 > 0 or rvj0 > 0:  # refit with inflated errors: a better centre and curvature
        lo, hi = joint_bounds(prob, z.size)
        if prob.porb_fixed is not None:  # held: a zero-width box is not allowed, so bound it loosely
            lo[0], hi[0] = z[0] - 1e-12, z[0] + 1e-12
        sol = optimize.least_squares(lambda p: prob.residuals(p, (jit0, rvj0)), np.clip(z, lo, hi), method="trf",
                                     bounds=(lo, hi), x_scale="jac", max_nfev=200 * z.size)
        z, jac = sol.x, sol.jac
        if prob.porb_fixed is not None:
            jac[:, 0] = 0.0
    # marginal covariance of the nonlinear block, with a weak ridge
    jtj = jac.T @ jac + np.diag(np.full(z.size, 1e-10))
    cov = np.linalg.pinv(jtj)[:n_nl, :n_nl].copy() * k0**2  # the curvature with the scaled errors
    if prob.porb_fixed is not None:
        cov[0, :] = cov[:, 0] = 0.0
    e_c = z[2] ** 2 + z[3] ** 2
    if e_c >= 0.999 * e_max:  # keep the centre strictly inside the prior
        z[2:4] *= np.sqrt(0.99 * e_max / e_c)
    # to the sampled first-harmonic amplitudes and phase: centre mapped, covariance J cov J^T
    n_full = len(prob.full_names)
    phys = np.concatenate([z[:n_nl], np.zeros(n_full - n_nl)])
    d_map = np.eye(n_nl)
    for j in (2, 3):
        up, down = phys.copy(), phys.copy()
        up[j] += 1e-6
        down[j] -= 1e-6
        d_map[:, j] = (prob.to_sampled(up)[:n_nl] - prob.to_sampled(down)[:n_nl]) / 2e-6
    cov = d_map @ cov @ d_map.T
    if prob.porb_fixed is not None:
        cov[0, :] = cov[:, 0] = 0.0
    centre = list(prob.to_sampled(phys)[:n_nl])
    ndim = len(prob.full_names)
    big = np.zeros((ndim, ndim))
    big[:n_nl, :n_nl] = cov
    k = n_nl
    if prob.jitter:
        centre.append(jit0)
        big[k, k] = _jitter_sd(jit0, d1.n, k0 * d1.tau_err) ** 2
        k += 1
    if prob.error_scale:
        centre.append(np.log(k0))
        big[k, k] = 2.0 / (d1.n if d1 is not None else 1)
        k += 1
    if prob.rv_jitter:
        centre.append(rvj0)
        big[k, k] = _jitter_sd(rvj0, rv.n, rv.rv_err) ** 2
    keep = prob.keep
    centre = np.array(centre)
    if not np.isfinite(prob.log_prob(centre[keep][None, :])[0][0]):
        raise FitError(f"the joint start {dict(zip(prob.names, np.round(centre[keep], 6)))} lies outside the prior")
    porb0 = float(np.exp(z[0])) if prob.porb_fixed is None else float(prob.porb_fixed)
    info = {"start": {k: float(v) for k, v in start.items()}, "least_squares_chi2": chi2_start}
    return Start(centre=centre[keep], cov=big[np.ix_(keep, keep)], chi2=chi2_start, porb=porb0,
                 candidates=candidates, info=info)


def _joint_inside(prob: JointProblem, z):
    """Whether the nonlinear part of a joint least-squares vector has a finite posterior (jitters at 0)."""
    n_nl = prob.n_nonlinear
    full = np.concatenate([z[:n_nl], np.zeros(len(prob.full_names) - n_nl)])
    e = full[2] ** 2 + full[3] ** 2
    if e >= 0.999 * prob.bounds[3]:  # the start pulls e inside, as joint_start does
        full[2:4] *= np.sqrt(0.99 * prob.bounds[3] / e)
    return bool(np.isfinite(prob.log_prob(prob.to_sampled(full)[prob.keep][None, :])[0][0]))
