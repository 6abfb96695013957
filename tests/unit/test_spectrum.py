"""Tests of phasemod.photometry.spectrum: NUFFT amplitude spectra against direct sums and physics."""

from __future__ import annotations

import numpy as np
import pytest

from phasemod.orbit import time_delay
from phasemod.seeding import target_rng
from phasemod.photometry.spectrum import (
    amplitude_at,
    amplitude_spectrum,
    dft,
    dft_columns,
    fourier_grid,
    frequency_grid,
    noise_level,
    spectral_window,
)

SEED = 20160815


def rng(purpose: str) -> np.random.Generator:
    return target_rng(SEED, "test_spectrum", purpose)


def uneven_times(gen, n, span, t0=55000.0):
    """n random times over ``span`` days with a 15 per cent gap, BJD-2400000-like."""
    t = gen.uniform(0.0, 1.0, 2 * n)
    t = t[(t < 0.4) | (t > 0.55)][:n]
    return t0 + span * np.sort(t)


def reference_amplitude(t, y, freq, w=None):
    """The textbook weighted DFT amplitude, written out independently of the module."""
    w = np.ones_like(t) if w is None else w
    yc = y - np.sum(w * y) / np.sum(w)
    kernel = np.exp(-2j * np.pi * np.outer(freq, t))
    return 2.0 / np.sum(w) * np.abs(kernel @ (w * yc))


def quadruple_times(gen, nu, n_groups, span, t0=55000.0):
    """Uneven times in groups t, t + P/4, t + P/2, t + 3P/4 (P = 1/nu).

    For these, sum_k exp(-2 pi i nu t_k) = sum_k exp(-4 pi i nu t_k) = 0 exactly,
    so the DFT of A cos(2 pi nu t + phi) at nu is exactly A e^{i phi}: no leakage
    from the mean or from the image at -nu.
    """
    base = t0 + np.sort(gen.uniform(0.0, span, n_groups))
    return (base[:, None] + np.arange(4)[None, :] / (4.0 * nu)).ravel()


# ---------------------------------------------------------------- direct sums


def test_dft_matches_textbook_formula():
    gen = rng("dft-textbook")
    t = uneven_times(gen, 800, 40.0)
    y = 1.5 * np.cos(2 * np.pi * 9.87 * t + 0.4) + gen.normal(0, 1, t.size)
    w = gen.uniform(0.2, 2.0, t.size)
    freq = gen.uniform(0, 50, 300)
    for weights in (None, w):
        ref = reference_amplitude(t, y, freq, weights)
        got = np.abs(dft(t, y, freq, weights=weights))
        assert np.max(np.abs(got - ref)) < 1e-9 * ref.max()


def test_nufft_matches_direct_dft_on_whole_grid():
    gen = rng("nufft-vs-dft")
    t = uneven_times(gen, 2000, 30.0)
    y = (
        3.0 * np.cos(2 * np.pi * 12.3456 * t + 1.0)
        + 0.4 * np.cos(2 * np.pi * 31.7 * t)
        + gen.normal(0, 1, t.size)
    )
    freq, amp = amplitude_spectrum(t, y, 0.0, 50.0, oversample=10)
    assert freq[0] == 0.0 and freq[-1] <= 50.0 and 50.0 - freq[-1] < freq[1] - freq[0]
    assert np.allclose(np.diff(freq), 1.0 / (10 * (t.max() - t.min())), rtol=1e-9)
    ref = amplitude_at(t, y, freq)
    err = np.max(np.abs(amp - ref)) / ref.max()
    assert err < 1e-6, f"max |NUFFT - DFT| = {err:.2e} of the peak"


