"""Phase modulation with or without amplitude modulation: an orbit or a beat?

An orbit delays the light of a pulsation: its phase is modulated and its
amplitude is not (to first order in ``2 pi nu a sin i / c``; the paper's
Sect 2).  A weak unresolved neighbour at ``nu + delta`` (a rotational
multiplet component, a close mode, a combination frequency) beats with the
mode: the phase *and* the relative amplitude of the sum oscillate at
``delta``, with equal amplitudes (``r`` radians and ``r`` as a fraction, for
a neighbour of relative amplitude ``r``).  Several modes of one star split by
the same rotation beat at the same frequency, so the weighted-mean delays
show a periodicity common to several modes, indistinguishable from an orbit
by the delays alone.  Their amplitudes tell them apart:
:func:`modulation_at` measures, per mode, the phase modulation [rad] and
the relative amplitude modulation at one frequency from the segments'
phases and amplitudes, and :func:`beat_signature` combines the modes: the
ratio of amplitude to phase modulation (~1 for a beat, ~0 for an orbit)
and the significance of the amplitude modulation.

Three modes whose frequencies add up, with signs, to within ``delta`` of a
multiple of the sampling frequency (``nu_a + nu_b + nu_c = k / cadence -
delta``; ``k = 0`` is a near-resonant triplet, ``nu_c ~ nu_a + nu_b``)
beat all three at ``delta``: the combination of any two (or its Nyquist
reflection) lies ``delta`` from the third.  The combinations are weak, often
below the noise of the light curve and never picked, so the amplitude
swings may be lost in the noise while the phases of three strong modes show
the beat together.  :func:`combination_beat_modes` finds such triples, and
:func:`beat_signature` counts their modes as beating.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from scipy import stats

from phasemod.constants import DAY, KEPLER_LC_CADENCE, KEPLER_ORBITAL_PERIOD
from phasemod.photometry import spectrum
from phasemod.photometry.cadence import KNOWN_CADENCES

__all__ = ["ModeSeries", "mode_series", "modulation_at", "combination_beat_modes", "cadence_of", "beat_signature"]

#: False-alarm probability of the pooled amplitude modulation of a beating triple's modes.
_TRIPLE_ALPHA = 1.0e-3
#: Largest light travel time across the spacecraft's orbit [s]: 1 au / c times the cosine of the
#: lowest ecliptic latitude of Kepler's field (~53 deg); 1 au / c for any other cadence.
_BARYCENTRIC_AMPLITUDE_KEPLER = 300.0
_BARYCENTRIC_AMPLITUDE_ANY = 499.0


def _spacecraft_orbit(cadence: float | None) -> tuple:
    """(orbital period [d], largest barycentric light travel time [s]) of the spacecraft that samples at ``cadence``."""
    if cadence and abs(cadence / KEPLER_LC_CADENCE - 1.0) < 0.01:
        return KEPLER_ORBITAL_PERIOD, _BARYCENTRIC_AMPLITUDE_KEPLER
    return 365.25, _BARYCENTRIC_AMPLITUDE_ANY


def _sinusoid_fit(t, y, sigma, frequency):
    """Weighted fit of offset, gradient, cos and sin at ``frequency``; (cos, sin), their covariance."""
    span = max(float(np.ptp(t)), 1e-9)
    arg = 2.0 * np.pi * frequency * t
    design = np.column_stack([np.ones_like(t), (t - t.mean()) / span, np.cos(arg), np.sin(arg)])
    w = 1.0 / sigma**2
    normal = design.T @ (design * w[:, None])
    coef = np.linalg.solve(normal, design.T @ (w * y))
    resid = y - design @ coef
    # errors scaled by the reduced chi^2 where above 1: other signals in the curve are noise here
    red = max(1.0, float(np.sum(w * resid**2)) / max(t.size - 4, 1))
    return coef[2:], np.linalg.inv(normal)[2:, 2:] * red


class ModeSeries:
    """The per-mode series of a delay table that :func:`modulation_at` needs, taken out once.

    :func:`modulation_at` and :func:`beat_signature` are called at several
    candidate frequencies of one table (:func:`phasemod.timedelays.periodicity.dominant_period`);
    what does not depend on the frequency (each mode's phases, weights and
    detrended relative amplitudes, the span and cadence of the table) is
    computed here once, with the same arithmetic.
    """

    def __init__(self, delays: pd.DataFrame):
        self.valid = "amplitude" in delays.columns and "mode" in delays.columns
        self.modes = []
        if not self.valid:
            return
        label = delays["mode"].astype(str).to_numpy()
        per_mode = label != "mean"
        label = label[per_mode]
        time, tau, tau_err, amplitude, frequency = (
            delays[c].to_numpy(float)[per_mode] for c in ("time", "tau", "tau_err", "amplitude", "frequency"))
        usable = (np.isfinite(tau) & np.isfinite(tau_err) & (tau_err > 0) & np.isfinite(amplitude) & (amplitude > 0))
        for name in sorted(set(label)):  # as a groupby of the per-mode rows, sorted by label
            rows = np.flatnonzero((label == name) & usable)
            if rows.size < 8:
                continue
            t = time[rows]
            nu = float(frequency[rows[0]])
            to_rad = 2.0 * np.pi * nu / DAY
            phase, phase_err = tau[rows] * to_rad, tau_err[rows] * to_rad
            amp = amplitude[rows]
            rel = amp / np.median(amp) - 1.0
            # the amplitudes weighted like the phases (white noise moves both alike, in radians and as a fraction)
            w = 1.0 / phase_err**2
            span = float(np.ptp(t))
            rel = rel - np.polyval(np.polyfit(t - t.mean(), rel, 1, w=np.sqrt(w)), t - t.mean())
            self.modes.append((name, nu, t, phase, phase_err, w, rel, span))
        self.span = float(np.ptp(time)) if time.size else 0.0
        self.cadence = cadence_of(delays)


def mode_series(delays: pd.DataFrame) -> ModeSeries:
    """:class:`ModeSeries` of a delay table, to pass to :func:`modulation_at` and :func:`beat_signature`."""
    return ModeSeries(delays)


def modulation_at(delays: pd.DataFrame, frequency: float, window_cycles: float = 10.0,
                  series: ModeSeries | None = None, comb: float | None = None) -> pd.DataFrame:
    """Each mode's phase and amplitude modulation at ``frequency`` [c/d].

    Parameters
    ----------
    delays : pandas.DataFrame
        A :func:`~phasemod.timedelays.segments.measure_time_delays` table with
        per-mode rows carrying ``frequency`` [c/d], ``time`` [d], ``tau`` [s],
        ``tau_err`` [s] and ``amplitude`` (any unit: it is taken relative to
        the mode's median).
    frequency : float
        Modulation frequency [c/d].
    window_cycles : float
        Half-width, in resolution elements 1 / span, of the window around
        ``frequency`` whose mean amplitude is the amplitude modulation's
        local noise (the innermost 2 elements left out).
    series : ModeSeries, optional
        :func:`mode_series` of ``delays``, when it was taken out already
        (several frequencies of one table).
    comb : float, optional
        Spacing [c/d] of lines about ``frequency`` that belong to the same
        signal (the barycentric sidelobes of a reflected combination's beat,
        ``1 / P_orbit`` apart): within 1 / span of any of them the spectrum
        is left out of the noise, and the window is twice as wide, so that
        a beat spread over its sidelobes is not its own noise.

    Returns
    -------
    pandas.DataFrame
        One row per mode: ``mode``, ``nu`` [c/d], ``pm`` and ``pm_err``
        (amplitude of the phase modulation, ``2 pi nu tau``, and its 1-sigma
        error [rad]), ``pm_snr2`` (its chi^2 against zero, 2 degrees of
        freedom: the mode's share of the peak), ``am`` (relative amplitude
        modulation, dimensionless) and ``am_snr`` (``am`` over the mean
        amplitude of the amplitude modulation's spectrum near
        ``frequency``: a slow wander of the amplitude raises both, a beat only
        ``am``).  Empty if the table has no ``amplitude`` column or no
        per-mode rows of 8 segments or more.
    """
    columns = ["mode", "nu", "pm", "pm_err", "pm_snr2", "am", "am_snr"]
    series = ModeSeries(delays) if series is None else series
    if not series.valid:
        return pd.DataFrame(columns=columns)
    rows = []
    for name, nu, t, phase, phase_err, w, rel, span in series.modes:
        cp, cov_p = _sinusoid_fit(t, phase, phase_err, frequency)
        half = window_cycles * (2.0 if comb else 1.0)
        offsets = np.arange(-half, half + 0.1, 0.5) / span
        keep = (np.abs(offsets) >= 2.0 / span) & (frequency + offsets > 0.5 / span)
        if comb:
            lines = comb * np.arange(1, int(half / (span * comb)) + 2)
            keep &= np.min(np.abs(np.abs(offsets)[:, None] - lines[None, :]), axis=1) >= 1.0 / span
        near = frequency + offsets[keep]
        amps = spectrum.amplitude_at(t, rel, np.concatenate([[frequency], near]), weights=w)  # one direct sum
        am = float(amps[0])
        noise = float(np.mean(amps[1:])) if near.size else np.nan
        rows.append({
            "mode": name, "nu": nu,
            "pm": float(np.hypot(*cp)), "pm_err": float(np.sqrt(0.5 * np.trace(cov_p))),
            "pm_snr2": float(cp @ np.linalg.solve(cov_p, cp)),
            "am": float(am), "am_snr": float(am / noise) if noise > 0 else np.nan,
        })
    return pd.DataFrame(rows, columns=columns)


def combination_beat_modes(freqs, frequency: float, tolerance: float, cadence: float | None) -> list:
    """Triples of modes that beat at ``frequency`` [c/d] through their combinations.

    Every multiset of three modes ``a <= b <= c`` (a mode may appear twice:
    ``2 nu_a + nu_c``, a harmonic's combination) and every sign pattern
    ``nu_a +- nu_b +- nu_c`` is taken to the nearest multiple ``k`` of the
    sampling frequency ``1 / cadence`` (``k = 0`` only if ``cadence`` is
    None); a triple whose distance ``delta`` from it lies within
    ``tolerance`` [c/d] of ``frequency`` beats there.  For ``k != 0`` the
    reflection is sampled at barycentric time stamps whose rate follows the
    spacecraft around the Sun, so its beat is phase modulated with the
    spacecraft's orbit, with index ``beta = 2 pi k A / cadence`` for a light
    travel time ``A`` across that orbit (Kepler: up to ~300 s, so ``beta``
    = 1.1 at ``k = 1`` and 2.1 at ``k = 2``), and ``delta + n / P_orbit``
    match as well for ``|n| <= beta + 1`` (Carson's rule: the sidelobes
    that hold the power; Kepler: 372.5 d, a year otherwise).  A triple
    summing near twice the Kepler sampling frequency beats as strongly at
    ``delta - 2 / P_orbit`` as at ``delta``.

    Returns
    -------
    list of tuple of int
        The distinct indices into ``freqs`` of each matching triple.
    """
    f = np.asarray(freqs, dtype=float)
    n = f.size
    if n < 2:
        return []
    fs = 1.0 / cadence if cadence else np.inf
    year, light_time = _spacecraft_orbit(cadence)
    i, j, k = (x.ravel() for x in np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij"))
    keep = (i <= j) & (j <= k) & ~((i == j) & (j == k))
    i, j, k = i[keep], j[keep], k[keep]
    found = []
    for sj in (1.0, -1.0):
        for sk in (1.0, -1.0):
            value = f[i] + sj * f[j] + sk * f[k]
            order = np.round(value / fs) if np.isfinite(fs) else np.zeros_like(value)
            delta = np.abs(value - fs * order) if np.isfinite(fs) else np.abs(value)
            hit = np.abs(delta - frequency) < tolerance
            # sidelobes of the barycentric phase modulation (Carson's rule), none for k = 0
            n_side = np.where(order != 0, np.floor(2.0 * np.pi * np.abs(order) * fs * light_time / DAY) + 1.0, 0.0) \
                if np.isfinite(fs) else np.zeros_like(value)
            for n in range(1, int(n_side.max(initial=0.0)) + 1):
                for side in (-1.0, 1.0):
                    hit |= (n <= n_side) & (np.abs(delta + side * n / year - frequency) < tolerance)
            for a, b, c in zip(i[hit], j[hit], k[hit]):
                triple = tuple(sorted({int(a), int(b), int(c)}))
                if triple not in found:
                    found.append(triple)
    return found


def cadence_of(delays: pd.DataFrame) -> float | None:
    """The light curve's sampling interval [d], from the fullest segment of a delay table (None if unknown).

    ``(segment_end - segment_start) / n_points`` of the segment with most
    points, taken to the nearest known cadence
    (:data:`phasemod.photometry.cadence.KNOWN_CADENCES`) within 10 per cent.
    """
    if not {"segment_start", "segment_end", "n_points"} <= set(delays.columns):
        return None
    rows = delays[(delays["mode"].astype(str) != "mean") & (delays["n_points"] > 1)]
    if rows.empty:
        return None
    best = rows.loc[rows["n_points"].idxmax()]
    step = float(best["segment_end"] - best["segment_start"]) / float(best["n_points"])
    ratios = np.abs(np.log(np.asarray(KNOWN_CADENCES) / step))
    return float(KNOWN_CADENCES[int(np.argmin(ratios))]) if ratios.min() < np.log(1.1) else None


def beat_signature(delays: pd.DataFrame, frequency: float, am_snr_min: float = 4.0, am_ratio_min: float = 0.5,
                   series: ModeSeries | None = None) -> dict:
    """How much of the phase modulation at ``frequency`` [c/d] is a beat's.

    A mode is *beat-like* at ``frequency`` when its amplitude modulation is
    a peak there (``am_snr >= am_snr_min`` against its own spectrum nearby)
    as large as a beat's (``am >= am_ratio_min * pm``: a beat moves the
    amplitude, as a fraction, as much as the phase in radians).  The modes
    are weighted by their share of the phase modulation (``pm_snr2``), so
    that a mode whose amplitude swings for other reasons (a frequency near
    the Nyquist frequency, a wandering amplitude) but that carries little of
    the peak does not veto an orbit the other modes show.  The modes of a
    triple whose combinations beat at ``frequency``
    (:func:`combination_beat_modes`, within 1.5 / span, at the sampling
    frequency of :func:`cadence_of`) are beat-like together when their
    amplitude modulation, pooled, is significant (``sum (pi / 4) am_snr^2``,
    Gamma-distributed for noise, at FAP < 1e-3; the noise taken without the
    barycentric sidelobes of the beat, ``modulation_at(comb=...)``) and as large as a beat's
    (``sum w am^2 / sum w pm^2 >= am_ratio_min^2``): a weak combination
    beats with three strong modes whose amplitude swings may each be lost in
    the noise.

    Returns
    -------
    dict
        ``fraction`` (share of the phase modulation's chi^2 in beat-like
        modes, 0-1; NaN without segment amplitudes), ``n_modes``,
        ``beat_modes`` (their names), ``combination_modes`` (the names of
        those in a beating triple whose amplitudes swing with it), ``table`` (:func:`modulation_at`'s).

    ``series``: :func:`mode_series` of ``delays`` where it was taken out already.
    """
    series = ModeSeries(delays) if series is None else series
    table = modulation_at(delays, frequency, series=series)
    if table.empty or not np.isfinite(table["pm_snr2"]).any() or table["pm_snr2"].sum() <= 0:
        return {"fraction": np.nan, "n_modes": int(len(table)), "beat_modes": [], "combination_modes": [],
                "table": table}
    span = series.span
    triples = combination_beat_modes(table["nu"].to_numpy(), frequency, 1.5 / span, series.cadence) if span > 0 else []
    in_triple = np.zeros(len(table), bool)
    w = 1.0 / table["pm_err"].to_numpy() ** 2
    if triples:
        # a reflected combination's beat lies at every barycentric sidelobe: none of them is noise
        am_snr = modulation_at(delays, frequency, series=series, comb=1.0 / _spacecraft_orbit(series.cadence)[0])
        am_snr = am_snr["am_snr"].to_numpy()
    for triple in triples:
        rows = list(triple)
        pooled = float(np.sum(0.25 * np.pi * np.nan_to_num(am_snr[rows]) ** 2))
        am2 = np.sum(w[rows] * table["am"].to_numpy()[rows] ** 2)
        pm2 = np.sum(w[rows] * table["pm"].to_numpy()[rows] ** 2)
        if stats.gamma.sf(pooled, len(rows)) < _TRIPLE_ALPHA and am2 >= am_ratio_min**2 * pm2:
            in_triple[rows] = True
    beat = ((table["am_snr"] >= am_snr_min) & (table["am"] >= am_ratio_min * table["pm"])).to_numpy() | in_triple
    fraction = float(table.loc[beat, "pm_snr2"].sum() / table["pm_snr2"].sum())
    return {"fraction": fraction, "n_modes": int(len(table)), "beat_modes": table.loc[beat, "mode"].tolist(),
            "combination_modes": table.loc[in_triple, "mode"].tolist(), "table": table}
