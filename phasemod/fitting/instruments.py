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

from phasemod.constants import DAY
from phasemod.detection import DetectConfig, classify
from phasemod.detection.limits import detection_limits, period_grid
from phasemod.fitting.likelihood import DelayData, orbit_model_kernel
from phasemod.fitting.problem import ESC, JIT, PSI, A, OrbitProblem, P, X, Y, orbit_from_sampled

__all__ = ["instrument_groups", "InstrumentProblem", "with_instrument_zero_points", "instrument_offsets",
           "REFERENCE_ORDER", "GAIN_PERIODS", "tess_gain", "linear_solution", "offset_factor"]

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
    label = _labels(rows)
    if (label == "").any() and (label != "").any():
        raise ValueError("instrument zero points: some delays have an instrument and some not")
    present = list(pd.unique(label))
    names = tuple(sorted(present, key=lambda s: (REFERENCE_ORDER.index(s) if s in REFERENCE_ORDER
                                                 else len(REFERENCE_ORDER), s)))
    groups = np.array([names.index(s) for s in label], dtype=np.int64)
    return groups, names


def _labels(rows: pd.DataFrame) -> np.ndarray:
    """The rows' instruments, lower case, '' where missing."""
    label = rows["instrument"].astype(object).where(rows["instrument"].notna(), "")
    return label.astype(str).str.strip().str.lower().to_numpy()


def linear_solution(design, k0: int, resid, weights, width=None):
    """Conditional Gaussian of linear parameters given orbit residuals, and what the extra ones change in ln L.

    Parameters
    ----------
    design : numpy.ndarray
        (n, k) columns: the ``k0`` of the one-zero-point model (1 and t - t_ref), then one indicator per
        instrument offset.
    k0 : int
        Columns of the one-zero-point model.
    resid, weights : numpy.ndarray
        (rows, n) residuals ``tau - orbit`` [s] and weights 1 / variance [1/s^2].
    width : float, optional
        Gaussian prior width [s] of the offsets; None: flat.

    Returns
    -------
    mean : numpy.ndarray
        (rows, k) conditional means.
    cov : numpy.ndarray
        (rows, k, k) covariances.
    delta_lnl : numpy.ndarray
        (rows,) ln likelihood with the offsets integrated out minus that without them.
    """
    k = design.shape[1]
    m_full = np.einsum("ni,rn,nj->rij", design, weights, design)
    b_full = np.einsum("ni,rn,rn->ri", design, weights, resid)
    prior = np.zeros(k)
    if width is not None:
        prior[k0:] = 1.0 / width**2
    m_post = m_full + np.diag(prior)[None]
    mean = np.linalg.solve(m_post, b_full[..., None])[..., 0]
    cov = np.linalg.inv(m_post)
    m_base, b_base = m_full[:, :k0, :k0], b_full[:, :k0]
    mean_base = np.linalg.solve(m_base, b_base[..., None])[..., 0]
    # chi2_min = r'Wr - b'm: the r'Wr terms cancel in the difference
    chi2_full = -np.einsum("ri,ri->r", b_full, mean)
    chi2_base = -np.einsum("ri,ri->r", b_base, mean_base)
    logdet_full = np.linalg.slogdet(m_post)[1]
    logdet_base = np.linalg.slogdet(m_base)[1]
    if width is None:  # flat prior: the Gaussian integral's (2 pi)^(1/2) per offset
        norm = 0.5 * (k - k0) * LN_TWO_PI
    else:  # normalised Gaussian prior of each offset
        norm = -(k - k0) * np.log(width)
    delta = -0.5 * (chi2_full - chi2_base) - 0.5 * (logdet_full - logdet_base) + norm
    return mean, cov, delta


