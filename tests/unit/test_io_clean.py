"""Cleaning: outliers on top of large pulsations, duplicate stamps, counted provenance."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from phasemod.io import read_lightcurve, sha256_file
from phasemod.io.checksums import read_sha256sums, verify_sha256sums
from phasemod.io.clean import clip_outliers, sort_unique
from phasemod.io.quarters import KEPLER_QUARTERS_BKJD, quarter_of
from phasemod.io.canonical import make_lightcurve
from phasemod.seeding import target_rng
from phasemod.simulate.writers import write_text_lightcurve

CADENCE = 1765.4629 / 86400.0
# The nine modes of KIC 9651065 (frequency [c/d], amplitude [mmag]), rounded.
MODES = [(19.4777, 1.928), (21.7121, 0.850), (30.8019, 0.699), (17.6994, 0.609), (22.6943, 0.543),
         (24.4564, 0.424), (16.2685, 0.352), (13.6234, 0.299), (36.1464, 0.282)]


def pulsator(quarters=(2, 3), noise=0.05, seed=0, scale=1.0):
    rng = target_rng(seed, "clean-test", "lightcurve")
    t = []
    for q in quarters:
        start, end = KEPLER_QUARTERS_BKJD[q]
        t.append(54833.0 + start + CADENCE * np.arange(int((end - start) / CADENCE)))
    t = np.concatenate(t)
    phases = rng.uniform(0, 2 * np.pi, len(MODES))
    flux = sum(scale * a * np.cos(2 * np.pi * f * t + p) for (f, a), p in zip(MODES, phases))
    return t, flux + rng.normal(0, noise, t.size), rng


def test_injected_outliers_removed_pulsation_kept(tmp_path):
    t, flux, rng = pulsator()
    idx = np.sort(rng.choice(t.size, 40, replace=False))
    # Spikes of 16-40 mmag: beyond 5 robust sigma (8.7 mmag) plus the largest pulsation
    # excursion (6.4 mmag), so each must be caught wherever it falls in the beating.
    flux[idx] += rng.choice([-1, 1], 40) * rng.uniform(16, 40, 40)
    trend = 15.0 * ((t - t.mean()) / np.ptp(t)) ** 2  # a slow 4-mmag bow PDC left behind
    lc = make_lightcurve(t, flux + trend, np.full(t.size, 0.05), quarter_of(t))
    path = write_text_lightcurve(lc, tmp_path / "lc.txt")
    back = read_lightcurve(path)
    prov = back.attrs["provenance"]
    assert prov["dropped"]["outlier"] == 40
    np.testing.assert_array_equal(np.setdiff1d(t, back["time"]), t[idx])
    assert prov["n_points"] + sum(prov["dropped"].values()) == prov["n_input_rows"] == t.size


@pytest.mark.parametrize("scale", [1.0, 10.0, 40.0])
def test_no_clipping_of_clean_pulsations(scale):
    """Up to 40x the KIC 9651065 amplitudes (77 mmag main mode): nothing clipped."""
    t, flux, _ = pulsator(quarters=(4,), scale=scale)
    keep = clip_outliers(t, flux, np.zeros(t.size), sigma=5.0, window_days=1.0)
    assert keep.all()
    single = 300.0 * np.cos(2 * np.pi * 10.3 * t) + 50 * np.cos(2 * np.pi * 20.6 * t)  # HADS-like
    assert clip_outliers(t, single, np.zeros(t.size)).all()


def test_sort_unique_keeps_first():
    t = np.array([3.0, 1.0, 2.0, 1.0, 2.0 + 1e-8, 5.0])
    index, n_dup = sort_unique(t, tolerance=1e-6)
    assert n_dup == 2
    np.testing.assert_array_equal(index, [1, 2, 0, 5])


def test_duplicates_across_files_counted(tmp_path):
    t, flux, _ = pulsator(quarters=(2,))
    lc = make_lightcurve(t, flux, np.full(t.size, 0.05), 2)
    a = write_text_lightcurve(lc, tmp_path / "a.txt", "bkjd", "flux")
    b = write_text_lightcurve(lc.iloc[:1000], tmp_path / "b.txt", "bjd", "mag")
    back = read_lightcurve(f"{a};{b}", clip_sigma=None)
    prov = back.attrs["provenance"]
    assert prov["dropped"]["duplicate_time"] == 1000
    assert len(back) == t.size
    assert [r["name"] for r in prov["inputs"]] == ["a.txt", "b.txt"]


def test_unsorted_text_is_sorted_with_a_note(tmp_path):
    t, flux, rng = pulsator(quarters=(2,))
    order = rng.permutation(t.size)
    text = "".join(f"{t[i]:.9f} {flux[i]:.9f}\n" for i in order)
    (tmp_path / "shuffled.txt").write_text(text)
    back = read_lightcurve(tmp_path / "shuffled.txt", flux_type="mmag", clip_sigma=None)
    np.testing.assert_allclose(back["time"], t, atol=1e-9)
    np.testing.assert_allclose(back["flux"], flux - np.median(flux), atol=2e-9)
    assert any("sorted" in n for n in back.attrs["provenance"]["notes"])


def test_sha256_matches_hashlib(tmp_path):
    data = bytes(range(256)) * 9000  # > 1 MiB block
    (tmp_path / "f.bin").write_bytes(data)
    assert sha256_file(tmp_path / "f.bin") == hashlib.sha256(data).hexdigest()
    (tmp_path / "SHA256SUMS").write_text(f"{hashlib.sha256(data).hexdigest()}  f.bin\n{'0' * 64}  g.bin\n")
    assert read_sha256sums(tmp_path / "SHA256SUMS")["f.bin"] == hashlib.sha256(data).hexdigest()
    assert verify_sha256sums(tmp_path / "SHA256SUMS") == {"f.bin": True, "g.bin": False}
