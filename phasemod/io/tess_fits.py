"""Reader for TESS light-curve FITS files: SPOC 2-min and 20-s, and the FFI light curves (TESS-SPOC, QLP).

Three layouts are understood, each one sector per file:

* **SPOC** target light curves (``tess{stamp}-s{sector}-{tic16}-{scid}-s_lc.fits`` at
  2 min, ``..._fast-lc.fits`` at 20 s) and the **TESS-SPOC** FFI light curves
  (``hlsp_tess-spoc_tess_phot_{tic16}-s{sector}_tess_v1_lc.fits``, 30 min, 10 min
  or 200 s): primary header with ``TELESCOP = 'TESS'``, ``TICID``, ``SECTOR``,
  ``TESSMAG``, ``RA_OBJ``, ``DEC_OBJ``; extension ``LIGHTCURVE`` with ``TIME``
  (BTJD = BJD - 2457000, TDB), ``PDCSAP_FLUX``/``SAP_FLUX`` (+ ``_ERR``) [e-/s] and
  ``QUALITY`` (bit flags); ``BJDREFI = 2457000``, ``BJDREFF``, ``TIMEDEL`` [d].
* **QLP** (MIT Quick-Look Pipeline) FFI light curves
  (``hlsp_qlp_tess_ffi_s{sector}-{tic16}_tess_v01_llc.fits``): the same headers;
  ``LIGHTCURVE`` with ``TIME``, ``SAP_FLUX`` (normalised), the detrended
  ``KSPSAP_FLUX``/``KSPSAP_FLUX_ERR`` (sectors 1-55) or ``DET_FLUX``/``DET_FLUX_ERR``
  (sectors 56 on), and ``QUALITY``.  As in lightkurve, ``SAP_FLUX`` is read by
  default, with the ``KSPSAP``/``DET`` error column.

Time is ``TIME + BJDREFI + BJDREFF - 2400000`` (BJD - 2400000, phasemod's time
convention): the conversion from BTJD is explicit, never guessed.  Cadences with
``QUALITY & bitmask`` are dropped, with lightkurve's default TESS bitmask (17087 =
attitude tweak, safe mode, coarse point, Earth point, Argabrightening, momentum
dump, manual exclude, impulsive outlier, bad calibration).  Each file (one sector) is normalised on its own: flux [mmag] =
1e3 (F / median F - 1).  The file's cadence (``TIMEDEL``, else the median step)
and its Nyquist frequency go into the provenance record and, per point, into
the light curve's ``sector`` and ``cadence`` columns
(:mod:`phasemod.io.canonical`).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from astropy.io import fits

from phasemod.constants import BJD_REFERENCE, BTJD_OFFSET, DAY
from phasemod.io.errors import IngestError, Series
from phasemod.io.fits_structure import DEFAULT_MAX_FILE_MB, max_bytes_of, read_fits_headers
from phasemod.io.kepler_fits import (
    check_monotonic,
    check_not_all_flagged,
    check_time_header,
    finish_series,
    flag_counts,
    flux_error,
    header_value,
    open_fits,
    parse_bitmask,
)

__all__ = [
    "TESS_QUALITY_FLAGS",
    "DEFAULT_TESS_BITMASK",
    "TESS_NAMED_BITMASKS",
    "QLP_FLUX_COLUMNS",
    "resolve_tess_bitmask",
    "is_tess_fits",
    "read_tess_fits",
    "sector_table",
]

#: TESS quality bits (``QUALITY``), after the TESS Science Data Products Description
#: Document (EXP-TESS-ARC-ICD-0014) and lightkurve's ``TessQualityFlags``.
TESS_QUALITY_FLAGS = {
    1: "attitude tweak",
    2: "safe mode",
    4: "coarse point",
    8: "Earth point",
    16: "Argabrightening",
    32: "desaturation event (momentum dump)",
    64: "cosmic ray in the optimal aperture",
    128: "manual exclude",
    256: "discontinuity corrected",
    512: "impulsive outlier",
    1024: "cosmic ray in collateral data",
    2048: "stray light (flagged by hand)",
    4096: "stray light (SPOC background threshold); QLP sectors 1-55: low precision",
    8192: "planet-search exclude",
    16384: "bad calibration exclude",
    32768: "insufficient targets for error correction",
}

#: lightkurve's default TESS bitmask (``TessQualityFlags.DEFAULT_BITMASK`` of lightkurve 2.5 and
#: 2.6), 17087 = 1 + 2 + 4 + 8 + 16 + 32 + 128 + 512 + 16384: cadences that are definitely useless
#: (attitude tweak, safe mode, coarse point, Earth point, Argabrightening, momentum dump, manual
#: exclude, impulsive outlier, bad calibration).  Older lightkurve masked 175 (without 16, 512, 16384).
DEFAULT_TESS_BITMASK = 1 | 2 | 4 | 8 | 16 | 32 | 128 | 512 | 16384

#: Named TESS bitmasks, as lightkurve's: ``hard`` adds cosmic rays and both stray-light flags
#: (known to remove good data), ``hardest`` every flag.
TESS_NAMED_BITMASKS = {
    "default": DEFAULT_TESS_BITMASK,
    "hard": DEFAULT_TESS_BITMASK | 64 | 1024 | 2048 | 4096,
    "hardest": 65535,
    "none": 0,
    "all": 65535,
}

#: ``qlp_flux_column`` choice -> (column in sectors 1-55, column in sectors 56 on).
QLP_FLUX_COLUMNS = {"sap": ("SAP_FLUX", "SAP_FLUX"), "kspsap": ("KSPSAP_FLUX", "DET_FLUX")}
#: QLP error columns (the SAP flux has none of its own): sectors 1-55, sectors 56 on.
_QLP_ERR = ("KSPSAP_FLUX_ERR", "DET_FLUX_ERR")
_FLUX = {"pdcsap": "PDCSAP_FLUX", "sap": "SAP_FLUX"}


def resolve_tess_bitmask(quality_bitmask) -> int:
    """``quality_bitmask`` (int or 'default' / 'hard' / 'hardest' / 'none') as an int."""
    return parse_bitmask(quality_bitmask, TESS_NAMED_BITMASKS, "tess_quality_bitmask")


def _resolve_qlp(choice) -> str:
    key = str(choice).strip().lower().removesuffix("_flux")
    if key in ("det",):
        key = "kspsap"
    if key not in QLP_FLUX_COLUMNS:
        raise IngestError(f"qlp_flux_column {choice!r}: use 'sap' (SAP_FLUX) or 'kspsap' (KSPSAP_FLUX / DET_FLUX)")
    return key


def is_tess_fits(path) -> bool:
    """True if a FITS file's primary header says ``TELESCOP = 'TESS'`` (read without its data)."""
    try:
        for cards in read_fits_headers(path, 1, max_bytes_of(DEFAULT_MAX_FILE_MB)):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                header = fits.Header.fromstring(cards.decode("ascii", errors="replace"))
            return str(header.get("TELESCOP", "")).strip().upper() == "TESS"
    except Exception:  # unreadable: the Kepler reader reports it
        return False
    return False


