"""Kepler FITS reader: quality flags, per-quarter normalisation, cadences, paths, errors."""

from __future__ import annotations

import gzip
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from astropy.io import fits

from phasemod.io import DEFAULT_QUALITY_BITMASK, IngestError, read_lightcurve
from phasemod.io.quarters import KEPLER_QUARTERS_BKJD
from phasemod.io.canonical import make_lightcurve
from phasemod.simulate.writers import write_kepler_fits
from phasemod.survey.stages import ingest_batch

EXAMPLES = Path(__file__).resolve().parents[2] / "data" / "examples"

CADENCE = 1765.4629 / 86400.0


def star(quarters=(2, 3), seed=1):
    rng = np.random.default_rng(seed)
    times, qs = [], []
    for q in quarters:
        start, end = KEPLER_QUARTERS_BKJD[q]
        t = 54833.0 + start + CADENCE * np.arange(int((end - start) / CADENCE) + 1)
        times.append(t)
        qs.append(np.full(t.size, q))
    t = np.concatenate(times)
    flux = 1.9 * np.cos(2 * np.pi * 19.4777 * t) + rng.normal(0, 0.05, t.size)
    return make_lightcurve(t, flux, np.full(t.size, 0.05), np.concatenate(qs))


def test_default_bitmask_value_and_exact_drops(tmp_path):
    assert DEFAULT_QUALITY_BITMASK == 121199
    lc = star(quarters=(2,))
    quality = np.zeros(len(lc), dtype=int)
    masked = {1: [10, 11], 32: [100], 2048: [200, 201, 202], 65536: [300], 64: [400]}
    kept = {16: [500], 128: [600, 601], 1024: [700], 131072: [800]}
    for bit, rows in {**masked, **kept}.items():
        quality[rows] |= bit
    [path] = write_kepler_fits(lc, tmp_path, 5, quality=quality)
    back = read_lightcurve(path, clip_sigma=None)
    prov = back.attrs["provenance"]
    n_masked = sum(len(r) for r in masked.values())
    assert prov["dropped"]["quality_flag"] == n_masked
    dropped_times = np.setdiff1d(lc["time"], back["time"])
    want = lc["time"].to_numpy()[sorted(r for rows in masked.values() for r in rows)]
    np.testing.assert_array_equal(dropped_times, want)
    assert prov["inputs"][0]["flagged_by_bit"] == {str(b): len(r) for b, r in sorted(masked.items())}
    assert len(read_lightcurve(path, quality_bitmask=0, clip_sigma=None)) == len(lc)
    assert len(read_lightcurve(path, quality_bitmask="121199", clip_sigma=None)) == len(back)
    with pytest.raises(IngestError, match="quality_bitmask 'strict'"):
        read_lightcurve(path, quality_bitmask="strict")
    assert len(read_lightcurve(path, quality_bitmask="all", clip_sigma=None)) == (
        len(lc) - n_masked - sum(len(r) for r in kept.values()))


def test_each_quarter_normalised_separately(tmp_path):
    """Two quarters at very different flux levels (aperture changes) come out on one zero point."""
    lc = star()
    q2 = lc[lc.quarter == 2].reset_index(drop=True)
    q3 = lc[lc.quarter == 3].reset_index(drop=True)
    write_kepler_fits(q2, tmp_path, 9, flux_level=1.0e5)
    write_kepler_fits(q3, tmp_path, 9, flux_level=3.7e4)
    back = read_lightcurve(tmp_path, clip_sigma=None)
    for q, part in ((2, q2), (3, q3)):
        got = back.loc[back.quarter == q, "flux"].to_numpy()
        f = 1 + 1e-3 * part["flux"].to_numpy()
        np.testing.assert_allclose(got, 1e3 * (f / np.median(f) - 1), atol=2e-4)
        assert abs(np.median(got)) < 1e-3