def test_nufft_matches_direct_dft_with_fmin_weights_and_df():
    gen = rng("nufft-fmin")
    t = uneven_times(gen, 1500, 20.0)
    y = 2.0 * np.sin(2 * np.pi * 21.01 * t) + gen.normal(0, 0.5, t.size)
    w = gen.uniform(0.1, 3.0, t.size)
    freq, amp = amplitude_spectrum(t, y, fmin=17.3, fmax=24.9, df=0.0031, weights=w)
    assert freq[0] == 17.3 and np.isclose(freq[1] - freq[0], 0.0031)
    ref = reference_amplitude(t, y, freq, w)
    assert np.max(np.abs(amp - ref)) < 1e-6 * ref.max()


def test_fourier_grid_phases_match_dft():
    gen = rng("fourier-grid")
    t = uneven_times(gen, 1000, 25.0)
    y = 1.2 * np.cos(2 * np.pi * 8.0 * (t - 55010.0) + 2.5) + gen.normal(0, 0.3, t.size)
    fmin, df, n = 6.0, 0.004, 1000
    z = fourier_grid(t, y, fmin, df, n, t_ref=55010.0)
    zref = dft(t, y, fmin + df * np.arange(n), t_ref=55010.0)
    assert np.max(np.abs(z - zref)) < 1e-6 * np.abs(zref).max()
    w = gen.uniform(0.5, 5.0, t.size)
    zw = fourier_grid(t, y, fmin, df, n, weights=w, t_ref=55010.0)
    assert (
        np.max(np.abs(zw - dft(t, y, fmin + df * np.arange(n), weights=w, t_ref=55010.0)))
        < 1e-6 * np.abs(zw).max()
    )
    # the phase at t_ref of the injected mode (8 c/d is grid point 500)
    assert abs(np.angle(z[500]) - 2.5) < 0.05


def test_threads_give_same_spectrum():
    gen = rng("threads")
    t = uneven_times(gen, 3000, 60.0)
    y = gen.normal(0, 1, t.size)
    _, a1 = amplitude_spectrum(t, y, 0, 30, nthreads=1)
    _, a2 = amplitude_spectrum(t, y, 0, 30, nthreads=2)
    assert np.max(np.abs(a1 - a2)) < 1e-8 * a1.max()


# ---------------------------------------------------------------- injected signals


def test_exact_amplitude_and_phase_at_injected_frequency():
    gen = rng("exact-amplitude")
    nu, amp_true, phi = 14.2857, 2.75, -1.1
    t = quadruple_times(gen, nu, 600, 80.0)
    y = amp_true * np.cos(2 * np.pi * nu * t + phi)
    z = dft(t, y, nu)
    assert abs(abs(z) - amp_true) < 1e-6 * amp_true
    assert abs(np.angle(z) - phi) < 1e-6
    assert abs(amplitude_at(t, y, nu) - amp_true) < 1e-6 * amp_true
    # the NUFFT grid through nu gives the same number
    df = 0.001
    freq, amp = amplitude_spectrum(t, y, fmin=nu - 300 * df, fmax=nu + 300 * df, df=df)
    assert abs(freq[300] - nu) < 1e-9
    assert abs(amp[300] - amp_true) < 1e-6 * amp_true


def test_injected_sinusoid_peak_location_and_height():
    gen = rng("injected-peak")
    t = uneven_times(gen, 3000, 50.0)
    nu, amp_true = 17.3219, 4.0  # deliberately between grid points
    y = amp_true * np.cos(2 * np.pi * nu * t + 0.7) + gen.normal(0, 0.2, t.size)
    freq, amp = amplitude_spectrum(t, y, 5, 45)
    df = freq[1] - freq[0]
    k = np.argmax(amp)
    assert abs(freq[k] - nu) <= df
    # at most half a grid step off the peak: sinc scalloping < 0.5 per cent at 10x;
    # the rest allows for noise and leakage of the image at -nu (~1/sqrt(N))
    assert 0.97 * amp_true < amp[k] < 1.03 * amp_true
    # on uneven sampling the amplitude at the exact frequency is A to ~1/sqrt(N)
    assert abs(amplitude_at(t, y, nu) - amp_true) < 0.03 * amp_true


