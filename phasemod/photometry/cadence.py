"""The sampling interval of a light curve, from its time stamps: Kepler, TESS, or several at once.

Kepler long cadence (1765.46 s) is what the filters and the frequency extraction
were written for; TESS light curves come at 20 s, 2 min (SPOC), 200 s, 10 min and
30 min (the full-frame images of the second extended, first extended and primary
missions), and one star may have several (a 2-min sector, then FFI sectors).  The
data split into pieces at gaps longer than ``max_gap`` (every TESS sector has its
mid-sector downlink gap, every Kepler quarter its download gaps); each piece's
cadence is its median time step, snapped to the nearest known cadence.

So that a Kepler star's numbers never change, anything that is not within 0.5 per
cent of one of the known cadences is taken for Kepler long cadence, as before.
"""

from __future__ import annotations

import numpy as np

from phasemod.constants import DAY, KEPLER_LC_CADENCE

__all__ = ["KNOWN_CADENCES", "CADENCE_TOLERANCE", "snap_cadence", "piece_bounds", "piece_cadences", "fastest_cadence"]

#: Known sampling intervals [d]: Kepler long and short cadence; TESS 20 s, 2 min, 200 s, 10 min, 30 min.
KNOWN_CADENCES = (KEPLER_LC_CADENCE, KEPLER_LC_CADENCE / 30.0, 20.0 / DAY, 120.0 / DAY, 200.0 / DAY,
                  600.0 / DAY, 1800.0 / DAY)
#: Relative tolerance within which a time step is taken for a known cadence.
CADENCE_TOLERANCE = 0.005
_TOLERANCE = CADENCE_TOLERANCE


def piece_bounds(time, max_gap: float = 0.5) -> list[np.ndarray]:
    """Index arrays of the pieces of a sorted light curve, split at gaps longer than ``max_gap`` [d]."""
    time = np.asarray(time, dtype=float)
    edges = np.flatnonzero(np.diff(time) > max_gap) + 1
    return np.split(np.arange(time.size), edges)


def snap_cadence(step: float) -> float:
    """A median time step [d] as its known cadence (within 0.5 per cent), else Kepler long cadence."""
    for known in KNOWN_CADENCES:
        if abs(step / known - 1.0) < _TOLERANCE:
            return known
    return KEPLER_LC_CADENCE


def piece_cadences(time, max_gap: float = 0.5) -> list[float]:
    """The cadence [d] of each piece (:func:`piece_bounds`): its median step, snapped to :data:`KNOWN_CADENCES`."""
    time = np.asarray(time, dtype=float)
    out = []
    for piece in piece_bounds(time, max_gap):
        steps = np.diff(time[piece])
        out.append(snap_cadence(float(np.median(steps))) if steps.size else KEPLER_LC_CADENCE)
    return out


def fastest_cadence(time, max_gap: float = 0.5) -> float:
    """The shortest cadence [d] of any piece with at least 100 points (Kepler long cadence if none).

    The Nyquist frequency of a mixed light curve is that of its fastest part: the
    alias of a mode seen by the 30-min sectors is no alias for the 2-min ones.
    """
    time = np.asarray(time, dtype=float)
    cads = [c for c, p in zip(piece_cadences(time, max_gap), piece_bounds(time, max_gap)) if p.size >= 100]
    return min(cads) if cads else KEPLER_LC_CADENCE
