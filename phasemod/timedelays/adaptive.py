"""Segment length adapted to the orbit the delays show (paper Sect 2.2.1, Fig 1).

Ten-day segments alias a short orbit and, folded on a period nearly
commensurate with them, leave part of the orbit unsampled.
:func:`adaptive_time_delays` measures the delays once, finds their dominant
periodicity (:func:`phasemod.timedelays.periodicity.dominant_period`), and
measures them again with the segment length that orbit needs
(:func:`choose_segment_length`), fitting the unresolved partners of the modes
in every segment (:func:`fitted_partners`) and leaving out the modes short
segments cannot resolve (:func:`resolved_modes`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.config import defaults
from phasemod.constants import KEPLER_LC_CADENCE
from phasemod.photometry.cadence import snap_cadence
from phasemod.photometry.frequencies import sinusoids
from phasemod.timedelays.periodicity import dominant_period
from phasemod.timedelays.segments import TRIG_CACHE_POINTS, measure_time_delays

# The survey's default settings (phasemod/config_schema.yaml, the one place they are written).
TIMEDELAYS = defaults("timedelays")

#: Short data (fewer configured segments than ``min_segments``): the segments are halved until there are this
#: many times ``min_segments`` of them (issue 17 item 3: one 2-min sector, P = 8-12 d binaries, 2.5-d segments
#: gave 11 delays and no detection, 1.25-d segments 21 and the orbit).
SHORT_DATA_SEGMENTS = 2
#: ... and not below the length that holds this many points per fitted parameter (2 per mode and a mean) at the
#: data's cadence: one 30-min FFI sector, P = 8 d, a1 sin i / c 150 s, 7 modes: 1.25-d segments (60 points)
#: gave 96.8 s, 2.5-d segments (120 points) 146.7 s; 2-min data is not limited by it.
SHORT_DATA_POINTS_PER_PARAMETER = 8


def short_data_floor(time, n_modes: int) -> float:
    """Shortest segment [d] of short data: :data:`SHORT_DATA_POINTS_PER_PARAMETER` x (2 n_modes + 1) cadences.

    The cadence is the light curve's median time step, snapped to a known one
    (:func:`phasemod.photometry.cadence.snap_cadence`; a mixed light curve: its commonest).
    """
    time = np.asarray(time, dtype=float)
    if time.size < 2:
        return 0.0
    step = snap_cadence(float(np.median(np.diff(time))))
    return SHORT_DATA_POINTS_PER_PARAMETER * (2 * int(n_modes) + 1) * step

__all__ = [
    "largest_phase_gap",
    "choose_segment_length",
    "resolved_modes",
    "fitted_partners",
    "adaptive_time_delays",
]


def largest_phase_gap(mid_times, porb):
    """Largest gap [in orbital phase, 0-1] between segment mid-times folded on ``porb``."""
    phase = np.sort(np.mod(np.asarray(mid_times, dtype=float) / porb, 1.0))
    return float(np.max(np.diff(np.concatenate([phase, [phase[0] + 1.0]]))))


def choose_segment_length(
    time, porb, default=TIMEDELAYS["segment_length"], min_length=None, max_phase_gap=0.1, short_eta=0.25, floor=1.0, step=0.01
):
    """Segment length [d] suited to an orbit of period ``porb``.

    * Short orbits (``default / porb > short_eta``): shorten the segments to
      ``porb * short_eta``, but not below ``min_length`` (the reciprocal of the
      smallest separation of the modes used, so that each segment still
      resolves them) nor below ``floor``.
    * Otherwise, if folding the default segments on ``porb`` leaves a phase gap
      larger than ``max_phase_gap`` (a segment length commensurate with the
      orbit, the paper's Fig 1: 10.00 d against 9.92 d at P = 40 d), take the
      length closest to the default, between 0.85 and 1.15 times it, that
      covers the orbit best.

    Parameters
    ----------
    time : array_like
        Light-curve time stamps [d].
    porb : float
        Orbital period estimate [d].
    default : float, optional
        The configured segment length [d].
    min_length : float, optional
        Shortest length the mode separations allow [d].

    Returns
    -------
    length : float
        Chosen segment length [d].
    reason : str
        Why (empty when the default was kept).
    """
    time = np.asarray(time, dtype=float)
    lower = max(floor, min_length or 0.0)
    if default / porb > short_eta and default > lower:
        length = max(lower, porb * short_eta)
        return float(length), f"short orbit (P = {porb:.3g} d): segments shortened to {length:.3g} d"

    def gap(length):
        mids = time[0] + length * (np.arange(int((time[-1] - time[0]) / length)) + 0.5)
        return largest_phase_gap(mids, porb)

    if gap(default) <= max_phase_gap:
        return float(default), ""
    lengths = default + np.concatenate([[0.0], np.ravel(np.column_stack([-1, 1]) * np.arange(step, 0.15 * default, step)[:, None])])
    lengths = lengths[lengths >= lower]
    if not lengths.size:  # every nearby length is shorter than the modes allow (short data): keep the default
        return float(default), ""
    gaps = np.array([gap(x) for x in lengths])
    ok = np.flatnonzero(gaps <= max_phase_gap)
    best = lengths[ok[0]] if ok.size else lengths[np.argmin(gaps)]
    return float(best), (
        f"segment length {default:g} d nearly commensurate with P = {porb:.4g} d "
        f"(phase gap {gap(default):.2f}); using {best:.3f} d (gap {gap(best):.2f})"
    )


def resolved_modes(freqs, amplitudes, length: float, factor: float = 1.5) -> np.ndarray:
    """The strongest modes that segments ``length`` [d] long resolve from each other.

    Greedy by amplitude: a mode is kept if it is at least ``factor / length``
    [c/d] from every mode already kept (the phases of a pair closer than
    ~1/length cannot be told apart in one segment).

    Returns
    -------
    numpy.ndarray
        Sorted indices into ``freqs``.
    """
    freqs, amplitudes = np.asarray(freqs, dtype=float), np.asarray(amplitudes, dtype=float)
    keep = []
    for k in np.argsort(-amplitudes, kind="stable"):
        if all(abs(freqs[k] - freqs[j]) >= factor / length for j in keep):
            keep.append(int(k))
    return np.array(sorted(keep), dtype=int)


def adaptive_time_delays(
    time, flux, freqs, t_ref, reference_phases, segment_length=TIMEDELAYS["segment_length"],
    min_coverage=TIMEDELAYS["min_coverage"], min_segments=TIMEDELAYS["min_segments"],
    auto_segment=TIMEDELAYS["auto_segment"], snr_min=TIMEDELAYS["auto_segment_snr"], floor=1.0, amplitudes=None,
    short_eta=0.25, partners=None, min_partner_ratio=TIMEDELAYS["partner_min_ratio"], columns=None,
):
    """Time delays with the segment length adapted to the orbit they show.

    1. Delays with the configured segment length; the strongest periodicity
       between 2 segment lengths and the data span.
    2. Short orbits alias at that length, so the delays are measured again
       with short segments and searched between their Nyquist limit and 2
       configured segment lengths.  Without ``amplitudes`` this is done only
       if every pair of modes is resolved by segments shorter than half the
       configured length (1.5 / smallest separation, at least ``floor``);
       with ``amplitudes`` the short segments are ``short_eta`` times the
       configured length (at least ``floor``) and only the strongest modes
       they resolve are used (:func:`resolved_modes`).
    3. If the more significant of the two peaks has S/N >= ``snr_min``, the
       segment length for that period follows
       :func:`choose_segment_length`, and the delays are measured again.
       With ``amplitudes``, an orbit that wants segments shorter than the
       closest pair of modes allows gets them: the weaker mode of each pair
       those segments do not resolve is left out (and subtracted from the
       light curve at its global amplitude and phase).

    Parameters
    ----------
    time, flux : array_like
        Light curve [d], [mmag] (weaker modes already subtracted if wanted).
    freqs, reference_phases : array_like
        Frequencies [c/d] and full-light-curve phases [rad] of the used modes.
    t_ref : float
        Phase reference time [d].
    amplitudes : array_like, optional
        Their full-light-curve amplitudes [mmag]; switch on the choice of
        resolved modes for short segments.
    partners : pandas.DataFrame, optional
        Picks not used for delays (``frequency``, ``amplitude``, ``phase``
        at ``t_ref``), still in ``flux``.  For every segment length, a pick
        that the segments do not resolve from a measured mode (closer than
        1 / length) but can still separate from it (at least 0.5 / length
        away), and that has at least ``min_partner_ratio`` of its amplitude,
        is fitted in every segment with the modes (``extra_freqs`` of
        :func:`~phasemod.timedelays.segments.measure_time_delays`):
        subtracting it with its global phase would leave
        its own phase modulation beating in the mode's phases and bias the
        delays low.  The other picks are subtracted at their global amplitude
        and phase.
    columns : dict, optional
        Cache of the cosines and sines of the fitted frequencies on ``time``
        (:func:`~phasemod.timedelays.segments.trig_columns`), kept between the
        segment lengths tried and between calls on the same ``time`` and
        ``t_ref``; by default a new one for light curves of at most
        :data:`~phasemod.timedelays.segments.TRIG_CACHE_POINTS` points (none
        for longer ones, whose columns would not fit that bound).

    Returns
    -------
    delays : pandas.DataFrame
        As :func:`~phasemod.timedelays.segments.measure_time_delays`;
        ``mode`` keeps the index into ``freqs`` when modes are left out.
    info : dict
        ``segment_length`` [d], ``segment_reason``, ``period_estimate`` [d],
        ``period_snr``, ``modes_left_out`` (indices into ``freqs``).
    """
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    reference_phases = np.atleast_1d(np.asarray(reference_phases, dtype=float))

    amps = np.ones(freqs.size) if amplitudes is None else np.asarray(amplitudes, dtype=float)
    others = partners if partners is not None and len(partners) else None
    cache = columns if columns is not None else ({} if np.size(time) <= TRIG_CACHE_POINTS else None)
    waves = {}  # the subtracted picks' cosines, for every segment length tried

    def measure(length, subset=None):
        subset = np.arange(freqs.size) if subset is None else np.asarray(subset)
        rest = np.setdiff1d(np.arange(freqs.size), subset)
        # modes left out, and picks neither fitted with the modes nor part of them, are subtracted
        sub_f, sub_a, sub_p = [freqs[rest]], [amps[rest]], [reference_phases[rest]]
        extra = np.zeros(0)
        if others is not None:
            fit_it = fitted_partners(others, freqs[subset], amps[subset], length, min_partner_ratio)
            extra = others["frequency"].to_numpy()[fit_it]
            kept = others[~fit_it]
            sub_f.append(kept["frequency"].to_numpy())
            sub_a.append(kept["amplitude"].to_numpy())
            sub_p.append(kept["phase"].to_numpy())
        sub_f, sub_a, sub_p = (np.concatenate(x) for x in (sub_f, sub_a, sub_p))
        f = flux - sinusoids(time, sub_f, sub_a, sub_p, t_ref, cache=waves) if sub_f.size else flux
        table = measure_time_delays(
            time, f, freqs[subset], segment_length=length, min_coverage=min_coverage, t_ref=t_ref,
            reference_phases=reference_phases[subset], extra_freqs=extra, columns=cache,
        )
        table.attrs["partners_fitted"] = [float(x) for x in extra]
        if rest.size:
            labels = {str(j): str(k) for j, k in enumerate(subset)}
            table["mode"] = table["mode"].map(lambda m: labels.get(m, m))
        return table

    delays = measure(segment_length)
    info = {"segment_length": float(segment_length), "segment_reason": "", "period_estimate": np.nan,
            "period_snr": np.nan, "modes_left_out": [], "partners_fitted": delays.attrs.get("partners_fitted", [])}
    n_configured = int((delays["mode"] == "mean").sum())
    short_data = False
    if auto_segment and n_configured < min_segments:
        # Short data (one or a few TESS sectors, 27 d each): halve the segments (not below ``floor``), keeping
        # the strongest modes they resolve, until there are min_segments of them, and on until there are
        # SHORT_DATA_SEGMENTS x min_segments while the segments keep enough points for their fit at this
        # cadence (short_data_floor): with only a few more than min_segments the delay periodogram of one
        # sector seldom reaches its threshold.  The search below then starts from that length.
        length = float(segment_length)
        shortest = max(floor, short_data_floor(time, freqs.size))
        while length / 2.0 >= floor:
            if short_data and length / 2.0 < shortest:  # enough segments, and no shorter ones at this cadence
                break
            length /= 2.0
            subset = resolved_modes(freqs, amps, length) if amplitudes is not None else None
            trial = measure(length, subset)
            n_trial = int((trial["mode"] == "mean").sum())
            if n_trial < min_segments:
                continue
            left_out = [] if subset is None else [int(k) for k in np.setdiff1d(np.arange(freqs.size), subset)]
            delays, segment_length, short_data = trial, length, True
            info.update(segment_length=length, modes_left_out=left_out,
                        partners_fitted=trial.attrs.get("partners_fitted", []),
                        segment_reason=(f"short data: {n_configured} segments of the configured length, fewer "
                                        f"than {min_segments}; segments shortened to {length:.3g} d"
                                        + (f", leaving out {len(left_out)} mode(s) they do not resolve"
                                           if left_out else "")))
            if n_trial >= SHORT_DATA_SEGMENTS * min_segments:
                break
    if not auto_segment or (delays["mode"] == "mean").sum() < min_segments:
        return delays, info
    span = time[-1] - time[0]
    best = dominant_period(delays)
    sep = np.diff(np.sort(freqs))
    min_length = 1.0 / sep.min() if sep.size else floor
    if amplitudes is not None:
        short = max(floor, short_eta * segment_length)
        short_subset = resolved_modes(freqs, amplitudes, short)
    else:
        short, short_subset = max(floor, 1.5 * min_length), None
    if short < 0.5 * segment_length:
        short_delays = measure(short, short_subset)
        if (short_delays["mode"] == "mean").sum() >= min_segments:
            # short data (one or two TESS sectors): the short segments search every period they hold two
            # cycles of, not only those below two segment lengths; the few long segments may not reach S/N
            top = 0.5 * span if short_data else min(2.0 * segment_length, span)
            candidate = dominant_period(short_delays, pmin=2.0 * short, pmax=max(top, 2.0 * segment_length))
            if candidate[2] > best[2]:
                best = candidate
    porb, _, snr = best
    info.update(period_estimate=porb, period_snr=snr)
    if not snr >= snr_min:
        return delays, info
    subset = None
    if amplitudes is not None and segment_length / porb > short_eta and porb * short_eta < min_length:
        length = max(floor, porb * short_eta)
        subset = resolved_modes(freqs, amplitudes, length, factor=1.0)
        reason = (f"short orbit (P = {porb:.3g} d): segments shortened to {length:.3g} d, leaving out "
                  f"{freqs.size - subset.size} mode(s) they do not resolve")
        info["modes_left_out"] = [int(k) for k in np.setdiff1d(np.arange(freqs.size), subset)]
    else:
        length, reason = choose_segment_length(time, porb, segment_length, min_length=min_length, floor=floor,
                                               short_eta=short_eta)
    if length != segment_length:
        delays = measure(length, subset)
    info.update(segment_length=length, segment_reason=reason, partners_fitted=delays.attrs.get("partners_fitted", []))
    return delays, info


def fitted_partners(others: pd.DataFrame, freqs, amps, length, min_ratio, cadence=KEPLER_LC_CADENCE):
    """Which picks of ``others`` to fit in every segment with the modes ``freqs`` [c/d] of amplitudes ``amps``.

    A pick is fitted if segments ``length`` [d] long do not resolve it from a
    mode (closer than 1 / length) but can still separate the two (at least
    0.5 / length apart), and it has at least ``min_ratio`` of that mode's
    amplitude (see :func:`adaptive_time_delays`).  Picks are taken strongest
    first, and none within 0.5 / length of a mode or of a partner already
    taken (a phase-modulation sidelobe of a partner belongs to the partner),
    and none where the mode or the pick is within 1 / length of a multiple of
    the Nyquist frequency ``0.5 / cadence``.

    Returns
    -------
    numpy.ndarray of bool
        One flag per row of ``others``.
    """
    f = others["frequency"].to_numpy()
    a = others["amplitude"].to_numpy()
    freqs, amps = np.asarray(freqs, dtype=float), np.asarray(amps, dtype=float)
    out = np.zeros(f.size, bool)
    taken = list(freqs)
    # within 1 / length of a multiple of the Nyquist frequency, a segment's near-regular sampling
    # mixes a frequency with its reflection: no partner is fitted there
    nyq = 0.5 / cadence
    clear = np.abs(f - nyq * np.round(f / nyq)) >= 1.0 / length
    clear_mode = np.abs(freqs - nyq * np.round(freqs / nyq)) >= 1.0 / length
    for k in np.argsort(-a, kind="stable"):
        sep = np.abs(f[k] - freqs)
        wanted = clear[k] and np.any((sep < 1.0 / length) & (sep >= 0.5 / length) & (a[k] >= min_ratio * amps)
                                     & clear_mode)
        if wanted and np.all(np.abs(f[k] - np.array(taken)) >= 0.5 / length):
            out[k] = True
            taken.append(f[k])
    return out
