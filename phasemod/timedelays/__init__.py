"""Time delays of pulsation modes (paper Sect 2.2.1), one module per step.

* :mod:`~phasemod.timedelays.segments`: cut the light curve into segments, fit
  the modes' phases in each, turn phase changes into delays and average the
  modes (:func:`measure_time_delays`).
* :mod:`~phasemod.timedelays.periodicity`: the strongest periodicity the modes
  share (:func:`dominant_period`), coherent and sign-blind
  (:func:`incoherent_spectrum`).
* :mod:`~phasemod.timedelays.adaptive`: the segment length adapted to that
  orbit (:func:`adaptive_time_delays`, :func:`choose_segment_length`).
* :mod:`~phasemod.timedelays.beats`: beat signals of unresolved mode pairs
  removed (:func:`remove_beat_signals`, paper Sect 3.1.2).
* :mod:`~phasemod.timedelays.modulation`: a periodicity with amplitude
  modulation as large as its phase modulation is a beat, not an orbit
  (:func:`beat_signature`).
* :mod:`~phasemod.timedelays.noise`: the noise model of real delays, each
  mode's white scale and excess (wander, beats) measured against the other
  modes (:func:`mode_noise`, :func:`apply_noise_model`).
* :mod:`~phasemod.timedelays.hound`: the one-star hound (modes, then delays)
  with the survey's settings.

Data flow: segments -> modulation -> periodicity -> adaptive; beats and noise use segments only.
"""

from phasemod.timedelays.adaptive import (
    adaptive_time_delays,
    choose_segment_length,
    fitted_partners,
    largest_phase_gap,
    resolved_modes,
)
from phasemod.timedelays.beats import remove_beat_signals
from phasemod.timedelays.modulation import beat_signature, cadence_of, combination_beat_modes, modulation_at
from phasemod.timedelays.noise import (
    NOISE_COLUMNS,
    apply_noise_model,
    deviations_of,
    mode_deviations,
    mode_noise,
    null_delays,
    pairwise_white_scales,
    rank_one_responses,
    tied_sign_groups,
)
from phasemod.timedelays.periodicity import dominant_period, incoherent_spectrum, shared_by_modes
from phasemod.timedelays.segments import (
    Segment,
    fit_phases,
    make_segments,
    measure_time_delays,
    recompute_mean_delays,
    weighted_mean_delay,
    wrap_phase,
)

__all__ = [
    "Segment",
    "make_segments",
    "fit_phases",
    "wrap_phase",
    "weighted_mean_delay",
    "recompute_mean_delays",
    "measure_time_delays",
    "shared_by_modes",
    "incoherent_spectrum",
    "dominant_period",
    "largest_phase_gap",
    "choose_segment_length",
    "resolved_modes",
    "fitted_partners",
    "adaptive_time_delays",
    "remove_beat_signals",
    "modulation_at",
    "combination_beat_modes",
    "cadence_of",
    "beat_signature",
    "NOISE_COLUMNS",
    "mode_noise",
    "apply_noise_model",
    "null_delays",
    "deviations_of",
    "pairwise_white_scales",
    "mode_deviations",
    "rank_one_responses",
    "tied_sign_groups",
]
