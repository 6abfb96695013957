"""The catalogue merge streams the batch files (issue 18 item 5): the same catalogues, one batch in memory.

``merge_batches`` must write what the in-memory ``write_catalogues(gather(...))`` writes, every row of
every batch in batch order, with the types a ``pandas.concat`` gives and astropy header widths that hold
the longest string of any batch.
"""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pytest
from astropy.table import QTable

from phasemod.provenance import provenance
from phasemod.survey import catalogue
from phasemod.tables import read_table, stack_tables, write_table

EMPTY = pd.DataFrame({"target": pd.Series(dtype=str)})


def _write(frames, folder, name):
    paths = []
    for k, frame in enumerate(frames):
        paths.append(write_table(frame, folder / f"{k:04d}" / f"{name}.parquet", provenance(stage="test")))
    return paths


def test_stacked_files_hold_every_row_in_order_with_the_types_of_a_concat(tmp_path):
    a = pd.DataFrame({"target": ["a", "a"], "x": [1.5, 2.5], "n": [1, 2], "s": ["short", "x"]})
    c = pd.DataFrame({"target": ["c"], "x": [np.nan], "n": [3.5], "only_c": [True],
                      "s": ["a much longer string than any of batch a"]})
    d = pd.DataFrame({"target": ["d"], "x": [7.0], "n": [4.0], "s": [None]})  # a null string
    paths = _write([a, EMPTY, c, d], tmp_path, "t")
    out = stack_tables(paths, tmp_path / "stacked.parquet", provenance(stage="test"),
                       {"x": ("s", "a time"), "s": ("", "a label")})
    got = read_table(out)
    want = pd.concat([read_table(p) for p in paths if len(read_table(p))], ignore_index=True)
    assert list(got.columns) == list(want.columns) == ["target", "x", "n", "s", "only_c"]
    assert list(got["target"]) == ["a", "a", "c", "d"]
    np.testing.assert_array_equal(got["x"], [1.5, 2.5, np.nan, 7.0])
    np.testing.assert_array_equal(got["n"], [1.0, 2.0, 3.5, 4.0])  # integers promoted where another batch has floats
    assert got["n"].dtype == want["n"].dtype == np.float64
    assert list(got["s"].iloc[:3]) == ["short", "x", "a much longer string than any of batch a"]
    assert got["s"].iloc[3] is None
    assert bool(got["only_c"].iloc[2]) is True
    assert pd.isna(got["only_c"].iloc[0])
    # astropy reads every string whole (the header's width is the longest of any batch) and the units
    table = QTable.read(out)
    assert str(table["s"][2]) == "a much longer string than any of batch a"
    assert str(table["x"].unit) == "s" and table["s"].description == "a label"
    assert got.attrs["provenance"]["stage"] == "test"
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_nothing_to_stack_writes_the_empty_table(tmp_path):
    out = stack_tables(_write([EMPTY, EMPTY], tmp_path, "t"), tmp_path / "s.parquet")
    got = read_table(out)
    assert len(got) == 0 and list(got.columns) == ["target"]


