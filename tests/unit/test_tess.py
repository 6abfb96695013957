"""TESS ingest (phasemod.io.tess_fits), the TESS simulator sampling and the TESS FITS writers.

Files are written in the archive's layouts (SPOC 2-min / 20-s, TESS-SPOC and QLP FFI light curves)
and read back; the truth is the injected light curve, the BTJD definition (BJD - 2457000), the
quality bits set by hand, and (where installed) lightkurve reading the same files.
"""

import warnings

import numpy as np
import pandas as pd
import pytest
from astropy.io import fits

from phasemod.constants import BTJD_TO_CATALOGUE, DAY
from phasemod.io import IngestError, read_lightcurve
from phasemod.io.canonical import make_lightcurve
from phasemod.photometry.cadence import fastest_cadence, piece_cadences
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.photometry.frequencies import extract_frequencies
from phasemod.simulate.tess import simulate_tess_star
from phasemod.timedelays.hound import star_time_delays
from phasemod.timedelays.segments import make_segments
from phasemod.io.tess_fits import DEFAULT_TESS_BITMASK, TESS_NAMED_BITMASKS, read_tess_fits, sector_table
from phasemod.simulate.timestamps import (
    ffi_cadence_s,
    kepler_timestamps,
    parse_sectors,
    tess_noise_mmag,
    tess_nyquist,
    tess_sector_windows,
    tess_timestamps,
)
from phasemod.simulate.writers import tess_file_name, write_kepler_fits, write_tess_fits, write_text_lightcurve

TIC = 261136679
NU, AMP, PHASE = 21.37, 3.0, 0.7  # c/d, mmag, rad


def _star(sectors="14", cadence=120.0, seed=1, noise=0.3):
    """A TESS light curve: one pulsation mode of known frequency, amplitude and phase, plus noise."""
    t, sector, cad = tess_timestamps(sectors, cadence)
    rng = np.random.default_rng(seed)
    flux = AMP * np.cos(2 * np.pi * NU * (t - 58000.0) + PHASE) + rng.normal(0, noise, t.size)
    return make_lightcurve(t, flux, np.full(t.size, noise), -1, sector=sector, cadence=cad)


def _fit_mode(lc):
    """Least-squares amplitude and phase of the injected frequency."""
    x = 2 * np.pi * NU * (lc["time"].to_numpy() - 58000.0)
    design = np.column_stack([np.cos(x), -np.sin(x), np.ones_like(x)])
    (a, b, _), *_ = np.linalg.lstsq(design, lc["flux"].to_numpy(), rcond=None)
    return float(np.hypot(a, b)), float(np.arctan2(b, a))


# ---------------------------------------------------------------- the simulator's sampling


def test_sectors_cadences_and_gaps():
    assert parse_sectors("14-16;20") == (14, 15, 16, 20) and parse_sectors([3, 1, 3]) == (1, 3)
    assert [ffi_cadence_s(s) for s in (1, 26, 27, 55, 56, 90)] == [1800, 1800, 600, 600, 200, 200]
    assert tess_nyquist(120.0) == pytest.approx(360.0) and tess_nyquist(1800.0) == pytest.approx(24.0)
    t, sector, cad = tess_timestamps("14-15", 120.0)
    windows = tess_sector_windows("14-15")
    # sector 1 starts at BTJD 1325.29; sectors are 27.4 d
    assert windows[14][0] == pytest.approx(BTJD_TO_CATALOGUE + 1325.29 + 13 * 27.4)
    assert set(np.unique(sector)) == {14, 15} and np.all(cad == 120.0)
    step = np.diff(t) * DAY
    assert np.median(step) == pytest.approx(120.0, abs=1e-6)
    gaps = np.diff(t)[np.diff(t) > 0.5]
    assert len(gaps) == 3  # the mid-sector downlink of each sector, and the one between them
    assert np.all((gaps > 0.9) & (gaps < 1.1))
    dumps = np.diff(t)[(np.diff(t) > 0.004) & (np.diff(t) < 0.5)]
    assert 12 <= len(dumps) <= 16  # momentum dumps every 3.125 d (4 per 13.7-d orbit), ~10 min each
    # mixed cadences: 30-min FFIs in the primary mission, 10 min in the first extension
    t2, s2, c2 = tess_timestamps([26, 27], ffi_cadence_s)
    assert set(c2[s2 == 26]) == {1800.0} and set(c2[s2 == 27]) == {600.0}


