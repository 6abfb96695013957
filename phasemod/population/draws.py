"""Posterior draws of each candidate's orbit and companion mass.

A candidate's (P, a1 sin i / c, e, and q for a PB2) come from its MCMC
chains where its chain file exists (``{results}/chains/{batch}/{target}.npz``,
:func:`phasemod.fitting.load_chains`), else from the catalogue's posterior
median and 15.9 / 84.1 per cent points, as a split normal (a normal of
width ``_err_minus`` below the median and ``_err_plus`` above it; physical
bounds enforced).  f(M) follows from each (P, a1 sin i / c)
(:func:`phasemod.orbit.mass_function`).

m2: for a PB2 with a measured q, m2 = q m1.  For a single-lined binary the
inclination is unknown: each draw takes ``n_incl`` isotropic inclinations,
solves f(M) for m2 at each, and keeps one in proportion to
:func:`phasemod.population.geometry.inclination_weights` (the m2 prior over
the Jacobian), which makes it a draw of m2 given the orbit.

Every draw comes from :func:`phasemod.seeding.target_rng` (purpose
``"population"``), so reruns give the same tables.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from phasemod import orbit
from phasemod.fitting import load_chains
from phasemod.population.geometry import inclination_weights, m2_of_mass_function
from phasemod.seeding import target_rng

__all__ = ["DRAWN", "chain_files", "split_normal", "candidate_draws", "companion_masses", "draw_catalogue"]

#: Quantities drawn for each candidate (q only where measured: PB2 / SB2).
DRAWN = ("porb", "asini", "e", "q")


def chain_files(folders) -> dict:
    """``{target: path}`` of every chain file (``*.npz``) under the given folders (missing folders skipped)."""
    out = {}
    for folder in folders or ():
        folder = Path(folder)
        if folder.is_dir():
            for path in sorted(folder.rglob("*.npz")):
                out.setdefault(path.stem, path)
    return out


def split_normal(rng, median, err_minus, err_plus, n):
    """``n`` draws of a split normal: sigma ``err_minus`` below ``median``, ``err_plus`` above (NaN errors: 0)."""
    z = rng.standard_normal(n)
    lo = 0.0 if not np.isfinite(err_minus) else abs(err_minus)
    hi = 0.0 if not np.isfinite(err_plus) else abs(err_plus)
    return median + z * np.where(z < 0, lo, hi)


def _bounded(name, x):
    if name in ("porb", "asini", "q"):
        return np.abs(x)  # reflect at 0
    if name == "e":
        return np.clip(np.abs(x), 0.0, 0.999)
    return x


def candidate_draws(row: dict, n: int, rng, chain_path=None) -> tuple[dict, str]:
    """Posterior draws of one candidate's P [d], a1 sin i / c [s], e and q.

    Parameters
    ----------
    row : dict
        The candidate's catalogue row.
    n : int
        Draws.
    rng : numpy.random.Generator
    chain_path : path, optional
        Its chain file; used when it holds P and a1 sin i / c.

    Returns
    -------
    draws : dict
        ``{name: array of n}`` for :data:`DRAWN` (q NaN where not measured).
    source : str
        ``"chains"`` or ``"quantiles"``.
    """
    if chain_path is not None:
        try:
            ch = load_chains(chain_path)
        except (OSError, ValueError, KeyError):
            ch = None
        if ch is not None and {"porb", "asini"} <= set(ch["names"]):
            flat = ch["chains"].reshape(-1, ch["chains"].shape[-1])
            pick = rng.integers(0, flat.shape[0], n)
            out = {}
            for name in DRAWN:
                if name in ch["names"]:
                    out[name] = flat[pick, ch["names"].index(name)].astype(float)
                else:
                    out[name] = np.full(n, np.nan) if name == "q" else np.full(n, float(row.get(name, np.nan)))
            return out, "chains"
    out = {}
    for name in DRAWN:
        med = float(row.get(name, np.nan)) if row.get(name) is not None else np.nan
        if not np.isfinite(med):
            out[name] = np.full(n, np.nan)
            continue
        x = split_normal(rng, med, float(row.get(f"{name}_err_minus", np.nan) or 0.0),
                         float(row.get(f"{name}_err_plus", np.nan) or 0.0), n)
        out[name] = _bounded(name, x)
    return out, "quantiles"


def companion_masses(porb, asini, q, m1, rng, prior="log_uniform", n_incl=64, support=None):
    """One m2 [Msun] per draw: q m1 where q is measured, else from f(M) at an isotropic inclination.

    Parameters
    ----------
    porb, asini, q : numpy.ndarray
        Draws of P [d], a1 sin i / c [s] and q (NaN: not measured).
    m1 : float
        Pulsator mass [Msun].
    rng : numpy.random.Generator
    prior : {"log_uniform", "uniform"}
        Prior of m2 (:func:`phasemod.population.geometry.inclination_weights`).
    n_incl : int
        Inclinations tried per draw.
    support : tuple of float, optional
        ``(lo, hi)`` [Msun]: the prior's range; inclinations giving an m2
        outside it get no weight (unless every one of a draw's does).

    Returns
    -------
    m2 : numpy.ndarray
        Companion mass of each draw.
    sin_i : numpy.ndarray
        The inclination's sine of each draw (NaN where q gave m2).
    """
    n = len(porb)
    fm = orbit.mass_function(porb, asini)
    cos_i = rng.uniform(0.0, 1.0, (n, n_incl))
    m2_try = m2_of_mass_function(fm[:, None], m1, cos_i)
    w = inclination_weights(m2_try, m1, prior)
    if support is not None:
        inside = (m2_try >= support[0]) & (m2_try <= support[1])
        w = np.where(inside.any(axis=1, keepdims=True), np.where(inside, w, 0.0), w)
    w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
    u = rng.uniform(0.0, 1.0, n)
    pick = np.minimum((np.cumsum(w, axis=1) < u[:, None]).sum(axis=1), n_incl - 1)
    rows = np.arange(n)
    m2 = m2_try[rows, pick]
    sin_i = np.sqrt(1.0 - cos_i[rows, pick] ** 2)
    measured = np.isfinite(q) & (q > 0)
    m2 = np.where(measured, q * m1, m2)
    sin_i = np.where(measured, np.nan, sin_i)
    return m2, sin_i


def draw_catalogue(candidates: pd.DataFrame, m1: dict, n: int, seed: int = 0, chains=None,
                   prior="log_uniform", default_m1: float = 1.8, support=None) -> tuple[pd.DataFrame, dict]:
    """Draws of every candidate: a long table of ``n`` rows per candidate.

    Parameters
    ----------
    candidates : pandas.DataFrame
        ``candidates.parquet`` rows to draw (one per target).
    m1 : dict
        ``{target: m1 [Msun]}``; a missing or NaN value takes the candidate
        row's ``m1``, then ``default_m1``.
    n : int
        Draws per candidate.
    seed : int
        The survey seed (draws seeded by seed and target).
    chains : dict, optional
        ``{target: chain file}`` (:func:`chain_files`).
    prior : {"log_uniform", "uniform"}
    default_m1 : float
    support : tuple of float, optional
        The m2 prior's range [Msun] (:func:`companion_masses`).

    Returns
    -------
    draws : pandas.DataFrame
        ``target``, ``draw``, ``porb``, ``asini``, ``e``, ``q``,
        ``mass_function``, ``m1``, ``m2``, ``sin_i``.
    sources : dict
        ``{target: "chains" or "quantiles"}``.
    """
    frames, sources = [], {}
    for row in candidates.to_dict("records"):
        target = row["target"]
        rng = target_rng(seed, target, "population")
        mass = m1.get(target, np.nan)
        if not np.isfinite(mass if mass is not None else np.nan):
            mass = row.get("m1", np.nan)
        if mass is None or not np.isfinite(mass) or mass <= 0:
            mass = default_m1
        d, sources[target] = candidate_draws(row, n, rng, (chains or {}).get(target))
        m2, sin_i = companion_masses(d["porb"], d["asini"], d["q"], mass, rng, prior, support=support)
        frames.append(pd.DataFrame({"target": target, "draw": np.arange(n), **d,
                                    "mass_function": orbit.mass_function(d["porb"], d["asini"]),
                                    "m1": float(mass), "m2": m2, "sin_i": sin_i}))
    if not frames:
        cols = ["target", "draw", *DRAWN, "mass_function", "m1", "m2", "sin_i"]
        return pd.DataFrame({c: pd.Series(dtype=str if c == "target" else float) for c in cols}), sources
    return pd.concat(frames, ignore_index=True), sources