def _product(path: Path, primary, names) -> str:
    """'spoc', 'tess-spoc' or 'qlp', from the columns, the file name and the primary header."""
    name = path.name.lower()
    origin = str(primary.get("ORIGIN", "")).upper()
    if "KSPSAP_FLUX" in names or "DET_FLUX" in names or name.startswith("hlsp_qlp") or "QLP" in origin:
        return "qlp"
    if name.startswith("hlsp_tess-spoc"):
        return "tess-spoc"
    return "spoc"


def read_tess_fits(path, flux_column: str = "pdcsap", quality_bitmask=DEFAULT_TESS_BITMASK,
                   qlp_flux_column: str = "sap", max_file_mb: float = DEFAULT_MAX_FILE_MB,
                   max_rows: int | None = None) -> Series:
    """Read one TESS light-curve FITS file (one sector, SPOC, TESS-SPOC or QLP layout).

    Parameters
    ----------
    path : str or pathlib.Path
        The FITS file.
    flux_column : {'pdcsap', 'sap'}, optional
        SPOC and TESS-SPOC files: PDCSAP_FLUX (default) or SAP_FLUX.
    quality_bitmask : int or {'default', 'hard', 'hardest', 'none'}, optional
        Cadences with ``QUALITY & quality_bitmask != 0`` are dropped (default
        :data:`DEFAULT_TESS_BITMASK` = 17087, lightkurve's).
    qlp_flux_column : {'sap', 'kspsap'}, optional
        QLP files: SAP_FLUX (default, as lightkurve) or the detrended KSPSAP_FLUX
        (DET_FLUX from sector 56).
    max_file_mb : float, optional
        Most the file may hold [MB = 1e6 bytes], checked from its headers first.
    max_rows : int, optional
        Most rows the light-curve table may have.

    Returns
    -------
    Series
        Times [BJD - 2400000, TDB], flux and flux_err [mmag] normalised to this
        sector's median, quarter -1, ``sector`` and ``cadence`` [s] of every
        point, and the provenance record: ``format`` 'tess_fits', ``product``,
        ``tic_id``, ``sector``, ``camera``, ``ccd``, ``ra_obj``, ``dec_obj``,
        ``tessmag``, ``cadence_s``, ``nyquist`` [c/d], ``flux_column``,
        ``quality_bitmask``, ``flagged_by_bit``.

    Raises
    ------
    IngestError
        Unreadable or corrupt file; no ``LIGHTCURVE`` table or missing columns;
        TIMEUNIT not days; BJDREFI not 2457000 (not BTJD); no rows; every
        cadence flagged; no finite flux; time going backwards; median flux <= 0.
    """
    path = Path(path)
    key = str(flux_column).strip().lower().removesuffix("_flux")
    if key not in _FLUX:
        raise IngestError(f"flux_column {flux_column!r}: use 'pdcsap' (PDCSAP_FLUX) or 'sap' (SAP_FLUX)")
    qlp_key = _resolve_qlp(qlp_flux_column)
    bitmask = resolve_tess_bitmask(quality_bitmask)
    hdul = open_fits(path, max_bytes_of(max_file_mb))
    try:
        primary = hdul[0].header
        tables = [h for h in hdul[1:] if isinstance(h, fits.BinTableHDU)]
        lc_tables = [h for h in tables if str(h.name).upper() == "LIGHTCURVE"]
        if not lc_tables:
            found = {str(h.name): list(h.columns.names)[:10] for h in tables}
            raise IngestError(f"{path}: not a TESS light-curve layout: no extension 'LIGHTCURVE' "
                              f"(found tables {found or 'none'})")
        table = lc_tables[0]
        n_rows = int(table.header.get("NAXIS2", 0))
        if max_rows is not None and n_rows > max_rows:
            raise IngestError(f"{path}: {n_rows} rows, more than the {max_rows} points a target may have "
                              "(ingest.max_points)")
        return _read(path, primary, table, key, qlp_key, bitmask)
    finally:
        hdul.close()


