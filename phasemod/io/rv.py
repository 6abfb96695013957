"""Radial-velocity files: reading and checking (paper Sect 4).

An RV file is a text table of one star's velocities, one epoch a line::

    time  rv  rv_err

``time`` in BJD, BJD - 2400000 or BKJD (detected from the values, as for text
light curves, or given with ``time_format``), ``rv`` and ``rv_err`` in km/s.
Fields are separated by commas or whitespace; ``#`` starts a comment; header
lines before the data are skipped.  Anything else is an :class:`RVError` that
names the file and, where it can, the line.

The result is a DataFrame with columns ``time`` [BJD - 2400000 d], ``rv``
[km/s] and ``rv_err`` [km/s], sorted by time, with the file's provenance in
``attrs["provenance"]``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.io.compressed import read_text_bytes
from phasemod.io.text import detect_time_format, parse_table, resolve_time_format, to_catalogue_time
from phasemod.io.canonical import LightCurveError

__all__ = ["RVError", "read_rv", "make_rv_table", "validate_rv"]

RV_COLUMNS = ("time", "rv", "rv_err")

#: Fastest plausible line-of-sight velocity [km/s] of a star in a binary; beyond it the column is not km/s.
MAX_ABS_RV = 2000.0
#: Largest RV file accepted, decompressed [bytes]: 10 MB is ~300,000 epochs (a few hundred are
#: typical); read whole into memory, a larger one could cost a batch job gigabytes (issue 20).
MAX_RV_FILE_BYTES = 10_000_000


class RVError(LightCurveError):
    """An RV input that cannot be used; the message names the file and the problem."""


def make_rv_table(time, rv, rv_err, name="rv", provenance=None) -> pd.DataFrame:
    """Build and check an RV table from arrays.

    Parameters
    ----------
    time : array_like
        Epochs [BJD - 2400000 d].
    rv, rv_err : array_like
        Velocities and their 1-sigma errors [km/s].
    name : str, optional
        Used in error messages.
    provenance : dict, optional
        Stored in ``attrs["provenance"]``.

    Returns
    -------
    pandas.DataFrame
        ``time``, ``rv``, ``rv_err``, sorted by time.
    """
    df = pd.DataFrame({"time": np.asarray(time, dtype=float), "rv": np.asarray(rv, dtype=float),
                       "rv_err": np.asarray(rv_err, dtype=float)})
    df = df.sort_values("time", kind="stable").reset_index(drop=True)
    df.attrs["provenance"] = dict(provenance or {"source": name})
    validate_rv(df, name)
    return df


def validate_rv(df: pd.DataFrame, name="rv") -> pd.DataFrame:
    """Raise :class:`RVError` unless ``df`` is a usable RV table (returns it)."""
    missing = [c for c in RV_COLUMNS if c not in df.columns]
    if missing:
        raise RVError(f"{name}: RV table lacks column(s) {missing}")
    if len(df) < 1:
        raise RVError(f"{name}: no radial velocities")
    for col in RV_COLUMNS:
        bad = np.flatnonzero(~np.isfinite(df[col].to_numpy(dtype=float)))
        if bad.size:
            raise RVError(f"{name}: {col} is NaN or infinite in row {bad[0] + 1}")
    err = df["rv_err"].to_numpy(dtype=float)
    if np.any(err <= 0):
        raise RVError(f"{name}: RV error must be positive (row {np.flatnonzero(err <= 0)[0] + 1}: "
                      f"{err[err <= 0][0]} km/s)")
    rv = df["rv"].to_numpy(dtype=float)
    if np.any(np.abs(rv) > MAX_ABS_RV):
        raise RVError(f"{name}: |rv| up to {np.max(np.abs(rv)):.4g}: not km/s? (limit {MAX_ABS_RV} km/s)")
    t = df["time"].to_numpy(dtype=float)
    if not (1e4 <= t.min() and t.max() < 1e5):
        raise RVError(f"{name}: times {t.min():.6g} .. {t.max():.6g} are not BJD - 2400000")
    return df


def read_rv(path, time_format=None) -> pd.DataFrame:
    """Read an RV file (see the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    time_format : {'bjd', 'bjd-2400000', 'bkjd'}, optional
        Default: detected from the values.

    Returns
    -------
    pandas.DataFrame
        ``time`` [BJD - 2400000 d], ``rv`` [km/s], ``rv_err`` [km/s].

    Raises
    ------
    RVError
        Missing or unreadable file, a line that does not parse (with its
        number), not three columns, non-positive errors, undetectable times.
    """
    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise RVError(f"{name}: RV file not found")
    try:
        raw = read_text_bytes(path, MAX_RV_FILE_BYTES)  # plain, or gzip / xz / bzip2 compressed
    except (OSError, ValueError) as exc:
        raise RVError(f"{name}: cannot read ({exc})") from None
    if b"\x00" in raw:
        raise RVError(f"{name}: contains NUL bytes: binary data, not an RV table")
    try:
        text = raw.decode("utf-8-sig").replace("\u2212", "-").replace("\r", "")
    except UnicodeDecodeError as exc:
        raise RVError(f"{name}: not UTF-8 text (bad byte at offset {exc.start})") from None
    try:
        values, header, _ = parse_table(text, name)
    except LightCurveError as exc:
        raise RVError(str(exc).replace("light-curve table", "RV table")) from None
    if values.shape[1] != 3:
        raise RVError(f"{name}: an RV file needs 3 columns (time, rv [km/s], rv_err [km/s]), "
                      f"found {values.shape[1]}")
    fmt = resolve_time_format(time_format)
    try:
        fmt = fmt or detect_time_format(values[:, 0], name)
    except LightCurveError as exc:
        raise RVError(str(exc)) from None
    time = to_catalogue_time(values[:, 0], fmt)
    prov = {"path": name, "sha256": hashlib.sha256(raw).hexdigest(), "time_format": fmt,
            "n_rows": int(values.shape[0]), "header": header}
    return make_rv_table(time, values[:, 1], values[:, 2], name, prov)
