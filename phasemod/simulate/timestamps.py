"""Kepler long-cadence time stamps: quarters, data-download gaps, barycentric times.

Kepler integrated on a clock that ticks uniformly in *spacecraft* time: one
long cadence every 1765.4629 s (29.4244 min, :data:`~phasemod.constants.KEPLER_LC_CADENCE`).
The archive stamps every cadence with its barycentric (BJD) time, which is the
spacecraft time plus the light-travel time across Kepler's heliocentric orbit
(period 372.5 d, :data:`~phasemod.constants.KEPLER_ORBITAL_PERIOD`).  For the
Kepler field that correction is close to a sinusoid of amplitude ~200 s.  So the
BJD stamps are *not* uniform: their spacing varies by ~0.07 s over the year,
which is what makes the Nyquist aliases of a pulsation distinguishable from the
real peak (Murphy, Shibahashi & Kurtz 2013, MNRAS 430, 2986).

Quarter windows are those of the real mission, measured (to 0.001 d) from the
Q0-Q17 long-cadence time stamps of KIC 9651065 (``shared/data/kepler/9651065_bkjd_flux.txt``):
Q0 ~10 d, Q1 ~33 d, Q2-Q16 ~67-98 d (Q8 was cut by a safe mode), Q17 ~32 d,
1.47 yr ... 4.03 yr; the whole mission spans 1470.46 d, from BKJD 120.54
(BJD-2400000 54953.54) to BKJD 1591.00.  Within each quarter the monthly
data downloads leave gaps of ~0.9 d every ~30 d; they are placed at equal
intervals inside each quarter (the real ones wander by a few days).

All times here are BJD - 2400000 [d] unless named ``*_sc`` (spacecraft time,
on the same zero point).
"""

from __future__ import annotations

import numpy as np

from phasemod.io.quarters import KEPLER_QUARTERS_BKJD
from phasemod.constants import BKJD_TO_CATALOGUE, BTJD_TO_CATALOGUE, DAY, KEPLER_LC_CADENCE, KEPLER_ORBITAL_PERIOD

__all__ = [
    "KEPLER_QUARTERS_BKJD",
    "KEPLER_NYQUIST",
    "DEFAULT_BARYCENTRIC_AMPLITUDE",
    "DEFAULT_BARYCENTRIC_EPOCH",
    "quarter_windows",
    "download_gaps",
    "spacecraft_times",
    "barycentric_correction",
    "kepler_timestamps",
    "TESS_CADENCES_S",
    "ffi_cadence_s",
    "tess_nyquist",
    "parse_sectors",
    "tess_sector_windows",
    "tess_timestamps",
    "tess_noise_mmag",
]

# The real mission's quarter windows (first and last long-cadence stamp, BKJD)
# are shared with the readers, which assign quarters to time stamps.

#: Long-cadence Nyquist frequency 1 / (2 dt) [c/d] (~24.47 c/d).
KEPLER_NYQUIST = 0.5 / KEPLER_LC_CADENCE

#: Default amplitude of the barycentric light-time correction [s].  A sinusoid
#: of period 372.5 d fitted to the real BKJD stamps of KIC 9651065 has 203 s.
DEFAULT_BARYCENTRIC_AMPLITUDE = 200.0

#: Epoch [BJD - 2400000] at which the default barycentric correction crosses
#: zero going up; fitted to the real stamps of KIC 9651065 (BKJD 121.69).
DEFAULT_BARYCENTRIC_EPOCH = BKJD_TO_CATALOGUE + 121.69

#: Typical length of a monthly data-download gap [d].
DOWNLOAD_GAP_DAYS = 0.9

#: Nominal length of a Kepler "month" between downloads [d].
_MONTH_DAYS = 30.5


def _check_quarters(quarters) -> list[int]:
    """Sorted unique list of quarter numbers, or a ValueError naming the bad ones."""
    try:
        qs = sorted({int(q) for q in quarters})
    except TypeError as exc:
        raise ValueError(f"quarters must be an iterable of integers 0-17, got {quarters!r}") from exc
    bad = [q for q in qs if q not in KEPLER_QUARTERS_BKJD]
    if bad or not qs:
        raise ValueError(f"quarters must be a non-empty subset of 0-17; invalid: {bad or 'none given'}")
    return qs


def quarter_windows(quarters=range(18), start=None) -> dict[int, tuple[float, float]]:
    """Start and end of each selected quarter, BJD - 2400000 [d].

    Parameters
    ----------
    quarters : iterable of int, optional
        Kepler quarters, 0-17 (all by default).
    start : float, optional
        If given, shift the whole mission schedule so that Q0 starts at this
        time [BJD - 2400000]; by default the real dates (Q0 at 54953.54).

    Returns
    -------
    dict
        ``{quarter: (t_start, t_end)}`` in spacecraft time [d].
    """
    shift = BKJD_TO_CATALOGUE if start is None else float(start) - KEPLER_QUARTERS_BKJD[0][0]
    return {q: (KEPLER_QUARTERS_BKJD[q][0] + shift, KEPLER_QUARTERS_BKJD[q][1] + shift)
            for q in _check_quarters(quarters)}


