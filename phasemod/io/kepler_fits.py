"""Reader for Kepler light-curve FITS files (``kplr*_llc.fits``).

Two layouts are understood:

* **modern** (MAST, data releases >= 7, e.g. DR25): primary header with
  ``KEPLERID`` and ``QUARTER``; extension ``LIGHTCURVE`` with ``TIME``
  (BKJD = BJD - 2454833, TDB), ``PDCSAP_FLUX``/``SAP_FLUX`` (+ ``_ERR``) [e-/s]
  and ``SAP_QUALITY`` (bit flags).  Time is ``TIME + BJDREFI + BJDREFF``.
* **legacy** (2010 releases, e.g. ``kplr000757076-2009166043257_llc.fits``):
  extension ``light curve`` with ``barytime``, ``ap_raw_flux``,
  ``ap_corr_flux`` [e-/cadence], no quality column, gaps as -inf.  Its header
  documents the time stamp: ``barytime - timcorr/86400 - 0.5 = UTC MJD``, so
  ``barytime`` is the barycentric Julian date *on the UTC scale* minus 2400000
  (``STARTBJD`` "barycentric start (JD - 2400000 days)").  Modern files are on
  TDB; we convert by adding TDB - UTC = (TAI - UTC) + 32.184 s (66.184 s in
  2009-2012; TDB - TT, < 2 ms, is neglected).  ``ap_corr_flux`` (the corrected
  flux of that release) plays the part of PDCSAP_FLUX, ``ap_raw_flux`` of SAP_FLUX.

Each file (one quarter) is normalised on its own: flux [mmag] = 1e3 (F / median F - 1).
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import erfa
import numpy as np
from astropy.io import fits

from phasemod.constants import BJD_REFERENCE, BKJD_OFFSET, DAY
from phasemod.io.errors import IngestError, Series
from phasemod.io.fits_structure import DEFAULT_MAX_FILE_MB, max_bytes_of, read_fits_bytes, read_fits_headers
from phasemod.io.quarters import quarter_of

#: Kepler quality bits (SAP_QUALITY), after the Kepler Archive Manual
#: (KDMC-10008-006, Table 2-3).
KEPLER_QUALITY_FLAGS = {
    1: "attitude tweak",
    2: "safe mode",
    4: "coarse point",
    8: "Earth point",
    16: "reaction-wheel zero crossing",
    32: "desaturation event (momentum dump)",
    64: "Argabrightening on this channel",
    128: "cosmic ray in the optimal aperture",
    256: "manual exclude",
    512: "reserved",
    1024: "sudden sensitivity dropout",
    2048: "impulsive outlier removed before cotrending",
    4096: "Argabrightening on the whole CCD",
    8192: "cosmic ray in the collateral data",
    16384: "detector anomaly",
    32768: "no fine point",
    65536: "no data",
    131072: "rolling band in the optimal aperture",
    262144: "rolling band in the full mask",
    524288: "possible thruster firing (K2)",
    1048576: "thruster firing (K2)",
}

#: Default quality bitmask, 121199 = 1 + 2 + 4 + 8 + 32 + 64 + 256 + 2048 +
#: 4096 + 16384 + 32768 + 65536: cadences taken while the pointing was off or
#: disturbed (attitude tweak, safe mode, coarse point, Earth point,
#: desaturation, no fine point), with scattered light or detector trouble
#: (Argabrightening on the channel or CCD, detector anomaly), excluded by hand,
#: flagged as impulsive outliers, or with no data.  Not masked: reaction-wheel
#: zero crossings, cosmic rays (already corrected by the pipeline), sudden
#: sensitivity dropouts (corrected by PDC) and rolling bands (ppm-level, far
#: below delta Scuti amplitudes), which would remove good data.
DEFAULT_QUALITY_BITMASK = 1 | 2 | 4 | 8 | 32 | 64 | 256 | 2048 | 4096 | 16384 | 32768 | 65536

#: Named bitmasks accepted by ``quality_bitmask``.
NAMED_BITMASKS = {"default": DEFAULT_QUALITY_BITMASK, "none": 0, "all": sum(KEPLER_QUALITY_FLAGS)}

#: ``flux_column`` choice -> (modern column, legacy column).
FLUX_COLUMNS = {"pdcsap": ("PDCSAP_FLUX", "ap_corr_flux"), "sap": ("SAP_FLUX", "ap_raw_flux")}

# Short cadence is 58.85 s; long cadence 1765.5 s.  Anything sampled faster
# than this (days) is short cadence.
_SHORT_CADENCE_MAX_STEP = 0.005


def parse_bitmask(quality_bitmask, named: dict, setting: str = "quality_bitmask") -> int:
    """A quality bitmask given as an int, digits or one of the names of ``named``, as an int.

    Parameters
    ----------
    quality_bitmask : int or str
        The value.
    named : dict
        Name -> bitmask (the mission's, e.g. :data:`NAMED_BITMASKS`).
    setting : str, optional
        The setting's name in error messages.

    Raises
    ------
    IngestError
        An unknown name, not an integer, or negative.
    """
    if isinstance(quality_bitmask, str):
        key = quality_bitmask.strip().lower()
        if key.isdigit():
            return int(key)
        if key not in named:
            raise IngestError(f"{setting} {quality_bitmask!r}: use an integer or one of {sorted(named)}")
        return named[key]
    try:
        value = int(quality_bitmask)
    except (TypeError, ValueError):
        raise IngestError(f"{setting} {quality_bitmask!r} is not an integer") from None
    if value < 0:
        raise IngestError(f"{setting} must be non-negative, got {value}")
    return value


def resolve_bitmask(quality_bitmask) -> int:
    """Turn ``quality_bitmask`` (int or 'default' / 'none' / 'all') into an int."""
    return parse_bitmask(quality_bitmask, NAMED_BITMASKS)


def resolve_flux_column(flux_column: str) -> str:
    """Normalise ``flux_column`` ('pdcsap', 'PDCSAP_FLUX', 'sap', ...) to 'pdcsap' or 'sap'."""
    key = str(flux_column).strip().lower().removesuffix("_flux")
    if key not in FLUX_COLUMNS:
        raise IngestError(f"flux_column {flux_column!r}: use 'pdcsap' (PDCSAP_FLUX) or 'sap' (SAP_FLUX)")
    return key


def _cadence_word(value) -> str:
    text = str(value or "").lower()
    if "short" in text:
        return "short"
    if "long" in text:
        return "long"
    return "unknown"


def cadence_from_name(path) -> str:
    """'short' for ``*slc.fits``, 'long' for ``*llc.fits``, else 'unknown'."""
    name = Path(path).name.lower().removesuffix(".gz")
    if name.endswith("slc.fits"):
        return "short"
    if name.endswith("llc.fits"):
        return "long"
    return "unknown"


def fits_cadence(path) -> str:
    """Cadence of a Kepler FITS file from its name, else its headers, without reading the data.

    ``*slc.fits`` is short and ``*llc.fits`` long cadence (the archive's names);
    otherwise the headers decide (``OBSMODE`` in modern files, ``DATATYPE`` in
    legacy ones); 'unknown' if neither says (also for unreadable files, which
    the reader then rejects with its own message).  The reader checks the
    headers again, so a long-cadence name on short-cadence data is still caught.
    """
    words = {cadence_from_name(path)}
    if words != {"unknown"}:
        return words.pop()
    try:
        # The first two headers only, each bounded (a junk file costs a few kilobytes, not a scan).
        for cards in read_fits_headers(path, 2, max_bytes_of(DEFAULT_MAX_FILE_MB)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                header = fits.Header.fromstring(cards.decode("ascii", errors="replace"))
            for key in ("OBSMODE", "DATATYPE"):
                if key in header:
                    words.add(_cadence_word(header[key]))
    except Exception:  # unreadable: let the reader report it
        pass
    if "short" in words:
        return "short"
    if "long" in words:
        return "long"
    return "unknown"


def _open(path: Path, max_bytes: int):
    """Open a FITS file whose structure and size are checked first, turning astropy's warnings into errors.

    :func:`phasemod.io.fits_structure.read_fits_bytes` walks the headers on
    the stream (decompressing a gzip as it goes) and refuses, before reading
    further, what is not FITS, junk without an ``END`` card, headers that
    announce more than ``max_bytes`` [bytes], a short file and bytes after the
    last HDU; astropy then parses bytes of a known, bounded structure.
    """
    try:
        raw, _ = read_fits_bytes(path, max_bytes)
    except OSError as exc:
        raise IngestError(f"{path}: cannot read ({exc.strerror or exc})") from None
    hdul = None
    try:
        with warnings.catch_warnings():
            # filterwarnings puts each new filter first: the errors must come last.
            warnings.filterwarnings("ignore")  # non-standard cards in old files are harmless
            for pattern in ("(?s).*truncated", "(?s).*corrupt", "(?s).*[Cc]hecksum verification failed",
                            "(?s).*[Dd]atasum verification failed"):
                warnings.filterwarnings("error", message=pattern)
            # Read from memory: astropy leaves the file open when it fails half-way.
            hdul = fits.open(io.BytesIO(raw), memmap=False, checksum=True)
            for hdu in hdul:  # touch every HDU's data, so a short file fails here
                _ = hdu.data
            return hdul
    except Warning as exc:
        if hdul is not None:
            hdul.close()
        text = " ".join(str(exc).split())
        checksum = "sum verification" in text
        problem = "corrupt (checksum verification failed)" if checksum else "truncated or corrupt"
        raise IngestError(f"{path}: FITS file is {problem}: {text[:200]}") from None
    except Exception as exc:  # astropy raises OSError, ValueError, TypeError, ... on garbage
        if hdul is not None:
            hdul.close()
        detail = f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"
        raise IngestError(f"{path}: not a readable FITS file {detail}") from None


#: Public name of the checked FITS opener, for the other FITS readers of this package (TESS).
open_fits = _open


def header_value(headers, key, kind=float):
    """The first of ``headers`` that has ``key`` (not blank): its value as ``kind``; None where missing or not one.

    A float that is not finite counts as missing.
    """
    for header in headers:
        if key in header and header[key] not in (None, ""):
            try:
                value = kind(str(header[key]).strip())
            except ValueError:
                return None
            if kind is float and not np.isfinite(value):
                return None
            return value
    return None


def _header_int(headers, key):
    return header_value(headers, key, int)


def _header_float(header, key):
    """``header[key]`` as a float; None (JSON null in the provenance) where missing, blank or not a number."""
    try:
        value = float(str(header[key]).strip()) if key in header else np.nan
    except ValueError:
        value = np.nan
    return value if np.isfinite(value) else None


def _star_keys(primary) -> dict:
    """The star's catalogue values in the primary header: ``RA_OBJ``, ``DEC_OBJ`` [deg] and ``KEPMAG`` [mag].

    The 2010 legacy files may lack them: None then, never an error.
    """
    return {"ra_obj": _header_float(primary, "RA_OBJ"), "dec_obj": _header_float(primary, "DEC_OBJ"),
            "kepmag": _header_float(primary, "KEPMAG")}


def check_monotonic(path: Path, time: np.ndarray, unit: str, piece: str = "Kepler quarter",
                    mission: str = "Kepler") -> None:
    """A file's finite time stamps must strictly increase (NaN stamps are gaps).

    ``unit`` names the time column in the message, ``piece`` (a Kepler quarter, a TESS sector)
    and ``mission`` what the file should have been.
    """
    finite = np.flatnonzero(np.isfinite(time))
    step = np.diff(time[finite])
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        i, j = finite[bad[0]], finite[bad[0] + 1]
        raise IngestError(
            f"{path}: time stamps are not increasing: row {j + 1} ({unit} {time[j]:.6f}) follows "
            f"row {i + 1} ({unit} {time[i]:.6f}); {bad.size} such step(s). A {piece} must be "
            f"in time order, so the file is corrupt or not a {mission} light curve"
        )


def check_time_header(path: Path, header, notes: list) -> None:
    """``TIMEUNIT`` must be days (an error otherwise); a ``TIMESYS`` other than TDB is noted."""
    unit = str(header.get("TIMEUNIT", "d")).strip().lower()
    if unit not in ("d", "day", "days"):
        raise IngestError(f"{path}: TIMEUNIT is {header.get('TIMEUNIT')!r}; expected 'd' (days)")
    timesys = str(header.get("TIMESYS", "TDB")).strip().upper()
    if timesys != "TDB":
        notes.append(f"TIMESYS is {timesys!r}, not TDB; times used as given")


def flux_error(data, names: dict, err_options, n_rows: int, notes: list):
    """The first of the error columns ``err_options`` the table has: (values, column name); NaN and None if none."""
    err_name = next((names[c] for c in err_options if c in names), None)
    if err_name is None:
        notes.append(f"no {'/'.join(err_options)} column; flux_err set to NaN")
        return np.full(n_rows, np.nan), None
    return np.asarray(data[err_name], dtype="float64"), err_name


def flag_counts(quality: np.ndarray, bitmask: int, flags) -> dict:
    """Cadences flagged by each bit of ``flags`` that ``bitmask`` masks (bits that occur only), as {str(bit): n}."""
    out = {}
    for bit in flags:
        n = int(((quality & bit) != 0).sum())
        if n and bit & bitmask:
            out[str(bit)] = n
    return out


def read_kepler_fits(path, flux_column: str = "pdcsap", quality_bitmask=DEFAULT_QUALITY_BITMASK,
                     max_file_mb: float = DEFAULT_MAX_FILE_MB, max_rows: int | None = None) -> Series:
    """Read one Kepler long- or short-cadence FITS light curve (one quarter).

    Parameters
    ----------
    path : str or pathlib.Path
        The FITS file (modern MAST layout or the 2010 legacy layout, see the
        module docstring).
    flux_column : {'pdcsap', 'sap'}, optional
        PDCSAP_FLUX (default) or SAP_FLUX (legacy: ap_corr_flux / ap_raw_flux).
    quality_bitmask : int or {'default', 'none', 'all'}, optional
        Cadences with ``SAP_QUALITY & quality_bitmask != 0`` are dropped
        (default :data:`DEFAULT_QUALITY_BITMASK` = 121199).
    max_file_mb : float, optional
        Most the file may hold, decompressed [MB = 1e6 bytes]; its headers
        are checked against this before its data is read.
    max_rows : int, optional
        Most rows the light-curve table may have (checked before its columns are converted).

    Returns
    -------
    Series
        Times [BJD - 2400000, TDB], flux and flux_err [mmag] normalised to this
        file's median, the quarter, the file's provenance record and the
        points dropped by reason (``quality_flag``, ``non_finite``).  The
        record holds the star's primary-header values: ``kepler_id``
        (``KEPLERID``), ``ra_obj`` and ``dec_obj`` (``RA_OBJ``, ``DEC_OBJ``
        [deg]) and ``kepmag`` (``KEPMAG`` [mag]), None where the header has
        none.

    Raises
    ------
    IngestError
        Unreadable, truncated or corrupt file; larger than ``max_file_mb``;
        bytes after its last HDU (a padded download); more than ``max_rows``
        rows; unknown layout or missing
        columns; no rows; every cadence flagged; no finite flux; time going
        backwards; non-positive median flux.
    """
    path = Path(path)
    key = resolve_flux_column(flux_column)
    bitmask = resolve_bitmask(quality_bitmask)
    hdul = _open(path, max_bytes_of(max_file_mb))
    try:
        tables = [h for h in hdul[1:] if isinstance(h, fits.BinTableHDU)]
        modern = [h for h in tables if str(h.name).upper() == "LIGHTCURVE"]
        legacy = [h for h in tables if "barytime" in [c.lower() for c in h.columns.names]]
        for table in (modern or legacy)[:1]:
            n_rows = int(table.header.get("NAXIS2", 0))
            if max_rows is not None and n_rows > max_rows:
                raise IngestError(
                    f"{path}: {n_rows} rows, more than the {max_rows} points a target may have "
                    "(ingest.max_points)"
                )
        if modern:
            return _read_modern(path, hdul[0].header, modern[0], key, bitmask)
        if legacy:
            return _read_legacy(path, hdul[0].header, legacy[0], key)
        found = {str(h.name): list(h.columns.names)[:10] for h in tables}
        raise IngestError(
            f"{path}: not a Kepler light-curve layout: expected an extension 'LIGHTCURVE' with "
            "TIME, PDCSAP_FLUX, SAP_QUALITY (modern MAST) or a table with barytime, ap_corr_flux "
            f"(2010 legacy); found tables {found or 'none'}"
        )
    finally:
        hdul.close()


def _columns(path: Path, table, wanted: dict) -> dict:
    """Map wanted logical names to the table's column names (case-insensitive)."""
    names = {c.upper(): c for c in table.columns.names}
    out, missing = {}, []
    for logical, options in wanted.items():
        hit = next((names[o.upper()] for o in options if o.upper() in names), None)
        if hit is None:
            missing.append("/".join(options))
        out[logical] = hit
    if missing:
        raise IngestError(
            f"{path}: wrong columns in extension {table.name!r}: missing {missing}; "
            f"has {list(table.columns.names)}"
        )
    return out


def check_not_all_flagged(path, flagged: np.ndarray, n_rows: int, bitmask, setting: str = "quality_bitmask"):
    """An error where every one of a file's ``n_rows`` cadences is flagged."""
    if n_rows and flagged.all():
        raise IngestError(
            f"{path}: every one of the {n_rows} cadences is flagged by quality bitmask "
            f"{bitmask}; nothing to read (try a smaller {setting})"
        )


def finish_series(path, time_cat, flux, err, flagged, quarter, record, n_rows, **columns) -> Series:
    """Drop flagged and non-finite points, normalise to the median [mmag], build the Series.

    Parameters
    ----------
    path : pathlib.Path
        The file (messages).
    time_cat : numpy.ndarray
        Times [BJD - 2400000].
    flux, err : numpy.ndarray
        The flux column and its error (any unit; normalised here).
    flagged : numpy.ndarray of bool
        Cadences masked by the quality bitmask.
    quarter : int or None
        The file's Kepler quarter (None: from the times; TESS: -1).
    record : dict
        The provenance record; gets ``n_rows``, ``n_kept``, ``median_flux``.
    n_rows : int
        Rows of the table.
    **columns
        Per-point arrays of the file's ``n_rows`` rows (TESS ``sector``, ``cadence``), kept where the points are.

    Raises
    ------
    IngestError
        No unflagged point with finite time and flux; median flux <= 0.
    """
    dropped = {"quality_flag": int(flagged.sum())}
    finite = np.isfinite(time_cat) & np.isfinite(flux)
    keep = finite & ~flagged
    dropped["non_finite"] = int((~finite & ~flagged).sum())
    if not keep.any():
        raise IngestError(
            f"{path}: all {int((~flagged).sum())} unflagged cadences have NaN time or "
            f"{record['flux_column']}; nothing to read"
        )
    median = float(np.median(flux[keep]))
    if not median > 0:
        raise IngestError(f"{path}: median {record['flux_column']} is {median:g} (must be > 0 to normalise)")
    record.update(n_rows=int(n_rows), n_kept=int(keep.sum()), median_flux=median)
    err = np.where(np.isfinite(err), err, np.nan)
    if quarter is not None:
        q = np.full(int(keep.sum()), quarter, dtype="int16")
    else:
        q = quarter_of(time_cat[keep])
    return Series(
        time=time_cat[keep],
        flux=1e3 * (flux[keep] / median - 1.0),
        flux_err=1e3 * err[keep] / median,
        quarter=q,
        record=record,
        dropped=dropped,
        n_rows=int(n_rows),
        **{name: np.asarray(values)[keep] for name, values in columns.items()},
    )


def _finish(path, time_cat, flux, err, flagged, quarter, record, n_rows) -> Series:
    check_not_all_flagged(path, flagged, n_rows, record.get("quality_bitmask"))
    return finish_series(path, time_cat, flux, err, flagged, quarter, record, n_rows)


def _cadence_of(headers, time, path) -> str:
    words = {cadence_from_name(path)}
    for header in headers:
        for key in ("OBSMODE", "DATATYPE"):
            if key in header:
                words.add(_cadence_word(header[key]))
    if "short" in words:
        return "short"
    if "long" in words:
        return "long"
    finite = time[np.isfinite(time)]
    if finite.size > 1:
        return "short" if np.median(np.diff(finite)) < _SHORT_CADENCE_MAX_STEP else "long"
    return "unknown"


def _read_modern(path: Path, primary, table, key: str, bitmask: int) -> Series:
    header = table.header
    flux_name = FLUX_COLUMNS[key][0]
    wanted = {"time": ["TIME"], "flux": [flux_name], "quality": ["SAP_QUALITY", "QUALITY"]}
    cols = _columns(path, table, wanted)
    names = {c.upper(): c for c in table.columns.names}
    data = table.data
    n_rows = 0 if data is None else len(data)
    if n_rows == 0:
        raise IngestError(f"{path}: the LIGHTCURVE table has no rows")
    notes = []
    check_time_header(path, header, notes)
    bjdrefi = _header_int([header, primary], "BJDREFI")
    if bjdrefi is None:
        bjdrefi = int(BKJD_OFFSET)
        notes.append("no BJDREFI in the header; assumed 2454833 (BKJD)")
    bjdreff = float(header.get("BJDREFF", primary.get("BJDREFF", 0.0)) or 0.0)

    time = np.asarray(data[cols["time"]], dtype="float64")
    check_monotonic(path, time, "TIME")
    flux = np.asarray(data[cols["flux"]], dtype="float64")
    err, _ = flux_error(data, names, [flux_name + "_ERR"], n_rows, notes)
    quality = np.asarray(data[cols["quality"]]).astype("int64")
    flagged = (quality & bitmask) != 0

    quarter = _header_int([primary, header], "QUARTER")
    if quarter is None:
        notes.append("no QUARTER keyword; quarter taken from the time stamps")
    # Offsets added in this order keep float64 precision: ~1e-9 d.
    time_cat = (float(bjdrefi) - BJD_REFERENCE) + bjdreff + time

    record = {
        "format": "kepler_fits",
        "layout": "modern",
        "kepler_id": _header_int([primary, header], "KEPLERID"),
        **_star_keys(primary),
        "quarter": quarter,
        "cadence": _cadence_of([primary, header], time, path),
        "flux_column": cols["flux"],
        "quality_bitmask": bitmask,
        "flagged_by_bit": flag_counts(quality, bitmask, KEPLER_QUALITY_FLAGS),
        "notes": notes,
    }
    return _finish(path, time_cat, flux, err, flagged, quarter, record, n_rows)


def _tdb_minus_utc(jd_utc: float) -> float:
    """TDB - UTC [s] at a UTC Julian date: (TAI - UTC) + 32.184 s (TDB - TT neglected)."""
    year, month, day, frac = erfa.jd2cal(float(jd_utc), 0.0)
    return float(erfa.dat(int(year), int(month), int(day), float(frac))) + 32.184


def _read_legacy(path: Path, primary, table, key: str) -> Series:
    header = table.header
    flux_name = FLUX_COLUMNS[key][1]
    err_name = flux_name.replace("_flux", "_err")
    cols = _columns(path, table, {"time": ["barytime"], "flux": [flux_name], "err": [err_name]})
    data = table.data
    n_rows = 0 if data is None else len(data)
    if n_rows == 0:
        raise IngestError(f"{path}: the legacy light-curve table has no rows")

    barytime = np.asarray(data[cols["time"]], dtype="float64")
    finite = barytime[np.isfinite(barytime)]
    # The layout is only understood if barytime is a JD - 2400000 (the header
    # comment "barytime - timcorr/86400 - 0.5 = utc mjd" says so).
    if finite.size == 0 or not (2e4 < finite.min() and finite.max() < 1e5):
        raise IngestError(
            f"{path}: legacy Kepler layout (barytime, ap_corr_flux) but barytime values "
            f"{finite.min() if finite.size else 'none'}..{finite.max() if finite.size else ''} are not "
            "JD - 2400000 as that layout documents; refusing to guess the time convention"
        )
    check_monotonic(path, barytime, "barytime")
    # barytime is a barycentric JD on the UTC scale; modern files use TDB.
    offset_s = _tdb_minus_utc(float(np.median(finite)) + BJD_REFERENCE)
    time_cat = barytime + offset_s / DAY
    flux = np.asarray(data[cols["flux"]], dtype="float64")
    err = np.asarray(data[cols["err"]], dtype="float64")
    quarter = _header_int([header, primary], "QUARTER")
    notes = [
        "2010 legacy layout: barytime is BJD(UTC) - 2400000 (header: barytime - timcorr/86400 - 0.5 = "
        f"UTC MJD); converted to TDB by adding TDB - UTC = {offset_s:.3f} s",
        f"{cols['flux']} used as the {'PDCSAP' if key == 'pdcsap' else 'SAP'} flux; no quality column "
        "(gaps are -inf and dropped as non-finite)",
    ]
    record = {
        "format": "kepler_fits",
        "layout": "legacy-2010",
        "kepler_id": _header_int([primary, header], "KEPLERID"),
        **_star_keys(primary),
        "quarter": quarter,
        "cadence": _cadence_of([primary, header], barytime, path),
        "flux_column": cols["flux"],
        "quality_bitmask": None,
        "tdb_minus_utc_s": offset_s,
        "notes": notes,
    }
    flagged = np.zeros(n_rows, dtype=bool)
    return _finish(path, time_cat, flux, err, flagged, quarter, record, n_rows)
