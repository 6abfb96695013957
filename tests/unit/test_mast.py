"""Tests of phasemod.io.mast against a real HTTP server on 127.0.0.1 (tests/mast_mirror.py).

No test touches the internet: every URL is the local mirror's, and proxy
variables are removed so that urllib talks to 127.0.0.1 directly.
"""

from __future__ import annotations

import email.utils
import fcntl
import hashlib
import json
import os
import shutil
import signal
import socket
import ssl
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from astropy.io import fits

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mast_mirror import MastMirror, build_mirror, fake_lightcurve, self_signed_certificate  # noqa: E402

from phasemod.io import read_lightcurve  # noqa: E402
from phasemod.io.canonical import LightCurveError  # noqa: E402
from phasemod.io.mast import (  # noqa: E402
    DEFAULT_BASE_URL,
    MANIFEST_NAME,
    REPORT_COLUMNS,
    DownloadError,
    check_kepler_fits,
    download_kepler_lightcurves,
    download_targets,
    kic9,
    normalize_kic,
    parse_listing,
    target_url,
)
from phasemod.survey.stages import ingest_batch  # noqa: E402

LEGACY_FITS = Path(__file__).resolve().parents[2] / "data" / "examples" / "kplr000757076-2009166043257_llc.fits"

KIC = 9651065  # three quarters
KIC_MANY = 6780873  # eight quarters, for the concurrency test
#: Settings for a fast test: short waits, generous read timeout (the machine is shared).
FAST = dict(timeout=(2.0, 5.0), retries=2, backoff=0.02)


def sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def leftovers(directory: Path) -> list[str]:
    """Temporary (partial) files left in a cache directory."""
    return sorted(p.name for p in directory.glob("*.part")) if directory.exists() else []


@pytest.fixture(scope="module")
def mirror_files(tmp_path_factory):
    """Mirror tree on disk: {kic: [long-cadence files]} and its root."""
    root = tmp_path_factory.mktemp("mirror")
    stars = {
        KIC: fake_lightcurve(KIC, quarters=(1, 2, 3)),
        KIC_MANY: fake_lightcurve(KIC_MANY, quarters=tuple(range(1, 9))),
    }
    return root, build_mirror(root, stars)


@pytest.fixture
def mirror(mirror_files, monkeypatch):
    for var in ("http_proxy", "https_proxy", "all_proxy", "HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY"):
        monkeypatch.delenv(var, raising=False)
    root, _ = mirror_files
    with MastMirror(root) as server:
        yield server


@pytest.fixture
def llc(mirror_files):
    return mirror_files[1][KIC]


# ---------------------------------------------------------------------------
# Names, addresses, listings, integrity
# ---------------------------------------------------------------------------


def test_target_url_follows_archive_layout():
    assert DEFAULT_BASE_URL == "https://archive.stsci.edu/pub/kepler/lightcurves"
    assert target_url(9651065) == "https://archive.stsci.edu/pub/kepler/lightcurves/0096/009651065/"
    assert target_url(757076, "http://x/y/") == "http://x/y/0007/000757076/"
    for spelling in (9651065, "9651065", "KIC 9651065", "kplr009651065", 9651065.0, np.int64(9651065)):
        assert normalize_kic(spelling) == 9651065
        assert kic9(spelling) == "009651065"
    for bad in ("KIC", "96x51065", 0, -5, 1e9, 9651065.5, float("nan"), None):
        with pytest.raises(DownloadError, match="Kepler ID"):
            normalize_kic(bad)


def test_parse_listing_is_tolerant():
    page = """<html><body><pre>
    <a href="?C=N;O=D">Name</a> <a href="/pub/kepler/lightcurves/0096/">Parent</a>
    <a href="kplr009651065-2009131105131_llc.fits">x</a>
    <A HREF='kplr009651065-2009131105131_slc.fits'>short cadence</A>
    <a class=f href=kplr009651065-2009166043257_llc.fits>unquoted</a>
    <a href="https://archive.stsci.edu/pub/kepler/lightcurves/0096/009651065/kplr009651065-2009259160929_llc.fits">abs</a>
    <a href="kplr009651065-2009131105131_llc.fits">duplicate</a>
    <a href="kplr009651065-2009350155506_llc.fits?download=1">query</a>
    <a href="kplr009651065-2010009091648_llc.fits.gz">gzip: not a FITS name</a>
    <a href="kplr001234567-2009166043257_llc.fits">another star</a>
    <a href="kplr009651065-2009166043257_lpd-targ.fits.gz">pixels</a>
    <a name="nohref">anchor</a>
    <p>unclosed <b>tags
    """
    expected = [
        "kplr009651065-2009131105131_llc.fits",
        "kplr009651065-2009166043257_llc.fits",
        "kplr009651065-2009259160929_llc.fits",
        "kplr009651065-2009350155506_llc.fits",
    ]
    assert parse_listing(page, 9651065) == expected
    assert "kplr001234567-2009166043257_llc.fits" in parse_listing(page)  # no star filter
    assert parse_listing("<html>no links</html>", 9651065) == []


