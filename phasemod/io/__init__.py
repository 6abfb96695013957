"""Light-curve ingest: Kepler FITS, text tables and Parquet -> the canonical light curve.

>>> from phasemod.io import read_lightcurve
>>> lc = read_lightcurve("data/examples/kic9651065_lc.txt.xz")   # doctest: +SKIP
>>> lc.attrs["provenance"]["dropped"]                                  # doctest: +SKIP
{'quality_flag': 0, 'non_finite': 0, 'duplicate_time': 0, 'outlier': 0}

What :func:`read_lightcurve` does, in order:

1. expands the path (file, glob, folder or ``;``-list; :mod:`phasemod.io.paths`);
2. recognises TESS FITS files (``TELESCOP = 'TESS'``: SPOC, TESS-SPOC, QLP;
   :mod:`~phasemod.io.tess_fits`) and keeps one file per TESS sector (the
   shortest cadence; the others are listed as ignored); skips short-cadence FITS files found beside long-cadence ones (noted in
   the provenance), and refuses mixed cadences named explicitly;
3. reads each file (:mod:`~phasemod.io.kepler_fits`, :mod:`~phasemod.io.text`,
   :mod:`~phasemod.io.parquet`): quality-flagged and non-finite points are
   dropped, each quarter is normalised to mmag on its own;
4. combines the files, sorts, drops duplicate time stamps and clips
   outliers (:mod:`~phasemod.io.clean`);
5. checks the time span (``min_span_days``) and returns the canonical light
   curve of :mod:`phasemod.io.canonical`.

Provenance (``lc.attrs["provenance"]``): every input file with its SHA-256,
size, format and reading details; ignored files and why; the number of
points dropped by reason (``quality_flag``, ``non_finite``,
``duplicate_time``, ``outlier``), which with ``n_points`` adds up to
``n_input_rows``; the options used; notes.

Every failure is an :class:`IngestError` (a :class:`~phasemod.io.canonical.LightCurveError`)
whose message names the file and the problem.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from phasemod import __version__
from phasemod.constants import KEPLER_LC_CADENCE
from phasemod.config import defaults
from phasemod.io.checksums import sha256_file
from phasemod.io.clean import (
    DEFAULT_CLIP_SIGMA,
    DEFAULT_CLIP_WINDOW_DAYS,
    DEFAULT_DUPLICATE_TOLERANCE_DAYS,
    clip_outliers,
    sort_unique,
)
from phasemod.io.errors import IngestError, Series
from phasemod.io.fits_structure import DEFAULT_MAX_FILE_MB, max_bytes_of
from phasemod.io.kepler_fits import (
    DEFAULT_QUALITY_BITMASK,
    KEPLER_QUALITY_FLAGS,
    fits_cadence,
    read_kepler_fits,
    resolve_bitmask,
    resolve_flux_column,
)
from phasemod.io.parquet import read_parquet, write_lightcurve_parquet
from phasemod.io.paths import detect_format, expand_paths
from phasemod.io.quarters import KEPLER_QUARTERS_BKJD, quarter_of
from phasemod.io.tess_fits import DEFAULT_TESS_BITMASK, is_tess_fits, read_tess_fits, resolve_tess_bitmask
from phasemod.io.text import read_text, resolve_flux_type, resolve_time_format, series_from_values
from phasemod.io.canonical import make_lightcurve, validate_lightcurve

__all__ = [
    "read_lightcurve",
    "lightcurve_from_arrays",
    "IngestError",
    "DEFAULT_QUALITY_BITMASK",
    "DEFAULT_TESS_BITMASK",
    "DEFAULT_MIN_SPAN_DAYS",
    "DEFAULT_MAX_FILE_MB",
    "DEFAULT_MAX_POINTS",
    "KEPLER_QUALITY_FLAGS",
    "KEPLER_QUARTERS_BKJD",
    "quarter_of",
    "write_lightcurve_parquet",
    "sha256_file",
]

#: Default shortest usable time span [d]: the time-delay method needs several
#: 10-d segments to see an orbit.
DEFAULT_MIN_SPAN_DAYS = 50.0

#: Default cap on the points (input rows) of one star: the survey setting
#: ``ingest.max_points`` (phasemod/config_schema.yaml).
DEFAULT_MAX_POINTS = int(defaults("ingest")["max_points"])

_FORMATS = ("auto", "kepler_fits", "tess_fits", "text", "parquet")
_DROP_REASONS = ("quality_flag", "non_finite", "duplicate_time", "outlier")


def _short_list(paths) -> str:
    names = [str(p) for p in paths]
    return ", ".join(names[:3]) + (f" (+{len(names) - 3} more)" if len(names) > 3 else "")


def _choose_cadence(entries, cadence):
    """Split FITS entries by cadence: keep the wanted one, ignore discovered others, refuse mixtures."""
    kept, ignored = [], []
    explicit_by_cadence = {}
    for path, explicit, fmt in entries:
        c = fits_cadence(path) if fmt == "kepler_fits" else None
        if explicit and c in ("short", "long"):
            explicit_by_cadence.setdefault(c, []).append(path)
        kept.append((path, explicit, fmt, c))
    if len(explicit_by_cadence) > 1:
        raise IngestError(
            "mixed cadences given together: short cadence "
            f"{_short_list(explicit_by_cadence['short'])} and long cadence "
            f"{_short_list(explicit_by_cadence['long'])}; read one cadence at a time"
        )
    other = "short" if cadence == "long" else "long"
    if other in explicit_by_cadence:
        raise IngestError(
            f"{_short_list(explicit_by_cadence[other])}: {other}-cadence file(s), but cadence={cadence!r} "
            f"was asked for (set cadence={other!r} to read them)"
        )
    out = []
    for path, explicit, fmt, c in kept:
        if c == other:  # discovered through a folder or glob
            reason = f"{other}-cadence file ignored (reading {cadence} cadence; not mixed in)"
            ignored.append({"path": str(path), "name": path.name, "reason": reason})
        else:
            out.append((path, explicit, fmt))
    return out, ignored


def _read_one(path: Path, fmt: str, opts: dict, max_rows: int | None) -> Series:
    """One input file, its size capped by ``opts["max_file_mb"]`` and its rows by ``max_rows``."""
    if path.stat().st_size == 0:
        raise IngestError(f"{path}: empty file")
    if fmt == "tess_fits":
        return read_tess_fits(path, opts["flux_column"], opts["tess_quality_bitmask"], opts["qlp_flux_column"],
                              opts["max_file_mb"], max_rows)
    if fmt == "kepler_fits":
        return read_kepler_fits(path, opts["flux_column"], opts["quality_bitmask"], opts["max_file_mb"], max_rows)
    if fmt == "parquet":
        if path.stat().st_size > max_bytes_of(opts["max_file_mb"]):
            raise IngestError(f"{path}: larger than {opts['max_file_mb']:g} MB (max_file_mb)")
        return read_parquet(path, max_rows)
    return read_text(path, opts["time_format"], opts["flux_type"], opts["max_file_mb"], max_rows)


def _check_points(value) -> int | None:
    """``max_points`` as a positive int, or None (no cap)."""
    if value is None:
        return None
    if isinstance(value, bool) or not float(value).is_integer() or value < 1:
        raise IngestError(f"max_points must be a positive whole number, got {value!r}")
    return int(value)


def read_lightcurve(
    path_or_paths,
    *,
    file_format: str = "auto",
    flux_column: str = "pdcsap",
    quality_bitmask="default",
    cadence: str = "long",
    time_format=None,
    flux_type=None,
    clip_sigma: float | None = DEFAULT_CLIP_SIGMA,
    clip_window_days: float = DEFAULT_CLIP_WINDOW_DAYS,
    duplicate_tolerance_days: float = DEFAULT_DUPLICATE_TOLERANCE_DAYS,
    min_span_days: float = DEFAULT_MIN_SPAN_DAYS,
    max_file_mb: float = DEFAULT_MAX_FILE_MB,
    max_points: int | None = DEFAULT_MAX_POINTS,
    tess_quality_bitmask="default",
    qlp_flux_column: str = "sap",
) -> pd.DataFrame:
    """Read one star's light curve from Kepler or TESS FITS, text or Parquet files.

    Parameters
    ----------
    path_or_paths : str, os.PathLike or list of them
        A file, a glob, a folder (its FITS files) or a ``;``-separated list.
    file_format : {'auto', 'kepler_fits', 'tess_fits', 'text', 'parquet'}, optional
        Force one reader; 'auto' decides per file from its first bytes and name
        (and, for FITS, ``TELESCOP`` of its primary header: Kepler or TESS).
    flux_column : {'pdcsap', 'sap'}, optional
        FITS flux column (PDCSAP_FLUX by default), Kepler and TESS SPOC / TESS-SPOC.
    quality_bitmask : int or {'default', 'none', 'all'}, optional
        FITS cadences with ``SAP_QUALITY & bitmask`` are dropped; 'default' is
        :data:`DEFAULT_QUALITY_BITMASK` (121199; see :mod:`phasemod.io.kepler_fits`).
    cadence : {'long', 'short'}, optional
        Which Kepler cadence to read; files of the other cadence found in a
        folder or glob are ignored (and listed in the provenance).
    time_format : {'bjd', 'bjd-2400000', 'bkjd', 'btjd'}, optional
        Text tables only; detected from the values if None (btjd is never guessed).
    flux_type : {'flux', 'mag', 'mmag'}, optional
        Text tables only; from the header or the values if None.
    clip_sigma : float or None, optional
        Outlier threshold in robust standard deviations of the residuals from
        a running median (5 by default); None or 0 switches clipping off.
    clip_window_days : float, optional
        Running-median window for clipping [d].
    duplicate_tolerance_days : float, optional
        Stamps within this of the previous one are duplicates and dropped [d].
    min_span_days : float, optional
        Shortest acceptable time span of the result [d] (50 by default).
    max_file_mb : float, optional
        Most one input file may hold, decompressed [MB = 1e6 bytes]
        (:data:`DEFAULT_MAX_FILE_MB`); a FITS file's headers are checked
        against it before its data is read, a text file as it streams.
    max_points : int or None, optional
        Most rows all the star's files may have together
        (:data:`DEFAULT_MAX_POINTS`; None: no cap); each file is refused as
        soon as it passes what is left, so a star too large for the survey's
        memory costs no more than this many rows.

    tess_quality_bitmask : int or {'default', 'hard', 'hardest', 'none'}, optional
        TESS cadences with ``QUALITY & bitmask`` are dropped; 'default' is
        lightkurve's 17087 (:data:`DEFAULT_TESS_BITMASK`).
    qlp_flux_column : {'sap', 'kspsap'}, optional
        QLP FFI light curves: SAP_FLUX (default, as lightkurve) or KSPSAP_FLUX / DET_FLUX.

    Returns
    -------
    pandas.DataFrame
        Canonical light curve (time [BJD - 2400000], flux, flux_err [mmag],
        quarter; with TESS files also ``sector`` and ``cadence`` [s]),
        provenance in ``attrs["provenance"]``.

    Raises
    ------
    IngestError
        Any input problem; the message names the file(s) and the problem.
    """
    if file_format not in _FORMATS:
        raise IngestError(f"file_format {file_format!r}: use one of {', '.join(_FORMATS)}")
    if cadence not in ("long", "short"):
        raise IngestError(f"cadence {cadence!r}: use 'long' or 'short'")
    opts = {
        "flux_column": resolve_flux_column(flux_column),
        "quality_bitmask": resolve_bitmask(quality_bitmask),
        "time_format": resolve_time_format(time_format),
        "flux_type": resolve_flux_type(flux_type),
        "max_file_mb": max_file_mb,
        "tess_quality_bitmask": resolve_tess_bitmask(tess_quality_bitmask),
        "qlp_flux_column": str(qlp_flux_column),
    }
    max_bytes_of(max_file_mb)  # checked here, before any file is read
    max_points = _check_points(max_points)
    numbers = {"clip_sigma": clip_sigma or 0.0, "clip_window_days": clip_window_days,
               "min_span_days": min_span_days, "duplicate_tolerance_days": duplicate_tolerance_days}
    for label, value in numbers.items():
        try:
            numbers[label] = float(value)
        except (TypeError, ValueError):
            numbers[label] = float("nan")
        if not (np.isfinite(numbers[label]) and numbers[label] >= 0):
            raise IngestError(f"{label} must be a non-negative number, got {value!r}")
    clip_sigma = numbers["clip_sigma"] or None
    clip_window_days, min_span_days = numbers["clip_window_days"], numbers["min_span_days"]
    duplicate_tolerance_days = numbers["duplicate_tolerance_days"]

    files = expand_paths(path_or_paths)
    entries = [(p, explicit, detect_format(p) if file_format == "auto" else file_format)
               for p, explicit in files]
    if file_format == "auto":  # a TESS FITS file names itself in its primary header
        entries = [(p, explicit, "tess_fits" if fmt == "kepler_fits" and is_tess_fits(p) else fmt)
                   for p, explicit, fmt in entries]
    entries, ignored = _choose_cadence(entries, cadence)
    if not entries:
        raise IngestError(
            f"{_short_list(i['path'] for i in ignored)}: no {cadence}-cadence files to read "
            f"({len(ignored)} file(s) of the other cadence ignored)"
        )

    pieces, inputs = [], []
    n_rows = 0
    for path, explicit, fmt in entries:
        left = None if max_points is None else max_points - n_rows
        try:
            piece = _read_one(path, fmt, opts, left)
        except IngestError as exc:
            if left is not None and n_rows and "ingest.max_points" in str(exc):
                raise IngestError(
                    f"{_short_list(p for p, _, _ in entries)}: more than {max_points} points in all "
                    f"(ingest.max_points; {n_rows} in the files before {path.name})"
                ) from None
            raise
        n_rows += piece.n_rows
        record = {"path": str(path.resolve()), "name": path.name, "sha256": sha256_file(path),
                  "size_bytes": path.stat().st_size, **piece.record}
        if fmt == "kepler_fits" and record.get("cadence") not in (cadence, "unknown", None):
            # The name did not give it away, the headers or time steps did: same rule as above.
            if explicit:
                raise IngestError(
                    f"{path}: {record['cadence']}-cadence data, but cadence={cadence!r} was asked for"
                )
            reason = f"{record['cadence']}-cadence data ignored (reading {cadence} cadence)"
            ignored.append({"path": str(path), "name": path.name, "reason": reason})
            continue
        piece.record = record
        pieces.append(piece)
        inputs.append(record)
    if not pieces:
        raise IngestError(f"{_short_list(p for p, _, _ in entries)}: no {cadence}-cadence data to read")

    if cadence == "long":  # one long-cadence file per quarter: two is a mistake
        seen = {}
        for rec in inputs:
            q = rec.get("quarter") if rec.get("format") == "kepler_fits" else None
            if q is not None and q in seen:
                raise IngestError(f"quarter {q} appears in two FITS files: {seen[q]} and {rec['path']}")
            if q is not None:
                seen[q] = rec["path"]

    pieces, inputs = _one_file_per_sector(pieces, inputs, ignored)

    options = {
        "file_format": file_format,
        "flux_column": opts["flux_column"],
        "quality_bitmask": opts["quality_bitmask"],
        "cadence": cadence,
        "time_format": opts["time_format"],
        "flux_type": opts["flux_type"],
    }
    if any(p.sector is not None for p in pieces):
        options.update(tess_quality_bitmask=opts["tess_quality_bitmask"], qlp_flux_column=opts["qlp_flux_column"])
    names = _short_list(p for p, _, _ in entries)
    return _combine(pieces, inputs, ignored, names, "phasemod.io.read_lightcurve", options,
                    clip_sigma, clip_window_days, duplicate_tolerance_days, min_span_days)


def _one_file_per_sector(pieces, inputs, ignored):
    """Keep one TESS file per sector: the shortest cadence (20 s over 2 min over the FFIs).

    A sector is often in the archive several times (SPOC 2-min and 20-s, TESS-SPOC and QLP
    from the FFIs): the same photons, so only one may enter the light curve.
    """
    best = {}
    for k, rec in enumerate(inputs):
        sector = rec.get("sector") if rec.get("format") == "tess_fits" else None
        if sector is None:
            continue
        cadence = rec.get("cadence_s") or np.inf
        if sector not in best or cadence < best[sector][1]:
            best[sector] = (k, cadence)
    chosen = {k for k, _ in best.values()}
    kept_pieces, kept_inputs = [], []
    for k, (piece, rec) in enumerate(zip(pieces, inputs)):
        sector = rec.get("sector") if rec.get("format") == "tess_fits" else None
        if sector is None or k in chosen:
            kept_pieces.append(piece)
            kept_inputs.append(rec)
            continue
        winner = inputs[best[sector][0]]
        reason = (f"TESS sector {sector} also in {winner['name']} ({winner.get('product')}, "
                  f"{winner.get('cadence_s'):g} s): the shortest cadence is kept")
        ignored.append({"path": rec["path"], "name": rec["name"], "reason": reason})
    return kept_pieces, kept_inputs


def _piece_cadence(piece) -> np.ndarray:
    """Sampling interval [s] of each point of a piece: the reader's, else the median time step."""
    if piece.cadence is not None:
        return piece.cadence
    kepler = {"long": KEPLER_LC_CADENCE * 86400.0, "short": KEPLER_LC_CADENCE * 86400.0 / 30.0}
    if piece.record.get("format") == "kepler_fits" and piece.record.get("cadence") in kepler:
        return np.full(piece.time.size, kepler[piece.record["cadence"]])
    step = np.diff(piece.time)
    step = step[step > 0]
    value = float(np.median(step)) * 86400.0 if step.size else np.nan
    return np.full(piece.time.size, value)


