"""Text light-curve tables: parsing, format detection, conversions, errors, fuzzing."""

from __future__ import annotations

import gzip
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from phasemod.io import IngestError, read_lightcurve
from phasemod.io.quarters import KEPLER_QUARTERS_BKJD
from phasemod.io.canonical import LightCurveError, make_lightcurve, validate_lightcurve
from phasemod.simulate.writers import write_text_lightcurve

BKJD0 = 54833.0  # BKJD -> BJD - 2400000, written out here on purpose (not taken from the code)


def _table(tmp_path, text, name="lc.txt"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _series(n=400, t0=55002.8, step=0.0204336, amp=2.0, freq=15.3):
    """Time [BJD-2400000] and a pulsation [mmag] over n long cadences (Q2)."""
    t = t0 + step * np.arange(n)
    return t, amp * np.cos(2 * np.pi * freq * t)


# ---------------------------------------------------------------- conversions


@pytest.mark.parametrize(
    "fmt, offset",
    [("bjd", 2400000.0), ("bjd-2400000", 0.0), ("bkjd", -BKJD0)],
)
def test_time_format_detected_and_converted(tmp_path, fmt, offset):
    t, f = _series()
    path = _table(tmp_path, "".join(f"{ti + offset:.9f} {1 + fi / 1e3:.12f}\n" for ti, fi in zip(t, f)))
    lc = read_lightcurve(path, min_span_days=0)
    rec = lc.attrs["provenance"]["inputs"][0]
    assert rec["time_format"] == fmt and rec["time_format_reason"] == "detected from the values"
    np.testing.assert_allclose(lc["time"], t, atol=2e-9, rtol=0)
    assert set(lc["quarter"]) == {2}


def test_magnitudes_have_brightness_sign(tmp_path):
    """mag -> mmag = -1e3 (mag - median): the brightest point (smallest mag) gets the largest mmag."""
    t, f = _series()
    mag = 11.0 - f / 1e3  # apparent magnitude of a star that brightens by f mmag
    path = _table(tmp_path, "".join(f"{a:.8f},{m:.9f}\n" for a, m in zip(t, mag)))
    lc = read_lightcurve(path, min_span_days=0, clip_sigma=None)
    assert lc.attrs["provenance"]["inputs"][0]["flux_type"] == "mag"
    np.testing.assert_allclose(lc["flux"], f - np.median(f), atol=2e-6)
    assert lc["flux"].to_numpy()[np.argmin(mag)] == lc["flux"].max()


def test_relative_magnitude_small_spread_and_mmag_detected(tmp_path):
    t, f = _series()
    rel = _table(tmp_path, "".join(f"{a:.8f} {-x / 1e3:.10f}\n" for a, x in zip(t, f)), "rel.txt")
    mm = _table(tmp_path, "".join(f"{a:.8f} {x:.8f}\n" for a, x in zip(t, f)), "mm.txt")
    a = read_lightcurve(rel, min_span_days=0, clip_sigma=None)
    b = read_lightcurve(mm, min_span_days=0, clip_sigma=None)
    assert a.attrs["provenance"]["inputs"][0]["flux_type"] == "mag"
    assert b.attrs["provenance"]["inputs"][0]["flux_type"] == "mmag"
    np.testing.assert_allclose(a["flux"], b["flux"], atol=1e-6)


def test_flux_with_errors_normalised(tmp_path):
    t, f = _series()
    level = 2.5e4  # raw flux in e-/s
    flux = level * (1 + f / 1e3)
    path = _table(tmp_path, "# raw\n" + "".join(f"{a:.8f} {float(x)!r} 5.0\n" for a, x in zip(t, flux)))
    lc = read_lightcurve(path, min_span_days=0, clip_sigma=None)
    med = np.median(flux)
    np.testing.assert_allclose(lc["flux"], 1e3 * (flux / med - 1), atol=1e-8)
    np.testing.assert_allclose(lc["flux_err"], 1e3 * 5.0 / med, rtol=1e-12)


def test_header_names_the_flux_type(tmp_path):
    """A header 'mag' overrides the spread rule (a 0.3-mag HADS would otherwise look like mmag)."""
    t, f = _series(amp=300.0)  # 0.3 mag amplitude
    body = "".join(f"{a:.8f} {-x / 1e3:.9f}\n" for a, x in zip(t, f))
    opts = dict(min_span_days=0, clip_sigma=None)
    with_header = read_lightcurve(_table(tmp_path, "time mag\n" + body, "h.txt"), **opts)
    without = read_lightcurve(_table(tmp_path, body, "n.txt"), min_span_days=0, clip_sigma=None)
    assert with_header.attrs["provenance"]["inputs"][0]["flux_type"] == "mag"
    assert without.attrs["provenance"]["inputs"][0]["flux_type"] == "mmag"  # the documented limit
    np.testing.assert_allclose(with_header["flux"], f - np.median(f), atol=1e-5)
    forced = read_lightcurve(_table(tmp_path, body, "n.txt"), flux_type="mag", **opts)
    np.testing.assert_allclose(forced["flux"], with_header["flux"], atol=1e-9)


def test_unicode_minus_comments_header_and_unsorted(tmp_path):
    text = (
        "# KIC 0000001, a test\n"
        "time   dmag   err\n"
        "55010.5  \u22120.0012   0.0001   # a trailing comment\n"
        "55000.5  0.0010   0.0001\n"
        "\n"
        "55060.5  \u22121.5e\u22124  0.0001\n"
    )
    lc = read_lightcurve(_table(tmp_path, text), clip_sigma=None)
    np.testing.assert_allclose(lc["time"], [55000.5, 55010.5, 55060.5])
    # median of (0.0010, -0.0012, -0.00015) is -0.00015; mmag = -1e3 (mag - median)
    np.testing.assert_allclose(lc["flux"], [-1.15, 1.05, 0.0], atol=1e-12)
    notes = lc.attrs["provenance"]["notes"]
    assert any("sorted" in n for n in notes)


def test_per_quarter_median_removed(tmp_path):
    """A constant offset between two quarters (different apertures) is taken out per quarter."""
    q2 = KEPLER_QUARTERS_BKJD[2][0] + BKJD0 + 0.0204 * np.arange(300)
    q3 = KEPLER_QUARTERS_BKJD[3][0] + BKJD0 + 0.0204 * np.arange(300)
    mag = np.r_[np.full(300, 0.010), np.full(300, -0.020)] + 1e-4 * np.sin(np.arange(600))
    path = _table(tmp_path, "".join(f"{a:.7f} {m:.9f}\n" for a, m in zip(np.r_[q2, q3], mag)))
    lc = read_lightcurve(path, min_span_days=0, clip_sigma=None)
    for q in (2, 3):
        assert abs(np.median(lc.loc[lc.quarter == q, "flux"])) < 1e-9
    assert np.ptp(lc["flux"]) < 0.25  # the 30 mmag step is gone


def test_explicit_formats_override(tmp_path):
    t, f = _series()
    path = _table(tmp_path, "".join(f"{a - BKJD0:.8f} {x:.8f}\n" for a, x in zip(t, f)))
    lc = read_lightcurve(path, time_format="bkjd", flux_type="mmag", min_span_days=0, clip_sigma=None)
    np.testing.assert_allclose(lc["time"], t, atol=1e-8)
    np.testing.assert_allclose(lc["flux"], f - np.median(f), atol=1e-7)
    with pytest.raises(IngestError, match="time_format"):
        read_lightcurve(path, time_format="hjd")
    with pytest.raises(IngestError, match="flux_type"):
        read_lightcurve(path, flux_type="jansky")


# --------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty file"),
        ("   \n\n", "empty file"),
        ("# only a comment\n", "no numeric data rows"),
        ("55000.1 1.0\n55001.1 1.0\n55002.1 abc\n", "line 3"),
        ("55000.1 1.0\n55001.1\n", "line 2: found 1 columns"),
        ("55000.1 1.0 0.1 7 8\n", "expected 2 or 3 columns"),
        ("55000.1,1.0\n55000.2,,1.0\n", "line 2"),
        ("1.0 1.0\n2.0 1.0\n", "cannot tell the time format"),
        ("55000.1 3.5\n55100.1 3.6\n", "cannot tell whether column 2 is flux or magnitude"),
        ("55000.1 nan\n55100.1 nan\n", "NaN"),
        ("time flux\n55000.1 -1.0\n55100.1 -2.0\n", "must be positive"),
    ],
)
def test_clear_errors(tmp_path, text, message):
    path = _table(tmp_path, text)
    with pytest.raises(IngestError, match=message) as info:
        read_lightcurve(path)
    assert str(path) in str(info.value)