def test_short_cadence_beside_long_is_ignored(tmp_path):
    lc = star()
    llc = write_kepler_fits(lc, tmp_path, 11)
    [slc] = write_kepler_fits(lc[lc.quarter == 2], tmp_path, 11, cadence="short")
    renamed = tmp_path / llc[1].name.replace("_llc", "_slc")  # long-cadence header, short name
    shutil.copyfile(llc[1], renamed)
    back = read_lightcurve(tmp_path, clip_sigma=None)
    assert len(back) == len(lc)
    ignored = back.attrs["provenance"]["ignored"]
    assert sorted(i["name"] for i in ignored) == sorted([slc.name, renamed.name])
    assert all("short-cadence file ignored" in i["reason"] for i in ignored)
    glob_back = read_lightcurve(str(tmp_path / "*.fits"), clip_sigma=None)
    assert len(glob_back) == len(lc) and len(glob_back.attrs["provenance"]["ignored"]) == 2
    with pytest.raises(IngestError, match="mixed cadences"):
        read_lightcurve(f"{llc[0]};{slc}")
    with pytest.raises(IngestError, match=r"short-cadence file\(s\).*cadence='short'"):
        read_lightcurve(slc)
    assert len(read_lightcurve(slc, cadence="short", clip_sigma=None)) == (lc.quarter == 2).sum()
    # short-cadence data under a long-cadence name: caught from the header when read
    (tmp_path / "misnamed").mkdir()
    hidden = tmp_path / "misnamed" / "kplr000000011-2009350155506_llc.fits"
    shutil.copyfile(slc, hidden)
    shutil.copyfile(llc[1], tmp_path / "misnamed" / llc[1].name.replace("2009350155506", "2009259160929"))
    with pytest.raises(IngestError, match="short-cadence data, but cadence='long'"):
        read_lightcurve(hidden)
    mixed = read_lightcurve(tmp_path / "misnamed", clip_sigma=None, min_span_days=0)
    assert [i["name"] for i in mixed.attrs["provenance"]["ignored"]] == [hidden.name]