def test_check_kepler_fits_names_the_problem(tmp_path, llc):
    assert check_kepler_fits(llc[0]) == "modern"
    garbage = tmp_path / "kplr000000001-2009131105131_llc.fits"
    garbage.write_bytes(b"<html>Service unavailable</html>" * 100)
    with pytest.raises(ValueError, match=f"{garbage.name}: not a readable FITS file"):
        check_kepler_fits(garbage)
    # A valid FITS file without light-curve columns.
    other = tmp_path / "other.fits"
    table = fits.BinTableHDU.from_columns([fits.Column("FLUX", "E", array=np.ones(3))])
    fits.HDUList([fits.PrimaryHDU(), table]).writeto(other)
    with pytest.raises(ValueError, match="other.fits: table .* lacks the columns TIME, PDCSAP_FLUX"):
        check_kepler_fits(other)
    # One byte of the table changed: still FITS with the right columns, but the checksum fails.
    flipped = tmp_path / "flipped.fits"
    data = bytearray(llc[0].read_bytes())
    data[len(data) - 2880 + 100] ^= 0xFF
    flipped.write_bytes(bytes(data))
    match = "flipped.fits: FITS file is corrupt .*[Cc]hecksum verification failed"
    with pytest.raises(ValueError, match=match):
        check_kepler_fits(flipped)
    # Half of a real file: truncated data must not pass.
    half = tmp_path / "half.fits"
    data = llc[0].read_bytes()
    half.write_bytes(data[: len(data) * 3 // 4])
    with pytest.raises(ValueError, match="half.fits"):
        check_kepler_fits(half)


@pytest.mark.realdata
def test_legacy_layout_accepted():
    assert check_kepler_fits(LEGACY_FITS) == "legacy"


# ---------------------------------------------------------------------------
# Downloads against the local mirror
# ---------------------------------------------------------------------------


def test_downloads_all_quarters_and_skips_short_cadence(mirror, llc, tmp_path):
    result = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    names = [p.name for p in llc]
    assert len(names) == 3
    assert [p.name for p in result.paths] == names
    assert all(p.parent == tmp_path / "009651065" for p in result.paths)
    assert (result.n_downloaded, result.n_cached, result.n_failed) == (3, 0, 0)
    assert result.url == f"{mirror.base_url}/0096/009651065/"
    for local, original in zip(result.paths, llc):
        assert local.read_bytes() == original.read_bytes()
        assert result.sha256[local.name] == sha256(original)
    # One listing plus one request per long-cadence file; the _slc file is never asked for.
    assert [r.name for r in mirror.records if not r.name.endswith(".fits")] == ["009651065"]
    assert sorted(r.name for r in mirror.file_requests()) == names
    assert not any(p.name.endswith("_slc.fits") for p in (tmp_path / "009651065").iterdir())
    assert leftovers(tmp_path / "009651065") == []


def test_a_shared_cache_is_readable_by_the_group(mirror, llc, tmp_path):
    """Downloaded files and the manifest get the umask's permissions, not mkstemp's owner-only 0600.

    The accident (issue 20): a cache on a group project space, shared by two surveys of two users,
    could be read by the user who filled it only.
    """
    old = os.umask(0o002)
    try:
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    finally:
        os.umask(old)
    files = sorted(p for p in tmp_path.rglob("*") if p.is_file())
    assert any(p.name == MANIFEST_NAME for p in files) and any(p.suffix == ".fits" for p in files)
    assert {p.name: oct(p.stat().st_mode & 0o777) for p in files} == {p.name: oct(0o664) for p in files}


def test_rerun_downloads_nothing(mirror, llc, tmp_path):
    first = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    mirror.reset_counts()
    second = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert mirror.records == []  # the manifest makes even the listing unnecessary
    assert (second.n_downloaded, second.n_cached) == (0, 3)
    assert second.paths == first.paths and second.sha256 == first.sha256

    # refresh: the listing is read again, still no file transfers.
    third = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, refresh=True, **FAST)
    assert len(mirror.records) == 1 and mirror.file_requests() == []
    assert third.n_cached == 3

    # A lost file and a damaged one are fetched again, and only those.
    mirror.reset_counts()
    first.paths[0].unlink()
    first.paths[1].write_bytes(b"damaged" * 1000)
    fourth = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert sorted(r.name for r in mirror.file_requests()) == sorted([llc[0].name, llc[1].name])
    assert (fourth.n_downloaded, fourth.n_cached) == (2, 1)
    assert all(sha256(p) == sha256(o) for p, o in zip(fourth.paths, llc))


def test_slow_response_times_out_then_retry_succeeds(mirror, llc, tmp_path):
    name = llc[1].name
    mirror.fault(name, "slow", times=1, delay=1.5)
    start = time.monotonic()
    result = download_kepler_lightcurves(
        KIC, tmp_path, base_url=mirror.base_url, timeout=(2.0, 0.4), retries=2, backoff=0.02
    )
    elapsed = time.monotonic() - start
    assert result.n_downloaded == 3
    assert [r.fault for r in mirror.file_requests(name)] == ["slow", ""]
    assert sha256(result.paths[1]) == sha256(llc[1])
    assert any("timed out" in m and name in m for m in result.messages)
    # It gave up after the read timeout (0.4 s), not after the server's 1.5 s.
    assert 0.4 <= elapsed < 1.2


def test_dropped_connection_is_retried_without_partial_file(mirror, llc, tmp_path):
    name = llc[0].name
    mirror.fault(name, "drop", times=1, fraction=0.5)
    result = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert [r.fault for r in mirror.file_requests(name)] == ["drop", ""]
    assert sha256(result.paths[0]) == sha256(llc[0])
    assert any("connection closed after" in m for m in result.messages)
    assert leftovers(tmp_path / "009651065") == []


def test_connection_dropping_every_time_leaves_no_file(mirror, llc, tmp_path):
    name = llc[2].name
    mirror.fault(name, "drop", times=None, fraction=0.3)
    with pytest.raises(DownloadError, match=rf"{name}: connection closed after \d+ of \d+ bytes") as err:
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert len(mirror.file_requests(name)) == 1 + FAST["retries"]
    target = tmp_path / "009651065"
    assert not (target / name).exists()
    assert leftovers(target) == []
    # The other quarters are kept, so a rerun would only fetch the missing one.
    assert err.value.result.n_downloaded == 2 and (target / llc[0].name).exists()


def test_missing_target_is_a_clear_error(mirror, tmp_path):
    with pytest.raises(DownloadError) as err:
        download_kepler_lightcurves(1234567, tmp_path, base_url=mirror.base_url, **FAST)
    url = f"{mirror.base_url}/0012/001234567/"
    assert str(err.value) == f"no Kepler long-cadence data for KIC 1234567 at {url} (HTTP 404)"
    assert isinstance(err.value, LightCurveError)  # so the survey records a failed target
    assert len(mirror.records) == 1  # a 404 is not retried
    assert not (tmp_path / "001234567").exists()  # nothing left in the cache


def test_server_error_retried_with_exponential_backoff(mirror, llc, tmp_path):
    name = llc[1].name
    mirror.fault(name, "status", times=2, code=500)
    result = download_kepler_lightcurves(
        KIC, tmp_path, base_url=mirror.base_url, timeout=(2.0, 5.0), retries=3, backoff=0.1
    )
    assert result.n_downloaded == 3
    requests = mirror.file_requests(name)
    assert [r.status for r in requests] == [500, 500, 200]
    gaps = np.diff([r.start for r in requests])
    # Waits between half and all of backoff * 2**(n-1): 0.1 s then 0.2 s (plus request time).
    assert 0.05 <= gaps[0] < 0.25 and 0.1 <= gaps[1] < 0.35
    assert sum("HTTP 500" in m for m in result.messages) == 2


def test_server_error_that_persists_fails_the_target(mirror, llc, tmp_path):
    name = llc[1].name
    mirror.fault(name, "status", times=None, code=503)
    with pytest.raises(DownloadError, match=rf"{name}: HTTP 503 .*\(after 3 attempts\)") as err:
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert [r.status for r in mirror.file_requests(name)] == [503, 503, 503]
    assert err.value.result.failed.keys() == {name}
    assert not (tmp_path / "009651065" / name).exists()

    # With allow_partial the survey could go on with the quarters it has.
    partial = download_kepler_lightcurves(
        KIC, tmp_path, base_url=mirror.base_url, allow_partial=True, **FAST
    )
    assert (partial.n_cached, partial.n_failed) == (2, 1)
    assert [p.name for p in partial.paths] == [llc[0].name, llc[2].name]


def test_listing_server_error_fails_clearly(mirror, tmp_path):
    mirror.fault("009651065", "status", times=None, code=500)
    with pytest.raises(DownloadError, match=r"KIC 9651065: cannot list http://127\.0\.0\.1:\d+/.*HTTP 500"):
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert len(mirror.records) == 1 + FAST["retries"]


def test_corrupt_file_is_fetched_once_more(mirror, llc, tmp_path):
    name = llc[0].name
    mirror.fault(name, "garbage", times=1)
    result = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert [r.fault for r in mirror.file_requests(name)] == ["garbage", ""]
    assert sha256(result.paths[0]) == sha256(llc[0])
    assert any("corrupt, fetching once more" in m for m in result.messages)


def test_flipped_byte_caught_by_checksum_and_refetched(mirror, llc, tmp_path):
    name = llc[2].name
    mirror.fault(name, "flip", times=1)
    result = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert [r.fault for r in mirror.file_requests(name)] == ["flip", ""]
    assert sha256(result.paths[2]) == sha256(llc[2])
    assert any("checksum verification failed" in m.lower() and name in m for m in result.messages)


def test_corrupt_twice_fails_the_target(mirror, llc, tmp_path):
    name = llc[0].name
    mirror.fault(name, "garbage", times=None)
    with pytest.raises(DownloadError, match=rf"{name}: corrupt twice from .*not a readable FITS file") as err:
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert len(mirror.file_requests(name)) == 2  # HTTP worked: no retries, one refetch
    assert ".part" not in str(err.value)  # names the archive file, not the temporary one
    assert not (tmp_path / "009651065" / name).exists()
    assert leftovers(tmp_path / "009651065") == []


@pytest.mark.parametrize("workers", [1, 3])
def test_parallel_transfers_are_bounded(mirror, mirror_files, tmp_path, workers):
    mirror.state.latency = 0.1  # each FITS response takes >= 0.1 s
    start = time.monotonic()
    result = download_kepler_lightcurves(
        KIC_MANY, tmp_path, base_url=mirror.base_url, max_workers=workers, **FAST
    )
    elapsed = time.monotonic() - start
    assert result.n_downloaded == 8
    assert len(mirror.file_requests()) == 8
    assert mirror.max_concurrent <= workers
    if workers == 1:
        assert elapsed >= 8 * 0.1
    else:
        assert mirror.max_concurrent >= 2  # transfers really overlapped
        assert elapsed < 8 * 0.1  # and that saved time


def test_cached_legacy_file_is_accepted(mirror, tmp_path):
    """A mirror holding a real 2010 legacy-layout file: downloaded and kept."""
    root = tmp_path / "legacy_mirror"
    star = root / "0007" / "000757076"
    star.mkdir(parents=True)
    shutil.copyfile(LEGACY_FITS, star / LEGACY_FITS.name)
    (star / "index.html").write_text(f'<a href="{LEGACY_FITS.name}">{LEGACY_FITS.name}</a>')
    with MastMirror(root) as server:
        result = download_kepler_lightcurves(757076, tmp_path / "cache", base_url=server.base_url, **FAST)
    assert [p.name for p in result.paths] == [LEGACY_FITS.name]
    assert result.sha256[LEGACY_FITS.name] == sha256(LEGACY_FITS)
    manifest = (tmp_path / "cache" / "000757076" / MANIFEST_NAME).read_text()
    assert sha256(LEGACY_FITS) in manifest


def test_downloaded_files_read_back_as_the_written_light_curve(mirror, mirror_files, tmp_path):
    """End to end: archive layout -> download -> phasemod.io reader gives back the injected times and flux."""
    result = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    lc = read_lightcurve([str(p) for p in result.paths], clip_sigma=None, min_span_days=0.0)
    truth = fake_lightcurve(KIC, quarters=(1, 2, 3))
    np.testing.assert_allclose(lc["time"], truth["time"], rtol=0, atol=1e-8)  # days
    assert list(np.unique(lc["quarter"])) == [1, 2, 3]
    for q in (1, 2, 3):
        got = lc.loc[lc["quarter"] == q, "flux"].to_numpy()
        want = truth.loc[truth["quarter"] == q, "flux"].to_numpy()
        # The reader renormalises each quarter to its median flux; float32 flux in the FITS.
        np.testing.assert_allclose(got - np.median(got), want - np.median(want), atol=1e-3)  # mmag


# ---------------------------------------------------------------------------
# Hostile or broken servers, and killed downloads (issue 20)
# ---------------------------------------------------------------------------

STAR_DIR = "009651065"


def test_listing_names_with_a_trailing_newline_or_foreign_digits_are_refused():
    """A listing that links ``..._llc.fits%0A`` (or digits of another script) must not yield a file name."""
    page = """
    <a href="kplr009651065-2009131105131_llc.fits%0A">newline</a>
    <a href="kplr009651065-2009166043257_llc.fits%0a%0A">two newlines</a>
    <a href="kplr٠٠٩٦٥١٠٦٥-2009259160929_llc.fits">Arabic-Indic digits</a>
    <a href="kplr009651065-2009350155506_llc.fits">the only good one</a>
    """
    assert parse_listing(page, 9651065) == ["kplr009651065-2009350155506_llc.fits"]
    assert parse_listing(page) == ["kplr009651065-2009350155506_llc.fits"]


def test_file_larger_than_the_cap_is_refused_before_its_body(mirror, llc, tmp_path):
    """A 24-MB "light curve" with an honest Content-Length and a 1-MB cap: refused on its headers, once."""
    name = llc[0].name
    mirror.fault(name, "big", times=None, size=24_000_000)
    with pytest.raises(DownloadError, match=rf"{name}: refused: the server announces 24000000 bytes, "
                       r"more than the limit of 1 MB \(mast.max_file_mb\)") as err:
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, max_file_mb=1.0, **FAST)
    assert len(mirror.file_requests(name)) == 1  # neither retried nor fetched again as corrupt
    assert err.value.result.n_downloaded == 2  # the other quarters are kept
    assert not (tmp_path / STAR_DIR / name).exists() and leftovers(tmp_path / STAR_DIR) == []