def _batch(k, n, with_candidate):
    """One batch's tables, as the stages leave them: ``n`` targets, one of them fitted if ``with_candidate``."""
    ids = [f"b{k}t{i}" for i in range(n)]
    status = pd.DataFrame({"target": ids, "status": ["binary" if with_candidate and i == 0 else "not_detected"
                                                     for i in range(n)],
                           "stage": "fit", "reason": "", "seconds": 0.5 + k})
    stars = pd.DataFrame({"target": ids, "kic": pd.array([1000 * k + i for i in range(n)], dtype="Int64"),
                          "ra": np.nan, "dec": np.nan, "kepmag": 10.0 + k})
    freqs = pd.DataFrame({"target": np.repeat(ids, 3), "frequency": np.tile([12.0, 15.5, 20.1], n),
                          "use": np.tile([True, True, k % 2 == 0], n)})
    info = pd.DataFrame({"target": ids, "segment_length": 10.0, "segment_reason": "" if k else "short orbit",
                         "modes_left_out": "[]", "partners_fitted": "[]", "n_beats_removed": k, "beats": "[]"})
    det = pd.DataFrame({"target": ids, "n_segments": 140, "td_noise": 3.0 + k, "snr": np.linspace(1, 8, n),
                        "fap": 0.5, "peak_period": 100.0, "peak_amplitude": 5.0, "noise": 1.0, "m1": 1.8,
                        "detection_method": "coherent"})
    lim = pd.DataFrame({"target": np.repeat(ids, 4), "porb": np.tile([10.0, 100.0, 1000.0, 3000.0], n),
                        "asini_limit": np.tile([2.0, 5.0, 40.0, np.inf], n), "m2_limit": np.tile([0.01, 0.02, 0.1,
                                                                                                  np.inf], n)})
    delays = pd.DataFrame({"target": np.repeat(ids, 5), "mode": "mean", "time": np.tile(np.arange(5.0), n),
                           "tau": 1.0 * k, "tau_err": 2.0})
    cands = (pd.DataFrame({"target": [ids[0]], "porb": [100.0 + k], "asini": [50.0], "converged": [True]})
             if with_candidate else EMPTY)
    return {"status": status, "stars": stars, "frequencies": freqs, "timedelays": delays, "info": info,
            "detections": det, "limits": lim, "completeness": EMPTY, "candidates": cands, "injections": EMPTY}


def test_merged_catalogues_are_those_gathered_in_memory(tmp_path):
    batches = [_batch(0, 3, True), _batch(1, 2, False), _batch(2, 4, True)]
    names = list(batches[0])
    batch_paths = {name: _write([b[name] for b in batches], tmp_path / "batches", name) for name in names}
    prov = provenance(stage="catalogue")
    outputs = ["targets", *catalogue.STACKED]
    streamed = {name: tmp_path / "streamed" / f"{name}.parquet" for name in outputs}
    catalogue.merge_batches(batch_paths, streamed, prov, figure=tmp_path / "streamed" / "survey_limits.png")
    in_memory = {name: tmp_path / "memory" / f"{name}.parquet" for name in outputs}
    tables = catalogue.gather({name: [read_table(p) for p in batch_paths[name]] for name in names})
    catalogue.write_catalogues(tables, in_memory, prov, figure=tmp_path / "memory" / "survey_limits.png")
    for name in outputs:
        pd.testing.assert_frame_equal(read_table(streamed[name]), read_table(in_memory[name]), obj=name)
    targets = read_table(streamed["targets"])
    assert len(targets) == 9 and list(targets["target"]) == [t for b in batches for t in b["status"]["target"]]
    assert list(targets["kic"].iloc[3:5]) == [1000, 1001] and targets["kic"].dtype == "Int64"
    assert (targets.set_index("target").loc[["b0t0", "b2t0"], "status"] == "binary").all()
    assert list(read_table(streamed["candidates"])["porb"]) == [100.0, 102.0]
    assert len(read_table(streamed["timedelays"])) == 5 * 9
    assert (tmp_path / "streamed" / "survey_limits.png").stat().st_size > 0


def test_a_failed_merge_leaves_the_previous_catalogues(tmp_path):
    batches = [_batch(0, 2, True)]
    batch_paths = {name: _write([b[name] for b in batches], tmp_path / "batches", name) for name in batches[0]}
    outputs = ["targets", *catalogue.STACKED]
    paths = {name: tmp_path / "catalogue" / f"{name}.parquet" for name in outputs}
    catalogue.merge_batches(batch_paths, paths, provenance(stage="catalogue"))
    before = {p: p.read_bytes() for p in paths.values()}
    (tmp_path / "blocked").write_text("a file, not a folder")
    with pytest.raises(OSError):
        catalogue.merge_batches(batch_paths, paths, provenance(stage="again"), figure=tmp_path / "blocked" / "s.png")
    assert {p: p.read_bytes() for p in paths.values()} == before
    assert sorted(os.listdir(tmp_path / "catalogue")) == sorted(p.name for p in paths.values())
