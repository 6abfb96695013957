"""Write light curves in the project's input formats.

* :func:`write_kepler_fits`: one Kepler long-cadence FITS file per quarter, in
  the modern MAST layout (what :func:`phasemod.io.read_lightcurve` reads), with
  optional injected quality flags and NaN cadences for tests;
* :func:`write_tess_fits`: one TESS FITS file per sector in the archive's
  layouts (SPOC 2-min / 20-s, TESS-SPOC and QLP FFI light curves);
* :func:`write_text_lightcurve`: a text table (time + flux or magnitude
  [+ error]) in any of the time and flux conventions the text reader accepts;
* :func:`write_lightcurve_parquet`: the canonical Parquet file (from
  :mod:`phasemod.io.parquet`).

All take a canonical light curve (:mod:`phasemod.io.canonical`).  Files are
written to a temporary name and renamed, so a crash never leaves half a file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
from astropy.io import fits

from phasemod import __version__
from phasemod.constants import (
    BJD_REFERENCE,
    BKJD_OFFSET,
    BKJD_TO_CATALOGUE,
    BTJD_OFFSET,
    BTJD_TO_CATALOGUE,
    DAY,
    KEPLER_LC_CADENCE,
)
from phasemod.io.parquet import write_lightcurve_parquet
from phasemod.io.quarters import quarter_of
from phasemod.io.canonical import LightCurveError, validate_lightcurve
from phasemod.seeding import target_rng
from phasemod.tables import as_if_created

__all__ = [
    "write_kepler_fits",
    "write_text_lightcurve",
    "write_lightcurve_parquet",
    "ARCHIVE_TIMESTAMPS",
    "TESS_LAYOUTS",
    "tess_file_name",
    "write_tess_fits",
]

#: The 13-digit time stamp (YYYYDDDHHMMSS, end of the quarter's data) that the
#: archive puts in long-cadence file names, ``kplr{kic:09d}-{stamp}_llc.fits``.
ARCHIVE_TIMESTAMPS = {
    0: "2009131105131",
    1: "2009166043257",
    2: "2009259160929",
    3: "2009350155506",
    4: "2010078095331",
    5: "2010174085026",
    6: "2010265121752",
    7: "2010355172524",
    8: "2011073133259",
    9: "2011177032512",
    10: "2011271113734",
    11: "2012004120508",
    12: "2012088054726",
    13: "2012179063303",
    14: "2012277125453",
    15: "2013011073258",
    16: "2013098041711",
    17: "2013131215648",
}

#: Short-cadence sampling interval [d] (58.85 s).
KEPLER_SC_CADENCE = KEPLER_LC_CADENCE / 30.0

# First long cadence of Q1 in the archive: cadence number 1105 at BKJD 131.5127.
_CADENCE_ZERO = (1105, 131.5127)


def _atomic(path: Path):
    """Temporary file next to ``path`` (renamed onto it by the caller)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    os.close(fd)
    as_if_created(tmp)  # readable like any other file of the survey (mkstemp: the owner only)
    return Path(tmp)


def _quarters(lc: pd.DataFrame) -> np.ndarray:
    """Quarter of each point: the light curve's own where set, else from the time stamps."""
    q = lc["quarter"].to_numpy().astype("int64")
    unknown = q < 0
    if unknown.any():
        q = q.copy()
        q[unknown] = quarter_of(lc["time"].to_numpy()[unknown])
    bad = (q < 0) | (q > 17)
    if bad.any():
        t = lc["time"].to_numpy()[bad]
        raise LightCurveError(
            f"{int(bad.sum())} points (BJD-2400000 {t.min():.2f}..{t.max():.2f}) fall in no Kepler quarter; "
            "set their quarter column (0-17)"
        )
    return q


