"""A beat moves the amplitude with the phase; an orbit only the phase (phasemod.timedelays.modulation).

The light curves are sums of sinusoids sampled like Kepler long cadence, and
the delays come from the segment fits of the hound
(:func:`phasemod.timedelays.measure_time_delays`): a weak neighbour of
relative amplitude r at a splitting delta modulates a mode's phase by r rad
and its amplitude by the fraction r at delta, while an orbit of the same
period modulates only the phase.
"""

from __future__ import annotations

import numpy as np
import pytest

from phasemod import detection, timedelays
from phasemod.constants import DAY as SECONDS_PER_DAY, KEPLER_LC_CADENCE

SPLIT = 0.096  # c/d: a rotational splitting (P = 10.4 d)
SEGMENT = 2.5  # d: short segments, which resolve that beat in time


def sampling(span=600.0):
    """Kepler long-cadence time stamps [d] over ``span`` days, with a few gaps."""
    t = np.arange(0.0, span, KEPLER_LC_CADENCE)
    return t[(t % 93.0) > 1.5]


def light_curve(t, modes, tau=None, rng=None, noise=0.05):
    """Sum of sinusoids [mmag]; ``modes`` rows (nu [c/d], amplitude [mmag], phase [rad]); delays ``tau`` [s]."""
    shift = 0.0 if tau is None else tau / SECONDS_PER_DAY
    flux = sum(a * np.cos(2 * np.pi * nu * (t - shift) + p) for nu, a, p in modes)
    return flux + noise * rng.standard_normal(t.size)


MODES = [(20.27, 7.0, 0.3), (18.59, 2.0, 1.1), (11.63, 1.0, -0.4), (15.07, 0.8, 2.0), (25.12, 0.6, 0.9),
         (8.12, 0.5, -2.0)]  # (nu [c/d], amplitude [mmag], phase [rad])


def delays_of(t, flux, freqs):
    """The hound's segment delays, with its noise model (effective errors)."""
    table = timedelays.measure_time_delays(t, flux, freqs, segment_length=SEGMENT, t_ref=0.0)
    return timedelays.apply_noise_model(table)


@pytest.fixture(scope="module")
def beat_and_orbit():
    """A star whose two main modes each have a weak multiplet neighbour at +SPLIT; and its orbit twin."""
    rng = np.random.default_rng(8)
    t = sampling()
    ratios = (0.006, 0.04)  # phase modulation 0.006 and 0.04 rad (4 s and 30 s: unequal, as in a real star)
    neighbours = [(nu + SPLIT, a * r, p + 2.0) for (nu, a, p), r in zip(MODES[:2], ratios)]
    freqs = [m[0] for m in MODES]
    beat = delays_of(t, light_curve(t, MODES + neighbours, rng=rng, noise=0.3), freqs)
    tau = 15.0 * np.sin(2 * np.pi * SPLIT * t + 0.7)  # an orbit of the same period, 15 s
    orbit = delays_of(t, light_curve(t, MODES, tau=tau, rng=rng, noise=0.3), freqs)
    return beat, orbit, ratios


def test_a_beat_swings_amplitude_and_phase_alike(beat_and_orbit):
    beat, _, ratios = beat_and_orbit
    table = timedelays.modulation_at(beat, SPLIT).set_index("mode")
    for name, r in zip(("0", "1"), ratios):
        # first order in r: phase modulation r [rad], relative amplitude modulation r
        assert table.loc[name, "pm"] == pytest.approx(r, rel=0.25)
        assert table.loc[name, "am"] == pytest.approx(r, rel=0.25)
        assert table.loc[name, "am_snr"] > 5
    assert (table.loc[["2", "3", "4", "5"], "am_snr"] < 4).all()  # no neighbours: no amplitude peaks


def test_an_orbit_moves_the_phase_and_not_the_amplitude(beat_and_orbit):
    _, orbit, _ = beat_and_orbit
    table = timedelays.modulation_at(orbit, SPLIT)
    expected = 2 * np.pi * table["nu"] * 15.0 / SECONDS_PER_DAY  # 15 s in each mode's radians
    assert (np.abs(table["pm"] - expected) < 3 * table["pm_err"]).all()
    assert (table["am_snr"] < 4).all()  # the amplitudes' spectra show nothing at the orbital frequency
    precise = table["pm_snr2"] > 100
    assert precise.sum() >= 2 and (table.loc[precise, "am"] < 0.2 * table.loc[precise, "pm"]).all()
    assert timedelays.beat_signature(orbit, SPLIT)["fraction"] < 0.1


def test_beat_signature_gives_the_share_of_the_peak_in_beating_modes(beat_and_orbit):
    beat, _, _ = beat_and_orbit
    sig = timedelays.beat_signature(beat, SPLIT)
    assert sig["fraction"] > 0.9
    assert set(sig["beat_modes"]) == {"0", "1"}


def test_no_segment_amplitudes_no_verdict(beat_and_orbit):
    beat, _, _ = beat_and_orbit
    sig = timedelays.beat_signature(beat.drop(columns="amplitude"), SPLIT)
    assert np.isnan(sig["fraction"]) and sig["n_modes"] == 0


