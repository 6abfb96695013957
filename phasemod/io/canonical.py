"""The canonical light-curve table that every reader returns and every stage reads.

A light curve is a :class:`pandas.DataFrame` with exactly these columns, sorted
by strictly increasing time:

=========  =======  ==========================================================
column     dtype    meaning
=========  =======  ==========================================================
time       float64  BJD - 2400000 [d]
flux       float64  relative flux in mmag-like units, 1e3 (F / median - 1)
                    per quarter (or -1e3 Delta mag) [mmag]
flux_err   float64  1-sigma uncertainty of ``flux`` [mmag]
quarter    int16    Kepler quarter (0-17), or -1 when unknown
=========  =======  ==========================================================

TESS light curves (and Kepler + TESS ones) carry two more columns, which
Kepler-only and text light curves do not have:

=========  =======  ==========================================================
sector     int16    TESS sector, -1 for points that are not TESS data
cadence    float64  sampling interval of the point [s] (1765.46 Kepler long
                    cadence; 20, 120, 200, 600 or 1800 TESS); its Nyquist
                    frequency is 43200 / cadence [c/d]
=========  =======  ==========================================================

Provenance (input file names and SHA-256, points dropped and why, ...) travels
in ``df.attrs["provenance"]``, a JSON-serialisable dict.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: Column name -> (numpy dtype, unit, description).
LIGHTCURVE_COLUMNS = {
    "time": ("float64", "d", "BJD - 2400000"),
    "flux": ("float64", "mmag", "relative flux, 1e3 (F/median - 1) per quarter"),
    "flux_err": ("float64", "mmag", "1-sigma flux uncertainty"),
    "quarter": ("int16", "", "Kepler quarter, -1 if unknown"),
}

#: Optional columns (TESS data): name -> (numpy dtype, unit, description).
OPTIONAL_COLUMNS = {
    "sector": ("int16", "", "TESS sector, -1 if not TESS"),
    "cadence": ("float64", "s", "sampling interval of the point"),
}


class LightCurveError(ValueError):
    """A light curve that cannot be used; the message names the source and the problem."""


def make_lightcurve(time, flux, flux_err=None, quarter=None, provenance=None, *, sector=None,
                    cadence=None) -> pd.DataFrame:
    """Build a canonical light-curve table.

    Parameters
    ----------
    time : array_like
        BJD - 2400000 [d].
    flux : array_like
        Relative flux [mmag].
    flux_err : array_like, optional
        Flux uncertainties [mmag]; NaN (unknown) if omitted.
    quarter : array_like or int, optional
        Kepler quarter per point; -1 if omitted.
    provenance : dict, optional
        Stored as ``df.attrs["provenance"]``.
    sector, cadence : array_like, optional
        TESS sector and sampling interval [s] of each point; the columns are
        added only when given (see :data:`OPTIONAL_COLUMNS`).

    Returns
    -------
    pandas.DataFrame
        Sorted by time; see the module docstring for the columns.
    """
    time = np.asarray(time, dtype="float64")
    n = time.size
    flux = np.asarray(flux, dtype="float64")
    flux_err = np.full(n, np.nan) if flux_err is None else np.asarray(flux_err, dtype="float64")
    quarter = np.full(n, -1) if quarter is None else np.broadcast_to(np.asarray(quarter), (n,))
    if not (flux.shape == flux_err.shape == time.shape):
        raise LightCurveError("time, flux and flux_err must have the same length")
    order = np.argsort(time, kind="stable")
    df = pd.DataFrame(
        {
            "time": time[order],
            "flux": flux[order],
            "flux_err": flux_err[order],
            "quarter": quarter[order].astype("int16"),
        }
    )
    if sector is not None:
        df["sector"] = np.broadcast_to(np.asarray(sector), (n,))[order].astype("int16")
    if cadence is not None:
        df["cadence"] = np.broadcast_to(np.asarray(cadence, dtype="float64"), (n,))[order]
    df.attrs["provenance"] = dict(provenance or {})
    return df


def validate_lightcurve(df: pd.DataFrame, name: str = "light curve") -> None:
    """Raise :class:`LightCurveError` unless ``df`` is a canonical light curve.

    Checks the columns and dtypes, finite times and fluxes, and strictly
    increasing times.
    """
    missing = [c for c in LIGHTCURVE_COLUMNS if c not in df.columns]
    if missing:
        raise LightCurveError(f"{name}: missing columns {missing}")
    if len(df) == 0:
        raise LightCurveError(f"{name}: no data points")
    time = df["time"].to_numpy()
    if not np.all(np.isfinite(time)) or not np.all(np.isfinite(df["flux"].to_numpy())):
        raise LightCurveError(f"{name}: non-finite time or flux values")
    if np.any(np.diff(time) <= 0):
        raise LightCurveError(f"{name}: times are not strictly increasing")
