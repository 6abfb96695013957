"""Reader for plain-text light-curve tables.

Format
------
Two or three columns: time, flux or magnitude, and optionally its error;
separated by whitespace or by commas (one or the other within a line).
``#`` starts a comment (whole line or end of line).  Non-numeric lines
before the first data row are header lines; a non-numeric line after it is
an error naming the line.  The Unicode minus
sign (U+2212) is read as ``-``; a UTF-8 byte-order mark is ignored.  Rows may
be in any order (they are sorted; the provenance notes it).

Time format (``time_format``), detected from the values unless given:

==============  =====================================  =========================
value           meaning                                detected when all times
==============  =====================================  =========================
``bjd``         BJD [d]                                in [2.4e6, 2.5e6)
``bjd-2400000`` BJD - 2400000 [d] (the catalogue's)    in [1e4, 1e5)
``bkjd``        BKJD = BJD - 2454833 [d] (Kepler TIME)  in [50, 1700], starting
                                                       before BTJD 1325 (below)
``btjd``        BTJD = BJD - 2457000 [d] (TESS TIME)    never from the values
==============  =====================================  =========================

BKJD and BTJD overlap: Kepler's quarters 15-17 (BKJD 1373-1591) have the
values of TESS sectors 1-10 (BTJD 1325-1600), which are 2122 d (5.8 yr)
apart.  So the values decide for BKJD only when the table starts before BTJD
1325 (TESS's first time stamp, sector 1), where it cannot be TESS; a table
lying wholly in [1325, 1700] is an error asking for ``time_format`` unless the
first column's header names it (a word containing ``bkjd`` or ``btjd``, e.g.
``time_bkjd``, ``BTJD``).  Nothing is ever read as BTJD unless named so.

Flux type (``flux_type``): given, else taken from the second column's header
name (contains ``mmag`` -> mmag, else ``mag`` -> mag, else ``flux`` -> flux),
else detected from the median ``m`` and robust spread ``s`` (1.4826 MAD) of
the values:

* ``0.5 <= m <= 2`` and ``s < 0.2``: normalised flux;
* ``m > 25`` and all values positive: raw flux (e.g. e-/s);
* ``5 <= m <= 25``: apparent magnitude;
* ``|m| < 0.5``: zero-centred, relative magnitude [mag] if ``s < 0.1``, else
  mmag.  (A delta Scuti star's relative magnitudes spread by ~1e-3 mag; its
  mmag by ~1 mmag.  Relative magnitudes of stars varying by more than 0.1 mag
  need ``flux_type='mag'`` or a header.)
* anything else is ambiguous and an error asking for ``flux_type``.

Conversion to mmag, per Kepler quarter (times are assigned to quarters by
:func:`phasemod.io.quarters.quarter_of`; all in one group outside Kepler's span):
flux -> 1e3 (F / median - 1); mag -> -1e3 (mag - median) (brighter is more
negative in magnitudes and positive in mmag); mmag -> mmag - median.
Errors scale the same way (flux: 1e3 e / median; mag: 1e3 e; mmag: e).
"""

from __future__ import annotations

import codecs
from array import array
from pathlib import Path

import numpy as np

from phasemod.constants import BJD_REFERENCE, BKJD_TO_CATALOGUE, BTJD_TO_CATALOGUE
from phasemod.io.compressed import open_capped
from phasemod.io.errors import IngestError, Series
from phasemod.io.fits_structure import DEFAULT_MAX_FILE_MB, max_bytes_of
from phasemod.io.quarters import quarter_of

# btjd (TESS, BJD - 2457000) is never guessed: its values overlap BKJD's, so it must be named.
TIME_FORMATS = ("bjd", "bjd-2400000", "bkjd", "btjd")
FLUX_TYPES = ("flux", "mag", "mmag")

_MAX_HEADER_LINES = 1000  # more non-numeric lines than this before any data: not a table
#: Longest line accepted [characters]: a light-curve row is a few numbers (< 100 characters), a
#: header or comment line a few hundred. A longer "line" is junk or a binary file without newlines,
#: whose accumulation cost 83 s and 2.7 GB for 100 MB before it was refused (issue 20).
MAX_LINE_CHARS = 65536
_ALIASES = {"bjd2400000": "bjd-2400000", "bjd-2454833": "bkjd", "magnitude": "mag", "ppt": "mmag"}


def _normalise_choice(value, choices, what):
    if value is None:
        return None
    key = str(value).strip().lower().replace("_", "-")
    if key in ("", "auto", "none", "nan"):
        return None
    key = _ALIASES.get(key, key)
    if key not in choices:
        raise IngestError(f"{what} {value!r}: use one of {', '.join(choices)}")
    return key


def resolve_time_format(value):
    """Check ``time_format`` (None/'auto' -> None = detect)."""
    return _normalise_choice(value, TIME_FORMATS, "time_format")


