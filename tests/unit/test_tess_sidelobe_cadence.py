"""Issue 17: the hound's sidelobe recognition uses the data's cadence (Nyquist reflections), not Kepler's.

An orbit of 20 d splits every mode into a triplet 0.05 c/d wide.  A sidelobe is often picked at its Nyquist
reflection; which reflection depends on the sampling: 30-min TESS FFIs reflect about 24 c/d (48 c/d sampling),
Kepler long cadence about 24.47 c/d, and 2-min data (720 c/d) not at all in the delta Scuti band.  Here a mode
at 20 c/d has its upper sidelobe in the picks, a mode at 15 c/d its upper sidelobe at a reflection; the two share
the orbit's spacing only where that reflection is the data's.
"""

import numpy as np
import pandas as pd
import pytest

from phasemod.config import settings
from phasemod.constants import KEPLER_LC_CADENCE
from phasemod.photometry.cadence import fastest_cadence
from phasemod.photometry.frequencies import phase_modulation_sidelobes
from phasemod.simulate.timestamps import tess_timestamps
from phasemod.timedelays.hound import partners_and_sidelobes

DAY_S = 86400.0
SPACING = 0.05  # c/d: a 20-d orbit


def _modes(reflected_at):
    """Two used modes (20, 15 c/d) and two picks: 20.05 c/d, and 15.05 c/d seen at ``reflected_at``."""
    return pd.DataFrame({"frequency": [20.0, 15.0, 20.0 + SPACING, reflected_at],
                         "amplitude": [5.0, 4.0, 0.18, 0.145], "use": [True, True, False, False]})


def _flags(modes, cadence_s):
    td = settings(None)["timedelays"]
    t, _, _ = tess_timestamps(range(14, 27), cadence_s)
    cadence = fastest_cadence(t)
    assert cadence * DAY_S == pytest.approx(cadence_s)  # the cadence comes from the time stamps
    _, sidelobe = partners_and_sidelobes(modes, td, span=t[-1] - t[0], cadence=cadence)
    return sidelobe


def test_30_min_ffi_sidelobes_are_found_at_the_ffi_reflection():
    ffi = _modes(48.0 - (15.0 + SPACING))  # 32.95 c/d: 15.05 reflected about the FFIs' 24 c/d
    np.testing.assert_array_equal(_flags(ffi, 1800.0), [False, False, True, True])
    # with Kepler's sampling frequency (48.94 c/d) the reflection lands at 15.99 c/d: no shared spacing
    kepler = phase_modulation_sidelobes(ffi, 2.0, tolerance=1.5 / 350.0, cadence=KEPLER_LC_CADENCE)
    np.testing.assert_array_equal(kepler, [False, False, False, False])


def test_2_min_data_have_no_reflections_in_the_band():
    at_kepler_alias = _modes(1.0 / KEPLER_LC_CADENCE - (15.0 + SPACING))  # 33.89 c/d: Kepler's reflection
    # 2-min sampling (720 c/d): 33.89 c/d is a frequency of its own, not a sidelobe of 15 c/d
    np.testing.assert_array_equal(_flags(at_kepler_alias, 120.0), [False, False, False, False])
    # Kepler's cadence (what partners_and_sidelobes assumed before) takes it for one, and 20.05 with it
    kepler = phase_modulation_sidelobes(at_kepler_alias, 2.0, tolerance=1.5 / 350.0, cadence=KEPLER_LC_CADENCE)
    np.testing.assert_array_equal(kepler, [False, False, True, True])
    # the direct sidelobe pair is found at any cadence
    direct = _modes(15.0 + SPACING)
    np.testing.assert_array_equal(_flags(direct, 120.0), [False, False, True, True])
    np.testing.assert_array_equal(_flags(direct, 1800.0), [False, False, True, True])
