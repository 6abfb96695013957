"""The targets table: read once, checked once, and the per-target values the stages take from it."""

import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from phasemod.config import settings
from phasemod.survey import stages
from phasemod.survey.sources import load_target, simulator_spec
from phasemod import ids
from phasemod.survey import targets as targets_module
from phasemod.survey.targets import (
    TargetIdError,
    TargetsError,
    batch_count,
    batch_members,
    batch_of,
    batch_rv_files,
    check_target_id,
    write_batch_tables,
    observed_pulsators,
    primary_masses,
    read_targets,
    targets_from_kics,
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


def _ids(n, start=0):
    return [f"t{i}" for i in range(start, start + n)]


def test_batch_count_is_a_power_of_two_that_changes_only_when_the_survey_doubles():
    assert [batch_count(n, 10) for n in (0, 1, 10, 11, 20, 21, 40, 41, 80, 81)] == [1, 1, 1, 2, 2, 4, 4, 8, 8, 16]
    assert batch_count(2000, 50) == 64 and batch_count(7, 50) == 1


def test_batch_of_is_a_stable_hash_of_the_id_alone():
    # SHA-256, not the salted built-in hash: the same in every process and on every machine
    assert [batch_of(t, 64) for t in ("KIC9651065", "t0", "t1")] == [batch_of(t, 64) for t in ("KIC9651065", "t0", "t1")]
    assert batch_of("t0", 1) == 0
    # doubling splits each batch in two: b goes to b or b + n
    assert all(batch_of(t, 16) % 8 == batch_of(t, 8) for t in _ids(200))
    with pytest.raises(TargetIdError):
        batch_of("../x", 4)


def test_batches_cover_every_row_once_in_the_table_order():
    table = pd.DataFrame({"target": _ids(23)[::-1]})
    batches = batch_members(table, 10)
    assert set(batches) <= {"0000", "0001", "0002", "0003"}
    rows = [t for b in batches.values() for t in b["target"]]
    assert sorted(rows) == sorted(table["target"]) and len(rows) == len(set(rows))
    for b in batches.values():  # within a batch, the table's order
        assert list(b.index) == sorted(b.index)
    # on average about batch_size * n / (batch_size * batch_count) targets a batch, never an empty batch listed
    assert all(len(b) for b in batches.values())
    assert list(batch_members(table.iloc[:0], 10)) == ["0000"]


def test_membership_is_stable_when_rows_are_added_removed_or_reordered():
    table = pd.DataFrame({"target": _ids(60), "x": range(60)})
    before = {t: name for name, b in batch_members(table, 10).items() for t in b["target"]}
    rng = np.random.default_rng(1)
    shuffled = table.iloc[rng.permutation(len(table))]
    grown = pd.concat([table.iloc[:30], pd.DataFrame({"target": ["new_a", "new_b"], "x": [0, 1]}), table.iloc[30:]])
    shrunk = table.drop(index=[3, 17])
    for changed in (shuffled, grown, shrunk):  # 60, 62 and 58 targets of size 10: 8 batches each time
        after = {t: name for name, b in batch_members(changed, 10).items() for t in b["target"]}
        assert {t: after[t] for t in before if t in after} == {t: before[t] for t in after if t in before}


def test_batch_tables_are_written_only_when_their_rows_change(tmp_path):
    rows = "".join(f"t{i},simulate,{i}.50\n" for i in range(12))
    targets = _write(tmp_path, "# documentation\ntarget,source,porb\n" + rows)
    out = tmp_path / "batches"
    names = write_batch_tables(targets, out, 4)
    assert names == list(batch_members(read_targets(targets), 4))
    files = {n: out / n / "targets.csv" for n in names}
    # cells copied as text ("0.50", not 0.5), rows in the table's order, every target once
    lines = [ln for f in files.values() for ln in f.read_text().splitlines()[1:]]
    assert all(f.read_text().startswith("target,source,porb\n") for f in files.values())
    assert sorted(lines) == sorted(rows.splitlines())
    for f in files.values():
        ids = [int(t[1:]) for t in read_targets(f)["target"]]
        assert ids == sorted(ids)
    for f in files.values():  # an old time stamp, so that a rewrite would show
        os.utime(f, ns=(1, 1))
    # reordered rows and columns: no file rewritten
    lines = rows.splitlines()[::-1]
    _write(tmp_path, "source,target,porb\n" + "".join(f"{ln.split(',')[1]},{ln.split(',')[0]},{ln.split(',')[2]}\n"
                                                        for ln in lines))
    assert write_batch_tables(targets, out, 4) == names
    assert all(f.stat().st_mtime_ns == 1 for f in files.values())
    # one more star (still 4 batches): only its batch's file is rewritten
    _write(tmp_path, "target,source,porb\n" + rows + "zz_new,simulate,3\n")
    new_batch = next(n for n, b in batch_members(read_targets(targets), 4).items() if "zz_new" in set(b["target"]))
    write_batch_tables(targets, out, 4)
    changed = {n for n, f in files.items() if f.exists() and f.stat().st_mtime_ns != 1}
    assert changed <= {new_batch} and "zz_new" in set(read_targets(out / new_batch / "targets.csv")["target"])
    assert not list(out.rglob("*.tmp"))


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
    assert batch_rv_files(table) == [str(rv)]


# --------------------------------------------------------------------------
# Target ids name files: validated once, where the table is read (issue 20)
# --------------------------------------------------------------------------
HOSTILE_IDS = ["../../../../escape_rel", "/tmp/escape_abs", "./x", "a/b", "a\\b", "..", ".hidden", "-rf",
               "a..b", "x" * 101, "a b", "HD#123", "tab\tid", "é"]


@pytest.mark.parametrize("bad", HOSTILE_IDS)
def test_ids_that_could_escape_or_collide_are_refused_naming_the_row(tmp_path, bad):
    """An id that would write outside the results (or over another target's files) stops the survey at once."""
    path = tmp_path / "targets.csv"
    pd.DataFrame({"target": ["fine", bad], "source": "simulate"}).to_csv(path, index=False)
    with pytest.raises(TargetsError, match="row 2") as err:
        read_targets(path)
    assert repr(bad) in str(err.value)  # the id as written, never cut at a `#`
    with pytest.raises(TargetIdError, match="invalid target id"):
        check_target_id(bad)


def test_x_and_dot_slash_x_or_ids_equal_but_for_case_never_both_pass(tmp_path):
    with pytest.raises(TargetsError, match="row 2"):
        read_targets(_write(tmp_path, "target,source\nx,simulate\n./x,simulate\n"))
    # KIC1.npz and kic1.npz are one file on a case-insensitive disk (macOS, Windows shares)
    with pytest.raises(TargetsError, match="differ only in case.*'KIC1', 'kic1'"):
        read_targets(_write(tmp_path, "target,source\nKIC1,simulate\nkic1,simulate\n"))


def test_one_id_rule_in_one_place():
    # the survey's table and every other package (the simulator's hare catalogues, the candidate pages)
    # check ids with the same function: no second copy of the pattern that could drift
    assert targets_module.check_target_id is ids.check_target_id
    assert targets_module.TARGET_ID_PATTERN is ids.TARGET_ID_PATTERN
    source = Path(targets_module.__file__).read_text()
    assert "re.compile" not in source and "A-Za-z0-9" not in source


def test_ordinary_catalogue_names_pass():
    for good in ["KIC9651065", "kplr000757076", "HD_123", "2MASS_J1234+5678-9", "V1.2", "007", "NA", "x" * 100]:
        assert check_target_id(good) == good


def test_stage_functions_refuse_unchecked_ids_from_python(tmp_path):
    """A library caller who skips read_targets still cannot write outside the output folder."""
    rows = pd.DataFrame({"target": ["../escape", "ok"], "source": "simulate", "quarters": "1", "n_modes": 3})
    _, _, _, status = stages.ingest_batch(rows, {"seed": 1})
    st = status.set_index("target")
    assert st.loc["../escape", "status"] == "failed" and "invalid target id" in st.loc["../escape", "reason"]
    assert st.loc["ok", "status"] == "ok", st.loc["ok", "reason"]
    out = tmp_path / "figures" / "0000"
    limits = pd.DataFrame({"target": ["../escape"], "porb": [10.0], "asini_limit": [1.0], "m2_limit": [0.01]})
    figs = stages.figures_batch(limits, pd.DataFrame(), out)
    assert figs["status"].iloc[0] == "failed" and "invalid target id" in figs["reason"].iloc[0]
    assert not list(tmp_path.rglob("*.png")) and not (tmp_path / "figures" / "escape_limits.png").exists()


# --------------------------------------------------------------------------
# The table is data: no comment character, no NA guessing (issue 20)
# --------------------------------------------------------------------------
def test_hash_in_a_path_and_na_like_ids_are_kept_as_written(tmp_path):
    table = read_targets(_write(tmp_path, "target,source,path\nrun2,file,/data/run#2/lc.txt\n"
                                          "NA,simulate,\nNone,simulate,\nnull,simulate,\nnan,simulate,\n"))
    assert list(table["target"]) == ["run2", "NA", "None", "null", "nan"]  # not NaN, not "duplicates"
    assert table["path"].iloc[0] == "/data/run#2/lc.txt"  # not cut at the `#`
    assert table["path"].iloc[1] == "" and table["source"].iloc[1] == "simulate"


def test_only_comment_lines_above_the_header_are_skipped(tmp_path):
    doc = "# what this table is\n#   and where it comes from\n"
    table = read_targets(_write(tmp_path, doc + "target,source\na,simulate\n"))
    assert list(table.columns) == ["target", "source"] and list(table["target"]) == ["a"]
    # below the header a `#` line is a row like any other (here an invalid id, reported, not dropped)
    with pytest.raises(TargetsError, match="row 2.*'#b'"):
        read_targets(_write(tmp_path, doc + "target,source\na,simulate\n#b,simulate\n"))


def test_numbers_are_parsed_explicitly_and_bad_numbers_name_the_row(tmp_path):
    table = read_targets(_write(tmp_path, "target,source,porb,m1,pulsators,gaps,kic,quarters\n"
                                          "a,simulate,100,2.1,2,False,007,1-4\nb,simulate,,,1,,,\n"))
    assert table["porb"].iloc[0] == 100 and np.isnan(table["porb"].iloc[1])
    assert table["m1"].iloc[0] == 2.1 and list(table["pulsators"]) == [2, 1]
    assert table["gaps"].iloc[0] is False and table["gaps"].iloc[1] is None  # "False" would be truthy text
    assert table["kic"].iloc[0] == "007" and table["quarters"].iloc[0] == "1-4"  # text stays text
    with pytest.raises(TargetsError, match="row 2 \\(target 'b'\\): `porb` = 'ten' is not a number"):
        read_targets(_write(tmp_path, "target,source,porb\na,simulate,10\nb,simulate,ten\n"))


# --------------------------------------------------------------------------
# Mixed tables: columns of other sources never reach the simulator (issue 20)
# --------------------------------------------------------------------------
def test_simulated_rows_of_a_table_with_file_columns_are_simulated(tmp_path):
    """`time_format`/`flux_type` belong to `file` rows; a `simulate` row in the same table must still run."""
    table = read_targets(_write(tmp_path, "target,source,path,time_format,flux_type,quarters,porb,asini,n_modes\n"
                                          "sim,simulate,,,,1,50,30,3\n"
                                          "obs,file,nowhere.txt,bkjd,mag,,,,\n"))
    _, _, _, status = stages.ingest_batch(table, {"seed": 1})
    st = status.set_index("target")
    assert st.loc["sim", "status"] == "ok", st.loc["sim", "reason"]
    assert st.loc["obs", "status"] == "failed" and "nowhere.txt" in st.loc["obs", "reason"]


def test_an_empty_cell_is_not_given_and_takes_the_config_default(tmp_path):
    table = read_targets(_write(tmp_path, "target,source,quarters,noise_mmag,n_modes\nsim,simulate,1,,3\n"))
    config = settings({"seed": 1, "simulate": {"defaults": {"noise_mmag": 0.7}}})
    lc, _ = load_target(table.to_dict("records")[0], config)
    assert np.allclose(lc["flux_err"], 0.7)  # the config's default, not the simulator's 0.2
    # numbers written as text (a row built in Python) reach the simulator as numbers
    spec = simulator_spec({"target": "s", "source": "simulate", "porb": "50", "n_modes": "3", "gaps": "no",
                           "time_format": "", "kic": "123"})
    assert spec == {"porb": 50, "n_modes": 3, "gaps": False}


def test_targets_from_kics_round_trips_through_read_targets(tmp_path):
    table = targets_from_kics(["9651065", "KIC 5950759", 9651065, "kplr005950759", 8.0])
    assert list(table["target"]) == ["KIC9651065", "KIC5950759", "KIC8"]  # repeats dropped, order kept
    assert list(table["source"]) == ["mast"] * 3
    assert list(table["kic"]) == ["9651065", "5950759", "8"]
    path = tmp_path / "targets.csv"
    table.to_csv(path, index=False)
    pd.testing.assert_frame_equal(read_targets(path), table)


@pytest.mark.parametrize("bad", ["96510x5", "", "0", "-3", "1e12", 1.5])
def test_targets_from_kics_names_a_bad_id(bad):
    with pytest.raises(TargetsError, match=re.escape(repr(bad))):
        targets_from_kics(["9651065", bad])
