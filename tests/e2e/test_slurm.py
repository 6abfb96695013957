"""The SLURM profile on a real scheduler: every job goes through SLURM, and the
catalogues equal those of a local run of the same survey.

Needs a SLURM cluster that answers (`bash .ci/slurm.sh up` starts a one-node
one on this machine; CI does that); skipped otherwise, except where
``PHASEMOD_REQUIRE_SLURM=1`` (``.ci/run`` sets it when ``CI=true``): there a
cluster that did not start fails these tests instead of skipping them.  The profile's own
consistency with the workflow's rules is checked without SLURM.
"""

import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

from phasemod.survey.targets import batch_members
from phasemod.tables import read_table

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"
PROFILE_DIR = REPO / "profiles" / "slurm"
PROFILE = yaml.safe_load((PROFILE_DIR / "config.yaml").read_text())
GROUP = "survey_batch"
BATCH_SIZE = 2

# Two binaries and two single stars, 3 quarters each (~200 d): two batches (by target id).
TARGETS = pd.DataFrame(
    [
        {"target": "slurm_bin_a", "porb": 40.0, "asini": 60.0, "e": 0.1, "varpi": 1.0, "phi_p": 0.2},
        {"target": "slurm_bin_b", "porb": 90.0, "asini": 120.0, "e": 0.4, "varpi": 2.0, "phi_p": 0.7},
        {"target": "slurm_single_a"},
        {"target": "slurm_single_b"},
    ]
).assign(source="simulate", quarters="1-3", spectrum="typical")


def workflow_rules() -> dict[str, bool]:
    """Rule name -> whether it runs once per batch, read from rules/*.smk."""
    rules = {}
    for path in sorted((REPO / "rules").glob("*.smk")):
        text = path.read_text()
        # local rules (`download`) run where Snakemake runs, never as SLURM jobs
        local = set(re.findall(r"\w+", " ".join(re.findall(r"^localrules:\n((?:[ \t]+\w+,?\n)+)", text, flags=re.M))))
        blocks = re.split(r"^rule (\w+):\n", text, flags=re.M)
        for name, body in zip(blocks[1::2], blocks[2::2]):
            if name not in local:
                # a {batch} wildcard (not an expand() over all batches, written {{batch}})
                rules[name] = "batch_path(" in body or re.search(r"(?<!\{)\{batch\}(?!\})", body) is not None
    return rules


def slurm_skip_reason() -> str | None:
    """Why the SLURM test cannot run here, or None if a cluster answers."""
    hint = "start a one-node test cluster with `bash .ci/slurm.sh up` (as root)"
    if shutil.which("sinfo") is None:
        return f"no SLURM client (`sinfo` not found); {hint}"
    partition = PROFILE["default-resources"]["slurm_partition"]
    try:
        proc = subprocess.run(
            ["sinfo", "-h", "-N", "-p", partition, "-o", "%t"], capture_output=True, text=True, timeout=30
        )
    except subprocess.TimeoutExpired:
        return f"`sinfo` did not answer within 30 s; {hint}"
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [""])[-1]
        return f"no SLURM cluster answers (`sinfo` exit {proc.returncode}: {last}); {hint}"
    if "idle" not in proc.stdout.split():
        return f"SLURM partition '{partition}' has no idle node (states: {proc.stdout.split()}); {hint}"
    return None


#: Set to 1 by .ci/run in CI: no SLURM cluster there is a failure, not a skip.
REQUIRE_SLURM = "PHASEMOD_REQUIRE_SLURM"


def skip_or_fail(reason: str) -> None:
    """Skip (a developer's machine without SLURM), or fail where ``PHASEMOD_REQUIRE_SLURM=1`` (CI)."""
    if os.environ.get(REQUIRE_SLURM, "").strip() == "1":
        pytest.fail(f"{REQUIRE_SLURM}=1 (CI) but no SLURM cluster to test on: {reason}; "
                    "see the `slurm.sh:` lines before the tests and /var/tmp/phasemod-slurm/log/", pytrace=False)
    pytest.skip(reason)


def run_snakemake(targets: Path, results: Path, *extra: str) -> str:
    config = [f"targets={targets}", f"results={results}", f"batch_size={BATCH_SIZE}"]
    cmd = [str(SNAKEMAKE), "--config", *config, *extra]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{output[-4000:]}"
    return output


