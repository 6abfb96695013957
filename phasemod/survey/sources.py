"""Where a target's light curve comes from: the targets table's ``source`` column.

``simulate`` rows are drawn by the simulator (the hare), ``file`` rows read
from disk, ``mast`` rows downloaded from the archive (cached) and read.
"""

from __future__ import annotations

import pandas as pd

from phasemod.io import read_lightcurve
from phasemod.io.mast import download_kepler_lightcurves
from phasemod.simulate.lightcurve import simulate_star

__all__ = ["SOURCES", "RV_COLUMNS", "load_target"]

SOURCES = ("simulate", "file", "mast")

RV_COLUMNS = ["component", "time", "rv", "rv_err"]

# Targets-table columns that are not the simulator's StarSpec fields.
_NOT_SPEC = ("target", "source", "path", "kic", "rv_path", "rv2_path")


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
        spec = {k: v for k, v in row.items() if k not in _NOT_SPEC}
        spec = {**config["simulate"]["defaults"], **spec}
        lc, truth = simulate_star(spec, seed=int(config["seed"]), target=str(row["target"]))
        rvs = [truth[f"rv{k}"].assign(component=k) for k in (1, 2) if truth.get(f"rv{k}") is not None]
        return lc, pd.concat(rvs, ignore_index=True)[RV_COLUMNS] if rvs else _no_rvs()
    # Per-target overrides of the text format detection (README "Targets table").
    formats = {k: row.get(k) for k in ("time_format", "flux_type") if isinstance(row.get(k), str) and row.get(k).strip()}
    if source == "file":
        return read_lightcurve(str(row["path"]), **config["ingest"], **formats), _no_rvs()
    if source == "mast":
        mast = dict(config["mast"])
        cache_dir = mast.pop("cache_dir")
        got = download_kepler_lightcurves(int(row["kic"]), cache_dir, **mast)
        return read_lightcurve(list(got.paths), **config["ingest"]), _no_rvs()
    raise ValueError(f"unknown source {source!r} (expected {', '.join(SOURCES)})")