def test_binary_and_non_utf8_rejected(tmp_path):
    (tmp_path / "a.txt").write_bytes(b"55000.1 1.0\n\x00\x01\x02")
    (tmp_path / "b.txt").write_bytes(b"55000.1 1.0\n55001.1 \xff\xfe\n")
    with pytest.raises(IngestError, match="binary"):
        read_lightcurve(tmp_path / "a.txt")
    with pytest.raises(IngestError, match="UTF-8"):
        read_lightcurve(tmp_path / "b.txt")


def test_missing_file_and_span(tmp_path):
    with pytest.raises(IngestError, match="file not found"):
        read_lightcurve(tmp_path / "nope.txt")
    t, f = _series(n=1000)  # 20 d
    path = _table(tmp_path, "".join(f"{a:.8f} {x:.8f}\n" for a, x in zip(t, f)))
    with pytest.raises(IngestError, match=r"time span 20\.4\d d is shorter than the minimum 50 d"):
        read_lightcurve(path)
    assert len(read_lightcurve(path, min_span_days=20)) == 1000
    assert issubclass(IngestError, LightCurveError)


# ------------------------------------------------------------------ property


_garbage_text = st.lists(
    st.sampled_from(list("0123456789.,-+eE #\n\t naiNfx\u2212\u00a0") + ["\r\n", "55000.", "nan", "1e400"]),
    max_size=300,
).map("".join)


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.one_of(st.binary(max_size=600), _garbage_text.map(lambda s: s.encode("utf-8"))))
def test_garbage_raises_only_ingest_error(data):
    """Whatever the bytes, the reader either returns a valid light curve or raises IngestError."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "garbage.txt"
        path.write_bytes(data)
        try:
            lc = read_lightcurve(path, min_span_days=0)
        except IngestError as exc:
            assert str(path) in str(exc)
        else:
            validate_lightcurve(lc)
            assert len(lc) >= 1


@settings(max_examples=60, deadline=None, derandomize=True)
@given(n=st.integers(5, 60), bad_at=st.integers(0, 59),
       junk=st.sampled_from(["x", "1.0 two", "--", "1e3e3 5", "[]"]))
def test_corrupted_row_is_named(n, bad_at, junk):
    bad_at = min(bad_at, n - 1)
    lines = [f"{55000 + i:.1f} {1 + 1e-3 * np.sin(i):.9f}" for i in range(n)]
    lines.insert(bad_at + 1, junk)  # after at least one good row
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bad.txt"
        path.write_text("\n".join(lines) + "\n")
        with pytest.raises(IngestError, match=f"line {bad_at + 2}:"):
            read_lightcurve(path, min_span_days=0)


@st.composite
def _light_curves(draw):
    """A random light curve inside one Kepler quarter, flux median 0 (as a reader produces)."""
    q = draw(st.integers(0, 17))
    start, end = KEPLER_QUARTERS_BKJD[q]
    n = draw(st.integers(3, 40))
    gaps = np.array(draw(st.lists(st.floats(0.01, 2.0), min_size=n - 1, max_size=n - 1)))
    t = start + np.r_[0.0, np.cumsum(gaps)]
    t = t[t <= end] + BKJD0
    amp = draw(st.sampled_from([0.05, 1.0, 30.0]))
    flux = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=t.size, max_size=t.size))) * amp
    flux -= np.median(flux)
    if draw(st.booleans()):
        err = np.array(draw(st.lists(st.floats(1e-3, 1.0), min_size=t.size, max_size=t.size)))
    else:
        err = np.full(t.size, np.nan)
    return make_lightcurve(t, flux, err, q)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    lc=_light_curves(),
    time_format=st.sampled_from(["bjd", "bjd-2400000", "bkjd"]),
    flux_type=st.sampled_from(["mmag", "mag", "flux"]),
    sep=st.sampled_from([" ", ","]),
    header=st.booleans(),
    unicode_minus=st.booleans(),
)
def test_round_trip(lc, time_format, flux_type, sep, header, unicode_minus):
    """write_text_lightcurve in any format, read back: same times (1e-6 d) and fluxes (1e-6 mmag)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "lc.txt"
        write_text_lightcurve(lc, path, time_format, flux_type, sep, header, unicode_minus=unicode_minus)
        # BKJD times of 1325-1700 d could be TESS BTJD (issue 17): the reader is told the time scale,
        # as a user must be
        back = read_lightcurve(
            path, flux_type=None if header else flux_type, min_span_days=0, clip_sigma=None,
            time_format=time_format,
        )
    rec = back.attrs["provenance"]["inputs"][0]
    assert rec["time_format"] == time_format and rec["flux_type"] == flux_type
    assert len(back) == len(lc)
    np.testing.assert_allclose(back["time"], lc["time"], atol=1e-6, rtol=0)
    np.testing.assert_allclose(back["flux"], lc["flux"], atol=1e-6, rtol=0)
    np.testing.assert_allclose(back["flux_err"], lc["flux_err"], atol=1e-6, rtol=0)
    np.testing.assert_array_equal(back["quarter"], lc["quarter"])
    assert isinstance(back, pd.DataFrame)


