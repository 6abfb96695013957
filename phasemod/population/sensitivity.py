"""Each target's completeness as a function of (P, a1 sin i / c), and its average over companions.

A target's injection-recovery table (``completeness.parquet``: recovered
fraction per cell of a log-spaced (P, a1 sin i / c) grid, eccentricities and
angles drawn from the ``completeness`` settings) becomes a function by
bilinear interpolation in (log P, log a1 sin i / c) between the cell centres,
held at the edge values outside the grid (the grid reaches far below and above
the detection threshold, where completeness is 0 and its plateau).  A target
without injections falls back to its detection limit (``detection_limits``:
the a1 sin i / c at which half of circular orbits are detected) as a step:
completeness 1 above it, 0 below.

:func:`mean_completeness` averages that function over a cell of periods
(log-uniform), companion masses (the ``m2_prior``) and isotropic
inclinations for the target's own m1: the probability that the survey would
have detected a companion drawn from that cell around this target.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.population.geometry import asini_of_masses, cosi_nodes

__all__ = ["GridCompleteness", "LimitCompleteness", "completeness_functions", "cell_nodes", "cell_points",
           "mean_completeness"]


class GridCompleteness:
    """Completeness of one target interpolated from its injection-recovery grid.

    Parameters
    ----------
    rows : pandas.DataFrame
        The target's rows of ``completeness.parquet`` (``porb``, ``asini``
        cell centres [d], [s] and ``fraction``); every period has the same
        number of a1 sin i / c cells.
    """

    source = "injections"

    def __init__(self, rows: pd.DataFrame):
        porb, asini = rows["porb"].to_numpy(float), rows["asini"].to_numpy(float)
        order = np.lexsort((asini, porb))
        porb, asini, frac = porb[order], asini[order], rows["fraction"].to_numpy(float)[order]
        self.log_p = np.log(np.unique(porb))
        n_p = self.log_p.size
        n_a = len(rows) // n_p
        if n_a * n_p != len(rows) or n_a < 1:
            raise ValueError("completeness grid: every period needs the same number of a1 sin i / c cells")
        # each period may have its own a1 sin i / c cells (they are the same in practice)
        self.log_a = np.log(asini).reshape(n_p, n_a)
        self.values = np.nan_to_num(np.clip(frac.reshape(n_p, n_a), 0.0, 1.0), nan=0.0)
        self.regular = bool(np.allclose(self.log_a, self.log_a[0], rtol=0, atol=1e-9))

    def _along_asini(self, j, log_a):
        """Interpolation in log a1 sin i / c along period row ``j`` (held at its ends)."""
        return np.interp(log_a, self.log_a[j], self.values[j])

    def __call__(self, porb, asini):
        """Completeness in [0, 1] at periods ``porb`` [d] and a1 sin i / c ``asini`` [s] (same shape)."""
        porb, asini = np.broadcast_arrays(np.asarray(porb, float), np.asarray(asini, float))
        shape = porb.shape
        lp = np.clip(np.log(porb.ravel()), self.log_p[0], self.log_p[-1])
        la = np.log(np.maximum(asini.ravel(), 1e-300))
        if self.log_p.size == 1:
            return self._along_asini(0, la).reshape(shape)
        k = np.clip(np.searchsorted(self.log_p, lp, side="right") - 1, 0, self.log_p.size - 2)
        t = (lp - self.log_p[k]) / (self.log_p[k + 1] - self.log_p[k])
        if self.regular:  # one a1 sin i / c axis for every period: plain bilinear interpolation
            axis = self.log_a[0]
            la = np.clip(la, axis[0], axis[-1])
            if axis.size == 1:
                lo, hi = self.values[k, 0], self.values[k + 1, 0]
            else:
                j = np.clip(np.searchsorted(axis, la, side="right") - 1, 0, axis.size - 2)
                u = (la - axis[j]) / (axis[j + 1] - axis[j])
                lo = (1.0 - u) * self.values[k, j] + u * self.values[k, j + 1]
                hi = (1.0 - u) * self.values[k + 1, j] + u * self.values[k + 1, j + 1]
            return ((1.0 - t) * lo + t * hi).reshape(shape)
        out = np.empty_like(lp)
        for j in np.unique(k):
            sel = k == j
            lo, hi = self._along_asini(j, la[sel]), self._along_asini(j + 1, la[sel])
            out[sel] = (1.0 - t[sel]) * lo + t[sel] * hi
        return out.reshape(shape)


class LimitCompleteness:
    """Completeness of one target as a step at its detection limit (no injections).

    Parameters
    ----------
    rows : pandas.DataFrame
        The target's rows of ``detection_limits.parquet`` (``porb`` [d],
        ``asini_limit`` [s]; inf where undetectable).
    """

    source = "limits"

    def __init__(self, rows: pd.DataFrame):
        rows = rows.sort_values("porb")
        self.log_p = np.log(rows["porb"].to_numpy(float))
        limit = rows["asini_limit"].to_numpy(float)
        self.log_limit = np.log(np.where(np.isfinite(limit) & (limit > 0), limit, 1e300))

    def __call__(self, porb, asini):
        """1 where ``asini`` [s] is at or above the limit at ``porb`` [d] (held at the grid's ends), else 0."""
        porb, asini = np.broadcast_arrays(np.asarray(porb, float), np.asarray(asini, float))
        lim = np.interp(np.log(porb), self.log_p, self.log_limit)
        return (np.log(np.maximum(asini, 1e-300)) >= lim).astype(float)


def completeness_functions(targets, completeness: pd.DataFrame, limits: pd.DataFrame) -> dict:
    """A completeness function for each target that has injections or detection limits.

    Parameters
    ----------
    targets : iterable of str
        Target ids.
    completeness, limits : pandas.DataFrame
        ``completeness.parquet`` and ``detection_limits.parquet`` (may be empty).

    Returns
    -------
    dict
        ``{target: GridCompleteness or LimitCompleteness}``; targets with
        neither table are left out.
    """
    has = len(completeness) and "target" in completeness
    grids = dict(tuple(completeness.sort_values(["target", "porb", "asini"]).groupby("target"))) if has else {}
    lims = dict(tuple(limits.groupby("target"))) if len(limits) and "target" in limits else {}
    out = {}
    for target in targets:
        if target in grids and len(grids[target]):
            out[target] = GridCompleteness(grids[target])
        elif target in lims and len(lims[target]):
            out[target] = LimitCompleteness(lims[target])
    return out


def cell_nodes(lo: float, hi: float, n: int, log: bool = True) -> np.ndarray:
    """``n`` midpoints of [lo, hi], equally spaced in log (log-uniform) or linearly (uniform)."""
    if log:
        return np.exp(np.log(lo) + (np.arange(n) + 0.5) / n * (np.log(hi) - np.log(lo)))
    return lo + (np.arange(n) + 0.5) / n * (hi - lo)


def cell_points(m1: float, cells, n_cosi: int = 24):
    """Every (P, a1 sin i / c) node of the cells for primary mass ``m1``, and each cell's number of nodes.

    Parameters
    ----------
    m1 : float
        Primary mass [Msun].
    cells : list of (numpy.ndarray, numpy.ndarray)
        Per cell, the period nodes [d] and companion-mass nodes [Msun] (equal
        weights: :func:`cell_nodes` with the cell's prior).
    n_cosi : int
        Inclination nodes, uniform in cos i (isotropic orientations).

    Returns
    -------
    porb, asini : numpy.ndarray
        The nodes [d], [s], cell after cell.
    sizes : numpy.ndarray of int
        Nodes per cell.
    """
    sin_i = np.sqrt(1.0 - cosi_nodes(n_cosi) ** 2)
    periods, asinis, sizes = [], [], []
    for p_nodes, m_nodes in cells:
        p = np.asarray(p_nodes, float)[:, None, None]
        m = np.asarray(m_nodes, float)[None, :, None]
        a = asini_of_masses(p, m1, m, sin_i[None, None, :])
        periods.append(np.broadcast_to(p, a.shape).ravel())
        asinis.append(a.ravel())
        sizes.append(a.size)
    if not sizes:
        return np.zeros(0), np.zeros(0), np.zeros(0, dtype=int)
    return np.concatenate(periods), np.concatenate(asinis), np.array(sizes)


def mean_completeness(func, m1: float, cells, n_cosi: int = 24, points=None) -> np.ndarray:
    """The average of a target's completeness over companions drawn from each cell.

    Parameters
    ----------
    func : callable
        ``func(porb [d], asini [s]) -> completeness`` (:func:`completeness_functions`).
    m1 : float
        The target's primary mass [Msun].
    cells : list of (numpy.ndarray, numpy.ndarray)
        Per cell, the period nodes [d] and companion-mass nodes [Msun]
        (:func:`cell_points`).
    n_cosi : int
        Inclination nodes, uniform in cos i (isotropic orientations).
    points : tuple, optional
        :func:`cell_points` of (m1, cells, n_cosi), when already computed
        (they depend on m1 only, not on the target).

    Returns
    -------
    numpy.ndarray, shape (len(cells),)
        Mean completeness of each cell, in [0, 1].
    """
    porb, asini, sizes = points if points is not None else cell_points(m1, cells, n_cosi)
    if not len(sizes):
        return np.zeros(0)
    values = func(porb, asini)
    return np.add.reduceat(values, np.concatenate([[0], np.cumsum(sizes)[:-1]])) / sizes