def test_profile_gives_every_rule_resources_and_groups_the_batch_stages():
    rules = workflow_rules()
    assert {"ingest", "filter", "frequencies", "timedelays", "catalogue"} <= set(rules)
    assert PROFILE["executor"] == "slurm"
    defaults = PROFILE["default-resources"]
    assert defaults["slurm_account"] and defaults["slurm_partition"]
    for name in rules:
        assert name in PROFILE["set-resources"], f"rule {name} has no set-resources in profiles/slurm"
        assert {"mem_mb", "runtime"} <= set(PROFILE["set-resources"][name]), name
    # every per-batch stage in the batch group, the all-batch catalogue outside it
    # (in it, it would join every batch into a single job)
    for name, per_batch in rules.items():
        assert (PROFILE["groups"].get(name) == GROUP) == per_batch, name
    # status without accounting, checked soon after submission
    assert PROFILE["slurm-status-command"] == "squeue"
    assert PROFILE["slurm-init-seconds-before-status-checks"] <= 10


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    reason = slurm_skip_reason()
    if reason:
        skip_or_fail(reason)
    root = tmp_path_factory.mktemp("slurm_survey")
    targets = root / "targets.csv"
    TARGETS.to_csv(targets, index=False)
    run_snakemake(targets, root / "local", "--cores", "2")
    logdir = root / "slurm_logs"
    output = run_snakemake(
        targets,
        root / "slurm",
        "--profile",
        str(PROFILE_DIR),
        "--slurm-logdir",
        str(logdir),
        "--slurm-keep-successful-logs",
    )
    return root, output, logdir


def test_every_job_ran_as_a_slurm_job(two_runs):
    root, output, logdir = two_runs
    submitted = dict(re.findall(r"submitted with SLURM jobid (\d+) \(log: (\S+?)\)\.?$", output, flags=re.M))
    # one job per group of batches, plus one per all-batch rule (catalogue,
    # recovery): not one per stage and batch
    batches = list(batch_members(TARGETS, BATCH_SIZE))
    n_batches = len(batches)
    n_global = sum(not per_batch for per_batch in workflow_rules().values())
    assert len(submitted) == math.ceil(n_batches / PROFILE["group-components"][GROUP]) + n_global, output[-3000:]

    # SLURM itself knows each job as completed (squeue shows finished jobs for MinJobAge)
    proc = subprocess.run(
        ["squeue", "--states=all", "-h", "-o", "%i|%T", "-j", ",".join(submitted)],
        capture_output=True,
        text=True,
        timeout=30,
    )
    states = dict(line.split("|") for line in proc.stdout.split())
    assert states == {job: "COMPLETED" for job in submitted}, proc.stdout + proc.stderr

    # each stage of each batch, and the catalogue, ran inside one of those jobs
    ran = set()
    for job, log in submitted.items():
        assert Path(log).parent.parent == logdir and Path(log).exists(), log
        chunks = re.split(r"^\s*rule (\w+):$", Path(log).read_text(), flags=re.M)
        for name, body in zip(chunks[1::2], chunks[2::2]):
            batch = re.search(r"wildcards: batch=(\d+)", body)
            ran.add((name, batch.group(1) if batch else None))
    rules = workflow_rules()
    expected = {(name, b) for name, per_batch in rules.items() if per_batch for b in batches}
    expected |= {(name, None) for name, per_batch in rules.items() if not per_batch}
    assert ran == expected


def test_slurm_catalogues_equal_the_local_ones(two_runs):
    root, _, _ = two_runs
    local = sorted(p.name for p in (root / "local" / "catalogue").glob("*.parquet"))
    slurm = sorted(p.name for p in (root / "slurm" / "catalogue").glob("*.parquet"))
    assert "targets.parquet" in local and slurm == local
    for name in local:
        a = read_table(root / "local" / "catalogue" / name)
        b = read_table(root / "slurm" / "catalogue" / name)
        pd.testing.assert_frame_equal(a, b, obj=f"catalogue/{name}")
    cat = read_table(root / "slurm" / "catalogue" / "targets.parquet")
    assert sorted(cat["target"]) == sorted(TARGETS["target"])
    assert (cat["status"] != "failed").all(), cat[["target", "status", "reason"]]


RUN_WITHOUT_SLURM = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--no-header", "-rA",
                     f"{__file__}::test_slurm_catalogues_equal_the_local_ones"]


@pytest.mark.parametrize("required, outcome", [("1", "1 error"), ("", "1 skipped")],
                         ids=["CI: a cluster that did not start fails", "a developer's machine: skips"])
def test_a_cluster_that_did_not_start_fails_ci_and_skips_elsewhere(tmp_path, required, outcome):
    """The accident: slurm.sh failed in CI, and the SLURM tests skipped silently (green CI, untested profile)."""
    empty = tmp_path / "bin"  # no sinfo on this PATH: as if SLURM was never installed
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k != REQUIRE_SLURM} | {"PATH": str(empty), REQUIRE_SLURM: required}
    proc = subprocess.run(RUN_WITHOUT_SLURM, cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    output = proc.stdout + proc.stderr
    assert outcome in output.splitlines()[-1], output[-2000:]
    assert "no SLURM client (`sinfo` not found)" in output
    assert (proc.returncode != 0) == (required == "1"), output[-2000:]
