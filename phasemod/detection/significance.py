"""False-alarm probability of the highest time-delay peak: analytic (white Gaussian noise) and by permutation.

For white Gaussian delays the amplitude at one frequency is Rayleigh
distributed, ``P(A > s <A>) = exp(-pi s^2 / 4)``; the highest peak over the
range follows Baluev's (2008) bound, and the noise level estimated from the
same spectrum widens the tail further (:func:`analytic_fap` includes both).
Where the noise is white but not Gaussian, ``n_permutations > 0`` in the
detect config gives a permutation FAP (:func:`permutation_fap`): the
standardised residuals are shuffled among the segments.

Real delays are neither white nor Gaussian: modes wander in phase, beat with
unresolved neighbours and pick up leakage, each in its own way.  The
*null* FAP (:func:`null_fap`) is measured against the star's own orbit-free
curves (:func:`phasemod.timedelays.null_delays`: each mode's deviation from
the other modes, where an orbit cancels, combined with the weights of the
mean and random signs): the highest-peak S/N of each curve gives the
distribution the observed S/N is compared with.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

__all__ = ["NOISE_EFFICIENCY", "analytic_fap", "snr_for_fap", "permutation_fap", "null_fap", "null_snr_for_fap"]

#: Independent amplitudes per resolution element 1/T that the median of a
#: 10x oversampled grid is worth, in the noise-estimate error of
#: :func:`analytic_fap`.  Calibrated on 20,000 simulated white-noise curves
#: each of 69, 144 and 284 segments: with 2 the analytic FAP is within 25 per
#: cent of (and slightly above, i.e. conservative against) the simulated one
#: at S/N 3.4-4.2.
NOISE_EFFICIENCY = 2.0


def analytic_fap(snr, bandwidth, n_noise=None):
    """False-alarm probability of the highest peak for white Gaussian delays.

    With ``z = pi snr^2 / 4`` (the peak power in units of the noise power;
    ``snr`` is measured against the *mean* amplitude, and a single Rayleigh
    amplitude exceeds ``snr`` times its mean with probability ``exp(-z)``),
    the maximum over a continuous frequency range has (Baluev 2008, MNRAS
    385, 1279, the "Davies bound" for a periodogram with known noise)

        FAP(z) ~ 1 - (1 - exp(-z)) exp(-W sqrt(z) exp(-z)),

    where ``W = (fmax - fmin) T_eff`` and ``T_eff = sqrt(4 pi var(t))`` (about
    the time span for even sampling).  When the noise level is itself
    estimated from the spectrum (median of ``n_noise`` independent
    amplitudes, relative standard deviation ``1 / (2 ln 2 sqrt(n_noise))``),
    the S/N carries that error too; the FAP is then averaged over it
    (Gauss-Hermite quadrature).  This is what
    :class:`phasemod.detection.search.DelaySearch` does.

    Parameters
    ----------
    snr : float or array_like
        Peak amplitude / mean noise amplitude.
    bandwidth : float
        W, the number of resolution elements searched (dimensionless).
    n_noise : float or array_like, optional
        Independent frequencies in the noise estimate; None: noise known exactly.

    Returns
    -------
    float or numpy.ndarray
    """
    snr = np.asarray(snr, dtype=float)
    if n_noise is None:
        out = _fap_known(snr, bandwidth)
    else:
        delta = 1.0 / (2.0 * np.log(2.0) * np.sqrt(np.asarray(n_noise, dtype=float)))
        x, wts = np.polynomial.hermite_e.hermegauss(24)
        wts = wts / wts.sum()
        out = sum(w * _fap_known(snr * np.maximum(1.0 + delta * xi, 0.0), bandwidth) for xi, w in zip(x, wts))
    return float(out) if np.ndim(out) == 0 else out


def _fap_known(snr, bandwidth):
    """Baluev's bound for a noise level known exactly."""
    z = 0.25 * np.pi * np.asarray(snr, dtype=float) ** 2
    p1 = np.exp(-z)
    tau = bandwidth * np.sqrt(z) * p1
    return np.clip(-np.expm1(np.log1p(-np.minimum(p1, 1.0 - 1e-16)) - tau), 0.0, 1.0)


