"""The targets table: read once, checked once, and the per-target values the stages need.

Columns (README "Targets table"): ``target`` (unique id), ``source``
(``simulate``, ``file`` or ``mast``), ``path``, ``kic``, ``rv_path``,
``rv2_path``, ``time_format``, ``flux_type``, ``m1`` [Msun], ``pulsators``
and the simulator's columns.  The workflow (``rules/common.smk``) and every
script read it with :func:`read_targets`.

Batches are keyed by target id (:func:`batch_of`): a target's batch depends
on its id and on the number of batches (:func:`batch_count`, a power of two
that changes only when the survey doubles), never on its row, so adding,
removing or reordering rows leaves every other target where it was.  The
workflow writes each batch's rows to its own table
(:func:`write_batch_tables`), the only targets input of the batch's jobs.

The table is read as data: no comment character inside it (``HD#123`` is an
id, ``/data/run#2/lc.txt`` a path), no guessing of missing values (``NA``,
``None`` and ``null`` are ids like any other, an empty cell is empty), text
columns stay text and the numeric columns are parsed explicitly.  Only the
lines starting with ``#`` *before the header* are documentation and skipped.

Target ids follow one rule, :func:`phasemod.ids.check_target_id` (re-exported
here with :data:`~phasemod.ids.TARGET_ID_PATTERN` and
:class:`~phasemod.ids.TargetIdError`): the table is checked with it when
read, and every stage that names a file after an id checks it again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import os
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.ids import TARGET_ID_PATTERN, TargetIdError, check_target_id
from phasemod.io.mast import DownloadError, normalize_kic
from phasemod.simulate.lightcurve import StarSpec

__all__ = [
    "TargetsError",
    "TargetIdError",
    "TARGET_ID_PATTERN",
    "TEXT_COLUMNS",
    "NUMERIC_COLUMNS",
    "BOOLEAN_COLUMNS",
    "check_target_id",
    "read_targets",
    "targets_from_kics",
    "batch_count",
    "batch_of",
    "batch_name",
    "batch_members",
    "write_batch_tables",
    "primary_masses",
    "rv_paths",
    "batch_rv_files",
    "observed_pulsators",
]

#: Columns that are always text (paths, ids, names), never numbers or NaN.
TEXT_COLUMNS = ("target", "source", "path", "kic", "rv_path", "rv2_path", "time_format", "flux_type",
                "tic", "sectors", "tess_cadence", "mission", "tmag")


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


def _read_cells(path) -> pd.DataFrame:
    """The targets table at ``path`` as text cells, ids checked (see :func:`read_targets`)."""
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
        except TargetIdError as exc:
            raise TargetsError(f"targets table {path}, row {k + 1} (below the header): {exc}") from None
    dup = table["target"].duplicated()
    if dup.any():
        raise TargetsError(f"targets table {path}: duplicate target ids {sorted(table.loc[dup, 'target'])}")
    folded = table["target"].str.casefold()
    clash = folded.duplicated(keep=False)
    if clash.any():
        raise TargetsError(f"targets table {path}: target ids that differ only in case (their files would "
                           f"overwrite each other on a case-insensitive disk): {sorted(table.loc[clash, 'target'])}")
    return table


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
    table = _read_cells(path)
    for column in NUMERIC_COLUMNS:
        if column in table:
            # pandas picks int64 for whole numbers and float64 (NaN where empty) otherwise
            table[column] = pd.Series(_parse_column(table, column, _number, "a number", path), index=table.index)
    for column in BOOLEAN_COLUMNS:
        if column in table:
            table[column] = pd.Series(_parse_column(table, column, _boolean, "true/false, yes/no or 1/0", path),
                                      index=table.index, dtype=object)
    return table


def targets_from_kics(kics) -> pd.DataFrame:
    """A targets table of ``mast`` rows from a plain list of Kepler IDs.

    Each id is normalised by :func:`phasemod.io.mast.normalize_kic`, so
    ``9651065``, ``"9651065"``, ``"KIC9651065"`` and ``"kplr009651065"`` are
    the same star; repeats are dropped, keeping the first occurrence's place.
    Written with ``to_csv(path, index=False)``, the table reads back through
    :func:`read_targets` unchanged.

    Parameters
    ----------
    kics : iterable of int or str
        Kepler IDs (e.g. the whitespace-separated words of a text file).

    Returns
    -------
    pandas.DataFrame
        Columns ``target`` (``"KIC<n>"``), ``source`` (``"mast"``) and ``kic``
        (the number as text, as :func:`read_targets` reads it), one row per
        distinct star, in the order given.

    Raises
    ------
    TargetsError
        An id that is not a Kepler ID, named in the message.
    """
    numbers = []
    for kic in kics:
        try:
            numbers.append(normalize_kic(kic))
        except DownloadError as exc:
            raise TargetsError(f"list of Kepler IDs: {exc}") from None
    numbers = list(dict.fromkeys(numbers))  # dicts keep insertion order
    return pd.DataFrame({"target": [f"KIC{n}" for n in numbers],
                         "source": ["mast"] * len(numbers),
                         "kic": [str(n) for n in numbers]}, dtype=str)


def batch_count(n_targets: int, batch_size: int) -> int:
    """Number of workflow batches of a survey of ``n_targets`` targets.

    The smallest power of two that is at least ``ceil(n_targets / batch_size)``
    (and at least one).  It changes only when the survey doubles, so adding
    stars moves no target to another batch until then.

    Parameters
    ----------
    n_targets : int
        Rows of the targets table.
    batch_size : int
        Wanted targets per batch (config ``batch_size``).

    Returns
    -------
    int
        A power of two.  Batches hold on average between ``batch_size / 2``
        and ``batch_size`` targets (about 0.7 ``batch_size`` over a range of
        survey sizes); the hash spreads them with a scatter of about the square
        root of that, so a batch may hold somewhat more than ``batch_size``.
    """
    needed = max(1, -(-int(n_targets) // int(batch_size)))
    return 1 << (needed - 1).bit_length()


def batch_of(target: str, n_batches: int) -> int:
    """Batch number of ``target`` among ``n_batches`` batches, from its id alone.

    The first 8 bytes of the SHA-256 digest of the id (UTF-8) modulo
    ``n_batches``: the same on every machine and Python run (unlike the salted
    built-in ``hash``).  With ``n_batches`` a power of two, doubling it splits
    each batch in two (batch ``b`` goes to ``b`` or ``b + n_batches``).

    Parameters
    ----------
    target : str
        A target id (:func:`check_target_id`).
    n_batches : int
        Number of batches (:func:`batch_count`), at least one.

    Returns
    -------
    int
        In ``0 .. n_batches - 1``.
    """
    digest = hashlib.sha256(check_target_id(target).encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") % int(n_batches)


def batch_name(number: int) -> str:
    """The name of batch ``number`` in file paths and the ``batch`` wildcard (``3`` -> ``"0003"``)."""
    return f"{int(number):04d}"


def batch_members(targets: pd.DataFrame, batch_size: int) -> dict:
    """The rows of each workflow batch.

    Parameters
    ----------
    targets : pandas.DataFrame
        The targets table (a ``target`` column of checked ids).
    batch_size : int
        Wanted targets per batch (:func:`batch_count`).

    Returns
    -------
    dict
        ``{batch name: rows}`` for the batches that hold a target, in batch
        order; each batch's rows keep the table's order.  Every target is in
        exactly one batch.  An empty table is one empty batch ``"0000"``.
    """
    if not len(targets):
        return {batch_name(0): targets}
    n = batch_count(len(targets), batch_size)
    numbers = np.array([batch_of(t, n) for t in targets["target"]])
    return {batch_name(k): targets[numbers == k] for k in np.unique(numbers)}


def _same_rows(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    """Whether two text tables hold the same rows, whatever the order of rows and columns."""
    if set(a.columns) != set(b.columns):
        return False
    columns = sorted(a.columns)

    def canonical(t):
        return t[columns].sort_values("target").reset_index(drop=True)

    return canonical(a).equals(canonical(b))


def write_batch_tables(path, directory, batch_size: int) -> list:
    """Write each batch's rows of the targets table at ``path`` to ``{directory}/{batch}/targets.csv``.

    A batch's file is the only targets input of its jobs, so it is written
    only when its rows changed: a batch whose rows are the same (in any order)
    keeps its file and modification time, and Snakemake reruns nothing of it.
    The cells are copied as text, exactly as in the table (the documentation
    lines above the header are left out).  Each file is replaced atomically.

    Parameters
    ----------
    path : str or pathlib.Path
        The survey's targets table (CSV, :func:`read_targets`).
    directory : str or pathlib.Path
        Folder of the batch folders (``{results}/batches``).
    batch_size : int
        Wanted targets per batch (:func:`batch_count`).

    Returns
    -------
    list of str
        The batch names (:func:`batch_members`), in order.
    """
    batches = batch_members(_read_cells(path), batch_size)
    for name, rows in batches.items():
        out = Path(directory) / name / "targets.csv"
        try:
            if _same_rows(_read_cells(out), rows):
                continue
        except (OSError, ValueError):  # not there yet, or unreadable: write it
            pass
        out.parent.mkdir(parents=True, exist_ok=True)
        # the workflow is parsed by every cluster job too: a private temporary name, then one rename
        tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
        rows.to_csv(tmp, index=False)
        os.replace(tmp, out)
    return list(batches)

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


def batch_rv_files(targets: pd.DataFrame) -> list:
    """Existing RV files of one workflow batch's targets (its rows, :func:`batch_members`).

    The fit rule lists them as inputs, so a changed RV file reruns the fit.
    Missing files are left out: they fail their own target with a clear
    reason in the fit stage instead of stopping the workflow.
    """
    files = set()
    for paths in rv_paths(targets).values():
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