def test_lying_content_length_is_refused_without_waiting_for_it(mirror, llc, tmp_path):
    """A server that announces a terabyte and sends 20 kB: refused at once, not retried as a dropped line."""
    name = llc[1].name
    mirror.fault(name, "big", times=None, announce=10**12)
    with pytest.raises(DownloadError, match=rf"{name}: refused: the server announces 1000000000000 bytes"):
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)  # default cap
    assert len(mirror.file_requests(name)) == 1


def test_endless_body_without_length_is_cut_off_at_the_cap(mirror, llc, tmp_path):
    """No Content-Length and 48 MB of padding behind a valid file: counted, cut at the 1-MB cap, never kept."""
    name = llc[2].name
    mirror.fault(name, "big", times=None, size=48_000_000, announce=None)
    start = time.monotonic()
    with pytest.raises(DownloadError, match=rf"{name}: refused: the response ran past the limit of 1 MB"):
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, max_file_mb=1.0, **FAST)
    assert time.monotonic() - start < 5.0
    requests = mirror.file_requests(name)
    assert len(requests) == 1
    # What the server got rid of: the cap plus what socket buffers on 127.0.0.1 hold (a few MB).
    assert requests[0].sent < 20_000_000
    assert not (tmp_path / STAR_DIR / name).exists() and leftovers(tmp_path / STAR_DIR) == []


