"""A small Metropolis-Hastings sampler with convergence diagnostics.

Paper Sect 2.2.2: symmetric Gaussian proposals in all parameters at once,
step sizes from the analytic solution, trial runs that bring the acceptance
rate into 0.15-0.50.  Here, in addition:

* several chains run side by side from dispersed starts (one vectorised
  log-probability call per step for all chains);
* burn-in is a sequence of *pilot blocks*: after each, the proposal covariance
  is re-estimated from the chains (Haario et al. 2001 scaling, 2.38^2 / d) and
  its scale tuned towards ``target_accept``; chains stuck far below the best
  one are restarted from it.  Adaptation happens **only** during burn-in: the
  production run uses one fixed proposal, so it is an exact Metropolis-Hastings
  chain of the target;
* convergence is checked on every run with the rank-normalised split R-hat and
  the bulk and tail effective sample sizes of Vehtari et al. (2021, Bayesian
  Analysis 16, 667; ESS by Geyer's initial monotone sequence).  Production is
  extended until R-hat < ``rhat_target`` and ESS >= ``ess_target`` or
  ``max_steps`` is reached, each extension as long as the ESS so far says is
  needed (:func:`extension_steps`: at most ``n_steps``, at least a fifth of it); a
  run that stops short is flagged ``converged=False`` — never silently reported.
  A run still short at ``max_steps`` whose chains agree and whose ESS says it
  will get there within ``max_extension x max_steps`` goes on (longer chains
  only where they are needed; multimodal or stuck runs stop at ``max_steps``);
* optional *eccentricity-coordinate moves* (``ecc``, ``ecc_fraction``): Gaussian
  steps taken in (e, varpi) instead of the sampled (sqrt(e) cos varpi,
  sqrt(e) sin varpi), with their own covariance adapted in those coordinates;
  the map's Jacobian is constant, so they are symmetric and exact.  They move
  along the arcs of nearly constant e that eccentric orbits with a poorly
  placed periastron give, where Cartesian steps crawl.

Random numbers come only from the ``numpy.random.Generator`` passed in (use
:func:`phasemod.seeding.target_rng`), so a run is reproducible.

``log_prob`` is vectorised: it takes an array of shape (n_chains, ndim) and
returns (n_chains,) log-densities (``-inf`` outside the support).  Wrap a
scalar function with :func:`vectorize`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
from scipy import special, stats

__all__ = [
    "SamplerResult",
    "vectorize",
    "metropolis_hastings",
    "sample",
    "regularise",
    "de_steps",
    "to_eccentricity_coordinates",
    "from_eccentricity_coordinates",
    "split_rhat",
    "ess_bulk",
    "ess_tail",
    "diagnose",
    "effective_sample_size",
    "needed_steps",
    "autocorrelation",
    "centre_periodic",
]

#: Acceptance range demanded of the final pilot block (paper Sect 2.2.2).
ACCEPT_RANGE = (0.15, 0.50)


@dataclass
class SamplerResult:
    """Chains and diagnostics of :func:`sample`.

    Attributes
    ----------
    chains : numpy.ndarray, shape (n_chains, n_steps, ndim)
        Production samples (burn-in discarded).
    log_prob : numpy.ndarray, shape (n_chains, n_steps)
        Log-probability of each sample.
    names : list of str
        Parameter names.
    acceptance : numpy.ndarray, shape (n_chains,)
        Acceptance rate of each chain in production.
    proposal_cov : numpy.ndarray, shape (ndim, ndim)
        The fixed production proposal covariance.
    rhat, ess_bulk, ess_tail : numpy.ndarray, shape (ndim,)
        Rank-normalised split R-hat and effective sample sizes per parameter.
    converged : bool
        ``rhat_max < rhat_target`` and ``ess_min >= ess_target`` (derived
        quantities included).
    n_burn : int
        Burn-in steps per chain (all pilot blocks).
    pilot_acceptance : list of float
        Mean acceptance of each pilot block.
    restarts : int
        Stuck chains restarted from the best chain during burn-in.
    message : str
        Why the run is (not) converged.
    blobs : numpy.ndarray, shape (n_chains, n_steps, n_blob), or None
        Extra numbers ``log_prob`` returned for each sample.
    derived_rhat, derived_ess : dict
        Diagnostics of the ``derived`` quantities.
    archive : numpy.ndarray or None
        The frozen archive of the differential-evolution moves (None: Gaussian moves only).
    de_fraction : float
        Probability of a differential-evolution move in production (0 without an archive).
    move_acceptance : dict
        Production acceptance rate of the ``gaussian`` and ``de`` moves (NaN: not used).
    readaptations : int
        Production runs that were turned into burn-in and the proposal adapted again on them.
    gate : list of int or None
        Indices of the sampled parameters whose R-hat and ESS gate convergence (None: all).
    """

    chains: np.ndarray
    log_prob: np.ndarray
    names: list
    acceptance: np.ndarray
    proposal_cov: np.ndarray
    rhat: np.ndarray
    ess_bulk: np.ndarray
    ess_tail: np.ndarray
    converged: bool
    n_burn: int
    pilot_acceptance: list = field(default_factory=list)
    restarts: int = 0
    message: str = ""
    blobs: np.ndarray | None = None
    derived_rhat: dict = field(default_factory=dict)
    derived_ess: dict = field(default_factory=dict)
    archive: np.ndarray | None = None
    de_fraction: float = 0.0
    move_acceptance: dict = field(default_factory=dict)
    readaptations: int = 0

    gate: list | None = None

    @property
    def gated(self) -> list:
        """Indices of the sampled parameters that gate convergence (all when ``gate`` is None)."""
        return list(range(len(self.names))) if self.gate is None else list(self.gate)

    @property
    def rhat_max(self) -> float:
        """Worst R-hat over the gating parameters and the derived quantities."""
        return float(max([np.max(self.rhat[self.gated], initial=1.0)] + list(self.derived_rhat.values())))

    @property
    def ess_min(self) -> float:
        """Smallest bulk or tail ESS over the gating parameters and the derived quantities."""
        g = self.gated
        return float(min([np.min(self.ess_bulk[g], initial=np.inf), np.min(self.ess_tail[g], initial=np.inf)]
                         + list(self.derived_ess.values())))

    def flat(self) -> np.ndarray:
        """All chains pooled: shape (n_chains * n_steps, ndim)."""
        return self.chains.reshape(-1, self.chains.shape[-1])


def vectorize(log_prob_1d):
    """Turn ``f(x) -> float`` for one point (ndim,) into the (n, ndim) -> (n,) form."""

    def batch(x):
        return np.array([log_prob_1d(row) for row in x], dtype=float)

    return batch


# --------------------------------------------------------------------------
# The sampler
# --------------------------------------------------------------------------
def _call(log_prob, x):
    """log_prob(x) -> (log p, blobs or None)."""
    out = log_prob(x)
    if isinstance(out, tuple):
        lp, blobs = out
        return np.asarray(lp, dtype=float), np.asarray(blobs, dtype=float)
    return np.asarray(out, dtype=float), None


def metropolis_hastings(log_prob, x0, proposal_cov, n_steps, rng, lp0=None, blobs0=None, mixture=None,
                        archive=None, de_fraction=0.0, periodic=None, ecc=None, ecc_cov=None, ecc_fraction=0.0):
    """Run Metropolis-Hastings chains side by side with a fixed, symmetric proposal.

    Parameters
    ----------
    log_prob : callable
        Vectorised log-density, (n_chains, ndim) -> (n_chains,); it may also
        return a tuple ``(log_p, blobs)`` with blobs of shape (n_chains, n_blob):
        numbers computed on the way (kept for the accepted states).
    x0 : array_like, shape (n_chains, ndim)
        Starting points (finite log-density).
    proposal_cov : array_like, shape (ndim, ndim)
        Covariance of the symmetric Gaussian proposal.
    n_steps : int
        Steps per chain.
    rng : numpy.random.Generator
        Source of all random numbers.
    lp0, blobs0 : array_like, optional
        ``log_prob(x0)`` (and its blobs) if already known.
    mixture : sequence of (scale, probability), optional
        Each step's proposal covariance is ``scale^2 * proposal_cov`` with the
        scale drawn independently of the state, e.g. ``((1, 0.8), (3, 0.1),
        (1/3, 0.1))``: still a symmetric proposal, so the plain acceptance
        rule holds, and the occasional long or short step helps in heavy tails
        and narrow ridges.  Default: always scale 1.
    archive : array_like, shape (n_archive, ndim), optional
        Past states of the chains (burn-in) for differential-evolution moves
        (see :func:`de_steps`); fixed during the run.
    de_fraction : float, optional
        Probability that a step is a differential-evolution move from
        ``archive`` instead of a Gaussian one (0: Gaussian only).
    periodic : dict, optional
        ``{index: period}``: archive differences of periodic parameters are
        wrapped into (-period / 2, period / 2].
    ecc : (int, int), optional
        Indices of an eccentricity vector (sqrt(e) cos varpi, sqrt(e) sin varpi)
        with a prior uniform in it.
    ecc_cov : array_like, shape (ndim, ndim), optional
        Proposal covariance of the *eccentricity-coordinate moves*: a Gaussian
        step in the coordinates of :func:`to_eccentricity_coordinates` (e and
        varpi in place of the pair, the others as they are), mapped back.
    ecc_fraction : float, optional
        Probability that a step (not a differential-evolution one) is such a move.

    Returns
    -------
    chains : numpy.ndarray, shape (n_chains, n_steps, ndim)
    log_probs : numpy.ndarray, shape (n_chains, n_steps)
    accepted : numpy.ndarray, shape (n_chains,)
        Number of accepted proposals per chain.
    blobs : numpy.ndarray, shape (n_chains, n_steps, n_blob), or None

    Notes
    -----
    Every step of a chain is ``x' = x + s`` with ``s`` drawn independently of
    ``x`` from a distribution symmetric about 0 (a Gaussian, a scaled Gaussian
    or a scaled difference of two archive states), so ``q(x' | x) = q(x | x')``
    and the plain acceptance ``min(1, p(x') / p(x))`` keeps the target
    distribution exactly (detailed balance), whatever the archive holds.  An
    eccentricity-coordinate move is symmetric in (e, varpi), and because
    ``dx dy = de dvarpi / 2`` is constant its density in the sampled
    coordinates is symmetric too: the same plain acceptance holds (a step to
    e < 0 is rejected).  On a posterior that follows an arc of nearly constant
    e (varpi poorly measured) such steps move along the arc, where Cartesian
    steps must be short enough to stay on it.
    """
    chains, log_probs, accepted, blobs, _ = _run(log_prob, x0, proposal_cov, n_steps, rng, lp0, blobs0, mixture,
                                                 archive, de_fraction, periodic, ecc, ecc_cov, ecc_fraction)
    return chains, log_probs, accepted, blobs


#: Differential-evolution moves: probability of a mode-jumping step (gamma = 1) among them.
DE_JUMP = 0.1


def de_steps(archive, n, rng, periodic=None, noise=None):
    """Differential-evolution steps ``gamma (z_a - z_b) + e`` from an archive of past states.

    ter Braak & Vrugt (2008, Stat. Comput. 18, 435; "DE-MCz"): ``z_a``, ``z_b``
    two different archive rows drawn uniformly, ``gamma = 2.38 / sqrt(2 d)``
    (optimal for a Gaussian target of dimension d) or, with probability
    :data:`DE_JUMP`, ``gamma = 1`` (a step from one mode of the archive to
    another); ``e`` a small Gaussian term.  Differences follow the posterior's
    own shape (curved ridges, several modes) where one Gaussian cannot.

    Parameters
    ----------
    archive : numpy.ndarray, shape (n_archive >= 2, ndim)
    n : tuple of int
        Shape of the leading axes of the result, e.g. (n_steps, n_chains).
    rng : numpy.random.Generator
    periodic : dict, optional
        ``{index: period}``: differences wrapped into one period about 0.
    noise : numpy.ndarray, shape n + (ndim,), optional
        The small term ``e`` (default none).

    Returns
    -------
    numpy.ndarray, shape n + (ndim,)
        Steps, symmetric about 0 (``-s`` as likely as ``s``).
    """
    archive = np.asarray(archive, dtype=float)
    m, ndim = archive.shape
    a = rng.integers(0, m, size=n)
    b = (a + 1 + rng.integers(0, m - 1, size=n)) % m  # uniform over the other rows
    gamma = np.where(rng.random(n) < DE_JUMP, 1.0, 2.38 / np.sqrt(2.0 * ndim))
    diff = archive[a] - archive[b]
    for j, period in (periodic or {}).items():
        diff[..., j] = np.mod(diff[..., j] + 0.5 * period, period) - 0.5 * period
    out = gamma[..., None] * diff
    return out if noise is None else out + noise


def to_eccentricity_coordinates(x, pair):
    """Copy of ``x`` (..., ndim) with the pair (sqrt(e) cos varpi, sqrt(e) sin varpi) replaced by (e, varpi [rad]).

    The map has a constant Jacobian, ``dx dy = de dvarpi / 2``, so a step that is
    symmetric in (e, varpi) is symmetric in (x, y) too (:func:`metropolis_hastings`).
    """
    i, j = pair
    out = np.array(x, dtype=float, copy=True)
    out[..., i] = x[..., i] ** 2 + x[..., j] ** 2
    out[..., j] = np.arctan2(x[..., j], x[..., i])
    return out


def from_eccentricity_coordinates(u, pair):
    """The inverse of :func:`to_eccentricity_coordinates`; e < 0 gives NaN (zero probability)."""
    i, j = pair
    out = np.array(u, dtype=float, copy=True)
    with np.errstate(invalid="ignore"):
        r = np.where(u[..., i] >= 0.0, np.sqrt(np.abs(u[..., i])), np.nan)
    out[..., i] = r * np.cos(u[..., j])
    out[..., j] = r * np.sin(u[..., j])
    return out


@numba.njit(cache=True)
def _propose_ecc(x, step, ecc_step, use, i, j, out):
    """``out = x + step``, except for the chains in ``use``: ``x`` moved by ``ecc_step`` in the coordinates of
    :func:`to_eccentricity_coordinates` and mapped back (NaN where e < 0).  One compiled loop: the
    sampler calls it every step."""
    for c in range(x.shape[0]):
        if not use[c]:
            for k in range(x.shape[1]):
                out[c, k] = x[c, k] + step[c, k]
            continue
        for k in range(x.shape[1]):
            out[c, k] = x[c, k] + ecc_step[c, k]
        e = x[c, i] * x[c, i] + x[c, j] * x[c, j] + ecc_step[c, i]
        w = np.arctan2(x[c, j], x[c, i]) + ecc_step[c, j]
        if e >= 0.0:
            r = np.sqrt(e)
            out[c, i], out[c, j] = r * np.cos(w), r * np.sin(w)
        else:
            out[c, i], out[c, j] = np.nan, np.nan


def _run(log_prob, x0, proposal_cov, n_steps, rng, lp0=None, blobs0=None, mixture=None, archive=None,
         de_fraction=0.0, periodic=None, ecc=None, ecc_cov=None, ecc_fraction=0.0):
    """:func:`metropolis_hastings`, plus the acceptance of each kind of move: {"gaussian", "de", "ecc": rate}."""
    x = np.array(x0, dtype=float, copy=True)
    n_chains, ndim = x.shape
    if lp0 is None:
        lp, blob = _call(log_prob, x)
    else:
        lp, blob = np.array(lp0, dtype=float), None if blobs0 is None else np.array(blobs0, dtype=float)
    if not np.all(np.isfinite(lp)):
        raise ValueError("metropolis_hastings: a starting point has zero probability")
    chol = np.linalg.cholesky(np.asarray(proposal_cov, dtype=float))
    chains = np.empty((n_chains, n_steps, ndim))
    log_probs = np.empty((n_chains, n_steps))
    blobs = None if blob is None else np.empty((n_chains, n_steps, blob.shape[1]))
    accepted = np.zeros(n_chains, dtype=int)
    # Draw the random numbers in one go: steps, then chains, then parameters.
    steps = rng.standard_normal((n_steps, n_chains, ndim)) @ chol.T
    log_u = np.log(rng.random((n_steps, n_chains)))
    if mixture is not None:
        scales, probs = np.array(mixture, dtype=float).T
        steps *= rng.choice(scales, size=(n_steps, n_chains, 1), p=probs / probs.sum())
    use_de = np.zeros((n_steps, n_chains), dtype=bool)
    if archive is not None and de_fraction > 0 and len(archive) >= 2:
        use_de = rng.random((n_steps, n_chains)) < de_fraction
        de = de_steps(archive, (n_steps, n_chains), rng, periodic, noise=0.1 * steps)
        steps = np.where(use_de[..., None], de, steps)
    use_ecc = np.zeros((n_steps, n_chains), dtype=bool)
    if ecc is not None and ecc_cov is not None and ecc_fraction > 0:
        use_ecc = ~use_de & (rng.random((n_steps, n_chains)) < ecc_fraction)
        ecc_steps = rng.standard_normal((n_steps, n_chains, ndim)) @ np.linalg.cholesky(ecc_cov).T
        if mixture is not None:
            ecc_steps *= rng.choice(scales, size=(n_steps, n_chains, 1), p=probs / probs.sum())
    took = np.zeros((n_steps, n_chains), dtype=bool)
    any_ecc = use_ecc.any(axis=1)
    for i in range(n_steps):
        if any_ecc[i]:  # a Gaussian step in (e, varpi, the others) for some chains: follows an arc of constant e
            proposal = np.empty_like(x)
            _propose_ecc(x, steps[i], ecc_steps[i], use_ecc[i], ecc[0], ecc[1], proposal)
        else:
            proposal = x + steps[i]
        lp_new, blob_new = _call(log_prob, proposal)
        # Accept with probability min(1, p_new / p_old); NaN counts as rejection.
        take = log_u[i] < lp_new - lp
        x[take] = proposal[take]
        lp[take] = lp_new[take]
        accepted += take
        took[i] = take
        chains[:, i] = x
        log_probs[:, i] = lp
        if blobs is not None:
            blob[take] = blob_new[take]
            blobs[:, i] = blob
    plain = ~use_de & ~use_ecc
    rates = {"gaussian": float(took[plain].mean()) if plain.any() else np.nan,
             "de": float(took[use_de].mean()) if use_de.any() else np.nan,
             "ecc": float(took[use_ecc].mean()) if use_ecc.any() else np.nan}
    return chains, log_probs, accepted, blobs, rates


def _scale_factor(rate, target, ndim):
    """Factor for the proposal scale that moves the acceptance rate towards target.

    For a random walk on a d-dimensional Gaussian the acceptance rate is
    ~ 2 Phi(-s sqrt(d) / 2) for step scale s (Roberts, Gelman & Gilks 1997),
    so the scale that gives ``target`` is the current one times
    ``Phi^-1(target / 2) / Phi^-1(rate / 2)``; bounded to [0.2, 3] per block.
    """
    del ndim  # the ratio does not depend on d
    rate = min(max(rate, 1e-3), 0.999)
    return float(np.clip(special.ndtri(target / 2.0) / special.ndtri(rate / 2.0), 0.2, 3.0))


def regularise(cov, floor):
    """A well-conditioned covariance: symmetric, standard deviations >= floor,
    correlations shrunk by 2 per cent towards zero."""
    cov = 0.5 * (cov + cov.T)
    raw_sd = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    corr = np.clip(cov / np.outer(raw_sd, raw_sd), -1.0, 1.0)
    np.fill_diagonal(corr, 1.0)
    corr = 0.98 * corr + 0.02 * np.eye(len(raw_sd))
    sd = np.maximum(raw_sd, floor)
    return corr * np.outer(sd, sd)


def sample(
    log_prob,
    x0,
    cov,
    rng,
    n_steps=4000,
    n_burn=2000,
    n_pilot=4,
    target_accept=0.25,
    rhat_target=1.01,
    ess_target=400,
    max_steps=None,
    names=None,
    periodic=None,
    restart_threshold=25.0,
    floor=None,
    derived=None,
    mixture=None,
    de_fraction=0.0,
    archive_size=4000,
    max_readapt=2,
    gate=None,
    blob_derived=None,
    ecc=None,
    ecc_fraction=0.0,
    max_extension=1.0,
):
    """Burn in with pilot blocks, then sample with a fixed proposal until converged.

    Parameters
    ----------
    log_prob : callable
        Vectorised log-density, (n_chains, ndim) -> (n_chains,).
    x0 : array_like, shape (n_chains, ndim)
        Dispersed starting points, one per chain (at least 2 chains).
    cov : array_like, shape (ndim, ndim)
        A guess of the posterior covariance (e.g. from the analytic solution's
        curvature); the first proposal is ``2.38^2 / ndim`` times it.
    rng : numpy.random.Generator
        Source of all random numbers.
    n_steps : int, optional
        Production steps per chain before the first convergence check; also
        the longest extension (each is as long as the smallest ESS so far says
        is missing, :func:`extension_steps`, at least a fifth of ``n_steps``).
    n_burn : int, optional
        Burn-in steps per chain, split into ``n_pilot`` blocks; more blocks
        (up to 3 n_pilot) run if the last block's acceptance lies outside
        :data:`ACCEPT_RANGE`.
    n_pilot : int, optional
        Number of pilot blocks.
    target_accept : float, optional
        Acceptance rate the Gaussian moves' scale is tuned towards (0.25:
        close to optimal for random-walk Metropolis in a few dimensions).
    rhat_target, ess_target : float, optional
        Convergence criteria.
    max_steps : int, optional
        Most production steps per chain (default 4 n_steps).
    names : list of str, optional
        Parameter names (default ``x0, x1, ...``).
    periodic : dict, optional
        ``{index: period}`` of periodic parameters; diagnostics see them
        centred on their circular mean (:func:`centre_periodic`), and
        differential-evolution steps wrap their differences.
    restart_threshold : float, optional
        During burn-in, a chain whose log-probability is this far below the
        best chain's is restarted from the best chain's state.
    floor : array_like, optional
        Smallest proposal standard deviation per parameter.
    mixture : sequence of (scale, probability), optional
        Scale mixture of the Gaussian proposal (see :func:`metropolis_hastings`),
        used in burn-in and production alike.
    derived : callable, optional
        ``derived(chains) -> dict name: (n_chains, n_steps) array`` of derived
        quantities whose R-hat and ESS must meet the targets too (already
        unwrapped if periodic).  Their diagnostics are in ``derived_rhat`` and
        ``derived_ess`` of the result.
    de_fraction : float, optional
        Probability of a differential-evolution move (:func:`de_steps`) in
        each step once an archive exists (0: the Gaussian random walk alone).
        The archive is the later half of the burn-in so far (all chains,
        thinned to ``archive_size`` states); it grows during burn-in and is
        **frozen** for production, so production is an exact
        Metropolis-Hastings chain with a fixed symmetric proposal.
    archive_size : int, optional
        Most states kept in the archive.
    max_readapt : int, optional
        Most production runs that may become burn-in: a run that has not
        converged and whose chains spread more than twice (or less than half)
        as wide as the proposal assumed in some parameter is discarded, the
        proposal (covariance and archive) adapted on it and frozen again, and
        production starts afresh.  The discarded steps count towards
        ``max_steps`` and ``n_burn`` of the result.
    gate : sequence of int, optional
        Indices of the sampled parameters whose own R-hat and ESS gate
        convergence (default all; the others are still diagnosed and
        reported, e.g. a signed noise term whose absolute value is a
        ``derived`` quantity).
    blob_derived : callable, optional
        ``blob_derived(blobs) -> dict name: (n_chains, n_steps) array`` of
        quantities read off ``log_prob``'s blobs (e.g. the conditional means of
        parameters integrated out analytically, which the caller later draws
        from their conditionals) whose R-hat and ESS must meet the targets
        too, like ``derived``; ignored when ``log_prob`` returns no blobs.
    ecc : (int, int), optional
        Indices of the eccentricity vector (sqrt(e) cos varpi, sqrt(e) sin varpi),
        whose prior must be uniform in it (e uniform, varpi uniform).
    ecc_fraction : float, optional
        Share of the steps that are eccentricity-coordinate moves
        (:func:`metropolis_hastings`), once the first pilot block has given
        their covariance: estimated like the Gaussian one, from the chains
        mapped to (e, varpi), with its own scale tuned towards
        ``target_accept``; frozen for production like every proposal.
    max_extension : float, optional
        A production run that has not converged at ``max_steps`` goes on, up to
        ``max_extension * max_steps`` steps, if its chains agree (R-hat below
        :data:`EXTEND_RHAT`) and its smallest ESS, growing in proportion to the
        steps, would meet ``ess_target`` within that (:func:`needed_steps`);
        re-checked at each new limit.  1: stop at ``max_steps``.  Runs far from
        the targets (multimodal, stuck, very slow) stop at ``max_steps`` as before.

    Returns
    -------
    SamplerResult
    """
    x = np.array(x0, dtype=float, copy=True)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError("sample: x0 must have shape (n_chains >= 2, ndim)")
    n_chains, ndim = x.shape
    names = list(names) if names is not None else [f"x{k}" for k in range(ndim)]
    periodic = dict(periodic or {})
    max_steps = 4 * n_steps if max_steps is None else int(max_steps)
    gate = list(range(ndim)) if gate is None else [int(k) for k in gate]
    cov0 = np.atleast_2d(np.asarray(cov, dtype=float))
    floor = np.zeros(ndim) if floor is None else np.asarray(floor, dtype=float)
    lp, blob = _call(log_prob, x)
    if not np.all(np.isfinite(lp)):
        bad = np.flatnonzero(~np.isfinite(lp)).tolist()
        raise ValueError(f"sample: starting point(s) {bad} have zero probability")

    # ---- burn-in: pilot blocks that adapt the proposal ------------------
    # proposal = scale^2 * base, base = (2.38^2 / d) * (estimated posterior covariance)
    base = regularise(2.38**2 / ndim * cov0, floor)
    scale = 1.0
    block = max(int(n_burn) // max(int(n_pilot), 1), 50)
    pilot_acc, restarts, n_burned, history = [], 0, 0, []
    archive = None
    ecc = None if ecc is None or ecc_fraction <= 0 else (int(ecc[0]), int(ecc[1]))
    base_ecc, scale_ecc = None, 1.0  # eccentricity-coordinate moves start after the first adaptation

    def ecc_cov():
        return None if base_ecc is None else scale_ecc**2 * base_ecc

    def run(n):
        nonlocal x, lp, blob, n_burned
        chains, lps, acc, blobs, rates = _run(log_prob, x, scale**2 * base, n, rng, lp, blob, mixture, archive,
                                              de_fraction, periodic, ecc, ecc_cov(), ecc_fraction)
        x, lp = chains[:, -1].copy(), lps[:, -1].copy()
        blob = None if blobs is None else blobs[:, -1].copy()
        n_burned += n
        return chains, float(acc.mean() / n), rates

    # first, short blocks that only find the step size (a poor initial guess
    # would otherwise waste whole pilot blocks at ~1 per cent acceptance)
    for _ in range(10):
        _, rate, _ = run(min(100, block))
        if 0.1 <= rate <= 0.6:
            break
        scale *= _scale_factor(rate, target_accept, ndim)
    def adapt(flat, rate):
        """Covariance (and archive) of the proposal from ``flat`` samples."""
        nonlocal base, archive, base_ecc
        if rate > 0.02:
            emp = np.atleast_2d(np.cov(flat, rowvar=False))
            if np.all(np.isfinite(emp)) and np.all(np.diag(emp) > 0):
                base = regularise(2.38**2 / ndim * emp, floor)
            if ecc is not None:  # the same in (e, varpi), varpi about its circular mean
                u = centre_periodic(to_eccentricity_coordinates(flat, ecc), {ecc[1]: 2.0 * np.pi})
                emp = np.atleast_2d(np.cov(u, rowvar=False))
                if np.all(np.isfinite(emp)) and np.all(np.diag(emp) > 0):
                    f = floor.copy()
                    f[list(ecc)] = 1e-6
                    base_ecc = regularise(2.38**2 / ndim * emp, f)
        if de_fraction > 0 and len(flat) >= 2:
            archive = flat[np.linspace(0, len(flat) - 1, min(len(flat), int(archive_size))).astype(int)]

    for k in range(3 * max(int(n_pilot), 1)):
        used = base
        chains, rate, rates = run(block)
        pilot_acc.append(rate)
        # a chain stuck far below the best one restarts from the best chain's state
        best = int(np.argmax(lp))
        stuck = lp < lp[best] - restart_threshold
        if stuck.any():
            x[stuck], lp[stuck] = x[best], lp[best]
            if blob is not None:
                blob[stuck] = blob[best]
            restarts += int(stuck.sum())
        # the spread the proposal was built for matches the chains' spread in this block
        settled = _settled(centre_periodic(chains[~stuck, block // 2 :], periodic).reshape(-1, ndim), used, ndim)
        if k + 1 >= n_pilot and ACCEPT_RANGE[0] <= rate <= ACCEPT_RANGE[1] and not stuck.any() and settled:
            break  # production keeps exactly the proposal whose acceptance was just measured
        # covariance (and archive) from the later half of all burn-in so far (a single
        # short block holds few independent draws when the posterior is correlated)
        history.append(chains[~stuck] if len(history) else chains[~stuck, block // 2 :])
        recent = np.concatenate([h.reshape(-1, ndim) for h in history[len(history) // 2 :]])
        adapt(centre_periodic(recent, periodic), rate)
        # the Gaussian moves' own acceptance tunes their scale (DE steps scale themselves)
        g_rate = rates["gaussian"] if np.isfinite(rates["gaussian"]) else rate
        scale *= _scale_factor(g_rate, target_accept, ndim)
        if np.isfinite(rates["ecc"]):
            scale_ecc *= _scale_factor(rates["ecc"], target_accept, ndim)
    prod_cov = scale**2 * base

    # ---- production with a fixed proposal -------------------------------
    # A production run that has not converged and whose chains spread beyond what the
    # proposal was built for (burn-in ended before the chains had seen the posterior)
    # becomes burn-in: the proposal is adapted again on it, then frozen for a new production
    # run (at most ``max_readapt`` times; the steps count towards ``max_steps``).
    parts, lp_parts, blob_parts, acc_total, n_done, n_spent, readapted = [], [], [], np.zeros(n_chains), 0, 0, 0
    move_acc = {"gaussian": [], "de": [], "ecc": []}
    n_next = int(n_steps)
    # a run still short of the targets at max_steps continues (up to max_extension x max_steps)
    # only while its ESS, growing in proportion to its steps, says it will get there in time
    limit, hard_limit, extended = int(max_steps), int(max(max_extension, 1.0) * max_steps), False
    while True:
        n_block = min(n_next, limit - n_spent)
        chains, lps, acc, blobs, rates = _run(log_prob, x, prod_cov, n_block, rng, lp, blob, mixture, archive,
                                              de_fraction, periodic, ecc, ecc_cov(), ecc_fraction)
        for key in move_acc:
            move_acc[key].append(rates[key])
        x, lp = chains[:, -1].copy(), lps[:, -1].copy()
        blob = None if blobs is None else blobs[:, -1].copy()
        parts.append(chains)
        lp_parts.append(lps)
        blob_parts.append(blobs)
        acc_total += acc
        n_done += n_block
        n_spent += n_block
        all_chains = np.concatenate(parts, axis=1)
        centred = centre_periodic(all_chains, periodic)
        extra = dict(derived(all_chains)) if derived is not None else {}
        if blob_derived is not None and blob_parts[0] is not None:
            extra.update(blob_derived(np.concatenate(blob_parts, axis=1)))
        # the gating quantities one by one, stopping at the first that fails (the full set is
        # diagnosed only for a run that may end here: converged, or at max_steps)
        seen = {}
        failed_ess = None
        if n_spent < limit:
            for key in [j for j in gate] + list(extra):
                seen[key] = diagnose(centred[:, :, key] if isinstance(key, (int, np.integer)) else extra[key])
                r, b, t = seen[key]
                if not (r < rhat_target and min(b, t) >= ess_target):
                    failed_ess = min(b, t)
                    break
        if failed_ess is None:
            rhat, bulk, tail = np.array([seen[j] if j in seen else diagnose(centred[:, :, j])
                                         for j in range(ndim)]).reshape(ndim, 3).T
            d_rhat, d_ess = {}, {}
            for name, values in extra.items():
                r, b, t = seen[name] if name in seen else diagnose(values)
                d_rhat[name], d_ess[name] = r, min(b, t)
            worst_rhat = max([np.max(rhat[gate], initial=1.0)] + list(d_rhat.values()))
            worst_ess = min([np.min(bulk[gate], initial=np.inf), np.min(tail[gate], initial=np.inf)]
                            + list(d_ess.values()))
            converged = bool(worst_rhat < rhat_target and worst_ess >= ess_target)
            if not converged and n_spent >= limit:
                want = needed_steps(n_done, worst_ess, ess_target, int(n_steps))
                if worst_rhat < EXTEND_RHAT and n_spent + want <= hard_limit:
                    limit, extended = n_spent + want, True
            if converged or n_spent >= limit:
                break
            failed_ess = worst_ess
        n_next = extension_steps(n_done, failed_ess, ess_target, int(n_steps))
        if readapted < max_readapt and max_steps - n_spent >= n_steps + block \
                and not _settled(centred.reshape(-1, ndim), prod_cov / scale**2, ndim):
            readapted += 1
            n_burned += n_done
            adapt(centred.reshape(-1, ndim), float(acc_total.mean() / n_done))
            # one pilot block tunes the Gaussian scale to the new covariance (also burn-in)
            _, rate, rates = run(min(block, max_steps - n_spent - n_steps))
            n_spent += min(block, max_steps - n_spent - n_steps)
            g_rate = rates["gaussian"] if np.isfinite(rates["gaussian"]) else rate
            scale *= _scale_factor(g_rate, target_accept, ndim)
            if np.isfinite(rates["ecc"]):
                scale_ecc *= _scale_factor(rates["ecc"], target_accept, ndim)
            prod_cov = scale**2 * base
            parts, lp_parts, blob_parts, acc_total, n_done = [], [], [], np.zeros(n_chains), 0
            move_acc = {"gaussian": [], "de": [], "ecc": []}
            n_next = int(n_steps)
    all_rhat = dict(zip([names[k] for k in gate], rhat[gate]), **d_rhat)
    worst = max(all_rhat, key=all_rhat.get)
    if converged:
        message = f"converged: R-hat max {worst_rhat:.4f} < {rhat_target}, ESS min {worst_ess:.0f}"
    else:
        message = (f"NOT converged after {n_done} steps per chain: R-hat max {worst_rhat:.4f} ({worst}), "
                   f"ESS min {worst_ess:.0f} (targets {rhat_target}, {ess_target})")
    if readapted:
        message += f"; proposal adapted again {readapted} x on production runs that became burn-in"
    if extended:
        message += f"; run beyond max_steps ({max_steps}): its ESS said it would reach the target"
    return SamplerResult(
        chains=all_chains,
        log_prob=np.concatenate(lp_parts, axis=1),
        names=names,
        acceptance=acc_total / n_done,
        proposal_cov=prod_cov,
        rhat=rhat,
        ess_bulk=bulk,
        ess_tail=tail,
        converged=converged,
        n_burn=n_burned,
        pilot_acceptance=pilot_acc,
        restarts=restarts,
        message=message,
        blobs=None if blob is None else np.concatenate(blob_parts, axis=1),
        derived_rhat=d_rhat,
        derived_ess=d_ess,
        archive=archive,
        de_fraction=float(de_fraction) if archive is not None else 0.0,
        move_acceptance={k: float(np.nanmean(v)) if np.isfinite(v).any() else np.nan
                         for k, v in move_acc.items()},
        readaptations=readapted,
        gate=gate,
    )


#: Shortest extension of an unconverged production run, as a fraction of ``n_steps``.
MIN_EXTENSION = 0.2

#: R-hat below which chains that missed the targets at ``max_steps`` count as sampling one mode
#: (their ESS then predicts the steps still needed; :func:`sample`, ``max_extension``).
EXTEND_RHAT = 1.05


def needed_steps(n_done, ess, ess_target, n_steps):
    """Steps per chain still needed by a production run of ``n_done`` steps whose smallest ESS is ``ess``.

    ``1.1 n_done ess_target / ess - n_done`` (ESS grows in proportion to the
    steps), at least :data:`MIN_EXTENSION` x ``n_steps`` (R-hat may be what
    failed); infinite for a non-positive or undefined ESS.
    """
    if not np.isfinite(ess) or ess <= 0:
        return np.inf
    want = int(np.ceil(1.1 * n_done * ess_target / ess)) - n_done
    return max(want, int(np.ceil(MIN_EXTENSION * n_steps)), 1)


def extension_steps(n_done, ess, ess_target, n_steps):
    """Steps per chain to add to an unconverged production run of ``n_done`` steps, smallest ESS ``ess``.

    ESS grows in proportion to the steps of a chain that has reached its
    target distribution, so ``n_done * ess_target / ess`` steps in all are
    expected to meet the target; 10 per cent more than that, at least
    :data:`MIN_EXTENSION` x ``n_steps`` (R-hat may be what failed) and at most
    ``n_steps`` (an ESS far below target says little about the steps needed).
    """
    lo = max(int(np.ceil(MIN_EXTENSION * n_steps)), 1)
    if not np.isfinite(ess) or ess <= 0:
        return n_steps
    want = int(np.ceil(1.1 * n_done * ess_target / ess)) - n_done
    return int(min(max(want, lo), n_steps))


def _settled(flat, base, ndim, factor=2.0):
    """Whether samples ``flat`` (n, ndim) spread as the proposal ``base`` = 2.38^2 / d x covariance assumed.

    True when every parameter's sample standard deviation lies within ``factor``
    of the one the proposal was built from.
    """
    assumed = np.diag(base) * ndim / 2.38**2
    var = np.var(flat, axis=0)
    ratio = var / np.maximum(assumed, 1e-300)
    return bool(np.all((ratio < factor**2) & (ratio > factor**-2)))


# --------------------------------------------------------------------------
# Diagnostics (Vehtari, Gelman, Simpson, Carpenter & Buerkner 2021)
# --------------------------------------------------------------------------
def centre_periodic(chains, periodic):
    """Periodic parameters wrapped into one period centred on their circular mean.

    Parameters
    ----------
    chains : numpy.ndarray, shape (..., ndim)
    periodic : dict
        ``{index: period}``.
    """
    if not periodic:
        return chains
    out = np.array(chains, dtype=float, copy=True)
    for j, period in periodic.items():
        ang = 2.0 * np.pi / period * out[..., j]
        mean = np.arctan2(np.mean(np.sin(ang)), np.mean(np.cos(ang)))
        wrapped = np.mod(ang - mean + np.pi, 2.0 * np.pi) - np.pi
        out[..., j] = (mean + wrapped) * period / (2.0 * np.pi)
    return out


def _split(chains):
    """(M, N) chains -> (2M, N // 2) half-chains (odd N drops the middle draw)."""
    chains = np.atleast_2d(np.asarray(chains, dtype=float))
    half = chains.shape[1] // 2
    return np.concatenate([chains[:, :half], chains[:, -half:]], axis=0)


def average_ranks(x):
    """1-based ranks of a 1-D array, ties given their average rank (``scipy.stats.rankdata``, "average").

    One unstable sort (ties share one rank, so their order does not matter): about 4 times faster.
    """
    n = x.size
    order = np.argsort(x)
    s = x[order]
    first = np.empty(n, dtype=bool)
    first[:1] = True
    np.not_equal(s[1:], s[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    ends = np.append(starts[1:], n)
    ranks = np.empty(n)
    ranks[order] = np.repeat(0.5 * (starts + ends + 1), ends - starts)
    return ranks


def _rank_normalise(chains):
    """Normal scores of the pooled ranks (average ranks for ties), Blom's offset 3/8."""
    flat = np.asarray(chains, dtype=float).ravel()
    if np.isnan(flat).any():  # rankdata's NaN rules
        ranks = stats.rankdata(flat, method="average")
    else:
        ranks = average_ranks(flat)
    z = special.ndtri((ranks - 0.375) / (ranks.size + 0.25))
    return z.reshape(np.shape(chains))


def _rhat_plain(chains):
    """Gelman-Rubin potential scale reduction of (M, N) chains."""
    n = chains.shape[1]
    within = np.mean(np.var(chains, axis=1, ddof=1))
    between = np.var(np.mean(chains, axis=1), ddof=1)
    if within <= 0:
        return np.inf if between > 0 else 1.0
    var_plus = (n - 1) / n * within + between
    return float(np.sqrt(var_plus / within))


def split_rhat(chains):
    """Rank-normalised split R-hat of one parameter, max of bulk and tail versions.

    Parameters
    ----------
    chains : array_like, shape (n_chains, n_steps)

    Returns
    -------
    float
        ~1 for chains that sample the same distribution; > 1.01 signals that
        they do not (yet).
    """
    split = _split(chains)
    bulk = _rhat_plain(_rank_normalise(split))
    folded = np.abs(split - np.median(split))
    tail = _rhat_plain(_rank_normalise(folded))
    return max(bulk, tail)


def autocorrelation(x):
    """Normalised autocorrelation function of a 1-D series (FFT, biased estimator)."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    n = x.size
    size = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(x, size)
    acov = np.fft.irfft(f * np.conj(f), size)[:n] / n
    return acov / acov[0] if acov[0] > 0 else np.zeros(n)


def _autocovariances(chains):
    """(M, N) chains -> (M, N) biased autocovariances of each chain (one batched FFT)."""
    n = chains.shape[1]
    size = 1 << int(np.ceil(np.log2(2 * n)))
    x = chains - chains.mean(axis=1, keepdims=True)
    f = np.fft.rfft(x, size, axis=1)
    return np.fft.irfft(f * np.conj(f), size, axis=1)[:, :n] / n


@numba.njit(cache=True)
def _geyer_tau(rho):
    """Integrated autocorrelation time of the combined autocorrelations ``rho`` (length >= 4):
    Geyer's initial positive sequence, made monotone, plus the last positive even term."""
    n = rho.size
    out = np.zeros(n)
    out[0], out[1] = 1.0, rho[1]
    even, odd = 1.0, rho[1]
    t = 1
    while t < n - 3 and even + odd > 0.0:  # Geyer's initial positive sequence
        even, odd = rho[t + 1], rho[t + 2]
        if even + odd >= 0:
            out[t + 1], out[t + 2] = even, odd
        t += 2
    max_t = t - 2
    if even > 0:  # the last positive even term
        out[max_t + 1] = even
    t = 1
    while t <= max_t - 2:  # initial monotone sequence
        if out[t + 1] + out[t + 2] > out[t - 1] + out[t]:
            out[t + 1] = out[t + 2] = 0.5 * (out[t - 1] + out[t])
        t += 2
    total = 0.0
    for k in range(max_t + 1):
        total += out[k]
    return -1.0 + 2.0 * total + (out[max_t + 1] if max_t + 1 < n else 0.0)


def effective_sample_size(chains):
    """ESS of (M, N) chains: multi-chain autocorrelation + Geyer's initial monotone sequence.

    ``rho_t = 1 - (W - mean_m acov_m(t)) / var_plus`` combines the chains'
    autocovariances with the between-chain variance (so unmixed chains get a
    small ESS); the sum of rho runs over pairs ``rho_{2k} + rho_{2k+1}`` while
    they stay positive, made monotone (Geyer 1992), plus the last positive
    even term: the estimator of Stan and ArviZ (Vehtari et al. 2021), which
    the tests check number for number.
    """
    chains = np.atleast_2d(np.asarray(chains, dtype=float))
    m, n = chains.shape
    if n < 4:
        return float(m * n)
    if np.max(chains) - np.min(chains) < np.finfo(float).resolution:
        return float(m * n)  # constant chains: nothing to correlate
    acov = _autocovariances(chains)
    mean_var = acov[:, 0].mean() * n / (n - 1.0)
    var_plus = mean_var * (n - 1.0) / n
    if m > 1:
        var_plus += np.var(chains.mean(axis=1), ddof=1)
    if var_plus <= 0:
        return float(m * n)
    rho = 1.0 - (mean_var - acov.mean(axis=0)) / var_plus
    tau = max(_geyer_tau(rho), 1.0 / np.log10(m * n))  # Stan's cap against antithetic overestimates
    return float(m * n / tau)


def ess_bulk(chains):
    """Bulk effective sample size: ESS of the rank-normalised split chains."""
    return effective_sample_size(_rank_normalise(_split(chains)))


def _ess_tail_split(split):
    """:func:`ess_tail` of chains already split."""
    lo, hi = np.quantile(split, 0.05), np.quantile(split, 0.95)
    return min(effective_sample_size((split <= lo).astype(float)),
               effective_sample_size((split <= hi).astype(float)))


def ess_tail(chains):
    """Tail effective sample size: the smaller ESS of the 5 and 95 per cent quantile indicators."""
    return _ess_tail_split(_split(chains))


def diagnose(chains):
    """(:func:`split_rhat`, :func:`ess_bulk`, :func:`ess_tail`) of one parameter's (M, N) chains.

    The same numbers as the three functions, with the split chains and their
    normal scores computed once for all three.
    """
    split = _split(chains)
    z = _rank_normalise(split)
    folded = np.abs(split - np.median(split))
    rhat = max(_rhat_plain(z), _rhat_plain(_rank_normalise(folded)))
    return rhat, effective_sample_size(z), _ess_tail_split(split)
