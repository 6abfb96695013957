"""Completeness by injection and recovery into a target's own time delays.

Orbits drawn over a grid of (P, a1 sin i / c) cells, with eccentricities and
angles from configurable distributions, are added to the target's measured
weighted-mean delays as segment averages (paper eq 12, via
:func:`phasemod.orbit.time_delay_series` with the segment length); each
injected curve then goes through the detection search of
:mod:`phasemod.detection.search` (the same null model, prewhitened spurious
frequencies, thresholds and noise estimate, vectorised over all injections
at once).  Since an orbit delays every mode equally, adding it to the mean
curve is the same as adding it to every mode; the mode-consistency check is
therefore not repeated (an injected orbit passes it).

An injection counts as *recovered* when

* its highest peak passes the S/N threshold and the target's own spectrum
  at that frequency did not (so a pre-existing peak is never credited to
  the injection), or
* the curvature test passes and did not on the target's own delays.

Both routes count: a ``binary`` or a ``long_period_candidate`` would be
reported.  The recovered fraction per cell is the completeness; the
a1 sin i / c where it crosses 50 per cent (:func:`completeness_contour`) is
an empirical detection limit next to the analytic one of
:mod:`phasemod.detection.limits`.

Every draw comes from :func:`phasemod.seeding.target_rng` (purpose
``"completeness"``), so reruns reproduce the tables.
"""

from __future__ import annotations

import copy
import time as _time
from dataclasses import asdict, dataclass, field, fields

import numpy as np
import pandas as pd
from scipy import special

from phasemod import orbit
from phasemod.config import defaults
from phasemod.detection.classification import classify, spurious_list
from phasemod.detection.config import DetectConfig
from phasemod.detection.search import DelaySearch, mean_delays, segment_length_of
from phasemod.seeding import target_rng

__all__ = [
    "COMPLETENESS_COLUMNS",
    "CompletenessConfig",
    "draw_values",
    "draw_injections",
    "injection_curves",
    "harmonics_needed",
    "harmonics_counts",
    "fourier_coefficient_table",
    "inject_and_recover",
    "completeness_contour",
]

#: Column metadata {column: (unit, description)} of completeness.parquet (one row per cell).
COMPLETENESS_COLUMNS = {
    "target": ("", "target id"),
    "porb_lo": ("d", "lower edge of the period cell"),
    "porb_hi": ("d", "upper edge of the period cell"),
    "porb": ("d", "geometric centre of the period cell"),
    "asini_lo": ("s", "lower edge of the a1 sin i / c cell"),
    "asini_hi": ("s", "upper edge of the a1 sin i / c cell"),
    "asini": ("s", "geometric centre of the a1 sin i / c cell"),
    "n_injected": ("", "orbits injected in the cell"),
    "n_recovered": ("", "injections detected (peak or curvature)"),
    "n_peak": ("", "injections detected by the time-delay peak"),
    "n_curvature": ("", "injections detected by curvature only"),
    "fraction": ("", "recovered fraction (completeness)"),
    "fraction_err": ("", "binomial 1-sigma error of the fraction (Wilson, 68 per cent)"),
}

#: The schema's ``completeness`` section: the one place where these defaults are written.
_SCHEMA = defaults("completeness")



