"""The posteriors the fitting engine samples: one star's delays, or any mix of delays and RVs.

A *problem* knows everything about one posterior that the engine
(:func:`phasemod.fitting.engine.sample_posterior`) needs, and nothing about
how it is started or run:

``names``, ``periodic``, ``floor``
    The sampled parameters, which of them are angles, the smallest proposal
    widths.
``log_prob(theta)``
    Vectorised ln posterior (up to a constant) of rows of sampled vectors;
    with the conditionals of the analytically integrated linear parameters
    as blobs.
``derived(chains)``
    Reported functions of the sampled parameters whose convergence the
    sampler checks as well (R-hat, ESS).
``physical(res, rng)``, ``physical_names``
    Sampler output -> chains of the reported parameters (the linear ones
    drawn from their conditionals).
``report``, ``limit_checks``, ``goodness(res, chains)``
    Which reported parameters must converge, which prior bounds to watch,
    and chi^2 at the best sample.

:class:`OrbitProblem` is the delays of one star, compiled (numba);
:class:`JointProblem` adds radial velocities of one or both stars and the
delays of a second pulsator (paper Sect 4).  Parameterisation and priors
are those of :mod:`phasemod.fitting.engine`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy import stats

from phasemod import orbit
from phasemod.fitting.likelihood import (
    DelayData,
    loglike_marginal_kernel,
    loglike_marginal_scaled_kernel,
    loglike_marginal_weighted_kernel,
    loglike_scaled_kernel,
    orbit_model_kernel,
    rv_loglike_marginal_kernel,
    rv_shape_kernel,
)
from phasemod.fitting.result import CIRCULAR, JOINT_PHYSICAL, PHYSICAL, centre_circular

TWO_PI = 2.0 * np.pi

__all__ = ["SAMPLED", "P", "A", "X", "Y", "PSI", "JIT", "TAU0", "GRAD", "ESC", "ERROR_SCALE_RANGE", "ASINI_PRIORS",
           "asini_knee", "check_asini_prior", "ANGLES", "E_ZERO_LEVEL", "e_resolved",
           "first_harmonic", "orbit_from_sampled", "sampled_from_orbit",
           "OrbitProblem", "JointProblem", "rv_k_factor"]

#: Names of the full sampling vector and (P, A, ...) their indices of :class:`OrbitProblem` (see
#: :mod:`phasemod.fitting.engine`): ``ln_amp1`` and ``psi1`` are the amplitude and phase of the delay
#: curve's first harmonic (:func:`first_harmonic`), the best-measured numbers of any orbit.
SAMPLED = ("ln_porb", "ln_amp1", "sqrt_e_cos_w", "sqrt_e_sin_w", "psi1", "jitter", "tau0", "gradient",
           "ln_error_scale")
P, A, X, Y, PSI, JIT, TAU0, GRAD, ESC = range(9)

#: Prior range of the error scale k (uniform in ln k: scale-invariant, no preference for errors too large
#: or too small): the delays' errors may be off by up to this factor either way.
ERROR_SCALE_RANGE = (0.1, 10.0)
_LN_K = tuple(float(v) for v in np.log(ERROR_SCALE_RANGE))

#: Smallest proposal standard deviations of the sampled parameters (numerical safety only).
_FLOOR = {"ln_porb": 1e-9, "ln_amp1": 1e-8, "sqrt_e_cos_w": 1e-5, "sqrt_e_sin_w": 1e-5, "psi1": 1e-5,
          "jitter": 1e-4, "tau0": 1e-6, "gradient": 1e-9, "ln_error_scale": 1e-6}
_JOINT_FLOOR = {"ln_porb": 1e-10, "ln_amp1": 1e-8, "ln_amp2": 1e-8, "sqrt_e_cos_w": 1e-6, "psi1": 1e-6,
                "sqrt_e_sin_w": 1e-6, "jitter": 1e-5, "rv_jitter": 1e-5, "ln_error_scale": 1e-6}


#: Reported angles that a circular orbit does not define (varpi, and with it the time of periastron).
#: Their R-hat and ESS are always reported, but they gate convergence only where the
#: eccentricity is resolved (:func:`e_resolved`); the phase that is defined at any e, psi
#: (the first harmonic's), always does.
ANGLES = ("varpi", "phi_p", "t_p", "varpi2")

#: chi^2 (2 degrees of freedom) of the 95 per cent region of the eccentricity vector.
E_ZERO_LEVEL = float(stats.chi2.ppf(0.95, 2))


def e_resolved(sqrt_e_cos_w, sqrt_e_sin_w, level=E_ZERO_LEVEL):
    """Whether a posterior of the eccentricity vector excludes a circular orbit.

    The vector ``(sqrt(e) cos varpi, sqrt(e) sin varpi)`` is sampled; e is
    *consistent with 0* when the origin lies inside the 95 per cent region of
    its posterior, taken as the ellipse of the samples' mean and covariance:
    Mahalanobis distance^2 of the origin ``m^T C^-1 m`` below ``level``
    (chi^2_2 at 0.95 = 5.99).  Then varpi, phi_p and t_p are undefined in
    part of the posterior and their chains need not converge.

    Parameters
    ----------
    sqrt_e_cos_w, sqrt_e_sin_w : array_like
        Samples (any shape, the same for both).
    level : float, optional
        Threshold of the squared distance.

    Returns
    -------
    bool
        True when e is resolved (the origin lies outside the region).
    """
    pts = np.column_stack([np.ravel(sqrt_e_cos_w), np.ravel(sqrt_e_sin_w)])
    m = pts.mean(axis=0)
    c = np.atleast_2d(np.cov(pts, rowvar=False))
    if not np.all(np.isfinite(c)):
        return False
    d2 = float(m @ np.linalg.pinv(c) @ m) if np.any(c) else (np.inf if np.any(m) else 0.0)
    return bool(d2 > level)


def _gate(names):
    """Indices of the sampled parameters whose own R-hat and ESS gate convergence.

    Not the signed white-noise terms: the posterior of ``s`` is symmetric about
    0 (only s^2 enters), so chains may sit at +s or -s; |s| is checked instead
    (a derived quantity).  Not ln k either when a jitter is fitted beside it:
    for errors of similar size the data fix ``k^2 sigma^2 + s^2``, not how it
    splits into k and s, so the two wander along a ridge the orbit does not
    feel; the noise level they make together (``noise_rms``, a derived
    quantity) gates instead.
    """
    skip = {"jitter", "rv_jitter"} | ({"ln_error_scale"} if "jitter" in names else set())
    return [k for k, n in enumerate(names) if n not in skip]


#: Priors of a1 sin i / c (:class:`OrbitProblem`, :class:`JointProblem`).
ASINI_PRIORS = ("uniform", "modified_jeffreys")


def check_asini_prior(name):
    """Raise ValueError unless ``name`` is one of :data:`ASINI_PRIORS`."""
    if name not in ASINI_PRIORS:
        raise ValueError(f"asini_prior must be one of {ASINI_PRIORS}, got {name!r}")


def asini_knee(data: DelayData):
    """Knee a0 [s] of the modified Jeffreys prior of a1 sin i / c: ``median(sigma) sqrt(2 / n)``.

    The noise of a sinusoid's amplitude fitted to n delays of error sigma:
    below it the delays cannot tell an orbit's size, and the prior is
    uniform (finite mass near 0, where a log-uniform prior would put an
    infinite mass on "no orbit"); above it log-uniform, which unlike a
    uniform prior does not favour large orbits (Gregory 2005, RV amplitudes).
    """
    return float(np.median(data.tau_err) * np.sqrt(2.0 / max(data.n, 1)))


def noise_rms(err, scale, jitter):
    """rms delay error the likelihood uses, ``sqrt(k^2 <sigma^2> + s^2)`` [s], for arrays of k and s."""
    return np.sqrt(scale**2 * np.mean(err**2) + jitter**2)


def first_harmonic(e, varpi):
    """Amplitude factor xi_1 and phase offset delta_1 [rad] of the first harmonic of the delay curve.

    Paper eqs 9-10 for n = 1 (:func:`phasemod.orbit.fourier_coefficients`):
    ``xi_1 cos theta_1 = 2 sqrt(1 - e^2) (J_1(e) / e) cos varpi``,
    ``xi_1 sin theta_1 = 2 J_1'(e) sin varpi``, with J_0 and J_1 summed as
    their power series (12 terms: exact to rounding for e < 1), and
    ``delta_1 = theta_1 - varpi`` wrapped into (-pi, pi].  The first harmonic of
    the delays is ``-(a1 sin i / c) xi_1 sin(l + theta_1)``: its amplitude
    ``a1 sin i / c * xi_1`` and phase are what a delay curve measures best, at
    any e and even when the orbit is undersampled, while a1 sin i / c and e
    alone trade off along a thin curved ridge.  xi_1 = 1, delta_1 = 0 at e = 0.

    Parameters
    ----------
    e, varpi : float or numpy.ndarray
        Eccentricity (0 <= e < 1) and argument of periastron [rad].

    Returns
    -------
    xi1, delta1 : float or numpy.ndarray
    """
    h = 0.5 * e
    h2 = h * h
    term0 = 1.0 + 0.0 * e  # J_0: sum (-1)^k h^2k / (k!)^2
    term1 = 0.5 + 0.0 * e  # J_1(e) / e: sum (-1)^k h^2k / (2 k! (k+1)!)
    j0 = term0
    j1e = term1
    for k in range(1, 13):
        term0 = -term0 * h2 / (k * k)
        term1 = -term1 * h2 / (k * (k + 1))
        j0 = j0 + term0
        j1e = j1e + term1
    c = 2.0 * np.sqrt(1.0 - e * e) * j1e * np.cos(varpi)
    s = 2.0 * (j0 - j1e) * np.sin(varpi)  # J_1'(e) = J_0(e) - J_1(e) / e
    delta = np.arctan2(s, c) - varpi
    delta = np.arctan2(np.sin(delta), np.cos(delta))
    return np.hypot(c, s), delta


_first_harmonic = numba.njit(cache=True)(first_harmonic)


def orbit_from_sampled(ln_porb, ln_amp1, x, y, psi1):
    """Sampled (ln P, ln amp1, sqrt(e) cos w, sqrt(e) sin w, psi1) -> (P [d], a1 sin i / c [s], e, varpi, psi).

    ``psi = varpi - 2 pi (t_p - t_ref) / P`` is the phase the likelihood takes;
    ``psi1 = psi + delta_1`` the first harmonic's, ``ln amp1 = ln(a1 sin i / c) + ln xi_1``
    (:func:`first_harmonic`).  For fixed e and varpi both shifts are constants,
    so the Jacobian of the map is 1 and the priors stay those of
    :mod:`phasemod.fitting.engine`.
    """
    e = x * x + y * y
    varpi = np.arctan2(y, x)
    xi1, delta1 = first_harmonic(np.minimum(e, 1.0 - 1e-12), varpi)
    return np.exp(ln_porb), np.exp(ln_amp1) / xi1, e, varpi, psi1 - delta1


def sampled_from_orbit(porb, asini, x, y, psi):
    """The inverse of :func:`orbit_from_sampled`: (ln P, ln amp1, x, y, psi1)."""
    e = x * x + y * y
    xi1, delta1 = first_harmonic(np.minimum(e, 1.0 - 1e-12), np.arctan2(y, x))
    return np.log(porb), np.log(asini) + np.log(xi1), x, y, psi + delta1


def rv_k_factor(porb, e):
    """K / asini [km/s per s] = 2 pi c / (P sqrt(1 - e^2)), P in days."""
    return orbit.semi_amplitude(porb, 1.0, e)


# --------------------------------------------------------------------------
# One star's delays (compiled)
# --------------------------------------------------------------------------
@numba.njit(cache=True)
def _log_post_kernel(theta, free, template, t, tau, err, half, t_ref, bounds, marginal, use_gradient,
                     out, blobs, w0, log_var0, work, lin, full):
    """ln posterior (up to a constant) of each row of ``theta``; blobs get (tau0, grad) conditionals.

    ``w0 = 1 / err^2`` and ``log_var0 = sum ln err^2`` (fixed by the data) serve the rows without
    jitter; ``work`` (len(t)), ``lin`` (5) and ``full`` (a copy of ``template``) are scratch space.
    """
    full[:] = template
    for c in range(theta.shape[0]):
        for j in range(free.size):
            full[free[j]] = theta[c, j]
        porb, x, y, jitter = np.exp(full[0]), full[2], full[3], full[5]
        e = x * x + y * y
        if not (e < bounds[3] and bounds[0] <= porb <= bounds[1] and abs(jitter) <= bounds[4]
                and bounds[5] <= full[8] <= bounds[6]):
            out[c] = -np.inf
            continue
        scale = np.exp(full[8])  # uniform prior in ln k: no Jacobian
        # first-harmonic amplitude and phase -> a1 sin i / c and psi (unit Jacobian)
        varpi = np.arctan2(y, x)
        xi1, delta1 = _first_harmonic(e, varpi)
        ln_asini = full[1] - np.log(xi1)
        asini = np.exp(ln_asini)
        psi = full[4] - delta1
        if not (0.0 < asini <= bounds[2]):
            out[c] = -np.inf
            continue
        tp = t_ref + (varpi - psi) / (2.0 * np.pi) * porb
        # uniform prior in P and, in asini, uniform or modified Jeffreys 1 / (asini + a0): with the
        # Jacobian of the log parameters, ln P + ln asini (- ln(asini + a0))
        log_jac = full[0] + ln_asini
        if bounds[7] < 0.5:
            log_jac -= np.log(asini + bounds[8])
        if marginal:
            if jitter == 0.0:
                ll = loglike_marginal_weighted_kernel(t, tau, w0, log_var0, half, t_ref, porb, asini, e, varpi,
                                                      tp, scale, use_gradient, work, lin)
            else:
                ll = loglike_marginal_scaled_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp, scale,
                                                    jitter, use_gradient, work, lin)
            out[c] = log_jac + ll
            for k in range(5):
                blobs[c, k] = lin[k]
        else:
            grad = full[7] if use_gradient else 0.0
            out[c] = log_jac + loglike_scaled_kernel(t, tau, err, half, t_ref, porb, asini, e, varpi, tp,
                                                     full[6], grad, scale, jitter, work)


@dataclass
class OrbitProblem:
    """The posterior of one star's delays: data, bounds and which parameters are sampled.

    Parameters
    ----------
    data : DelayData
        The delays, with ``t_ref`` the sampler's pivot (their weighted mean time).
    porb_min, porb_max : float
        Period prior range [d].
    asini_max : float
        Upper bound of a1 sin i / c [s].
    e_max : float
        Upper bound of the eccentricity (< 1).
    jitter_max : float
        Upper bound of |jitter| [s].
    jitter, gradient, marginal : bool
        Fit a white-noise term; fit the drift; integrate tau0 (and gradient) out.
    porb_fixed : float or None
        Period held fixed [d].
    t_report : float, optional
        Reference time [d] of the reported phase and offset (default ``data.t_ref``).
    m1 : float, optional
        Primary mass [Msun] of ``m2_min``.
    error_scale : bool, optional
        Fit an error scale k (errors ``sqrt(k^2 sigma^2 + s^2)``, ln k uniform
        on :data:`ERROR_SCALE_RANGE`).
    asini_prior : {"uniform", "modified_jeffreys"}, optional
        Prior of a1 sin i / c on (0, asini_max]: uniform, or ``1 / (asini + a0)``
        (log-uniform above the knee a0 = :func:`asini_knee`, uniform below it).
    """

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
    t_report: float | None = None
    m1: float = np.nan
    error_scale: bool = False
    asini_prior: str = "uniform"

    physical_names = PHYSICAL

    def __post_init__(self):
        if self.t_report is None:
            self.t_report = self.data.t_ref
        free = [A, X, Y, PSI] if self.porb_fixed is not None else [P, A, X, Y, PSI]
        if self.jitter:
            free.append(JIT)
        if self.error_scale:
            free.append(ESC)
        if not self.marginal:
            free.append(TAU0)
            if self.gradient:
                free.append(GRAD)
        self.free = np.array(free, dtype=np.int64)
        self.names = [SAMPLED[k] for k in free]
        self.gate = _gate(self.names)
        self.periodic = {self.names.index("psi1"): TWO_PI}
        self.floor = np.array([_FLOOR[n] for n in self.names])
        ln_k = np.log(ERROR_SCALE_RANGE) if self.error_scale else (0.0, 0.0)
        check_asini_prior(self.asini_prior)
        self.asini_knee = asini_knee(self.data)
        self.bounds = np.array([self.porb_min, self.porb_max, self.asini_max, self.e_max, self.jitter_max, *ln_k,
                                float(self.asini_prior == "uniform"), self.asini_knee])
        self.template = np.zeros(len(SAMPLED))
        if self.porb_fixed is not None:
            self.template[P] = np.log(self.porb_fixed)
            # exp(log(P)) need not give P back to the last bit
            self.bounds[0], self.bounds[1] = self.porb_fixed * (1 - 1e-12), self.porb_fixed * (1 + 1e-12)
        self.span = self.data.span

    @property
    def report(self):
        """Reported parameters whose R-hat and ESS are checked (:data:`ANGLES` gate only where e is resolved)."""
        out = ["asini", "e", "varpi", "phi_p", "t_p", "tau0", "mass_function"]
        if self.porb_fixed is None:
            out.append("porb")
        if self.gradient:
            out.append("gradient")
        if self.jitter:
            out.append("jitter")
        if self.error_scale:
            out.append("error_scale")
        return out

    @property
    def nongating(self):
        """Reported parameters whose R-hat and ESS are shown but do not gate (see :func:`_gate`)."""
        return ("jitter", "error_scale") if self.jitter and self.error_scale else ()

    @property
    def limit_checks(self):
        """(name, lower, upper): a posterior whose 0.5 / 99.5 per cent points pass these presses on its prior."""
        out = []
        if self.porb_fixed is None:  # within 2 per cent of a bound
            out.append(("porb", self.porb_min * 1.02, self.porb_max / 1.02))
        out += [("asini", None, 0.98 * self.asini_max), ("e", None, self.e_max - 0.01)]
        if self.jitter:
            out.append(("jitter", None, 0.98 * self.jitter_max))
        if self.error_scale:
            out.append(("error_scale", ERROR_SCALE_RANGE[0] * 1.02, ERROR_SCALE_RANGE[1] / 1.02))
        return out

    @property
    def n_scale(self):
        """Degrees of freedom that scale the chi^2 of alternative periods."""
        return self.data.n - 7

    def full(self, theta):
        """(n, k) sampled -> (n, len(SAMPLED)) full vectors."""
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
        if getattr(self, "_scratch", None) is None or self._scratch[0] is not d:  # fixed by the data: once
            self._scratch = (d, d.half_window, 1.0 / d.tau_err**2, float(np.sum(np.log(d.tau_err**2))),
                             np.empty(d.n), np.zeros(5), self.template.copy())
        _, half, w0, log_var0, work, lin, full = self._scratch
        _log_post_kernel(theta, self.free, self.template, d.time, d.tau, d.tau_err, half, d.t_ref,
                         self.bounds, self.marginal, self.gradient, out, blobs, w0, log_var0, work, lin, full)
        return (out, blobs) if self.marginal else out

    def derived(self, ch):
        """Reported functions of sampled chains (n_chains, n_steps, k) whose convergence counts too.

        a1 sin i / c, e, f(M), P (if free), |jitter| and the error scale (if
        fitted; when both are, their :func:`noise_rms` instead) always;
        varpi, phi_p and t_p only when :func:`e_resolved`.
        """
        full = self.full(ch.reshape(-1, ch.shape[-1])).reshape(ch.shape[:2] + (len(SAMPLED),))
        x, y = full[..., X], full[..., Y]
        porb, asini, e, varpi, psi = orbit_from_sampled(*(full[..., k] for k in (P, A, X, Y, PSI)))
        out = {"asini": asini, "e": e, "mass_function": orbit.mass_function(porb, asini)}
        if self.porb_fixed is None:
            out["porb"] = porb
        if self.jitter and self.error_scale:
            out["noise_rms"] = noise_rms(self.data.tau_err, np.exp(full[..., ESC]), full[..., JIT])
        elif self.jitter:
            out["jitter"] = np.abs(full[..., JIT])
        elif self.error_scale:
            out["error_scale"] = np.exp(full[..., ESC])
        if e_resolved(x, y):  # the angles gate convergence only where a circular orbit is excluded
            phi_c = centre_circular((self.data.t_ref - self.t_report) / porb + (varpi - psi) / TWO_PI, 1.0)
            out.update(varpi=centre_circular(varpi, TWO_PI), phi_p=phi_c, t_p=self.t_report + phi_c * porb)
        return out

    def blob_derived(self, blobs):
        """Conditional means of the parameters integrated out, from the sampler's blobs, whose convergence counts too.

        ``tau0`` (at ``t_report``) [s] and, if fitted, ``gradient`` [s/d]:
        :meth:`physical` draws them from their exact conditional Gaussians
        given each sample's orbit, so their chains mix only as well as these
        means do (the draws' own noise is independent from step to step).
        Empty when they are sampled (``marginal`` off).

        Parameters
        ----------
        blobs : numpy.ndarray, shape (n_chains, n_steps, 5)
            :meth:`log_prob`'s blobs.

        Returns
        -------
        dict
            name -> (n_chains, n_steps) array.
        """
        if not self.marginal:
            return {}
        out = {"tau0": blobs[..., 0] + blobs[..., 1] * (self.t_report - self.data.t_ref)}
        if self.gradient:
            out["gradient"] = blobs[..., 1]
        return out

    def physical(self, res, rng):
        """Sampled chains -> (n_chains, n_steps, len(PHYSICAL)) reported parameters (phases about t_report)."""
        full = self.full(res.flat()).reshape(res.chains.shape[:2] + (len(SAMPLED),))
        porb, asini, e, varpi, psi = orbit_from_sampled(*(full[..., k] for k in (P, A, X, Y, PSI)))
        varpi = np.mod(varpi, TWO_PI)
        jit = full[..., JIT]
        t_inner, t_report = self.data.t_ref, self.t_report
        if self.marginal:
            # exact conditional Gaussian of (tau0, gradient) given each sample's orbit
            b = res.blobs
            z1, z2 = rng.standard_normal(b.shape[:2]), rng.standard_normal(b.shape[:2])
            sd0 = np.sqrt(b[..., 2])
            tau0 = b[..., 0] + sd0 * z1
            sd1 = np.sqrt(np.maximum(b[..., 4] - b[..., 3] ** 2 / b[..., 2], 0.0))  # gradient given tau0
            grad = b[..., 1] + b[..., 3] / sd0 * z1 + sd1 * z2
        else:
            tau0, grad = full[..., TAU0], full[..., GRAD]
        tau0 = tau0 + grad * (t_report - t_inner)  # offset of the drift line at t_report
        # periastron: t_p = t_inner + phi_inner P; phi_p about t_report, unwrapped around its
        # circular mean so that t_p = t_report + phi_p P is continuous
        t_p_inner = t_inner + (varpi - psi) / TWO_PI * porb
        phi_c = centre_circular((t_p_inner - t_report) / porb, 1.0)
        phi_p = np.mod(phi_c, 1.0)
        t_p = t_report + phi_c * porb
        fm = orbit.mass_function(porb, asini)
        k1 = orbit.semi_amplitude(porb, asini, e)
        m2 = orbit.min_companion_mass(fm, self.m1)
        return np.stack([porb, asini, e, varpi, phi_p, t_p, tau0, grad, np.abs(jit), fm, k1, m2,
                         np.exp(full[..., ESC])], axis=-1)

    def goodness(self, res, chains):
        """chi^2 with the formal errors at the best sample, and its degrees of freedom."""
        d = self.data
        k = int(np.argmax(res.log_prob.ravel()))
        row = chains.reshape(-1, chains.shape[-1])[k]
        t_report = self.t_report
        model = np.empty(d.n)
        orbit_model_kernel(d.time, d.half_window, row[0], row[1], row[2], row[3], t_report + row[4] * row[0],
                           model)
        tau0, grad = row[6], row[7]
        if self.marginal:  # the best linear parameters for that orbit, not the random draw
            blob = res.blobs.reshape(-1, res.blobs.shape[-1])[k]
            tau0, grad = blob[0] + blob[1] * (t_report - d.t_ref), blob[1]
        model += tau0 + grad * (d.time - t_report)
        chi2 = float(np.sum(((d.tau - model) / d.tau_err) ** 2))
        n_par = 4 + int(self.porb_fixed is None) + 1 + int(self.gradient)  # orbit, tau0, gradient
        dof = max(d.n - n_par, 1)
        p_value = float(stats.chi2.sf(chi2, dof))
        return {"chi2": chi2, "chi2_red": chi2 / dof, "n_data": int(d.n), "n_par": int(n_par), "p_value": p_value}


# --------------------------------------------------------------------------
# Delays of one or two stars and RVs (paper Sect 4)
# --------------------------------------------------------------------------
class JointProblem:
    """The posterior of delays of star 1 (and star 2) and RVs of one or both stars, sharing one orbit.

    Full vector ``[ln P, ln amp1, sqrt(e) cos w, sqrt(e) sin w, psi1, (ln amp2), (jitter), (ln k), (rv_jitter)]``
    (the first harmonic's amplitude of each star and phase, as for :class:`OrbitProblem`;
    :meth:`to_physical` gives ``[ln P, ln a1, ..., psi, (ln a2), ...]`` with ``psi = varpi - 2 pi
    (t_p - t_ref) / P``, the vector :meth:`unpack` and :meth:`residuals` take);
    ``ln P`` is not sampled when the period is fixed.  The delays' tau0 and
    gradient (per delay set) and the systemic velocity gamma are integrated
    out analytically; their conditional Gaussians are the blobs ``[tau0,
    gradient, c00, c01, c11, gamma, var_gamma]`` (star 1's delays; zeros
    where absent).

    Parameters
    ----------
    d1, d2 : DelayData or None
        Delays of star 1 and star 2 (star 2's need star 1's).
    rv : RVData or None
        RVs of one or both stars.
    t_ref : float
        Pivot [d] of the phases and of the gradient (the data's weighted mean time).
    bounds : sequence of float
        porb_min, porb_max [d], asini_max [s], e_max, jitter_max [s], rv_jitter_max [km/s].
    jitter, rv_jitter, gradient : bool
        Fit white noise of the delays and of the RVs; fit the delays' drift.
    porb_fixed : float, optional
        Period held fixed [d].
    t_report : float, optional
        Reference time [d] of the reported phase (default ``t_ref``).
    m1 : float, optional
        Primary mass [Msun] of ``m2_min``.
    error_scale : bool, optional
        Fit one error scale k of the delays (both stars'): errors
        ``sqrt(k^2 sigma^2 + s^2)``, ln k uniform on :data:`ERROR_SCALE_RANGE`.
    """

    physical_names = JOINT_PHYSICAL

    def __init__(self, d1, d2, rv, t_ref, bounds, jitter, rv_jitter, gradient, porb_fixed=None, t_report=None,
                 m1=np.nan, error_scale=False, asini_prior="uniform"):
        self.d2, self.rv, self.t_ref = d2, rv, float(t_ref)
        self.d1 = d1
        self.t_report = self.t_ref if t_report is None else float(t_report)
        self.m1 = float(m1)
        self.two = d2 is not None or (rv is not None and rv.has_secondary)
        self.jitter = bool(jitter) and (d1 is not None or d2 is not None)
        self.error_scale = bool(error_scale) and (d1 is not None or d2 is not None)
        check_asini_prior(asini_prior)
        self.asini_prior = asini_prior
        # knees of the modified Jeffreys prior: from each star's delays (star 1's for an RV-only a2)
        self.knees = (asini_knee(d1) if d1 is not None else 0.0,
                      asini_knee(d2) if d2 is not None else (asini_knee(d1) if d1 is not None else 0.0))
        self.rv_jitter = bool(rv_jitter) and rv is not None
        self.gradient = bool(gradient)
        self.porb_fixed = porb_fixed
        self.bounds = tuple(float(b) for b in bounds)
        names = ["ln_porb", "ln_amp1", "sqrt_e_cos_w", "sqrt_e_sin_w", "psi1"]
        if self.two:
            names.append("ln_amp2")
        if self.jitter:
            names.append("jitter")
        if self.error_scale:
            names.append("ln_error_scale")
        if self.rv_jitter:
            names.append("rv_jitter")
        self.full_names = names
        self.keep = np.array([not (n == "ln_porb" and porb_fixed is not None) for n in names])
        self.names = [n for n, k in zip(names, self.keep) if k]
        self.gate = _gate(self.names)
        self.periodic = {self.names.index("psi1"): TWO_PI}
        self.floor = np.array([_JOINT_FLOOR[n] for n in self.names])
        self.n_nonlinear = 6 if self.two else 5
        # delay sets re-referenced to the common t_ref (the gradient pivot)
        for attr in ("d1", "d2"):
            d = getattr(self, attr)
            if d is not None:
                setattr(self, attr, DelayData(d.time, d.tau, d.tau_err, d.segment_length, self.t_ref, d.meta))
        times = [d.time for d in (self.d1, self.d2) if d is not None] + ([rv.time] if rv is not None else [])
        self.span = float(np.ptp(np.concatenate(times)))
        self._w1 = np.empty(self.d1.n) if self.d1 is not None else None
        self._w2 = np.empty(self.d2.n) if self.d2 is not None else None
        self._wr = np.empty(rv.n) if rv is not None else None

    # ---- what the engine asks -------------------------------------------------
    @property
    def report(self):
        """Reported parameters whose R-hat and ESS are checked (:data:`ANGLES` gate only where e is resolved)."""
        return ["asini", "e", "varpi", "phi_p", "t_p", "mass_function", "k1"] + \
            (["porb"] if self.porb_fixed is None else []) + (["asini2", "q"] if self.two else []) + \
            (["gamma"] if self.rv is not None else []) + (["jitter"] if self.jitter else []) + \
            (["rv_jitter"] if self.rv_jitter else []) + (["error_scale"] if self.error_scale else [])

    @property
    def nongating(self):
        """Reported parameters whose R-hat and ESS are shown but do not gate (as :attr:`OrbitProblem.nongating`)."""
        return ("jitter", "error_scale") if self.jitter and self.error_scale else ()

    @property
    def limit_checks(self):
        """(name, lower, upper) as :attr:`OrbitProblem.limit_checks`."""
        b = self.bounds
        out = [("porb", b[0] * 1.02, b[1] / 1.02)] if self.porb_fixed is None else []
        out.append(("asini", None, 0.98 * b[2]))
        if self.two:
            out.append(("asini2", None, 0.98 * b[2]))
        out.append(("e", None, b[3] - 0.01))
        if self.jitter:
            out.append(("jitter", None, 0.98 * b[4]))
        if self.rv_jitter:
            out.append(("rv_jitter", None, 0.98 * b[5]))
        if self.error_scale:
            out.append(("error_scale", ERROR_SCALE_RANGE[0] * 1.02, ERROR_SCALE_RANGE[1] / 1.02))
        return out

    @property
    def n_data(self):
        """Number of delays and RVs."""
        return sum(d.n for d in (self.d1, self.d2, self.rv) if d is not None)

    @property
    def n_par(self):
        """Fitted parameters: the orbit (and a2) plus the linear ones."""
        return self.n_nonlinear - int(self.porb_fixed is not None) + self.n_linear()

    @property
    def n_scale(self):
        """Degrees of freedom that scale the chi^2 of alternative periods."""
        return self.n_data - self.n_par

    def to_full(self, theta):
        """(n, k) sampled -> (n, len(full_names)) full vectors (ln P inserted when fixed)."""
        theta = np.atleast_2d(theta)
        out = np.zeros((theta.shape[0], len(self.full_names)))
        out[:, self.keep] = theta
        if self.porb_fixed is not None:
            out[:, 0] = np.log(self.porb_fixed)
        return out

    def unpack(self, x):
        """Full vector -> dict of physical parameters."""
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
        out["ln_error_scale"] = x[k] if self.error_scale else 0.0
        k += int(self.error_scale)
        out["rv_jitter"] = abs(x[k]) if self.rv_jitter else 0.0
        return out

    def _log_prob_one(self, x, blob):
        p = self.unpack(x)
        b = self.bounds
        if not (b[0] <= p["porb"] <= b[1] and 0 < p["asini"] <= b[2] and p["asini2"] <= b[2] and p["e"] < b[3]
                and p["jitter"] <= b[4] and p["rv_jitter"] <= b[5]
                and (not self.error_scale or _LN_K[0] <= p["ln_error_scale"] <= _LN_K[1])):
            return -np.inf
        scale = np.exp(p["ln_error_scale"])  # uniform prior in ln k: no Jacobian
        porb, e, varpi, tp = p["porb"], p["e"], p["varpi"], p["tp"]
        # uniform priors in P, asini (and asini2), or modified Jeffreys in asini: Jacobians of the log parameters
        lp = (np.log(porb) if self.porb_fixed is None else 0.0) + np.log(p["asini"])
        if self.two:
            lp += np.log(p["asini2"])
        if self.asini_prior == "modified_jeffreys" and self.knees[0] > 0:
            lp -= np.log(p["asini"] + self.knees[0])
            if self.two:
                lp -= np.log(p["asini2"] + self.knees[1])
        lin = np.zeros(5)
        if self.d1 is not None:
            d = self.d1
            lp += loglike_marginal_scaled_kernel(d.time, d.tau, d.tau_err, d.half_window, d.t_ref, porb, p["asini"],
                                                 e, varpi, tp, scale, p["jitter"], self.gradient, self._w1, lin)
            blob[:5] = lin
        if self.d2 is not None:
            d = self.d2
            lp += loglike_marginal_scaled_kernel(d.time, d.tau, d.tau_err, d.half_window, d.t_ref, porb,
                                                 p["asini2"], e, varpi + np.pi, tp, scale, p["jitter"],
                                                 self.gradient, self._w2, lin)
        if self.rv is not None:
            r, lin2 = self.rv, np.zeros(2)
            lp += rv_loglike_marginal_kernel(r.time, r.rv, r.rv_err, r.component, porb, p["asini"], p["asini2"],
                                             e, varpi, tp, p["rv_jitter"], self._wr, lin2)
            blob[5:7] = lin2
        return lp

    def to_physical(self, full):
        """Sampled full vectors (..., n) -> the same with ln a1 (ln a2) and psi in place of the first harmonic's
        ln amp1 (ln amp2) and psi1 (:func:`orbit_from_sampled`; star 2's xi_1 is star 1's: varpi + pi)."""
        out = np.array(full, dtype=float, copy=True)
        x, y = out[..., 2], out[..., 3]
        xi1, delta1 = first_harmonic(np.minimum(x * x + y * y, 1.0 - 1e-12), np.arctan2(y, x))
        out[..., 1] -= np.log(xi1)
        out[..., 4] -= delta1
        if self.two:
            out[..., 5] -= np.log(xi1)
        return out

    def to_sampled(self, phys):
        """The inverse of :meth:`to_physical`."""
        out = np.array(phys, dtype=float, copy=True)
        x, y = out[..., 2], out[..., 3]
        xi1, delta1 = first_harmonic(np.minimum(x * x + y * y, 1.0 - 1e-12), np.arctan2(y, x))
        out[..., 1] += np.log(xi1)
        out[..., 4] += delta1
        if self.two:
            out[..., 5] += np.log(xi1)
        return out

    def log_prob(self, theta):
        """Vectorised ln posterior of sampled vectors; blobs as the class docstring."""
        full = self.to_full(theta)
        out = np.full(full.shape[0], -np.inf)
        blobs = np.zeros((full.shape[0], 7))
        for i in range(full.shape[0]):
            x = full[i]
            e = x[2] * x[2] + x[3] * x[3]
            if not e < self.bounds[3]:
                continue
            # first harmonic -> a1 (a2) sin i / c and psi, as to_physical (compiled, one row: no array overhead)
            xi1, delta1 = _first_harmonic(e, np.arctan2(x[3], x[2]))
            x[1] -= np.log(xi1)
            x[4] -= delta1
            if self.two:
                x[5] -= np.log(xi1)
            out[i] = self._log_prob_one(x, blobs[i])
        return out, blobs

    def _orbit_arrays(self, full):
        """Sampled full vectors (..., n) -> porb, asini, e, varpi in [0, 2 pi), psi, asini2 (NaN for one star)."""
        full = self.to_physical(full)
        porb = np.exp(full[..., 0]) if self.porb_fixed is None else np.full(full.shape[:-1], self.porb_fixed)
        x, y = full[..., 2], full[..., 3]
        asini2 = np.exp(full[..., 5]) if self.two else np.full(full.shape[:-1], np.nan)
        return porb, np.exp(full[..., 1]), x * x + y * y, np.mod(np.arctan2(y, x), TWO_PI), full[..., 4], asini2

    def _phase(self, porb, varpi, psi):
        """phi_p about t_report, unwrapped around its circular mean, and t_p [d]."""
        tp_inner = self.t_ref + (varpi - psi) / TWO_PI * porb
        phi_c = centre_circular((tp_inner - self.t_report) / porb, 1.0)
        return phi_c, self.t_report + phi_c * porb

    def derived(self, ch):
        """Reported functions of sampled chains (n_chains, n_steps, k) whose convergence counts too.

        As :meth:`OrbitProblem.derived`, plus K1 (and a2 sin i / c and q for
        two stars) and |rv_jitter|; varpi, phi_p and t_p only when :func:`e_resolved`.
        """
        full = self.to_full(ch.reshape(-1, ch.shape[-1])).reshape(ch.shape[:2] + (len(self.full_names),))
        porb, asini, e, varpi, psi, asini2 = self._orbit_arrays(full)
        out = {"asini": asini, "e": e, "mass_function": orbit.mass_function(porb, asini),
               "k1": orbit.semi_amplitude(porb, asini, e)}
        if self.porb_fixed is None:
            out["porb"] = porb
        if self.two:
            out["asini2"], out["q"] = asini2, asini / asini2
        k = self.n_nonlinear
        jit = full[..., k] if self.jitter else 0.0
        k += int(self.jitter)
        scale = np.exp(full[..., k]) if self.error_scale else 1.0
        k += int(self.error_scale)
        if self.jitter and self.error_scale:
            errs = np.concatenate([d.tau_err for d in (self.d1, self.d2) if d is not None])
            out["noise_rms"] = noise_rms(errs, scale, jit)
        elif self.jitter:
            out["jitter"] = np.abs(jit)
        elif self.error_scale:
            out["error_scale"] = scale
        if self.rv_jitter:
            out["rv_jitter"] = np.abs(full[..., k])
        if e_resolved(full[..., 2], full[..., 3]):
            phi_c, t_p = self._phase(porb, varpi, psi)
            out.update(varpi=centre_circular(varpi, CIRCULAR["varpi"]), phi_p=phi_c, t_p=t_p)
        return out

    def blob_derived(self, blobs):
        """The conditional mean of gamma [km/s] from the blobs (as :meth:`OrbitProblem.blob_derived`); empty without RVs."""
        return {"gamma": blobs[..., 5]} if self.rv is not None else {}

    def physical(self, res, rng):
        """Sampler output -> (n_chains, n_steps, len(JOINT_PHYSICAL)) reported parameters."""
        full = self.to_full(res.flat())
        blobs = res.blobs.reshape(-1, 7)
        n = full.shape[0]
        porb, asini, e, varpi, psi, asini2 = self._orbit_arrays(full)
        k = self.n_nonlinear
        jit = np.abs(full[:, k]) if self.jitter else np.zeros(n)
        k += int(self.jitter)
        scale = np.exp(full[:, k]) if self.error_scale else np.ones(n)
        k += int(self.error_scale)
        rvj = np.abs(full[:, k]) if self.rv_jitter else np.zeros(n)
        phi_c, t_p = self._phase(porb, varpi, psi)
        phi_p = np.mod(phi_c, 1.0)
        if self.rv is not None:  # gamma drawn from its exact conditional Gaussian
            gamma = blobs[:, 5] + np.sqrt(np.maximum(blobs[:, 6], 0.0)) * rng.standard_normal(n)
        else:
            gamma = np.full(n, np.nan)
        fm = orbit.mass_function(porb, asini)
        k1 = orbit.semi_amplitude(porb, asini, e)
        m2 = orbit.min_companion_mass(fm, self.m1)
        if self.two:
            q = asini / asini2
            k2 = orbit.semi_amplitude(porb, asini2, e)
            fm2 = orbit.mass_function(porb, asini2)
            varpi2 = np.mod(varpi + np.pi, TWO_PI)
            m1s, m2s = orbit.minimum_masses(porb, asini, asini2, e)
        else:
            q = k2 = fm2 = varpi2 = m1s = m2s = np.full(n, np.nan)
        out = np.column_stack([porb, asini, e, varpi, phi_p, t_p, gamma, jit, rvj, fm, k1, m2, asini2, q, k2, fm2,
                               varpi2, m1s, m2s, scale])
        return out.reshape(res.chains.shape[:2] + (len(JOINT_PHYSICAL),))

    def chi2_parts(self, p):
        """chi^2 (formal errors) and number of points of each data set at the orbit ``p`` (linear parts solved)."""
        out = {}
        for key, d, a, w in (("delays", self.d1, p["asini"], p["varpi"]),
                             ("delays2", self.d2, p["asini2"], p["varpi"] + np.pi)):
            if d is None:
                continue
            m = np.empty(d.n)
            orbit_model_kernel(d.time, d.half_window, p["porb"], a, p["e"], w, p["tp"], m)
            u = d.time - d.t_ref
            design = np.column_stack([np.ones(d.n), u] if self.gradient else [np.ones(d.n)]) / d.tau_err[:, None]
            coef, *_ = np.linalg.lstsq(design, (d.tau - m) / d.tau_err, rcond=None)
            r = (d.tau - m) / d.tau_err - design @ coef
            out[key] = (float(r @ r), d.n)
        if self.rv is not None:
            r = self.rv
            g = np.empty(r.n)
            rv_shape_kernel(r.time, p["porb"], p["e"], p["varpi"], p["tp"], g)
            kf = rv_k_factor(p["porb"], p["e"])
            model = -np.where(r.component == 1, kf * p["asini"], -kf * p["asini2"]) * g
            w = 1 / r.rv_err**2
            gamma = np.sum(w * (r.rv - model)) / np.sum(w)
            out["rv"] = (float(np.sum(w * (r.rv - model - gamma) ** 2)), r.n)
        return out

    def goodness(self, res, chains):
        """chi^2 with the formal errors at the best sample (total and per data set)."""
        kbest = int(np.argmax(res.log_prob.ravel()))
        parts = self.chi2_parts(self.unpack(self.to_physical(self.to_full(res.flat()[kbest]))[0]))
        n_data = sum(v[1] for v in parts.values())
        chi2 = sum(v[0] for v in parts.values())
        dof = max(n_data - self.n_par, 1)
        return {"chi2": chi2, "chi2_red": chi2 / dof, "n_data": int(n_data), "n_par": int(self.n_par),
                "p_value": float(stats.chi2.sf(chi2, dof)), "chi2_parts": {k: v[0] for k, v in parts.items()}}

    # ---- least squares with explicit linear parameters (the start and its curvature) ----
    def residuals(self, z, inflate=(0.0, 0.0)):
        """Residuals of the vector [nonlinear (no jitters), tau0_1, grad_1, tau0_2, grad_2, gamma].

        ``inflate`` = (delay jitter [s], RV jitter [km/s]) added to the errors in quadrature.
        """
        n_nl = self.n_nonlinear
        x = np.concatenate([z[:n_nl], np.zeros(len(self.full_names) - n_nl)])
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
        """Number of linear parameters: tau0 and gradient per delay set, gamma for the RVs."""
        return 2 * ((self.d1 is not None) + (self.d2 is not None)) + (self.rv is not None)

