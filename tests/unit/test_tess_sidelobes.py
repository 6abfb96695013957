"""Issue 17 (a): an orbit shorter than the segments in a year of TESS continuous-viewing-zone data.

Its phase-modulation sidelobes (nu +- 1/P, 0.1 c/d for P = 10 d) are resolved by the year and lie at or
beyond 1 / segment_length (10-d segments) from their mode, where the frequency extraction took them for
modes: measured, then left out of the short-orbit segments and subtracted, they took part of the orbit's
phase modulation with them (the delays came out 0.87 x the injected ones for the hare below, a1 sin i / c
54.0 s for 60 s).  Kepler's short orbits had the same bias (the last test).
"""

import numpy as np
import pandas as pd
import pytest

from phasemod import analyse
from phasemod.constants import DAY
from phasemod.orbit import time_delay_series
from phasemod.photometry.frequencies import used_sidelobes
from phasemod.simulate.lightcurve import simulate_star
from phasemod.simulate.tess import simulate_tess_star
from phasemod.timedelays.hound import star_time_delays


@pytest.fixture(scope="module")
def cvz_ten_day_binary():
    spec = {"porb": 10.0, "asini": 60.0, "e": 0.1, "varpi": 1.0, "phi_p": 0.3, "n_modes": 8, "noise_mmag": 1.0}
    lc, truth = simulate_tess_star(spec, "1-13", 600.0, seed=3, target="cvz10")
    return analyse(lc, target="cvz10"), truth


def test_the_orbit_sidelobes_are_not_used_as_modes(cvz_ten_day_binary):
    result, truth = cvz_ten_day_binary
    used = result.modes.loc[result.modes["use"], "frequency"].to_numpy()
    nu = truth["modes"]["nu"].to_numpy()
    span = result.modes.attrs.get("time_span", 355.0)
    # every used pick is one of the star's own modes (not nu +- 1/P of one)
    assert np.all(np.min(np.abs(used[:, None] - nu[None, :]), axis=1) < 1.5 / span), used
    # and the strongest modes' sidelobes were picked (the hare does show them) but not used
    strongest = nu[np.argsort(-truth["modes"]["amp"].to_numpy())[:3]]
    picks = result.modes["frequency"].to_numpy()
    lobes = np.concatenate([strongest - 0.1, strongest + 0.1])
    picked = np.min(np.abs(picks[:, None] - lobes[None, :]), axis=0) < 1.5 / span
    assert picked.sum() >= 3


def _slope(result, truth):
    """Least-squares slope of the mean delays on the injected segment-averaged ones (offset, gradient free)."""
    d = result.delays[result.delays["mode"] == "mean"]
    length = float(result.segments["segment_length"])
    true = time_delay_series(d["time"].to_numpy(), truth["porb"], truth["asini"], truth["e"], truth["varpi"],
                             truth["tp"], segment_length=length)
    w = 1.0 / d["tau_err"].to_numpy()
    design = np.column_stack([true, np.ones_like(true), d["time"] - d["time"].mean()]) * w[:, None]
    coef, *_ = np.linalg.lstsq(design, d["tau"].to_numpy() * w, rcond=None)
    chi2 = np.sum((d["tau"].to_numpy() * w - design @ coef) ** 2) / (len(d) - 3)
    err = np.sqrt(np.linalg.inv(design.T @ design)[0, 0] * max(chi2, 1.0))
    return coef[0], err


def test_the_delays_carry_the_whole_orbit(cvz_ten_day_binary):
    """The mean delays against the injected ones (smoothed over the segments): slope 1 within 3 sigma."""
    slope, err = _slope(*cvz_ten_day_binary)
    assert abs(slope - 1.0) < 3.0 * err, (slope, err)


@pytest.mark.slow
def test_kepler_short_orbit_delays_carry_the_whole_orbit():
    """The same in four years of Kepler data: an 8-d orbit's sidelobes (0.125 c/d) beyond the 10-d segments'
    resolution had been used as modes too (slope 0.78 +- 0.02, a1 sin i / c 47.8 s for 60)."""
    spec = {"porb": 8.0, "asini": 60.0, "e": 0.1, "varpi": 1.0, "phi_p": 0.3, "n_modes": 8, "noise_mmag": 1.0}
    lc, truth = simulate_star(spec, seed=1, target="kep")
    result = analyse(lc, target="kep")
    assert result.status == "binary"
    slope, err = _slope(result, truth)
    assert abs(slope - 1.0) < 3.0 * err, (slope, err)


