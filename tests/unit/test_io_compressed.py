"""Compressed text inputs (gzip, xz, bzip2) read exactly as the plain file, and bad ones fail clearly."""

import bz2
import gzip
import lzma

import numpy as np
import pandas as pd
import pytest

from phasemod.io import IngestError, read_lightcurve
from phasemod.io.compressed import compression_of, read_text_bytes
from phasemod.io.rv import RVError, read_rv
from phasemod.simulate import simulate_star


@pytest.fixture(scope="module")
def text_lightcurve(tmp_path_factory):
    lc, _ = simulate_star(dict(modes=[(15.0, 2.0, 0.3)], noise_mmag=0.2, quarters="1-3"), seed=4, target="gz")
    path = tmp_path_factory.mktemp("lc") / "star.txt"
    np.savetxt(path, np.column_stack([lc["time"], 1 + 1e-3 * lc["flux"]]), fmt="%.9f")
    return path


@pytest.mark.parametrize("name, module", [("gzip", gzip), ("xz", lzma), ("bzip2", bz2)])
def test_compressed_light_curves_read_as_the_plain_file(text_lightcurve, tmp_path, name, module):
    packed = tmp_path / "star.dat"  # the name says nothing: the first bytes tell
    packed.write_bytes(module.compress(text_lightcurve.read_bytes()))
    assert compression_of(packed.read_bytes()[:6]) == name
    plain, got = read_lightcurve(text_lightcurve), read_lightcurve(packed)
    pd.testing.assert_frame_equal(plain.reset_index(drop=True), got.reset_index(drop=True))


def test_compressed_rv_file(tmp_path):
    rows = "55000.1 12.5 0.4\n55003.7 -8.1 0.5\n55010.2 3.3 0.4\n"
    (tmp_path / "rv.txt").write_text(rows)
    (tmp_path / "rv.txt.gz").write_bytes(gzip.compress(rows.encode()))
    pd.testing.assert_frame_equal(read_rv(tmp_path / "rv.txt")[["time", "rv", "rv_err"]],
                                  read_rv(tmp_path / "rv.txt.gz")[["time", "rv", "rv_err"]])


def test_a_truncated_compressed_file_is_a_clear_error(text_lightcurve, tmp_path):
    packed = lzma.compress(text_lightcurve.read_bytes())
    bad = tmp_path / "star.txt.xz"
    bad.write_bytes(packed[: len(packed) // 2])
    with pytest.raises(IngestError, match="corrupt or truncated xz"):
        read_lightcurve(bad)
    (tmp_path / "rv.txt.xz").write_bytes(packed[:40])
    with pytest.raises(RVError, match="cannot read"):
        read_rv(tmp_path / "rv.txt.xz")


def test_decompression_is_capped(tmp_path):
    bomb = tmp_path / "bomb.txt.gz"
    bomb.write_bytes(gzip.compress(b"0" * 1_000_000))  # 1 MB from ~1 kB
    assert len(read_text_bytes(bomb)) == 1_000_000
    with pytest.raises(ValueError, match="more than 1000 bytes"):
        read_text_bytes(bomb, limit=1000)


def test_an_rv_file_that_inflates_to_megabytes_is_refused_before_it_is_held(tmp_path):
    # An RV file is read whole: a 180-kB .gz of 200 MB (the light curves' cap) would have been decoded,
    # split and parsed in memory, gigabytes in a fit job; RV files are capped at 10 MB (~300,000 epochs)
    row = b"55000.1 12.5 0.4\n"
    bomb = tmp_path / "rv.txt.gz"
    with gzip.open(bomb, "wb") as fh:
        for _ in range(12):
            fh.write(row * (1_000_000 // len(row) + 1))
    with pytest.raises(RVError, match="cannot read .*more than 10000000 bytes"):
        read_rv(bomb)
    junk = tmp_path / "rv_one_line.txt"
    junk.write_bytes(b"1 " * 1_000_000)  # 2 MB, no newline
    with pytest.raises(RVError, match="a line longer than 65536 characters"):
        read_rv(junk)