@dataclass(frozen=True)
class CompletenessConfig:
    """Settings of the injection-recovery test (the config's ``completeness`` section).

    The defaults are those of the config schema (``docs/config.md``).

    Attributes
    ----------
    porb_min, porb_max : float
        Period range [d] of the grid (log-spaced cells).
    n_porb : int
        Period cells.
    asini_min, asini_max : float or None
        a1 sin i / c range [s]; None scales it to the target: from
        ``asini_min_factor`` to ``asini_max_factor`` times the amplitude
        of a peak at the S/N threshold (snr_threshold x noise).
    asini_min_factor, asini_max_factor : float
    n_asini : int
        a1 sin i / c cells (log-spaced).
    n_per_cell : int
        Injections per cell.
    eccentricity, varpi, phi_p : dict
        Distributions (see :func:`draw_values`) of e, varpi [rad] and the
        periastron phase [0, 1) (t_p = t_first + phi_p P).
    harmonics_tol : float
        Relative size of the last harmonic kept in eq 12 (:func:`harmonics_needed`).
    """

    porb_min: float = field(default=_SCHEMA["porb_min"])
    porb_max: float = field(default=_SCHEMA["porb_max"])
    n_porb: int = field(default=_SCHEMA["n_porb"])
    asini_min: float | None = field(default=_SCHEMA["asini_min"])
    asini_max: float | None = field(default=_SCHEMA["asini_max"])
    asini_min_factor: float = field(default=_SCHEMA["asini_min_factor"])
    asini_max_factor: float = field(default=_SCHEMA["asini_max_factor"])
    n_asini: int = field(default=_SCHEMA["n_asini"])
    n_per_cell: int = field(default=_SCHEMA["n_per_cell"])
    # The distributions are dicts: each instance gets its own copy.
    eccentricity: dict = field(default_factory=lambda: copy.deepcopy(_SCHEMA["eccentricity"]))
    varpi: dict = field(default_factory=lambda: copy.deepcopy(_SCHEMA["varpi"]))
    phi_p: dict = field(default_factory=lambda: copy.deepcopy(_SCHEMA["phi_p"]))
    harmonics_tol: float = field(default=_SCHEMA["harmonics_tol"])

    @classmethod
    def from_mapping(cls, mapping=None, **overrides) -> CompletenessConfig:
        """Build from a config dict; unknown keys are an error."""
        values = dict(mapping or {})
        values.update(overrides)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"completeness config: unknown key(s) {unknown}; known: {sorted(known)}")
        cfg = cls(**values)
        if not (0 < cfg.porb_min < cfg.porb_max) or min(cfg.n_porb, cfg.n_asini, cfg.n_per_cell) < 1:
            raise ValueError("completeness config: need 0 < porb_min < porb_max and positive cell counts")
        return cfg

    @classmethod
    def from_any(cls, config=None) -> CompletenessConfig:
        """A CompletenessConfig from None (the defaults), a CompletenessConfig (itself) or a mapping."""
        if config is None:
            return cls()
        if isinstance(config, cls):
            return config
        return cls.from_mapping(config)

    def as_dict(self) -> dict:
        """The settings as a plain dict (the ``completeness`` section)."""
        return asdict(self)


def draw_values(rng, spec: dict, n: int) -> np.ndarray:
    """Draw ``n`` values from a distribution given as a dict.

    ``{"distribution": "uniform", "low": a, "high": b}``,
    ``{"distribution": "loguniform", "low": a, "high": b}``,
    ``{"distribution": "beta", "a": a, "b": b}`` (e.g. Kipping 2013's
    a = 0.867, b = 3.03 for eccentricities), or
    ``{"distribution": "fixed", "value": v}``.
    """
    kind = str(spec.get("distribution", "")).lower()
    if kind == "uniform":
        return rng.uniform(float(spec["low"]), float(spec["high"]), n)
    if kind == "loguniform":
        return np.exp(rng.uniform(np.log(float(spec["low"])), np.log(float(spec["high"])), n))
    if kind == "beta":
        return rng.beta(float(spec["a"]), float(spec["b"]), n)
    if kind == "fixed":
        return np.full(n, float(spec["value"]))
    raise ValueError(f"draw_values: unknown distribution {spec!r} (uniform, loguniform, beta or fixed)")


