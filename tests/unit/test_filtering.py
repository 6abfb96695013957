"""High-pass filter: measured transfer function, gaps, quarter boundaries."""

import numpy as np
import pytest

from phasemod.photometry import filtering
from phasemod.simulate.timestamps import kepler_timestamps


def fitted_amplitude(time, flux, freq):
    arg = 2 * np.pi * freq * (time - time.mean())
    design = np.column_stack([np.cos(arg), np.sin(arg), np.ones_like(time)])
    a, b, _ = np.linalg.lstsq(design, flux, rcond=None)[0]
    return np.hypot(a, b)


@pytest.fixture(scope="module")
def stamps():
    # Four quarters with download gaps and barycentric stamps: ~360 d, ~16,000 points.
    time, quarter = kepler_timestamps(quarters=[1, 2, 3, 4])
    return time, quarter


# 30.5 and 41.0 c/d are super-Nyquist (the LC Nyquist frequency is 24.47 c/d).
@pytest.mark.parametrize("freq", [6.0, 7.5, 12.3, 19.48, 23.9, 30.5, 41.0])
def test_modes_above_6_per_day_keep_their_amplitude_within_1_per_cent(stamps, freq):
    time, _ = stamps
    flux = 2.0 * np.cos(2 * np.pi * freq * time + 0.4)
    out = filtering.highpass(time, flux, protect=filtering.sinusoid_model(time, [freq])(flux))
    assert fitted_amplitude(time, out, freq) == pytest.approx(2.0, rel=0.01)
    # and pointwise: nothing rings at gaps or quarter ends
    assert np.max(np.abs(out - flux)) < 0.02


@pytest.mark.parametrize("freq", [0.02, 0.3, 1.0, 2.5, 3.9])
def test_variability_below_4_per_day_is_strongly_attenuated(stamps, freq):
    time, _ = stamps
    flux = 2.0 * np.cos(2 * np.pi * freq * time + 1.0)
    out = filtering.highpass(time, flux)
    assert fitted_amplitude(time, out, freq) < 0.02 * 2.0


def test_transfer_function_of_the_kernel_meets_the_specification():
    above = filtering.transfer_function(np.linspace(6.0, 24.4, 400))
    below = filtering.transfer_function(np.linspace(0.0, 4.0, 200))
    assert np.all(np.abs(above - 1) < 0.01)
    assert np.all(below < 0.01)


def test_pulsations_plus_slow_signal_recovered_everywhere_including_gap_edges(stamps):
    time, _ = stamps
    modes = [(19.48, 3.0, 0.1), (21.71, 1.2, 2.0), (13.62, 0.6, -1.0)]
    pulsation = sum(a * np.cos(2 * np.pi * f * time + p) for f, a, p in modes)
    slow = 4.0 * np.sin(2 * np.pi * 0.17 * time) + 1.5 * np.cos(2 * np.pi * 2.1 * time)
    flux = pulsation + slow
    protect = filtering.sinusoid_model(time, [m[0] for m in modes])(flux)
    out = filtering.highpass(time, flux, protect=protect)
    err = out - pulsation
    # the slow signal is gone to < 1 per cent rms, and nowhere does the filtered
    # curve deviate by more than a few per cent of the slow signal's amplitude
    assert np.std(err) < 0.01 * np.std(slow)
    assert np.max(np.abs(err)) < 0.1 * 4.0
    # without protection the strongest mode leaks at gap edges (the reason for ``protect``)
    unprotected = filtering.highpass(time, flux) - pulsation
    assert np.max(np.abs(unprotected)) > 3 * np.max(np.abs(err))


def test_bad_input_is_rejected():
    with pytest.raises(ValueError):
        filtering.highpass(np.arange(5.0), np.arange(4.0))
    with pytest.raises(ValueError):
        filtering.lowpass_kernel(30.0, 2.0)