def _read(path: Path, primary, table, key: str, qlp_key: str, bitmask: int) -> Series:
    header = table.header
    names = {c.upper(): c for c in table.columns.names}
    product = _product(path, primary, names)
    sector = header_value([primary, header], "SECTOR", int)
    notes = []
    if product == "qlp":
        late = sector is not None and sector >= 56
        flux_name = QLP_FLUX_COLUMNS[qlp_key][1 if late else 0]
        err_options = [_QLP_ERR[1], _QLP_ERR[0]] if late else [_QLP_ERR[0], _QLP_ERR[1]]
        if flux_name not in names and qlp_key == "kspsap":  # the other generation's name
            flux_name = QLP_FLUX_COLUMNS[qlp_key][0 if late else 1]
    else:
        flux_name = _FLUX[key]
        err_options = [flux_name + "_ERR"]
    missing = [c for c in ("TIME", flux_name, "QUALITY") if c not in names]
    if missing:
        raise IngestError(f"{path}: wrong columns in extension 'LIGHTCURVE' ({product} layout): missing "
                          f"{missing}; has {list(table.columns.names)}")
    data = table.data
    n_rows = 0 if data is None else len(data)
    if n_rows == 0:
        raise IngestError(f"{path}: the LIGHTCURVE table has no rows")

    check_time_header(path, header, notes)
    bjdrefi = header_value([header, primary], "BJDREFI", int)
    if bjdrefi is None:
        bjdrefi = int(BTJD_OFFSET)
        notes.append("no BJDREFI in the header; assumed 2457000 (BTJD, the TESS convention)")
    elif bjdrefi != int(BTJD_OFFSET):
        raise IngestError(f"{path}: TESS file with BJDREFI = {bjdrefi}, not 2457000 (BTJD); refusing to guess "
                          "the time convention")
    bjdreff = header_value([header, primary], "BJDREFF", float) or 0.0

    time = np.asarray(data[names["TIME"]], dtype="float64")
    check_monotonic(path, time, "BTJD", "TESS sector", "TESS")
    finite_t = np.flatnonzero(np.isfinite(time))
    flux = np.asarray(data[names[flux_name]], dtype="float64")
    err, err_name = flux_error(data, names, err_options, n_rows, notes)
    quality = np.asarray(data[names["QUALITY"]]).astype("int64")
    flagged = (quality & bitmask) != 0
    check_not_all_flagged(path, flagged, n_rows, bitmask, "tess_quality_bitmask")

    timedel = header_value([header, primary], "TIMEDEL", float)
    steps = np.diff(time[finite_t])
    if timedel is not None and timedel > 0:
        cadence_s = timedel * DAY
    elif steps.size:
        cadence_s = float(np.median(steps)) * DAY
        notes.append("no TIMEDEL keyword; cadence from the median time step")
    else:
        cadence_s = float("nan")
    cadence_s = float(np.round(cadence_s, 3))
    nyquist = 0.5 * DAY / cadence_s if cadence_s > 0 else None

    time_cat = (float(bjdrefi) - BJD_REFERENCE) + bjdreff + time
    record = {
        "format": "tess_fits",
        "layout": product,
        "product": product,
        "tic_id": header_value([primary, header], "TICID", int),
        "sector": sector,
        "camera": header_value([primary, header], "CAMERA", int),
        "ccd": header_value([primary, header], "CCD", int),
        "ra_obj": header_value([primary], "RA_OBJ"),
        "dec_obj": header_value([primary], "DEC_OBJ"),
        "tessmag": header_value([primary], "TESSMAG"),
        "cadence_s": cadence_s,
        "nyquist": nyquist,
        "flux_column": flux_name,
        "flux_err_column": err_name,
        "quality_bitmask": bitmask,
        "flagged_by_bit": flag_counts(quality, bitmask, TESS_QUALITY_FLAGS),
        "notes": notes,
    }
    return finish_series(path, time_cat, flux, err, flagged, -1, record, n_rows,
                         sector=np.full(n_rows, -1 if sector is None else sector, dtype="int16"),
                         cadence=np.full(n_rows, cadence_s))