def resolve_flux_type(value):
    """Check ``flux_type`` (None/'auto' -> None = detect)."""
    return _normalise_choice(value, FLUX_TYPES, "flux_type")


#: First time stamp of TESS (sector 1), BTJD [d]: a table starting earlier cannot be BTJD.
TESS_FIRST_BTJD = 1325.0


def time_format_from_header(tokens) -> str | None:
    """'bkjd' or 'btjd' where the first column's header names it (``time_bkjd``, ``BTJD``, ...), else None."""
    if not tokens:
        return None
    first = str(tokens[0]).lower()
    for key in ("btjd", "bkjd"):
        if key in first:
            return key
    return None


def detect_time_format(time: np.ndarray, name: str = "table") -> str:
    """Time format of finite time stamps from their range (see the module docstring).

    Never 'btjd'; 'bkjd' only for a table starting before BTJD 1325 (TESS's first
    stamp), since later values could be either mission's.
    """
    lo, hi = float(np.min(time)), float(np.max(time))
    if 2.4e6 <= lo and hi < 2.5e6:
        return "bjd"
    if 1e4 <= lo and hi < 1e5:
        return "bjd-2400000"
    if 50.0 <= lo and hi <= 1700.0:
        if lo < TESS_FIRST_BTJD:
            return "bkjd"
        raise IngestError(
            f"{name}: times {lo:.6g} .. {hi:.6g} could be Kepler BKJD (BJD - 2454833, quarters 15-17) or "
            "TESS BTJD (BJD - 2457000, sectors 1-10), 5.8 yr apart; set time_format = bkjd or btjd "
            "(or name the column time_bkjd / time_btjd)"
        )
    raise IngestError(
        f"{name}: cannot tell the time format from times {lo:.6g} .. {hi:.6g} (expected BJD ~2.45e6, "
        "BJD-2400000 ~5e4 or BKJD ~120-1600 throughout); set time_format = bjd|bjd-2400000|bkjd|btjd"
    )


def to_catalogue_time(time: np.ndarray, time_format: str) -> np.ndarray:
    """Convert times to BJD - 2400000 [d]."""
    if time_format == "bjd":
        return time - BJD_REFERENCE
    if time_format == "bkjd":
        return time + BKJD_TO_CATALOGUE
    if time_format == "btjd":
        return time + BTJD_TO_CATALOGUE
    return time.copy()


def _hint_from_header(tokens) -> str | None:
    """Flux type named in a header line (second column preferred)."""
    if not tokens:
        return None
    candidates = [tokens[1]] if len(tokens) >= 2 else list(tokens)
    for token in candidates:
        token = token.lower()
        if "mmag" in token:
            return "mmag"
        if "mag" in token:
            return "mag"
        if "flux" in token:
            return "flux"
    return None


def detect_flux_type(values: np.ndarray, name: str = "table") -> tuple[str, str]:
    """Flux type of finite values from their median and spread.

    Returns
    -------
    (str, str)
        The type ('flux', 'mag' or 'mmag') and the reason, for the provenance.
    """
    with np.errstate(all="ignore"):  # huge garbage values may overflow: spread = inf is fine
        median = float(np.median(values))
        spread = 1.4826 * float(np.median(np.abs(values - median)))
    desc = f"median {median:.4g}, robust spread {spread:.3g}"
    if 0.5 <= median <= 2.0 and spread < 0.2:
        return "flux", f"{desc}: normalised flux"
    if median > 25.0 and float(np.min(values)) > 0:
        return "flux", f"{desc}: raw flux"
    if 5.0 <= median <= 25.0:
        return "mag", f"{desc}: apparent magnitude"
    if abs(median) < 0.5:
        if spread < 0.1:
            return "mag", f"{desc}: zero-centred with small spread, relative magnitude"
        return "mmag", f"{desc}: zero-centred with spread >= 0.1, mmag"
    raise IngestError(
        f"{name}: cannot tell whether column 2 is flux or magnitude ({desc}); "
        "set flux_type = flux|mag|mmag"
    )


def parse_table(text: str, name: str = "table", max_rows: int | None = None):
    """Parse the numeric rows of a text table held in memory (see :func:`parse_lines`).

    A line longer than :data:`MAX_LINE_CHARS` is an :class:`IngestError`, as in a streamed table.
    """
    lines = text.split("\n")
    if any(len(line) > MAX_LINE_CHARS for line in lines):
        raise IngestError(f"{name}: a line longer than {MAX_LINE_CHARS} characters: not a table")
    return parse_lines(lines, name, max_rows)