@pytest.mark.parametrize("phase", ["body", "headers"])
def test_trickling_server_is_cut_off_at_the_deadline(mirror, llc, tmp_path, phase):
    """One byte every 0.2 s never trips a 1-s read timeout; the 1-s deadline ends each request anyway."""
    name = llc[0].name
    mirror.fault(name, "drip", times=None, delay=0.2, duration=6.0, phase=phase)
    start = time.monotonic()
    with pytest.raises(DownloadError, match=rf"{name}: timed out: no complete response within the deadline "
                       r"of 1 s \(after 2 attempts\)"):
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, timeout=(2.0, 1.0), retries=1,
                                    backoff=0.02, deadline=1.0)
    elapsed = time.monotonic() - start
    assert 2.0 <= elapsed < 3.5  # two attempts of 1 s each, not 2 x 6 s of trickle
    assert len(mirror.file_requests(name)) == 2
    assert leftovers(tmp_path / STAR_DIR) == []


@pytest.mark.parametrize("code, form", [(503, "seconds"), (429, "date")])
def test_retry_after_is_honoured(mirror, llc, tmp_path, code, form):
    """An overloaded archive says when to come back; a 0.02-s backoff must not hammer it sooner."""
    name = llc[1].name
    retry_after = "1" if form == "seconds" else email.utils.formatdate(time.time() + 2, usegmt=True)
    mirror.fault(name, "status", times=1, code=code, retry_after=retry_after)
    result = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert result.n_downloaded == 3
    requests = mirror.file_requests(name)
    assert [r.status for r in requests] == [code, 200]
    # Seconds: 1 s. A date has 1-s resolution: 1 to 2 s from now.
    assert 0.95 <= requests[1].start - requests[0].start < 3.0


