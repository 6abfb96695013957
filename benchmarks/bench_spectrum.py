"""Benchmark: amplitude spectrum of a 4-yr Kepler-like light curve.

65,000 long-cadence time stamps (29.4244 min) over ~1470 d with monthly and
quarterly downlink gaps, a few long safe-mode gaps and randomly flagged
cadences; three delta Scuti modes plus 0.2 mmag white noise.  The spectrum on
0-50 c/d at 10x oversampling (~700,000 frequencies) is computed with

* phasemod.photometry.spectrum.amplitude_spectrum (finufft type-1 NUFFT), 1 and N threads;
* astropy LombScargle(fit_mean=False, center_data=True, normalization='psd')
  with the default method (which resolves to 'fast' for a regular grid) and
  method='fast';
* astropy's exact method ('cython') and phasemod.photometry.spectrum.dft (direct sums) on
  a random subset of the grid, extrapolated to the whole grid.

Accuracy is measured against the direct DFT on that subset (plus the peaks).
Run:  python benchmarks/bench_spectrum.py [--repeat 5] [--threads 2]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from astropy.timeseries import LombScargle

from phasemod.constants import KEPLER_LC_CADENCE
from phasemod.seeding import target_rng
from phasemod.photometry.spectrum import amplitude_at, amplitude_spectrum, frequency_grid

N_POINTS = 65_000
SPAN = 1470.0  # d
T_START = 54964.0  # BJD - 2400000, about the start of Kepler Q1
MODES = [(15.3217, 5.0), (19.7043, 3.0), (23.1188, 1.0)]  # (c/d, mmag)
NOISE = 0.2  # mmag


def kepler_like_times(rng: np.random.Generator) -> np.ndarray:
    """Kepler-like long-cadence time stamps [BJD - 2400000 d], exactly N_POINTS of them."""
    t = T_START + KEPLER_LC_CADENCE * np.arange(int(SPAN / KEPLER_LC_CADENCE))
    phase = t - T_START
    keep = np.ones(t.size, dtype=bool)
    keep &= (phase % 31.0) > 1.0  # monthly data downlinks (~1 d)
    keep &= (phase % 93.0) > 2.0  # quarterly roll (~2 d)
    for start, length in [(180.0, 12.0), (610.0, 8.0), (1150.0, 15.0)]:  # safe modes
        keep &= ~((phase >= start) & (phase < start + length))
    t = t[keep]
    if t.size < N_POINTS:
        raise RuntimeError(f"only {t.size} cadences after gaps, need {N_POINTS}")
    # flagged cadences (momentum dumps, cosmic rays, ...) removed at random
    t = np.sort(rng.choice(t, N_POINTS, replace=False))
    return t


def best_time(func, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - start)
    return best


def compare_on(t: np.ndarray, y: np.ndarray, repeat: int = 3, subset: int = 500, seed: int = 0) -> dict:
    """phasemod's spectrum against astropy LombScargle on one light curve, 0-50 c/d at 10x.

    For the survey benchmark, which hands in one of its own stars.  Returns
    seconds (best of ``repeat``) for ``amplitude_spectrum`` on 1 thread and
    astropy's default and 'fast' methods on the same grid, their ratios, the
    largest NUFFT error against the direct DFT on ``subset`` random grid
    frequencies (in units of the highest peak), and whether the three agree
    on the highest peak.
    """
    freq = frequency_grid(t, 0.0, 50.0, oversample=10)
    _, amp = amplitude_spectrum(t, y, 0.0, 50.0, oversample=10, nthreads=1)
    ls = LombScargle(t, y, fit_mean=False, center_data=True, normalization="psd")
    out = {"n_points": int(t.size), "n_frequencies": int(freq.size),
           "phasemod_s": best_time(lambda: amplitude_spectrum(t, y, 0.0, 50.0, nthreads=1), repeat),
           "astropy_default_s": best_time(lambda: ls.power(freq), repeat),
           "astropy_fast_s": best_time(lambda: ls.power(freq, method="fast"), repeat)}
    out["astropy_default_over_phasemod"] = out["astropy_default_s"] / out["phasemod_s"]
    out["astropy_fast_over_phasemod"] = out["astropy_fast_s"] / out["phasemod_s"]
    pick = np.random.default_rng(seed).choice(freq.size, subset, replace=False)
    out["nufft_max_error_over_peak"] = float(np.max(np.abs(amp[pick] - amplitude_at(t, y, freq[pick]))) / amp.max())
    out["highest_peak_agrees"] = bool(int(np.argmax(amp)) == int(np.argmax(ls.power(freq, method="fast")))
                                      == int(np.argmax(ls.power(freq))))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeat", type=int, default=5, help="timings are the best of this many runs")
    parser.add_argument(
        "--threads", type=int, default=os.cpu_count() or 1, help="threads for the multi-threaded run"
    )
    parser.add_argument("--subset", type=int, default=2000, help="frequencies for the direct-sum references")
    args = parser.parse_args()

    rng = target_rng(0, "bench_spectrum", "benchmark")
    t = kepler_like_times(rng)
    y = sum(a * np.cos(2 * np.pi * nu * t + rng.uniform(0, 2 * np.pi)) for nu, a in MODES)
    y = y + rng.normal(0.0, NOISE, t.size)
    freq = frequency_grid(t, 0.0, 50.0, oversample=10)
    print(
        f"{t.size} points over {t.max() - t.min():.1f} d, {freq.size} frequencies (0-50 c/d, 10x), "
        f"cpu_count={os.cpu_count()}"
    )

    rows = []  # (label, seconds, note)

    # --- this module
    _, amp = amplitude_spectrum(t, y, 0.0, 50.0, oversample=10)
    rows.append(
        (
            "phasemod amplitude_spectrum, 1 thread",
            best_time(lambda: amplitude_spectrum(t, y, 0.0, 50.0, nthreads=1), args.repeat),
            "",
        )
    )
    if args.threads > 1:
        rows.append(
            (
                f"phasemod amplitude_spectrum, {args.threads} threads",
                best_time(lambda: amplitude_spectrum(t, y, 0.0, 50.0, nthreads=args.threads), args.repeat),
                "",
            )
        )

    # --- astropy Lomb-Scargle on the same grid
    ls = LombScargle(t, y, fit_mean=False, center_data=True, normalization="psd")
    p_auto = ls.power(freq)
    rows.append(
        (
            "astropy LombScargle, default method",
            best_time(lambda: ls.power(freq), max(1, args.repeat // 2)),
            "auto -> 'fast' on a regular grid",
        )
    )
    p_fast = ls.power(freq, method="fast")
    rows.append(
        (
            "astropy LombScargle, method='fast'",
            best_time(lambda: ls.power(freq, method="fast"), max(1, args.repeat // 2)),
            "",
        )
    )

    # --- exact references on a random subset (plus the three peaks), extrapolated
    peaks = [int(np.argmax(np.where(np.abs(freq - nu) < 0.01, amp, 0))) for nu, _ in MODES]
    subset = np.unique(np.concatenate([rng.choice(freq.size, args.subset, replace=False), peaks]))
    start = time.perf_counter()
    a_direct = amplitude_at(t, y, freq[subset])
    t_direct = time.perf_counter() - start
    rows.append(
        (
            "phasemod dft (direct), extrapolated",
            t_direct * freq.size / subset.size,
            f"measured {t_direct:.2f} s on {subset.size} frequencies",
        )
    )
    start = time.perf_counter()
    p_exact = ls.power(freq[subset], method="cython")
    t_cython = time.perf_counter() - start
    rows.append(
        (
            "astropy LombScargle 'cython' (exact), extrapolated",
            t_cython * freq.size / subset.size,
            f"measured {t_cython:.2f} s on {subset.size} frequencies",
        )
    )

    t_ref = rows[0][1]
    print()
    print(f"{'method':52s} {'time [s]':>10s} {'/ phasemod 1 thr':>17s}  note")
    for label, sec, note in rows:
        print(f"{label:52s} {sec:10.4f} {sec / t_ref:17.1f}  {note}")

    # --- accuracy
    peak = amp.max()
    err_nufft = np.max(np.abs(amp[subset] - a_direct)) / peak

    def to_amp(power):
        # 'psd' power with unit weights is ~ N A^2 / 4 for a sinusoid of amplitude A
        return np.sqrt(4.0 * power / t.size)

    err_fast = np.max(np.abs(to_amp(p_fast[subset]) - to_amp(p_exact))) / to_amp(p_exact).max()
    err_ls_vs_dft = np.max(np.abs(to_amp(p_exact) - a_direct)) / peak
    print()
    print(f"max |NUFFT - direct DFT| / peak on {subset.size} frequencies: {err_nufft:.2e}")
    print(f"max |LS fast - LS exact| / peak (as amplitudes sqrt(4P/N)):    {err_fast:.2e}")
    print(
        f"max |LS exact amplitude - DFT amplitude| / peak:               {err_ls_vs_dft:.2e}"
        "  (different estimators, not an error)"
    )
    k_amp, k_ls, k_auto = int(np.argmax(amp)), int(np.argmax(p_fast)), int(np.argmax(p_auto))
    print(
        f"highest peak: phasemod {freq[k_amp]:.6f} c/d ({amp[k_amp]:.4f} mmag), "
        f"LS fast {freq[k_ls]:.6f} c/d ({to_amp(p_fast[k_ls]):.4f} mmag), LS default {freq[k_auto]:.6f} c/d; "
        f"{'agree' if k_amp == k_ls == k_auto else 'DIFFER'}"
    )
    for (nu, a), k in zip(MODES, peaks):
        print(
            f"  mode {nu:.4f} c/d, A = {a:.2f} mmag: peak at {freq[k]:.6f} c/d, "
            f"height {amp[k]:.4f} mmag (exact frequency: {amplitude_at(t, y, nu):.4f})"
        )

    # --- a time-delay curve: 147 points, 10-d segments, 0-0.05 c/d
    td_t = T_START + 5.0 + 10.0 * np.arange(147)
    td_y = 20.0 * np.sin(2 * np.pi * td_t / 300.0) + rng.normal(0, 3.0, td_t.size)
    sec = best_time(lambda: amplitude_spectrum(td_t, td_y, 0.0, 0.05, oversample=10), 20)
    n_td = frequency_grid(td_t, 0.0, 0.05, oversample=10).size
    print(f"\ntime-delay curve (147 points, {n_td} frequencies): {sec * 1e3:.2f} ms per spectrum")


if __name__ == "__main__":
    main()