def _draw_quality(quality, n: int, rng, flag_fraction: float, flag_bits, nan_fraction: float):
    """Quality flags of the ``n`` points (given, or ``flag_fraction`` of them drawn from ``flag_bits``) and the
    unflagged points whose flux is NaN (``nan_fraction``): (quality, gapped)."""
    if quality is not None:
        quality = np.asarray(quality, dtype="int64")
        if quality.shape != (n,):
            raise ValueError(f"quality must have one value per point ({n}), got shape {quality.shape}")
    else:
        quality = np.zeros(n, dtype="int64")
        flagged = rng.random(n) < flag_fraction
        quality[flagged] = rng.choice(np.asarray(flag_bits, dtype="int64"), size=int(flagged.sum()))
    gapped = (rng.random(n) < nan_fraction) & (quality == 0)
    return quality, gapped


def _star_keys(header, ra, dec, mag, mag_key: str, mag_comment: str) -> None:
    """``RA_OBJ``, ``DEC_OBJ`` [deg] and the magnitude keyword, each where given."""
    for key, value, comment in (("RA_OBJ", ra, "[deg] right ascension"),
                                ("DEC_OBJ", dec, "[deg] declination"),
                                (mag_key, mag, mag_comment)):
        if value is not None:
            header[key] = (float(value), comment)


def _time_keys(header, t, step: float, bjdrefi: int, timesys: str, ref: str, start: str) -> None:
    """The light-curve table's time keywords (TIMEREF ... TIMEDEL) of times ``t`` [d from BJDREFI] and cadence ``step`` [d].

    ``timesys``, ``ref`` and ``start`` are the mission's comments of TIMESYS, of BJDREFI/BJDREFF
    (the reference's name) and of TSTART/TSTOP (the time's name).
    """
    header["TIMEREF"] = ("SOLARSYSTEM", "barycentric correction applied to times")
    header["TASSIGN"] = ("SPACECRAFT", "where time is assigned")
    header["TIMESYS"] = ("TDB", timesys)
    header["BJDREFI"] = (int(bjdrefi), f"integer part of {ref} reference date")
    header["BJDREFF"] = (0.0, f"fraction of the day in {ref} reference date")
    header["TIMEUNIT"] = ("d", "time unit for TIME, TSTART and TSTOP")
    header["TSTART"] = (float(t.min()), f"observation start time in {start}")
    header["TSTOP"] = (float(t.max()), f"observation stop time in {start}")
    header["TELAPSE"] = (float(t.max() - t.min()), "[d] TSTOP - TSTART")
    header["TIMEDEL"] = (step, "[d] time resolution of data")