def test_regular_sampling_integer_cycles_is_exact():
    n, cadence = 4000, 0.0204
    t = 55000.0 + cadence * np.arange(n)
    nu = 613 / (n * cadence)  # an integer number of cycles over the data
    y = 0.8 * np.sin(2 * np.pi * nu * t)
    assert abs(amplitude_at(t, y, nu) - 0.8) < 1e-6 * 0.8


def test_time_delay_orbit_peak():
    """~150 weighted time delays, 10-d segments: the orbital peak has height a1 sin i / c."""
    gen = rng("time-delays")
    t = 54960.0 + 10.0 * np.arange(147) + 5.0
    porb, asini = 240.0, 25.0
    tau = time_delay(t, porb, asini, 0.0, 1.0, 55000.0)
    err = gen.uniform(2.0, 4.0, t.size)
    tau_obs = tau + gen.normal(0, err)
    freq, amp = amplitude_spectrum(t, tau_obs, 0.0, 0.05, oversample=20, weights=1 / err**2)
    k = np.argmax(amp)
    assert abs(freq[k] - 1 / porb) < 1 / (t.max() - t.min()) / 4
    assert abs(amp[k] - asini) < 0.1 * asini


# ---------------------------------------------------------------- white noise


def test_white_noise_level_is_rayleigh_mean():
    gen = rng("white-noise")
    n, sigma = 20000, 0.7
    t = uneven_times(gen, n, 100.0)
    y = gen.normal(0, sigma, n)
    freq, amp = amplitude_spectrum(t, y, 2.0, 50.0)
    expected_mean = np.sqrt(np.pi / n) * sigma
    expected_median = np.sqrt(4 * np.log(2) / n) * sigma
    assert abs(amp.mean() / expected_mean - 1) < 0.03
    assert abs(np.median(amp) / expected_median - 1) < 0.03
    # noise_level in 5-c/d windows follows the same law
    at = np.array([10.0, 25.0, 40.0])
    assert np.allclose(noise_level(freq, amp, at, width=5.0), expected_mean, rtol=0.05)
    assert np.allclose(noise_level(freq, amp, at, width=5.0, statistic="median"), expected_median, rtol=0.05)


# ---------------------------------------------------------------- weights


def test_equal_weights_equal_unweighted():
    gen = rng("equal-weights")
    t = uneven_times(gen, 1000, 30.0)
    y = gen.normal(0, 1, t.size) + np.cos(2 * np.pi * 5.5 * t)
    f0, a0 = amplitude_spectrum(t, y, 0, 20)
    f1, a1 = amplitude_spectrum(t, y, 0, 20, weights=np.full(t.size, 3.7))
    assert np.array_equal(f0, f1)
    assert np.max(np.abs(a0 - a1)) < 1e-12 * a0.max()


def test_zero_weight_point_is_ignored():
    gen = rng("zero-weight")
    t = uneven_times(gen, 1000, 30.0)
    y = gen.normal(0, 1, t.size)
    # an outlier, outside the time span: with zero weight it must change nothing, not even the grid
    t_bad = np.append(t, t.max() + 50.0)
    y_bad = np.append(y, 1e6)
    w = np.append(np.ones(t.size), 0.0)
    f0, a0 = amplitude_spectrum(t, y, 0, 20)
    f1, a1 = amplitude_spectrum(t_bad, y_bad, 0, 20, weights=w)
    assert np.array_equal(f0, f1)
    assert np.max(np.abs(a0 - a1)) < 1e-9 * a0.max()
    assert abs(amplitude_at(t_bad, y_bad, 3.3, weights=w) - amplitude_at(t, y, 3.3)) < 1e-12


