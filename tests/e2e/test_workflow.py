"""The Snakemake workflow end to end: mixed good and broken targets, reruns."""

import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from phasemod.simulate import simulate_star
from phasemod.simulate.writers import write_text_lightcurve
from phasemod.survey.targets import batch_members
from phasemod.tables import read_table

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"


def run_workflow(targets: Path, results: Path, *extra, batch_size=3):
    cmd = [str(SNAKEMAKE), *extra, "--config", f"targets={targets}", f"results={results}", f"batch_size={batch_size}"]
    if "--cores" not in extra:
        cmd[1:1] = ["--cores", "2"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def batch_with(targets: Path, target: str, batch_size=3) -> str:
    """The batch that ``target`` of the table ``targets`` falls in."""
    batches = batch_members(pd.read_csv(targets, dtype=str), batch_size)
    return next(name for name, rows in batches.items() if target in set(rows["target"]))


def planned_jobs(proc) -> set:
    """``{(rule, batch or None)}`` of the jobs a dry run (``-n``) would run."""
    text = proc.stdout + proc.stderr
    blocks = re.split(r"^(?:local)?rule (\w+):$", text, flags=re.M)
    jobs = set()
    for name, body in zip(blocks[1::2], blocks[2::2]):
        batch = re.search(r"wildcards: batch=(\d+)", body)
        jobs.add((name, batch.group(1) if batch else None))
    return jobs


@pytest.fixture(scope="module")
def survey(tmp_path_factory):
    root = tmp_path_factory.mktemp("survey")
    lc, _ = simulate_star(
        dict(porb=60.0, asini=80.0, e=0.2, varpi=1.0, phi_p=0.1, quarters="1-4", modes=[(14.0, 3.0, 0.0), (19.0, 2.0, 1.0)]),
        seed=1,
        target="textstar",
    )
    write_text_lightcurve(lc, root / "textstar.txt", time_format="bkjd", flux_type="mag")
    (root / "garbage.txt").write_text("this is not\na light curve\n")
    short = lc[lc["time"] < lc["time"].iloc[0] + 20]
    write_text_lightcurve(short, root / "short.txt")
    rows = [
        {"target": "sim_binary", "source": "simulate", "porb": 100.0, "asini": 60.0, "e": 0.3, "varpi": 2.0, "phi_p": 0.4,
         "quarters": "1-4", "spectrum": "radial3"},
        # a mixed table: the file row's format columns must not reach the simulated rows (issue 20)
        {"target": "textstar", "source": "file", "path": str(root / "textstar.txt"), "time_format": "bkjd",
         "flux_type": "mag"},
        {"target": "garbage", "source": "file", "path": str(root / "garbage.txt")},
        {"target": "missing", "source": "file", "path": str(root / "nowhere.txt")},
        {"target": "too_short", "source": "file", "path": str(root / "short.txt")},
        {"target": "sim_single", "source": "simulate", "quarters": "1-4", "noise_mmag": 0.5},
        {"target": "bad_source", "source": "telescope"},
    ]
    targets = root / "targets.csv"
    pd.DataFrame(rows).to_csv(targets, index=False)
    results = root / "results"
    run_workflow(targets, results)
    return targets, results


def test_every_target_gets_exactly_one_row_with_a_reason(survey):
    targets, results = survey
    cat = read_table(results / "catalogue" / "targets.parquet").set_index("target")
    assert sorted(cat.index) == sorted(["sim_binary", "textstar", "garbage", "missing", "too_short", "sim_single", "bad_source"])
    for binary in ("sim_binary", "textstar"):
        assert cat.loc[binary, "status"] == "binary", cat.loc[binary, "reason"]
    assert cat.loc["sim_single", "status"] == "not_detected", cat.loc["sim_single", "reason"]
    assert cat.loc["sim_binary", "peak_period"] == pytest.approx(100.0, rel=0.03)
    assert cat.loc["textstar", "peak_period"] == pytest.approx(60.0, rel=0.03)
    # every analysed target has detection limits on the period grid, and completeness cells
    limits = read_table(results / "catalogue" / "detection_limits.parquet")
    assert set(limits["target"]) == {"sim_binary", "textstar", "sim_single"}
    assert limits.groupby("target").size().eq(40).all()
    cells = read_table(results / "catalogue" / "completeness.parquet")
    assert set(cells["target"]) == {"sim_binary", "textstar", "sim_single"}
    assert (results / "figures" / "survey_limits.png").stat().st_size > 0
    assert (results / "figures" / "batches" / batch_with(targets, "sim_binary") / "sim_binary_limits.png").exists()
    # every fitted binary gets its orbit figure (delays and predicted RVs against time and phase)
    for binary in ("sim_binary", "textstar"):
        orbit = results / "figures" / "orbits" / batch_with(targets, binary) / f"{binary}_orbit.png"
        assert orbit.stat().st_size > 0
    figs = pd.concat([read_table(f) for f in (results / "batches").glob("*/status_figures.parquet")])
    assert set(figs["target"]) == {"sim_binary", "textstar", "sim_single"} and (figs["status"] == "ok").all()
    for bad, words in [("garbage", "garbage.txt"), ("missing", "nowhere.txt"), ("too_short", "span"), ("bad_source", "telescope")]:
        assert cat.loc[bad, "status"] == "failed"
        assert words in cat.loc[bad, "reason"], cat.loc[bad, "reason"]
    # provenance travels with the catalogue
    prov = read_table(results / "catalogue" / "targets.parquet").attrs["provenance"]
    assert prov["package"] == "phasemod" and len(prov["config_hash"]) == 64


def test_text_star_delays_follow_its_orbit(survey):
    _, results = survey
    delays = read_table(results / "catalogue" / "timedelays.parquet")
    mean = delays[(delays["target"] == "textstar") & (delays["mode"] == "mean")]
    from phasemod import orbit

    model = orbit.time_delay(mean["time"], 60.0, 80.0, 0.2, 1.0, 55000.0 + 0.1 * 60.0)
    assert pd.Series(model).corr(pd.Series(mean["tau"].to_numpy())) > 0.9


def test_rerun_with_same_config_does_nothing_and_a_fresh_run_is_identical(survey, tmp_path):
    """Same targets, same config, same seed: every catalogue value is the same, bit for bit.

    The survey is deterministic (every random draw is seeded from the seed and the target id;
    the catalogues hold no timings), so the comparison is exact: a relative tolerance (it was
    1e-5) would hide a draw that is not seeded, or an order that depends on the run.  The
    chain ``.npz`` files are compared by their own test.
    """
    targets, results = survey
    proc = run_workflow(targets, results)
    assert "Nothing to be done" in proc.stdout + proc.stderr
    fresh = tmp_path / "again"
    run_workflow(targets, fresh)
    names = sorted(p.name for p in (results / "catalogue").glob("*.parquet"))
    assert {"targets.parquet", "candidates.parquet", "injections.parquet"} <= set(names)
    assert sorted(p.name for p in (fresh / "catalogue").glob("*.parquet")) == names
    for name in names:
        a = read_table(results / "catalogue" / name)
        b = read_table(fresh / "catalogue" / name)
        assert not [c for c in a.columns if c == "seconds" or c.endswith("_seconds")], name  # no timings
        pd.testing.assert_frame_equal(a, b, check_exact=True, obj=f"catalogue/{name}")
        pa, pb = a.attrs["provenance"], b.attrs["provenance"]
        assert pa["config_hash"] == pb["config_hash"]
        assert {k: v for k, v in pa["config"].items() if k != "results"} == {
            k: v for k, v in pb["config"].items() if k != "results"
        }
    # and the population statistics drawn from them (seeded posterior draws, rule population)
    for path in sorted((results / "population").glob("*.parquet")):
        pd.testing.assert_frame_equal(read_table(path), read_table(fresh / "population" / path.name), check_exact=True,
                                      obj=f"population/{path.name}")


def test_bad_config_value_is_a_clear_error(survey, tmp_path):
    targets, _ = survey
    cmd = [str(SNAKEMAKE), "-n", "--config", f"targets={targets}", f"results={tmp_path}", "batch_size=0"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "batch_size" in proc.stdout + proc.stderr


def test_killed_run_restarts_without_redoing_finished_batches(tmp_path):
    import os
    import signal
    import time

    rows = [{"target": f"k{i}", "source": "simulate", "quarters": "1-2", "spectrum": "radial3"} for i in range(4)]
    targets = tmp_path / "targets.csv"
    pd.DataFrame(rows).to_csv(targets, index=False)
    results = tmp_path / "results"
    cmd = [str(SNAKEMAKE), "--cores", "1", "--config", f"targets={targets}", f"results={results}", "batch_size=1"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    # A job's benchmark file appears once the job has finished.
    batch = batch_with(targets, "k0", batch_size=1)
    first = results / "benchmarks" / "timedelays" / f"{batch}.tsv"
    deadline = time.time() + 300
    while not first.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    time.sleep(1.0)  # let Snakemake record the job as done
    os.killpg(proc.pid, signal.SIGKILL)  # the whole process group, mid-run
    proc.wait()
    assert first.exists(), "the first batch should have finished before the kill"
    assert not (results / "catalogue" / "targets.parquet").exists(), "the run should have been cut short"
    finished = {p: p.stat().st_mtime_ns for p in (results / "batches" / batch).glob("*.parquet")}
    # every stage of that batch up to the time delays
    assert {p.stem for p in finished} == {"lightcurves", "simulated_rvs", "star_info", "status_ingest", "filtered",
                                          "status_filter",
                                          "frequencies", "status_frequencies", "timedelays", "timedelay_info",
                                          "status_timedelays"}
    # no half-written file under a final name: everything that exists reads
    for path in (results / "batches").rglob("*.parquet"):
        read_table(path)
    # a killed Snakemake leaves its lock behind: README "restart after a kill"
    run_workflow(targets, results, "--unlock", batch_size=1)
    run_workflow(targets, results, "--cores", "1", batch_size=1)
    for path, mtime in finished.items():
        assert path.stat().st_mtime_ns == mtime, f"{path} was redone"
    cat = read_table(results / "catalogue" / "targets.parquet")
    assert sorted(cat["target"]) == ["k0", "k1", "k2", "k3"]
    assert cat["status"].isin(["binary", "long_period_candidate", "not_detected"]).all()


def test_catalogues_read_in_pandas_pyarrow_duckdb_and_export_to_fits_and_votable(survey, tmp_path):
    import duckdb
    import pyarrow.parquet as pq
    from astropy.table import Table

    from phasemod.survey.catalogue import export_table

    _, results = survey
    path = results / "catalogue" / "targets.parquet"
    n = len(pd.read_parquet(path))
    assert pq.read_table(path).num_rows == n
    con = duckdb.connect()
    counts = dict(con.execute(f"select status, count(*) from read_parquet('{path}') group by status").fetchall())
    assert counts["binary"] == 2 and counts["failed"] == 4 and counts["not_detected"] == 1
    # units travel in the Parquet field metadata ...
    schema = pq.read_schema(results / "catalogue" / "candidates.parquet")
    assert schema.field("asini").metadata[b"unit"] == b"s"
    assert schema.field("porb").metadata[b"unit"] == b"d"
    # ... and into FITS and VOTable for TOPCAT
    for suffix in (".fits", ".vot"):
        export_table(results / "catalogue" / "candidates.parquet", tmp_path / f"candidates{suffix}")
        back = Table.read(tmp_path / f"candidates{suffix}")
        assert str(back["asini"].unit) == "s" and str(back["mass_function"].unit) == "solMass"
        assert sorted(back["target"]) == ["sim_binary", "textstar"]


def test_changing_a_science_parameter_reruns_only_what_depends_on_it(survey, tmp_path):
    targets, results = survey
    extra = tmp_path / "stricter.yaml"
    extra.write_text("detect:\n  snr_threshold: 5.0\n")
    proc = run_workflow(targets, results, "-n", "--configfile", str(extra))
    jobs = set(re.findall(r"^(?:local)?rule (\w+):", proc.stdout + proc.stderr, flags=re.M))
    assert jobs == {"detect", "fit", "catalogue", "population", "recovery", "all"}, jobs


PER_BATCH = ("ingest", "filter", "frequencies", "timedelays", "detect", "fit")


def test_adding_stars_reruns_only_their_batches_and_reordering_reruns_nothing(tmp_path):
    """Issue 16, item 4: batches keyed by target id, each depending on its own rows only."""
    def star(target):
        return {"target": target, "source": "simulate", "quarters": "1-2", "spectrum": "radial3"}

    old = [f"inc_{i}" for i in range(6)]
    targets, results = tmp_path / "targets.csv", tmp_path / "results"
    pd.DataFrame([star(t) for t in old]).to_csv(targets, index=False)
    run_workflow(targets, results, batch_size=2)
    before = set(batch_members(pd.read_csv(targets), 2))
    stamps = {p: p.stat().st_mtime_ns for p in (results / "batches").rglob("*") if p.is_file()}

    # the same rows in another order: the batches keep their rows and their files, nothing to run
    pd.DataFrame([star(t) for t in old[::-1]]).to_csv(targets, index=False)
    jobs = planned_jobs(run_workflow(targets, results, "-n", batch_size=2))
    assert not jobs, jobs  # not even the catalogue: no batch file changed

    # two more stars (8 targets, still 4 batches): only the batches they fall in, and the merge
    new = ["added_1", "added_2"]
    pd.DataFrame([star(t) for t in old[:3] + new[:1] + old[3:] + new[1:]]).to_csv(targets, index=False)
    touched = {batch_with(targets, t, batch_size=2) for t in new}
    after = set(batch_members(pd.read_csv(targets), 2))
    assert before - touched and after == before | touched  # some batches untouched, none reshuffled
    jobs = planned_jobs(run_workflow(targets, results, "-n", batch_size=2))
    expected = {(rule, b) for rule in PER_BATCH for b in touched}
    assert jobs == expected | {("catalogue", None), ("population", None), ("recovery", None), ("all", None)}, \
        sorted(jobs, key=str)
    print(f"{len(old)} stars in {len(before)} batches; +2 stars in {sorted(touched)}: {len(jobs)} jobs planned")
    # the untouched batches' files were not rewritten (their targets tables included)
    for path, stamp in stamps.items():
        if path.parent.name not in touched:
            assert path.stat().st_mtime_ns == stamp, path


def test_kepler_survey_from_mast_through_a_loopback_archive(tmp_path, monkeypatch):
    """README "Run the Kepler survey from MAST", against a local copy of the archive layout."""
    from mast_mirror import MastMirror, build_mirror

    for var in ("http_proxy", "https_proxy", "all_proxy", "HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY"):
        monkeypatch.delenv(var, raising=False)
    kic = 9651065
    lc, _ = simulate_star(
        dict(porb=80.0, asini=60.0, e=0.2, varpi=1.0, phi_p=0.3, quarters="1-4", modes=[(14.0, 3.0, 0.0), (19.0, 2.0, 1.0)]),
        seed=2,
        target="mast",
    )
    build_mirror(tmp_path / "archive", {kic: lc})
    targets = tmp_path / "targets.csv"
    pd.DataFrame([{"target": "kic9651065", "source": "mast", "kic": kic},
                  {"target": "kic1", "source": "mast", "kic": 1}]).to_csv(targets, index=False)
    with MastMirror(tmp_path / "archive") as server:
        extra = tmp_path / "mast.yaml"
        extra.write_text(
            f"mast:\n  base_url: {server.base_url}\n  cache_dir: {tmp_path / 'cache'}\n  retries: 1\n  backoff: 0.1\n"
        )
        run_workflow(targets, tmp_path / "results", "--configfile", str(extra))
    cat = read_table(tmp_path / "results" / "catalogue" / "targets.parquet").set_index("target")
    assert cat.loc["kic9651065", "status"] == "binary", cat.loc["kic9651065", "reason"]
    assert cat.loc["kic9651065", "peak_period"] == pytest.approx(80.0, rel=0.03)
    assert cat.loc["kic1", "status"] == "failed" and "KIC 1" in cat.loc["kic1", "reason"]
    assert len(list((tmp_path / "cache").rglob("*_llc.fits"))) == 4  # the four quarters, cached


def test_html_report_holds_the_figures(survey, tmp_path):
    targets, results = survey
    report = tmp_path / "report.html"
    run_workflow(targets, results, "--report", str(report))
    html = report.read_text(errors="replace")
    assert "survey_limits" in html and "sim_binary_limits" in html and "sim_binary_completeness" in html


# --------------------------------------------------------------------------
# Hostile and unlucky inputs (issue 20)
# --------------------------------------------------------------------------
def _snakemake(targets, results, *extra):
    cmd = [str(SNAKEMAKE), "--cores", "1", *extra, "--config", f"targets={targets}", f"results={results}"]
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)


def test_a_target_id_that_climbs_out_of_the_results_stops_the_workflow_unwritten(tmp_path):
    targets = tmp_path / "targets.csv"
    pd.DataFrame([{"target": "fine", "source": "simulate", "quarters": "1"},
                  {"target": "../../../../escape_rel", "source": "simulate", "quarters": "1"}]).to_csv(targets, index=False)
    proc = _snakemake(targets, tmp_path / "deep" / "er" / "results")
    assert proc.returncode != 0
    assert "row 2" in proc.stderr and "escape_rel" in proc.stderr and "invalid target id" in proc.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["targets.csv"]


def test_a_survey_where_every_target_fails_still_gets_its_catalogue_and_a_failed_rerun_keeps_it(tmp_path):
    """No detection limits at all must not cost the catalogue; a corrupt batch file must not delete it."""
    targets = tmp_path / "targets.csv"
    pd.DataFrame([{"target": "gone1", "source": "file", "path": str(tmp_path / "nowhere1.txt")},
                  {"target": "gone2", "source": "file", "path": str(tmp_path / "nowhere2.txt")}]).to_csv(targets, index=False)
    results = tmp_path / "results"
    proc = _snakemake(targets, results)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cat = read_table(results / "catalogue" / "targets.parquet")
    assert sorted(cat["target"]) == ["gone1", "gone2"] and (cat["status"] == "failed").all()
    assert (results / "figures" / "survey_limits.png").stat().st_size > 0
    kept = {p: p.read_bytes() for p in [*(results / "catalogue").iterdir(), results / "figures" / "survey_limits.png"]}
    # a batch table corrupted after the fact (a full disk, a bad copy): the rerun fails ...
    (results / "batches" / "0000" / "candidates.parquet").write_bytes(b"PAR1 not really")
    proc = _snakemake(targets, results)
    assert proc.returncode != 0 and "candidates.parquet" in proc.stdout + proc.stderr
    # ... and the previous good catalogue is still there, byte for byte, with no temporary file beside it
    assert {p: p.read_bytes() for p in kept} == kept
    assert sorted((results / "catalogue").iterdir()) == sorted(p for p in kept if p.parent.name == "catalogue")


def test_validation_paths_with_spaces_and_shell_syntax_are_only_paths(survey, tmp_path):
    """A config value reaches the shell quoted: a space is part of the path, `$(...)` runs nothing."""
    targets, results = survey
    report = tmp_path / "my report" / "validation.md"
    figures = f"{tmp_path}/figures $(touch {tmp_path}/pwned)"
    extra = tmp_path / "validation.yaml"
    extra.write_text(f"validation:\n  report: '{report}'\n  figures: '{figures}'\n")
    run_workflow(targets, results, "validation", "--configfile", str(extra))
    assert not (tmp_path / "pwned").exists()
    assert "hare and hounds" in report.read_text().lower() or report.stat().st_size > 0
