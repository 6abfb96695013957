"""The hound's first half on real Kepler stars: frequencies and time delays.

Published values: data/examples/README.md (KIC 9651065: Murphy et al. 2018;
KIC 6780873: paper Table 3).
"""

import numpy as np
import pandas as pd
import pytest

from phasemod import orbit
from phasemod.photometry import filtering, frequencies, spectrum
from phasemod.config import defaults
from phasemod.timedelays.hound import target_time_delays

from conftest import load_magnitude_lightcurve, published_modes

pytestmark = pytest.mark.realdata


@pytest.fixture(scope="module")
def kic9651065():
    time, flux = load_magnitude_lightcurve("kic9651065_lc.txt.xz")
    flux = filtering.highpass_lightcurve(time, flux)
    modes = frequencies.extract_frequencies(time, flux, max_modes=9)
    return time, flux, modes


TD_OPTIONS = defaults("timedelays")  # the survey's time-delay settings


def stage_delays(time, flux, modes, **options):
    """The time-delay stage as the workflow runs it (weaker picks subtracted, beats removed)."""
    lc = pd.DataFrame({"time": time, "flux": flux})
    table = modes.assign(t_ref=modes.attrs["t_ref"])
    delays, info = target_time_delays(lc["time"], lc["flux"], table, {**TD_OPTIONS, **options})
    return delays[delays["mode"] == "mean"], info


def test_kic9651065_frequencies_match_the_published_ones(kic9651065):
    _, _, modes = kic9651065
    published = published_modes("kic9651065_metadata.csv")
    assert modes["use"].sum() == len(published)
    modes = modes[modes["use"]].reset_index(drop=True)
    for f_pub, _, a_pub, _, _, _ in published:
        k = np.argmin(np.abs(modes["frequency"] - f_pub))
        assert abs(modes["frequency"][k] - f_pub) < 1e-4
        assert modes["amplitude"][k] == pytest.approx(a_pub, rel=0.05)
    # the two super-Nyquist modes (30.80 and 36.15 c/d) were found at their true frequency
    assert np.sum(modes["frequency"] > 24.47) == 2


def test_kic9651065_time_delays_show_the_272_day_orbit(kic9651065):
    time, flux, modes = kic9651065
    mean, info = stage_delays(time, flux, modes)
    assert info["segment_length"] == 10.0  # a 272-d orbit needs no other segment length
    assert info["period_estimate"] == pytest.approx(272.4, rel=0.03)
    w = 1.0 / mean["tau_err"].to_numpy() ** 2
    grid, amp = spectrum.amplitude_spectrum(mean["time"], mean["tau"], fmin=1 / 1500, fmax=0.05, weights=w)
    assert 1.0 / grid[np.argmax(amp)] == pytest.approx(272.4, rel=0.03)
    # the published orbit (smeared by 10-d segments, eq 12) describes the delays with scale ~1
    model = orbit.time_delay_series(mean["time"], 272.43, 184.6, 0.467, 2.199, 55128.3, segment_length=10.0)
    design = np.column_stack([model, np.ones_like(model)]) * np.sqrt(w)[:, None]
    scale, _ = np.linalg.lstsq(design, mean["tau"] * np.sqrt(w), rcond=None)[0]
    assert scale == pytest.approx(1.0, abs=0.1)
    # peak to peak near 2 x 185 s once the noise is averaged down (robust percentiles)
    p2p = np.percentile(mean["tau"], 98) - np.percentile(mean["tau"], 2)
    assert 300 < p2p < 480


def test_kic6780873_short_segments_reveal_the_9_day_orbit():
    time, flux = load_magnitude_lightcurve("kic6780873_lc.txt.xz")
    flux = filtering.highpass_lightcurve(time, flux)
    modes = frequencies.extract_frequencies(time, flux, max_modes=2)
    np.testing.assert_allclose(np.sort(modes["frequency"][modes["use"]]), [13.4363, 14.1876], atol=1e-3)
    # With fixed 2-d segments the 9.15-d orbit shows up directly ...
    mean, _ = stage_delays(time, flux, modes, segment_length=2.0, auto_segment=False)
    grid, amp = spectrum.amplitude_spectrum(
        mean["time"], mean["tau"], fmin=0.01, fmax=0.24, weights=1.0 / mean["tau_err"].to_numpy() ** 2
    )
    assert 1.0 / grid[np.argmax(amp)] == pytest.approx(9.1547, abs=0.02)
    # amplitude: a1 sin i / c = 16.3 s smeared by sinc(pi * 2 / 9.15)
    assert amp.max() == pytest.approx(16.278 * np.sinc(2.0 / 9.1547), rel=0.15)
    # ... and from the default 10-d segments the stage finds it and shortens them itself.
    _, info = stage_delays(time, flux, modes)
    assert info["period_estimate"] == pytest.approx(9.1547, abs=0.02)
    assert info["segment_length"] < 9.1547 / 2
