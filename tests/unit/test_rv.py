"""RV files: formats, time systems and clear errors (phasemod.io.rv); the real KIC 6780873 and 10080943 RVs."""

from pathlib import Path

import numpy as np
import pytest

from phasemod.constants import BKJD_TO_CATALOGUE
from phasemod.io.canonical import LightCurveError
from phasemod.io.rv import RVError, make_rv_table, read_rv

DATA = Path(__file__).resolve().parents[2] / "data" / "examples"


def write(tmp_path, text, name="star_rv.txt"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_comma_and_whitespace_give_the_same_table(tmp_path):
    a = read_rv(write(tmp_path, "56526.8571,8.9,0.3\n56533.9349,-26.81,0.13\n", "a.txt"))
    b = read_rv(write(tmp_path, "# t rv err\n56533.9349  -26.81 0.13\n56526.8571\t8.9 0.3\n", "b.txt"))
    assert list(a.columns) == ["time", "rv", "rv_err"]
    np.testing.assert_array_equal(a.to_numpy(), b.to_numpy())  # b is sorted by time on reading
    assert a["rv"].iloc[0] == 8.9 and a["rv_err"].iloc[1] == 0.13


@pytest.mark.parametrize("offset, fmt", [(2400000.0, "bjd"), (0.0, "bjd-2400000"), (-BKJD_TO_CATALOGUE, "bkjd")])
def test_time_systems_are_detected_and_converted(tmp_path, offset, fmt):
    t = np.array([55000.25, 55010.5, 55300.75])
    text = "".join(f"{ti + offset:.6f} {v} 0.5\n" for ti, v in zip(t, [1.0, -2.0, 3.0]))
    df = read_rv(write(tmp_path, text))
    np.testing.assert_allclose(df["time"], t, atol=1e-6)
    assert df.attrs["provenance"]["time_format"] == fmt


def test_explicit_time_format_overrides_detection(tmp_path):
    # BKJD times of 1000-1600 d would also be read as BKJD by detection; BJD-2400000 forces no shift
    p = write(tmp_path, "55000.0 1 0.5\n55001.0 2 0.5\n")
    assert read_rv(p, time_format="bjd-2400000")["time"].iloc[0] == 55000.0


@pytest.mark.parametrize("text, words", [
    ("55000.0 1.0 0.5\n55001.0 x 0.5\n", ["line 2"]),
    ("55000.0 1.0\n55001.0 2.0\n", ["3 columns", "found 2"]),
    ("55000.0 1.0 0.5\n55001.0 2.0 0.0\n", ["positive", "row 2"]),
    ("55000.0 1.0 0.5\n55001.0 2.0 0.5 7\n", ["line 2", "columns"]),
    ("3.0 1.0 0.5\n4.0 2.0 0.5\n", ["time format"]),
    ("55000.0 5e4 0.5\n", ["km/s"]),
    ("", ["no numeric"]),
])
def test_bad_files_raise_errors_naming_file_and_problem(tmp_path, text, words):
    p = write(tmp_path, text, "bad_rv.txt")
    with pytest.raises(RVError) as err:
        read_rv(p)
    msg = str(err.value)
    assert "bad_rv.txt" in msg
    for w in words:
        assert w in msg, msg
    assert isinstance(err.value, LightCurveError)  # same family as light-curve errors


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(RVError, match="not found"):
        read_rv(tmp_path / "nope.txt")
    p = tmp_path / "bin.txt"
    p.write_bytes(b"\x00\x01\x02")
    with pytest.raises(RVError, match="binary"):
        read_rv(p)


def test_make_rv_table_checks_arrays():
    with pytest.raises(RVError, match="NaN"):
        make_rv_table([55000.0, 55001.0], [1.0, np.nan], [0.1, 0.1], name="sim")
    df = make_rv_table([55001.0, 55000.0], [1.0, 2.0], [0.1, 0.2])
    assert df["time"].tolist() == [55000.0, 55001.0] and df["rv"].tolist() == [2.0, 1.0]


def test_real_rv_files():
    path = DATA / "kic6780873_JDrv.txt"
    df = read_rv(path)
    assert len(df) == 9 and df["time"].iloc[0] == 56526.8571 and df["rv"].iloc[0] == 8.9
    assert df["rv_err"].between(0.1, 0.5).all()
    for star in "ab":
        d = read_rv(DATA / f"kic10080943{star}_JDrv.txt")
        assert len(d) == 24 and d["time"].between(55700, 57000).all()
    # the two components move in antiphase: strongly anti-correlated velocities at common epochs
    a, b = read_rv(DATA / "kic10080943a_JDrv.txt"), read_rv(DATA / "kic10080943b_JDrv.txt")
    np.testing.assert_allclose(a["time"], b["time"], atol=1e-3)
    assert np.corrcoef(a["rv"], b["rv"])[0, 1] < -0.95