def download_gaps(t_start: float, t_end: float,
                  gap_days: float = DOWNLOAD_GAP_DAYS) -> list[tuple[float, float]]:
    """Monthly data-download gaps inside one quarter.

    A quarter of length L holds ``max(1, round(L / 30.5))`` months; a gap of
    ``gap_days`` is centred on each boundary between months.

    Parameters
    ----------
    t_start, t_end : float
        Quarter window [d].
    gap_days : float, optional
        Length of each gap [d].

    Returns
    -------
    list of (float, float)
        ``(gap_start, gap_end)`` pairs [d]; empty for quarters of one month.
    """
    length = t_end - t_start
    n_months = max(1, int(round(length / _MONTH_DAYS)))
    centres = t_start + length * np.arange(1, n_months) / n_months
    return [(c - 0.5 * gap_days, c + 0.5 * gap_days) for c in centres]


def spacecraft_times(quarters=range(18), *, start=None, gaps=True, gap_days=DOWNLOAD_GAP_DAYS,
                     cadence=KEPLER_LC_CADENCE):
    """Uniform long-cadence grid in spacecraft time, with quarter and download gaps.

    All cadences lie on one grid ``t0 + n * cadence`` (Kepler's cadence counter
    runs through the gaps), ``t0`` being the start of Q0.

    Parameters
    ----------
    quarters : iterable of int, optional
        Kepler quarters, 0-17.
    start : float, optional
        Start of Q0 [BJD - 2400000]; real date by default (see :func:`quarter_windows`).
    gaps : bool, optional
        Leave out the monthly data-download gaps.
    gap_days : float, optional
        Length of each download gap [d].
    cadence : float, optional
        Sampling interval [d].

    Returns
    -------
    t_sc : numpy.ndarray
        Spacecraft times [d, BJD - 2400000 zero point], increasing.
    quarter : numpy.ndarray of int16
        Quarter of each point.
    """
    if not cadence > 0:
        raise ValueError(f"cadence must be positive, got {cadence}")
    windows = quarter_windows(quarters, start)
    t0 = quarter_windows([0], start)[0][0]
    times, qnum = [], []
    for q, (ta, tb) in windows.items():
        # The windows are the real first/last stamps, which lie on this grid to a few seconds.
        n = np.arange(np.round((ta - t0) / cadence), np.round((tb - t0) / cadence) + 1)
        t = t0 + n * cadence
        if gaps:
            keep = np.ones(t.size, dtype=bool)
            for ga, gb in download_gaps(ta, tb, gap_days):
                keep &= ~((t >= ga) & (t < gb))
            t = t[keep]
        times.append(t)
        qnum.append(np.full(t.size, q, dtype="int16"))
    return np.concatenate(times), np.concatenate(qnum)


def barycentric_correction(t_sc, amplitude=DEFAULT_BARYCENTRIC_AMPLITUDE, epoch=DEFAULT_BARYCENTRIC_EPOCH,
                           period=KEPLER_ORBITAL_PERIOD):
    """Light-time correction from spacecraft to barycentre [s].

    ``Delta(t) = amplitude * sin(2 pi (t - epoch) / period)``: a circular,
    sinusoidal model of Kepler's heliocentric orbit seen from the Kepler field.
    The BJD stamp of a cadence is ``t_sc + Delta(t_sc) / 86400``.

    Parameters
    ----------
    t_sc : array_like
        Spacecraft times [d].
    amplitude : float, optional
        Amplitude [s]; 0 gives BJD = spacecraft time.
    epoch : float, optional
        Upward zero crossing [d, same scale as ``t_sc``].
    period : float, optional
        Kepler's orbital period [d].

    Returns
    -------
    numpy.ndarray
        Correction [s].
    """
    return amplitude * np.sin(2.0 * np.pi * (np.asarray(t_sc, dtype=float) - epoch) / period)