def test_retry_after_longer_than_the_cap_fails_at_once(mirror, llc, tmp_path):
    """Retry-After: 3600 is not cut down to a short wait and retried: the file fails now, saying why."""
    name = llc[1].name
    mirror.fault(name, "status", times=None, code=503, retry_after="3600")
    start = time.monotonic()
    with pytest.raises(DownloadError, match=rf"{name}: HTTP 503 .*asks to retry after 3600 s \(Retry-After\), "
                       r"longer than mast.max_backoff = 60 s"):
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert time.monotonic() - start < 2.0
    assert len(mirror.file_requests(name)) == 1


def test_files_failing_together_do_not_retry_together(mirror, mirror_files, tmp_path):
    """Eight transfers hit a 500 at the same moment: jitter spreads their retries over half the backoff."""
    for path in mirror_files[1][KIC_MANY]:
        mirror.fault(path.name, "status", times=1, code=500)
    result = download_kepler_lightcurves(KIC_MANY, tmp_path, base_url=mirror.base_url, timeout=(2.0, 5.0),
                                         retries=1, backoff=1.0, max_workers=8)
    assert result.n_downloaded == 8
    gaps = []
    for path in mirror_files[1][KIC_MANY]:
        first, second = mirror.file_requests(path.name)
        gaps.append(second.start - first.start)
    assert 0.5 <= min(gaps) and max(gaps) < 1.5  # each within [backoff/2, backoff] plus request time
    assert max(gaps) - min(gaps) > 0.1  # without jitter they all come back within milliseconds


