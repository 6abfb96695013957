"""Writers to the input formats: Kepler FITS (checked with astropy), text and Parquet."""

from __future__ import annotations

import json
import re

import numpy as np
import pyarrow.parquet as pq
import pytest
from astropy.io import fits

from phasemod.io import IngestError, read_lightcurve
from phasemod.io.quarters import KEPLER_QUARTERS_BKJD
from phasemod.io.canonical import make_lightcurve
from phasemod.simulate.writers import (
    ARCHIVE_TIMESTAMPS,
    write_kepler_fits,
    write_lightcurve_parquet,
    write_text_lightcurve,
)

CADENCE = 1765.4629 / 86400.0  # Kepler long cadence [d]


def star(quarters=(2, 3), n=None, seed=1, noise=0.05):
    """A delta Scuti-like light curve on the long-cadence grid of the given quarters."""
    rng = np.random.default_rng(seed)
    times, qs = [], []
    for q in quarters:
        start, end = KEPLER_QUARTERS_BKJD[q]
        t = 54833.0 + start + CADENCE * np.arange(int((end - start) / CADENCE) + 1)
        t = t[:n] if n else t
        times.append(t)
        qs.append(np.full(t.size, q))
    t = np.concatenate(times)
    flux = 1.9 * np.cos(2 * np.pi * 19.4777 * t + 0.3) + 0.85 * np.cos(2 * np.pi * 21.7121 * t - 1.0)
    flux += rng.normal(0, noise, t.size)
    return make_lightcurve(t, flux, np.full(t.size, noise), np.concatenate(qs))


def expected_after_normalising(lc):
    """Fluxes that the reader must return: 1e3 (F / median F - 1) per quarter, F = 1 + flux/1000."""
    out = np.empty(len(lc))
    for q in np.unique(lc["quarter"]):
        sel = (lc["quarter"] == q).to_numpy()
        f = 1 + 1e-3 * lc["flux"].to_numpy()[sel]
        out[sel] = 1e3 * (f / np.median(f) - 1)
    return out


def test_fits_headers_and_columns(tmp_path):
    lc = star()
    paths = write_kepler_fits(lc, tmp_path, 9651065, flux_level=2e5)
    assert [p.name for p in paths] == [
        f"kplr009651065-{ARCHIVE_TIMESTAMPS[2]}_llc.fits",
        f"kplr009651065-{ARCHIVE_TIMESTAMPS[3]}_llc.fits",
    ]
    for path, q in zip(paths, (2, 3)):
        assert re.fullmatch(r"kplr\d{9}-\d{13}_llc\.fits", path.name)
        stamp = path.name[14:27]
        assert 2009 <= int(stamp[:4]) <= 2013 and 1 <= int(stamp[4:7]) <= 366
        with fits.open(path, checksum=True) as hdul:
            h0, h1 = hdul[0].header, hdul["LIGHTCURVE"].header
            assert isinstance(hdul["LIGHTCURVE"], fits.BinTableHDU)
            assert h0["KEPLERID"] == 9651065 and h0["QUARTER"] == q
            assert h0["OBJECT"] == "KIC 9651065" and h0["TELESCOP"] == "Kepler"
            assert h1["BJDREFI"] == 2454833 and h1["BJDREFF"] == 0.0
            assert h1["TIMEUNIT"] == "d" and h1["TIMESYS"] == "TDB" and h1["OBSMODE"] == "long cadence"
            data = hdul["LIGHTCURVE"].data
            for name in ("TIME", "PDCSAP_FLUX", "PDCSAP_FLUX_ERR", "SAP_FLUX", "SAP_FLUX_ERR",
                         "SAP_QUALITY", "CADENCENO"):
                assert name in data.columns.names
            assert data["TIME"].dtype.kind == "f" and data["TIME"].dtype.itemsize == 8
            assert data["PDCSAP_FLUX"].dtype.itemsize == 4 and data["SAP_QUALITY"].dtype.kind == "i"
            sel = (lc["quarter"] == q).to_numpy()
            # TIME is BKJD = BJD - 2454833 = (BJD - 2400000) - 54833
            np.testing.assert_allclose(data["TIME"], lc["time"].to_numpy()[sel] - 54833.0, atol=1e-9, rtol=0)
            np.testing.assert_allclose(h1["TSTART"], data["TIME"].min())
            # flux in e-/s = flux_level (1 + mmag / 1000), float32
            np.testing.assert_allclose(
                data["PDCSAP_FLUX"], 2e5 * (1 + 1e-3 * lc["flux"].to_numpy()[sel]), rtol=1e-7
            )
            np.testing.assert_allclose(data["PDCSAP_FLUX_ERR"], 2e5 * 1e-3 * 0.05, rtol=1e-6)
            assert np.all(np.diff(data["CADENCENO"]) == 1)  # one cadence apart


def test_fits_round_trip_through_reader(tmp_path):
    lc = star()
    write_kepler_fits(lc, tmp_path, 1234567)
    back = read_lightcurve(tmp_path, clip_sigma=None)
    assert len(back) == len(lc)
    np.testing.assert_allclose(back["time"], lc["time"], atol=1e-9, rtol=0)
    np.testing.assert_array_equal(back["quarter"], lc["quarter"])
    # float32 at 1e5 e-/s holds ~6e-8 relative: 1e-4 mmag is ample
    np.testing.assert_allclose(back["flux"], expected_after_normalising(lc), atol=1e-4, rtol=0)
    np.testing.assert_allclose(back["flux_err"], 0.05, rtol=1e-5)


