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

__all__ = ["GridCompleteness", "LimitCompleteness", "completeness_functions", "cell_nodes", "mean_completeness"]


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
        rows = rows.sort_values(["porb", "asini"])
        self.log_p = np.log(np.unique(rows["porb"].to_numpy(float)))
        n_p = self.log_p.size
        n_a = len(rows) // n_p
        if n_a * n_p != len(rows) or n_a < 1:
            raise ValueError("completeness grid: every period needs the same number of a1 sin i / c cells")
        # each period may have its own a1 sin i / c cells (they are the same in practice)
        self.log_a = np.log(rows["asini"].to_numpy(float)).reshape(n_p, n_a)
        self.values = np.clip(rows["fraction"].to_numpy(float).reshape(n_p, n_a), 0.0, 1.0)
        self.values = np.nan_to_num(self.values, nan=0.0)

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
    grids = dict(tuple(completeness.groupby("target"))) if len(completeness) and "target" in completeness else {}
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


def mean_completeness(func, m1: float, cells, n_cosi: int = 24) -> np.ndarray:
    """The average of a target's completeness over companions drawn from each cell.

    Parameters
    ----------
    func : callable
        ``func(porb [d], asini [s]) -> completeness`` (:func:`completeness_functions`).
    m1 : float
        The target's primary mass [Msun].
    cells : list of (numpy.ndarray, numpy.ndarray)
        Per cell, the period nodes [d] and companion-mass nodes [Msun] (equal
        weights: :func:`cell_nodes` with the cell's prior).
    n_cosi : int
        Inclination nodes, uniform in cos i (isotropic orientations).

    Returns
    -------
    numpy.ndarray, shape (len(cells),)
        Mean completeness of each cell, in [0, 1].
    """
    sin_i = np.sqrt(1.0 - cosi_nodes(n_cosi) ** 2)
    periods, asinis, sizes = [], [], []
    for p_nodes, m_nodes in cells:  # every cell's points in one call of func
        p = np.asarray(p_nodes, float)[:, None, None]
        m = np.asarray(m_nodes, float)[None, :, None]
        a = asini_of_masses(p, m1, m, sin_i[None, None, :])
        periods.append(np.broadcast_to(p, a.shape).ravel())
        asinis.append(a.ravel())
        sizes.append(a.size)
    if not sizes:
        return np.zeros(0)
    values = func(np.concatenate(periods), np.concatenate(asinis))
    return np.array([chunk.mean() for chunk in np.split(values, np.cumsum(sizes)[:-1])])