def settled(read, quiet: float = 0.3, limit: float = 3.0):
    """The value of ``read()`` once it has not changed for ``quiet`` s (the server counts in its own thread)."""
    value, since, end = read(), time.monotonic(), time.monotonic() + limit
    while time.monotonic() - since < quiet and time.monotonic() < end:
        time.sleep(0.02)
        if read() != value:
            value, since = read(), time.monotonic()
    return value


@pytest.fixture(scope="module")
def certificate(tmp_path_factory):
    """A self-signed certificate for localhost (Python's test certificate, or made with openssl)."""
    path = self_signed_certificate(tmp_path_factory.mktemp("tls"))
    if path is None:
        pytest.skip("no self-signed certificate: neither Python's test data nor openssl is available "
                    "(test_certificate_failure_is_not_retried_stub covers the classification)")
    return path


@pytest.fixture
def tls_mirror(mirror_files, certificate, monkeypatch):
    for var in ("http_proxy", "https_proxy", "all_proxy", "HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY"):
        monkeypatch.delenv(var, raising=False)
    with MastMirror(mirror_files[0], certificate=certificate) as server:
        yield server


def test_self_signed_certificate_is_not_retried(tls_mirror, tmp_path):
    """An archive (or impostor) with an untrusted certificate: one handshake, a clear error, no retries."""
    with pytest.raises(DownloadError, match=r"KIC 9651065: cannot list https://localhost:\d+/.*TLS failure, "
                       r"not retried: SSLCertVerificationError: .*certificate verify failed"):
        download_kepler_lightcurves(KIC, tmp_path, base_url=tls_mirror.base_url, timeout=(2.0, 5.0),
                                    retries=3, backoff=0.02)
    assert settled(lambda: tls_mirror.connections) == 1 and tls_mirror.records == []


def test_certificate_failure_is_not_retried_stub(mirror, tmp_path, monkeypatch):
    """The same without a certificate file: the TLS handshake itself fails as for an untrusted certificate."""

    def refuse(self, *args, **kwargs):
        raise ssl.SSLCertVerificationError(1, "[SSL: CERTIFICATE_VERIFY_FAILED] certificate verify failed: "
                                              "self-signed certificate (stub)")

    monkeypatch.setattr(ssl.SSLContext, "wrap_socket", refuse)
    base = mirror.base_url.replace("http://", "https://")
    with pytest.raises(DownloadError, match=r"TLS failure, not retried: SSLCertVerificationError"):
        download_kepler_lightcurves(KIC, tmp_path, base_url=base, timeout=(2.0, 5.0), retries=3, backoff=0.02)
    assert settled(lambda: mirror.connections) == 1  # the TCP connection was made once, the handshake never retried


@pytest.mark.parametrize("hops", [1, 2])
def test_redirect_from_https_to_http_is_refused(tls_mirror, mirror, llc, tmp_path, monkeypatch, certificate, hops):
    """A file on the https archive redirects to plain http (directly, or after an https hop): refused."""
    monkeypatch.setenv("SSL_CERT_FILE", str(certificate))  # trust the test certificate, only it
    monkeypatch.delenv("SSL_CERT_DIR", raising=False)
    name = llc[0].name
    plain = f"{mirror.base_url}/0096/{STAR_DIR}/{name}"
    if hops == 1:
        tls_mirror.fault(name, "redirect", times=None, location=plain)
    else:
        tls_mirror.fault(name, "redirect", times=None, location=f"{tls_mirror.base_url}/moved/hop1")
        tls_mirror.fault("hop1", "redirect", times=None, location=plain)
    with pytest.raises(DownloadError, match=rf"{name}: refused redirect \(HTTP 302\) from https://localhost:\d+/"
                       rf"\S+ to http://127\.0\.0\.1:\d+/\S+{name}: it would leave TLS") as err:
        download_kepler_lightcurves(KIC, tmp_path, base_url=tls_mirror.base_url, **FAST)
    assert mirror.records == []  # nothing ever went out in the clear
    assert len(tls_mirror.file_requests(name)) == 1  # not retried
    # The listing and the other quarters came over TLS (the deadline watch copes with TLS sockets).
    assert err.value.result.n_downloaded == 2


def test_trickling_tls_server_is_cut_off_at_the_deadline(tls_mirror, llc, tmp_path, monkeypatch, certificate):
    """The deadline also ends a trickle over TLS (the socket is cut under the TLS layer)."""
    monkeypatch.setenv("SSL_CERT_FILE", str(certificate))
    monkeypatch.delenv("SSL_CERT_DIR", raising=False)
    name = llc[0].name
    tls_mirror.fault(name, "drip", times=None, delay=0.2, duration=6.0)
    start = time.monotonic()
    with pytest.raises(DownloadError, match=rf"{name}: timed out: no complete response within the deadline of 1 s"):
        download_kepler_lightcurves(KIC, tmp_path, base_url=tls_mirror.base_url, timeout=(2.0, 1.0), retries=0,
                                    deadline=1.0)
    assert 1.0 <= time.monotonic() - start < 2.5