def test_fits_injected_flags_and_nans_are_what_the_file_holds(tmp_path):
    lc = star(quarters=(5,))
    [path] = write_kepler_fits(lc, tmp_path, 42, flag_fraction=0.05, flag_bits=(1, 128),
                               nan_fraction=0.03, seed=7)
    with fits.open(path) as hdul:
        data = hdul[1].data
        n_flag1 = int(((data["SAP_QUALITY"] & 1) != 0).sum())
        n_flag128 = int(((data["SAP_QUALITY"] & 128) != 0).sum())
        n_nan = int(np.isnan(data["PDCSAP_FLUX"]).sum())
        assert np.isfinite(data["SAP_FLUX"]).all()
    n = len(lc)
    # ~5 % flagged, half with each bit; ~3 % NaN (binomial spreads: 4 sigma)
    assert abs(n_flag1 + n_flag128 - 0.05 * n) < 4 * np.sqrt(0.05 * n)
    assert abs(n_nan - 0.03 * 0.95 * n) < 4 * np.sqrt(0.03 * n)
    back = read_lightcurve(path, clip_sigma=None)
    dropped = back.attrs["provenance"]["dropped"]
    # bit 1 (attitude tweak) is in the default mask, bit 128 (cosmic ray) is not
    assert dropped["quality_flag"] == n_flag1
    assert dropped["non_finite"] == n_nan
    assert len(back) == n - n_flag1 - n_nan
    again = write_kepler_fits(lc, tmp_path / "again", 42, flag_fraction=0.05, flag_bits=(1, 128),
                              nan_fraction=0.03, seed=7)
    with fits.open(again[0]) as a, fits.open(path) as b:  # seeded: the same draws
        np.testing.assert_array_equal(a[1].data["SAP_QUALITY"], b[1].data["SAP_QUALITY"])


def test_fits_sap_trend_and_short_cadence(tmp_path):
    lc = star(quarters=(2,))
    [llc] = write_kepler_fits(lc, tmp_path, 7, sap_trend=0.01)
    [slc] = write_kepler_fits(lc, tmp_path, 7, cadence="short")
    assert slc.name.endswith("_slc.fits")
    with fits.open(slc) as hdul:
        assert hdul[0].header["OBSMODE"] == "short cadence"
    sap = read_lightcurve(llc, flux_column="sap", clip_sigma=None)
    pdc = read_lightcurve(llc, clip_sigma=None)
    slope = np.polyfit(sap["time"], sap["flux"] - pdc["flux"], 1)[0]
    span = np.ptp(lc["time"])
    assert slope * span == pytest.approx(20.0, rel=0.01)  # +-1 % across the quarter = 20 mmag


def test_fits_needs_known_quarters(tmp_path):
    t = 50000.0 + CADENCE * np.arange(100)  # 1995: no Kepler quarter
    with pytest.raises(ValueError, match="no Kepler quarter"):
        write_kepler_fits(make_lightcurve(t, np.zeros(100)), tmp_path, 1)


@pytest.mark.parametrize("time_format, flux_type, sep", [
    ("bjd", "flux", ","), ("bkjd", "mag", " "), ("bjd-2400000", "mmag", ","),
])
def test_text_writer_values(tmp_path, time_format, flux_type, sep):
    lc = star(quarters=(2,), n=50)
    path = write_text_lightcurve(lc, tmp_path / "lc.csv", time_format, flux_type, sep, mag_zero=9.5)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#") and len(lines) == 52
    values = np.array([[float(x) for x in line.split(sep)] for line in lines[2:]])
    offset = {"bjd": 2400000.0, "bkjd": -54833.0, "bjd-2400000": 0.0}[time_format]
    np.testing.assert_allclose(values[:, 0], lc["time"] + offset, rtol=0, atol=1e-9)
    f = lc["flux"].to_numpy()
    want = {"flux": 1 + f / 1e3, "mag": 9.5 - f / 1e3, "mmag": f}[flux_type]
    np.testing.assert_allclose(values[:, 1], want, rtol=0, atol=1e-12)
    assert values.shape[1] == 3


def test_parquet_round_trip_and_schema(tmp_path):
    lc = star(quarters=(2, 3), n=300)
    lc.attrs["provenance"] = {"source": "test", "seed": 3}
    path = write_lightcurve_parquet(lc, tmp_path / "lc.parquet")
    schema = pq.read_schema(path)
    assert json.loads(schema.metadata[b"phasemod"])["schema"] == "lightcurve/1"
    assert schema.field("time").metadata[b"unit"] == b"d"
    assert schema.field("flux").metadata[b"unit"] == b"mmag"
    back = read_lightcurve(path, clip_sigma=None)
    for col in ("time", "flux", "flux_err", "quarter"):
        np.testing.assert_array_equal(back[col].to_numpy(), lc[col].to_numpy())
    assert back.attrs["provenance"]["inputs"][0]["upstream"] == {"source": "test", "seed": 3}
    bad = tmp_path / "bad.parquet"
    lc.rename(columns={"flux": "mag"}).to_parquet(bad)
    with pytest.raises(IngestError, match=r"bad\.parquet: wrong columns.*'flux'"):
        read_lightcurve(bad)