def test_tess_noise_scales_with_magnitude_and_cadence():
    two_min = [tess_noise_mmag(m, 120.0) for m in (6, 8, 10, 12, 14)]
    assert np.all(np.diff(two_min) > 0)
    # photon-limited faint star: 15 times the exposure, sqrt(15) less noise
    assert tess_noise_mmag(14, 120.0) / tess_noise_mmag(14, 1800.0) == pytest.approx(np.sqrt(15), rel=0.05)
    assert 0.4 < tess_noise_mmag(10, 120.0) < 2.0  # ~1 ppt per 2 min at T = 10


# ---------------------------------------------------------------- ingest of the archive's layouts


@pytest.mark.parametrize("layout", ["spoc", "tess-spoc", "qlp"])
def test_write_and_read_each_layout(tmp_path, layout):
    lc = _star("14-15")
    n = len(lc)
    quality = np.zeros(n, dtype=int)
    quality[::97] = 32  # momentum dump: masked by default
    quality[5::97] = 1024  # cosmic ray in collateral data: kept by default
    quality[7::97] = 16384  # bad calibration: masked by lightkurve 2.5+'s default
    paths = write_tess_fits(lc, tmp_path, TIC, layout, quality=quality, tessmag=8.1)
    assert [p.name for p in paths] == [tess_file_name(TIC, s, layout, 120.0) for s in (14, 15)]
    back = read_lightcurve(tmp_path, min_span_days=0, clip_sigma=None)
    good = (quality & DEFAULT_TESS_BITMASK) == 0
    assert len(back) == good.sum() == n - len(quality[::97]) - len(quality[7::97])
    # times: BTJD + 2457000 - 2400000, to float64 precision
    np.testing.assert_allclose(back["time"], lc["time"].to_numpy()[good], atol=1e-9, rtol=0)
    # flux: each sector normalised to its own median (float32 in the file)
    for s in (14, 15):
        want = lc["flux"].to_numpy()[good & (lc["sector"].to_numpy() == s)]
        got = back.loc[back["sector"] == s, "flux"].to_numpy()
        np.testing.assert_allclose(got, want - 1e3 * (np.median(1 + want / 1e3) - 1), atol=2e-3)
    amp, phase = _fit_mode(back)
    assert amp == pytest.approx(AMP, rel=0.01) and phase == pytest.approx(PHASE, abs=0.01)
    assert set(back["sector"]) == {14, 15} and set(back["cadence"]) == {120.0} and set(back["quarter"]) == {-1}
    rec = back.attrs["provenance"]["inputs"][0]
    assert rec["product"] == layout and rec["tic_id"] == TIC and rec["sector"] == 14
    assert rec["cadence_s"] == 120.0 and rec["nyquist"] == pytest.approx(360.0) and rec["tessmag"] == 8.1
    assert set(rec["flagged_by_bit"]) == {"32", "16384"}  # the masked bits seen in sector 14
    assert back.attrs["provenance"]["dropped"]["quality_flag"] == (~good).sum()


def test_quality_bitmask_choices_and_flux_columns(tmp_path):
    lc = _star("14")
    quality = np.zeros(len(lc), dtype=int)
    quality[::50] = 1024
    (path,) = write_tess_fits(lc, tmp_path, TIC, "spoc", quality=quality, sap_trend=0.05)
    default = read_tess_fits(path)
    hard = read_tess_fits(path, quality_bitmask="hard")
    none = read_tess_fits(path, quality_bitmask="none")
    assert none.time.size == len(lc) and default.time.size == len(lc)
    assert hard.time.size == len(lc) - quality[::50].size
    assert TESS_NAMED_BITMASKS["hard"] & 1024
    sap = read_tess_fits(path, flux_column="sap")
    assert sap.record["flux_column"] == "SAP_FLUX"
    # the SAP trend (+-5 per cent across the sector) is there, and PDCSAP has none
    assert np.ptp(sap.flux - default.flux) == pytest.approx(100.0, rel=0.05)