def test_the_detection_does_not_call_a_shared_rotational_beat_an_orbit(beat_and_orbit):
    beat, orbit, _ = beat_and_orbit
    row = detection.classify(beat, {"null_fap": 0.0})
    # without the amplitude test the beat passes as a 10.4-d orbit common to the modes
    fooled = detection.classify(beat, {"null_fap": 0.0, "beat_fraction": 0.0})
    assert fooled["status"] == "binary" and fooled["peak_period"] == pytest.approx(1 / SPLIT, rel=0.02)
    assert row["status"] == "not_detected"
    assert row["n_beat_peaks"] >= 1
    found = detection.classify(orbit, {"null_fap": 0.0})
    assert found["status"] == "binary" and found["peak_period"] == pytest.approx(1 / SPLIT, rel=0.01)
    assert found["beat_fraction"] < 0.1


def test_the_segment_choice_does_not_shorten_segments_for_a_beat():
    """The hound's period estimate skips beats: the segments stay as configured."""
    rng = np.random.default_rng(11)
    t = sampling()
    neighbours = [(20.27 + SPLIT, 0.028, 2.3), (18.59 + SPLIT, 0.08, 3.1)]
    short = delays_of(t, light_curve(t, MODES + neighbours, rng=rng, noise=0.3), [m[0] for m in MODES])
    with_test = timedelays.dominant_period(short, pmin=2 * SEGMENT, pmax=40.0)
    without = timedelays.dominant_period(short, pmin=2 * SEGMENT, pmax=40.0, beat_fraction=0.0)
    assert without[0] == pytest.approx(1 / SPLIT, rel=0.02) and without[2] > 5
    assert not with_test[0] == pytest.approx(1 / SPLIT, rel=0.02)


# Three modes whose sum lies just below the long-cadence sampling frequency (Kepler samples at 48.94 c/d):
# each pair's combination frequency, reflected at the Nyquist frequency, lies DELTA from the third mode,
# so all three beat at DELTA (a realistic simulated single star was called an 18.8-d binary).  Amplitudes
# ~ 1/sqrt(nu) give the three beats one amplitude in seconds, as an orbit would.
TRIPLE = [(14.887145, 2.43, 1.7), (9.809420, 3.0, -1.06), (24.189325, 1.91, -1.87)]
FS = 1.0 / KEPLER_LC_CADENCE
DELTA = FS - sum(nu for nu, _, _ in TRIPLE)  # 0.053 c/d, P = 18.8 d


def test_triples_of_modes_beating_through_their_combinations_are_found():
    freqs = [nu for nu, _, _ in TRIPLE] + [18.11]
    span = 1400.0
    found = timedelays.combination_beat_modes(freqs, DELTA, 1.5 / span, KEPLER_LC_CADENCE)
    assert (0, 1, 2) in found and all(3 not in t for t in found)
    # barycentric time stamps phase modulate the reflection with the spacecraft's orbit: sidelobes at 1/372.5 d
    assert (0, 1, 2) in timedelays.combination_beat_modes(freqs, DELTA + 1 / 372.5, 1.5 / span, KEPLER_LC_CADENCE)
    assert timedelays.combination_beat_modes(freqs, DELTA + 0.01, 1.5 / span, KEPLER_LC_CADENCE) == []
    # a near-resonant triplet (nu_c ~ nu_a + nu_b) beats without any sampling
    assert (0, 1, 2) in timedelays.combination_beat_modes([10.0, 12.5, 22.55], 0.05, 1e-3, None)


def test_a_triple_beating_through_weak_combinations_is_not_an_orbit():
    rng = np.random.default_rng(6)
    t = sampling(1400.0)
    kappa = 0.003  # combination amplitude per mmag^2 of its parents: 0.014-0.022 mmag, far below the noise
    combos = [(TRIPLE[a][0] + TRIPLE[b][0], kappa * TRIPLE[a][1] * TRIPLE[b][1], TRIPLE[a][2] + TRIPLE[b][2])
              for a, b in ((0, 1), (0, 2), (1, 2))]
    modes = TRIPLE + [(18.11, 1.9, -1.1), (22.83, 1.2, -0.8), (12.19, 1.2, -2.3)]
    flux = light_curve(t, modes + combos, rng=rng, noise=0.4)
    delays = timedelays.measure_time_delays(t, flux, [m[0] for m in modes], segment_length=4.5, t_ref=0.0)
    delays = timedelays.apply_noise_model(delays)
    sig = timedelays.beat_signature(delays, DELTA)
    assert set(sig["combination_modes"]) == {"0", "1", "2"} and sig["fraction"] > 0.9
    # each mode's amplitude swing alone is not always significant: the triple's, pooled, is
    assert (sig["table"]["am_snr"].iloc[:3] < 4).any()
    fooled = detection.classify(delays, {"null_fap": 0.0, "beat_fraction": 0.0})
    assert fooled["status"] == "binary" and fooled["peak_period"] == pytest.approx(1 / DELTA, rel=0.02)
    assert detection.classify(delays, {"null_fap": 0.0})["status"] == "not_detected"
