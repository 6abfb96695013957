"""Catalogue files: every reader sees the same values, and astropy sees the units too."""

import warnings

import astropy.units as u
import duckdb
import numpy as np
import pandas as pd
import pytest
from astropy.table import QTable

from phasemod.survey.catalogue import CANDIDATE_COLUMNS, FREQUENCY_COLUMNS
from phasemod.tables import read_table, write_table


@pytest.fixture
def candidates(tmp_path):
    df = pd.DataFrame({
        "target": ["KIC9651065", "hare_1", None],
        "porb": [272.1, 12.5, np.nan],
        "asini": [184.0, 15.0, np.nan],
        "mass_function": [0.0909, 0.02, np.nan],
        "k1": [13.06, 7.9, np.nan],
        "n_segments": [145, 140, 0],
        "converged": [True, False, True],
    })
    path = write_table(df, tmp_path / "candidates.parquet", {"stage": "catalogue", "config": {"m1": 1.8}},
                       CANDIDATE_COLUMNS)
    return df, path


def test_astropy_reads_quantities_with_the_catalogue_units(candidates):
    df, path = candidates
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no guessed string widths, no unparseable units
        table = QTable.read(path)
    assert table["porb"].unit == u.day and table["asini"].unit == u.s
    assert table["mass_function"].unit == u.solMass and table["k1"].unit == u.km / u.s
    # the values are the numbers written, now with units: 272.1 d is 2.351e7 s
    assert table["porb"][0].to(u.s).value == pytest.approx(272.1 * 86400)
    assert table["porb"].info.description == CANDIDATE_COLUMNS["porb"][1]
    assert list(table["target"][:2]) == ["KIC9651065", "hare_1"] and table["target"][2] == "None"
    assert table.meta["phasemod"] == {"stage": "catalogue", "config": {"m1": 1.8}}


def test_frequencies_in_cycles_per_day_are_one_over_day_for_astropy(tmp_path):
    path = write_table(pd.DataFrame({"target": ["x"], "frequency": [13.95]}), tmp_path / "f.parquet",
                       columns=FREQUENCY_COLUMNS)
    freq = QTable.read(path)["frequency"]
    assert freq.unit == 1 / u.day and freq[0].to(u.uHz).value == pytest.approx(13.95 / 86400 * 1e6)


def test_pandas_and_duckdb_read_the_same_values(candidates):
    df, path = candidates
    back = read_table(path)
    pd.testing.assert_frame_equal(back, df)
    assert back.attrs["provenance"]["stage"] == "catalogue"
    rows = duckdb.sql(f"select target, porb from '{path}' where porb > 100").fetchall()
    assert rows == [("KIC9651065", 272.1)]
