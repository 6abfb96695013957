"""A survey of 10^5 stars: per-target lookups by index, and targets too large for a batch job's memory.

Two accidents of scale (issue 20): the catalogue step filtered every table once per target
(targets x rows: 310 s for 10,000 targets, hours for 10^5), and one star with too many points
could take a whole batch job down with it when the job ran out of memory.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.survey import catalogue, stages


def _tables(n, n_freq=10, n_lim=40):
    """Per-batch tables of ``n`` not-detected targets, as the detect stage leaves them."""
    ids = np.array([f"star{i:06d}" for i in range(n)], dtype=object)
    status = pd.DataFrame({"target": ids, "status": "not_detected", "stage": "detect", "reason": "", "seconds": 0.1})
    freqs = pd.DataFrame({"target": np.repeat(ids, n_freq), "frequency": np.tile(np.linspace(10, 40, n_freq), n),
                          "use": np.tile(np.arange(n_freq) < 6, n)})
    info = pd.DataFrame({"target": ids, "segment_length": 10.0, "segment_reason": "", "modes_left_out": "[0.5]",
                         "partners_fitted": "[]", "n_beats_removed": 1})
    det = pd.DataFrame({"target": ids, "n_segments": 140, "td_noise": 3.0, "snr": np.linspace(1, 3, n), "fap": 0.5,
                        "peak_period": 100.0, "peak_amplitude": 5.0, "noise": 1.0, "m1": 1.8})
    lim = pd.DataFrame({"target": np.repeat(ids, n_lim), "porb": np.tile(np.geomspace(10, 3000, n_lim), n),
                        "asini_limit": np.tile(np.linspace(5, 50, n_lim), n) + np.repeat(np.arange(n), n_lim)})
    empty = pd.DataFrame({"target": pd.Series(dtype=str)})
    return {"status": [status], "frequencies": [freqs], "info": [info], "detections": [det], "limits": [lim],
            "timedelays": [empty], "completeness": [empty], "candidates": [empty], "injections": [empty]}


def test_the_catalogue_of_3000_targets_is_gathered_without_a_scan_per_target(monkeypatch):
    """3000 targets, 30,000 frequency and 120,000 limit rows: the old code compared every table's target
    column with each target in turn (~30 s here, 310 s at 10,000).  Counted, not timed: a comparison of
    a whole column with one target id is such a scan."""
    tables = _tables(3000)
    scans = []
    compare = pd.Series.__eq__

    def counting(self, other):
        if isinstance(other, str) and len(self) >= 3000:
            scans.append(other)
        return compare(self, other)

    monkeypatch.setattr(pd.Series, "__eq__", counting)
    targets = catalogue.gather(tables)["targets"][0]
    monkeypatch.undo()
    assert len(scans) < 50, f"{len(scans)} whole-column comparisons with one target id: a scan per target?"
    # and every target got its own rows, not a neighbour's
    assert list(targets["target"]) == list(tables["status"][0]["target"])
    assert (targets["n_modes"] == 5).all()  # 6 used, one left out
    np.testing.assert_array_equal(targets["asini_limit_min"], 5.0 + np.arange(3000))
    np.testing.assert_array_equal(targets["snr"], np.linspace(1, 3, 3000))


def test_target_rows_are_those_a_filter_finds():
    frame = pd.DataFrame({"target": ["b", "a", "b", "c", "a"], "x": [1, 2, 3, 4, 5]}, index=[10, 11, 12, 13, 14])
    rows = catalogue.TargetRows(frame)
    for t in ("a", "b", "c", "missing"):
        pd.testing.assert_frame_equal(rows(t), frame[frame["target"] == t])
    assert rows.first("b") == {"target": "b", "x": 1} and rows.first("missing") == {}
    assert len(catalogue.TargetRows(pd.DataFrame())("a")) == 0


def _simulated(target, quarters):
    return {"target": target, "source": "simulate", "quarters": quarters, "n_modes": 3}


def test_a_target_too_large_for_its_stage_is_a_failed_row_and_the_batch_goes_on():
    """A star over ingest.max_points fails with the reason at ingest; a table from a run with a larger cap, at filter."""
    targets = pd.DataFrame([_simulated("small", "1-2"), _simulated("large", "1-6")])
    config = {"seed": 3, "ingest": {"max_points": 12_000}}
    lightcurves, _, _, status = stages.ingest_batch(targets, config)
    by = status.set_index("target")
    assert by.loc["small", "status"] == "ok", by.loc["small", "reason"]
    assert by.loc["large", "status"] == "failed"
    assert "ingest: TooLarge:" in by.loc["large", "reason"] and "ingest.max_points = 12000" in by.loc["large", "reason"]
    assert set(lightcurves["target"]) == {"small"}
    n_small = int((lightcurves["target"] == "small").sum())
    # the same tables under a smaller cap: the filter stage refuses the star instead of running out of memory
    _, status = stages.filter_batch(lightcurves, status, {"ingest": {"max_points": n_small - 1}})
    by = status.set_index("target")
    assert by.loc["small", "status"] == "failed" and by.loc["small", "stage"] == "filter"
    assert f"{n_small} points, more than ingest.max_points" in by.loc["small", "reason"]
    assert by.loc["large", "stage"] == "ingest"  # carried through untouched