def sector_table(lc):
    """One row per TESS sector of a light curve: points, span, cadence [s] and Nyquist frequency [c/d].

    A star observed at several cadences (2-min in some sectors, FFIs in others) has several
    Nyquist frequencies; frequency extraction must respect the lowest one that a mode's
    sectors share (30-min FFIs alias the delta Scuti band, 2-min data has no alias below 360 c/d).

    Parameters
    ----------
    lc : pandas.DataFrame
        A canonical light curve with the ``sector`` and ``cadence`` columns of TESS data.

    Returns
    -------
    pandas.DataFrame
        Columns ``sector``, ``n_points``, ``t_start``, ``t_end`` [BJD - 2400000],
        ``cadence_s``, ``nyquist`` [c/d]; Kepler points (sector -1) are one row of their own.
    """
    if "sector" not in lc or "cadence" not in lc:
        raise IngestError("light curve has no sector/cadence columns (not TESS data)")
    rows = []
    for sector, part in lc.groupby("sector", sort=True):
        cad = float(np.median(part["cadence"]))
        rows.append({"sector": int(sector), "n_points": len(part), "t_start": float(part["time"].min()),
                     "t_end": float(part["time"].max()), "cadence_s": cad,
                     "nyquist": 0.5 * DAY / cad if cad > 0 else float("nan")})
    return pd.DataFrame(rows)
