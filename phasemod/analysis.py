"""One star, as the survey analyses it: ``phasemod.analyse(lc)``.

The survey runs thousands of stars through files and batches; an astronomer
with one star wants the same answer in three lines::

    import lightkurve as lk, phasemod
    lc = lk.read("kplr009651065-2009350155506_llc.fits")     # or a stitched LightCurveCollection
    star = phasemod.analyse(lc, target="KIC 9651065")
    star.status, star.orbit["porb"], star.plot_orbit("orbit.png")

:func:`analyse` takes a lightkurve ``LightCurve``, an astropy ``TimeSeries``
or ``Table``/``QTable`` with an astropy ``Time`` column ``time`` and a
``flux`` column, a file path (anything :func:`phasemod.io.read_lightcurve`
reads), or arrays with their time system named.  The time system is read from
the data's own metadata (an astropy ``Time`` knows its scale) or must be given:
it is never guessed for data in memory.  Then the survey's own steps run, with
the survey's settings (:func:`phasemod.config.settings`): high-pass filter,
frequencies and time delays (:mod:`phasemod.timedelays.hound`), detection and
detection limits (:mod:`phasemod.detection`) and, for a binary, the orbit fit
the survey would choose (:func:`phasemod.fitting.choose.fit_target`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from astropy.time import Time

from phasemod.config import settings
from phasemod.detection import DetectConfig, classify
from phasemod.detection.limits import detection_limits, period_grid
from phasemod.fitting import FitResult
from phasemod.fitting.choose import fit_target
from phasemod.fitting.instruments import tess_gain
from phasemod.io import IngestError, lightcurve_from_arrays, read_lightcurve
from phasemod.io.canonical import LIGHTCURVE_COLUMNS, validate_lightcurve
from phasemod.survey import plots
from phasemod.timedelays.hound import star_time_delays
from phasemod.timedelays.joint import is_kepler_and_tess, joint_time_delays

__all__ = ["StarAnalysis", "analyse", "to_lightcurve"]

#: Statuses whose orbit the survey fits.
FITTED = ("binary", "long_period_candidate")


def _column(obj, name):
    """``obj[name]`` or ``obj.name`` for lightkurve, astropy and pandas objects; None if absent."""
    try:
        return obj[name]
    except (KeyError, TypeError, IndexError, ValueError):
        return getattr(obj, name, None)


def _values_and_kind(flux):
    """(values, flux_type) of a flux column: a Quantity in mag is a magnitude, anything else a flux."""
    unit = getattr(flux, "unit", None)
    values = getattr(flux, "value", flux)
    if hasattr(values, "filled"):  # numpy or astropy masked arrays: masked cadences become NaN (dropped)
        values = values.filled(np.nan)
    values = np.asarray(values, dtype=float)
    if unit is not None and str(unit) == "mag":
        return values, "mag"
    if unit is not None and str(unit) == "mmag":
        return values, "mmag"
    return values, "flux"


def to_lightcurve(data, flux=None, flux_err=None, *, time_format=None, flux_type=None, ingest=None,
                  name="star") -> pd.DataFrame:
    """The canonical light curve (BJD - 2400000 [d], mmag) of whatever a user holds.

    Parameters
    ----------
    data : lightkurve.LightCurve, astropy TimeSeries or Table, pandas.DataFrame, path, or array
        A light curve object with an astropy ``Time`` ``time`` and a ``flux``
        (and optional ``flux_err``, ``quarter``) column; a canonical
        phasemod light curve; a file path (or list, glob, folder) for
        :func:`phasemod.io.read_lightcurve`; or the array of time stamps.
    flux, flux_err : array_like, optional
        With time stamps as ``data``: the flux (or magnitudes) and its errors.
    time_format : {'bjd', 'bjd-2400000', 'bkjd', 'btjd'}, optional
        Required for arrays (never guessed); for a text file, as in :func:`~phasemod.io.read_lightcurve`.
    flux_type : {'flux', 'mag', 'mmag'}, optional
        Required for arrays; for a Quantity flux it follows from the unit.
    ingest : dict, optional
        The ``ingest`` settings (clipping, minimum span); the survey's by default.
    name : str, optional
        Label in messages and the provenance.

    Returns
    -------
    pandas.DataFrame
        :mod:`phasemod.io.canonical` table.

    Raises
    ------
    phasemod.io.IngestError
        Unknown input, a missing time system for arrays, no usable points, too short a span.
    """
    ingest = settings({"ingest": ingest or {}})["ingest"]
    clean = {"clip_sigma": ingest["clip_sigma"], "clip_window_days": ingest["clip_window_days"],
             "min_span_days": ingest["min_span_days"]}
    if isinstance(data, (str, Path)) or (isinstance(data, (list, tuple)) and data and isinstance(data[0], (str, Path))):
        return read_lightcurve(data, flux_column=ingest["flux_column"], quality_bitmask=ingest["quality_bitmask"],
                               time_format=time_format, flux_type=flux_type,
                               tess_quality_bitmask=ingest["tess_quality_bitmask"],
                               qlp_flux_column=ingest["qlp_flux_column"], **clean)
    if isinstance(data, pd.DataFrame) and all(c in data for c in LIGHTCURVE_COLUMNS):
        validate_lightcurve(data, name)
        return data
    time = _column(data, "time") if flux is None else None
    if isinstance(time, Time):
        # An astropy Time knows its scale: Kepler and TESS times are barycentric TDB, so jd is BJD_TDB.
        values, kind = _values_and_kind(_column(data, "flux"))
        err = _column(data, "flux_err")
        err = None if err is None else _values_and_kind(err)[0]
        return lightcurve_from_arrays(np.asarray(time.tdb.jd, dtype=float), values, err, time_format="bjd",
                                      flux_type=flux_type or kind, name=name, **clean)
    if flux is None:
        raise IngestError(f"{name}: give a light curve object with an astropy Time column `time`, a file path, "
                          "or time stamps with `flux` and their `time_format`")
    values, kind = _values_and_kind(flux)
    err = None if flux_err is None else _values_and_kind(flux_err)[0]
    return lightcurve_from_arrays(np.asarray(data, dtype=float), values, err, time_format=time_format,
                                  flux_type=flux_type or (kind if hasattr(flux, "unit") else None), name=name, **clean)


@dataclass
class StarAnalysis:
    """One star through the survey's hound and fit: every intermediate table, and figures.

    Attributes
    ----------
    target : str
    lightcurve : pandas.DataFrame
        The canonical light curve (before the high-pass filter).
    modes : pandas.DataFrame
        The frequency table (``use`` marks the modes of the time delays).
    delays : pandas.DataFrame
        Per-mode and weighted-mean (``mode == "mean"``) time delays [s].
    segments : dict
        How the segment length was chosen, modes left out, beats removed.
    detection : dict
        The detection row (status, reason, S/N, peak period [d], ...).
    limits : pandas.DataFrame
        Detection limits over the period grid (``asini_limit`` [s], ``m2_limit`` [Msun]).
    fit : phasemod.fitting.FitResult or None
        The orbit of a ``binary`` or ``long_period_candidate``.
    config : dict
        The settings used.
    tess_gain : pandas.DataFrame or None
        Kepler + TESS stars: the detection limits with and without the TESS delays over
        10-10,000 d (:func:`phasemod.fitting.instruments.tess_gain`); None otherwise.
    """

    target: str
    lightcurve: pd.DataFrame
    modes: pd.DataFrame
    delays: pd.DataFrame
    segments: dict
    detection: dict
    limits: pd.DataFrame
    fit: FitResult | None = None
    config: dict = field(default_factory=dict, repr=False)
    tess_gain: pd.DataFrame | None = field(default=None, repr=False)

    @property
    def status(self) -> str:
        """``binary``, ``long_period_candidate``, ``not_detected`` or ``unsuitable``."""
        return self.detection["status"]

    @property
    def orbit(self) -> dict:
        """Posterior medians of the fitted orbit (porb [d], asini [s], e, varpi [rad], ...); {} if none."""
        return dict(self.fit.summary) if self.fit is not None else {}

    def plot_limits(self, path):
        """Detection-limit figure (minimum companion mass against period); returns the matplotlib Figure."""
        return plots.plot_detection_limit(self.limits.assign(target=self.target), path, target=self.target)

    def plot_orbit(self, path):
        """Delays (and RVs) against time and orbital phase with the fitted orbit; returns the Figure."""
        if self.fit is None:
            raise ValueError(f"{self.target}: no orbit fitted (status {self.status})")
        return plots.plot_orbit_rv(self.fit, path, title=self.target)

    def __str__(self) -> str:
        used = int(self.modes["use"].sum()) if len(self.modes) else 0
        line = (f"{self.target}: {self.status} ({self.detection.get('reason', '')}); {used} modes, "
                f"{self.segments.get('segment_length', float('nan')):.2f}-d segments")
        if self.fit is not None:
            o = self.orbit
            line += f"; P = {o['porb']:.3f} d, a1 sin i / c = {o['asini']:.2f} s, e = {o['e']:.3f}"
        return line


def analyse(data, flux=None, flux_err=None, *, time_format=None, flux_type=None, target="star", config=None,
            m1=None, rv1=None, rv2=None, pulsators=None, fit=True) -> StarAnalysis:
    """Analyse one star exactly as the survey would: delays, detection, limits and orbit.

    Parameters
    ----------
    data, flux, flux_err, time_format, flux_type
        The light curve, as :func:`to_lightcurve` takes it.
    target : str, optional
        The star's name (it also seeds the random draws, as in the survey).
    config : mapping, optional
        Survey settings, any subset (e.g. ``{"frequencies": {"max_modes": 9}}``).
    m1 : float, optional
        Primary mass [Msun]; the ``m1`` setting if None.
    rv1, rv2 : pandas.DataFrame, optional
        RVs (time [BJD - 2400000], rv, rv_err [km/s]) of star 1 and 2: they switch on the joint fit.
    pulsators : {1, 2}, optional
        Whether both stars pulsate; decided from the delays if None.
    fit : bool, optional
        Fit the orbit of a detected binary (MCMC, seconds).

    Returns
    -------
    StarAnalysis
    """
    cfg = settings(config)
    lc = to_lightcurve(data, flux, flux_err, time_format=time_format, flux_type=flux_type, ingest=cfg["ingest"],
                       name=target)
    if is_kepler_and_tess(lc):  # Kepler's modes held, TESS's phases against them (phasemod.timedelays.joint)
        delays, modes, info = joint_time_delays(lc["time"], lc["flux"], lc["sector"], cfg)
        if not info["cycle_count_unambiguous"]:  # the TESS phases cannot be placed: Kepler's delays alone
            delays = delays[delays["instrument"] == "kepler"].reset_index(drop=True)
    else:
        modes, delays, info = star_time_delays(lc["time"], lc["flux"], cfg)
    det_cfg = DetectConfig.from_mapping(cfg["detect"])
    row = classify(delays, det_cfg, target=target, seed=int(cfg["seed"]))
    mass = float(cfg["m1"] if m1 is None else m1)
    lim = cfg["limits"]
    limits = detection_limits(delays, porb=period_grid(lim["porb_min"], lim["porb_max"], lim["n_porb"]), m1=mass,
                              config=det_cfg, target=target, detection=row)
    gain = None
    if "instrument" in delays.columns and delays["instrument"].eq("tess").any():
        gain = tess_gain(delays, m1=mass, config=det_cfg, target=target, seed=int(cfg["seed"]))
    result = None
    wanted = FITTED if cfg["fit"]["include_long_period"] else FITTED[:1]
    if fit and row["status"] in wanted:
        result = fit_target(delays, cfg["fit"], seed=int(cfg["seed"]), target=target, m1=mass,
                            rv1=rv1, rv2=rv2, pulsators=pulsators).result
    return StarAnalysis(target, lc, modes, delays, info, row, limits.drop(columns="target", errors="ignore"),
                        result, cfg, gain)