def _write_hdus(hdus, path: Path, checksum: bool) -> None:
    """Write a FITS file atomically (a temporary file renamed onto ``path``)."""
    tmp = _atomic(path)
    try:
        fits.HDUList(hdus).writeto(tmp, overwrite=True, checksum=checksum)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_kepler_fits(
    lc: pd.DataFrame,
    directory,
    kic: int,
    flux_level: float = 1e5,
    *,
    cadence: str = "long",
    quality=None,
    flag_fraction: float = 0.0,
    flag_bits=(32, 128, 2048),
    nan_fraction: float = 0.0,
    sap_trend: float = 0.0,
    seed: int = 0,
    checksum: bool = True,
    ra: float | None = None,
    dec: float | None = None,
    kepmag: float | None = None,
) -> list[Path]:
    """Write a light curve as Kepler FITS files, one per quarter (modern MAST layout).

    Each file has a primary header (``TELESCOP='Kepler'``, ``OBJECT='KIC n'``,
    ``KEPLERID``, ``QUARTER``, ``OBSMODE``, and ``RA_OBJ``, ``DEC_OBJ``,
    ``KEPMAG`` where given) and a ``LIGHTCURVE`` binary table
    with TIME (BKJD = BJD - 2454833 [d], float64), PDCSAP_FLUX and
    PDCSAP_FLUX_ERR [e-/s, float32], SAP_FLUX, SAP_FLUX_ERR, SAP_QUALITY
    (int32) and CADENCENO; its header has BJDREFI=2454833, BJDREFF=0,
    TIMEUNIT='d', TIMESYS='TDB', TSTART, TSTOP, TIMEDEL.  Names follow the
    archive: ``kplr{kic:09d}-{stamp}_llc.fits`` (``_slc`` for short cadence),
    with the archive's time stamp of that quarter (:data:`ARCHIVE_TIMESTAMPS`).

    Parameters
    ----------
    lc : pandas.DataFrame
        Canonical light curve; points with quarter -1 are placed by time.
    directory : str or pathlib.Path
        Output folder (created if needed). Existing files of the same name are replaced.
    kic : int
        Kepler ID.
    flux_level : float, optional
        Median flux [e-/s]: PDCSAP_FLUX = flux_level (1 + flux/1000).
    cadence : {'long', 'short'}, optional
        OBSMODE and file suffix; the time stamps are the light curve's either way.
    quality : array_like of int, optional
        SAP_QUALITY of every point (same order as ``lc``); overrides ``flag_fraction``.
    flag_fraction : float, optional
        Fraction of cadences given one of ``flag_bits`` at random (for tests).
    flag_bits : sequence of int, optional
        Quality bits drawn for ``flag_fraction``.
    nan_fraction : float, optional
        Fraction of cadences (drawn among the unflagged) whose PDCSAP_FLUX and
        PDCSAP_FLUX_ERR are NaN, as in the archive's gapped cadences; SAP_FLUX
        stays finite there.
    sap_trend : float, optional
        SAP_FLUX = 0.97 PDCSAP_FLUX (1 + sap_trend x), x running from -1 to 1
        across each quarter: a linear systematic that PDC "removed" [fraction].
    seed : int, optional
        Config seed for the random flags and NaNs (:func:`phasemod.seeding.target_rng`).
    checksum : bool, optional
        Write CHECKSUM/DATASUM keywords (the reader verifies them).
    ra, dec : float, optional
        The star's right ascension and declination [deg, J2000] (``RA_OBJ``,
        ``DEC_OBJ``); left out of the header when not given.
    kepmag : float, optional
        Kepler magnitude [mag] (``KEPMAG``); left out when not given.

    Returns
    -------
    list of pathlib.Path
        The files written, in quarter order.
    """
    validate_lightcurve(lc, name="light curve to write")
    if cadence not in ("long", "short"):
        raise ValueError(f"cadence must be 'long' or 'short', got {cadence!r}")
    if not flux_level > 0:
        raise ValueError(f"flux_level must be positive, got {flux_level}")
    for label, frac in (("flag_fraction", flag_fraction), ("nan_fraction", nan_fraction)):
        if not 0.0 <= frac <= 1.0:
            raise ValueError(f"{label} must be in [0, 1], got {frac}")
    kic = int(kic)
    directory = Path(directory)
    n = len(lc)
    rng = target_rng(seed, f"KIC {kic}", "write_kepler_fits")
    quality, gapped = _draw_quality(quality, n, rng, flag_fraction, flag_bits, nan_fraction)

    time_bkjd = lc["time"].to_numpy() - BKJD_TO_CATALOGUE
    pdc = flux_level * (1.0 + 1e-3 * lc["flux"].to_numpy())
    pdc_err = flux_level * 1e-3 * lc["flux_err"].to_numpy()
    quarters = _quarters(lc)
    step = KEPLER_LC_CADENCE if cadence == "long" else KEPLER_SC_CADENCE
    suffix = "llc" if cadence == "long" else "slc"
    obsmode = f"{cadence} cadence"

    paths = []
    for q in np.unique(quarters):
        sel = quarters == q
        t = time_bkjd[sel]
        x = np.linspace(-1.0, 1.0, t.size) if t.size > 1 else np.zeros(t.size)
        flux = pdc[sel].copy()
        err = pdc_err[sel].copy()
        sap = 0.97 * flux * (1.0 + sap_trend * x)
        sap_err = 0.97 * np.where(np.isfinite(err), err, 0.0)
        flux[gapped[sel]] = np.nan
        err[gapped[sel]] = np.nan
        cadenceno = _CADENCE_ZERO[0] + np.round((t - _CADENCE_ZERO[1]) / step).astype("int64")

        primary = fits.PrimaryHDU()
        h = primary.header
        h["TELESCOP"] = ("Kepler", "telescope")
        h["INSTRUME"] = ("Kepler Photometer", "detector type")
        h["OBJECT"] = (f"KIC {kic}", "string version of KEPLERID")
        h["KEPLERID"] = (kic, "unique Kepler target identifier")
        h["QUARTER"] = (int(q), "Observing quarter")
        h["OBSMODE"] = (obsmode, "observing mode")
        _star_keys(h, ra, dec, kepmag, "KEPMAG", "[mag] Kepler magnitude (Kp)")
        h["MISSION"] = ("Kepler", "mission name")
        h["ORIGIN"] = ("phasemod", "synthetic file (phasemod.simulate.writers)")
        h["CREATOR"] = (f"phasemod {__version__}", "software that wrote this file")
        h["FILEVER"] = ("6.1", "file format version (layout of DR25 files)")

        columns = [
            fits.Column("TIME", "D", unit="BJD - 2454833", array=t),
            fits.Column("CADENCENO", "J", array=cadenceno.astype("int32")),
            fits.Column("SAP_FLUX", "E", unit="e-/s", array=sap.astype("float32")),
            fits.Column("SAP_FLUX_ERR", "E", unit="e-/s", array=sap_err.astype("float32")),
            fits.Column("PDCSAP_FLUX", "E", unit="e-/s", array=flux.astype("float32")),
            fits.Column("PDCSAP_FLUX_ERR", "E", unit="e-/s", array=err.astype("float32")),
            fits.Column("SAP_QUALITY", "J", array=quality[sel].astype("int32")),
        ]
        table = fits.BinTableHDU.from_columns(columns, name="LIGHTCURVE")
        e = table.header
        e["TELESCOP"] = "Kepler"
        e["OBJECT"] = f"KIC {kic}"
        e["KEPLERID"] = kic
        _time_keys(e, t, step, int(BKJD_OFFSET), "time system is barycentric JD", "BJD", "BJD-BJDREF")
        e["OBSMODE"] = (obsmode, "observing mode")

        q_stamp = ARCHIVE_TIMESTAMPS[int(q)]
        path = directory / f"kplr{kic:09d}-{q_stamp}_{suffix}.fits"
        _write_hdus([primary, table], path, checksum)
        paths.append(path)
    return paths