def test_paths_list_glob_folder_agree_and_provenance(tmp_path):
    lc = star()
    paths = write_kepler_fits(lc, tmp_path, 12, flag_fraction=0.02, nan_fraction=0.01)
    a = read_lightcurve(tmp_path)
    b = read_lightcurve(";".join(str(p) for p in paths))
    c = read_lightcurve(str(tmp_path / "kplr*_llc.fits"))
    d = read_lightcurve([paths[1], paths[0]])
    for other in (b, c, d):
        np.testing.assert_array_equal(a["time"], other["time"])
        np.testing.assert_array_equal(a["flux"], other["flux"])
    prov = a.attrs["provenance"]
    assert json.loads(json.dumps(prov)) == prov  # JSON-serialisable as it stands
    assert prov["n_input_rows"] == len(lc)
    assert prov["n_points"] + sum(prov["dropped"].values()) == prov["n_input_rows"]
    for rec, path in zip(prov["inputs"], paths):
        assert rec["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
        assert rec["name"] == path.name and rec["layout"] == "modern"


def test_gzipped_files_read_like_plain_ones(tmp_path):
    lc = star()
    paths = write_kepler_fits(lc, tmp_path / "plain", 17)
    (tmp_path / "gz").mkdir()
    for p in paths:
        (tmp_path / "gz" / (p.name + ".gz")).write_bytes(gzip.compress(p.read_bytes()))
    a, b = read_lightcurve(tmp_path / "plain"), read_lightcurve(tmp_path / "gz")
    np.testing.assert_array_equal(a["flux"], b["flux"])
    cut = tmp_path / "gz" / (paths[0].name + ".gz")
    cut.write_bytes(cut.read_bytes()[:3000])
    with pytest.raises(IngestError, match="gzip file is truncated or corrupt"):
        read_lightcurve(cut)


def test_duplicate_quarter_is_an_error(tmp_path):
    lc = star(quarters=(2,))
    [a] = write_kepler_fits(lc, tmp_path / "one", 13)
    [b] = write_kepler_fits(lc, tmp_path / "two", 13)
    with pytest.raises(IngestError, match="quarter 2 appears in two FITS files"):
        read_lightcurve([a, b])


def test_span_too_short(tmp_path):
    [path] = write_kepler_fits(star(quarters=(1,)), tmp_path, 14)  # Q1 is 33.5 d long
    with pytest.raises(IngestError, match=r"_llc\.fits: time span 33\.\d+ d is shorter than the minimum 50"):
        read_lightcurve(path)
    assert len(read_lightcurve(path, min_span_days=30)) > 1500


# --------------------------------------------------------------------- errors


def _one_file(tmp_path, **kw):
    return write_kepler_fits(star(quarters=(2,)), tmp_path, 15, **kw)[0]


def test_missing_and_empty(tmp_path):
    with pytest.raises(IngestError, match=r"kplr000000001-x_llc\.fits: file not found"):
        read_lightcurve(tmp_path / "kplr000000001-x_llc.fits")
    (tmp_path / "empty_llc.fits").write_bytes(b"")
    with pytest.raises(IngestError, match="empty_llc.fits: empty file"):
        read_lightcurve(tmp_path / "empty_llc.fits")
    (tmp_path / "nothing").mkdir()
    with pytest.raises(IngestError, match="nothing: no FITS light-curve files"):
        read_lightcurve(tmp_path / "nothing")
    with pytest.raises(IngestError, match="no files match"):
        read_lightcurve(str(tmp_path / "*.nope"))


def test_truncated_and_corrupt(tmp_path):
    path = _one_file(tmp_path)
    raw = path.read_bytes()
    for cut in (len(raw) - 100, 5000, 1000):
        bad = tmp_path / f"cut{cut}_llc.fits"
        bad.write_bytes(raw[:cut])
        with pytest.raises(IngestError, match=rf"cut{cut}_llc\.fits: FITS file is truncated or corrupt"):
            read_lightcurve(bad)
    flipped = bytearray(raw)
    flipped[len(raw) - 3000] ^= 0x40  # inside the table data
    bad = tmp_path / "flip_llc.fits"
    bad.write_bytes(bytes(flipped))
    with pytest.raises(IngestError, match=r"flip_llc\.fits: FITS file is corrupt \(checksum"):
        read_lightcurve(bad)
    junk = tmp_path / "junk_llc.fits"
    junk.write_bytes(b"this is not FITS\n" * 200)
    with pytest.raises(IngestError, match=r"junk_llc\.fits: not a FITS file"):
        read_lightcurve(junk)


def test_wrong_columns_and_layout(tmp_path):
    t = np.linspace(200.0, 260.0, 100)
    cols = [fits.Column("TIME", "D", array=t), fits.Column("SAP_QUALITY", "J", array=np.zeros(100, "int32"))]
    fits.HDUList([fits.PrimaryHDU(), fits.BinTableHDU.from_columns(cols, name="LIGHTCURVE")]).writeto(
        tmp_path / "nopdc_llc.fits")
    with pytest.raises(IngestError, match=r"nopdc_llc\.fits: wrong columns.*missing \['PDCSAP_FLUX'\]"):
        read_lightcurve(tmp_path / "nopdc_llc.fits")
    other = [fits.Column("WAVELENGTH", "D", array=t)]
    fits.HDUList([fits.PrimaryHDU(), fits.BinTableHDU.from_columns(other, name="SPECTRUM")]).writeto(
        tmp_path / "spec.fits")
    with pytest.raises(IngestError, match=r"spec\.fits: not a Kepler light-curve layout.*SPECTRUM"):
        read_lightcurve(tmp_path / "spec.fits")


def test_all_flagged_and_all_nan(tmp_path):
    lc = star(quarters=(2,))
    [flagged] = write_kepler_fits(lc, tmp_path / "f", 16, quality=np.full(len(lc), 8))
    with pytest.raises(IngestError, match=r"every one of the \d+ cadences is flagged"):
        read_lightcurve(flagged)
    [nan] = write_kepler_fits(lc, tmp_path / "n", 16, nan_fraction=1.0)
    with pytest.raises(IngestError, match=r"all \d+ unflagged cadences have NaN time or PDCSAP_FLUX"):
        read_lightcurve(nan)


def test_time_going_backwards_is_an_error(tmp_path):
    path = _one_file(tmp_path, checksum=False)
    with fits.open(path, mode="update") as hdul:
        time = hdul[1].data["TIME"]
        time[1000], time[1001] = time[1001], time[1000]
    with pytest.raises(IngestError, match=r"time stamps are not increasing: row 1002"):
        read_lightcurve(path)


def test_header_kic_ra_dec_kepmag_reach_the_star_table(tmp_path):
    write_kepler_fits(star(), tmp_path / "a", kic=757076, ra=291.03872, dec=36.59813, kepmag=11.372)
    write_kepler_fits(star(), tmp_path / "b", kic=9651065)  # no RA_OBJ, DEC_OBJ, KEPMAG in its headers
    lc = read_lightcurve(tmp_path / "a")
    for record in lc.attrs["provenance"]["inputs"]:
        assert (record["kepler_id"], record["ra_obj"], record["dec_obj"], record["kepmag"]) == (
            757076, 291.03872, 36.59813, 11.372)
    assert read_lightcurve(tmp_path / "b").attrs["provenance"]["inputs"][0]["ra_obj"] is None
    targets = pd.DataFrame({"target": ["a", "b", "sim"], "source": ["file", "file", "simulate"],
                            "path": [str(tmp_path / "a"), str(tmp_path / "b"), ""]})
    _, _, stars, status = ingest_batch(targets, {"seed": 1})
    assert list(status["status"]) == ["ok"] * 3
    assert list(stars["target"]) == ["a", "b", "sim"]
    assert stars["kic"].tolist()[:2] == [757076, 9651065] and pd.isna(stars["kic"].iloc[2])
    assert np.allclose(stars.loc[0, ["ra", "dec", "kepmag"]].astype(float), [291.03872, 36.59813, 11.372])
    assert stars.loc[1:, ["ra", "dec", "kepmag"]].isna().all().all()  # NaN, never an error


def test_legacy_file_without_the_star_keys_is_no_error():
    lc = read_lightcurve(EXAMPLES / "kplr000757076-2009166043257_llc.fits", min_span_days=10)
    record = lc.attrs["provenance"]["inputs"][0]
    for key in ("ra_obj", "dec_obj", "kepmag"):
        value = record[key]
        assert value is None or np.isfinite(value)
