"""The targets table: read once, checked once, and the per-target values the stages need.

Columns (README "Targets table"): ``target`` (unique id), ``source``
(``simulate``, ``file`` or ``mast``), ``path``, ``kic``, ``rv_path``,
``rv2_path``, ``time_format``, ``flux_type``, ``m1`` [Msun], ``pulsators``
and the simulator's columns.  The workflow (``rules/common.smk``) and every
script read it with :func:`read_targets`, so every stage sees the same rows
in the same batches.

The table is read as data: no comment character inside it (``HD#123`` is an
id, ``/data/run#2/lc.txt`` a path), no guessing of missing values (``NA``,
``None`` and ``null`` are ids like any other, an empty cell is empty), text
columns stay text and the numeric columns are parsed explicitly.  Only the
lines starting with ``#`` *before the header* are documentation and skipped.
"""

from __future__ import annotations

import dataclasses
import io
import re
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.simulate.lightcurve import StarSpec

__all__ = [
    "TargetsError",
    "TARGET_ID_PATTERN",
    "TEXT_COLUMNS",
    "NUMERIC_COLUMNS",
    "BOOLEAN_COLUMNS",
    "check_target_id",
    "read_targets",
    "batch_slice",
    "n_batches",
    "primary_masses",
    "rv_paths",
    "batch_rv_files",
    "observed_pulsators",
]

#: A target id: 1-100 letters, digits, ``_ . + -``; it names files (chains,
#: figures), so no path separator, no leading ``.`` or ``-`` (hidden files,
#: command-line options) and no ``..``.
TARGET_ID_PATTERN = re.compile(r"\A(?!.*\.\.)[A-Za-z0-9_+][A-Za-z0-9_.+-]{0,99}\Z")

#: Columns that are always text (paths, ids, names), never numbers or NaN.
TEXT_COLUMNS = ("target", "source", "path", "kic", "rv_path", "rv2_path", "time_format", "flux_type")


def _spec_columns(kinds):
    """StarSpec fields whose annotation is made of ``kinds`` (and None) only."""
    out = []
    for f in dataclasses.fields(StarSpec):
        parts = {p.strip() for p in str(f.type).split("|")} - {"None"}
        if parts and parts <= set(kinds):
            out.append(f.name)
    return tuple(out)


#: Numeric columns (parsed as numbers, empty = NaN): ``m1``, ``pulsators`` and
#: the simulator's numeric StarSpec fields.
NUMERIC_COLUMNS = tuple(dict.fromkeys(("m1", "pulsators") + _spec_columns({"float", "int"})))
#: True/false columns of the simulator (``gaps``): true/false, yes/no or 1/0.
BOOLEAN_COLUMNS = _spec_columns({"bool"})
_TRUE, _FALSE = {"true", "yes", "1"}, {"false", "no", "0"}


class TargetsError(ValueError):
    """A targets table that the survey cannot run (bad or duplicate ids, unreadable values)."""


def check_target_id(target) -> str:
    """``target`` if it is a valid target id (:data:`TARGET_ID_PATTERN`), else :class:`TargetsError`.

    Every stage that builds a file name from an id checks it here, also when
    called from Python with ids that never went through :func:`read_targets`.
    """
    if not isinstance(target, str) or not TARGET_ID_PATTERN.match(target):
        raise TargetsError(
            f"invalid target id {target!r}: ids name files, so they are 1-100 characters of letters, digits "
            "and _ . + -, not starting with . or - and without .."
        )
    return target


def _documentation_lines(text: str) -> int:
    """Number of leading lines that start with ``#`` (documentation above the header)."""
    n = 0
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        n += 1
    return n


def _parse_column(table, column, parse, what, path):
    """``parse`` applied to every cell of ``column``; a cell it refuses is a :class:`TargetsError` naming the row."""
    values = []
    for k, text in enumerate(table[column]):
        try:
            values.append(parse(text.strip()))
        except ValueError:
            raise TargetsError(f"targets table {path}, row {k + 1} (target {table['target'].iloc[k]!r}): "
                               f"`{column}` = {text!r} is not {what}") from None
    return values


def _number(text):
    if not text:
        return np.nan
    try:
        return int(text)
    except ValueError:
        return float(text)


def _boolean(text):
    if not text:
        return None
    if text.lower() in _TRUE | _FALSE:
        return text.lower() in _TRUE
    raise ValueError(text)


def read_targets(path) -> pd.DataFrame:
    """The targets table at ``path`` (CSV), read as data and checked.

    Leading lines starting with ``#`` (before the header) are documentation
    and skipped; nothing else is: a ``#`` anywhere else is part of its cell.
    Every cell is read as text (no NA guessing: an empty cell is ``""``,
    ``NA`` is the text ``NA``); :data:`NUMERIC_COLUMNS` are then parsed as
    numbers (empty = NaN) and :data:`BOOLEAN_COLUMNS` as true/false.

    Returns
    -------
    pandas.DataFrame
        One row per target, in the table's order.

    Raises
    ------
    TargetsError
        No ``target`` column; an invalid id (:func:`check_target_id`, the
        error names the line); duplicate ids, also ids that differ only in
        upper/lower case (their files would collide on a case-insensitive
        file system); a numeric or boolean cell that is not one.
    """
    text = Path(path).read_text(encoding="utf-8")
    skipped = _documentation_lines(text)
    body = "".join(text.splitlines(keepends=True)[skipped:])
    try:
        table = pd.read_csv(io.StringIO(body), dtype=str, keep_default_na=False, na_filter=False)
    except pd.errors.EmptyDataError:
        raise TargetsError(f"targets table {path}: no header line") from None
    if "target" not in table:
        raise TargetsError(f"targets table {path}: no `target` column (columns: {list(table.columns)})")
    for k, target in enumerate(table["target"]):
        try:
            check_target_id(target)
        except TargetsError as exc:
            raise TargetsError(f"targets table {path}, row {k + 1} (below the header): {exc}") from None
    dup = table["target"].duplicated()
    if dup.any():
        raise TargetsError(f"targets table {path}: duplicate target ids {sorted(table.loc[dup, 'target'])}")
    folded = table["target"].str.casefold()
    clash = folded.duplicated(keep=False)
    if clash.any():
        raise TargetsError(f"targets table {path}: target ids that differ only in case (their files would "
                           f"overwrite each other on a case-insensitive disk): {sorted(table.loc[clash, 'target'])}")
    for column in NUMERIC_COLUMNS:
        if column in table:
            # pandas picks int64 for whole numbers and float64 (NaN where empty) otherwise
            table[column] = pd.Series(_parse_column(table, column, _number, "a number", path), index=table.index)
    for column in BOOLEAN_COLUMNS:
        if column in table:
            table[column] = pd.Series(_parse_column(table, column, _boolean, "true/false, yes/no or 1/0", path),
                                      index=table.index, dtype=object)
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
