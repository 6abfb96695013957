"""The binary fraction of one bin, corrected for each target's completeness, as a posterior.

Model: each searched target i hosts a companion in the bin with probability
f (the binary fraction of the bin), and the survey detects it with
probability C_i, the target's completeness averaged over the bin
(:func:`phasemod.population.sensitivity.mean_completeness`).  A target is
therefore detected in the bin with probability f C_i, independently of the
others, and the likelihood of the detections d_i is

    L(f) = prod_i (f C_i)^d_i (1 - f C_i)^(1 - d_i)

(a binomial likelihood with one success probability per target; with equal
C_i it is the binomial of n detections among N targets, with f C for p).
The prior on f is uniform on [0, 1]; the posterior is evaluated on a grid.
Where the detections themselves are uncertain (which bin a candidate's
period or mass falls in), each posterior draw of the catalogue gives its own
set of d_i, and the posterior is the mixture over those draws.

Reported: the posterior median with its 15.9 / 84.1 per cent points (the
catalogue's convention), the mode and the 95 per cent upper bound.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FRACTION_GRID", "fraction_posterior", "summarise_posterior"]

#: Grid of the binary fraction on which the posterior is evaluated (midpoints of 2000 cells of [0, 1]).
FRACTION_GRID = (np.arange(2000) + 0.5) / 2000


def fraction_posterior(completeness, detected, grid=FRACTION_GRID) -> np.ndarray:
    """Posterior density of the binary fraction of one bin on ``grid``.

    Parameters
    ----------
    completeness : array_like, shape (n_targets,)
        Bin-averaged completeness C_i of every searched target, in [0, 1].
    detected : array_like of bool, shape (n_draws, n_targets) or (n_targets,)
        Whether target i was detected in the bin, in each posterior draw of
        the catalogue (one row: no uncertainty).
    grid : numpy.ndarray
        Fraction values (equally spaced in (0, 1)).

    Returns
    -------
    numpy.ndarray
        The mixture over draws of the normalised posteriors, a density on
        ``grid`` (sums to 1 / spacing).
    """
    c = np.clip(np.asarray(completeness, dtype=float), 0.0, 1.0 - 1e-12)
    d = np.atleast_2d(np.asarray(detected, dtype=bool))
    if d.shape[1] != c.size:
        raise ValueError(f"detected has {d.shape[1]} targets, completeness {c.size}")
    base = np.zeros(grid.size)
    for start in range(0, c.size, 2048):  # sum_i log(1 - f C_i) over every target, in chunks
        base += np.log1p(-np.outer(c[start:start + 2048], grid)).sum(axis=0)
    ever = np.flatnonzero(d.any(axis=0))  # targets detected in at least one draw
    if ever.size:
        fc = np.outer(c[ever], grid)
        with np.errstate(divide="ignore"):
            term = np.log(fc) - np.log1p(-fc)  # a detection turns (1 - f C) into f C
        log_l = base[None, :] + d[:, ever].astype(float) @ term
    else:
        log_l = base[None, :]
    log_l = np.where(np.isfinite(log_l), log_l, -np.inf)
    post = np.exp(log_l - log_l.max(axis=1, keepdims=True))
    post /= post.sum(axis=1, keepdims=True)
    return post.mean(axis=0) / (grid[1] - grid[0])


def summarise_posterior(density, grid=FRACTION_GRID) -> dict:
    """Median, 15.9 / 84.1 per cent points, mode and 95 per cent upper bound of a density on ``grid``.

    Returns
    -------
    dict
        ``fraction`` (median), ``fraction_err_minus``, ``fraction_err_plus``
        (both positive), ``fraction_mode``, ``fraction_upper95``.
    """
    step = grid[1] - grid[0]
    cdf = np.cumsum(density) * step
    edges = np.concatenate([[grid[0] - step / 2], grid + step / 2])
    cdf = np.concatenate([[0.0], cdf / cdf[-1]])

    def quantile(q):
        return float(np.interp(q, cdf, edges))

    med = quantile(0.5)
    return {
        "fraction": med,
        "fraction_err_minus": med - quantile(0.159),
        "fraction_err_plus": quantile(0.841) - med,
        "fraction_mode": float(grid[np.argmax(density)]),
        "fraction_upper95": quantile(0.95),
    }
