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


def string_widths(table: pa.Table) -> dict:
    """Width of each string column of ``table`` as astropy's header records it (room for "None" if nulls)."""
    widths = {}
    for field in table.schema:
        if _ecsv_datatype(field.type) == "string":
            # astropy reads a missing string as "None": leave room for it rather than truncate it
            text = table[field.name].cast(pa.string())
            width = pc.max(pc.utf8_length(text.fill_null(""))).as_py() if len(table) else 1
            widths[field.name] = max(width or 1, 4 if text.null_count else 1)
    return widths


def astropy_header(schema: pa.Schema, columns: dict, provenance: dict, widths: dict) -> dict:
    """Schema metadata that astropy's Parquet reader turns into units, descriptions and ``meta``.

    Parameters
    ----------
    schema : pyarrow.Schema
        The table's schema.
    columns : dict
        ``{column: (unit, description)}``.
    provenance : dict
        JSON-serialisable provenance, stored as ``meta["phasemod"]``.
    widths : dict
        ``{column: width}`` of the string columns (:func:`string_widths`).

    Returns
    -------
    dict
        ``{b"table_meta_yaml": ..., b"table::len::<name>": ...}`` (string columns' widths).
    """
    datatype, out = [], {}
    for field in schema:
        unit, desc = columns.get(field.name, ("", ""))
        entry = {"name": field.name, "datatype": _ecsv_datatype(field.type)}
        if unit and entry["datatype"] != "string":  # e.g. a JSON list of frequencies keeps its unit in the field only
            entry["unit"] = ASTROPY_UNITS.get(unit, unit)
        if desc:
            entry["description"] = desc
        datatype.append(entry)
        if entry["datatype"] == "string":
            out[f"table::len::{field.name}".encode()] = str(widths.get(field.name, 1)).encode()
    header = {"datatype": datatype, "meta": {"phasemod": provenance}}
    out[ASTROPY_KEY] = yaml.safe_dump(header, sort_keys=False).encode()
    return out


def _schema_with_metadata(schema: pa.Schema, columns: dict | None, provenance: dict | None, widths: dict,
                          pandas_meta: bytes | None) -> pa.Schema:
    """``schema`` with the units and descriptions of ``columns``, the provenance and the astropy header."""
    fields = []
    for field in schema:
        unit, desc = (columns or {}).get(field.name, ("", ""))
        meta = {b"unit": str(unit).encode(), b"description": str(desc).encode()} if (unit or desc) else None
        fields.append(field.with_metadata(meta) if meta else field.remove_metadata())
    meta = {b"pandas": pandas_meta} if pandas_meta else {}
    prov_json = json.dumps(provenance or {}, sort_keys=True, default=str)
    meta[METADATA_KEY] = prov_json.encode()
    meta.update(astropy_header(schema, columns or {}, json.loads(prov_json), widths))
    return pa.schema(fields, metadata=meta)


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
    pandas_meta = (table.schema.metadata or {}).get(b"pandas")
    table = table.cast(_schema_with_metadata(table.schema, columns, provenance, string_widths(table), pandas_meta))
    return _written_atomically(path, lambda tmp: pq.write_table(table, tmp))


def _written_atomically(path: Path, write) -> Path:
    """``write(tmp)`` to a temporary file beside ``path``, then renamed onto it (removed on any failure)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        as_if_created(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


#: Rows gathered before :func:`stack_tables` writes a row group (memory stays that of ~this many rows).
STACK_ROW_GROUP = 500_000


def _conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """``table`` with the columns of ``schema``, in its order and types (missing columns null)."""
    arrays = [table[f.name].cast(f.type) if f.name in table.column_names else pa.nulls(len(table), f.type)
              for f in schema]
    return pa.Table.from_arrays(arrays, schema=schema)


def stack_tables(paths, path, provenance: dict | None = None, columns: dict | None = None,
                 empty: pd.DataFrame | None = None) -> Path:
    """Stack Parquet tables (a survey's batch tables) into one file, holding one input at a time.

    What ``write_table(pd.concat(frames))`` would write, without every frame
    in memory at once: memory stays that of the largest input, so a survey's
    catalogue costs the same memory at 20,000 targets as at 2,000.  Inputs
    without rows are left out (as in :func:`pandas.concat` of the non-empty
    frames); the columns are the union of the inputs', in the order they
    first appear, each of the type every input can be cast to (pyarrow's
    permissive promotion: a column that is all null in one input takes the
    others' type, integers become floats where another input has floats).
    The file is written to a temporary name and renamed into place.

    Parameters
    ----------
    paths : sequence of path
        The input Parquet files, stacked in this order.
    path : str or Path
        Destination; its directory is created if needed.
    provenance, columns : dict, optional
        As :func:`write_table`.
    empty : pandas.DataFrame, optional
        Written instead when no input has a row (default: a ``target``
        column only).

    Returns
    -------
    Path
        The written file.
    """
    sources = [Path(p) for p in paths if pq.read_metadata(p).num_rows > 0]
    if not sources:
        frame = empty if empty is not None else pd.DataFrame({"target": pd.Series(dtype=str)})
        return write_table(frame, path, provenance, columns)
    schemas = [pq.read_schema(p) for p in sources]
    schema = pa.unify_schemas([s.remove_metadata() for s in schemas], promote_options="permissive")
    strings = [f.name for f in schema if _ecsv_datatype(f.type) == "string"]
    widths = dict.fromkeys(strings, 1)
    for source, own in zip(sources, schemas):  # the astropy header's string widths, over every input
        mine = [name for name in strings if name in own.names]
        table = pq.read_table(source, columns=mine)
        for name, width in string_widths(table).items():
            widths[name] = max(widths[name], width)
        if len(mine) < len(strings):  # a column this input lacks is null in its rows
            for name in set(strings) - set(mine):
                widths[name] = max(widths[name], 4)
    pandas_meta = next(((s.metadata or {}).get(b"pandas") for s in schemas if (s.metadata or {}).get(b"pandas")),
                       None)
    schema = _schema_with_metadata(schema, columns, provenance, widths, pandas_meta)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp):
        with pq.ParquetWriter(tmp, schema) as writer:
            held = []  # a few inputs per row group: one small row group per batch compresses poorly
            for source in sources:
                held.append(_conform(pq.read_table(source), schema))
                if sum(len(t) for t in held) >= STACK_ROW_GROUP:
                    writer.write_table(pa.concat_tables(held))
                    held = []
            if held:
                writer.write_table(pa.concat_tables(held))

    return _written_atomically(path, write)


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