def _design(data: DelayData, groups, gradient: bool):
    """(design, k0): columns 1, [t - t_ref], then the indicator of each instrument after the first."""
    cols = [np.ones(data.n)]
    if gradient:
        cols.append(data.time - data.t_ref)
    k0 = len(cols)
    n_off = int(np.max(groups))
    cols += [(groups == g).astype(float) for g in range(1, n_off + 1)]
    return np.column_stack(cols), k0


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
        self.design, self.k0 = _design(self.data, self.groups, self.gradient)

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
        """:func:`linear_solution` of this problem's design."""
        return linear_solution(self.design, self.k0, resid, weights, self.width)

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
        sd = np.sqrt(np.diagonal(cov, axis1=1, axis2=2)[:, self.k0:])
        return mean[:, self.k0:], sd

    def goodness(self, res, chains):
        """chi^2 with the formal errors at the best sample, its linear parameters (offsets too) fitted."""
        d = self.data
        k = int(np.argmax(res.log_prob.ravel()))
        row = chains.reshape(-1, chains.shape[-1])[k]
        model = np.empty(d.n)
        orbit_model_kernel(d.time, d.half_window, row[0], row[1], row[2], row[3], self.t_report + row[4] * row[0],
                           model)
        w = 1.0 / d.tau_err
        beta, *_ = np.linalg.lstsq(self.design * w[:, None], (d.tau - model) * w, rcond=None)
        chi2 = float(np.sum(((d.tau - model - self.design @ beta) / d.tau_err) ** 2))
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
    rows = delays[delays["mode"].astype(str) == str(mode)] if "mode" in delays.columns else delays
    if len(set(_labels(rows)) - {""}) < 2:
        return problem
    groups, names = instrument_groups(delays, problem.data, mode)
    if groups.max() < 1:
        return problem
    fields = {f.name: getattr(problem, f.name) for f in dataclasses.fields(OrbitProblem)}
    return InstrumentProblem(**fields, groups=groups, instruments=names, width=width)


def instrument_offsets(result, delays: pd.DataFrame, width: float | None = None, max_samples: int = 2000,
                       mode: str = "mean") -> pd.DataFrame:
    """Posterior of each instrument's zero point relative to the first (Kepler) [s], from a fit's chains.

    Parameters
    ----------
    result : FitResult
        :func:`phasemod.fitting.engine.fit_orbit` of ``delays`` (with instrument zero points).
    delays : pandas.DataFrame
        The delay table fitted (with its ``instrument`` column).
    width : float, optional
        The fit's ``zero_point_width`` [s].
    max_samples : int, optional
        Posterior samples used (evenly thinned).
    mode : str, optional
        The rows fitted.

    Returns
    -------
    pandas.DataFrame
        One row per instrument after the first: ``instrument``, ``offset`` and ``offset_err`` [s]
        (the conditional means' average; their spread and the mean conditional variance in quadrature).
    """
    data = result.data
    groups, names = instrument_groups(delays, data, mode)
    gradient = bool(result.settings.get("gradient", True))
    design, k0 = _design(data, groups, gradient)
    names_phys = list(result.names)
    flat = np.asarray(result.chains).reshape(-1, len(names_phys))
    flat = flat[np.unique(np.linspace(0, flat.shape[0] - 1, min(max_samples, flat.shape[0])).astype(int))]
    col = {n: flat[:, names_phys.index(n)] for n in ("porb", "asini", "e", "varpi", "t_p", "jitter", "error_scale")}
    model = np.empty((flat.shape[0], data.n))
    for c in range(flat.shape[0]):
        orbit_model_kernel(data.time, data.half_window, col["porb"][c], col["asini"][c], col["e"][c],
                           col["varpi"][c], col["t_p"][c], model[c])
    scale = col["error_scale"] if result.settings.get("error_scale") else np.ones(flat.shape[0])
    jitter = col["jitter"] if result.settings.get("jitter") else np.zeros(flat.shape[0])
    weights = 1.0 / ((scale[:, None] * data.tau_err[None, :]) ** 2 + jitter[:, None] ** 2)
    mean, cov, _ = linear_solution(design, k0, data.tau[None, :] - model, weights, width)
    rows = []
    for j, name in enumerate(names[1:]):
        m, var = mean[:, k0 + j], cov[:, k0 + j, k0 + j]
        rows.append({"instrument": name, "offset": float(m.mean()), "offset_err": float(np.sqrt(m.var() + var.mean()))})
    return pd.DataFrame(rows, columns=["instrument", "offset", "offset_err"])


#: Periods [d] of :func:`tess_gain` by default: 10 to 10,000 d (issue 17's reach), 40 log-spaced.
GAIN_PERIODS = (10.0, 10_000.0, 40)


def offset_factor(delays: pd.DataFrame, porb) -> np.ndarray:
    """How much a free zero point per instrument widens a circular orbit's amplitude error, per period.

    For each period ``P`` the delays' times and errors are fitted by least squares with
    ``a cos(2 pi t / P) + b sin(2 pi t / P) + tau0 + gradient (t - t_mid)``, once with one zero point and
    once with one per instrument; the factor is the ratio of the amplitude errors
    (root mean of the variances of ``a`` and ``b``: averaged over the orbital phase).
    1 where the offset costs nothing (periods the curve's shape within each mission pins down),
    large where the level across the gap carried the orbit.

    Parameters
    ----------
    delays : pandas.DataFrame
        ``time`` [d], ``tau_err`` [s] and ``instrument`` of the delays (the ``mean`` rows).
    porb : array_like
        Periods [d].

    Returns
    -------
    numpy.ndarray
    """
    t = delays["time"].to_numpy(dtype=float)
    w = 1.0 / delays["tau_err"].to_numpy(dtype=float)
    label = _labels(delays)
    others = [(label == name).astype(float) for name in pd.unique(label)[1:]]
    u = t - 0.5 * (t.min() + t.max())
    out = []
    for p in np.atleast_1d(np.asarray(porb, dtype=float)):
        x = 2.0 * np.pi * t / p
        base = np.column_stack([np.cos(x), np.sin(x), np.ones(t.size), u])
        var = []
        for design in (base, np.column_stack([base, *others]) if others else base):
            cov = np.linalg.pinv((design * w[:, None] ** 2).T @ design)
            var.append(0.5 * (cov[0, 0] + cov[1, 1]))
        out.append(np.sqrt(var[1] / var[0]))
    return np.array(out)