def snr_for_fap(fap, bandwidth, n_noise=None):
    """S/N at which :func:`analytic_fap` equals ``fap`` (its inverse, by root finding)."""
    return float(brentq(lambda s: analytic_fap(s, bandwidth, n_noise) - fap, 0.5, 20.0, xtol=1e-6))


def permutation_fap(search, tau, snr_observed, n_permutations, rng, exclude=()) -> float:
    """Permutation false-alarm probability of the highest peak.

    The line-subtracted delays, divided by their errors, are shuffled among
    the segments (each segment keeps its own error), which destroys any
    coherent signal but keeps the distribution of the noise; the FAP is
    ``(1 + #{max S/N >= observed}) / (1 + n_permutations)``.

    Parameters
    ----------
    search : phasemod.detection.search.DelaySearch
        The search on the target's sampling (and prewhitened frequencies).
    tau : array_like
        Observed delays [s].
    snr_observed : float
        S/N of the observed highest peak.
    n_permutations : int
        Shuffles of the residuals.
    rng : numpy.random.Generator
    exclude : sequence of float
        Masked frequencies [c/d], as in the observed search.

    Returns
    -------
    float
        The FAP, at least ``1 / (1 + n_permutations)``.
    """
    z = search.residuals(tau)[:, 0] / search.tau_err
    perm = np.argsort(rng.random((search.n, int(n_permutations))), axis=0)
    trials = z[perm] * search.tau_err[:, None]
    snr = search.peak_statistics(trials, exclude)["snr"]
    return float((1 + np.count_nonzero(snr >= snr_observed)) / (1 + n_permutations))


#: Euler-Mascheroni constant (mean of the standard Gumbel distribution).
_EULER_GAMMA = 0.5772156649


def null_fap(search, noise_curves, snr_observed, exclude=()) -> dict:
    """False-alarm probability of the observed peak against the star's own orbit-free curves.

    Each of the ``B`` curves is searched exactly like the observed mean
    delays (same sampling, weights, prewhitened frequencies and S/N); the
    highest-peak S/N of a curve is the maximum over many frequencies, so
    the ``B`` maxima are fitted with a Gumbel distribution (by its mean and
    standard deviation) whose tail gives the FAP, also far beyond
    ``1 / B``.  Red noise, a beat or a combination frequency in a mode that
    carries much of the mean's weight raise the curves' S/N as much as the
    mean's, and the peak they make is not significant; an orbit cancels in
    the curves.

    Parameters
    ----------
    search : phasemod.detection.search.DelaySearch
        The search on the target's sampling (and prewhitened frequencies).
    noise_curves : array_like, shape (N, B)
        Orbit-free curves [s] at the search's segment times (B >= 10).
    snr_observed : float
        S/N of the observed highest peak.
    exclude : sequence of float
        Masked frequencies [c/d], as in the observed search.

    Returns
    -------
    dict
        ``fap`` (Gumbel tail probability of ``snr_observed``), ``snr_mean``
        and ``snr_std`` (of the curves' highest-peak S/N), ``n_curves``.
    """
    curves = np.asarray(noise_curves, dtype=float)
    if curves.ndim != 2 or curves.shape[1] < 10:
        raise ValueError("null_fap: need at least 10 orbit-free curves (shape (N, B))")
    snr = search.peak_statistics(curves, exclude)["snr"]
    mean, std = float(np.mean(snr)), float(np.std(snr, ddof=1))
    mu, beta = _gumbel(mean, std)
    fap = float(-np.expm1(-np.exp(-(float(snr_observed) - mu) / beta)))
    return {"fap": fap, "snr_mean": mean, "snr_std": std, "n_curves": int(snr.size)}


def _gumbel(mean, std):
    """Location and scale of the Gumbel distribution with this mean and standard deviation."""
    beta = max(float(std), 1e-6 * max(float(mean), 1.0)) * np.sqrt(6.0) / np.pi
    return float(mean) - _EULER_GAMMA * beta, beta


def null_snr_for_fap(fap, snr_mean, snr_std) -> float:
    """The S/N whose :func:`null_fap` is ``fap``, for orbit-free curves of that mean and spread of S/N.

    A target's effective S/N threshold is the larger of the configured one
    and this (its completeness and detection limits use it).
    """
    mu, beta = _gumbel(snr_mean, snr_std)
    return float(mu - beta * np.log(-np.log1p(-float(fap))))