def test_a1sini_of_the_ten_day_orbit_within_three_sigma(cvz_ten_day_binary):
    result, truth = cvz_ten_day_binary
    assert result.status == "binary"
    s = result.fit.summary
    # within 3 sigma by either error bar (the posterior is skewed: the bar on the truth's side, and the smaller)
    for err in (s["asini_err_plus"] if s["asini"] < truth["asini"] else s["asini_err_minus"],
                min(s["asini_err_plus"], s["asini_err_minus"])):
        assert abs(s["asini"] - truth["asini"]) < 3.0 * err, (s["asini"], s["asini_err_minus"], s["asini_err_plus"])
    assert abs(s["porb"] - truth["porb"]) < 3.0 * max(s["porb_err_minus"], s["porb_err_plus"])


def _picks(rows):
    return pd.DataFrame(rows, columns=["frequency", "amplitude"])


def test_used_sidelobes_flags_a_spacing_shared_by_one_orbit_only():
    span = 355.0
    nu_orb = 0.1  # a 10-d orbit
    # two modes, one with both first sidelobes (3 per cent), one with one: a shared spacing, one a1 sin i / c
    t = _picks([(13.0, 4.0), (17.0, 3.0), (13.0 - nu_orb, 0.12), (13.0 + nu_orb, 0.11), (17.0 + nu_orb, 0.09),
                # a real weak mode 0.3 c/d from the first, with no partner at -0.3 nor elsewhere
                (13.3, 0.2),
                # a strong close mode 0.15 c/d away (half the amplitude: f(M) of thousands of Msun)
                (17.15, 1.5)])
    use = np.ones(len(t), bool)
    flags = used_sidelobes(t["frequency"], t["amplitude"], use, min_period=2.0, tolerance=1.5 / span,
                           cadence=600.0 / DAY)
    assert flags.tolist() == [False, False, True, True, True, False, False]
    # a triplet about one mode alone (a rotationally split multiplet) stays: no other mode shares its spacing
    t3 = _picks([(13.0, 4.0), (17.0, 3.0), (12.8, 0.12), (13.2, 0.11)])
    assert not used_sidelobes(t3["frequency"], t3["amplitude"], np.ones(4, bool), 2.0, 1.5 / span,
                              600.0 / DAY).any()
    # nor a spacing shared by picks that imply different orbits (a1 sin i / c 3.3 x apart)
    t4 = _picks([(13.0, 4.0), (17.0, 3.0), (12.9, 0.12), (17.1, 0.03)])
    assert not used_sidelobes(t4["frequency"], t4["amplitude"], np.ones(4, bool), 2.0, 1.5 / span,
                              600.0 / DAY).any()
    # an orbit shorter than min_period is not looked for: 0.6 c/d triplets are modes
    t2 = _picks([(13.0, 4.0), (17.0, 3.0), (12.4, 0.12), (13.6, 0.11), (17.6, 0.09)])
    assert not used_sidelobes(t2["frequency"], t2["amplitude"], np.ones(5, bool), 2.0, 1.5 / span,
                              600.0 / DAY).any()


def test_the_shortest_orbit_searched_reaches_the_frequency_extraction():
    """``timedelays.min_orbital_period`` decides how far from a mode the extraction recognises sidelobes.

    A 1.5-d orbit puts them 0.67 c/d out, beyond the default's 1 / 2 d: with the default they are used as
    modes (orbits that short are not looked for), with ``min_orbital_period: 1`` they are not.  Before, the
    survey's setting never reached the extraction, and both runs used them."""
    spec = {"porb": 1.5, "asini": 30.0, "e": 0.0, "varpi": 0.0, "phi_p": 0.3, "n_modes": 5, "noise_mmag": 0.5,
            "quarters": "1-8"}
    lc, truth = simulate_star(spec, seed=4, target="short")
    nu = truth["modes"]["nu"].to_numpy()
    strongest = nu[np.argmax(truth["modes"]["amp"].to_numpy())]
    lobes = strongest + np.array([-1.0, 1.0]) / 1.5

    def used_lobes(timedelays):
        # S/N 4: the weaker modes' sidelobes are picked too (a spacing no other mode shows is not an orbit's)
        m, _, _ = star_time_delays(lc["time"].to_numpy(), lc["flux"].to_numpy(),
                                   {"frequencies": {"min_snr": 4.0}, "timedelays": timedelays})
        used = m.loc[m["use"], "frequency"].to_numpy()
        return int((np.min(np.abs(used[:, None] - lobes[None, :]), axis=0) < 0.01).sum())

    assert used_lobes({}) == 2  # the default (2 d) does not look 0.67 c/d out
    assert used_lobes({"min_orbital_period": 1.0}) == 0
