"""Neighbours of the used modes carry the orbit too (issue 15 item 1): never subtracted at a fixed phase.

:func:`phasemod.timedelays.hound.orbit_sidelobes` keeps a pick where, and as strong as, the
orbit the first pass's delays show puts a used mode's sidelobe; :func:`modulated_sinusoids`
subtracts any other neighbour phase-modulated by the measured delays.
"""

import numpy as np
import pandas as pd

from phasemod.constants import DAY
from phasemod.seeding import target_rng
from phasemod.timedelays import fit_phases
from phasemod.timedelays.hound import delay_curve, harmonic_amplitudes, modulated_sinusoids, orbit_sidelobes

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
    modes = pd.DataFrame({"frequency": [NU, NU + 1 / PORB, NU - 1 / PORB],
                          "amplitude": [A_MODE, ratio * A_MODE, 1.1 * ratio * A_MODE], "use": [True, False, False]})
    candidates = ~modes["use"].to_numpy()
    assert orbit_sidelobes(modes, candidates, PORB, 2.0, 1.5 / 1400.0, table).tolist() == [False, True, True]
    # the mode's own delays alone would not have kept them
    alone = table[table["mode"] == "0"].copy()
    alone.attrs["segment_length"] = 10.0
    assert not orbit_sidelobes(modes, candidates, PORB, 2.0, 1.5 / 1400.0, alone).any()
