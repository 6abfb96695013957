"""Parquet tables written atomically, with units, descriptions and provenance.

pandas, pyarrow and DuckDB read the files as they are.  The metadata is
written twice, once for each kind of reader that looks for it:

* each Arrow field's metadata holds ``unit`` and ``description``, and the
  schema metadata holds the provenance as JSON under ``b"phasemod"``
  (:func:`read_table` returns it in ``df.attrs["provenance"]``);
* the schema metadata also holds the ``table_meta_yaml`` header that astropy's
  Parquet reader looks for, so ``astropy.table.QTable.read(path)`` returns
  Quantity columns with their units and descriptions, and the provenance in
  ``table.meta["phasemod"]``.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import yaml

METADATA_KEY = b"phasemod"
#: Schema-metadata key of the table header that astropy's Parquet reader reads.
ASTROPY_KEY = b"table_meta_yaml"
#: Catalogue units written differently for astropy (cycles per day are 1 / d there).
ASTROPY_UNITS = {"c/d": "1 / d"}


def _ecsv_datatype(kind: pa.DataType) -> str:
    """The ECSV name of an Arrow column type (astropy's table header convention)."""
    if pa.types.is_boolean(kind):
        return "bool"
    if pa.types.is_integer(kind) or pa.types.is_floating(kind):
        return str(kind.to_pandas_dtype().__name__)
    return "string"


def astropy_header(table: pa.Table, columns: dict, provenance: dict) -> dict:
    """Schema metadata that astropy's Parquet reader turns into units, descriptions and ``meta``.

    Parameters
    ----------
    table : pyarrow.Table
    columns : dict
        ``{column: (unit, description)}``.
    provenance : dict
        JSON-serialisable provenance, stored as ``meta["phasemod"]``.

    Returns
    -------
    dict
        ``{b"table_meta_yaml": ..., b"table::len::<name>": ...}`` (string columns' widths).
    """
    datatype, out = [], {}
    for field in table.schema:
        unit, desc = columns.get(field.name, ("", ""))
        entry = {"name": field.name, "datatype": _ecsv_datatype(field.type)}
        if unit and entry["datatype"] != "string":  # e.g. a JSON list of frequencies keeps its unit in the field only
            entry["unit"] = ASTROPY_UNITS.get(unit, unit)
        if desc:
            entry["description"] = desc
        datatype.append(entry)
        if entry["datatype"] == "string":
            # astropy reads a missing string as "None": leave room for it rather than truncate it
            text = table[field.name].cast(pa.string())
            width = pc.max(pc.utf8_length(text.fill_null(""))).as_py() if len(table) else 1
            width = max(width or 1, 4 if text.null_count else 1)
            out[f"table::len::{field.name}".encode()] = str(width).encode()
    header = {"datatype": datatype, "meta": {"phasemod": provenance}}
    out[ASTROPY_KEY] = yaml.safe_dump(header, sort_keys=False).encode()
    return out


def current_umask() -> int:
    """The process's file-mode creation mask (read, not changed, where the system says it: Linux 4.7+)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore (briefly process-wide)
    os.umask(mask)
    return mask


def as_if_created(path) -> None:
    """Give a file made by :func:`tempfile.mkstemp` the permissions of an ordinarily created one.

    ``mkstemp`` makes its files readable by their owner only (0600), and the
    rename that puts them in place keeps that: on shared storage nobody else
    of the survey's group could read a catalogue or a batch table.  This sets
    ``0666 & ~umask`` (0644 with the usual umask 022, 0664 with 002), as
    ``open()`` would have.
    """
    os.chmod(path, 0o666 & ~current_umask())


def write_table(df: pd.DataFrame, path, provenance: dict | None = None, columns: dict | None = None) -> Path:
    """Write ``df`` to Parquet atomically (temporary file + rename).

    Parameters
    ----------
    df : pandas.DataFrame
        The table.
    path : str or Path
        Destination; its directory is created if needed.
    provenance : dict, optional
        Stored as JSON in the schema metadata.
    columns : dict, optional
        ``{column: (unit, description)}`` stored in each field's metadata.

    Returns
    -------
    Path
        The written file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pandas(df.reset_index(drop=True), preserve_index=False)
    fields = []
    for field in table.schema:
        unit, desc = (columns or {}).get(field.name, ("", ""))
        meta = {b"unit": str(unit).encode(), b"description": str(desc).encode()} if (unit or desc) else None
        fields.append(field.with_metadata(meta) if meta else field)
    meta = dict(table.schema.metadata or {})
    prov_json = json.dumps(provenance or {}, sort_keys=True, default=str)
    meta[METADATA_KEY] = prov_json.encode()
    meta.update(astropy_header(table, columns or {}, json.loads(prov_json)))
    table = table.cast(pa.schema(fields, metadata=meta))
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        as_if_created(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_table(path) -> pd.DataFrame:
    """Read a phasemod Parquet table; provenance lands in ``df.attrs["provenance"]``."""
    table = pq.read_table(path)
    df = table.to_pandas()
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    df.attrs["provenance"] = json.loads(raw) if raw else {}
    return df


def target_row(frame: pd.DataFrame, target: str) -> dict:
    """The first row of ``target`` in a per-target table, as a dict ({} if absent)."""
    rows = frame[frame["target"] == target] if len(frame) else frame
    return rows.iloc[0].to_dict() if len(rows) else {}
