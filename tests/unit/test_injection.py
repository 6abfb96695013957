"""Whole-hound injection: orbits put into a light curve come back out, through the survey's own hound."""

import numpy as np
import pandas as pd
import pytest

from phasemod import orbit
from phasemod.config import settings
from phasemod.detection import injection
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.simulate import simulate_star
from phasemod.survey import stages
from phasemod.timedelays.hound import filtered_star_delays

HOUND = {"frequencies": {"max_modes": 3}}


@pytest.fixture(scope="module")
def single_star():
    lc, _ = simulate_star(dict(modes=[(13.1, 3.0, 0.2), (17.8, 2.0, 1.0), (22.4, 1.5, 2.0)], noise_mmag=0.1, quarters="1-8"),
                          seed=7, target="inj")
    t = lc["time"].to_numpy()
    flux = highpass_lightcurve(t, lc["flux"].to_numpy())  # the detect stage gets the high-passed light curve
    modes, delays, _ = filtered_star_delays(t, flux, HOUND)
    return t, flux, modes, delays


def test_injected_orbit_appears_in_the_measured_delays(single_star):
    t, flux, modes, _ = single_star
    injected = injection.inject_orbit(t, flux, modes, 150.0, 40.0, 0.3, 1.0, 55010.0)
    _, delays, _ = filtered_star_delays(t, injected, HOUND)
    mean = delays[delays["mode"] == "mean"]
    model = orbit.time_delay_series(mean["time"], 150.0, 40.0, 0.3, 1.0, 55010.0, segment_length=10.0)
    design = np.column_stack([model, np.ones_like(model), mean["time"] - mean["time"].mean()])
    scale = np.linalg.lstsq(design, mean["tau"].to_numpy(), rcond=None)[0][0]
    # the injected orbit at its full amplitude (the scale is uncertain by ~0.5 per cent at this noise)
    assert scale == pytest.approx(1.0, abs=0.02)


def test_strong_orbits_recovered_and_tiny_ones_not(single_star):
    t, flux, modes, _ = single_star
    strong = injection.whole_hound_recovery(t, flux, modes, 3, asini_range=(60.0, 100.0),
                                            porb_range=(40.0, 200.0), config=HOUND, seed=1, target="inj")
    assert strong["recovered"].all(), strong
    tiny = injection.whole_hound_recovery(t, flux, modes, 2, asini_range=(0.01, 0.02),
                                          porb_range=(40.0, 200.0), config=HOUND, seed=2, target="inj")
    assert not tiny["recovered"].any(), tiny
    # reproducible draws
    again = injection.whole_hound_recovery(t, flux, modes, 2, asini_range=(0.01, 0.02),
                                           porb_range=(40.0, 200.0), config=HOUND, seed=2, target="inj")
    np.testing.assert_array_equal(again["porb"], tiny["porb"])


def test_the_injected_hound_uses_the_given_segment_length(single_star):
    # An 8-d orbit is averaged away and aliased by the default 10-d segments (sinc(pi 10/8) ~ -0.18,
    # beyond the delays' Nyquist period of 20 d), but 2-d segments resolve it: only a hound that
    # really uses the configured segments recovers it.  The segment length is held fixed
    # (auto_segment off): the adaptive hound would shorten the 10-d segments for the 8-d orbit itself.
    t, flux, modes, _ = single_star
    kw = dict(asini_range=(80.0, 80.01), porb_range=(8.0, 8.001), seed=3, target="inj")
    fixed = {"auto_segment": False}
    short = injection.whole_hound_recovery(
        t, flux, modes, 1, config={**HOUND, "timedelays": {**fixed, "segment_length": 2.0}}, **kw)
    assert short["recovered"].all(), short
    assert short["peak_period"].iloc[0] == pytest.approx(8.0, rel=0.01)
    default = injection.whole_hound_recovery(t, flux, modes, 1, config={**HOUND, "timedelays": fixed}, **kw)
    assert not default["recovered"].any(), default
    # and the adaptive hound, from 10-d segments, finds it (its sidelobes are kept, the segments shrink)
    adaptive = injection.whole_hound_recovery(t, flux, modes, 1, config=HOUND, **kw)
    assert adaptive["recovered"].all(), adaptive


def test_detect_stage_hands_its_own_settings_to_the_injected_hound(single_star, monkeypatch):
    # The whole-hound injections of the detect stage meet the survey's frequency and time-delay
    # settings, not the library defaults (the bug of the flat layout: defaults were hard-coded).
    t, flux, modes, delays = single_star
    seen = []
    real = injection.filtered_star_delays

    def spy(time, flux, config=None):
        seen.append(config)
        return real(time, flux, config)

    monkeypatch.setattr(injection, "filtered_star_delays", spy)
    config = {"frequencies": {"max_modes": 3, "min_snr": 12.0},
              "timedelays": {"segment_length": 10.0, "partner_min_ratio": 0.2, "remove_beats": False},
              "injections": {"per_target": 1, "targets_per_batch": 1},
              "completeness": {"n_porb": 2, "n_asini": 2, "n_per_cell": 2}}
    status = pd.DataFrame({"target": ["inj"], "status": ["ok"], "stage": ["timedelays"], "reason": [""], "seconds": [0.0]})
    *_, inj, st = stages.detect_batch(delays.assign(target="inj"), status, config,
                                      lightcurves=pd.DataFrame({"target": "inj", "time": t, "flux": flux}),
                                      modes=modes.assign(target="inj"))
    assert st["status"].iloc[0] == "not_detected" and len(inj) == 1
    want = settings(config)
    assert len(seen) == 1
    assert seen[0]["frequencies"] == want["frequencies"] and seen[0]["timedelays"] == want["timedelays"]


@pytest.mark.parametrize("per_batch, expected", [(None, 3), (1, 1), (0, 0)])
def test_every_not_detected_target_can_have_whole_hound_injections(single_star, monkeypatch, per_batch, expected):
    """injections.targets_per_batch: null = every not-detected target of the batch, else the first N."""
    t, flux, modes, delays = single_star
    monkeypatch.setattr(injection, "filtered_star_delays", lambda time, flux, config=None: (modes, delays, {}))
    names = ["a", "b", "c"]
    config = {"injections": {"per_target": 1, "targets_per_batch": per_batch},
              "completeness": {"n_porb": 2, "n_asini": 2, "n_per_cell": 2}}
    status = pd.DataFrame({"target": names, "status": "ok", "stage": "timedelays", "reason": "", "seconds": 0.0})
    *_, inj, st = stages.detect_batch(pd.concat([delays.assign(target=n) for n in names]), status, config,
                                      lightcurves=pd.concat([pd.DataFrame({"target": n, "time": t, "flux": flux})
                                                             for n in names]),
                                      modes=pd.concat([modes.assign(target=n) for n in names]))
    assert (st["status"] == "not_detected").all()
    assert sorted(set(inj["target"])) == names[:expected] if expected else len(inj) == 0