def test_qlp_flux_columns_before_and_after_sector_56(tmp_path):
    for sector in (20, 60):
        lc = _star(str(sector), cadence=ffi_cadence_s(sector))
        (path,) = write_tess_fits(lc, tmp_path / str(sector), TIC, "qlp", sap_trend=0.02)
        with fits.open(path) as hdul:
            names = set(hdul["LIGHTCURVE"].columns.names)
            assert hdul[0].header["ORIGIN"] == "MIT/QLP"
        det = "DET_FLUX" if sector >= 56 else "KSPSAP_FLUX"
        assert {det, det + "_ERR", "SAP_FLUX", "QUALITY", "ORBITID"} <= names
        sap, ksp = read_tess_fits(path), read_tess_fits(path, qlp_flux_column="kspsap")
        assert sap.record["flux_column"] == "SAP_FLUX" and sap.record["flux_err_column"] == det + "_ERR"
        assert ksp.record["flux_column"] == det
        assert ksp.record["cadence_s"] == ffi_cadence_s(sector)
        assert np.ptp(sap.flux - ksp.flux) == pytest.approx(40.0, rel=0.05)


def test_20s_and_ffi_sectors_stitched_one_file_per_sector(tmp_path):
    """A star with 20-s data in one sector, 2-min and QLP in another, FFIs only in a third."""
    fast = _star("40", cadence=20.0)
    two = _star("41", cadence=120.0)
    ffi41 = _star("41", cadence=600.0)
    ffi42 = _star("42", cadence=600.0)
    (p_fast,) = write_tess_fits(fast, tmp_path, TIC, "spoc")
    assert p_fast.name.endswith("-a_fast-lc.fits")
    write_tess_fits(two, tmp_path, TIC, "spoc")
    (p_q41,) = write_tess_fits(ffi41, tmp_path, TIC, "qlp")
    write_tess_fits(ffi42, tmp_path, TIC, "tess-spoc")
    back = read_lightcurve(tmp_path, min_span_days=0, clip_sigma=None)
    table = sector_table(back).set_index("sector")
    assert list(table.index) == [40, 41, 42]
    assert table["cadence_s"].to_dict() == {40: 20.0, 41: 120.0, 42: 600.0}
    assert table["nyquist"].to_dict() == pytest.approx({40: 2160.0, 41: 360.0, 42: 72.0})
    ignored = back.attrs["provenance"]["ignored"]
    assert [i["name"] for i in ignored] == [p_q41.name] and "shortest cadence" in ignored[0]["reason"]
    assert table.loc[41, "n_points"] == len(two)
    amp, phase = _fit_mode(back)
    assert amp == pytest.approx(AMP, rel=0.01) and phase == pytest.approx(PHASE, abs=0.01)


def test_kepler_and_tess_files_together(tmp_path):
    """One star's Kepler quarter and TESS sector: one time axis (BJD - 2400000), sector -1 for Kepler."""
    tk, qk = kepler_timestamps([5])
    kep = make_lightcurve(tk, AMP * np.cos(2 * np.pi * NU * (tk - 58000.0) + PHASE), np.full(tk.size, 0.1), qk)
    write_kepler_fits(kep, tmp_path, 9651065)
    write_tess_fits(_star("40"), tmp_path, TIC, "spoc")
    back = read_lightcurve(tmp_path, clip_sigma=None)
    kepler = back["sector"] == -1
    assert set(back.loc[kepler, "quarter"]) == {5} and set(back.loc[~kepler, "sector"]) == {40}
    assert back.loc[kepler, "cadence"].median() == pytest.approx(1765.4629, abs=0.01)
    assert back["time"].iloc[-1] - back["time"].iloc[0] > 3000  # a decade between the missions
    amp, phase = _fit_mode(back)
    assert amp == pytest.approx(AMP, rel=0.01) and phase == pytest.approx(PHASE, abs=0.01)


