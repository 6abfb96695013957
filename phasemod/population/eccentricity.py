"""Eccentric orbits: the share of a1 sin i / c that the first harmonic carries, and their completeness.

The time-delay search finds an orbit by the peak its delays make at the
orbital frequency; the height of that peak is the first harmonic of the
delay curve, ``(a1 sin i / c) xi_1(e, varpi)`` (paper eqs 8-10,
:func:`phasemod.orbit.fourier_coefficients`), with ``xi_1 = 1`` for a circular
orbit and about 0.66 (0.56-0.76 with varpi) at e = 0.8; the higher harmonics
never carry more.  So an eccentric orbit is found as often as a circular one
of a1 sin i / c reduced by xi_1:

    C(P, a, e) = < C_circ(P, a xi_1(e, varpi)) >_varpi,

with varpi uniform.  A target's detection limits (:mod:`phasemod.detection.limits`)
are those of circular orbits, so C_circ is their step; its injection-recovery
grid drew eccentricities from the ``completeness.eccentricity`` distribution,
so the grid is C_circ already averaged over those: the grid at a is taken as
C_circ at ``a x``, with ``x`` the geometric mean of xi_1 over the injected
orbits (:func:`harmonic_scale`), which holds to the extent that the spread of
xi_1 over the injected orbits is small against the width of the completeness
rise in log a1 sin i / c (it is: +-0.1 in ln xi_1 for e uniform on 0-0.8).

:class:`EccentricCompleteness` wraps a target's completeness function
(:mod:`phasemod.population.sensitivity`) so that it takes e, or averages over
the survey's assumed eccentricities (``population.eccentricity``) when e is
not known (a companion of a bin).
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from phasemod import orbit

__all__ = ["E_GRID", "VARPI_NODES", "first_harmonic", "eccentricity_nodes", "harmonic_scale",
           "amplitude_factors", "EccentricCompleteness"]

#: Eccentricities at which xi_1 is tabulated (linear interpolation between them).
E_GRID = np.linspace(0.0, 0.99, 100)
#: Arguments of periastron [rad] averaged over (midpoints, uniform on [0, 2 pi)).
VARPI_NODES = (np.arange(8) + 0.5) / 8 * 2.0 * np.pi
#: xi_1 on E_GRID x VARPI_NODES, from the eq 9 amplitudes of phasemod.orbit.
XI1_TABLE = np.array([orbit.fourier_coefficients(e, VARPI_NODES, n_max=1)[0] for e in E_GRID])


def first_harmonic(e) -> np.ndarray:
    """xi_1(e, varpi): the first harmonic's amplitude in units of a1 sin i / c, at each of VARPI_NODES.

    Parameters
    ----------
    e : array_like
        Eccentricities in [0, 1) (clipped to E_GRID's range).

    Returns
    -------
    numpy.ndarray, shape ``np.shape(e) + (len(VARPI_NODES),)``
        Dimensionless amplitudes (1 for e = 0).
    """
    e = np.clip(np.asarray(e, dtype=float), E_GRID[0], E_GRID[-1])
    x = (e - E_GRID[0]) / (E_GRID[1] - E_GRID[0])
    k = np.clip(np.floor(x).astype(int), 0, E_GRID.size - 2)
    t = (x - k)[..., None]
    return (1.0 - t) * XI1_TABLE[k] + t * XI1_TABLE[k + 1]


def eccentricity_nodes(spec: dict | None, n: int = 32) -> np.ndarray:
    """``n`` equal-weight quantile nodes of an eccentricity distribution.

    Parameters
    ----------
    spec : dict or None
        As the ``completeness.eccentricity`` setting: ``{"distribution": "uniform", "low", "high"}``,
        ``"loguniform"`` (low, high), ``"beta"`` (a, b) or ``"fixed"`` (value); None is circular.
    n : int
        Nodes.

    Returns
    -------
    numpy.ndarray
        Eccentricities at the quantiles (k + 1/2) / n, clipped to [0, 0.99].
    """
    if spec is None:
        return np.zeros(1)
    u = (np.arange(n) + 0.5) / n
    kind = str(spec.get("distribution", "")).lower()
    if kind == "uniform":
        e = float(spec["low"]) + u * (float(spec["high"]) - float(spec["low"]))
    elif kind == "loguniform":
        e = np.exp(np.log(float(spec["low"])) + u * (np.log(float(spec["high"])) - np.log(float(spec["low"]))))
    elif kind == "beta":
        e = stats.beta.ppf(u, float(spec["a"]), float(spec["b"]))
    elif kind == "fixed":
        e = np.full(1, float(spec["value"]))
    else:
        raise ValueError(f"eccentricity distribution: uniform, loguniform, beta or fixed, not {spec!r}")
    return np.clip(e, 0.0, 0.99)


def harmonic_scale(spec: dict | None) -> float:
    """Geometric mean of xi_1 over orbits with e from ``spec`` and uniform varpi (1 for circular orbits)."""
    return float(np.exp(np.mean(np.log(first_harmonic(eccentricity_nodes(spec))))))


def amplitude_factors(spec: dict | None, reference: float = 1.0, n: int = 4) -> np.ndarray:
    """``n`` equal-weight quantiles of xi_1 / reference over orbits with e from ``spec`` and uniform varpi."""
    ratio = np.sort(first_harmonic(eccentricity_nodes(spec)).ravel()) / reference
    edges = np.linspace(0, ratio.size, n + 1).astype(int)
    return np.array([np.exp(np.mean(np.log(ratio[a:b]))) for a, b in zip(edges[:-1], edges[1:]) if b > a])


class EccentricCompleteness:
    """A target's completeness as a function of (P, a1 sin i / c, e).

    Parameters
    ----------
    base : callable
        ``base(porb [d], asini [s])``: :class:`~phasemod.population.sensitivity.GridCompleteness`
        (``source == "injections"``) or :class:`~phasemod.population.sensitivity.LimitCompleteness`
        (``"limits"``: circular orbits).
    injected : dict or None
        The eccentricity distribution of the injections (``completeness.eccentricity``);
        only used for an injection grid.
    population : dict or None
        The eccentricities assumed for a companion whose e is unknown (``population.eccentricity``);
        None: the injected distribution.
    n_ecc : int
        Amplitude factors of that average.
    """

    def __init__(self, base, injected: dict | None = None, population: dict | None = None, n_ecc: int = 4):
        self.base = base
        self.source = getattr(base, "source", "limits")
        grid = self.source == "injections"
        self.reference = harmonic_scale(injected) if grid else 1.0
        same = grid and (population is None or population == injected)
        # the grid already is the average over the injected eccentricities: no factor where they are assumed
        self.factors = np.ones(1) if same else amplitude_factors(population if population is not None else injected,
                                                                 self.reference, n_ecc)

    def __call__(self, porb, asini, e=None):
        """Completeness in [0, 1] at ``porb`` [d], ``asini`` [s] and eccentricity ``e``.

        ``e`` None (or NaN values): averaged over the population's eccentricities.
        """
        porb, asini = np.broadcast_arrays(np.asarray(porb, float), np.asarray(asini, float))
        if e is None:
            return self.marginal(porb, asini)
        e = np.broadcast_to(np.asarray(e, float), porb.shape)
        known = np.isfinite(e)
        out = np.empty(porb.shape)
        if (~known).any():
            out[~known] = self.marginal(porb[~known], asini[~known])
        if known.any():
            xi = first_harmonic(e[known]) / self.reference
            out[known] = self.base(porb[known][:, None], asini[known][:, None] * xi).mean(axis=-1)
        return out

    def marginal(self, porb, asini):
        """Completeness averaged over the population's eccentricities (and varpi)."""
        if self.factors.size == 1 and self.factors[0] == 1.0:
            return self.base(porb, asini)
        return np.mean([self.base(porb, asini * f) for f in self.factors], axis=0)