def draw_injections(rng, porb_edges, asini_edges, n_per_cell, eccentricity, varpi, phi_p) -> pd.DataFrame:
    """Orbits to inject: ``n_per_cell`` per (P, a1 sin i / c) cell, log-uniform inside each cell.

    Returns
    -------
    pandas.DataFrame
        ``i_porb``, ``i_asini`` (cell indices), ``porb`` [d], ``asini`` [s],
        ``e``, ``varpi`` [rad], ``phi_p``.
    """
    porb_edges, asini_edges = np.asarray(porb_edges, float), np.asarray(asini_edges, float)
    ip, ia = np.meshgrid(np.arange(porb_edges.size - 1), np.arange(asini_edges.size - 1), indexing="ij")
    ip = np.repeat(ip.ravel(), n_per_cell)
    ia = np.repeat(ia.ravel(), n_per_cell)
    n = ip.size
    lp = np.log(porb_edges)
    la = np.log(asini_edges)
    e = np.clip(draw_values(rng, eccentricity, n), 0.0, 0.99)
    return pd.DataFrame(
        {
            "i_porb": ip,
            "i_asini": ia,
            "porb": np.exp(lp[ip] + rng.random(n) * (lp[ip + 1] - lp[ip])),
            "asini": np.exp(la[ia] + rng.random(n) * (la[ia + 1] - la[ia])),
            "e": e,
            "varpi": np.mod(draw_values(rng, varpi, n), 2.0 * np.pi),
            "phi_p": np.mod(draw_values(rng, phi_p, n), 1.0),
        }
    )


def harmonics_needed(e, tol=1e-4, n_min=3, n_max=150) -> int:
    """Harmonics of eq 8 needed for eccentricity ``e``: the amplitudes fall off about as rho^n.

    ``rho = e exp(sqrt(1 - e^2)) / (1 + sqrt(1 - e^2))``, the asymptotic ratio
    of successive Bessel terms J_n(n e); keep n until rho^n < tol.
    """
    e = float(e)
    if e <= 1e-6:
        return n_min
    s = np.sqrt(1.0 - e * e)
    rho = e * np.exp(s) / (1.0 + s)
    return int(np.clip(np.ceil(np.log(tol) / np.log(rho)), n_min, n_max))


def harmonics_counts(e, tol=1e-4, n_min=3, n_max=150) -> np.ndarray:
    """:func:`harmonics_needed` of every eccentricity of an array at once (integers, same shape)."""
    e = np.asarray(e, dtype=float)
    s = np.sqrt(1.0 - e * e)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = e * np.exp(s) / (1.0 + s)
        n = np.ceil(np.log(tol) / np.log(rho))
    n = np.clip(np.where(e <= 1e-6, n_min, n), n_min, n_max)
    return n.astype(int)


def fourier_coefficient_table(e, varpi, n_max) -> tuple:
    """:func:`phasemod.orbit.fourier_coefficients` of many orbits at once, shape (B, N).

    Row ``b`` holds the ``xi_n`` and ``vartheta_n`` of eqs 9-10 for
    ``n = 1 .. n_max[b]`` (the same ufuncs on the same numbers, so equal to
    the one-orbit function), and zeros beyond ``n_max[b]``.

    Parameters
    ----------
    e, varpi : array_like, shape (B,)
        Eccentricities (0 <= e < 1) and arguments of periastron [rad].
    n_max : array_like of int, shape (B,)
        Harmonics kept per orbit.

    Returns
    -------
    xi, vartheta : numpy.ndarray, shape (B, max(n_max))
    """
    e = np.asarray(e, dtype=float)[:, None]
    varpi = np.asarray(varpi, dtype=float)[:, None]
    n_max = np.asarray(n_max, dtype=int)
    if np.any((e < 0.0) | (e >= 1.0)):
        raise ValueError("eccentricity must satisfy 0 <= e < 1")
    n = np.arange(1, int(n_max.max(initial=1)) + 1, dtype=float)[None, :]
    keep = n <= n_max[:, None]
    nk = np.broadcast_to(n, keep.shape)[keep]  # only the harmonics kept: Bessel functions are the cost
    ek = np.broadcast_to(e, keep.shape)[keep]
    vk = np.broadcast_to(varpi, keep.shape)[keep]
    x = nk * ek
    # J_n' from J_(n-1) and J_n (J_n' = J_(n-1) - (n/x) J_n): two Bessel functions per harmonic
    # instead of scipy's three, equal to rounding; e -> 0 as in the one-orbit function.
    tiny = ek <= 1e-8
    jn = special.jv(nk, x)
    jn_prime = np.empty_like(x)
    big = ~tiny
    jn_prime[big] = special.jv(nk[big] - 1.0, x[big]) - (nk[big] / x[big]) * jn[big]
    jn_prime[tiny] = special.jvp(nk[tiny], x[tiny])
    # Limit e -> 0: J_n(ne)/e -> n/2 for n = 1, 0 otherwise.
    jn_over_e = np.where(nk == 1, 0.5, 0.0)
    jn_over_e[big] = jn[big] / ek[big]
    cos_part = (2.0 / nk) * np.sqrt(1.0 - ek * ek) * jn_over_e * np.cos(vk)
    sin_part = (2.0 / nk) * jn_prime * np.sin(vk)
    xi = np.zeros(keep.shape)
    vartheta = np.zeros(keep.shape)
    xi[keep] = np.hypot(cos_part, sin_part)
    vartheta[keep] = np.mod(np.arctan2(sin_part, cos_part), 2.0 * np.pi)
    return xi, vartheta