def test_hand_made_file_time_reference(tmp_path):
    """An independently built SPOC-like file: TIME + BJDREFI + BJDREFF is BJD; a non-BTJD reference is refused."""
    btjd = 1700.0 + np.arange(200) * 120.0 / DAY
    cols = [fits.Column("TIME", "D", array=btjd), fits.Column("PDCSAP_FLUX", "E", array=np.full(200, 5e4)),
            fits.Column("PDCSAP_FLUX_ERR", "E", array=np.full(200, 10.0)),
            fits.Column("QUALITY", "J", array=np.zeros(200, dtype="int32"))]

    def write(name, bjdrefi, bjdreff):
        table = fits.BinTableHDU.from_columns(cols, name="LIGHTCURVE")
        table.header["BJDREFI"], table.header["BJDREFF"], table.header["TIMEDEL"] = bjdrefi, bjdreff, 120 / DAY
        primary = fits.PrimaryHDU()
        primary.header["TELESCOP"], primary.header["SECTOR"], primary.header["TICID"] = "TESS", 17, 42
        path = tmp_path / name
        fits.HDUList([primary, table]).writeto(path)
        return path

    got = read_tess_fits(write("a_lc.fits", 2457000, 0.25))
    np.testing.assert_allclose(got.time, btjd + 2457000.25 - 2400000.0, atol=1e-9, rtol=0)
    assert np.allclose(got.flux, 0.0) and np.allclose(got.flux_err, 1e3 * 10 / 5e4)
    with pytest.raises(IngestError, match="BJDREFI = 2454833, not 2457000"):
        read_tess_fits(write("b_lc.fits", 2454833, 0.0))


def test_bad_tess_files(tmp_path):
    lc = _star("14")
    (path,) = write_tess_fits(lc, tmp_path, TIC, "spoc", quality=np.full(len(lc), 128))
    with pytest.raises(IngestError, match="every one of the .* cadences is flagged"):
        read_tess_fits(path)
    (path,) = write_tess_fits(lc, tmp_path / "flip", TIC, "spoc")
    raw = bytearray(path.read_bytes())
    raw[len(raw) - 2880 + 100] ^= 0xFF  # a data byte of the last HDU: still FITS, only the checksum can tell
    path.write_bytes(bytes(raw))
    with pytest.raises(IngestError, match="checksum|corrupt"):
        read_tess_fits(path)


def test_lightkurve_reads_the_written_files_the_same(tmp_path):
    """An independent reader (lightkurve) sees the same times, quality mask and author in our files."""
    lk = pytest.importorskip("lightkurve")
    assert int(lk.utils.TessQualityFlags.DEFAULT_BITMASK) == DEFAULT_TESS_BITMASK
    lc = _star("14")
    quality = np.zeros(len(lc), dtype=int)
    quality[::40], quality[3::40], quality[9::40] = 32, 1024, 512
    for layout, author in (("spoc", "SPOC"), ("tess-spoc", "TESS-SPOC"), ("qlp", "QLP")):
        (path,) = write_tess_fits(lc, tmp_path / layout, TIC, layout, quality=quality)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            theirs = lk.read(path)
        ours = read_tess_fits(path)
        assert theirs.meta["AUTHOR"] == author
        np.testing.assert_allclose(theirs.time.value + 57000.0, ours.time, atol=1e-9, rtol=0)
        flux = np.asarray(theirs.flux.value, dtype=float)
        np.testing.assert_allclose(1e3 * (flux / np.median(flux) - 1), ours.flux, atol=1e-3)


# ---------------------------------------------------------------- text tables: BTJD is never guessed


def test_text_btjd_never_guessed_and_bkjd_only_where_it_cannot_be_btjd(tmp_path):
    lc = _star("5")  # BTJD ~1435-1462, inside Kepler's BKJD range (Q15)
    path = tmp_path / "tess.txt"
    write_text_lightcurve(lc, path, time_format="btjd", flux_type="mmag", header=False)
    with pytest.raises(IngestError, match="could be Kepler BKJD .* or TESS BTJD"):
        read_lightcurve(path, min_span_days=0)
    back = read_lightcurve(path, time_format="btjd", min_span_days=0, clip_sigma=None)
    np.testing.assert_allclose(back["time"], lc["time"], atol=1e-9)
    named = tmp_path / "named.txt"
    write_text_lightcurve(lc, named, time_format="btjd", flux_type="mmag", header=True)
    rec = read_lightcurve(named, min_span_days=0).attrs["provenance"]["inputs"][0]
    assert rec["time_format"] == "btjd" and "header" in rec["time_format_reason"]
    # a Kepler table starting before BTJD 1325 is still detected as BKJD
    t = 54833.0 + 300.0 + np.arange(500) * 0.0204
    kep = make_lightcurve(t, np.cos(2 * np.pi * NU * t), np.full(t.size, 0.1), -1)
    write_text_lightcurve(kep, tmp_path / "kep.txt", time_format="bkjd", flux_type="mmag", header=False)
    rec = read_lightcurve(tmp_path / "kep.txt", min_span_days=0).attrs["provenance"]["inputs"][0]
    assert rec["time_format"] == "bkjd" and rec["time_format_reason"] == "detected from the values"
    assert isinstance(back, pd.DataFrame)


