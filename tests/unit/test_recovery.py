"""Hare-and-hounds scoring against hand-made catalogues."""

import numpy as np
import pandas as pd
import pytest

from phasemod import orbit
from phasemod.validation import scoring


def test_classification_and_pulls():
    targets = pd.DataFrame(
        [
            {"target": "b", "source": "simulate", "porb": 100.0, "asini": 50.0, "e": 0.3},
            {"target": "s", "source": "simulate", "porb": np.nan, "asini": np.nan, "e": np.nan},
            {"target": "missed", "source": "simulate", "porb": 300.0, "asini": 5.0, "e": 0.1},
            {"target": "real", "source": "file", "porb": np.nan, "asini": np.nan, "e": np.nan},
        ]
    )
    catalogue = pd.DataFrame({"target": ["b", "s", "missed", "real"], "status": ["binary", "binary", "not_detected", "binary"]})
    fm = float(orbit.mass_function(101.0, 48.0))
    candidates = pd.DataFrame(
        [
            {"target": "b", "porb": 101.0, "porb_err_minus": 0.5, "porb_err_plus": 2.0, "asini": 48.0, "asini_err_minus": 1.0,
             "asini_err_plus": 4.0, "e": 0.3, "e_err_minus": 0.1, "e_err_plus": 0.1, "mass_function": fm,
             "mass_function_err_minus": fm / 10, "mass_function_err_plus": fm / 10, "converged": True}
        ]
    )
    table = scoring.recovery_table(targets, catalogue, candidates).set_index("target")
    assert list(table.index) == ["b", "s", "missed"]  # only simulated targets are scored
    assert table.loc["b", "correct"] and not table.loc["s", "correct"] and not table.loc["missed", "correct"]
    # the error on the side of the truth: P above the truth uses err_minus, asini below uses err_plus
    assert table.loc["b", "porb_pull"] == pytest.approx(2.0)
    assert table.loc["b", "asini_pull"] == pytest.approx(-0.5)
    assert table.loc["b", "mass_function_true"] == pytest.approx(orbit.mass_function(100.0, 50.0))
    assert np.isnan(table.loc["missed", "porb_pull"])
    lines = scoring.summary_lines(table.reset_index())
    assert lines[0].startswith("hare and hounds: 1 of 3")


def test_recovery_table_is_the_score_table_in_short():
    # One definition of truth and of "correct" for the recovery table and the validation report.
    targets = pd.DataFrame(
        [
            {"target": "b", "source": "simulate", "porb": 100.0, "asini": 50.0},  # e not given: 0
            {"target": "flat", "source": "simulate", "porb": 80.0, "asini": 0.0},  # asini 0: single
            {"target": "gone", "source": "simulate", "porb": 30.0, "asini": 9.0, "e": 0.2},
        ]
    )
    catalogue = pd.DataFrame({"target": ["b", "flat"], "status": ["long_period_candidate", "not_detected"]})
    candidates = pd.DataFrame(
        [{"target": "b", "porb": 100.0, "asini": 50.0, "e": 0.1, "e_err_minus": 0.05, "e_err_plus": 0.05,
          "converged": True}]
    )
    table = scoring.recovery_table(targets, catalogue, candidates).set_index("target")
    scores = scoring.score_table(scoring.truth_table(targets), catalogue, candidates).set_index("target")
    assert (table["correct"] == scores["correct"]).all() and (table["true_binary"] == scores["is_binary"]).all()
    assert list(table["correct"]) == [True, True, False]  # a missing target is never correct
    assert table.loc["gone", "status"] == "missing"
    # the simulator's default e = 0 is the truth of a binary whose row gives none
    assert table.loc["b", "e_true"] == 0.0 and table.loc["b", "e_pull"] == pytest.approx(2.0)
    assert np.isnan(table.loc["flat", "porb_true"])  # a single star has no orbit
    assert scoring.classified_correctly(True, "binary") and not scoring.classified_correctly(False, "failed")