def injection_curves(time, injections: pd.DataFrame, segment_length, harmonics_tol=1e-4) -> np.ndarray:
    """Segment-averaged delays [s] of the injected orbits at the segment times, shape (N, B).

    Each column is :func:`phasemod.orbit.time_delay_series` (eq 12) with
    ``segment_length``, t_p = time[0] + phi_p P, :func:`harmonics_needed`
    harmonics and the orbit-mean delay included (the null model's offset
    absorbs it anyway), for all orbits at once: the coefficients of every
    orbit in one table (:func:`fourier_coefficient_table`) and the series
    ``sum_n xi_n sinc(n Delta t / P) sin(n l + vartheta_n)`` as the imaginary
    part of a polynomial in ``exp(i l)`` (Horner's rule), which equals the
    one-orbit sum to rounding (1e-13 s for 100-s orbits) at a fraction of
    its cost.
    """
    t = np.asarray(time, dtype=float)
    if not len(injections):
        return np.empty((t.size, 0))
    porb = injections["porb"].to_numpy(dtype=float)
    asini = injections["asini"].to_numpy(dtype=float)
    ecc = injections["e"].to_numpy(dtype=float)
    varpi = injections["varpi"].to_numpy(dtype=float)
    tp = t[0] + injections["phi_p"].to_numpy(dtype=float) * porb
    counts = harmonics_counts(ecc, harmonics_tol)
    xi, vartheta = fourier_coefficient_table(ecc, varpi, counts)
    n = np.arange(1, xi.shape[1] + 1, dtype=float)
    if segment_length:
        xi = xi * np.sinc(n[None, :] * segment_length / porb[:, None])  # numpy's sinc is sin(pi x)/(pi x)
    # Orbits by number of harmonics, most first: Horner's step k then runs over a leading block.
    order = np.argsort(-counts, kind="stable")
    coef = (xi * np.exp(1j * vartheta))[order]  # (B, N)
    z = np.exp(1j * orbit.mean_anomaly(t[None, :], porb[order, None], tp[order, None]))  # (B, T)
    active = np.searchsorted(-counts[order], -np.arange(1, xi.shape[1] + 1), side="right")  # orbits with >= n
    acc = np.zeros(z.shape, dtype=complex)
    for k in range(coef.shape[1] - 1, -1, -1):
        m = active[k]
        acc[:m] *= z[:m]
        acc[:m] += coef[:m, k, None]
    acc *= z  # the series starts at n = 1
    tau = np.empty((len(order), t.size))
    tau[order] = -asini[order, None] * acc.imag + orbit.time_delay_mean(asini, ecc, varpi)[order, None]
    return tau.T