def _combine(pieces, inputs, ignored, names, reader, options, clip_sigma, clip_window_days,
             duplicate_tolerance_days, min_span_days) -> pd.DataFrame:
    """Join read pieces into the canonical light curve: sort, drop duplicates, clip, check the span.

    The one cleaning path of every light curve, from files (:func:`read_lightcurve`)
    or from memory (:func:`lightcurve_from_arrays`).
    """
    dropped = dict.fromkeys(_DROP_REASONS, 0)
    for piece in pieces:
        for reason, n in piece.dropped.items():
            dropped[reason] = dropped.get(reason, 0) + int(n)
    n_input = sum(p.n_rows for p in pieces)

    time = np.concatenate([p.time for p in pieces])
    flux = np.concatenate([p.flux for p in pieces])
    err = np.concatenate([p.flux_err for p in pieces])
    quarter = np.concatenate([p.quarter for p in pieces]).astype("int16")
    tess = any(p.sector is not None for p in pieces)
    if tess:  # TESS data: the sector and cadence of every point travel with it
        sector = np.concatenate([p.sector if p.sector is not None else np.full(p.time.size, -1, "int16")
                                 for p in pieces]).astype("int16")
        cadence = np.concatenate([_piece_cadence(p) for p in pieces])
    # Clipping groups: the quarter, or (unknown quarter) the file.
    group = np.concatenate([np.where(p.quarter >= 0, p.quarter, -2 - i) for i, p in enumerate(pieces)])

    index, dropped["duplicate_time"] = sort_unique(time, duplicate_tolerance_days)
    time, flux, err, quarter, group = time[index], flux[index], err[index], quarter[index], group[index]
    if tess:
        sector, cadence = sector[index], cadence[index]
    if clip_sigma:
        keep = clip_outliers(time, flux, group, clip_sigma, clip_window_days)
        dropped["outlier"] = int((~keep).sum())
        time, flux, err, quarter = time[keep], flux[keep], err[keep], quarter[keep]
        if tess:
            sector, cadence = sector[keep], cadence[keep]

    if time.size == 0:
        raise IngestError(f"{names}: no points left after cleaning")
    span = float(time[-1] - time[0])
    if span < min_span_days:
        raise IngestError(
            f"{names}: time span {span:.2f} d is shorter than the minimum {min_span_days:g} d "
            "the method needs (min_span_days)"
        )

    provenance = {
        "reader": reader,
        "phasemod_version": __version__,
        "inputs": inputs,
        "ignored": ignored,
        "dropped": dropped,
        "n_input_rows": int(n_input),
        "n_points": int(time.size),
        "time_span_days": span,
        "options": {
            **options,
            "clip_sigma": clip_sigma,
            "clip_window_days": float(clip_window_days),
            "duplicate_tolerance_days": float(duplicate_tolerance_days),
            "min_span_days": float(min_span_days),
        },
        "notes": [f"{rec['name']}: {note}" for rec in inputs for note in rec.get("notes", [])],
    }
    extra = {"sector": sector, "cadence": cadence} if tess else {}
    lc = make_lightcurve(time, flux, err, quarter, provenance=provenance, **extra)
    validate_lightcurve(lc, name=names)
    return lc