def test_integer_weight_equals_duplicated_point():
    gen = rng("duplicate")
    t = uneven_times(gen, 300, 10.0)
    y = gen.normal(0, 1, t.size)
    w = np.ones(t.size)
    w[::7] = 2.0
    dup = np.concatenate([np.arange(t.size), np.arange(t.size)[::7]])
    freq = np.linspace(0, 20, 200)
    assert np.allclose(amplitude_at(t, y, freq, weights=w), amplitude_at(t[dup], y[dup], freq), atol=1e-12)


# ---------------------------------------------------------------- spectral window


def test_spectral_window_peaks_at_zero_with_height_one():
    gen = rng("window")
    t = uneven_times(gen, 2000, 40.0)
    freq, win = spectral_window(t, 0.0, 10.0)
    # the non-uniform FFT is accurate to ~DEFAULT_EPS (1e-9) relative: allow a few times that
    assert freq[0] == 0.0 and abs(win[0] - 1.0) < 1e-8
    assert np.argmax(win) == 0
    assert win.max() <= 1.0 + 1e-8
    # the window is the spectrum of a unit sinusoid, shifted to its frequency
    nu = 20.0
    y = np.cos(2 * np.pi * nu * t)
    offsets = np.array([0.0, 0.013, 0.05, 0.21])
    w_direct = np.abs(np.exp(-2j * np.pi * np.outer(offsets, t)).sum(axis=1)) / t.size
    a = amplitude_at(t, y, nu + offsets)
    # equal up to the image at -nu and the subtracted mean, both ~1/sqrt(N)
    assert np.allclose(a, w_direct, atol=0.05)
    _, win_off = spectral_window(t, df=0.0005, fmin=offsets[1], fmax=0.3)
    assert abs(win_off[0] - w_direct[1]) < 1e-6


def test_spectral_window_of_regular_cadence_has_alias_at_sampling_frequency():
    cadence = 0.0204336
    t = 55000.0 + cadence * np.arange(5000)
    fs = 1 / cadence
    freq, win = spectral_window(t, fs - 1.0, fs + 1.0)
    k = np.argmax(win)
    assert abs(freq[k] - fs) < freq[1] - freq[0]
    assert win[k] > 0.99


# ---------------------------------------------------------------- noise level