def test_stale_part_files_are_removed_and_live_ones_kept(mirror, llc, tmp_path):
    """Leftovers of killed downloads go; a fresh one, one locked by a live writer and others' files stay."""
    star = tmp_path / STAR_DIR
    star.mkdir()
    old = time.time() - 7200  # [s] two hours ago
    stale = star / f".{llc[0].name}.k1ll3d__.part"
    locked = star / f".{llc[1].name}.l1v3____.part"
    fresh = star / f".{llc[2].name}.fr3sh___.part"
    foreign = star / "notes.part"  # not a name this module writes
    for path in (stale, locked, fresh, foreign):
        path.write_bytes(b"partial")
    for path in (stale, locked, foreign):
        os.utime(path, (old, old))
    with open(locked, "rb+") as holder:
        fcntl.flock(holder, fcntl.LOCK_EX)  # as a live transfer in another process holds it
        result = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, **FAST)
    assert result.n_downloaded == 3
    assert not stale.exists()
    assert locked.exists() and fresh.exists() and foreign.exists()
    assert any("removed 1 stale temporary file" in m and stale.name in m for m in result.messages)


KILLED_DOWNLOAD = """
import sys
from phasemod.io.mast import download_kepler_lightcurves
download_kepler_lightcurves(int(sys.argv[1]), sys.argv[2], base_url=sys.argv[3], max_workers=1, retries=0)
"""


def test_part_file_of_a_killed_download_is_cleaned_by_the_next(mirror, llc, tmp_path):
    """kill -9 in the middle of a transfer: its .part stays while the process lives, and goes after."""
    name = llc[0].name
    mirror.fault(name, "drip", times=1, delay=0.05, duration=20.0)
    star = tmp_path / STAR_DIR
    env = {k: v for k, v in os.environ.items() if "proxy" not in k.lower()}
    proc = subprocess.Popen([sys.executable, "-c", KILLED_DOWNLOAD, str(KIC), str(tmp_path), mirror.base_url],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20.0
        while not list(star.glob(f".{name}.*.part")) and time.monotonic() < deadline:
            time.sleep(0.05)
        parts = list(star.glob(f".{name}.*.part"))
        assert len(parts) == 1, "the download never started"
        # Alive and writing: a download with stale_part_age=0 beside it must leave the file alone.
        download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, stale_part_age=0.0, **FAST)
        assert parts[0].exists()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    assert parts[0].exists()  # what the killed process left
    result = download_kepler_lightcurves(KIC, tmp_path, base_url=mirror.base_url, stale_part_age=0.0, **FAST)
    assert not parts[0].exists() and leftovers(star) == []
    assert (result.n_cached, result.n_downloaded) == (3, 0)


# ---------------------------------------------------------------------------
# Offline compute nodes (issue 16): fill the cache on a login node, read it only on the nodes
# ---------------------------------------------------------------------------


@pytest.fixture
def closed_port():
    """A 127.0.0.1 port bound but not listening: a connection to it is refused at once."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    yield sock.getsockname()[1]
    sock.close()


@pytest.fixture
def no_network(monkeypatch):
    """Record (and refuse) every attempt to open a connection from now on."""
    attempts = []

    def refuse(*args, **kwargs):
        attempts.append(args)
        raise AssertionError(f"offline mode opened a connection: {args}")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket.socket, "connect_ex", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    return attempts


_REAL_CONNECT, _REAL_CONNECT_EX, _REAL_CREATE = socket.socket.connect, socket.socket.connect_ex, socket.create_connection


def fill_cache(mirror, cache):
    """Download KIC into ``cache`` as the login node does: with the network guard lifted for the while."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(socket.socket, "connect", _REAL_CONNECT)
        mp.setattr(socket.socket, "connect_ex", _REAL_CONNECT_EX)
        mp.setattr(socket, "create_connection", _REAL_CREATE)
        return download_kepler_lightcurves(KIC, cache, base_url=mirror.base_url, **FAST)


def tree(directory: Path) -> dict:
    """File name -> (size, mtime) of everything under a directory: what "read only" leaves unchanged."""
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(directory.rglob("*"))}


def test_offline_node_reads_the_downloaded_cache_and_opens_no_connection(mirror, llc, tmp_path, closed_port,
                                                                         no_network):
    online = fill_cache(mirror, tmp_path)
    before = tree(tmp_path)
    mirror.reset_counts()
    connections = mirror.connections
    # the node has no route to the archive: the configured address refuses every connection
    offline = download_kepler_lightcurves(KIC, tmp_path, base_url=f"http://127.0.0.1:{closed_port}/x", offline=True,
                                          **FAST)
    assert no_network == [] and mirror.records == [] and mirror.connections == connections
    assert offline.paths == online.paths and offline.sha256 == online.sha256
    assert (offline.n_downloaded, offline.n_cached, offline.n_failed) == (0, 3, 0)
    assert tree(tmp_path) == before  # nothing written, not even the manifest
    lc = read_lightcurve([str(p) for p in offline.paths])
    assert len(lc) == 600


