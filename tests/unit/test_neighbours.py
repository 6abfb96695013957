"""Neighbours of the used modes carry the orbit too (issue 15 item 1): never subtracted at a fixed phase.

:func:`phasemod.timedelays.hound.orbit_sidelobes` keeps a pick where, and as strong as, the
orbit the first pass's delays show puts a used mode's sidelobe; :func:`modulated_sinusoids`
subtracts any other neighbour phase-modulated by the measured delays.
"""

import numpy as np
import pandas as pd

from phasemod.constants import DAY
from phasemod.seeding import target_rng
from phasemod.simulate import StarSpec, simulate_star
from phasemod.timedelays import fit_phases
from phasemod.timedelays.hound import (delay_curve, harmonic_amplitudes, modulated_sinusoids, orbit_sidelobes,
                                       star_time_delays)

NU, A_MODE, PORB, ASINI = 15.0, 5.0, 50.0, 100.0  # c/d, mmag, d, s


def _delays(seed=0, sigma=3.0, length=10.0):
    """A synthetic one-mode delay table: a circular orbit of ASINI [s] on PORB [d], white noise sigma [s]."""
    rng = target_rng(seed, "neighbours", "delays")
    t = 55000.0 + length * (np.arange(140) + 0.5)
    smear = np.sinc(length / PORB)
    tau = ASINI * smear * np.sin(2 * np.pi * t / PORB) + rng.normal(0.0, sigma, t.size)
    table = pd.DataFrame({"mode": "0", "frequency": NU, "time": t, "tau": tau, "tau_err": sigma})
    table.attrs["segment_length"] = length
    return table


def test_harmonic_amplitudes_recover_the_injected_orbit():
    amp, sd = harmonic_amplitudes(_delays(), "0", PORB, 3)
    assert abs(amp[0] - ASINI) < 3 * sd[0] and sd[0] < 0.02 * ASINI  # unsmeared first harmonic
    assert np.all(amp[1:] < 4 * sd[1:])  # a circular orbit has no higher harmonics


def test_orbit_sidelobes_keep_only_picks_where_and_as_strong_as_the_orbit_predicts():
    ratio = np.pi * NU * ASINI / DAY  # J1 / J0 ~ alpha / 2 of the first sidelobe
    modes = pd.DataFrame({
        "frequency": [NU, NU + 1 / PORB, NU - 2.3 / (4 * PORB), NU - 1 / PORB],
        "amplitude": [A_MODE, ratio * A_MODE, ratio * A_MODE, 0.5 * A_MODE],
        "use": [True, False, False, False]})
    flags = orbit_sidelobes(modes, ~modes["use"].to_numpy(), PORB, 2.0, 1.5 / 1400.0, _delays())
    # the first sidelobe is kept; a pick of the same strength off the multiplet and a pick at the
    # sidelobe's place but ten times stronger than any orbit the delays show (a mode) are not
    assert flags.tolist() == [False, True, False, False]
    # without an orbit in the delays nothing is the orbit's sidelobe
    quiet = _delays().assign(tau=lambda d: d["tau"] - ASINI * np.sinc(10.0 / PORB) * np.sin(2 * np.pi * d["time"] / PORB))
    assert not orbit_sidelobes(modes, ~modes["use"].to_numpy(), PORB, 2.0, 1.5 / 1400.0, quiet).any()


def test_a_neighbour_is_removed_with_its_phase_modulation():
    """The global fixed-phase sinusoid leaves the neighbour's phase modulation; the modulated one does not."""
    t = np.arange(0.0, 1400.0, 0.0204)
    tau = ASINI * np.sin(2 * np.pi * t / PORB)  # [s]
    nu, amp, phase = NU + 0.03, 1.0, 0.7
    light = amp * np.cos(2 * np.pi * nu * (t - tau / DAY) + phase)
    a, ph, _, _ = fit_phases(t, light, [nu], 0.0)
    fixed = light - a[0] * np.cos(2 * np.pi * nu * t + ph[0])
    delays = _delays(sigma=3.0).assign(time=lambda d: d["time"] - 55000.0)  # what 10-d segments show
    curve = delay_curve(t, delays, PORB, mode="0")
    assert np.sqrt(np.mean((curve - tau) ** 2)) < 0.02 * ASINI  # unsmeared, between the segments too
    modulated = light - modulated_sinusoids(t, [nu], a, ph, 0.0, curve)
    alpha = 2 * np.pi * nu * ASINI / DAY
    assert np.std(fixed) > 0.5 * alpha * amp / np.sqrt(2)  # the phase modulation left behind
    assert np.std(modulated) < 0.05 * np.std(fixed)
    # without the period, the segments' delays interpolated: smeared and cut off between them, yet better
    interpolated = light - modulated_sinusoids(t, [nu], a, ph, 0.0, delay_curve(t, delays, mode="0"))
    assert np.std(modulated) < np.std(interpolated) < 0.5 * np.std(fixed)