def _wilson(k, n, z=1.0):
    k, n = np.asarray(k, float), np.asarray(n, float)
    p = np.where(n > 0, k / np.maximum(n, 1), np.nan)
    denom = 1.0 + z * z / n
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return half


def inject_and_recover(
    delays: pd.DataFrame,
    config=None,
    detect_config=None,
    detection: dict | None = None,
    seed: int = 0,
    target: str = "",
    segment_length=None,
    return_injections: bool = False,
    chunk: int = 600,
):
    """Completeness of one target by injection into its own weighted-mean delays.

    Parameters
    ----------
    delays : pandas.DataFrame
        The target's time-delay table (as for :func:`phasemod.detection.classification.classify`).
    config : CompletenessConfig or dict, optional
    detect_config : phasemod.detection.config.DetectConfig or dict, optional
        The detection settings (the same as for classification).
    detection : dict, optional
        The target's classify row (for its noise and spurious frequencies);
        computed if not given.
    seed : int
        Config seed; the draws use ``target_rng(seed, target, "completeness")``.
    target : str
    segment_length : float, optional
        Delta t [d]; from the table if not given.
    return_injections : bool
        Also return the table of every injection with its outcome.
    chunk : int
        Injections per vectorised batch (memory ~ chunk x frequencies x 24 bytes).

    Returns
    -------
    cells : pandas.DataFrame
        One row per cell, :data:`COMPLETENESS_COLUMNS`; empty for an
        unsuitable target.
    info : dict
        ``seconds`` (wall time), ``n_injections``, ``asini_reference`` [s]
        (the threshold amplitude the default grid is scaled to).
    injections : pandas.DataFrame
        Only with ``return_injections``: the drawn orbits plus ``snr``,
        ``peak_frequency``, ``recovered``, ``route`` (peak | curvature | none).
    """
    start = _time.perf_counter()
    cfg = CompletenessConfig.from_any(config)
    dcfg = DetectConfig.from_any(detect_config)
    if detection is None:
        detection = classify(delays, dcfg, target=target, segment_length=segment_length)
    dcfg = dcfg.for_target(detection)  # the target's own S/N threshold (red noise raises it)
    empty = pd.DataFrame({c: pd.Series(dtype=str if c == "target" else float) for c in COMPLETENESS_COLUMNS})
    if detection["status"] == "unsuitable":
        info = {"seconds": _time.perf_counter() - start, "n_injections": 0, "asini_reference": np.nan}
        return (empty, info, pd.DataFrame()) if return_injections else (empty, info)

    t, y, e = mean_delays(delays)
    seg = float(segment_length) if segment_length is not None else segment_length_of(delays)
    search = DelaySearch(t, e, seg, dcfg, prewhiten=spurious_list(detection))
    base = search.evaluate(y)
    base_amp = base["amp"][:, 0]
    base_curv = bool(base["curvature_detected"][0])
    reference = dcfg.snr_threshold * float(base["noise"][0])

    porb_edges = np.geomspace(cfg.porb_min, cfg.porb_max, cfg.n_porb + 1)
    amin = cfg.asini_min if cfg.asini_min is not None else cfg.asini_min_factor * reference
    amax = cfg.asini_max if cfg.asini_max is not None else cfg.asini_max_factor * reference
    if not 0 < amin < amax:
        raise ValueError(f"inject_and_recover: bad a1 sin i / c range {amin}-{amax} s for target {target!r}")
    asini_edges = np.geomspace(amin, amax, cfg.n_asini + 1)
    rng = target_rng(seed, target, "completeness")
    inj = draw_injections(
        rng, porb_edges, asini_edges, cfg.n_per_cell, cfg.eccentricity, cfg.varpi, cfg.phi_p
    )

    snr = np.empty(len(inj))
    fpk = np.empty(len(inj))
    peak_ok = np.empty(len(inj), dtype=bool)
    curv_ok = np.empty(len(inj), dtype=bool)
    df = search.freq[1] - search.freq[0] if search.freq.size > 1 else 1.0
    for lo in range(0, len(inj), chunk):
        part = inj.iloc[lo : lo + chunk]
        curves = y[:, None] + injection_curves(t, part, seg, cfg.harmonics_tol)
        out = search.evaluate(curves)
        idx = np.clip(
            np.rint((out["peak_frequency"] - search.freq[0]) / df).astype(int), 0, search.freq.size - 1
        )
        own = (
            base_amp[idx] >= dcfg.snr_threshold * out["noise"]
        )  # the target alone was already significant there
        sl = slice(lo, lo + len(part))
        snr[sl], fpk[sl] = out["snr"], out["peak_frequency"]
        peak_ok[sl] = out["peak_detected"] & ~own
        curv_ok[sl] = out["curvature_detected"] & (not base_curv)
    recovered = peak_ok | curv_ok
    inj = inj.assign(
        snr=snr,
        peak_frequency=fpk,
        recovered=recovered,
        route=np.where(peak_ok, "peak", np.where(curv_ok, "curvature", "none")),
    )

    n_a = asini_edges.size - 1
    cell = inj["i_porb"].to_numpy() * n_a + inj["i_asini"].to_numpy()
    n_cells = (porb_edges.size - 1) * n_a

    def count(mask=None):
        return np.bincount(
            cell, weights=None if mask is None else mask.astype(float), minlength=n_cells
        ).astype(np.int64)

    ip, ia = np.divmod(np.arange(n_cells), n_a)
    cells = pd.DataFrame(
        {
            "target": str(target),
            "porb_lo": porb_edges[ip],
            "porb_hi": porb_edges[ip + 1],
            "porb": np.sqrt(porb_edges[ip] * porb_edges[ip + 1]),
            "asini_lo": asini_edges[ia],
            "asini_hi": asini_edges[ia + 1],
            "asini": np.sqrt(asini_edges[ia] * asini_edges[ia + 1]),
            "n_injected": count(),
            "n_recovered": count(recovered),
            "n_peak": count(peak_ok),
            "n_curvature": count(curv_ok & ~peak_ok),
        }
    )
    cells["fraction"] = cells["n_recovered"] / cells["n_injected"]
    cells["fraction_err"] = _wilson(cells["n_recovered"], cells["n_injected"])
    info = {
        "seconds": _time.perf_counter() - start,
        "n_injections": int(len(inj)),
        "asini_reference": reference,
    }
    if return_injections:
        return cells, info, inj.assign(target=str(target))
    return cells, info


