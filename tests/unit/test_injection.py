"""Whole-hound injection: orbits put into a light curve come back out."""

import numpy as np
import pytest

from phasemod.detection import injection
from phasemod.photometry import frequencies
from phasemod.survey import stages
from phasemod.simulate import simulate_star


@pytest.fixture(scope="module")
def single_star():
    lc, _ = simulate_star(dict(modes=[(13.1, 3.0, 0.2), (17.8, 2.0, 1.0), (22.4, 1.5, 2.0)], noise_mmag=0.1, quarters="1-8"),
                          seed=7, target="inj")
    modes, delays, _ = stages.star_time_delays(lc["time"], lc["flux"], max_modes=3)
    return lc, modes


def test_injected_orbit_appears_in_the_measured_delays(single_star):
    lc, modes = single_star
    t = lc["time"].to_numpy()
    injected = injection.inject_orbit(t, lc["flux"], modes, 150.0, 40.0, 0.3, 1.0, 55010.0)
    _, delays, _ = stages.star_time_delays(t, injected, max_modes=3)
    mean = delays[delays["mode"] == "mean"]
    from phasemod import orbit

    model = orbit.time_delay_series(mean["time"], 150.0, 40.0, 0.3, 1.0, 55010.0, segment_length=10.0)
    design = np.column_stack([model, np.ones_like(model), mean["time"] - mean["time"].mean()])
    scale = np.linalg.lstsq(design, mean["tau"].to_numpy(), rcond=None)[0][0]
    # the injected orbit at its full amplitude (the scale is uncertain by ~0.5 per cent at this noise)
    assert scale == pytest.approx(1.0, abs=0.02)


def test_strong_orbits_recovered_and_tiny_ones_not(single_star):
    lc, modes = single_star
    strong = injection.whole_hound_recovery(lc["time"], lc["flux"], modes, 3, asini_range=(60.0, 100.0),
                                            porb_range=(40.0, 200.0), seed=1, target="inj")
    assert strong["recovered"].all(), strong
    tiny = injection.whole_hound_recovery(lc["time"], lc["flux"], modes, 2, asini_range=(0.01, 0.02),
                                          porb_range=(40.0, 200.0), seed=2, target="inj")
    assert not tiny["recovered"].any(), tiny
    # reproducible draws
    again = injection.whole_hound_recovery(lc["time"], lc["flux"], modes, 2, asini_range=(0.01, 0.02),
                                           porb_range=(40.0, 200.0), seed=2, target="inj")
    np.testing.assert_array_equal(again["porb"], tiny["porb"])
