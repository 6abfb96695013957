"""Nothing is lost to a file that cannot be written: fitted binaries and catalogues (issue 20)."""

import os

import pandas as pd
import pytest

from phasemod.provenance import provenance
from phasemod.simulate.delays import delay_curve
from phasemod.survey import catalogue, stages
from phasemod.tables import read_table

FAST = dict(n_chains=4, n_steps=1000, n_burn=1000, max_steps=4000, ess_target=200)


def _binary(name):
    table, _ = delay_curve(100.0, 60.0, 0.2, 1.0, 0.3, sigma=5.0, seed=1, name=name)
    return table.assign(mode="mean", target=name)


def test_a_fitted_binary_survives_files_that_cannot_be_written(tmp_path):
    """A folder left under the chain file's name (as a full or read-only disk would) costs the files, not the row.

    A Python caller's id that is no file name (``../escape``) is fitted too, and nothing lands outside.
    """
    ids = ["x", "../escape"]
    delays = pd.concat([_binary(t) for t in ids], ignore_index=True)
    status = pd.DataFrame({"target": ids, "status": "binary", "stage": "detect", "reason": "", "seconds": 0.0})
    chains, figures = tmp_path / "out" / "chains", tmp_path / "out" / "figures"
    (chains / "x.npz").mkdir(parents=True)  # the chain file cannot be created
    (figures / "x_orbit.png").mkdir(parents=True)  # nor the figure
    config = {"seed": 1, "m1": 1.8, "fit": FAST}
    cands, st = stages.fit_batch(delays, pd.DataFrame({"target": ids, "snr": 30.0}), status, config,
                                 chains_dir=chains, figures_dir=figures)
    assert list(st["status"]) == ["binary", "binary"], list(st["reason"])
    rows = cands.set_index("target")
    assert sorted(rows.index) == sorted(ids)
    assert abs(rows.loc["x", "porb"] - 100.0) < 5.0
    for target in ids:
        message = rows.loc[target, "fit_message"]
        assert "chains not written" in message and "orbit figure not written" in message, message
    assert "invalid target id" in rows.loc["../escape", "fit_message"]
    # nothing outside the output folders, no half-written file left behind
    assert not (tmp_path / "out" / "escape.npz").exists() and not list((tmp_path / "out").glob("escape*"))
    assert sorted(p.name for p in chains.iterdir()) == ["x.npz"] and (chains / "x.npz").is_dir()
    assert sorted(p.name for p in figures.iterdir()) == ["x_orbit.png"]


def _tables(n):
    status = pd.DataFrame({"target": [f"t{i}" for i in range(n)], "status": "failed", "stage": "ingest",
                           "reason": "ingest: no file", "seconds": 0.0})
    empty = pd.DataFrame({"target": pd.Series(dtype=str)})
    names = ["frequencies", "timedelays", "info", "detections", "limits", "completeness", "candidates", "injections"]
    return catalogue.gather({"status": [status], **{name: [empty] for name in names}})


def test_catalogues_are_written_all_or_nothing(tmp_path):
    """A rerun that fails half-way (here: the figure's folder is a file) leaves the previous catalogue whole."""
    tables = _tables(2)
    paths = {name: tmp_path / "catalogue" / f"{name}.parquet" for name in tables}
    # with no detection limits at all the figure is drawn (a note) and the catalogue written
    catalogue.write_catalogues(tables, paths, provenance(stage="catalogue"), figure=tmp_path / "figures" / "s.png")
    assert len(read_table(paths["targets"])) == 2 and (tmp_path / "figures" / "s.png").stat().st_size > 0
    before = {p: p.read_bytes() for p in paths.values()}
    (tmp_path / "blocked").write_text("a file, not a folder")
    with pytest.raises(OSError):
        catalogue.write_catalogues(_tables(3), paths, provenance(stage="catalogue"),
                                   figure=tmp_path / "blocked" / "s.png")
    assert {p: p.read_bytes() for p in paths.values()} == before
    assert sorted(os.listdir(tmp_path / "catalogue")) == sorted(p.name for p in paths.values())  # no temporaries


def test_a_detection_limit_figure_that_cannot_be_written_costs_that_figure_only(tmp_path):
    """A folder under one target's figure name (a full or read-only disk): that target's figure step fails
    with the reason, the other target's figure is written, and no temporary or half-written file is left."""
    porb = [10.0, 100.0, 1000.0]
    limits = pd.DataFrame({"target": ["a"] * 3 + ["b"] * 3, "porb": porb * 2, "asini_limit": [1.0, 5.0, 40.0] * 2,
                           "m2_limit": [0.01, 0.02, 0.1] * 2})
    out = tmp_path / "figures" / "0000"
    (out / "a_limits.png").mkdir(parents=True)
    status = stages.figures_batch(limits, pd.DataFrame(), out).set_index("target")
    assert status.loc["a", "status"] == "failed" and "limits figure not written" in status.loc["a", "reason"]
    assert status.loc["b", "status"] == "ok", status.loc["b", "reason"]
    assert sorted(p.name for p in out.iterdir()) == ["a_limits.png", "b_limits.png"]
    assert (out / "a_limits.png").is_dir() and (out / "b_limits.png").stat().st_size > 0


def test_a_figure_that_fails_half_way_leaves_no_file_under_its_name(tmp_path, monkeypatch):
    """The accident of a kill or a full disk during savefig: part of a PNG written, then an error."""
    def half_a_png(lim, path, target=None):
        with open(path, "wb") as fh:
            fh.write(b"\x89PNG\r\n\x1a\n")  # the signature and nothing else
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(stages.plots, "plot_detection_limit", half_a_png)
    limits = pd.DataFrame({"target": ["a"], "porb": [10.0], "asini_limit": [1.0], "m2_limit": [0.01]})
    out = tmp_path / "figures"
    status = stages.figures_batch(limits, pd.DataFrame(), out)
    assert status.loc[0, "status"] == "failed" and "No space left on device" in status.loc[0, "reason"]
    assert list(out.iterdir()) == []  # neither a_limits.png nor a temporary
