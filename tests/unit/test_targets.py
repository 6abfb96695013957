"""The targets table: read once, checked once, and the per-target values the stages take from it."""

import pytest

from phasemod.survey.targets import (
    TargetsError,
    batch_rv_files,
    batch_slice,
    n_batches,
    observed_pulsators,
    primary_masses,
    read_targets,
    rv_paths,
)


def _write(tmp_path, text):
    path = tmp_path / "targets.csv"
    path.write_text(text)
    return path


def test_ids_are_text_and_duplicates_are_refused(tmp_path):
    table = read_targets(_write(tmp_path, "target,source\n007,simulate\n7,simulate\n"))
    assert list(table["target"]) == ["007", "7"]  # not both the number 7
    with pytest.raises(TargetsError, match="duplicate target ids \\['a'\\]"):
        read_targets(_write(tmp_path, "target,source\na,simulate\na,file\n"))
    with pytest.raises(TargetsError, match="no `target` column"):
        read_targets(_write(tmp_path, "name,source\na,simulate\n"))


def test_batches_cover_every_row_once(tmp_path):
    table = read_targets(_write(tmp_path, "target\n" + "\n".join(f"t{i}" for i in range(23)) + "\n"))
    assert n_batches(table, 10) == 3 and n_batches(table.iloc[:0], 10) == 1
    rows = [t for b in range(3) for t in batch_slice(table, f"{b:04d}", 10)["target"]]
    assert rows == list(table["target"])


def test_primary_masses_default_where_the_table_has_none(tmp_path):
    table = read_targets(_write(tmp_path, "target,m1\na,2.1\nb,\n"))
    assert primary_masses(table, 1.8) == {"a": 2.1, "b": 1.8}
    no_column = read_targets(_write(tmp_path, "target\na\n"))
    assert primary_masses(no_column, 1.7) == {"a": 1.7}


def test_pulsators_only_for_observed_stars(tmp_path):
    # a simulated row's `pulsators` is the hare's truth: the hound must find a PB2 by itself
    table = read_targets(_write(tmp_path, "target,source,pulsators\nsim,simulate,2\nobs,file,2\nobs1,file,\n"))
    assert observed_pulsators(table) == {"obs": 2}


def test_rv_files_blank_and_missing_paths(tmp_path):
    rv = tmp_path / "rv.txt"
    rv.write_text("55000 1.0 0.1\n")
    table = read_targets(_write(tmp_path, f"target,rv_path,rv2_path\na,{rv},\nb, ,{tmp_path / 'absent.txt'}\n"))
    paths = rv_paths(table)
    assert paths["a"] == {"rv_path": str(rv), "rv2_path": None}
    assert paths["b"]["rv_path"] is None
    # the fit rule lists only files that exist; a missing one fails its own target in the fit stage
    assert batch_rv_files(table, "0000", 10) == [str(rv)]