def kepler_timestamps(quarters=range(18), *, start=None, gaps=True, gap_days=DOWNLOAD_GAP_DAYS,
                      barycentric_amplitude=DEFAULT_BARYCENTRIC_AMPLITUDE,
                      barycentric_epoch=DEFAULT_BARYCENTRIC_EPOCH, cadence=KEPLER_LC_CADENCE):
    """Barycentric (BJD - 2400000) long-cadence time stamps of a Kepler target.

    Parameters
    ----------
    quarters : iterable of int, optional
        Kepler quarters, 0-17 (all by default: 1470 d, ~65,000 points with gaps).
        A subset such as ``[1]`` gives a short light curve for tests.
    start : float, optional
        Start of Q0 [BJD - 2400000]; the real date 54953.54 by default.
    gaps : bool, optional
        Leave out the monthly data-download gaps (~0.9 d every ~30 d).
    gap_days : float, optional
        Length of each download gap [d].
    barycentric_amplitude : float, optional
        Amplitude of the light-time correction [s]; 0 gives uniform stamps.
    barycentric_epoch : float, optional
        Zero crossing of the correction [BJD - 2400000].
    cadence : float, optional
        Sampling interval in spacecraft time [d].

    Returns
    -------
    time : numpy.ndarray
        BJD - 2400000 [d], strictly increasing.
    quarter : numpy.ndarray of int16
        Quarter of each point.
    """
    t_sc, quarter = spacecraft_times(quarters, start=start, gaps=gaps, gap_days=gap_days, cadence=cadence)
    time = t_sc + barycentric_correction(t_sc, barycentric_amplitude, barycentric_epoch) / DAY
    return time, quarter


# ---------------------------------------------------------------------------
# TESS
# ---------------------------------------------------------------------------

#: Start of sector 1, BTJD [d] (first 2-min stamp of the archive's sector 1 files, 2018 Jul 25).
TESS_SECTOR1_START_BTJD = 1325.29
#: Mean length of a sector [d]: two 13.7-d orbits of the spacecraft.
TESS_SECTOR_DAYS = 27.4
#: Length of the data-downlink gap at perigee in the middle of each sector (and between sectors) [d].
TESS_ORBIT_GAP_DAYS = 1.0
#: Interval between momentum dumps [d] (3.125 d in the primary mission's later sectors; 2.5 d in the
#: first ones, ~4-6 d in the extended missions); cadences around each dump are flagged (QUALITY bit 32).
TESS_MOMENTUM_DUMP_DAYS = 3.125
#: Length of each momentum-dump gap [d] (the flagged cadences around a dump, ~10 min).
TESS_DUMP_GAP_DAYS = 10.0 / 1440.0

#: The cadences TESS light curves come in [s]: SPOC 20-s and 2-min target data, and the
#: full-frame-image cadences of the primary (30 min, sectors 1-26), first extended (10 min,
#: sectors 27-55) and second extended mission (200 s, sectors 56 on).
TESS_CADENCES_S = (20.0, 120.0, 200.0, 600.0, 1800.0)


def ffi_cadence_s(sector: int) -> float:
    """Full-frame-image cadence of a TESS sector [s]: 1800 (1-26), 600 (27-55), 200 (56 on)."""
    sector = int(sector)
    if sector < 1:
        raise ValueError(f"TESS sectors start at 1, got {sector}")
    return 1800.0 if sector <= 26 else 600.0 if sector <= 55 else 200.0


def tess_nyquist(cadence_s: float) -> float:
    """Nyquist frequency 1 / (2 dt) of a TESS cadence [c/d] (360 c/d at 2 min, 24 c/d at 30 min)."""
    if not cadence_s > 0:
        raise ValueError(f"cadence must be positive, got {cadence_s}")
    return 0.5 * DAY / float(cadence_s)


def parse_sectors(sectors) -> tuple[int, ...]:
    """Sorted unique TESS sectors from ints, or text such as ``"14;15;16"``, ``"14-26"``, ``"40,41"``."""
    if isinstance(sectors, (int, np.integer)):
        items = [int(sectors)]
    elif isinstance(sectors, str):
        items = []
        for part in sectors.replace(",", ";").replace(" ", ";").split(";"):
            part = part.strip()
            if not part:
                continue
            if "-" in part[1:]:
                lo, hi = part.split("-", 1)
                items.extend(range(int(lo), int(hi) + 1))
            else:
                items.append(int(float(part)))
    else:
        items = [int(s) for s in sectors]
    out = tuple(sorted(set(items)))
    if not out or out[0] < 1:
        raise ValueError(f"sectors must be a non-empty list of TESS sectors >= 1, got {sectors!r}")
    return out


def tess_sector_windows(sectors, start_btjd: float = TESS_SECTOR1_START_BTJD,
                        sector_days: float = TESS_SECTOR_DAYS) -> dict[int, tuple[float, float]]:
    """Approximate start and end of TESS sectors, BJD - 2400000 [d].

    Sector n starts ``start_btjd + (n - 1) * sector_days`` (BTJD); the real sectors
    drift from this by up to a few days over the years, which a simulation can ignore.
    """
    from_btjd = BTJD_TO_CATALOGUE
    return {s: (from_btjd + start_btjd + (s - 1) * sector_days, from_btjd + start_btjd + s * sector_days)
            for s in parse_sectors(sectors)}


