"""Analytic orbit from the first two orbital harmonics (PM2; Murphy & Shibahashi 2015).

Paper eq 8 writes the time delay as a Fourier series in the orbital
frequency, ``tau = -(a1 sin i / c) sum_n xi_n sin(n l + vartheta_n) + const``
with ``l = 2 pi (t - t_p) / P``.  Fitted as ``A_n cos(2 pi n nu (t - t_ref) + phi_n)``
(the phase convention of :func:`phasemod.photometry.spectrum.dft`), each harmonic gives

    A_n   = (a1 sin i / c) xi_n sinc(n pi eta)          (segment smearing, eq 12)
    phi_n = vartheta_n + pi/2 - 2 pi n phi_p,           phi_p = (t_p - t_ref) / P.

To lowest order in e (from the Bessel expansions in eqs 9-10),
``xi_1 = 1``, ``xi_2 = e/2`` and ``vartheta_1 = vartheta_2 = varpi``, so

    e      ~ 2 A_2 / A_1                    (after undoing the smearing)
    varpi  ~ 2 phi_1 - phi_2 - pi/2
    phi_p  ~ (phi_1 - phi_2) / (2 pi).

:func:`orbit_from_harmonics` starts there and then solves the exact
relations ``xi_2/xi_1 = A_2/A_1`` and ``vartheta_2 - 2 vartheta_1 = phi_2 - 2 phi_1 + pi/2``
(eqs 9-10, via :func:`phasemod.orbit.fourier_coefficients`) for (e, varpi),
so noise-free harmonics give the orbit exactly for any e; then
``phi_p`` from ``phi_1`` and ``asini = A_1 / (xi_1 sinc(pi eta))``.

These are starting values for the least-squares and MCMC fit
(:mod:`phasemod.fitting.engine`), not final results: the harmonics of a noisy,
unevenly sampled delay curve are biased by each other and by the
higher harmonics that an eccentric orbit has.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from phasemod import orbit

TWO_PI = 2.0 * np.pi

__all__ = ["harmonic_fit", "orbit_from_harmonics", "pm2_orbit"]

#: Largest eccentricity the inversion will return (the start of a fit).
E_MAX_START = 0.95


def harmonic_fit(time, tau, tau_err, porb, t_ref, n_harmonics=2, gradient=True):
    """Weighted least-squares fit of orbital harmonics (plus offset and drift).

    Model: ``tau = sum_n A_n cos(2 pi n (t - t_ref) / P + phi_n) + c0 + c1 (t - t_ref)``.

    Parameters
    ----------
    time, tau, tau_err : array_like
        Delays [d, s, s].
    porb : float
        Orbital period [d].
    t_ref : float
        Phase reference time [d].
    n_harmonics : int, optional
        Harmonics n = 1 .. n_harmonics fitted together (more than two reduce
        the leakage of higher harmonics into the first two at high e).
    gradient : bool, optional
        Fit the linear drift c1 (paper Sect 3.2).

    Returns
    -------
    dict
        ``amplitude``, ``phase`` [rad], ``amplitude_err``, ``phase_err`` (arrays
        of length n_harmonics), ``offset`` [s], ``gradient`` [s/d], ``chi2``.
    """
    time = np.asarray(time, dtype=float)
    tau = np.asarray(tau, dtype=float)
    w = 1.0 / np.asarray(tau_err, dtype=float)
    n_harmonics = int(n_harmonics)
    if n_harmonics < 1:
        raise ValueError("harmonic_fit: need at least one harmonic")
    u = time - t_ref
    cols = []
    for n in range(1, n_harmonics + 1):
        arg = TWO_PI * n * u / porb
        cols += [np.cos(arg), np.sin(arg)]
    cols.append(np.ones_like(u))
    if gradient:
        cols.append(u)
    design = np.column_stack(cols)
    if design.shape[0] <= design.shape[1]:
        raise ValueError(f"harmonic_fit: {design.shape[0]} delays cannot constrain "
                         f"{design.shape[1]} coefficients")
    coef, *_ = np.linalg.lstsq(design * w[:, None], tau * w, rcond=None)
    cov = np.linalg.pinv((design * w[:, None]).T @ (design * w[:, None]))
    a, b = coef[0 : 2 * n_harmonics : 2], coef[1 : 2 * n_harmonics : 2]
    va = np.diag(cov)[0 : 2 * n_harmonics : 2]
    vb = np.diag(cov)[1 : 2 * n_harmonics : 2]
    # A cos(x + phi) = A cos(phi) cos(x) - A sin(phi) sin(x)
    amp = np.hypot(a, b)
    phase = np.arctan2(-b, a)
    safe = np.maximum(amp, 1e-300)
    amp_err = np.sqrt((a * a * va + b * b * vb) / safe**2)
    phase_err = np.sqrt((b * b * va + a * a * vb) / safe**4)
    resid = (tau - design @ coef) * w
    return {
        "amplitude": amp,
        "phase": phase,
        "amplitude_err": amp_err,
        "phase_err": phase_err,
        "offset": float(coef[2 * n_harmonics]),
        "gradient": float(coef[2 * n_harmonics + 1]) if gradient else 0.0,
        "chi2": float(resid @ resid),
    }


def _ratio_and_phase(e, varpi):
    """Complex number (xi_2 / xi_1) exp(i [vartheta_2 - 2 vartheta_1]) of eqs 9-10."""
    xi, vt = orbit.fourier_coefficients(e, varpi, n_max=2)
    return xi[1] / xi[0] * np.exp(1j * (vt[1] - 2.0 * vt[0]))


def orbit_from_harmonics(amp1, phase1, amp2, phase2, porb, t_ref, segment_length=0.0):
    """Invert the first two harmonics into (asini, e, varpi, phi_p, t_p).

    Parameters
    ----------
    amp1, phase1, amp2, phase2 : float
        Amplitudes [s] and phases [rad] of ``A_n cos(2 pi n (t - t_ref) / P + phi_n)``.
    porb : float
        Orbital period [d].
    t_ref : float
        Reference time of the phases [d].
    segment_length : float, optional
        Segment length Delta t [d] of the delays: the amplitudes are divided
        by ``sinc(n pi Delta t / P)`` first (eq 12).  A harmonic killed by the
        smearing (sinc ~ 0) carries no information: e then falls back to 0.

    Returns
    -------
    dict
        ``asini`` [s], ``e``, ``varpi`` [rad, 0..2 pi), ``phi_p`` [0, 1),
        ``tp`` [d], ``porb``, ``t_ref``, and ``residual`` of the exact
        inversion (0 when the harmonics are consistent with an orbit).
    """
    eta = float(segment_length) / float(porb)
    s1, s2 = np.sinc(eta), np.sinc(2.0 * eta)  # numpy's sinc(x) = sin(pi x) / (pi x)
    if amp1 <= 0 or abs(s1) < 1e-3:
        raise ValueError("orbit_from_harmonics: the first harmonic has no amplitude")
    a1 = amp1 / abs(s1)
    if abs(s2) > 0.05:
        a2, ph2 = amp2 / abs(s2), phase2 + (np.pi if s2 < 0 else 0.0)
    else:
        a2, ph2 = 0.0, phase2
    ph1 = phase1 + (np.pi if s1 < 0 else 0.0)
    target = (a2 / a1) * np.exp(1j * (ph2 - 2.0 * ph1 + 0.5 * np.pi))

    def resid(p):
        z = _ratio_and_phase(min(max(p[0], 0.0), E_MAX_START), p[1]) - target
        return [z.real, z.imag]

    # lowest order: e = 2 A2/A1, varpi = -(phi_2 - 2 phi_1 + pi/2); other starts only if that fails
    e0 = float(np.clip(2.0 * abs(target), 0.0, 0.9))
    w0 = float(np.mod(-np.angle(target), TWO_PI)) if abs(target) > 0 else 0.0
    best = None
    for e_start in (e0, 0.3, 0.6, 0.85):
        sol = optimize.least_squares(resid, [e_start, w0], method="lm", xtol=1e-14, ftol=1e-14, gtol=1e-14)
        sol.x[0] = min(max(sol.x[0], 0.0), E_MAX_START)
        if best is None or sol.cost < best.cost:
            best = sol
        if best.cost < 1e-20 or e0 == 0.0:
            break
    e, varpi = float(best.x[0]), float(np.mod(best.x[1], TWO_PI))
    xi, vt = orbit.fourier_coefficients(e, varpi, n_max=1)
    phi_p = float(np.mod((vt[0] + 0.5 * np.pi - ph1) / TWO_PI, 1.0))
    return {
        "porb": float(porb),
        "asini": float(a1 / xi[0]),
        "e": e,
        "varpi": varpi,
        "phi_p": phi_p,
        "tp": float(orbit.periastron_time(phi_p, porb, t_ref)),
        "t_ref": float(t_ref),
        "residual": float(np.sqrt(2.0 * best.cost)),
    }


def pm2_orbit(time, tau, tau_err, porb, t_ref, segment_length=0.0, n_harmonics=None, gradient=True):
    """Analytic orbit of a delay curve at a given period: harmonics, then inversion.

    Parameters
    ----------
    time, tau, tau_err : array_like
        Delays [d, s, s].
    porb : float
        Orbital period [d] (e.g. from the highest peak of their spectrum).
    t_ref : float
        Reference time of phi_p [d].
    segment_length : float, optional
        Delta t [d] of the delays (for the sinc correction).
    n_harmonics : int, optional
        Harmonics fitted together; default as many as the data carry well
        (2 to 6: at least 4 delays per coefficient).
    gradient : bool, optional
        Fit a linear drift alongside.

    Returns
    -------
    dict
        :func:`orbit_from_harmonics` output plus ``harmonics`` (the fit) and
        ``gradient``, ``offset``.
    """
    n = np.asarray(time).size
    if n_harmonics is None:
        n_harmonics = int(np.clip((n // 4 - 2) // 2, 2, 6))
    fit = harmonic_fit(time, tau, tau_err, porb, t_ref, n_harmonics, gradient)
    out = orbit_from_harmonics(fit["amplitude"][0], fit["phase"][0], fit["amplitude"][1], fit["phase"][1],
                               porb, t_ref, segment_length)
    out.update(harmonics=fit, gradient=fit["gradient"], offset=fit["offset"])
    return out
