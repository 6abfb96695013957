"""The time-delay model of an orbit fit and its likelihood (paper Sect 2.3, 3.2).

Model
-----
A time delay measured from a light-curve segment is the mean of the
instantaneous delay of paper eq 3 over that segment (paper Sect 2.3.2).  With
the segment centred on ``t_i`` and ``Delta t_i`` long, the model is

    tau_model(t_i) = <tau_eq3>_[t_i - Delta t_i / 2, t_i + Delta t_i / 2]
                     + tau0 + gradient * (t_i - t_ref),

``tau0`` an offset [s] and ``gradient`` [s/d] the linear phase drift of
Sect 3.2 (a slightly wrong pulsation frequency, eq 30).

Paper eq 12 writes the segment mean as the Fourier series of eq 8 with each
harmonic damped by ``sinc(n pi eta)``, ``eta = Delta t / P``.  Here the same
mean is evaluated in closed form, without Bessel functions and without
truncating the series: with ``dl = (1 - e cos E) dE`` (Kepler's equation),

    int cos E dl = sin E - e (E / 2 + sin 2E / 4),
    int sin E dl = -cos E - (e / 2) sin^2 E,

so the averages of ``cos E`` and ``sin E`` over a segment follow from the
eccentric anomalies at its two ends, and eq 3,
``tau = -(a1 sin i / c) [(cos E - e) sin varpi + sqrt(1 - e^2) sin E cos varpi]``,
is linear in them.  This is eq 12 summed to infinite order (the tests check it
against :func:`phasemod.orbit.time_delay_series` to 1e-9 s), at the cost of
two Kepler solutions per point, for any ``0 <= e < 1`` and any ``eta``.
``Delta t = 0`` gives the instantaneous delay of eq 3 (no undersampling
correction: the paper's uncorrected fit).

Likelihood
----------
Gaussian errors ``sigma_i`` scaled by an optional error scale ``k`` and
with an optional jitter ``s`` [s] added in quadrature,

    ln L = -1/2 sum_i [ r_i^2 / V_i + ln 2 pi V_i ],   V_i = k^2 sigma_i^2 + s^2.

``k`` (default 1) says how far the errors the time-delay stage gives are off
for this star, either way: ``k < 1`` when they overestimate the scatter (a
jitter alone can only add noise); ``s`` is noise that does not scale with
them.

The model is linear in ``tau0`` and ``gradient``; with flat priors they can be
integrated out analytically (:func:`log_likelihood_marginal`), leaving a
likelihood of the five orbital elements alone.

All kernels are compiled with numba; ``*_kernel`` functions can be called from
other numba code (the log-posteriors of :mod:`phasemod.fitting.problem`).

Units: times [d] (BJD - 2400000 by convention), delays [s], ``asini`` =
a1 sin i / c [s], angles [rad], ``gradient`` [s/d].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
import pandas as pd

from phasemod.constants import KEPLER_LC_CADENCE

TWO_PI = 2.0 * np.pi
LN_TWO_PI = np.log(TWO_PI)

#: Below this half-width of a segment in mean anomaly [rad] the segment mean is
#: replaced by the delay at the centre: the closed form loses ~1e-16 / dl of
#: relative precision to cancellation, the centre value errs by ~dl^2 / 6.
_MIN_HALF_WIDTH = 1e-6

__all__ = [
    "DelayData",
    "segment_mean_delay",
    "time_delay_model",
    "chi2",
    "log_likelihood",
    "log_likelihood_marginal",
    "linear_parameters",
    "phase_bin",
    "RVData",
    "rv_model",
    "rv_log_likelihood_marginal",
    "joint_log_likelihood",
]


# --------------------------------------------------------------------------
# Compiled kernels
# --------------------------------------------------------------------------
#: A Halley step below this [rad] ends the iteration: the cubic convergence has then put E within
#: ~50 x 1e-18 rad of the root (the error constant f''^2 / 4 f'^2 - f''' / 6 f' stays below ~50 for
#: e <= 0.99), and sin E, cos E are carried over that last step by a third-order Taylor update.
_KEPLER_TOL = 1e-6

#: A solution at a nearby mean anomaly starts the next one (:func:`_kepler_near`) when the
#: extrapolated change of E is below this [rad]; else Danby's start.
_NEAR = 0.1


#: Below this offset [rad] from a neighbouring solution, sin and cos are that solution's rotated by
#: the offset (:func:`_rotate`) instead of recomputed.
_ROTATE = 0.1


@numba.njit(cache=True, inline="always")
def _rotate(s0, c0, d):
    """(sin(E0 + d), cos(E0 + d)) from sin E0, cos E0 for |d| <= 0.1: sin d and cos d from their
    series to d^9 and d^10 (truncation below 3e-19)."""
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))))
    cd = 1.0 - 0.5 * d2 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0))))
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


@numba.njit(cache=True, inline="always")
def _halley(m, e, ecc, n_iter):
    """Halley's iteration of E - e sin E = m from ``ecc``: (E, sin E, cos E, converged).

    sin and cos are computed at the start; after a step below :data:`_ROTATE`
    they are carried to the new iterate by :func:`_rotate` (no sine or cosine).
    """
    s = np.sin(ecc)
    c = np.cos(ecc)
    for _ in range(n_iter):
        f = ecc - e * s - m
        fp = 1.0 - e * c
        step = f / fp
        step = f / (fp - 0.5 * step * e * s)
        ecc -= step
        if abs(step) < _KEPLER_TOL:
            h = 0.5 * step * step
            g = step * (1.0 - step * step / 6.0)
            return ecc, s * (1.0 - h) - c * g, c * (1.0 - h) + s * g, True
        if abs(step) < _ROTATE:
            s, c = _rotate(s, c, -step)
        else:
            s = np.sin(ecc)
            c = np.cos(ecc)
    return ecc, np.sin(ecc), np.cos(ecc), False


@numba.njit(cache=True, inline="always")
def _kepler_reduced(m, e):
    """(E, sin E, cos E) with E - e sin E = m, for m in [-pi, pi].

    Halley's iteration from Danby's start ``E0 = m + 0.85 e sign(m)``, until a
    step is below :data:`_KEPLER_TOL` (E then at machine precision; sin E and
    cos E carried over that last step by a Taylor update instead of being
    recomputed).
    """
    ecc = m + 0.85 * e * (1.0 if m > 0.0 else -1.0 if m < 0.0 else 0.0)
    ecc, s, c, _ = _halley(m, e, ecc, 60)
    return ecc, s, c


@numba.njit(cache=True, inline="always")
def _kepler(m, e):
    """(E, sin E, cos E) for any real mean anomaly m, E continuous in m (E - m is 2 pi periodic)."""
    wraps = np.floor(m / TWO_PI + 0.5)
    ecc, s, c = _kepler_reduced(m - TWO_PI * wraps, e)
    return ecc + TWO_PI * wraps, s, c


@numba.njit(cache=True, inline="always")
def _kepler_near(m, e, m0, e0, s0, c0):
    """:func:`_kepler` at m, started from the solution (E0, sin E0, cos E0) at a nearby m0.

    The start is E0 + dE with dE the second-order Taylor step in m
    (dE/dm = 1 / (1 - e cos E), d^2E/dm^2 = -e sin E (dE/dm)^3); when that step is
    large, or the iteration does not settle in a few steps, Danby's start
    (:func:`_kepler`) instead.  Same root, same stopping rule: only the number
    of iterations changes.
    """
    dm = m - m0
    d1 = 1.0 / (1.0 - e * c0)
    step = dm * d1
    if abs(step) < _NEAR:
        ecc, s, c, ok = _halley(m, e, e0 + step - 0.5 * dm * dm * e * s0 * d1 * d1 * d1, 6)
        if ok:
            return ecc, s, c
    return _kepler(m, e)


@numba.njit(cache=True, inline="always")
def _kepler_rotate(m, e, m0, e0, s0, c0):
    """:func:`_kepler_near` for a solution (E0, sin E0, cos E0) at m0 close to m (a segment's start
    from the previous segment's end): Halley's iteration from the same start, with sin and cos of each
    iterate E0's rotated by the change of E (:func:`_rotate`), so no sine or cosine is computed;
    :func:`_kepler_near` if a change exceeds :data:`_ROTATE` or the iteration does not settle."""
    dm = m - m0
    d1 = 1.0 / (1.0 - e * c0)
    d = dm * d1 - 0.5 * dm * dm * e * s0 * d1 * d1 * d1
    if abs(d) < _ROTATE:
        ecc = e0 + d
        s, c = _rotate(s0, c0, d)
        for _ in range(4):
            f = ecc - e * s - m
            fp = 1.0 - e * c
            step = f / fp
            step = f / (fp - 0.5 * step * e * s)
            if abs(step) < _KEPLER_TOL:
                h = 0.5 * step * step
                g = step * (1.0 - step * step / 6.0)
                return ecc - step, s * (1.0 - h) - c * g, c * (1.0 - h) + s * g
            if abs(step) > _ROTATE:
                break
            ecc -= step
            s, c = _rotate(s, c, -step)
    return _kepler_near(m, e, m0, e0, s0, c0)


@numba.njit(cache=True)
def segment_mean_point(tc, half, porb, e, tp, sqrt_1me2):
    """Means of (cos E - e) and sqrt(1 - e^2) sin E over [tc - half, tc + half], both ends from Danby's start.

    The point-by-point reference of :func:`segment_means_kernel` (tests).
    """
    phase = (tc - tp) / porb
    phase -= np.floor(phase + 0.5)  # centre mean anomaly in [-pi, pi): full precision far from t_p
    lc = TWO_PI * phase
    dl = TWO_PI * half / porb
    if dl < _MIN_HALF_WIDTH:
        _, s, c = _kepler_reduced(lc, e)
        return c - e, sqrt_1me2 * s
    ea, sa, ca = _kepler(lc - dl, e)
    eb, sb, cb = _kepler(lc + dl, e)
    # int cos E dl = sin E - e (E/2 + sin E cos E / 2); int sin E dl = -cos E - e sin^2 E / 2
    int_cos = (sb - sa) - 0.5 * e * ((eb - ea) + (sb * cb - sa * ca))
    int_sin = (ca - cb) - 0.5 * e * (sb * sb - sa * sa)
    inv = 0.5 / dl
    return int_cos * inv - e, sqrt_1me2 * int_sin * inv


@numba.njit(cache=True)
def segment_means_kernel(t, half, porb, e, tp, with_partials, out):
    """Segment means of (cos E - e) and sqrt(1 - e^2) sin E at every t, and their partials.

    ``out[i]`` = (C, S, dC/dl, dS/dl, dC/d(dl), dS/d(dl), dC/de, dS/de) with l the
    centre mean anomaly and dl the half-width in mean anomaly (columns 2-7 only
    when ``with_partials``).  Each segment's start is solved from the previous
    segment's end (:func:`_kepler_near`; in time order they lie close
    together) and its end from its start.  The partials are exact:
    d/d(end) of int cos E dl is cos E at that end, and at fixed l
    ``d/de int cos E dl = -int sin^2 E dE``, ``d/de int sin E dl = int sin E cos E dE``
    (dl = (1 - e cos E) dE, dE/de = sin E / (1 - e cos E)).
    """
    sq = np.sqrt(1.0 - e * e)
    have = False
    m_prev = e_prev = s_prev = c_prev = 0.0
    n_prev = 0.0
    for i in range(t.size):
        phase = (t[i] - tp) / porb
        n_wrap = np.floor(phase + 0.5)
        lc = TWO_PI * (phase - n_wrap)  # centre mean anomaly in [-pi, pi): full precision far from t_p
        dl = TWO_PI * half[i] / porb
        if dl < _MIN_HALF_WIDTH:  # the delay at the centre
            _, s, c = _kepler_reduced(lc, e)
            out[i, 0], out[i, 1] = c - e, sq * s
            if with_partials:
                den = 1.0 / (1.0 - e * c)
                out[i, 2], out[i, 3] = -s * den, sq * c * den
                out[i, 4], out[i, 5] = 0.0, 0.0
                out[i, 6] = -s * s * den - 1.0
                out[i, 7] = -e / sq * s + sq * c * s * den
            have = False
            continue
        la, lb = lc - dl, lc + dl
        if have:  # the previous segment's end, in this point's frame of whole orbits
            shift = TWO_PI * (n_prev - n_wrap)
            ea, sa, ca = _kepler_rotate(la, e, m_prev + shift, e_prev + shift, s_prev, c_prev)
        else:
            ea, sa, ca = _kepler(la, e)
        eb, sb, cb = _kepler_near(lb, e, la, ea, sa, ca)
        have, m_prev, e_prev, s_prev, c_prev, n_prev = True, lb, eb, sb, cb, n_wrap
        # int cos E dl = sin E - e (E/2 + sin E cos E / 2); int sin E dl = -cos E - e sin^2 E / 2
        scb, sca = sb * cb, sa * ca
        int_cos = (sb - sa) - 0.5 * e * ((eb - ea) + (scb - sca))
        int_sin = (ca - cb) - 0.5 * e * (sb * sb - sa * sa)
        inv = 0.5 / dl
        mc, ms = int_cos * inv, int_sin * inv
        out[i, 0], out[i, 1] = mc - e, sq * ms
        if with_partials:
            out[i, 2], out[i, 3] = (cb - ca) * inv, sq * (sb - sa) * inv
            out[i, 4], out[i, 5] = (cb + ca) * inv - mc / dl, sq * ((sb + sa) * inv - ms / dl)
            out[i, 6] = -0.5 * ((eb - ea) - (scb - sca)) * inv - 1.0
            out[i, 7] = -e / sq * ms + sq * 0.5 * (sb * sb - sa * sa) * inv


@numba.njit(cache=True, fastmath={"nsz", "arcp", "contract", "reassoc"})
def orbit_model_kernel(t, half, porb, asini, e, varpi, tp, out):
    """Segment-mean delay of eq 3 [s] at every t (half-widths ``half`` [d]) into ``out``.

    As :func:`segment_means_kernel` (each segment end solved from its neighbour's), without partials.
    Compiled with the fast-math flags that change only the rounding (reassociation, fused
    multiply-add, reciprocals; not the NaN / infinity rules): ~10 per cent faster, results
    within 1e-11 s of the point-by-point solution (tests).
    """
    sin_w, cos_w = np.sin(varpi), np.cos(varpi)
    sq = np.sqrt(1.0 - e * e)
    have = False
    m_prev = e_prev = s_prev = c_prev = 0.0
    n_prev = 0.0
    for i in range(t.size):
        phase = (t[i] - tp) / porb
        n_wrap = np.floor(phase + 0.5)
        lc = TWO_PI * (phase - n_wrap)  # centre mean anomaly in [-pi, pi): full precision far from t_p
        dl = TWO_PI * half[i] / porb
        if dl < _MIN_HALF_WIDTH:  # the delay at the centre
            _, s, c = _kepler_reduced(lc, e)
            out[i] = -asini * ((c - e) * sin_w + sq * s * cos_w)
            have = False
            continue
        la, lb = lc - dl, lc + dl
        if have:
            shift = TWO_PI * (n_prev - n_wrap)
            ea, sa, ca = _kepler_rotate(la, e, m_prev + shift, e_prev + shift, s_prev, c_prev)
        else:
            ea, sa, ca = _kepler(la, e)
        eb, sb, cb = _kepler_near(lb, e, la, ea, sa, ca)
        have, m_prev, e_prev, s_prev, c_prev, n_prev = True, lb, eb, sb, cb, n_wrap
        # int cos E dl = sin E - e (E/2 + sin E cos E / 2); int sin E dl = -cos E - e sin^2 E / 2
        int_cos = (sb - sa) - 0.5 * e * ((eb - ea) + (sb * cb - sa * ca))
        int_sin = (ca - cb) - 0.5 * e * (sb * sb - sa * sa)
        inv = 0.5 / dl
        out[i] = -asini * ((int_cos * inv - e) * sin_w + sq * int_sin * inv * cos_w)


@numba.njit(cache=True)
def loglike_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp, tau0, gradient, jitter, work):
    """ln L with all seven parameters explicit (``work``: scratch array of len(t))."""
    return loglike_scaled_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp, tau0, gradient, 1.0, jitter,
                                 work)


@numba.njit(cache=True)
def loglike_scaled_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp, tau0, gradient, scale, jitter,
                          work):
    """:func:`loglike_kernel` with the errors scaled: variance ``(scale sigma_i)^2 + jitter^2``."""
    orbit_model_kernel(t, half, porb, asini, e, varpi, tp, work)
    s2 = jitter * jitter
    k2 = scale * scale
    total = 0.0
    for i in range(t.size):
        var = k2 * err[i] * err[i] + s2
        r = tau[i] - work[i] - tau0 - gradient * (t[i] - t_ref)
        total += r * r / var + np.log(var)
    return -0.5 * (total + t.size * LN_TWO_PI)


@numba.njit(cache=True)
def loglike_marginal_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp, jitter, use_gradient,
                            work, lin):
    """ln L integrated over tau0 (and gradient) with flat priors.

    ``lin`` (length 5) receives the conditional Gaussian of the linear
    parameters: mean (tau0, gradient) and covariance (c00, c01, c11).
    """
    return loglike_marginal_scaled_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp, 1.0, jitter,
                                          use_gradient, work, lin)


@numba.njit(cache=True)
def loglike_marginal_scaled_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp, scale, jitter,
                                   use_gradient, work, lin):
    """:func:`loglike_marginal_kernel` with the errors scaled: variance ``(scale sigma_i)^2 + jitter^2``."""
    orbit_model_kernel(t, half, porb, asini, e, varpi, tp, work)
    s2 = jitter * jitter
    k2 = scale * scale
    s0 = s1 = s2u = b0 = b1 = rr = logvar = 0.0
    for i in range(t.size):
        w = 1.0 / (k2 * err[i] * err[i] + s2)
        u = t[i] - t_ref
        r = tau[i] - work[i]
        s0 += w
        s1 += w * u
        s2u += w * u * u
        b0 += w * r
        b1 += w * u * r
        rr += w * r * r
        logvar -= np.log(w)
    if use_gradient:
        det = s0 * s2u - s1 * s1
        c00, c01, c11 = s2u / det, -s1 / det, s0 / det
        m0 = c00 * b0 + c01 * b1
        m1 = c01 * b0 + c11 * b1
        chi2_min = rr - (b0 * m0 + b1 * m1)
        log_det, k = np.log(det), 2.0
    else:
        c00, c01, c11 = 1.0 / s0, 0.0, 0.0
        m0, m1 = b0 / s0, 0.0
        chi2_min = rr - b0 * m0
        log_det, k = np.log(s0), 1.0
    lin[0], lin[1], lin[2], lin[3], lin[4] = m0, m1, c00, c01, c11
    return -0.5 * (chi2_min + logvar + (t.size - k) * LN_TWO_PI + log_det)


@numba.njit(cache=True, fastmath={"nsz", "arcp", "contract", "reassoc"})
def loglike_marginal_weighted_kernel(t, tau, w0, log_var0, half, t_ref, porb, asini, e, varpi, tp, scale,
                                     use_gradient, work, lin):
    """:func:`loglike_marginal_scaled_kernel` without jitter, from precomputed weights.

    ``w0 = 1 / sigma_i^2`` and ``log_var0 = sum ln sigma_i^2`` do not depend on
    the orbit: with variance ``(k sigma_i)^2`` every weight is ``w0 / k^2`` and
    ``sum ln V_i = n ln k^2 + log_var0``, so no division or logarithm per point.
    """
    orbit_model_kernel(t, half, porb, asini, e, varpi, tp, work)
    k2 = scale * scale
    s0 = s1 = s2u = b0 = b1 = rr = 0.0
    for i in range(t.size):
        w = w0[i]
        u = t[i] - t_ref
        r = tau[i] - work[i]
        wu = w * u
        s0 += w
        s1 += wu
        s2u += wu * u
        b0 += w * r
        b1 += wu * r
        rr += w * r * r
    inv = 1.0 / k2
    s0, s1, s2u, b0, b1, rr = s0 * inv, s1 * inv, s2u * inv, b0 * inv, b1 * inv, rr * inv
    logvar = t.size * np.log(k2) + log_var0
    if use_gradient:
        det = s0 * s2u - s1 * s1
        c00, c01, c11 = s2u / det, -s1 / det, s0 / det
        m0 = c00 * b0 + c01 * b1
        m1 = c01 * b0 + c11 * b1
        chi2_min = rr - (b0 * m0 + b1 * m1)
        log_det, k = np.log(det), 2.0
    else:
        c00, c01, c11 = 1.0 / s0, 0.0, 0.0
        m0, m1 = b0 / s0, 0.0
        chi2_min = rr - b0 * m0
        log_det, k = np.log(s0), 1.0
    lin[0], lin[1], lin[2], lin[3], lin[4] = m0, m1, c00, c01, c11
    return -0.5 * (chi2_min + logvar + (t.size - k) * LN_TWO_PI + log_det)


# --------------------------------------------------------------------------
# Data container
# --------------------------------------------------------------------------
@dataclass
class DelayData:
    """Time delays ready for fitting: float64 arrays of equal length.

    Attributes
    ----------
    time : numpy.ndarray
        Segment times t_i [d] (mean time of each segment's points).
    tau, tau_err : numpy.ndarray
        Delays and their 1-sigma errors [s].
    segment_length : numpy.ndarray
        Averaging window Delta t_i of each point [d]; 0 = instantaneous.
    t_ref : float
        Reference time [d] of the gradient term and of phi_p.
    meta : dict
        Free-form provenance (e.g. the binning that made these points).
    """

    time: np.ndarray
    tau: np.ndarray
    tau_err: np.ndarray
    segment_length: np.ndarray
    t_ref: float
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        n = np.asarray(self.time).size
        arrays = {}
        for name in ("time", "tau", "tau_err", "segment_length"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.ndim == 0:
                value = np.full(n, float(value))
            value = np.ascontiguousarray(value.ravel())
            if value.size != n:
                raise ValueError(f"DelayData: {name} has {value.size} values but time has {n}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"DelayData: {name} contains NaN or infinite values")
            arrays[name] = value
        if n < 3:
            raise ValueError(f"DelayData: need at least 3 time delays, got {n}")
        if np.any(arrays["tau_err"] <= 0):
            raise ValueError("DelayData: every tau_err must be positive")
        if np.any(arrays["segment_length"] < 0):
            raise ValueError("DelayData: segment lengths must be >= 0")
        for name, value in arrays.items():
            setattr(self, name, value)
        self.t_ref = float(self.t_ref)

    @property
    def half_window(self) -> np.ndarray:
        """Half of each averaging window [d] (what the kernels take)."""
        return 0.5 * self.segment_length

    @property
    def n(self) -> int:
        return self.time.size

    @property
    def span(self) -> float:
        """Time covered by the data, first segment start to last segment end [d]."""
        return float(np.max(self.time + self.half_window) - np.min(self.time - self.half_window))

    @classmethod
    def from_table(cls, delays: pd.DataFrame, segment_length=None, mode="mean", t_ref=None,
                   cadence=KEPLER_LC_CADENCE, name="delays"):
        """Delays from a :func:`phasemod.timedelays.measure_time_delays` table.

        Parameters
        ----------
        delays : pandas.DataFrame
            Columns ``time`` [d], ``tau`` [s], ``tau_err`` [s]; if it has a
            ``mode`` column only the rows with ``mode == mode`` are used.
        segment_length : float or array_like, optional
            Averaging window [d].  By default ``sqrt(12) time_rms`` where the
            table has the rms ``time_rms`` [d] of each segment's time stamps
            (:func:`phasemod.timedelays.measure_time_delays`): the uniform window
            centred on ``time`` with the variance of the points the delay was
            measured from, so that the model's smearing (paper eq 12) is the
            measurement's to second order in the window (a segment with gaps
            or missing cadences averages the orbit over a wider spread of times
            than its point count suggests); otherwise each row's covered length:
            ``segment_end - segment_start``, shortened to ``n_points * cadence``
            for a segment only partly filled (quarter ends), so that a window
            centred on the mean time of the points spans the points; else the
            table's ``attrs["segment_length"]``.
        mode : str, optional
            Which rows of a long table to fit ("mean", or a mode index).
        t_ref : float, optional
            Reference time [d]; default ``attrs["t_ref"]`` (the light curve's
            mid-point in :mod:`phasemod.timedelays.segments`), else the middle of the
            delays' time range.
        cadence : float, optional
            Sampling interval [d] of the light curve behind ``n_points``.
        name : str, optional
            Used in error messages.
        """
        if not isinstance(delays, pd.DataFrame):
            raise TypeError(f"{name}: expected a pandas DataFrame of time delays, "
                            f"got {type(delays).__name__}")
        missing = [c for c in ("time", "tau", "tau_err") if c not in delays.columns]
        if missing:
            raise ValueError(f"{name}: the delay table lacks column(s) {missing}")
        rows = delays
        if "mode" in delays.columns:
            rows = delays[delays["mode"].astype(str) == str(mode)]
            if rows.empty:
                raise ValueError(f"{name}: no rows with mode == {mode!r}")
        rows = rows[np.isfinite(rows["tau"]) & np.isfinite(rows["tau_err"]) & (rows["tau_err"] > 0)]
        rows = rows.sort_values("time")
        if segment_length is None:
            spread = rows["time_rms"].to_numpy(dtype=float) if "time_rms" in rows.columns else np.zeros(0)
            if spread.size and np.all(np.isfinite(spread) & (spread > 0)):
                # the uniform window with the mean and variance of the segment's own time stamps: the
                # delays average the orbit over those points (gaps and missing cadences included)
                length = np.sqrt(12.0) * spread
            elif {"segment_start", "segment_end"} <= set(rows.columns):
                length = (rows["segment_end"] - rows["segment_start"]).to_numpy(dtype=float)
                if "n_points" in rows.columns:
                    length = np.minimum(length, rows["n_points"].to_numpy(dtype=float) * cadence)
            elif "segment_length" in delays.attrs:
                length = float(delays.attrs["segment_length"])
            else:
                raise ValueError(
                    f"{name}: cannot tell the segment length (no segment_start/segment_end columns, no "
                    "attrs['segment_length']); pass segment_length= (0 for instantaneous delays)"
                )
        else:
            length = segment_length
        time = rows["time"].to_numpy(dtype=float)
        if t_ref is None:
            t_ref = delays.attrs.get("t_ref", 0.5 * (time.min() + time.max()) if time.size else 0.0)
        return cls(time, rows["tau"].to_numpy(dtype=float), rows["tau_err"].to_numpy(dtype=float), length,
                   float(t_ref), {"source": name, "mode": str(mode)})

    def with_errors(self, tau_err) -> "DelayData":
        """A copy with other errors (e.g. scaled) [s]."""
        return DelayData(self.time, self.tau, tau_err, self.segment_length, self.t_ref, dict(self.meta))


# --------------------------------------------------------------------------
# Python-level model and likelihood
# --------------------------------------------------------------------------
def _check_orbit(porb, asini, e):
    if not (np.isfinite(porb) and porb > 0):
        raise ValueError(f"orbital period must be positive, got {porb}")
    if not np.isfinite(asini):
        raise ValueError(f"asini must be finite, got {asini}")
    if not 0.0 <= e < 1.0:
        raise ValueError(f"eccentricity must satisfy 0 <= e < 1, got {e}")


def segment_mean_delay(t, porb, asini, e, varpi, tp, segment_length=0.0):
    """Mean of the delay of paper eq 3 over segments centred on ``t`` [s].

    Equal to :func:`phasemod.orbit.time_delay_series` with ``segment_length``
    and infinitely many harmonics (paper eq 12, including the orbit-averaged
    delay), and to :func:`phasemod.orbit.time_delay` for ``segment_length=0``.

    Parameters
    ----------
    t : array_like
        Segment centres [d].
    porb, asini, e, varpi, tp : float
        Period [d], a1 sin i / c [s], eccentricity, argument of periastron
        [rad], time of periastron [d].
    segment_length : float or array_like, optional
        Segment length(s) Delta t [d], broadcast against ``t``.

    Returns
    -------
    numpy.ndarray
        Mean delay [s], the shape of ``t``.
    """
    _check_orbit(porb, asini, e)
    t = np.asarray(t, dtype=float)
    length = np.broadcast_to(np.asarray(segment_length, dtype=float), t.shape).ravel()
    t_flat = t.ravel()
    if np.any(length < 0):
        raise ValueError("segment lengths must be >= 0")
    out = np.empty(t_flat.size)
    orbit_model_kernel(np.ascontiguousarray(t_flat), np.ascontiguousarray(0.5 * length, dtype=float),
                       float(porb), float(asini), float(e), float(varpi), float(tp), out)
    return out.reshape(t.shape)


def time_delay_model(t, porb, asini, e, varpi, tp, tau0=0.0, gradient=0.0, t_ref=0.0, segment_length=0.0):
    """The full fit model: segment-mean orbit delay + tau0 + gradient (t - t_ref) [s].

    Parameters
    ----------
    t, porb, asini, e, varpi, tp, segment_length
        As in :func:`segment_mean_delay`.
    tau0 : float, optional
        Offset [s].
    gradient : float, optional
        Linear drift [s/d] (paper Sect 3.2).
    t_ref : float, optional
        Time [d] at which the drift term vanishes.
    """
    t = np.asarray(t, dtype=float)
    return segment_mean_delay(t, porb, asini, e, varpi, tp, segment_length) + tau0 + gradient * (t - t_ref)


def chi2(data: DelayData, porb, asini, e, varpi, tp, tau0=0.0, gradient=0.0, jitter=0.0, error_scale=1.0):
    """Chi-squared of the delays against the model, errors sqrt((k sigma)^2 + jitter^2), k = ``error_scale``."""
    model = time_delay_model(data.time, porb, asini, e, varpi, tp, tau0, gradient, data.t_ref,
                             data.segment_length)
    return float(np.sum((data.tau - model) ** 2 / ((error_scale * data.tau_err) ** 2 + jitter**2)))


def log_likelihood(data: DelayData, porb, asini, e, varpi, tp, tau0=0.0, gradient=0.0, jitter=0.0,
                   error_scale=1.0):
    """Gaussian ln L of the delays for all seven parameters (plus jitter [s] and error scale)."""
    _check_orbit(porb, asini, e)
    work = np.empty(data.n)
    return float(loglike_scaled_kernel(data.time, data.tau, data.tau_err, data.half_window, data.t_ref,
                                       float(porb), float(asini), float(e), float(varpi), float(tp), float(tau0),
                                       float(gradient), float(error_scale), float(jitter), work))


def log_likelihood_marginal(data: DelayData, porb, asini, e, varpi, tp, jitter=0.0, gradient=True,
                            error_scale=1.0):
    """ln of the likelihood integrated over tau0 (and the gradient) with flat priors.

    ``ln int int L dtau0 dgradient`` (up to the constant prior width): exact,
    because the model is linear in both.  ``gradient=False`` integrates over
    tau0 only (gradient fixed at zero).
    """
    _check_orbit(porb, asini, e)
    work, lin = np.empty(data.n), np.empty(5)
    return float(loglike_marginal_scaled_kernel(data.time, data.tau, data.tau_err, data.half_window, data.t_ref,
                                                float(porb), float(asini), float(e), float(varpi), float(tp),
                                                float(error_scale), float(jitter), bool(gradient), work, lin))


def linear_parameters(data: DelayData, porb, asini, e, varpi, tp, jitter=0.0, gradient=True, error_scale=1.0):
    """Conditional posterior of (tau0, gradient) given the orbit: mean [s, s/d] and 2x2 covariance.

    With ``gradient=False`` the gradient row and column are zero.
    """
    _check_orbit(porb, asini, e)
    work, lin = np.empty(data.n), np.empty(5)
    loglike_marginal_scaled_kernel(data.time, data.tau, data.tau_err, data.half_window, data.t_ref, float(porb),
                                   float(asini), float(e), float(varpi), float(tp), float(error_scale),
                                   float(jitter), bool(gradient), work, lin)
    return lin[:2].copy(), np.array([[lin[2], lin[3]], [lin[3], lin[4]]])


# --------------------------------------------------------------------------
# Phase binning (paper Sect 2.3.5)
# --------------------------------------------------------------------------
def phase_bin(data: DelayData, porb, n_bins=50) -> DelayData:
    """Fold the delays on ``porb`` and average them in phase bins.

    Each bin's delay is the inverse-variance weighted mean of its points, with
    error ``1 / sqrt(sum w)``; it sits at the weighted mean phase
    (``t = t_ref + phase * porb``, within one cycle after ``t_ref``).  Its
    averaging window is the one with the same second moment as all the
    sampling inside the bin: ``Delta t_b^2 = 12 [<(t - t_b)^2>_w + <Delta t^2>_w / 12]``,
    so the segment smearing and the bin width are both corrected to second
    order in ``Delta t / P``.

    Only valid for a fixed period and without a phase drift (the fold assumes
    both); the fit (:func:`phasemod.fitting.fit_orbit` with ``n_bins``) fixes P and
    sets the gradient to zero.  Jitter cannot be fitted to binned data (it acts
    per original point) and the errors must be right before binning.

    Parameters
    ----------
    data : DelayData
        The delays.
    porb : float
        Folding period [d].
    n_bins : int, optional
        Number of equal phase bins; empty bins are dropped.

    Returns
    -------
    DelayData
        One point per non-empty bin, ``meta["binned"]`` records the fold.
    """
    porb = float(porb)
    if not (np.isfinite(porb) and porb > 0):
        raise ValueError(f"phase_bin: folding period must be positive, got {porb}")
    if int(n_bins) < 3:
        raise ValueError(f"phase_bin: need at least 3 bins, got {n_bins}")
    n_bins = int(n_bins)
    phase = np.mod((data.time - data.t_ref) / porb, 1.0)
    index = np.minimum((phase * n_bins).astype(int), n_bins - 1)
    w = 1.0 / data.tau_err**2
    out_t, out_tau, out_err, out_len = [], [], [], []
    for b in range(n_bins):
        sel = index == b
        if not sel.any():
            continue
        wb = w[sel]
        wsum = wb.sum()
        ph = np.sum(wb * phase[sel]) / wsum
        spread = np.sum(wb * ((phase[sel] - ph) * porb) ** 2) / wsum
        second = spread + np.sum(wb * data.segment_length[sel] ** 2) / (12 * wsum)
        out_t.append(data.t_ref + ph * porb)
        out_tau.append(np.sum(wb * data.tau[sel]) / wsum)
        out_err.append(1.0 / np.sqrt(wsum))
        out_len.append(np.sqrt(12.0 * second))
    meta = dict(data.meta, binned={"porb": porb, "n_bins": n_bins, "n_points": int(data.n)})
    return DelayData(np.array(out_t), np.array(out_tau), np.array(out_err), np.array(out_len), data.t_ref,
                     meta)


# --------------------------------------------------------------------------
# Radial velocities (paper Sect 4): instantaneous, with a systemic velocity
# --------------------------------------------------------------------------
#: c / (1 km/s) times 2 pi / 1 day: K [km/s] = KFAC * asini [s] / (P [d] sqrt(1 - e^2)).
_KFAC = TWO_PI * 299792.458 / 86400.0


@numba.njit(cache=True)
def rv_shape_kernel(t, porb, e, varpi, tp, out):
    """``g(t) = cos(f + varpi) + e cos(varpi)`` at every t: v_r = gamma - K g (star 1)."""
    sin_w, cos_w = np.sin(varpi), np.cos(varpi)
    sq = np.sqrt(1.0 - e * e)
    for i in range(t.size):
        phase = (t[i] - tp) / porb
        phase -= np.floor(phase + 0.5)
        _, s, c = _kepler_reduced(TWO_PI * phase, e)
        den = 1.0 - e * c
        cos_f, sin_f = (c - e) / den, sq * s / den
        out[i] = cos_f * cos_w - sin_f * sin_w + e * cos_w


@numba.njit(cache=True)
def rv_loglike_marginal_kernel(t, v, err, comp, porb, asini1, asini2, e, varpi, tp, jitter, work, lin):
    """ln L of RVs of one or both stars, integrated over a shared systemic velocity gamma (flat prior).

    ``comp[i]`` is 1 or 2: the star the velocity belongs to.  Star 2 moves
    opposite to star 1 (varpi2 = varpi1 + pi) with K2 from ``asini2``.
    ``lin`` receives the conditional mean and variance of gamma [km/s].
    """
    rv_shape_kernel(t, porb, e, varpi, tp, work)
    kfac = _KFAC / (porb * np.sqrt(1.0 - e * e))
    k1, k2 = kfac * asini1, -kfac * asini2
    s2 = jitter * jitter
    s0 = b0 = rr = logvar = 0.0
    for i in range(t.size):
        w = 1.0 / (err[i] * err[i] + s2)
        k = k1 if comp[i] == 1 else k2
        r = v[i] + k * work[i]
        s0 += w
        b0 += w * r
        rr += w * r * r
        logvar -= np.log(w)
    m0 = b0 / s0
    lin[0], lin[1] = m0, 1.0 / s0
    return -0.5 * (rr - b0 * m0 + logvar + (t.size - 1) * LN_TWO_PI + np.log(s0))


@dataclass
class RVData:
    """Radial velocities of one or both stars, ready for fitting.

    Attributes
    ----------
    time : numpy.ndarray
        Epochs [d] (BJD - 2400000).
    rv, rv_err : numpy.ndarray
        Velocities and 1-sigma errors [km/s].
    component : numpy.ndarray of int64
        1 (the primary, whose delays define varpi) or 2 (the companion).
    """

    time: np.ndarray
    rv: np.ndarray
    rv_err: np.ndarray
    component: np.ndarray

    def __post_init__(self):
        n = np.asarray(self.time).size
        for name in ("time", "rv", "rv_err"):
            value = np.ascontiguousarray(np.asarray(getattr(self, name), dtype=np.float64).ravel())
            if value.size != n:
                raise ValueError(f"RVData: {name} has {value.size} values but time has {n}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"RVData: {name} contains NaN or infinite values")
            setattr(self, name, value)
        comp = np.broadcast_to(np.asarray(self.component, dtype=np.int64), (n,))
        self.component = np.ascontiguousarray(comp)
        if n < 1:
            raise ValueError("RVData: no radial velocities")
        if np.any(self.rv_err <= 0):
            raise ValueError("RVData: every rv_err must be positive")
        if not np.all(np.isin(self.component, (1, 2))):
            raise ValueError("RVData: component must be 1 or 2")

    @property
    def n(self) -> int:
        return self.time.size

    @property
    def has_secondary(self) -> bool:
        return bool(np.any(self.component == 2))

    @classmethod
    def from_tables(cls, rv1=None, rv2=None) -> "RVData":
        """Join the RV tables (columns time, rv, rv_err) of star 1 and/or star 2."""
        parts = [(df, c) for df, c in ((rv1, 1), (rv2, 2)) if df is not None and len(df)]
        if not parts:
            raise ValueError("RVData.from_tables: no RV table given")
        t = np.concatenate([df["time"].to_numpy(float) for df, _ in parts])
        v = np.concatenate([df["rv"].to_numpy(float) for df, _ in parts])
        e = np.concatenate([df["rv_err"].to_numpy(float) for df, _ in parts])
        c = np.concatenate([np.full(len(df), k) for df, k in parts])
        return cls(t, v, e, c)


def rv_model(t, porb, asini, e, varpi, tp, gamma=0.0, component=1, asini2=None):
    """Instantaneous RV model [km/s] (equal to :func:`phasemod.orbit.radial_velocity`).

    ``component=2`` gives the companion's velocity, with ``asini2`` [s] and
    varpi + pi.
    """
    _check_orbit(porb, asini, e)
    t = np.ascontiguousarray(np.asarray(t, dtype=float).ravel())
    g = np.empty(t.size)
    rv_shape_kernel(t, float(porb), float(e), float(varpi), float(tp), g)
    k = _KFAC / (porb * np.sqrt(1.0 - e * e))
    amp = k * asini if component == 1 else -k * (asini if asini2 is None else asini2)
    return gamma - amp * g


def rv_log_likelihood_marginal(rv: RVData, porb, asini, e, varpi, tp, asini2=0.0, jitter=0.0):
    """ln L of the RVs integrated over gamma; returns (ln L, gamma mean [km/s], gamma sd [km/s])."""
    _check_orbit(porb, asini, e)
    work, lin = np.empty(rv.n), np.empty(2)
    ll = rv_loglike_marginal_kernel(rv.time, rv.rv, rv.rv_err, rv.component, float(porb), float(asini),
                                    float(asini2), float(e), float(varpi), float(tp), float(jitter), work, lin)
    return float(ll), float(lin[0]), float(np.sqrt(lin[1]))


def joint_log_likelihood(porb, asini, e, varpi, tp, delays=None, rv=None, delays2=None, asini2=0.0,
                         jitter=0.0, rv_jitter=0.0, gradient=True, error_scale=1.0):
    """ln L of delays (eq 12 smearing), the companion's delays and RVs, linear parameters integrated out.

    chi^2 = chi^2(delays of star 1) + chi^2(delays of star 2, asini2, varpi + pi)
    + chi^2(RVs, instantaneous, shared gamma); each delay set has its own
    tau0 and gradient, all integrated out with flat priors; both delay sets
    share ``jitter`` and ``error_scale``.
    """
    total = 0.0
    if delays is not None:
        total += log_likelihood_marginal(delays, porb, asini, e, varpi, tp, jitter, gradient, error_scale)
    if delays2 is not None:
        total += log_likelihood_marginal(delays2, porb, asini2, e, np.mod(varpi + np.pi, TWO_PI), tp, jitter,
                                         gradient, error_scale)
    if rv is not None:
        total += rv_log_likelihood_marginal(rv, porb, asini, e, varpi, tp, asini2, rv_jitter)[0]
    return total
