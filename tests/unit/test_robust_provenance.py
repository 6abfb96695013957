"""Provenance names phasemod's own commit, never that of a repository it happens to sit in (issue 20, item 9)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from phasemod.provenance import git_commit

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git")


def _git(where, *args):
    return subprocess.run(["git", "-C", str(where), *args], capture_output=True, text=True, check=True).stdout.strip()


def _repo_with_a_commit(path):
    path.mkdir(parents=True, exist_ok=True)
    _git(path, "init", "-q")
    (path / "README").write_text("someone else's project\n")
    _git(path, "add", "README")
    _git(path, "-c", "user.name=x", "-c", "user.email=x@example.invalid", "commit", "-q", "-m", "theirs")
    return _git(path, "rev-parse", "HEAD")


def test_a_copy_inside_another_repository_does_not_record_that_repository_s_commit(tmp_path):
    # phasemod unpacked from a release (no .git of its own) inside a user's project: before issue 20,
    # every output's provenance carried the user's project HEAD as if it were phasemod's commit
    theirs = _repo_with_a_commit(tmp_path / "project")
    copy = tmp_path / "project" / "vendor" / "phasemod-release"
    shutil.copytree(ROOT / "phasemod", copy / "phasemod", ignore=shutil.ignore_patterns("__pycache__"))
    code = "import phasemod.provenance as p; print(p.git_commit()); print(p.provenance()['git_commit'])"
    out = subprocess.run([sys.executable, "-c", code], cwd=copy, capture_output=True, text=True, check=True,
                         env={"PYTHONPATH": str(copy), "PATH": "/usr/bin:/bin"})
    assert out.stdout.split() == ["unknown", "unknown"], out.stdout
    assert theirs not in out.stdout
    assert git_commit(copy) == "unknown" and git_commit(tmp_path / "project") == theirs


def test_a_checkout_of_its_own_records_its_head(tmp_path):
    mine = _repo_with_a_commit(tmp_path / "checkout")
    assert git_commit(tmp_path / "checkout") == mine
    assert git_commit(tmp_path / "nowhere") == "unknown"
    if (ROOT / ".git").exists():
        assert git_commit() == _git(ROOT, "rev-parse", "HEAD")
