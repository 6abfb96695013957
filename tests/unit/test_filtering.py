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


# --- issue 20: 1-min and irregular light curves (every one failed with "SVD did not converge") ---


def _fine_light_curve(step_s, days, seed, irregular=False):
    """A light curve sampled every ``step_s`` seconds (or at random times of that mean step), with monthly gaps."""
    rng = np.random.default_rng(seed)
    n = int(days * 86400 / step_s)
    if irregular:
        time = 55000.0 + np.sort(rng.uniform(0.0, days, n))
    else:
        time = 55000.0 + np.arange(n) * step_s / 86400
    time = time[(time - 55000.0) % 15.0 < 14.0]  # a 1-d gap every 15 d
    pulsation = 3.0 * np.cos(2 * np.pi * 15.3 * time + 0.2) + 1.0 * np.cos(2 * np.pi * 31.7 * time)
    slow = 2.0 * np.sin(2 * np.pi * 0.3 * time) + 1.0 * np.cos(2 * np.pi * 1.1 * time)
    return time, pulsation, slow, pulsation + slow + rng.normal(0.0, 0.3, time.size)


@pytest.mark.parametrize("step_s,irregular", [(60.0, False), (30.0, False), (10.0, False), (60.0, True)])
def test_data_sampled_faster_than_any_known_cadence_are_filtered(step_s, irregular):
    # 60 s is not Kepler's 58.85-s short cadence: the cadence fell back to 29.4 min, ~30 points shared each
    # cell of the grid, the straight line at each piece's end had one abscissa, and the filter raised
    # LinAlgError("SVD did not converge") for every such star (a failed row in the survey).
    time, pulsation, slow, flux = _fine_light_curve(step_s, 45.0, seed=int(step_s) + irregular, irregular=irregular)
    out = filtering.highpass_lightcurve(time, flux)
    assert np.all(np.isfinite(out))
    # and it is still the paper's filter: the modes kept within 1 per cent, the slow signal gone
    assert fitted_amplitude(time, out, 15.3) == pytest.approx(3.0, rel=0.01)
    assert fitted_amplitude(time, out, 31.7) == pytest.approx(1.0, rel=0.02)
    for freq, amp in ((0.3, 2.0), (1.1, 1.0)):  # attenuated 40-fold at least (Kepler data: 50-fold)
        assert fitted_amplitude(time, out, freq) < 0.025 * amp
    assert np.std(out - pulsation) < 0.35  # the white noise (0.3) and little else


def test_several_points_in_one_cell_of_a_given_cadence_do_not_break_the_filter():
    # An explicit cadence coarser than the sampling (the old fallback, or a caller's choice) puts the first
    # points of a piece into one cell: the edge value is their mean, not NaN.
    time, _, slow, flux = _fine_light_curve(60.0, 30.0, seed=7)
    out = filtering.highpass(time, flux, cadence=filtering.KEPLER_LC_CADENCE)
    assert np.all(np.isfinite(out))
    assert fitted_amplitude(time, out, 0.3) < 0.02


def test_grid_step_keeps_known_cadences_and_bounds_the_grid():
    time, _ = kepler_timestamps(quarters=[1])
    assert filtering.grid_step(time, filtering.KEPLER_LC_CADENCE) == filtering.KEPLER_LC_CADENCE
    fine = 55000.0 + np.arange(1000) * 60.0 / 86400
    assert filtering.grid_step(fine, filtering.KEPLER_LC_CADENCE) == pytest.approx(60.0 / 86400)
    # many equal time stamps: the median step is 0, the grid stays at most ~4 cells a point
    clumped = np.repeat(55000.0 + np.arange(100) * 0.01, 10)
    assert filtering.grid_step(clumped, filtering.KEPLER_LC_CADENCE) == filtering.KEPLER_LC_CADENCE
    sparse = np.sort(np.r_[np.repeat(55000.0, 500), 55000.0 + np.linspace(0.0, 1.0, 500)])
    step = filtering.grid_step(sparse, filtering.KEPLER_LC_CADENCE)
    assert (sparse[-1] - sparse[0]) / step <= 4 * sparse.size


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_is_refused_with_a_reason(bad):
    time = 55000.0 + np.arange(200) * 0.02
    flux = np.cos(2 * np.pi * 12.0 * time)
    flux[0] = bad
    with pytest.raises(ValueError, match="1 time or flux values are NaN or infinite"):
        filtering.highpass(time, flux)
    with pytest.raises(ValueError, match="increasing"):
        filtering.highpass(time[::-1], np.cos(time))
