"""One phase zero point per instrument in the orbit fit of joint Kepler + TESS delays (issue 17, item 4).

Kepler's and TESS's passbands differ (Kepler 420-900 nm, TESS 600-1000 nm):
a delta Scuti mode's pulsation phase need not be the same in both, and a
phase offset ``dphi`` of a mode at ``nu`` shifts its TESS delays by
``dphi / (2 pi nu)`` (1 degree at 20 c/d: 12 s).  The joint delays of
:mod:`phasemod.timedelays.joint` measure the TESS phases against Kepler's, so
such an offset sits in every TESS delay; it cannot be measured from the
light curve, since over the gap it is degenerate with the orbit's delay.
The fit therefore carries one offset per instrument beyond the first
(Kepler, the ``tau0`` of :mod:`phasemod.fitting.likelihood`):

    tau_model = orbit + tau0 + gradient (t - t_ref) + sum_g delta_g [instrument = g],

with the gradient common (a slightly wrong Kepler frequency drifts the phases
of both missions alike).  The offsets are linear: like ``tau0`` and the
gradient they are integrated out analytically, with a flat prior (the
default: the passband offset is unknown) or a Gaussian of width ``width`` [s]
(an offset known to be within that).  :class:`InstrumentProblem` is
:class:`~phasemod.fitting.problem.OrbitProblem` with that likelihood: its
ln posterior is the parent's (priors, bounds, the ``tau0``/gradient marginal)
plus the exact change the offsets make,

    Delta ln L = -1/2 (chi2_full - chi2_base) - 1/2 (ln det M_full - ln det M_base) + ln prior term,

``M`` the normal matrices of the linear parameters.  A free TESS offset costs
the information in the delays' level across the gap: what remains is the
shape of each mission's delay curve (slope and curvature), tied by one orbit
and one gradient.  docs/tess.md has the measurements.

:func:`with_instrument_zero_points` is the hook of
:func:`phasemod.fitting.engine.fit_orbit` (``instrument_zero_points``):
a delay table with an ``instrument`` column of more than one value gets
this problem, anything else the parent unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
from scipy import stats

from phasemod.fitting.likelihood import DelayData, orbit_model_kernel
from phasemod.fitting.problem import ESC, JIT, PSI, A, OrbitProblem, P, X, Y, orbit_from_sampled

__all__ = ["instrument_groups", "InstrumentProblem", "with_instrument_zero_points", "instrument_offsets",
           "REFERENCE_ORDER"]

#: Instruments in the order their zero points are referred to: the first present is the reference
#: (its offset is ``tau0``), each later one gets an offset of its own.
REFERENCE_ORDER = ("kepler", "tess")

LN_TWO_PI = float(np.log(2.0 * np.pi))


def instrument_groups(delays: pd.DataFrame, data: DelayData, mode: str = "mean"):
    """The instrument of each point of ``data`` (as :meth:`DelayData.from_table` made it from ``delays``).

    Parameters
    ----------
    delays : pandas.DataFrame
        The delay table with an ``instrument`` column.
    data : DelayData
        The points fitted (the same rows, filtered and sorted by time).
    mode : str, optional
        The rows used (``"mean"``).

    Returns
    -------
    groups : numpy.ndarray of int
        0 for the reference instrument, 1, 2, ... for the others.
    names : tuple of str
        The instrument of each group.

    Raises
    ------
    ValueError
        The table's rows cannot be matched to the points.
    """
    rows = delays
    if "mode" in rows.columns:
        rows = rows[rows["mode"].astype(str) == str(mode)]
    rows = rows[np.isfinite(rows["tau"]) & np.isfinite(rows["tau_err"]) & (rows["tau_err"] > 0)]
    rows = rows.sort_values("time")
    if len(rows) != data.n or not np.array_equal(rows["time"].to_numpy(dtype=float), data.time):
        raise ValueError("instrument zero points: the delay table's rows do not match the points fitted")
    label = rows["instrument"].astype(str).str.lower().to_numpy()
    present = list(pd.unique(label))
    names = tuple(sorted(present, key=lambda s: (REFERENCE_ORDER.index(s) if s in REFERENCE_ORDER
                                                 else len(REFERENCE_ORDER), s)))
    groups = np.array([names.index(s) for s in label], dtype=np.int64)
    return groups, names


@dataclasses.dataclass
class InstrumentProblem(OrbitProblem):
    """:class:`~phasemod.fitting.problem.OrbitProblem` with a zero point per instrument (see the module docstring).

    Extra parameters
    ----------------
    groups : numpy.ndarray of int
        Instrument of each point (0: the reference, whose zero point is ``tau0``).
    instruments : tuple of str
        Name of each group.
    width : float or None
        Gaussian prior width of each offset [s]; None: flat.
    """

    groups: np.ndarray = None
    instruments: tuple = ()
    width: float | None = None

    def __post_init__(self):
        super().__post_init__()
        if not self.marginal:
            raise ValueError("instrument zero points need the linear parameters integrated out (marginal)")
        self.groups = np.asarray(self.groups, dtype=np.int64)
        if self.groups.shape != (self.data.n,):
            raise ValueError("instrument zero points: one group per delay")
        self.n_offsets = int(self.groups.max())
        if self.n_offsets < 1:
            raise ValueError("instrument zero points: only one instrument")
        if self.width is not None and not self.width > 0:
            raise ValueError(f"instrument zero-point prior width must be positive or None, got {self.width}")
        self.indicator = (self.groups[:, None] == np.arange(1, self.n_offsets + 1)[None, :]).astype(float)

    # -- the linear algebra: design [1, u, indicators] ------------------------------------------
    def _design(self):
        d = self.data
        cols = [np.ones(d.n)]
        if self.gradient:
            cols.append(d.time - d.t_ref)
        return np.column_stack(cols), self.indicator

    def _orbits(self, full):
        """Orbit model [s] of each full vector (rows), with ``t_p`` as the sampler's kernel has it."""
        d = self.data
        porb, asini, e, varpi, psi = orbit_from_sampled(full[:, P], full[:, A], full[:, X], full[:, Y], full[:, PSI])
        tp = d.t_ref + (varpi - psi) / (2.0 * np.pi) * porb
        out = np.empty((full.shape[0], d.n))
        for c in range(full.shape[0]):
            orbit_model_kernel(d.time, d.half_window, porb[c], asini[c], e[c], varpi[c], tp[c], out[c])
        return out

    def linear_solution(self, resid, weights):
        """Conditional Gaussian of the linear parameters (tau0, [gradient], offsets) given orbit residuals.

        Parameters
        ----------
        resid, weights : numpy.ndarray
            (rows, n) residuals ``tau - orbit`` [s] and weights 1 / variance [1/s^2].

        Returns
        -------
        mean : numpy.ndarray
            (rows, k) conditional means.
        cov : numpy.ndarray
            (rows, k, k) covariances.
        delta_lnl : numpy.ndarray
            (rows,) ln likelihood with the offsets integrated out minus that without them.
        """
        base, ind = self._design()
        design = np.concatenate([base, ind], axis=1)
        k0, k = base.shape[1], design.shape[1]
        m_full = np.einsum("ni,rn,nj->rij", design, weights, design)
        b_full = np.einsum("ni,rn,rn->ri", design, weights, resid)
        prior = np.zeros(k)
        if self.width is not None:
            prior[k0:] = 1.0 / self.width**2
        m_post = m_full + np.diag(prior)[None]
        mean = np.linalg.solve(m_post, b_full[..., None])[..., 0]
        cov = np.linalg.inv(m_post)
        m_base, b_base = m_full[:, :k0, :k0], b_full[:, :k0]
        mean_base = np.linalg.solve(m_base, b_base[..., None])[..., 0]
        # chi2_min differences: r'Wr cancels
        chi2_full = -np.einsum("ri,ri->r", b_full, mean)
        chi2_base = -np.einsum("ri,ri->r", b_base, mean_base)
        logdet_full = np.linalg.slogdet(m_post)[1]
        logdet_base = np.linalg.slogdet(m_base)[1]
        if self.width is None:  # flat prior: the Gaussian integral's (2 pi)^(k/2) per offset
            norm = 0.5 * (k - k0) * LN_TWO_PI
        else:  # normalised Gaussian prior of each offset
            norm = -(k - k0) * np.log(self.width)
        delta = -0.5 * (chi2_full - chi2_base) - 0.5 * (logdet_full - logdet_base) + norm
        return mean, cov, delta

    def _weights(self, full):
        scale = np.exp(full[:, ESC]) if self.error_scale else np.ones(full.shape[0])
        jitter = full[:, JIT] if self.jitter else np.zeros(full.shape[0])
        var = (scale[:, None] * self.data.tau_err[None, :]) ** 2 + jitter[:, None] ** 2
        return 1.0 / var

    def log_prob(self, theta):
        """ln posterior with the instrument offsets integrated out; blobs: (tau0, gradient) conditionals."""
        out, blobs = super().log_prob(theta)
        ok = np.isfinite(out)
        if not ok.any():
            return out, blobs
        full = self.full(np.atleast_2d(theta)[ok])
        resid = self.data.tau[None, :] - self._orbits(full)
        mean, cov, delta = self.linear_solution(resid, self._weights(full))
        out = out.copy()
        out[ok] += delta
        blobs = blobs.copy()
        blobs[ok, 0], blobs[ok, 2] = mean[:, 0], cov[:, 0, 0]
        if self.gradient:
            blobs[ok, 1], blobs[ok, 3], blobs[ok, 4] = mean[:, 1], cov[:, 0, 1], cov[:, 1, 1]
        return out, blobs

    def offsets_at(self, full):
        """Conditional mean and sd [s] of each instrument's offset from the reference, for full vectors (rows)."""
        full = np.atleast_2d(full)
        resid = self.data.tau[None, :] - self._orbits(full)
        mean, cov, _ = self.linear_solution(resid, self._weights(full))
        k0 = 1 + int(self.gradient)
        sd = np.sqrt(np.diagonal(cov, axis1=1, axis2=2)[:, k0:])
        return mean[:, k0:], sd

    def goodness(self, res, chains):
        """chi^2 with the formal errors at the best sample, its linear parameters (offsets too) fitted."""
        d = self.data
        k = int(np.argmax(res.log_prob.ravel()))
        row = chains.reshape(-1, chains.shape[-1])[k]
        model = np.empty(d.n)
        orbit_model_kernel(d.time, d.half_window, row[0], row[1], row[2], row[3], self.t_report + row[4] * row[0],
                           model)
        base, ind = self._design()
        design = np.concatenate([base, ind], axis=1)
        w = 1.0 / d.tau_err
        beta, *_ = np.linalg.lstsq(design * w[:, None], (d.tau - model) * w, rcond=None)
        chi2 = float(np.sum(((d.tau - model - design @ beta) / d.tau_err) ** 2))
        out = super().goodness(res, chains)
        n_par = out["n_par"] + self.n_offsets
        dof = max(d.n - n_par, 1)
        out.update(chi2=chi2, chi2_red=chi2 / dof, n_par=int(n_par),
                   p_value=float(stats.chi2.sf(chi2, dof)))
        return out