# ------------------------------------------- junk without newlines (issue 20, item 7)


@pytest.mark.parametrize("compressed", [False, True], ids=["plain", "gzip"])
def test_a_table_without_newlines_is_refused_at_once_in_little_memory(tmp_path, compressed):
    # 20 MB of "1 " without a newline (a .txt.gz of it is 20 kB): every 1-MiB piece was appended to one
    # growing "line", 83 s and 2.7 GB for 100 MB before the row was refused; a 200-MB file under the
    # default max_file_mb would have needed ~5 GB
    body = b"1 " * 10_000_000
    path = tmp_path / ("junk.txt.gz" if compressed else "junk.txt")
    if compressed:
        with gzip.open(path, "wb") as fh:
            fh.write(body)
    else:
        path.write_bytes(body)
    tracemalloc.start()
    start = time.perf_counter()
    try:
        with pytest.raises(IngestError, match="a line longer than 65536 characters"):
            read_lightcurve(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - start < 5
    assert peak < 16e6, f"{peak / 1e6:.0f} MB traced while refusing it"


def test_long_comment_lines_within_the_limit_are_still_read(tmp_path):
    t, flux = _series(3000)
    lines = ["# " + "x" * 5000, "time flux"] + [f"{a:.6f} {b:.6f}" for a, b in zip(t, flux)]
    lc = read_lightcurve(_table(tmp_path, "\n".join(lines) + "\n"), time_format="bjd-2400000", flux_type="mmag",
                         min_span_days=0)
    assert len(lc) == 3000