def tess_timestamps(sectors, cadence_s: float = 120.0, *, gaps: bool = True,
                    orbit_gap_days: float = TESS_ORBIT_GAP_DAYS,
                    dump_interval_days: float | None = TESS_MOMENTUM_DUMP_DAYS,
                    dump_gap_days: float = TESS_DUMP_GAP_DAYS, barycentric_amplitude: float = 0.0,
                    barycentric_epoch: float = BTJD_TO_CATALOGUE + TESS_SECTOR1_START_BTJD):
    """Barycentric time stamps (BJD - 2400000) of a TESS target observed in some sectors.

    Each sector is two spacecraft orbits; the downlink at each perigee leaves
    a gap of ``orbit_gap_days`` in the middle of the sector and at its end.
    Momentum dumps every ``dump_interval_days`` remove ``dump_gap_days``.
    Cadences lie on one grid ``t0 + n * cadence`` per sector.  Consecutive
    sectors make a continuous-viewing-zone star (e.g. ``"1-13"``: a year).

    Parameters
    ----------
    sectors : int, str or iterable of int
        TESS sectors (:func:`parse_sectors`).
    cadence_s : float or callable, optional
        Sampling interval [s] (20, 120, 200, 600 or 1800 in the real data), or a
        function sector -> cadence (e.g. :func:`ffi_cadence_s`).
    gaps : bool, optional
        Leave out the orbit and momentum-dump gaps.
    orbit_gap_days, dump_interval_days, dump_gap_days : float, optional
        Gap lengths and dump interval [d]; ``dump_interval_days=None``: no dumps.
    barycentric_amplitude : float, optional
        Amplitude [s] of a sinusoidal (one-year) light-time correction from the
        spacecraft to the barycentre, ~500 cos(ecliptic latitude) s; 0 (default)
        gives uniform stamps (a star at an ecliptic pole, the CVZ).
    barycentric_epoch : float, optional
        Upward zero crossing of that correction [BJD - 2400000].

    Returns
    -------
    time : numpy.ndarray
        BJD - 2400000 [d], strictly increasing.
    sector : numpy.ndarray of int16
        Sector of each point.
    cadence : numpy.ndarray of float64
        Sampling interval of each point [s].
    """
    times, secs, cads = [], [], []
    for s, (ta, tb) in tess_sector_windows(sectors).items():
        dt_s = float(cadence_s(s) if callable(cadence_s) else cadence_s)
        if not dt_s > 0:
            raise ValueError(f"cadence must be positive, got {dt_s}")
        dt = dt_s / DAY
        t = ta + dt * np.arange(int(np.floor((tb - ta - (orbit_gap_days if gaps else 0.0)) / dt)))
        if gaps:
            mid = ta + 0.5 * (tb - ta)
            keep = ~((t >= mid - 0.5 * orbit_gap_days) & (t < mid + 0.5 * orbit_gap_days))
            if dump_interval_days:
                for orbit_start in (ta, mid + 0.5 * orbit_gap_days):
                    dumps = orbit_start + dump_interval_days * np.arange(1, 10)
                    for d in dumps[dumps < orbit_start + 0.5 * (tb - ta) - orbit_gap_days]:
                        keep &= ~((t >= d) & (t < d + dump_gap_days))
            t = t[keep]
        times.append(t)
        secs.append(np.full(t.size, s, dtype="int16"))
        cads.append(np.full(t.size, dt_s))
    t_sc = np.concatenate(times)
    time = t_sc + barycentric_correction(t_sc, barycentric_amplitude, barycentric_epoch, 365.25) / DAY
    return time, np.concatenate(secs), np.concatenate(cads)


def tess_noise_mmag(tmag: float, cadence_s: float = 120.0) -> float:
    """White-noise level of one TESS cadence [mmag ~ ppt] for a star of TESS magnitude ``tmag``.

    Photon noise of 1.5e4 e-/s at T = 10 (Sullivan et al. 2015), in quadrature with
    a floor of 30 ppm per hour scaled to the cadence, and a read and sky
    term that makes faint stars (T > 13) noisier.  A rough model (good to a factor of ~2
    against the scatter of the archive's light curves), for simulations only.
    """
    if not cadence_s > 0:
        raise ValueError(f"cadence must be positive, got {cadence_s}")
    electrons = 1.5e4 * float(cadence_s) * 10.0 ** (-0.4 * (float(tmag) - 10.0))
    background = 2.5e2 * float(cadence_s)  # sky + read noise per cadence [e-], ~T = 16 star
    shot = 1e6 * np.sqrt(electrons + background) / electrons
    floor = 30.0 * np.sqrt(3600.0 / float(cadence_s))
    return float(np.hypot(shot, floor) / 1e3)
