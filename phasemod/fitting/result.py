"""What an orbit fit returns: results, their catalogue rows, posterior summaries and chains on disk.

:class:`FitResult` (delays of one star) and :class:`JointFitResult` (any mix of
delays of one or two stars and RVs, paper Sect 4) hold the physical chains,
their 15.9 / 50 / 84.1 per cent summaries, convergence diagnostics and honesty
flags; :func:`save_chains` / :func:`load_chains` put them on disk and back;
:func:`predicted_rv` turns any fit into an RV curve with its band.
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from phasemod.fitting import mcmc
from phasemod.fitting.likelihood import DelayData, RVData, rv_model

TWO_PI = 2.0 * np.pi

__all__ = [
    "FitError",
    "FitResult",
    "JointFitResult",
    "PHYSICAL",
    "SUMMARY_COLUMNS",
    "JOINT_PHYSICAL",
    "JOINT_SUMMARY_COLUMNS",
    "CIRCULAR",
    "PERCENTILES",
    "centre_circular",
    "summarise",
    "summarise_chains",
    "save_chains",
    "load_chains",
    "to_arviz",
    "predicted_rv",
]

#: Date and time of every entry of a chain file's zip archive (the earliest a zip file can hold):
#: the same fit saved twice gives the same bytes.
ZIP_DATE_TIME = (1980, 1, 1, 0, 0, 0)

#: Reported parameters of a delays-only fit, in the order of ``FitResult.chains``.
PHYSICAL = ("porb", "asini", "e", "varpi", "phi_p", "t_p", "tau0", "gradient", "jitter",
            "mass_function", "k1", "m2_min", "error_scale")

#: Parameters summarised with ``_err_minus`` / ``_err_plus`` in the catalogue row.
SUMMARY_COLUMNS = ("porb", "asini", "e", "varpi", "phi_p", "t_p", "gradient", "tau0", "jitter",
                   "mass_function", "k1", "m2_min", "error_scale")

#: Reported parameters of a joint fit (RVs and/or two pulsators), in the order of its chains.
JOINT_PHYSICAL = ("porb", "asini", "e", "varpi", "phi_p", "t_p", "gamma", "jitter", "rv_jitter",
                  "mass_function", "k1", "m2_min", "asini2", "q", "k2", "mass_function2", "varpi2",
                  "m1_sin3i", "m2_sin3i", "error_scale")

#: Catalogue columns a joint fit adds to :data:`SUMMARY_COLUMNS`.
JOINT_SUMMARY_COLUMNS = ("gamma", "rv_jitter", "asini2", "q", "k2", "mass_function2", "varpi2",
                         "m1_sin3i", "m2_sin3i")

#: Periodic reported parameters and their periods (varpi, varpi2 [rad]; phi_p [cycles]).
CIRCULAR = {"varpi": TWO_PI, "varpi2": TWO_PI, "phi_p": 1.0}

#: Percentiles of the summaries (DESIGN.md: 15.9 / 84.1 per cent points).
PERCENTILES = (15.9, 50.0, 84.1)


class FitError(ValueError):
    """The data cannot be fitted (too few points, no usable period range, no start, ...)."""


# --------------------------------------------------------------------------
# Posterior summaries
# --------------------------------------------------------------------------
def centre_circular(x, period):
    """Samples of a periodic quantity unwrapped around their circular mean (mean in [0, period)).

    Parameters
    ----------
    x : array_like
        Samples, in the unit of ``period``.
    period : float
        The period of the quantity (2 pi for angles [rad], 1 for phases).
    """
    ang = TWO_PI / period * np.asarray(x, dtype=float)
    mean = np.mod(np.arctan2(np.mean(np.sin(ang)), np.mean(np.cos(ang))), TWO_PI)
    return (mean + np.mod(ang - mean + np.pi, TWO_PI) - np.pi) * period / TWO_PI


def summarise(name, x):
    """Median and the 15.9 / 84.1 per cent points as (value, err_minus, err_plus).

    Periodic parameters (:data:`CIRCULAR`) are unwrapped around their circular
    mean first and the median is reported inside one period.
    """
    x = np.asarray(x, dtype=float).ravel()
    if name in CIRCULAR:
        x = centre_circular(x, CIRCULAR[name])
    lo, med, hi = np.percentile(x, PERCENTILES)
    if name in CIRCULAR:
        shift = np.mod(med, CIRCULAR[name]) - med
        lo, med, hi = lo + shift, med + shift, hi + shift
    return float(med), float(med - lo), float(hi - med)


def summarise_chains(chains, names, columns=()):
    """``<name>``, ``<name>_err_minus``, ``<name>_err_plus`` of every parameter in ``names``.

    Parameters
    ----------
    chains : numpy.ndarray, shape (n_chains, n_steps, len(names))
        Physical chains.
    names : sequence of str
        Their names (last axis).
    columns : sequence of str, optional
        Further columns the summary must have; those not in ``names`` are NaN.

    Returns
    -------
    dict
    """
    out = {}
    for k, name in enumerate(names):
        v, lo, hi = summarise(name, chains[:, :, k])
        out[name], out[name + "_err_minus"], out[name + "_err_plus"] = v, lo, hi
    for name in columns:
        for key in (name, name + "_err_minus", name + "_err_plus"):
            out.setdefault(key, np.nan)
    return out


@dataclass
class FitResult:
    """Outcome of :func:`phasemod.fitting.fit_orbit`.

    Attributes
    ----------
    target : str
        Target id.
    summary : dict
        ``<col>``, ``<col>_err_minus``, ``<col>_err_plus`` for every
        :data:`SUMMARY_COLUMNS` entry (units as DESIGN.md: porb [d], asini [s],
        varpi [rad], phi_p [0, 1), t_p [BJD - 2400000], gradient [s/d], tau0
        [s], jitter [s], mass_function [Msun], k1 [km/s], m2_min [Msun],
        error_scale: the factor k of the delay errors, 1 when not fitted).
    t_ref : float
        Reference time [d] of phi_p and of the gradient term.
    chains : numpy.ndarray, shape (n_chains, n_steps, len(PHYSICAL))
        Posterior samples of the reported parameters, per chain.
    names : tuple of str
        :data:`PHYSICAL`, the last axis of ``chains``.
    sampler : phasemod.fitting.mcmc.SamplerResult
        The raw sampler output (sampling parameters) and its diagnostics.
    converged : bool
        R-hat < target and ESS >= target for every sampled and reported parameter.
    rhat_max, ess_min : float
        Worst R-hat and smallest ESS over those parameters.
    rhat, ess : dict
        Per reported parameter.
    acceptance : numpy.ndarray
        Production acceptance rate of each chain.
    flags : dict
        ``p_longer_than_data``, ``prior_limited`` (list), ``period_ambiguous``,
        ``period_alternatives`` (list of periods [d]), ``errors_underestimated``,
        ``porb_fixed``, ``binned``, ``jitter_fitted``.
    fit_stats : dict
        ``chi2`` (formal errors) and ``chi2_red`` at the best sample, ``n_data``,
        ``n_par``, ``p_value``.
    start : dict
        The analytic (PM2) start, the least-squares solution and the period search.
    settings : dict
        Every option of the fit.
    data : DelayData or None
        The delays that were fitted (star 1's; None for an RV-only fit).
    message : str
        The sampler's convergence message plus any warnings.
    seconds : float
        Wall-clock time of the fit [s].
    """

    target: str
    summary: dict
    t_ref: float
    chains: np.ndarray
    names: tuple
    sampler: mcmc.SamplerResult
    converged: bool
    rhat_max: float
    ess_min: float
    rhat: dict
    ess: dict
    acceptance: np.ndarray
    flags: dict
    fit_stats: dict
    start: dict
    settings: dict
    data: DelayData
    message: str = ""
    seconds: float = 0.0

    def samples(self, name) -> np.ndarray:
        """All chains pooled for one reported parameter."""
        return self.chains[:, :, self.names.index(name)].ravel()

    def row(self) -> dict:
        """One catalogue row (DESIGN.md candidates columns plus fit diagnostics)."""
        out = {"target": self.target}
        out.update(self.summary)
        out.update(
            t_ref=self.t_ref,
            m1=self.settings["m1"],
            rhat_max=self.rhat_max,
            ess_min=self.ess_min,
            converged=self.converged,
            acceptance=float(np.mean(self.acceptance)),
            n_segments=int(self.data.n) if self.data is not None else 0,
            segment_days=float(np.median(self.data.segment_length)) if self.data is not None else np.nan,
            chi2_red=self.fit_stats["chi2_red"],
            p_longer_than_data=self.flags["p_longer_than_data"],
            period_ambiguous=self.flags["period_ambiguous"],
            prior_limited=";".join(self.flags["prior_limited"]),
            errors_underestimated=self.flags["errors_underestimated"],
            jitter_fitted=self.flags["jitter_fitted"],
            fit_message=self.message,
        )
        return out


@dataclass
class JointFitResult(FitResult):
    """Outcome of :func:`phasemod.fitting.fit_joint`: a :class:`FitResult` (``data`` = star 1's delays or None) plus

    ``data2`` (star 2's delays or None), ``rv`` (:class:`~phasemod.fitting.likelihood.RVData` or None) and
    ``pulsators`` (1 or 2).
    """

    data2: DelayData | None = None
    rv: RVData | None = None
    pulsators: int = 1

    def row(self) -> dict:
        """The :class:`FitResult` row plus ``pulsators``, ``used_rv``, ``n_rv`` and ``n_segments2``."""
        out = super().row()
        out.update(pulsators=int(self.pulsators), used_rv=self.rv is not None,
                   n_rv=int(self.rv.n) if self.rv is not None else 0,
                   n_segments2=int(self.data2.n) if self.data2 is not None else 0)
        return out


def predicted_rv(result: FitResult, t, component=1, n_draws=400, seed=0):
    """RV curve implied by a fitted orbit, with its 68 per cent band (paper Sect 4, eq K1).

    Works for PM-only fits (:func:`phasemod.fitting.fit_orbit`) and joint fits alike: each of
    ``n_draws`` posterior samples gives ``v(t) = gamma - K g(t)`` (gamma = 0
    where no RVs were fitted), and the band is the 15.9 / 84.1 per cent
    points at every time.

    Parameters
    ----------
    result : FitResult or JointFitResult
    t : array_like
        Times [d] (BJD - 2400000).
    component : {1, 2}
        The star (2 needs ``asini2``: a PB2 or SB2 fit).
    n_draws : int, optional
        Posterior samples used.
    seed : int, optional
        Seeds the choice of samples.

    Returns
    -------
    median, lower, upper : numpy.ndarray
        RV [km/s] at ``t``.
    """
    t = np.asarray(t, dtype=float)
    names = list(result.names)
    flat = result.chains.reshape(-1, result.chains.shape[-1])
    rng = np.random.default_rng(seed)
    pick = rng.choice(flat.shape[0], size=min(int(n_draws), flat.shape[0]), replace=False)
    curves = np.empty((pick.size, t.size))
    for i, k in enumerate(pick):
        row = dict(zip(names, flat[k]))
        gamma = row.get("gamma", 0.0)
        gamma = 0.0 if not np.isfinite(gamma) else gamma
        a2 = row.get("asini2", np.nan)
        if component == 2 and not np.isfinite(a2):
            raise ValueError("predicted_rv: component 2 needs a fit with asini2 (PB2 or SB2)")
        curves[i] = rv_model(t, row["porb"], row["asini"], row["e"], row["varpi"], row["t_p"], gamma, component,
                             a2)
    lo, med, hi = np.percentile(curves, [15.9, 50.0, 84.1], axis=0)
    return med, lo, hi


# --------------------------------------------------------------------------
# Chains on disk
# --------------------------------------------------------------------------
def _write_npz(path, arrays):
    """``numpy.savez_compressed``, but every zip entry stamped :data:`ZIP_DATE_TIME` (byte-identical reruns).

    Entries are ``<name>.npy`` in the order given, deflated, in the ``.npy``
    format without pickles: :func:`numpy.load` reads the file as any ``.npz``.
    """
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_DATE_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16  # rw-r--r--, not the writer's umask
            zf.writestr(info, buf.getvalue())


def save_chains(result: FitResult, path) -> Path:
    """Write a fit's chains and context to a compressed ``.npz`` file.

    Contents: ``chains`` (n_chains, n_steps, n_par) of the reported
    parameters with their ``names``; ``sampled_chains``, ``sampled_names``,
    ``log_prob``; the fitted data (``time``, ``tau``, ``tau_err``,
    ``segment_length``); ``t_ref``, ``target``; and JSON strings ``summary``,
    ``settings``, ``flags``, ``diagnostics``.  Read it back with
    :func:`load_chains` or ``numpy.load``, or as an ArviZ ``InferenceData``
    with :func:`to_arviz`.

    The file holds no time stamp (every zip entry is dated
    :data:`ZIP_DATE_TIME`), so the same fit saved twice, at any time, gives
    the same bytes.

    Parameters
    ----------
    result : FitResult
    path : str or pathlib.Path
        Output file; ``.npz`` is appended if missing.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    diagnostics = {"rhat": result.rhat, "ess": result.ess, "rhat_max": result.rhat_max,
                   "ess_min": result.ess_min,
                   "converged": result.converged, "acceptance": result.acceptance.tolist(),
                   "message": result.message, "fit_stats": result.fit_stats,
                   "sampler_rhat": dict(zip(result.sampler.names, result.sampler.rhat.tolist())),
                   "pilot_acceptance": result.sampler.pilot_acceptance, "n_burn": result.sampler.n_burn}
    tmp = path.with_name(path.name + ".tmp.npz")
    _write_npz(tmp, dict(
        chains=result.chains.astype(np.float64),
        names=np.array(result.names),
        sampled_chains=result.sampler.chains,
        sampled_names=np.array(result.sampler.names),
        log_prob=result.sampler.log_prob,
        time=result.data.time if result.data is not None else np.zeros(0),
        tau=result.data.tau if result.data is not None else np.zeros(0),
        tau_err=result.data.tau_err if result.data is not None else np.zeros(0),
        segment_length=result.data.segment_length if result.data is not None else np.zeros(0),
        t_ref=np.float64(result.t_ref),
        target=np.array(result.target),
        summary=np.array(json.dumps(result.summary)),
        settings=np.array(json.dumps(result.settings, default=str)),
        flags=np.array(json.dumps(result.flags, default=str)),
        diagnostics=np.array(json.dumps(diagnostics, default=float)),
    ))
    tmp.replace(path)  # atomic: a reader never sees half a file
    return path


def load_chains(path) -> dict:
    """Read a :func:`save_chains` file: arrays as numpy, JSON fields as dicts."""
    with np.load(path, allow_pickle=False) as f:
        out = {k: f[k] for k in f.files}
    for k in ("summary", "settings", "flags", "diagnostics"):
        out[k] = json.loads(str(out[k]))
    out["target"] = str(out["target"])
    out["t_ref"] = float(out["t_ref"])
    out["names"] = [str(n) for n in out["names"]]
    out["sampled_names"] = [str(n) for n in out["sampled_names"]]
    return out


def to_arviz(source):
    """A fit's chains as an ArviZ ``InferenceData`` (``arviz.from_dict``; ArviZ >= 1: its ``DataTree``).

    ArviZ is optional: it is imported here, on first use, and only this
    function needs it (``pip install arviz``; it is in the ``test`` extra).

    Groups: ``posterior`` holds every reported parameter (``porb``, ``asini``,
    ``e``, ... with dimensions chain x draw) and every sampled one under its
    own name (``ln_porb``, ``sqrt_e_cos_w``, ...); ``sample_stats`` holds
    ``lp``, the log posterior of each draw; ``observed_data`` the fitted
    delays (``time`` [d], ``tau``, ``tau_err`` [s]); ``attrs`` the target,
    t_ref and the JSON summary, settings, flags and diagnostics.

    Parameters
    ----------
    source : FitResult, dict or path
        A fit, a :func:`load_chains` dict, or a :func:`save_chains` file.

    Returns
    -------
    arviz.InferenceData (or xarray.DataTree with ArviZ >= 1)

    Raises
    ------
    ImportError
        ArviZ is not installed.
    """
    import arviz  # optional dependency, heavy to import (seconds): only this function needs it

    if isinstance(source, FitResult):
        d = {"chains": source.chains, "names": list(source.names), "sampled_chains": source.sampler.chains,
             "sampled_names": list(source.sampler.names), "log_prob": source.sampler.log_prob,
             "target": source.target, "t_ref": source.t_ref,
             "time": source.data.time if source.data is not None else np.zeros(0),
             "tau": source.data.tau if source.data is not None else np.zeros(0),
             "tau_err": source.data.tau_err if source.data is not None else np.zeros(0),
             "summary": source.summary, "settings": source.settings, "flags": source.flags,
             "diagnostics": {"rhat": source.rhat, "ess": source.ess, "converged": source.converged}}
    elif isinstance(source, dict):
        d = source
    else:
        d = load_chains(source)
    posterior = {name: np.asarray(d["chains"][:, :, k]) for k, name in enumerate(d["names"])}
    for k, name in enumerate(d["sampled_names"]):
        posterior.setdefault(name, np.asarray(d["sampled_chains"][:, :, k]))
    groups = {"posterior": posterior, "sample_stats": {"lp": np.asarray(d["log_prob"])},
              "observed_data": {"time": np.asarray(d["time"]), "tau": np.asarray(d["tau"]),
                                "tau_err": np.asarray(d["tau_err"])}}
    attrs = {"target": str(d["target"]), "t_ref": float(d["t_ref"]), "inference_library": "phasemod"}
    for key in ("summary", "settings", "flags", "diagnostics"):
        attrs[key] = json.dumps(d[key], default=str)
    dims = {"time": ["segment"], "tau": ["segment"], "tau_err": ["segment"]}
    if int(str(arviz.__version__).split(".")[0]) >= 1:  # ArviZ 1: one dict of groups
        return arviz.from_dict(groups, dims=dims, attrs=attrs)
    return arviz.from_dict(**groups, dims=dims, attrs=attrs)