# ---------------------------------------------------------------- the hound's cadence handling (issue 17, item 3)


def test_each_cadence_filtered_on_its_own_grid_and_its_own_nyquist():
    """2-min data filter cleanly; a 30-c/d mode is found at 30 c/d where a 2-min sector breaks the FFI alias,
    and flagged ambiguous (alias 48 - 30 = 18 c/d) in 30-min FFIs alone."""
    rng = np.random.default_rng(2)
    found, segments = {}, {}
    for label, cad in (("mixed", lambda s: 120.0 if s == 14 else 1800.0), ("ffi", 1800.0), ("2min", 120.0)):
        t, sector, _ = tess_timestamps("14-17", cad)
        slow = 3 * np.sin(2 * np.pi * 0.4 * t)
        flux = 2.0 * np.cos(2 * np.pi * 30.0 * t + 0.3) + 1.5 * np.cos(2 * np.pi * 13.7 * t) + slow
        flux += rng.normal(0, 0.5, t.size)
        hp = highpass_lightcurve(t, flux)
        assert np.isfinite(hp).all()
        residual = hp - 2.0 * np.cos(2 * np.pi * 30.0 * t + 0.3) - 1.5 * np.cos(2 * np.pi * 13.7 * t)
        assert np.std(residual) < 0.6  # the 0.4-c/d signal (3 mmag) is gone, the modes are kept
        modes = extract_frequencies(t, hp, max_modes=4)
        found[label] = modes.iloc[0]
        steps = {round(c * DAY) for c in piece_cadences(t)}
        assert steps == ({120, 1800} if label == "mixed" else {int(cad) if not callable(cad) else 0})
        # segment coverage is counted on each segment's own grid: the same segments at every cadence
        segments[label] = len(make_segments(t, 4.0, 0.5))
        if label == "mixed":  # one cadence for all (2 min) would throw the FFI sectors' segments away
            two_min_grid = make_segments(t, 4.0, 0.5, cadence=120.0 / DAY)
            assert {sector[s.first] for s in two_min_grid} == {14}
    assert fastest_cadence(tess_timestamps("14-17", lambda s: 120.0 if s == 14 else 1800.0)[0]) * DAY == \
        pytest.approx(120.0)
    for label in found:
        assert found[label]["frequency"] == pytest.approx(30.0, abs=1e-3)
    assert found["ffi"]["alias_ambiguous"] and not found["mixed"]["alias_ambiguous"]
    assert not found["2min"]["alias_ambiguous"]
    assert segments["mixed"] == segments["ffi"] == segments["2min"] >= 24


def test_two_sectors_get_shorter_segments_and_the_injected_delays():
    """A 2-sector TESS binary: 10-d segments give 5, so the segments are halved until there are enough,
    and the delays follow the injected orbit."""
    orbit = dict(porb=10.0, asini=150.0, e=0.1, varpi=1.0, phi_p=0.3)
    lc, truth = simulate_tess_star({**orbit, "n_modes": 6, "noise_mmag": 0.3}, "40-41", 600.0, seed=2, target="s2")
    modes, delays, info = star_time_delays(lc["time"], lc["flux"])
    mean = delays[delays["mode"] == "mean"]
    assert info["segment_length"] < 10.0 and info["segment_reason"].startswith("short")
    assert len(mean) >= 10
    # the injected delay averaged over each segment, against the measured one (zero points removed)
    tau = truth["tau1"]
    t = lc["time"].to_numpy()
    want = np.array([tau[(t >= a) & (t < b)].mean() for a, b in zip(mean["segment_start"], mean["segment_end"])])
    got = mean["tau"].to_numpy()
    slope = np.polyfit(want - want.mean(), got - got.mean(), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.15)