def test_noise_level_exact_windows():
    freq = np.linspace(0.0, 10.0, 1001)  # step 0.01
    amp = 2.0 * freq
    assert np.isclose(noise_level(freq, amp, 5.0, width=1.0), 10.0)
    assert np.isclose(noise_level(freq, amp, 5.0, width=1.0, statistic="median"), 10.0)
    out = noise_level(freq, amp, [2.0, 7.5], width=2.0)
    assert out.shape == (2,) and np.allclose(out, [4.0, 15.0])
    # one-sided at the grid edge: mean of 2 * [0, 0.5]
    assert np.isclose(noise_level(freq, amp, 0.0, width=1.0), 0.5)
    # a spike inside the window raises the mean but not the median
    spiky = np.ones_like(freq)
    spiky[500] = 1000.0
    assert noise_level(freq, spiky, 5.0, width=1.0) > 10.0
    assert noise_level(freq, spiky, 5.0, width=1.0, statistic="median") == 1.0
    assert isinstance(noise_level(freq, amp, 5.0), float)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"at": 20.0}, "no grid point"),
        ({"width": 0.0}, "width must be positive"),
        ({"statistic": "mode"}, "statistic"),
        ({"amp": np.ones(5)}, "different lengths"),
        ({"freq": np.linspace(10, 0, 1001)}, "strictly increasing"),
        ({"at": np.nan}, "NaN"),
    ],
)
def test_noise_level_bad_input(kwargs, message):
    args = {"freq": np.linspace(0.0, 10.0, 1001), "amp": np.ones(1001), "at": 5.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        noise_level(**args)


# ---------------------------------------------------------------- bad input

_T = np.linspace(0.0, 10.0, 50)
_Y = np.sin(_T)


@pytest.mark.parametrize(
    "args, kwargs, message",
    [
        ((_T, _Y[:-1]), {}, "different lengths"),
        ((np.append(_T[:-1], np.nan), _Y), {}, "time contains 1 NaN"),
        ((_T, np.append(_Y[:-1], np.inf)), {}, "values contains 1 NaN or infinite"),
        ((_T[:1], _Y[:1]), {}, "at least 2 points"),
        ((_T[:0], _Y[:0]), {}, "at least 2 points"),
        ((_T, _Y), {"fmin": 5.0, "fmax": 5.0}, r"fmax \(5.0\) must be greater than fmin"),
        ((_T, _Y), {"fmin": 5.0, "fmax": 1.0}, "must be greater than fmin"),
        ((_T, _Y), {"weights": -np.ones(50)}, "non-negative"),
        ((_T, _Y), {"weights": np.ones(49)}, "weights has length 49"),
        ((_T, _Y), {"weights": np.r_[1.0, np.zeros(49)]}, "at least 2 points with positive weight"),
        ((np.full(50, 3.0), _Y), {}, "time span is zero"),
        ((_T, _Y), {"oversample": 0}, "oversample must be positive"),
        ((_T, _Y), {"df": -1e-3}, "df must be positive"),
        ((_T, _Y), {"nthreads": -1}, "nthreads"),
        ((_T.reshape(5, 10), _Y.reshape(5, 10)), {}, "one-dimensional"),
        ((["a"] * 50, _Y), {}, "cannot be converted"),
    ],
)
def test_amplitude_spectrum_bad_input(args, kwargs, message):
    with pytest.raises(ValueError, match=message):
        amplitude_spectrum(*args, **kwargs)


def test_other_functions_reject_bad_input():
    with pytest.raises(ValueError, match="different lengths"):
        dft(_T, _Y[:-3], 1.0)
    with pytest.raises(ValueError, match="freq contains NaN"):
        amplitude_at(_T, _Y, [1.0, np.nan])
    with pytest.raises(ValueError, match="must be greater than fmin"):
        spectral_window(_T, 2.0, 1.0)
    with pytest.raises(ValueError, match="at least 2 points"):
        spectral_window(_T[:1])
    with pytest.raises(ValueError, match="n_freq"):
        fourier_grid(_T, _Y, 0.0, 0.01, 0)


def test_frequency_grid_is_the_spectrum_grid():
    t = uneven_times(rng("grid"), 100, 12.5)
    freq, _ = amplitude_spectrum(t, np.cos(t), 1.0, 9.0, oversample=4)
    assert np.array_equal(frequency_grid(t, 1.0, 9.0, oversample=4), freq)
    # fmax is included when it falls on the grid
    g = frequency_grid(t, 0.0, 1.0, df=0.1)
    assert g.size == 11 and np.isclose(g[-1], 1.0)


def test_dft_columns_equals_one_dft_per_series():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 1400, 140))
    y = rng.normal(size=(140, 3)) + 2.0
    w = rng.uniform(0.5, 2.0, size=(140, 3))
    w[::7, 1] = 0.0  # series 1 lacks some points
    nu = np.linspace(1e-3, 0.05, 300)
    z = dft_columns(t, y, nu, w)
    for j in range(3):
        keep = w[:, j] > 0
        np.testing.assert_allclose(z[:, j], dft(t[keep], y[keep, j], nu, weights=w[keep, j]), rtol=0, atol=1e-13)
    # Kepler times (BJD - 2400000 ~ 55,000 d): nu t itself is only known to ~1e-12 cycles
    t = t + 54950.0
    z = dft_columns(t, y, nu, w)
    ref = np.column_stack([dft(t[w[:, j] > 0], y[w[:, j] > 0, j], nu, weights=w[w[:, j] > 0, j]) for j in range(3)])
    assert np.max(np.abs(z - ref)) < 1e-9 * np.median(np.abs(ref))