def test_a_mode_whose_sidelobes_were_both_subtracted_is_predicted_by_the_mean():
    """Both first sidelobes subtracted in the first pass: that mode's delays show no orbit, the mean still does."""
    ratio = np.pi * NU * ASINI / DAY
    orbit = _delays()
    quiet = orbit.assign(tau=lambda d: d["tau"] - ASINI * np.sinc(10.0 / PORB) * np.sin(2 * np.pi * d["time"] / PORB))
    table = pd.concat([quiet, orbit.assign(mode="mean")], ignore_index=True)
    table.attrs["segment_length"] = 10.0
    # one sidelobe left among the picks (the other e.g. below the S/N limit), so no mirror image to go by
    modes = pd.DataFrame({"frequency": [NU, NU + 1 / PORB],
                          "amplitude": [A_MODE, ratio * A_MODE], "use": [True, False]})
    candidates = ~modes["use"].to_numpy()
    assert orbit_sidelobes(modes, candidates, PORB, 2.0, 1.5 / 1400.0, table).tolist() == [False, True]
    # the mode's own delays alone would not have kept them
    alone = table[table["mode"] == "0"].copy()
    alone.attrs["segment_length"] = 10.0
    assert not orbit_sidelobes(modes, candidates, PORB, 2.0, 1.5 / 1400.0, alone).any()


def test_both_sidelobes_of_a_mode_are_kept_when_no_delays_show_the_orbit_any_more():
    """The first pass subtracted both first sidelobes of the strongest modes: their delays and the mean lost
    the orbit (rat012 of the oracle test).  Two picks at nu -+ 1 / P of equal strength are still that mode's
    phase modulation; a partner at nu + 1 / P without its mirror image, or a lopsided pair, is not."""
    ratio = np.pi * NU * ASINI / DAY
    orbit = _delays()
    quiet = orbit.assign(tau=lambda d: d["tau"] - ASINI * np.sinc(10.0 / PORB) * np.sin(2 * np.pi * d["time"] / PORB))
    table = pd.concat([quiet, quiet.assign(mode="mean")], ignore_index=True)
    table.attrs["segment_length"] = 10.0
    pair = pd.DataFrame({"frequency": [NU, NU + 1 / PORB, NU - 1 / PORB],
                         "amplitude": [A_MODE, ratio * A_MODE, 1.2 * ratio * A_MODE], "use": [True, False, False]})
    candidates = ~pair["use"].to_numpy()
    assert orbit_sidelobes(pair, candidates, PORB, 2.0, 1.5 / 1400.0, table).tolist() == [False, True, True]
    lopsided = pair.assign(amplitude=[A_MODE, ratio * A_MODE, 3.0 * ratio * A_MODE])
    assert not orbit_sidelobes(lopsided, candidates, PORB, 2.0, 1.5 / 1400.0, table).any()
    partner = pair.iloc[:2].assign(amplitude=[A_MODE, 0.5 * A_MODE])
    assert not orbit_sidelobes(partner, ~partner["use"].to_numpy(), PORB, 2.0, 1.5 / 1400.0, table).any()
    # a pair as strong as the mode itself is two modes, not phase modulation
    strong = pair.assign(amplitude=[A_MODE, 0.8 * A_MODE, 0.8 * A_MODE])
    assert not orbit_sidelobes(strong, candidates, PORB, 2.0, 1.5 / 1400.0, table).any()


def test_a_strongly_modulated_short_binary_survives_the_second_pass():
    """cal100080 of benchmarks/calibrate_detection.py (P 4.12 d, a1 sin i / c 91 s, alpha = 0.17 rad).

    Its used mode at 24.476 c/d lies 0.007 c/d from Kepler's Nyquist frequency, which
    1.6-d segments cannot tell from its reflection: its phases slip by whole cycles.  Weighted by their
    formal errors those slips made the first pass's mean delays a curve of +-10^4 s, the three neighbours
    were subtracted with that modulation (divided by its tiny <exp(-2 pi i nu tau)>), and every mode's
    delays were destroyed (formal errors ~1000 s, not detected).  The delays must follow the orbit.
    """
    from_spec = dict(noise_mmag=0.5188, wander_fraction=0.0188, wander_delay_rms=3.2253, pair_fraction=0.0166,
                     pair_amp_ratio=0.1184, amp_max=6.1382, porb=4.1203, asini=90.7413, e=0.2662, varpi=0.9181,
                     phi_p=0.7097)
    lc, truth = simulate_star(StarSpec.realistic(**from_spec), seed=2026, target="cal100080")
    time = lc["time"].to_numpy()
    _, delays, info = star_time_delays(time, lc["flux"].to_numpy())
    assert info["neighbours_modulated"]  # the pass this is about ran
    mean = delays[delays["mode"] == "mean"].sort_values("time")
    assert np.median(mean["tau_err"]) < 30.0  # 13 s without the second pass
    tau = truth["tau1"]
    points = np.array([tau[(time >= a) & (time < b)].mean() for a, b in zip(mean["segment_start"], mean["segment_end"])])
    err = mean["tau_err"].to_numpy()
    design = np.column_stack([points, np.ones(points.size), mean["time"] - mean["time"].mean()]) / err[:, None]
    coef, *_ = np.linalg.lstsq(design, mean["tau"].to_numpy() / err, rcond=None)
    assert abs(coef[0] - 1.0) < 0.05