def parse_lines(lines, name: str = "table", max_rows: int | None = None):
    """Parse the numeric rows of a text table, line by line.

    Parameters
    ----------
    lines : iterable of str
        The table's lines (comments after ``#`` are dropped here).
    name : str, optional
        The table's name in messages.
    max_rows : int, optional
        Most data rows accepted; one more is an error, raised as soon as it
        is read (so a huge table costs no more than this many rows).

    Returns
    -------
    values : numpy.ndarray, shape (n, 2 or 3)
    header : list of str
        Header lines (non-numeric lines before the data).
    header_tokens : list of str
        Fields of the last header line.

    Raises
    ------
    IngestError
        No data rows; a row that does not parse (its line number is given);
        a row with another number of columns than the first; not 2 or 3
        columns; more than ``max_rows`` rows.
    """
    rows = array("d")  # 8 bytes a number, not a Python list of floats
    n_rows = 0
    header, header_tokens = [], []
    ncol = None
    for number, line in enumerate(lines, start=1):
        if "#" in line:
            line = line[: line.index("#")]
        if "," in line:  # comma-separated (spaces around the commas allowed)
            fields = [f.strip() for f in line.split(",")]
        else:
            fields = line.split()
        if not fields or not line.strip():
            continue
        content = line.strip()
        try:
            row = list(map(float, fields))
        except ValueError:
            if ncol is None:
                header.append(content[:200])
                header_tokens = [f for f in fields if f]
                if len(header) > _MAX_HEADER_LINES:
                    raise IngestError(
                        f"{name}: no numeric rows in the first {_MAX_HEADER_LINES} lines"
                    ) from None
                continue
            raise IngestError(
                f"{name}: line {number}: cannot parse {content[:80]!r} as {ncol} numbers"
            ) from None
        if ncol is None:
            if len(row) not in (2, 3):
                raise IngestError(
                    f"{name}: line {number}: expected 2 or 3 columns (time, flux or magnitude, "
                    f"optional error), found {len(row)}"
                )
            ncol = len(row)
        elif len(row) != ncol:
            raise IngestError(f"{name}: line {number}: found {len(row)} columns, expected {ncol} as above")
        n_rows += 1
        if max_rows is not None and n_rows > max_rows:
            raise IngestError(
                f"{name}: more than {max_rows} data rows (line {number}); a target may have at most "
                f"{max_rows} points (ingest.max_points)"
            )
        rows.extend(row)
    if not n_rows:
        raise IngestError(f"{name}: no numeric data rows (is it a light-curve table?)")
    return np.frombuffer(rows, dtype="float64").reshape(n_rows, ncol), header, header_tokens


def _clean(text: str) -> str:
    return text.replace("\u2212", "-").replace("\r", "")


class _Lines:
    """The decoded lines of a capped byte stream, one piece (1 MiB) at a time.

    NUL bytes, bytes that are not UTF-8 and lines longer than
    :data:`MAX_LINE_CHARS` are errors as soon as they are read; ``content``
    tells afterwards whether any line held more than white space and
    ``done`` whether the end was reached (an empty file, from a table
    without data rows).
    """

    def __init__(self, reader, name: str):
        self.reader, self.name, self.content, self.done = reader, name, False, False

    def __iter__(self):
        decoder = codecs.getincrementaldecoder("utf-8-sig")()
        consumed, rest = 0, ""
        while True:
            try:
                piece = self.reader.read()
            except ValueError as exc:  # over the cap, or a corrupt compressed stream
                raise IngestError(str(exc)) from None
            if b"\x00" in piece:
                raise IngestError(f"{self.name}: contains NUL bytes: binary data, not a text table")
            pending = decoder.getstate()[0]
            try:
                text = decoder.decode(piece, final=not piece)
            except UnicodeDecodeError as exc:
                offset = consumed - len(pending) + exc.start
                raise IngestError(f"{self.name}: not UTF-8 text (bad byte at offset {offset})") from None
            consumed += len(piece)
            lines = (rest + _clean(text)).split("\n")
            rest = lines.pop()
            if len(rest) > MAX_LINE_CHARS or any(len(line) > MAX_LINE_CHARS for line in lines):
                raise IngestError(f"{self.name}: a line longer than {MAX_LINE_CHARS} characters (before byte "
                                  f"{consumed}): not a light-curve table")
            for line in lines:
                self.content = self.content or bool(line.strip())
                yield line
            if not piece:
                self.content = self.content or bool(rest.strip())
                self.done = True
                yield rest
                return