_TIME_HEADERS = {"bjd": "time_bjd", "bjd-2400000": "time_bjd-2400000", "bkjd": "time_bkjd", "btjd": "time_btjd"}
_FLUX_HEADERS = {
    "mmag": ("flux_mmag", "flux_err_mmag"),
    "mag": ("mag", "mag_err"),
    "flux": ("flux", "flux_err"),
}


def write_text_lightcurve(
    lc: pd.DataFrame,
    path,
    time_format: str = "bjd-2400000",
    flux_type: str = "mmag",
    sep: str = " ",
    header: bool = True,
    *,
    mag_zero: float = 0.0,
    errors: bool | None = None,
    unicode_minus: bool = False,
) -> Path:
    """Write a light curve as a text table that :func:`phasemod.io.read_lightcurve` reads back.

    Parameters
    ----------
    lc : pandas.DataFrame
        Canonical light curve.
    path : str or pathlib.Path
        Output file.
    time_format : {'bjd', 'bjd-2400000', 'bkjd', 'btjd'}, optional
        Column 1: BJD, BJD - 2400000, BKJD or BTJD [d] (the header names BKJD and
        BTJD, ``time_bkjd`` / ``time_btjd``, which the reader takes as given).
    flux_type : {'mmag', 'mag', 'flux'}, optional
        Column 2: mmag as stored; magnitude ``mag_zero - flux / 1000`` (brighter
        = smaller); or normalised flux ``1 + flux / 1000``.
    sep : {' ', ','}, optional
        Column separator.
    header : bool, optional
        Write a comment line and a column-name line (``time_bkjd mag mag_err``, ...),
        which tells the reader the flux type.
    mag_zero : float, optional
        Magnitude of zero mmag for ``flux_type='mag'`` (0: relative magnitudes).
    errors : bool, optional
        Write the error column; by default when any flux_err is finite.
    unicode_minus : bool, optional
        Write negative numbers with U+2212 (as some published tables do).

    Returns
    -------
    pathlib.Path
    """
    validate_lightcurve(lc, name="light curve to write")
    if time_format not in _TIME_HEADERS:
        raise ValueError(f"time_format must be one of {sorted(_TIME_HEADERS)}, got {time_format!r}")
    if flux_type not in _FLUX_HEADERS:
        raise ValueError(f"flux_type must be one of {sorted(_FLUX_HEADERS)}, got {flux_type!r}")
    if sep not in (" ", ","):
        raise ValueError(f"sep must be ' ' or ',', got {sep!r}")
    t = lc["time"].to_numpy()
    f = lc["flux"].to_numpy()
    e = lc["flux_err"].to_numpy()
    if errors is None:
        errors = bool(np.isfinite(e).any())
    if time_format == "bjd":
        col_t = t + BJD_REFERENCE
    elif time_format == "bkjd":
        col_t = t - BKJD_TO_CATALOGUE
    elif time_format == "btjd":
        col_t = t - BTJD_TO_CATALOGUE
    else:
        col_t = t
    if flux_type == "mmag":
        col_f, col_e = f, e
    elif flux_type == "mag":
        col_f, col_e = mag_zero - 1e-3 * f, 1e-3 * e
    else:
        col_f, col_e = 1.0 + 1e-3 * f, 1e-3 * e
    columns = [col_t, col_f] + ([col_e] if errors else [])

    # %.17g keeps every bit of a float64: the table round-trips exactly.
    fmt = sep.join(["%.17g"] * len(columns))
    body = "\n".join(fmt % tuple(row) for row in np.column_stack(columns))
    if unicode_minus:
        body = body.replace("-", "\u2212")
    head = ""
    if header:
        names = [_TIME_HEADERS[time_format], *_FLUX_HEADERS[flux_type][: 2 if errors else 1]]
        head = (f"# phasemod {__version__} light curve; time: {time_format} [d]; flux: {flux_type}\n"
                + sep.join(names) + "\n")
    text = head + body + "\n"
    path = Path(path)
    tmp = _atomic(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


# ---------------------------------------------------------------------------
# TESS
# ---------------------------------------------------------------------------

#: TESS file layouts :func:`write_tess_fits` writes: the SPOC target light curves (2-min
#: ``_lc.fits``, 20-s ``_fast-lc.fits``) and the FFI high-level products TESS-SPOC and QLP.
TESS_LAYOUTS = ("spoc", "tess-spoc", "qlp")


def tess_file_name(tic: int, sector: int, layout: str = "spoc", cadence_s: float = 120.0) -> str:
    """The archive's file name of one TESS light curve.

    ``tess{stamp}-s{sector:04d}-{tic:016d}-{scid:04d}-s_lc.fits`` (SPOC 2 min; 20 s:
    ``-a_fast-lc.fits``), ``hlsp_tess-spoc_tess_phot_{tic:016d}-s{sector:04d}_tess_v1_lc.fits``,
    ``hlsp_qlp_tess_ffi_s{sector:04d}-{tic:016d}_tess_v01_llc.fits``.  The SPOC time
    stamp and spacecraft-configuration id are made up from the sector (the real ones differ).
    """
    tic, sector = int(tic), int(sector)
    if layout == "spoc":
        stamp = f"{2018 + (sector + 5) // 13:04d}{(sector * 27) % 365 + 1:03d}000000"
        kind = "a_fast-lc" if cadence_s < 60 else "s_lc"
        return f"tess{stamp}-s{sector:04d}-{tic:016d}-{120 + 2 * sector:04d}-{kind}.fits"
    if layout == "tess-spoc":
        return f"hlsp_tess-spoc_tess_phot_{tic:016d}-s{sector:04d}_tess_v1_lc.fits"
    if layout == "qlp":
        return f"hlsp_qlp_tess_ffi_s{sector:04d}-{tic:016d}_tess_v01_llc.fits"
    raise ValueError(f"layout must be one of {TESS_LAYOUTS}, got {layout!r}")


def write_tess_fits(
    lc: pd.DataFrame,
    directory,
    tic: int,
    layout: str = "spoc",
    *,
    sector=None,
    cadence_s=None,
    flux_level: float = 1e5,
    quality=None,
    flag_fraction: float = 0.0,
    flag_bits=(32, 128, 1024),
    nan_fraction: float = 0.0,
    sap_trend: float = 0.0,
    seed: int = 0,
    checksum: bool = True,
    ra: float | None = None,
    dec: float | None = None,
    tessmag: float | None = None,
) -> list[Path]:
    """Write a light curve as TESS FITS files, one per sector, in the archive's layouts.

    ``spoc`` and ``tess-spoc``: primary header ``TELESCOP='TESS'``, ``OBJECT='TIC n'``,
    ``TICID``, ``SECTOR``, ``CAMERA``, ``CCD``, ``ORIGIN='NASA/Ames'`` (and ``RA_OBJ``,
    ``DEC_OBJ``, ``TESSMAG`` where given); a ``LIGHTCURVE`` table with TIME (BTJD =
    BJD - 2457000 [d], float64), TIMECORR, CADENCENO, SAP_FLUX, SAP_FLUX_ERR, SAP_BKG,
    SAP_BKG_ERR, PDCSAP_FLUX, PDCSAP_FLUX_ERR [e-/s, float32] and QUALITY (int32), with
    BJDREFI=2457000, BJDREFF=0, TIMEUNIT='d', TIMESYS='TDB', TSTART, TSTOP, TIMEDEL [d];
    and an ``APERTURE`` image.  ``qlp``: ``ORIGIN='MIT/QLP'``; a ``LIGHTCURVE`` table with
    TIME, CADENCENO, SAP_FLUX (normalised to 1), KSPSAP_FLUX, KSPSAP_FLUX_ERR (sectors
    1-55; DET_FLUX, DET_FLUX_ERR from sector 56), QUALITY, ORBITID, SAP_X, SAP_Y, SAP_BKG,
    SAP_BKG_ERR.  Names as :func:`tess_file_name`.

    Parameters
    ----------
    lc : pandas.DataFrame
        Canonical light curve (time BJD - 2400000, flux and flux_err [mmag]).
    directory : str or pathlib.Path
        Output folder (created if needed).
    tic : int
        TESS Input Catalog id.
    layout : {'spoc', 'tess-spoc', 'qlp'}, optional
    sector : int or array_like, optional
        Sector of every point; default the light curve's ``sector`` column.
    cadence_s : float or array_like, optional
        Cadence [s] (TIMEDEL); default the light curve's ``cadence`` column, else the
        median time step of each sector.
    flux_level : float, optional
        Median flux [e-/s] of the SPOC columns (QLP's SAP_FLUX is normalised to 1).
    quality : array_like of int, optional
        QUALITY of every point (same order as ``lc``); overrides ``flag_fraction``.
    flag_fraction, flag_bits : optional
        Fraction of cadences given one of ``flag_bits`` at random (for tests).
    nan_fraction : float, optional
        Fraction of unflagged cadences whose PDCSAP (QLP: SAP and KSPSAP) flux is NaN.
    sap_trend : float, optional
        SPOC: SAP_FLUX = 0.97 PDCSAP_FLUX (1 + sap_trend x), x from -1 to 1 across the sector.
    seed : int, optional
        Config seed of the random flags (:func:`phasemod.seeding.target_rng`).
    checksum : bool, optional
        Write CHECKSUM/DATASUM keywords.
    ra, dec, tessmag : float, optional
        ``RA_OBJ``, ``DEC_OBJ`` [deg] and ``TESSMAG`` [mag], left out when not given.

    Returns
    -------
    list of pathlib.Path
        The files written, in sector order.
    """
    validate_lightcurve(lc, name="light curve to write")
    if layout not in TESS_LAYOUTS:
        raise ValueError(f"layout must be one of {TESS_LAYOUTS}, got {layout!r}")
    n = len(lc)
    if sector is None:
        if "sector" not in lc:
            raise ValueError("the light curve has no sector column: pass sector=")
        sector = lc["sector"].to_numpy()
    sectors = np.broadcast_to(np.asarray(sector, dtype="int64"), (n,))
    if (sectors < 1).any():
        raise ValueError("every point needs a TESS sector >= 1")
    if cadence_s is None and "cadence" in lc:
        cadence_s = lc["cadence"].to_numpy()
    cadences = None if cadence_s is None else np.broadcast_to(np.asarray(cadence_s, dtype="float64"), (n,))
    tic = int(tic)
    directory = Path(directory)
    rng = target_rng(seed, f"TIC {tic}", f"write_tess_fits/{layout}")
    quality, gapped = _draw_quality(quality, n, rng, flag_fraction, flag_bits, nan_fraction)
    time_btjd = lc["time"].to_numpy() - BTJD_TO_CATALOGUE
    rel = 1.0 + 1e-3 * lc["flux"].to_numpy()
    rel_err = 1e-3 * lc["flux_err"].to_numpy()

    paths = []
    for s in np.unique(sectors):
        sel = sectors == s
        t = time_btjd[sel]
        if cadences is not None:
            step_s = float(np.median(cadences[sel]))
        else:
            step_s = float(np.median(np.diff(t))) * DAY if t.size > 1 else 120.0
        step = step_s / DAY
        x = np.linspace(-1.0, 1.0, t.size) if t.size > 1 else np.zeros(t.size)
        cadenceno = np.round((t - t[0]) / step).astype("int64") + 10_000 * int(s)
        primary = fits.PrimaryHDU()
        h = primary.header
        h["TELESCOP"] = ("TESS", "telescope")
        h["INSTRUME"] = ("TESS Photometer", "detector type")
        h["OBJECT"] = (f"TIC {tic}", "string version of TICID")
        h["TICID"] = (tic, "unique tess target identifier")
        h["SECTOR"] = (int(s), "Observing sector")
        h["CAMERA"] = (1 + (tic + int(s)) % 4, "Camera number")
        h["CCD"] = (1 + (tic // 4 + int(s)) % 4, "CCD chip number")
        h["ORIGIN"] = ("MIT/QLP" if layout == "qlp" else "NASA/Ames", "institution responsible for file")
        _star_keys(h, ra, dec, tessmag, "TESSMAG", "[mag] TESS magnitude")
        # The archive's SPOC files name the exporting module in CREATOR (readers such as lightkurve look for it).
        creator = f"phasemod-{__version__}" + ("" if layout == "qlp" else " LightCurveExporterPipelineModule")
        h["CREATOR"] = (creator, "synthetic file")
        if layout != "spoc":
            h["HLSPLEAD"] = ("phasemod", "synthetic stand-in for the HLSP")
        f = rel[sel]
        e = rel_err[sel]
        nan = gapped[sel]
        if layout == "qlp":
            late = int(s) >= 56
            det, det_err = ("DET_FLUX", "DET_FLUX_ERR") if late else ("KSPSAP_FLUX", "KSPSAP_FLUX_ERR")
            sap = f * (1.0 + sap_trend * x)
            sap[nan] = np.nan
            kf = f.copy()
            kf[nan] = np.nan
            columns = [
                fits.Column("TIME", "D", unit="BTJD", array=t),
                fits.Column("CADENCENO", "J", array=cadenceno.astype("int32")),
                fits.Column("SAP_FLUX", "E", unit="relative flux", array=sap.astype("float32")),
                fits.Column(det, "E", unit="relative flux", array=kf.astype("float32")),
                fits.Column(det_err, "E", unit="relative flux", array=np.where(np.isfinite(e), e, 0.0).astype("float32")),
                fits.Column("QUALITY", "J", array=quality[sel].astype("int32")),
                fits.Column("ORBITID", "J", array=np.where(x < 0, 2 * int(s) + 7, 2 * int(s) + 8).astype("int32")),
                fits.Column("SAP_X", "E", unit="pixels", array=np.full(t.size, 1024.5, dtype="float32")),
                fits.Column("SAP_Y", "E", unit="pixels", array=np.full(t.size, 1024.5, dtype="float32")),
                fits.Column("SAP_BKG", "E", unit="relative flux", array=np.zeros(t.size, dtype="float32")),
                fits.Column("SAP_BKG_ERR", "E", unit="relative flux", array=np.zeros(t.size, dtype="float32")),
            ]
        else:
            pdc = flux_level * f
            pdc_err = flux_level * e
            sap = 0.97 * pdc * (1.0 + sap_trend * x)
            sap_err = 0.97 * np.where(np.isfinite(pdc_err), pdc_err, 0.0)
            pdc[nan] = np.nan
            pdc_err[nan] = np.nan
            columns = [
                fits.Column("TIME", "D", unit="BJD - 2457000, days", array=t),
                fits.Column("TIMECORR", "E", unit="d", array=np.zeros(t.size, dtype="float32")),
                fits.Column("CADENCENO", "J", array=cadenceno.astype("int32")),
                fits.Column("SAP_FLUX", "E", unit="e-/s", array=sap.astype("float32")),
                fits.Column("SAP_FLUX_ERR", "E", unit="e-/s", array=sap_err.astype("float32")),
                fits.Column("SAP_BKG", "E", unit="e-/s", array=np.zeros(t.size, dtype="float32")),
                fits.Column("SAP_BKG_ERR", "E", unit="e-/s", array=np.zeros(t.size, dtype="float32")),
                fits.Column("PDCSAP_FLUX", "E", unit="e-/s", array=pdc.astype("float32")),
                fits.Column("PDCSAP_FLUX_ERR", "E", unit="e-/s", array=pdc_err.astype("float32")),
                fits.Column("QUALITY", "J", array=quality[sel].astype("int32")),
            ]
        table = fits.BinTableHDU.from_columns(columns, name="LIGHTCURVE")
        hdr = table.header
        hdr["TELESCOP"] = "TESS"
        hdr["OBJECT"] = f"TIC {tic}"
        hdr["TICID"] = tic
        hdr["SECTOR"] = int(s)
        _time_keys(hdr, t, step, int(BTJD_OFFSET), "time system is Barycentric Dynamical Time (TDB)", "BTJD",
                   "BTJD")
        hdus = [primary, table]
        if layout != "qlp":
            aperture = fits.ImageHDU(np.full((11, 11), 3, dtype="int32"), name="APERTURE")
            aperture.header["TELESCOP"] = "TESS"
            hdus.append(aperture)
        path = directory / tess_file_name(tic, int(s), layout, step_s)
        _write_hdus(hdus, path, checksum)
        paths.append(path)
    return paths