def test_offline_star_not_in_the_cache_fails_at_once_and_says_what_to_run(tmp_path, no_network):
    start = time.monotonic()
    with pytest.raises(DownloadError, match=r"KIC 9651065: not in the cache .*009651065.*"
                                            r"run `snakemake download` on a node with internet first") as err:
        download_kepler_lightcurves(KIC, tmp_path / "cache", offline=True, **FAST)
    assert time.monotonic() - start < 1.0  # no retries, no timeouts waited for
    assert isinstance(err.value, LightCurveError) and err.value.result.paths == []
    assert no_network == [] and not (tmp_path / "cache").exists()


def test_offline_lost_damaged_or_incomplete_cache_is_an_error_never_a_download(mirror, llc, tmp_path, no_network):
    cache = tmp_path / "cache"
    fill_cache(mirror, cache)
    star = cache / "009651065"
    (star / llc[0].name).unlink()
    damaged = star / llc[1].name
    damaged.write_bytes(b"damaged" * 1000)
    with pytest.raises(DownloadError, match=rf"not in the cache .*2 of 3 .*{llc[0].name}: missing from the cache"
                                            r".*snakemake download"):
        download_kepler_lightcurves(KIC, cache, offline=True)
    assert damaged.read_bytes() == b"damaged" * 1000  # read only: not removed, for `snakemake download` to mend
    # a star whose last download failed half-way is not taken for a complete one ...
    manifest = json.loads((star / MANIFEST_NAME).read_text())
    (star / MANIFEST_NAME).write_text(json.dumps({**manifest, "complete": False}))
    with pytest.raises(DownloadError, match=r"not in the cache .*incomplete"):
        download_kepler_lightcurves(KIC, cache, offline=True)
    # ... unless the survey accepts partial stars: then the one intact quarter is read
    partial = download_kepler_lightcurves(KIC, cache, offline=True, allow_partial=True)
    assert [p.name for p in partial.paths] == [llc[2].name] and partial.n_failed == 2
    assert no_network == []




def test_download_targets_fetches_every_star_and_never_stops_at_a_bad_one(mirror, mirror_files, tmp_path):
    mirror.fault("006780873", "status", times=None, code=500)  # this star's listing keeps failing
    kics = ["not a kic", KIC_MANY, 1, f"{KIC}.0", KIC]  # 1: not in the archive; KIC twice
    report = download_targets(kics, tmp_path, base_url=mirror.base_url, **{**FAST, "retries": 0, "offline": True})
    assert list(report.columns) == list(REPORT_COLUMNS)
    assert report["kic"].tolist()[1:] == [KIC_MANY, 1, KIC]  # one row per star, in the order given
    assert report["status"].tolist() == ["failed", "failed", "failed", "ok"], report["reason"].tolist()
    assert "not a Kepler ID" in report["reason"][0] and "HTTP 500" in report["reason"][1]
    assert "HTTP 404" in report["reason"][2] and report["reason"][3] == ""
    assert report["files"].tolist() == [0, 0, 0, 3] and report["downloaded"].tolist() == [0, 0, 0, 3]
    # the stars after the failures are in the cache (`offline` is ignored: this is the step that goes online)
    assert sorted(p.name for p in (tmp_path / "009651065").glob("*_llc.fits")) == [p.name for p in mirror_files[1][KIC]]
    again = download_targets([KIC], tmp_path, base_url=mirror.base_url, **FAST)
    assert again["downloaded"].tolist() == [0] and again["files"].tolist() == [3]


def test_offline_survey_ingest_reads_cached_stars_and_fails_an_uncached_one_alone(mirror, tmp_path, closed_port,
                                                                                  no_network):
    cache = tmp_path / "cache"
    fill_cache(mirror, cache)
    targets = pd.DataFrame([{"target": "cached", "source": "mast", "kic": str(KIC)},
                            {"target": "forgotten", "source": "mast", "kic": str(KIC_MANY)}])
    config = {"targets": "t.csv", "results": "r",
              "mast": {"cache_dir": str(cache), "base_url": f"http://127.0.0.1:{closed_port}/x", "offline": True}}
    lightcurves, _, _, status = ingest_batch(targets, config)
    status = status.set_index("target")
    assert status.loc["cached", "status"] != "failed", status.loc["cached", "reason"]
    assert status.loc["forgotten", "status"] == "failed"
    assert "KIC 6780873: not in the cache" in status.loc["forgotten", "reason"]
    assert "snakemake download" in status.loc["forgotten", "reason"]
    assert set(lightcurves["target"]) == {"cached"} and (lightcurves["target"] == "cached").sum() == 600
    assert no_network == []
