"""TESS download (phasemod.io.mast.download_tess_lightcurves) against the loopback archive (tests/mast_mirror.py).

The mirror lays the files out in the archive's TESS layout (SPOC per sector under tid/, the TESS-SPOC
and QLP FFI light curves under hlsps/), with decoy target-pixel files; nothing leaves 127.0.0.1.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from mast_mirror import MastMirror, build_tess_mirror, fake_tess_lightcurve, tess_folder  # noqa: E402

from phasemod.io import read_lightcurve  # noqa: E402
from phasemod.io.mast import (  # noqa: E402
    MANIFEST_NAME,
    DownloadError,
    download_targets,
    download_tess_lightcurves,
    normalize_tic,
    parse_tess_listing,
    split_settings,
    tess_sector_url,
)

TIC = 261136679  # SPOC 2-min in sectors 14 and 15, TESS-SPOC in 16, QLP in 14-16 and 60
TIC_FAST = 38846515  # SPOC 20-s and 2-min in sector 40
FAST = dict(timeout=(2.0, 5.0), retries=2, backoff=0.02)


@pytest.fixture(autouse=True)
def _no_proxy(monkeypatch):
    for var in ("http_proxy", "https_proxy", "all_proxy", "HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY"):
        monkeypatch.delenv(var, raising=False)


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    root = tmp_path_factory.mktemp("tess-archive")
    stars = {
        TIC: {
            "spoc": fake_tess_lightcurve(TIC, (14, 15), 120.0),
            "tess-spoc": fake_tess_lightcurve(TIC, (16,), 1800.0, days=8.0),
            "qlp": fake_tess_lightcurve(TIC, (14, 15, 16, 60), 600.0, days=8.0),
        },
        TIC_FAST: {"spoc": fake_tess_lightcurve(TIC_FAST, (40,), 120.0, days=2.0)},
    }
    fast = fake_tess_lightcurve(TIC_FAST, (40,), 20.0, days=1.0)
    files = build_tess_mirror(root, stars)
    from phasemod.simulate.writers import write_tess_fits  # the 20-s file beside the 2-min one

    write_tess_fits(fast, tess_folder(root, TIC_FAST, 40, "spoc"), TIC_FAST, "spoc")
    build_tess_mirror(root, {})  # re-index
    return root, files


def settings(mirror, **extra):
    return dict(tess_base_url=mirror.tess_base_url, hlsp_base_url=mirror.hlsp_base_url, **FAST, **extra)


def test_names_and_addresses():
    assert normalize_tic("TIC 261136679") == normalize_tic("261136679.0") == TIC
    with pytest.raises(DownloadError):
        normalize_tic("KIC 5")
    assert tess_sector_url(TIC, 14, "spoc", "https://a/missions/tess") == \
        "https://a/missions/tess/tid/s0014/0000/0002/6113/6679/"
    assert tess_sector_url(TIC, 14, "tess-spoc", hlsp_base_url="https://a/hlsps") == \
        "https://a/hlsps/tess-spoc/s0014/target/0000/0002/6113/6679/"
    assert tess_sector_url(TIC, 60, "qlp", hlsp_base_url="https://a/hlsps") == \
        "https://a/hlsps/qlp/s0060/0000/0002/6113/6679/"
    html = ('<a href="tess2019199201929-s0014-0000000261136679-0150-s_lc.fits">x</a>'
            '<a href="tess2019199201929-s0014-0000000261136679-0150-s_tp.fits">x</a>'
            '<a href="tess2019199201929-s0014-0000000261136679-0150-a_fast-lc.fits">x</a>'
            '<a href="tess2019199201929-s0014-0000000000000001-0150-s_lc.fits">x</a>')
    assert parse_tess_listing(html, TIC, "spoc") == ["tess2019199201929-s0014-0000000261136679-0150-s_lc.fits"]
    assert len(parse_tess_listing(html, TIC, "spoc", fast=True)) == 2
    kepler, tess = split_settings({"base_url": "k", "tess_base_url": "t", "tess_sectors": "1-3", "retries": 1})
    assert kepler == {"base_url": "k", "retries": 1} and tess == {"tess_base_url": "t", "sectors": "1-3", "retries": 1}


def test_one_product_per_sector_cached_and_offline(archive, tmp_path):
    root, _ = archive
    cache = tmp_path / "cache"
    with MastMirror(root) as mirror:
        got = download_tess_lightcurves(TIC, cache, sectors="13-16", **settings(mirror))
        # SPOC 2-min where it exists, the TESS-SPOC FFIs before QLP in sector 16, nothing in 13
        assert got.sectors == {14: "spoc", 15: "spoc", 16: "tess-spoc"}
        assert got.n_downloaded == 3 and got.n_failed == 0
        assert not any("_tp" in r.name for r in mirror.file_requests())
        n_requests = len(mirror.records)
        again = download_tess_lightcurves(TIC, cache, sectors="14-16", **settings(mirror))
        assert again.n_cached == 3 and again.n_downloaded == 0 and len(mirror.records) == n_requests
    manifest = json.loads((cache / f"tic{TIC:016d}" / MANIFEST_NAME).read_text())
    assert manifest["complete"] and manifest["sectors_searched"] == [13, 14, 15, 16]
    assert set(manifest["files"].values()) == set(got.sha256.values())
    # offline: the cache only, no server at all
    offline = download_tess_lightcurves(TIC, cache, sectors="14-16", offline=True, **settings(mirror))
    assert sorted(p.name for p in offline.paths) == sorted(p.name for p in got.paths)
    with pytest.raises(DownloadError, match="not in the cache .* run `snakemake download`"):
        download_tess_lightcurves(TIC, cache, sectors="14-20", offline=True, **settings(mirror))
    lc = read_lightcurve(got.paths, min_span_days=0, clip_sigma=None)
    assert dict(lc.groupby("sector")["cadence"].first()) == {14: 120.0, 15: 120.0, 16: 1800.0}


def test_ffi_only_sectors_qlp_and_the_fast_cadence(archive, tmp_path):
    root, _ = archive
    with MastMirror(root) as mirror:
        got = download_tess_lightcurves(TIC, tmp_path, sectors=[60], **settings(mirror))
        assert got.sectors == {60: "qlp"} and got.paths[0].name.startswith("hlsp_qlp_tess_ffi_s0060")
        fast = download_tess_lightcurves(TIC_FAST, tmp_path / "fast", sectors=[40], fast=True, **settings(mirror))
        names = sorted(p.name for p in fast.paths)
        assert len(names) == 2 and names[0].endswith("-a_fast-lc.fits") and names[1].endswith("-s_lc.fits")
    lc = read_lightcurve(fast.paths, min_span_days=0, clip_sigma=None)
    assert set(lc["cadence"]) == {20.0}  # one file per sector: the 20-s one
    assert "shortest cadence" in lc.attrs["provenance"]["ignored"][0]["reason"]


def test_not_observed_and_broken_archive(archive, tmp_path):
    root, _ = archive
    with MastMirror(root) as mirror:
        with pytest.raises(DownloadError, match="no TESS light curves for TIC 5 in sectors 14-15"):
            download_tess_lightcurves(5, tmp_path, sectors="14-15", **settings(mirror))
        # a listing that keeps failing is an error, not "not observed"
        mirror.fault("6679", "status", times=None, code=500)
        with pytest.raises(DownloadError, match="could not be listed.*HTTP 500"):
            download_tess_lightcurves(TIC, tmp_path, sectors=[14], **settings(mirror))


def test_retries_and_a_corrupt_transfer(archive, tmp_path):
    root, files = archive
    name = next(p.name for p in files[TIC] if "-s0014-" in p.name and p.name.startswith("tess"))
    with MastMirror(root) as mirror:
        mirror.fault(name, "status", times=1, code=503, retry_after="0")
        mirror.fault(name, "flip", times=1)
        got = download_tess_lightcurves(TIC, tmp_path, sectors=[14], **settings(mirror))
        assert [r.fault for r in mirror.file_requests(name)] == ["status", "flip", ""]
    assert got.n_downloaded == 1 and any("corrupt, fetching once more" in m for m in got.messages)
    assert got.sha256[name] == __import__("hashlib").sha256((tess_folder(root, TIC, 14, "spoc") / name)
                                                            .read_bytes()).hexdigest()


def test_download_targets_reports_tess_stars(archive, tmp_path):
    root, _ = archive
    with MastMirror(root) as mirror:
        report = download_targets([], tmp_path, tics=[TIC, "TIC 5", "not-a-tic"], tic_sectors={TIC: "14"},
                                  tess_sectors="14-15", base_url="unused", **settings(mirror))
    report = report.set_index("tic")
    assert report.loc[TIC, "status"] == "ok" and report.loc[TIC, "files"] == 1
    assert report.loc[5, "status"] == "failed" and "no TESS light curves" in report.loc[5, "reason"]
    assert report["kic"].isna().all() and np.sum(report["status"] == "failed") == 2
