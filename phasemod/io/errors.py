"""The error every reader raises, and the small record a reader hands back."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from phasemod.io.canonical import LightCurveError


class IngestError(LightCurveError):
    """A light-curve input that cannot be read; the message names the file and the problem."""


@dataclass
class Series:
    """What one input file contributes, before the files are combined and cleaned.

    Attributes
    ----------
    time : numpy.ndarray
        BJD - 2400000 [d], finite.
    flux : numpy.ndarray
        Relative flux [mmag], finite, normalised per quarter (or per file).
    flux_err : numpy.ndarray
        1-sigma flux uncertainty [mmag]; NaN where unknown.
    quarter : numpy.ndarray
        Kepler quarter of each point (int16), -1 where unknown.
    record : dict
        Provenance of the file (JSON-serialisable): path, SHA-256, format, notes...
    dropped : dict
        Points dropped while reading this file, by reason (``{"quality_flag": n, ...}``).
    n_rows : int
        Rows in the file before anything was dropped.
    sector : numpy.ndarray or None
        TESS sector of each point (int16, -1 where not TESS); None for readers without sectors.
    cadence : numpy.ndarray or None
        Sampling interval of each point [s]; None where the reader does not say.
    """

    time: np.ndarray
    flux: np.ndarray
    flux_err: np.ndarray
    quarter: np.ndarray
    record: dict
    dropped: dict = field(default_factory=dict)
    n_rows: int = 0
    sector: np.ndarray | None = None
    cadence: np.ndarray | None = None
