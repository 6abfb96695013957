"""Where a target's light curve comes from: the targets table's ``source`` column.

``simulate`` rows are drawn by the simulator (the hare), ``file`` rows read
from disk, ``mast`` rows downloaded from the archive (cached) and read.

A ``mast`` row names its star by ``kic`` (Kepler), ``tic`` (TESS; the
``sectors`` column, e.g. ``14-26``, says where to look) or both (Kepler +
TESS: one light curve of both missions).  A ``simulate`` row with a
``sectors`` column is a TESS hare (``tess_cadence``: seconds or ``ffi``;
``mission``: ``tess`` or ``kepler+tess``; ``tmag``: its noise from the TESS
magnitude).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.io import read_lightcurve
from phasemod.io.mast import download_kepler_lightcurves, download_tess_lightcurves, split_settings
from phasemod.simulate.lightcurve import simulate_star
from phasemod.simulate.tess import simulate_tess_star
from phasemod.survey.targets import BOOLEAN_COLUMNS, NUMERIC_COLUMNS, TEXT_COLUMNS, check_target_id

__all__ = ["SOURCES", "RV_COLUMNS", "load_target", "simulator_spec"]

SOURCES = ("simulate", "file", "mast")

RV_COLUMNS = ["component", "time", "rv", "rv_err"]


def _empty(value) -> bool:
    """An empty cell: None, NaN or blank text (never the text "NA" or "None")."""
    if value is None:
        return True
    if isinstance(value, str):
        return not value.strip()
    return isinstance(value, (float, np.floating)) and np.isnan(value)


def _typed(name, value):
    """A simulator column as a number or a bool where the StarSpec field is one (text from a CSV, or a number)."""
    if not isinstance(value, str):
        return value
    text = value.strip()
    if name in NUMERIC_COLUMNS:
        try:
            return int(text)
        except ValueError:
            return float(text)
    if name in BOOLEAN_COLUMNS and text.lower() in ("true", "yes", "1", "false", "no", "0"):
        return text.lower() in ("true", "yes", "1")
    return text


def simulator_spec(row: dict, defaults: dict | None = None) -> dict:
    """The simulator's parameters (:class:`phasemod.simulate.StarSpec` fields) of one ``simulate`` row.

    Columns of the other sources (``path``, ``kic``, ``time_format``,
    ``flux_type``, ...: :data:`phasemod.survey.targets.TEXT_COLUMNS`) are
    not the simulator's; empty cells are not given, so they take
    ``defaults`` (``simulate.defaults`` of the config) and then the
    simulator's own defaults.  Numbers given as text (a row that did not go
    through :func:`phasemod.survey.targets.read_targets`) become numbers.
    """
    given = {k: _typed(k, v) for k, v in row.items() if k not in TEXT_COLUMNS and not _empty(v)}
    return {**(defaults or {}), **given}


def _no_rvs() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=float) for c in RV_COLUMNS})


def load_target(row: dict, config: dict):
    """Canonical light curve of one targets-table row, and the RVs the simulator observed.

    Parameters
    ----------
    row : dict
        One row of the targets table.
    config : dict
        Complete survey settings (:func:`phasemod.config.settings`): ``seed``,
        ``simulate``, ``ingest`` and ``mast``.

    Returns
    -------
    lightcurve : pandas.DataFrame
    rvs : pandas.DataFrame
        The simulator's radial velocities of a ``simulate`` row with
        ``n_rv`` / ``n_rv2`` epochs (columns :data:`RV_COLUMNS`: component 1
        or 2, time [BJD - 2400000], rv and rv_err [km/s]); empty otherwise
        (observed RVs come from the ``rv_path`` files).
    """
    source = str(row.get("source", "")).strip()
    if source == "simulate":
        spec = simulator_spec(row, config["simulate"]["defaults"])
        target = check_target_id(row["target"])
        if not _empty(row.get("sectors")):
            mission = str(row.get("mission") or "tess").strip().lower()
            if mission not in ("tess", "kepler+tess"):
                raise ValueError(f"simulate row: `mission` must be tess or kepler+tess, got {mission!r}")
            tmag = None if _empty(row.get("tmag")) else float(row["tmag"])
            cadence = None if _empty(row.get("tess_cadence")) else row["tess_cadence"]
            lc, truth = simulate_tess_star(spec, str(row["sectors"]), cadence, with_kepler=mission == "kepler+tess",
                                           tmag=tmag, seed=int(config["seed"]), target=target)
        else:
            lc, truth = simulate_star(spec, seed=int(config["seed"]), target=target)
        rvs = [truth[f"rv{k}"].assign(component=k) for k in (1, 2) if truth.get(f"rv{k}") is not None]
        return lc, pd.concat(rvs, ignore_index=True)[RV_COLUMNS] if rvs else _no_rvs()
    # Per-target overrides of the text format detection (README "Targets table").
    formats = {k: row.get(k) for k in ("time_format", "flux_type") if isinstance(row.get(k), str) and row.get(k).strip()}
    if source == "file":
        return read_lightcurve(str(row["path"]), **config["ingest"], **formats), _no_rvs()
    if source == "mast":
        mast = dict(config["mast"])
        cache_dir = mast.pop("cache_dir")
        kepler_settings, tess_settings = split_settings(mast)
        paths = []
        if _empty(row.get("tic")) or not _empty(row.get("kic")):
            paths += download_kepler_lightcurves(_kic(row.get("kic")), cache_dir, **kepler_settings).paths
        if not _empty(row.get("tic")):
            if not _empty(row.get("sectors")):
                tess_settings["sectors"] = str(row["sectors"])
            paths += download_tess_lightcurves(str(row["tic"]), cache_dir, **tess_settings).paths
        return read_lightcurve(list(paths), **config["ingest"]), _no_rvs()
    raise ValueError(f"unknown source {source!r} (expected {', '.join(SOURCES)})")


def _kic(value) -> int:
    """The Kepler ID of a ``mast`` row: a whole number (``"9651065"``; ``9651065.0`` as pandas writes it)."""
    number = float(str(value).strip()) if not _empty(value) else np.nan
    if not (np.isfinite(number) and number.is_integer() and number > 0):
        raise ValueError(f"mast row: `kic` must be a positive whole number, got {value!r}")
    return int(number)