def tess_gain(delays: pd.DataFrame, porb=None, m1=None, config=None, target: str = "", seed: int = 0):
    """Detection limits of a Kepler + TESS star with and without its TESS delays: what TESS adds.

    The joint delays (:func:`phasemod.timedelays.joint.joint_time_delays`) and their Kepler
    rows alone each go through the survey's detection (:func:`phasemod.detection.classify`,
    its noise level and threshold) and :func:`phasemod.detection.limits.detection_limits`
    on the same periods.

    Parameters
    ----------
    delays : pandas.DataFrame
        The star's delay table with the ``instrument`` column (``kepler``, ``tess``).
    porb : array_like, optional
        Periods [d]; default :data:`GAIN_PERIODS` (10-10,000 d).
    m1 : float, optional
        Primary mass [Msun]; the survey's ``m1`` setting if None.
    config : DetectConfig or dict, optional
        Detection settings (the ``detect`` section).
    target : str, optional
    seed : int, optional
        The survey's seed (the classification's random draws).

    Returns
    -------
    pandas.DataFrame
        One row per period: ``porb`` [d], ``asini_limit_kepler``, ``asini_limit_joint`` [s],
        ``m2_limit_kepler``, ``m2_limit_joint`` [Msun] and ``gain`` (Kepler's a1 sin i / c
        limit over the joint one: above 1 where TESS lowers it), ``best`` (the lower limit of the two
        [s]: a survey may use either delay set) and ``best_from`` (``kepler`` or ``kepler+tess``);
        ``offset_factor`` (:func:`offset_factor`: how much a free TESS zero point widens a circular
        orbit's amplitude error) and ``asini_limit_joint_offset`` = ``asini_limit_joint x offset_factor``
        [s], an estimate of the joint limit with the passband offset unknown (the detection itself fits
        one zero point).

    Raises
    ------
    ValueError
        No ``instrument`` column, or no Kepler or no TESS delays.
    """
    if "instrument" not in delays.columns:
        raise ValueError("tess_gain needs joint delays with an instrument column (phasemod.timedelays.joint)")
    inst = delays["instrument"].astype(str).str.lower()
    if not ((inst == "kepler").any() and (inst == "tess").any()):
        raise ValueError("tess_gain needs Kepler and TESS delays")
    cfg = DetectConfig.from_any(config)
    porb = period_grid(*GAIN_PERIODS) if porb is None else np.asarray(porb, dtype=float)
    out = {"porb": porb}
    for label, rows in (("kepler", delays[inst == "kepler"]), ("joint", delays)):
        rows = rows.reset_index(drop=True)
        row = classify(rows, cfg, target=target, seed=int(seed))
        lim = detection_limits(rows, porb=porb, m1=m1, config=cfg, target=target, detection=row)
        if lim.empty:  # unsuitable: no limit
            lim = pd.DataFrame({"asini_limit": np.full(porb.size, np.inf), "m2_limit": np.full(porb.size, np.inf)})
        out[f"asini_limit_{label}"] = lim["asini_limit"].to_numpy(dtype=float)
        out[f"m2_limit_{label}"] = lim["m2_limit"].to_numpy(dtype=float)
    table = pd.DataFrame(out)
    with np.errstate(invalid="ignore", divide="ignore"):
        table["gain"] = table["asini_limit_kepler"] / table["asini_limit_joint"]
    mean = delays[delays["mode"].astype(str) == "mean"] if "mode" in delays.columns else delays
    table["offset_factor"] = offset_factor(mean, porb)
    table["asini_limit_joint_offset"] = table["asini_limit_joint"] * table["offset_factor"]
    joint_better = table["asini_limit_joint"] < table["asini_limit_kepler"]
    table["best"] = np.where(joint_better, table["asini_limit_joint"], table["asini_limit_kepler"])
    table["best_from"] = np.where(joint_better, "kepler+tess", "kepler")
    return table