def with_instrument_zero_points(problem: OrbitProblem, delays, mode: str = "mean", width: float | None = None):
    """``problem`` with one zero point per instrument where ``delays`` has more than one; else ``problem``.

    Parameters
    ----------
    problem : OrbitProblem
        The one-zero-point problem of :func:`phasemod.fitting.engine.fit_orbit`.
    delays : pandas.DataFrame or DelayData
        What was fitted; only a table with an ``instrument`` column can have several instruments.
    mode : str, optional
        The rows fitted.
    width : float, optional
        Gaussian prior width of each offset [s]; None: flat.

    Returns
    -------
    OrbitProblem or InstrumentProblem
    """
    if not isinstance(delays, pd.DataFrame) or "instrument" not in delays.columns or not problem.marginal:
        return problem  # sampled linear parameters (marginalise_linear=False): one zero point
    if delays["instrument"].astype(str).str.lower().nunique() < 2:
        return problem
    groups, names = instrument_groups(delays, problem.data, mode)
    if groups.max() < 1:
        return problem
    fields = {f.name: getattr(problem, f.name) for f in dataclasses.fields(OrbitProblem)}
    return InstrumentProblem(**fields, groups=groups, instruments=names, width=width)


def instrument_offsets(problem: InstrumentProblem, chains) -> pd.DataFrame:
    """Posterior of each instrument's offset from the reference [s], from the physical chains of a fit.

    Parameters
    ----------
    problem : InstrumentProblem
    chains : numpy.ndarray
        (..., len(PHYSICAL)) physical chains (``FitResult.chains``); a thinned set is enough.

    Returns
    -------
    pandas.DataFrame
        One row per offset instrument: ``instrument``, ``offset`` and ``offset_err`` [s]
        (posterior mean and sd: the spread of the conditional means plus the mean conditional variance).
    """
    flat = np.asarray(chains).reshape(-1, np.asarray(chains).shape[-1])
    porb, asini, e, varpi, t_p = flat[:, 0], flat[:, 1], flat[:, 2], flat[:, 3], flat[:, 5]
    d = problem.data
    model = np.empty((flat.shape[0], d.n))
    for c in range(flat.shape[0]):
        orbit_model_kernel(d.time, d.half_window, porb[c], asini[c], e[c], varpi[c], t_p[c], model[c])
    jitter = flat[:, 8] if problem.jitter else np.zeros(flat.shape[0])
    scale = flat[:, 12] if problem.error_scale else np.ones(flat.shape[0])
    weights = 1.0 / ((scale[:, None] * d.tau_err[None, :]) ** 2 + jitter[:, None] ** 2)
    mean, cov, _ = problem.linear_solution(d.tau[None, :] - model, weights)
    k0 = 1 + int(problem.gradient)
    rows = []
    for j, name in enumerate(problem.instruments[1:]):
        m = mean[:, k0 + j]
        var = cov[:, k0 + j, k0 + j]
        rows.append({"instrument": name, "offset": float(m.mean()), "offset_err": float(np.sqrt(m.var() + var.mean()))})
    return pd.DataFrame(rows)