def read_text(path, time_format=None, flux_type=None, max_file_mb: float = DEFAULT_MAX_FILE_MB,
              max_rows: int | None = None) -> Series:
    """Read a text light-curve table (see the module docstring for the rules).

    The file is streamed (decompressed as it goes, if gzip, xz or bzip2) and
    parsed a line at a time into 8-byte numbers, so its memory is ~24 bytes
    a row whatever the file's size, and a file over either cap is refused as
    soon as the cap is passed.

    Parameters
    ----------
    path : str or pathlib.Path
        The table.
    time_format : {'bjd', 'bjd-2400000', 'bkjd', 'btjd'}, optional
        Time scale of column 1; detected from the values if None (never as btjd).
    flux_type : {'flux', 'mag', 'mmag'}, optional
        What column 2 is; from the header or the values if None.
    max_file_mb : float, optional
        Most the file may hold, decompressed [MB = 1e6 bytes].
    max_rows : int, optional
        Most data rows accepted (default: no limit but ``max_file_mb``).

    Returns
    -------
    Series
        Times [BJD - 2400000], flux and flux_err [mmag] (normalised per
        quarter), quarters, provenance record, dropped counts (``non_finite``).

    Raises
    ------
    IngestError
        Empty, binary or non-UTF-8 file; unparseable rows (line named);
        wrong number of columns; undetectable time format or flux type; no
        finite values; non-positive median flux; larger than ``max_file_mb``
        or ``max_rows``.
    """
    path = Path(path)
    name = str(path)
    time_format = resolve_time_format(time_format)
    flux_type = resolve_flux_type(flux_type)
    try:
        with open_capped(path, max_bytes_of(max_file_mb)) as reader:  # plain, or gzip / xz / bzip2
            lines = _Lines(reader, name)
            try:
                values, header, tokens = parse_lines(lines, name, max_rows)
            except IngestError:
                if lines.content or not lines.done:
                    raise
                raise IngestError(f"{name}: empty file") from None
    except OSError as exc:
        raise IngestError(f"{name}: cannot read ({exc.strerror or exc})") from None
    return series_from_values(values, name, header, tokens, time_format, flux_type)


def series_from_values(values, name, header=(), tokens=(), time_format=None, flux_type=None) -> Series:
    """Turn parsed (time, value[, error]) rows into a normalised :class:`Series`."""
    n_rows = values.shape[0]
    notes = []
    time, value = values[:, 0], values[:, 1]
    err = values[:, 2] if values.shape[1] == 3 else np.full(n_rows, np.nan)
    finite = np.isfinite(time) & np.isfinite(value)
    if not finite.any():
        raise IngestError(f"{name}: all {n_rows} rows have NaN or infinite time or flux")
    time, value, err = time[finite], value[finite], err[finite]

    named = time_format_from_header(tokens) if time_format is None else None
    if named is not None:
        time_format, time_reason = named, f"from the column header {list(tokens)[:1]}"
    elif time_format is None:
        time_format = detect_time_format(time, name)
        time_reason = "detected from the values"
    else:
        time_reason = "given"
    with np.errstate(all="ignore"):
        t_cat = to_catalogue_time(time, time_format)

    hint = _hint_from_header(tokens)
    if flux_type is not None:
        flux_reason = "given"
    elif hint is not None:
        flux_type, flux_reason = hint, f"from the column header {list(tokens)[:3]}"
    else:
        flux_type, flux_reason = detect_flux_type(value, name)

    quarter = quarter_of(t_cat)
    flux = np.empty_like(value)
    flux_err = np.empty_like(value)
    with np.errstate(all="ignore"):
        for q in np.unique(quarter):
            sel = quarter == q
            v, e = value[sel], err[sel]
            med = float(np.median(v))
            if flux_type == "flux":
                if not med > 0:
                    raise IngestError(
                        f"{name}: flux column has median {med:g} (quarter {q}); a flux must be positive "
                        "to normalise. If it is a magnitude or mmag, set flux_type"
                    )
                flux[sel] = 1e3 * (v / med - 1.0)
                flux_err[sel] = 1e3 * e / med
            elif flux_type == "mag":
                flux[sel] = -1e3 * (v - med)  # brighter = smaller magnitude = positive mmag
                flux_err[sel] = 1e3 * e
            else:
                flux[sel] = v - med
                flux_err[sel] = e
    ok = np.isfinite(t_cat) & np.isfinite(flux)
    n_non_finite = int(n_rows - ok.sum())
    if not ok.any():
        raise IngestError(f"{name}: no finite values left after converting to mmag")
    if np.any(np.diff(t_cat[ok]) < 0):
        notes.append("rows not in time order; sorted")
    record = {
        "format": "text",
        "time_format": time_format,
        "time_format_reason": time_reason,
        "flux_type": flux_type,
        "flux_type_reason": flux_reason,
        "columns": int(values.shape[1]),
        "header": list(header)[:5],
        "notes": notes,
        "n_rows": int(n_rows),
        "n_kept": int(ok.sum()),
    }
    return Series(
        time=t_cat[ok],
        flux=flux[ok],
        flux_err=np.where(np.isfinite(flux_err[ok]), flux_err[ok], np.nan),
        quarter=quarter[ok].astype("int16"),
        record=record,
        dropped={"non_finite": n_non_finite},
        n_rows=int(n_rows),
    )