def completeness_contour(cells: pd.DataFrame, level: float = 0.5) -> pd.DataFrame:
    """The a1 sin i / c [s] at which the completeness reaches ``level``, per period cell.

    The fractions of each period cell are made non-decreasing in
    a1 sin i / c (running maximum: more signal never hides an orbit, so dips
    are binomial noise) and the first crossing of ``level`` is interpolated
    linearly in log a1 sin i / c between cell centres.  NaN where the level
    is never reached, and also where the lowest cell already reaches it (the
    limit then lies below the grid: only an upper bound is known).

    Returns
    -------
    pandas.DataFrame
        ``target``, ``porb`` [d] (cell centre), ``asini`` [s].
    """
    rows = []
    for (target, porb), c in cells.groupby(["target", "porb"], sort=True):
        c = c.sort_values("asini")
        a = c["asini"].to_numpy()
        f = np.maximum.accumulate(c["fraction"].to_numpy())
        value = np.nan
        above = np.nonzero(f >= level)[0]
        if above.size and above[0] > 0:
            k = above[0]
            x0, x1 = np.log(a[k - 1]), np.log(a[k])
            value = float(np.exp(x0 + (level - f[k - 1]) / (f[k] - f[k - 1]) * (x1 - x0)))
        rows.append({"target": target, "porb": porb, "asini": value})
    return pd.DataFrame(rows, columns=["target", "porb", "asini"])