def lightcurve_from_arrays(
    time,
    flux,
    flux_err=None,
    *,
    time_format: str,
    flux_type: str,
    name: str = "arrays",
    clip_sigma: float | None = DEFAULT_CLIP_SIGMA,
    clip_window_days: float = DEFAULT_CLIP_WINDOW_DAYS,
    duplicate_tolerance_days: float = DEFAULT_DUPLICATE_TOLERANCE_DAYS,
    min_span_days: float = DEFAULT_MIN_SPAN_DAYS,
) -> pd.DataFrame:
    """The canonical light curve of arrays in memory, cleaned exactly as files are.

    Parameters
    ----------
    time, flux : array_like
        Time stamps and flux (or magnitudes).
    flux_err : array_like, optional
        Uncertainties in the units of ``flux``.
    time_format : {'bjd', 'bjd-2400000', 'bkjd', 'btjd'}
        The time system: required, never guessed (BKJD and BTJD values overlap).
    flux_type : {'flux', 'mag', 'mmag'}
        What ``flux`` is: required.
    name : str, optional
        Label in messages and the provenance.
    clip_sigma, clip_window_days, duplicate_tolerance_days, min_span_days
        As :func:`read_lightcurve`.

    Returns
    -------
    pandas.DataFrame
        The canonical light curve (:mod:`phasemod.io.canonical`): BJD - 2400000 [d], mmag
        normalised per Kepler quarter.

    Raises
    ------
    IngestError
        Missing or unknown time format or flux type; arrays of different lengths; no finite
        points; too short a span.
    """
    fmt, kind = resolve_time_format(time_format), resolve_flux_type(flux_type)
    if fmt is None or kind is None:
        raise IngestError(f"{name}: time_format and flux_type must be given for arrays (they are never guessed)")
    columns = [np.asarray(time, dtype=float), np.asarray(flux, dtype=float)]
    if flux_err is not None:
        columns.append(np.asarray(flux_err, dtype=float))
    if len({c.shape for c in columns}) != 1 or columns[0].ndim != 1:
        raise IngestError(f"{name}: time, flux (and flux_err) must be 1-d arrays of one length")
    piece = series_from_values(np.column_stack(columns), name, time_format=fmt, flux_type=kind)
    record = {"name": name, **piece.record}
    options = {"time_format": fmt, "flux_type": kind}
    return _combine([piece], [record], [], name, "phasemod.io.lightcurve_from_arrays", options,
                    clip_sigma or None, clip_window_days, duplicate_tolerance_days, min_span_days)
