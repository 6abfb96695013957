"""The targets table: read once, checked once, and the per-target values the stages need.

Columns (README "Targets table"): ``target`` (unique id), ``source``
(``simulate``, ``file`` or ``mast``), ``path``, ``kic``, ``rv_path``,
``rv2_path``, ``m1`` [Msun], ``pulsators`` and the simulator's columns.
The workflow (``rules/common.smk``) and every script read it with
:func:`read_targets`, so every stage sees the same rows in the same batches.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "TargetsError",
    "read_targets",
    "batch_slice",
    "n_batches",
    "primary_masses",
    "rv_paths",
    "batch_rv_files",
    "observed_pulsators",
]


class TargetsError(ValueError):
    """A targets table that the survey cannot run (missing ``target`` column, duplicate ids)."""


def read_targets(path) -> pd.DataFrame:
    """The targets table at ``path`` (CSV; ``target`` read as text).

    Raises
    ------
    TargetsError
        No ``target`` column, or duplicate target ids.
    """
    table = pd.read_csv(path, dtype={"target": str}, comment="#")
    if "target" not in table:
        raise TargetsError(f"targets table {path}: no `target` column (columns: {list(table.columns)})")
    dup = table["target"].duplicated()
    if dup.any():
        raise TargetsError(f"targets table {path}: duplicate target ids {sorted(table.loc[dup, 'target'])}")
    return table


def n_batches(targets: pd.DataFrame, batch_size: int) -> int:
    """Number of workflow batches of ``batch_size`` targets (at least one)."""
    return max(1, -(-len(targets) // int(batch_size)))


def batch_slice(targets: pd.DataFrame, batch: str, batch_size: int) -> pd.DataFrame:
    """Rows of the targets table that belong to batch number ``batch`` ("0003" -> rows 30-39 for size 10)."""
    k = int(batch)
    return targets.iloc[k * batch_size : (k + 1) * batch_size]


def primary_masses(targets: pd.DataFrame, default: float) -> dict:
    """``{target: m1 [Msun]}``: the table's ``m1`` where given and finite, else ``default``."""
    given = pd.to_numeric(targets["m1"], errors="coerce") if "m1" in targets else pd.Series(np.nan, targets.index)
    return {t: float(m) if np.isfinite(m) else float(default) for t, m in zip(targets["target"], given)}


def _path(value):
    return str(value).strip() if isinstance(value, (str, Path)) and str(value).strip() else None


def rv_paths(targets: pd.DataFrame) -> dict:
    """``{target: {"rv_path": path or None, "rv2_path": path or None}}`` (RV files switch on the joint fits)."""
    cols = [c for c in ("rv_path", "rv2_path") if c in targets]
    return {row["target"]: {c: _path(row.get(c)) if c in cols else None for c in ("rv_path", "rv2_path")}
            for row in targets.to_dict("records")}


def batch_rv_files(targets: pd.DataFrame, batch: str, batch_size: int) -> list:
    """Existing RV files of one workflow batch's targets.

    The fit rule lists them as inputs, so a changed RV file reruns the fit.
    Missing files are left out: they fail their own target with a clear
    reason in the fit stage instead of stopping the workflow.
    """
    files = set()
    for paths in rv_paths(batch_slice(targets, batch, batch_size)).values():
        files.update(p for p in paths.values() if p and Path(p).is_file())
    return sorted(files)


def observed_pulsators(targets: pd.DataFrame) -> dict:
    """``{target: 1 or 2}`` from a ``pulsators`` column, for observed stars only.

    A ``simulate`` row's ``pulsators`` is the hare's truth: the hound must find
    a PB2 by itself, so simulated rows are left out.
    """
    if "pulsators" not in targets:
        return {}
    observed = targets[targets["source"] != "simulate"] if "source" in targets else targets
    values = pd.to_numeric(observed["pulsators"], errors="coerce")
    return {t: int(v) for t, v in zip(observed["target"], values) if np.isfinite(v)}
