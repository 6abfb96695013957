"""Orbit geometry of a companion: a1 sin i / c from the masses, m2 from f(M) at a given inclination.

Isotropic orientations have cos i uniform on [0, 1].  For a single-lined
binary only f(M) = (m2 sin i)^3 / (m1 + m2)^2 is measured; its m2 follows
for each inclination, and the inclination is marginalised by drawing cos i
uniformly and weighting each draw by the prior of m2 over the Jacobian of
a1 sin i in m2 (:func:`inclination_weights`).
"""

from __future__ import annotations

import numpy as np

from phasemod import orbit
from phasemod.constants import C_LIGHT, DAY, GM_SUN

__all__ = ["asini_of_masses", "cosi_nodes", "m2_of_mass_function", "inclination_weights"]


def asini_of_masses(porb, m1, m2, sin_i=1.0):
    """a1 sin i / c [s] of the pulsator for an orbit of period ``porb`` and masses ``m1``, ``m2``.

    ``a1 = a m2 / (m1 + m2)`` with Kepler's third law ``a^3 = G (m1 + m2) P^2 / (4 pi^2)``;
    the inverse of :func:`phasemod.orbit.min_companion_mass` of :func:`phasemod.orbit.mass_function`.

    Parameters
    ----------
    porb : float or array_like
        Orbital period [d].
    m1, m2 : float or array_like
        Masses of the pulsator and its companion [Msun].
    sin_i : float or array_like, optional
        Sine of the inclination.

    Returns
    -------
    numpy.ndarray
        a1 sin i / c [s] (broadcast shape of the inputs).
    """
    porb, m1, m2, sin_i = (np.asarray(x, dtype=float) for x in (porb, m1, m2, sin_i))
    mtot = m1 + m2
    a = np.cbrt(GM_SUN * mtot * (porb * DAY) ** 2 / (4.0 * np.pi**2))
    return a * m2 / mtot * sin_i / C_LIGHT


def cosi_nodes(n: int) -> np.ndarray:
    """``n`` midpoints of [0, 1] in cos i: the quadrature of an isotropic average (equal weights)."""
    return (np.arange(n) + 0.5) / n


def m2_of_mass_function(fm, m1, cos_i):
    """Companion mass [Msun] of a mass function ``fm`` [Msun] at inclination ``arccos(cos_i)``.

    Parameters
    ----------
    fm : array_like
        Mass function [Msun] (>= 0).
    m1 : array_like
        Pulsator mass [Msun].
    cos_i : array_like
        Cosine of the inclination, in [0, 1).

    Returns
    -------
    numpy.ndarray
        m2 [Msun], the real root of ``(m2 sin i)^3 = f (m1 + m2)^2``.
    """
    sin_i = np.sqrt(1.0 - np.clip(np.asarray(cos_i, dtype=float), 0.0, 1.0 - 1e-12) ** 2)
    return orbit.min_companion_mass(np.maximum(np.asarray(fm, dtype=float), 0.0), m1, sin_i)


def inclination_weights(m2, m1, prior: str = "log_uniform"):
    """Weights of isotropic (cos i uniform) draws that turn them into draws of m2 given a1 sin i / c.

    For fixed P and a1 sin i / c, p(m2 | data) is proportional to
    ``∫ p(m2) δ(asini - A(m2, i)) dcos i``; drawing cos i uniformly and
    solving for m2 gives each draw the weight ``p(m2) / |dA/dm2|``, and
    ``dA/dm2 = (A / m2) (1 - (2/3) m2 / (m1 + m2))``.  At the measured A:

    * ``log_uniform`` prior (p ∝ 1/m2): ``w = 1 / (1 - (2/3) m2/(m1+m2))``;
    * ``uniform`` prior: ``w = m2 / (1 - (2/3) m2/(m1+m2))``.

    Parameters
    ----------
    m2, m1 : array_like
        Companion mass of each draw and pulsator mass [Msun].
    prior : {"log_uniform", "uniform"}

    Returns
    -------
    numpy.ndarray
        Unnormalised weights (>= 0).
    """
    m2, m1 = np.asarray(m2, dtype=float), np.asarray(m1, dtype=float)
    jac = 1.0 - (2.0 / 3.0) * m2 / (m1 + m2)
    w = 1.0 / jac
    if prior == "uniform":
        w = w * m2
    elif prior != "log_uniform":
        raise ValueError(f"prior: log_uniform or uniform, not {prior!r}")
    return np.where(m2 > 0, w, 0.0)
