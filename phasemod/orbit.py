"""Binary-orbit physics of the phase-modulation method.

Everything here follows the sign convention of DESIGN.md and of Murphy,
Shibahashi & Bedding (2016, "paper" below), eqs 2 and 3: the observed signal
is ``L(t) = sum_j A_j cos(2 pi nu_j [t - tau(t)] + phi_j)`` with

    tau(t) = -(a1 sin i / c) (1 - e^2) / (1 + e cos f) sin(f + varpi),

so ``tau > 0`` means the light arrives late.  The radial velocity is its
derivative, ``v_r = c dtau/dt = -K1 [cos(f + varpi) + e cos varpi] + gamma``.

Units, everywhere in this module:

* times and periods in days (time stamps in BJD - 2400000 by convention,
  although nothing here depends on the zero point),
* ``asini`` = a1 sin i / c in seconds, time delays in seconds,
* angles (``varpi``, anomalies) in radians,
* masses in solar masses, velocities in km/s.

All functions broadcast over numpy arrays.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy import special

from phasemod.constants import C_LIGHT, DAY, GM_SUN

TWO_PI = 2.0 * np.pi

__all__ = [
    "mean_anomaly",
    "solve_kepler",
    "true_anomaly",
    "time_delay",
    "radial_velocity",
    "semi_amplitude",
    "semi_amplitude_from_mass_function",
    "mass_function",
    "min_companion_mass",
    "fourier_coefficients",
    "time_delay_series",
    "time_delay_mean",
    "periastron_time",
    "periastron_phase",
    "secondary_asini",
    "mass_ratio",
    "secondary_varpi",
    "minimum_masses",
]


# --------------------------------------------------------------------------
# Anomalies
# --------------------------------------------------------------------------
def mean_anomaly(t, porb, tp):
    """Mean anomaly ``l = 2 pi (t - t_p) / P`` of paper eq 6, wrapped to [-pi, pi).

    Parameters
    ----------
    t : array_like
        Times [d].
    porb : float or array_like
        Orbital period [d].
    tp : float or array_like
        Time of periastron passage [d], same time scale as ``t``.

    Returns
    -------
    numpy.ndarray
        Mean anomaly [rad] in [-pi, pi).
    """
    phase = np.mod((np.asarray(t, dtype=float) - tp) / porb, 1.0)
    # Wrapping through the phase (not the angle) keeps full precision for
    # times that are many orbits away from t_p.
    return TWO_PI * (phase - (phase >= 0.5))


@numba.njit(cache=True)
def _eccentric_anomaly_one(m, e):
    """Solve E - e sin E = m for one (m, e), m already reduced to [-pi, pi]."""
    ecc = m + 0.85 * e * (1.0 if m > 0.0 else -1.0 if m < 0.0 else 0.0)
    for _ in range(60):
        sin_e = np.sin(ecc)
        f = ecc - e * sin_e - m
        fp = 1.0 - e * np.cos(ecc)
        # Halley's correction: cubic convergence for the price of Newton's.
        step = f / fp
        step = f / (fp - 0.5 * step * e * sin_e)
        ecc -= step
        if abs(step) < 4e-15:
            break
    return ecc


# njit with cache=True, not an eager numba.vectorize: that compiled afresh at every import
# (0.7 s of each workflow job's start-up); this is compiled once and loaded from the cache.
@numba.njit(cache=True)
def _eccentric_anomaly(m, e):
    """:func:`_eccentric_anomaly_one` of each element of the flat arrays ``m`` and ``e`` (same size)."""
    out = np.empty(m.size)
    for i in range(m.size):
        out[i] = _eccentric_anomaly_one(m[i], e[i])
    return out


def solve_kepler(mean_anom, e):
    """Solve Kepler's equation ``E - e sin E = l`` for the eccentric anomaly.

    Halley iteration per element (compiled with numba), started from
    ``E0 = l + 0.85 e sign(sin l)`` (Danby 1988) on the mean anomaly reduced
    to [-pi, pi]; this converges for every ``0 <= e < 1`` and reaches
    ``|E - e sin E - l| < 1e-13`` in a handful of steps for ``e <= 0.99``.

    Parameters
    ----------
    mean_anom : array_like
        Mean anomaly [rad]; any real value.
    e : float or array_like
        Eccentricity, ``0 <= e < 1``; broadcast against ``mean_anom``.

    Returns
    -------
    numpy.ndarray
        Eccentric anomaly [rad], in the same 2 pi branch as ``mean_anom``.

    Raises
    ------
    ValueError
        If any eccentricity is outside [0, 1).
    """
    mean_anom = np.asarray(mean_anom, dtype=float)
    e = np.asarray(e, dtype=float)
    if np.any(~((e >= 0.0) & (e < 1.0))):
        raise ValueError("eccentricity must satisfy 0 <= e < 1")
    # E - l is 2 pi periodic: solve on [-pi, pi] and add the wraps back.
    wraps = np.round(mean_anom / TWO_PI)
    m, e = np.broadcast_arrays(mean_anom - TWO_PI * wraps, e)
    ecc = _eccentric_anomaly(np.ascontiguousarray(m).ravel(), np.ascontiguousarray(e).ravel()).reshape(m.shape)
    return ecc + TWO_PI * wraps


def true_anomaly(ecc_anom, e):
    """True anomaly ``f`` [rad] from the eccentric anomaly ``E`` [rad]."""
    half = 0.5 * np.asarray(ecc_anom, dtype=float)
    return 2.0 * np.arctan2(np.sqrt(1.0 + e) * np.sin(half), np.sqrt(1.0 - e) * np.cos(half))


# --------------------------------------------------------------------------
# Time delay and radial velocity (exact Keplerian orbit)
# --------------------------------------------------------------------------
def time_delay(t, porb, asini, e, varpi, tp):
    """Light-travel-time delay tau(t) of paper eq 3, from the exact Kepler solution.

    Uses the identity ``(1 - e^2)/(1 + e cos f) sin(f + varpi) =
    (cos E - e) sin varpi + sqrt(1 - e^2) sin E cos varpi``, which needs no
    true anomaly and no division.

    Parameters
    ----------
    t : array_like
        Times [d].
    porb : float
        Orbital period [d].
    asini : float
        Projected semi-major axis of the pulsator, a1 sin i / c [s].
    e : float
        Eccentricity, 0 <= e < 1.
    varpi : float
        Argument of periastron [rad].
    tp : float
        Time of periastron [d].

    Returns
    -------
    numpy.ndarray
        tau [s]; positive when the light arrives late.
    """
    ecc_anom = solve_kepler(mean_anomaly(t, porb, tp), e)
    return -asini * (
        (np.cos(ecc_anom) - e) * np.sin(varpi) + np.sqrt(1.0 - e * e) * np.sin(ecc_anom) * np.cos(varpi)
    )


def semi_amplitude(porb, asini, e):
    """RV semi-amplitude K1 = 2 pi (a1 sin i) / (P sqrt(1 - e^2)) [km/s].

    Parameters
    ----------
    porb : float or array_like
        Orbital period [d].
    asini : float or array_like
        a1 sin i / c [s].
    e : float or array_like
        Eccentricity.
    """
    return TWO_PI * asini * C_LIGHT / (np.asarray(porb) * DAY * np.sqrt(1.0 - np.asarray(e) ** 2)) / 1e3


def radial_velocity(t, porb, asini, e, varpi, tp, gamma=0.0):
    """Radial velocity of the pulsator, ``v_r = c dtau/dt`` [km/s].

    ``v_r = -K1 [cos(f + varpi) + e cos varpi] + gamma``: the derivative of
    :func:`time_delay` times c, so positive velocities mean recession.

    Parameters
    ----------
    t, porb, asini, e, varpi, tp
        As in :func:`time_delay`.
    gamma : float, optional
        Systemic velocity [km/s].

    Returns
    -------
    numpy.ndarray
        v_r [km/s].
    """
    f = true_anomaly(solve_kepler(mean_anomaly(t, porb, tp), e), e)
    return -semi_amplitude(porb, asini, e) * (np.cos(f + varpi) + e * np.cos(varpi)) + gamma


# --------------------------------------------------------------------------
# Masses
# --------------------------------------------------------------------------
def mass_function(porb, asini):
    """Mass function f(m1, m2, sin i) = (m2 sin i)^3 / (m1 + m2)^2, paper eq 36 [Msun].

    ``f = 4 pi^2 c^3 nu_orb^2 (a1 sin i / c)^3 / G``.

    Parameters
    ----------
    porb : float or array_like
        Orbital period [d].
    asini : float or array_like
        a1 sin i / c [s].
    """
    a_m = np.asarray(asini, dtype=float) * C_LIGHT
    p_s = np.asarray(porb, dtype=float) * DAY
    return 4.0 * np.pi**2 * a_m**3 / (GM_SUN * p_s**2)


def semi_amplitude_from_mass_function(fm, porb, e):
    """K1 from the mass function, the paper's K1 equation (Sect 4) [km/s].

    ``K1 = (2 pi G)^(1/3) / sqrt(1 - e^2) * (f / P)^(1/3)``; identical to
    :func:`semi_amplitude` for a consistent (P, a1 sin i, e).

    Parameters
    ----------
    fm : float or array_like
        Mass function [Msun].
    porb : float or array_like
        Orbital period [d].
    e : float or array_like
        Eccentricity.
    """
    k = (TWO_PI * GM_SUN * np.asarray(fm) / (np.asarray(porb) * DAY)) ** (1.0 / 3.0)
    return k / np.sqrt(1.0 - np.asarray(e) ** 2) / 1e3


def min_companion_mass(fm, m1, sin_i=1.0):
    """Companion mass m2 from the mass function: the real root of the cubic.

    Solves ``(m2 sin i)^3 = f (m1 + m2)^2``, which has exactly one positive root
    (one sign change in its coefficients).  With ``y = m2 / m1`` and
    ``k = f / (m1 sin^3 i)`` the root of ``y^3 = k (1 + y)^2`` lies below
    ``max(1, 4k)``, where the cubic is convex, so Newton's method started there
    descends monotonically onto it.

    Parameters
    ----------
    fm : float or array_like
        Mass function [Msun], >= 0.
    m1 : float or array_like
        Primary (pulsator) mass [Msun], > 0.
    sin_i : float or array_like, optional
        Sine of the inclination; 1 gives the minimum mass.

    Returns
    -------
    numpy.ndarray
        m2 [Msun].
    """
    fm, m1, sin_i = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (fm, m1, sin_i)))
    if np.any(fm < 0) or np.any(m1 <= 0) or np.any((sin_i <= 0) | (sin_i > 1)):
        raise ValueError("need fm >= 0, m1 > 0 and 0 < sin_i <= 1")
    k = fm / (m1 * sin_i**3)
    y = np.maximum(1.0, 4.0 * k)
    for _ in range(200):
        h = y**3 - k * (1.0 + y) ** 2
        hp = 3.0 * y**2 - 2.0 * k * (1.0 + y)
        step = np.where(hp > 0, h / np.where(hp > 0, hp, 1.0), 0.0)
        y = y - step
        if np.all(np.abs(step) <= 1e-15 * np.maximum(y, 1e-300)):
            break
    return np.where(fm > 0, y * m1, 0.0)


def minimum_masses(porb, asini1, asini2, e):
    """Minimum masses m1 sin^3 i and m2 sin^3 i of a double-lined / PB2 binary [Msun].

    ``m1 sin^3 i = (a1 + a2)^2 a2 sin^3 i * 4 pi^2 / (G P^2)`` and likewise for m2
    (Kepler's third law with a = a1 + a2 and m1 a1 = m2 a2).

    Parameters
    ----------
    porb : float
        Orbital period [d].
    asini1, asini2 : float
        a1 sin i / c and a2 sin i / c [s].
    e : float
        Eccentricity (kept for symmetry with RV formulae; the result does not
        depend on it when the inputs are semi-major axes).

    Returns
    -------
    (m1_sin3i, m2_sin3i) : tuple of numpy.ndarray
    """
    del e  # semi-major axes already absorb the eccentricity
    a1 = np.asarray(asini1, dtype=float) * C_LIGHT
    a2 = np.asarray(asini2, dtype=float) * C_LIGHT
    total = 4.0 * np.pi**2 * (a1 + a2) ** 3 / (GM_SUN * (np.asarray(porb) * DAY) ** 2)
    return total * a2 / (a1 + a2), total * a1 / (a1 + a2)


# --------------------------------------------------------------------------
# PB2 helpers: both stars share P, e and t_p; their varpi differ by pi
# --------------------------------------------------------------------------
def mass_ratio(asini1, asini2):
    """Mass ratio ``q = m2 / m1 = a1 / a2`` from both stars' a sin i / c."""
    return np.asarray(asini1, dtype=float) / np.asarray(asini2, dtype=float)


def secondary_asini(asini1, q):
    """a2 sin i / c [s] of the companion for a mass ratio ``q = m2 / m1``."""
    return np.asarray(asini1, dtype=float) / np.asarray(q, dtype=float)


def secondary_varpi(varpi1):
    """Argument of periastron of the companion: ``varpi1 + pi`` wrapped to [0, 2 pi)."""
    return np.mod(np.asarray(varpi1, dtype=float) + np.pi, TWO_PI)


# --------------------------------------------------------------------------
# Fourier-series form of the time delay (paper eqs 8-12)
# --------------------------------------------------------------------------
def fourier_coefficients(e, varpi, n_max=100):
    """Amplitudes xi_n and phases vartheta_n of paper eqs 9 and 10.

    With ``cos E = -e/2 + sum (2/n) J_n'(ne) cos(n l)`` and
    ``sin E = sum (2/(n e)) J_n(ne) sin(n l)``, the delay of eq 3 is
    ``-(a1 sin i/c) [sum_n xi_n sin(n l + vartheta_n) - (3/2) e sin varpi]``,
    where ``xi_n cos(vartheta_n) = (2/(n e)) sqrt(1-e^2) J_n(ne) cos varpi`` and
    ``xi_n sin(vartheta_n) = (2/n) J_n'(ne) sin varpi``.  The quadrant rule of
    eq 10 is exactly ``arctan2`` of these (J_n and J_n' are positive for ne < n).

    Parameters
    ----------
    e : float
        Eccentricity, 0 <= e < 1.
    varpi : float
        Argument of periastron [rad].
    n_max : int, optional
        Number of harmonics.

    Returns
    -------
    xi : numpy.ndarray, shape (n_max,)
        Dimensionless amplitudes (xi_1 -> 1 as e -> 0).
    vartheta : numpy.ndarray, shape (n_max,)
        Phases [rad] in [0, 2 pi).
    """
    n = np.arange(1, n_max + 1, dtype=float)
    e = float(e)
    if not 0.0 <= e < 1.0:
        raise ValueError("eccentricity must satisfy 0 <= e < 1")
    x = n * e
    jn_prime = special.jvp(n, x)
    if e > 1e-8:
        jn_over_e = special.jv(n, x) / e
    else:
        # Limit e -> 0: J_n(ne)/e -> n/2 for n = 1, 0 otherwise.
        jn_over_e = np.where(n == 1, 0.5, 0.0)
    cos_part = (2.0 / n) * np.sqrt(1.0 - e * e) * jn_over_e * np.cos(varpi)
    sin_part = (2.0 / n) * jn_prime * np.sin(varpi)
    return np.hypot(cos_part, sin_part), np.mod(np.arctan2(sin_part, cos_part), TWO_PI)


def time_delay_mean(asini, e, varpi):
    """Orbit-averaged time delay ``(3/2) e (a1 sin i/c) sin varpi`` [s].

    The constant that the harmonic series of eq 8 leaves out: eq 3 equals the
    series plus this mean.
    """
    return 1.5 * e * asini * np.sin(varpi)


def time_delay_series(t, porb, asini, e, varpi, tp, n_max=100, segment_length=0.0, include_mean=True):
    """Time delay as the Fourier series of paper eq 8, or its segment average, eq 12.

    With ``segment_length = Delta t > 0`` each harmonic is multiplied by
    ``sinc(n pi eta)``, ``eta = Delta t / P`` (eq 17): the exact mean of tau over
    ``[t - Delta t/2, t + Delta t/2]``.

    Parameters
    ----------
    t : array_like
        Times (segment mid-times for eq 12) [d].
    porb, asini, e, varpi, tp
        As in :func:`time_delay`.
    n_max : int, optional
        Number of harmonics (the paper injected with 100).
    segment_length : float, optional
        Segment length Delta t [d]; 0 gives the instantaneous delay (eq 8).
    include_mean : bool, optional
        Add the orbit-averaged delay (:func:`time_delay_mean`) so that the
        result equals eq 3 rather than eq 3 minus a constant.  The paper
        absorbs that constant into its offset tau_0 (eq 11).

    Returns
    -------
    numpy.ndarray
        tau [s].
    """
    xi, vartheta = fourier_coefficients(e, varpi, n_max)
    n = np.arange(1, n_max + 1, dtype=float)
    if segment_length:
        xi = xi * np.sinc(n * segment_length / porb)  # numpy's sinc is sin(pi x)/(pi x)
    t = np.asarray(t, dtype=float)
    l = mean_anomaly(t, porb, tp)
    tau = -asini * (np.sin(np.multiply.outer(l, n) + vartheta) @ xi)
    if include_mean:
        tau = tau + time_delay_mean(asini, e, varpi)
    return tau


# --------------------------------------------------------------------------
# Periastron epoch <-> phase (DESIGN.md: phi_p = (t_p - t_ref)/P mod 1)
# --------------------------------------------------------------------------
def periastron_time(phi_p, porb, t_ref):
    """Time of periastron t_p = t_ref + phi_p P [d]."""
    return t_ref + np.asarray(phi_p, dtype=float) * porb


def periastron_phase(tp, porb, t_ref):
    """Phase of periastron phi_p = (t_p - t_ref)/P mod 1, in [0, 1)."""
    return np.mod((np.asarray(tp, dtype=float) - t_ref) / porb, 1.0)
