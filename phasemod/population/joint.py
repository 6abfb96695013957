"""The binary fractions of all bins of one axis at once: a hierarchical (deconvolved) estimate.

:mod:`phasemod.population.fraction` infers each bin on its own, counting a
candidate in a bin in proportion to its posterior draws there.  Those draws
carry the prior they were made with: for a single-lined binary the m2 of
each draw comes from isotropic inclinations weighted by a fixed m2 prior
(:func:`phasemod.population.geometry.inclination_weights`), so a candidate
whose inclination is unknown spreads part of its weight into lower-mass bins
whatever the population really holds (a survey with no brown dwarfs still
gets some in its lowest bin).  Here the fractions of every bin are inferred
together, so that the population itself decides where an uncertain candidate
belongs.

Model: target i has a companion in bin k with probability f_k (f_0 = 1 -
sum f_k: none in any bin); within a bin, the companion's coordinate follows
the draws' own prior.  The survey detects a companion of target i in bin k
with probability C_ik (its bin-averaged completeness).  Then

* a target with no detection in the bins has probability
  ``f_0 + sum_k f_k (1 - C_ik)``;
* a detected target has probability proportional to ``sum_k f_k w_ik``, with
  ``w_ik = (share of its draws in bin k) / (prior mass of bin k)``: its
  likelihood averaged over the bin (the draws are from its posterior under
  the draws' prior, which is constant relative to the bin's own prior inside
  the bin; see Hogg, Myers & Bovy 2010 for the reweighting of posterior
  samples to a population).

With a uniform prior on the simplex (a Dirichlet(1, ..., 1) over the K + 1
categories), the posterior is sampled by Gibbs sampling with one latent
category per target (data augmentation): each target's category given f,
then f given the categories, a Dirichlet.  No tuning, exact in the limit.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bin_weights", "joint_fraction_samples", "summarise_samples"]


def bin_weights(values, target_index, n_targets, edges, prior_mass, n_draws, inside=None) -> np.ndarray:
    """``w_ik``: each target's share of posterior draws in bin k over the prior mass of the bin.

    Parameters
    ----------
    values : numpy.ndarray
        The binned coordinate of every draw (e.g. m2 [Msun]), any order.
    target_index : numpy.ndarray of int
        The target (row of the result) of every draw.
    n_targets : int
        Targets (rows).
    edges : array_like
        Bin edges (K + 1, increasing).
    prior_mass : array_like
        Prior probability of each bin under the prior the draws were made with (K; sums to 1
        over the bins' range).
    n_draws : int
        Draws per target (the shares' denominator).
    inside : numpy.ndarray of bool, optional
        Draws that fall inside the other axis's range (the rest count in no bin).

    Returns
    -------
    numpy.ndarray, shape (n_targets, K)
        Zero rows for targets with no draw in any bin.
    """
    edges = np.asarray(edges, float)
    values = np.asarray(values, float)
    k = np.searchsorted(edges, values, side="right") - 1
    ok = np.isfinite(values) & (values >= edges[0]) & (values < edges[-1])
    if inside is not None:
        ok &= np.asarray(inside, bool)
    counts = np.zeros((n_targets, edges.size - 1))
    np.add.at(counts, (np.asarray(target_index, int)[ok], k[ok]), 1.0)
    return counts / float(n_draws) / np.asarray(prior_mass, float)[None, :]


def joint_fraction_samples(completeness, weights, detected, rng, n_samples: int = 4000, burn: int = 400,
                           min_completeness: float = 0.0) -> np.ndarray:
    """Posterior samples of every bin's binary fraction, inferred jointly (Gibbs sampling).

    Parameters
    ----------
    completeness : numpy.ndarray, shape (n_targets, K)
        C_ik, each target's completeness averaged over each bin, in [0, 1].
    weights : numpy.ndarray, shape (n_targets, K)
        :func:`bin_weights` of the detected targets (other rows ignored).
    detected : numpy.ndarray of bool, shape (n_targets,)
        Targets detected with at least one draw in a bin (a detected target whose weights
        are all zero counts as not detected in the bins: its companion lies outside them).
    rng : numpy.random.Generator
    n_samples, burn : int
        Kept and discarded Gibbs sweeps.
    min_completeness : float
        Floor of C_ik (the survey's ``population.min_completeness``; a target found where its
        completeness says it could not be is counted all the same).

    Returns
    -------
    numpy.ndarray, shape (n_samples, K)
        Samples of (f_1, ..., f_K); ``sum_k f_k <= 1``.
    """
    c = np.clip(np.asarray(completeness, float), min_completeness, 1.0)
    w = np.asarray(weights, float)
    n_t, n_k = c.shape
    if w.shape != c.shape:
        raise ValueError(f"weights {w.shape} and completeness {c.shape} differ")
    det = np.asarray(detected, bool) & (w.sum(axis=1) > 0)
    w_det, c_non = w[det], c[~det]
    f = np.full(n_k + 1, 1.0 / (n_k + 1))  # f[0]: no companion in any bin
    out = np.empty((n_samples, n_k))
    for sweep in range(burn + n_samples):
        counts = np.zeros(n_k + 1)
        if w_det.shape[0]:  # a detected target's bin, in proportion to f_k w_ik
            counts[1:] += _category_counts(f[1:][None, :] * w_det, rng)
        if c_non.shape[0]:  # an undetected target: no companion (f_0) or one the survey missed (f_k (1 - C_ik))
            p = np.concatenate([np.full((c_non.shape[0], 1), f[0]), f[1:][None, :] * (1.0 - c_non)], axis=1)
            counts += _category_counts(p, rng)
        f = rng.dirichlet(1.0 + counts)
        if sweep >= burn:
            out[sweep - burn] = f[1:]
    return out


def _category_counts(p, rng) -> np.ndarray:
    """How many rows draw each column, each row drawing one column in proportion to its (unnormalised) ``p``."""
    cdf = np.cumsum(p, axis=1)
    u = rng.uniform(0.0, 1.0, p.shape[0]) * cdf[:, -1]
    pick = np.minimum((cdf < u[:, None]).sum(axis=1), p.shape[1] - 1)
    return np.bincount(pick, minlength=p.shape[1]).astype(float)


def summarise_samples(samples) -> dict:
    """Median, 15.9 / 84.1 per cent points, mode and 95 per cent upper bound of one bin's samples.

    The keys are those of :func:`phasemod.population.fraction.summarise_posterior`; the mode is
    the peak of a histogram of 50 cells over [0, the 99.9 per cent point].
    """
    x = np.asarray(samples, float)
    lo, med, hi, up = np.percentile(x, [15.9, 50.0, 84.1, 95.0])
    counts, edges = np.histogram(x, bins=50, range=(0.0, max(float(np.percentile(x, 99.9)), 1e-6)))
    j = int(np.argmax(counts))
    return {"fraction": float(med), "fraction_err_minus": float(med - lo), "fraction_err_plus": float(hi - med),
            "fraction_mode": float(0.5 * (edges[j] + edges[j + 1])), "fraction_upper95": float(up)}
