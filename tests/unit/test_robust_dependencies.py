"""Dependency floors past known vulnerabilities (issue 20, item 9): the accident is an environment
resolved to a version with a published exploit, e.g. pyarrow 14.0.0, which runs arbitrary code from a
crafted Parquet file (CVE-2023-47248) -- and this survey reads Parquet files from shared storage."""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

#: Package -> first version without the vulnerability (and the advisory).
FIXED = {
    "pyarrow": ("14.0.1", "CVE-2023-47248"),
    "setuptools": ("78.1.1", "CVE-2024-6345, CVE-2025-47273"),
    "wheel": ("0.46.2", "CVE-2022-40898, CVE-2026-24049"),
}


def _requirements():
    reqs = [Requirement(r) for r in PYPROJECT["project"]["dependencies"]]
    reqs += [Requirement(r) for r in PYPROJECT["build-system"]["requires"]]
    for extra in PYPROJECT["project"].get("optional-dependencies", {}).values():
        reqs += [Requirement(r) for r in extra]
    return {r.name.lower(): r for r in reqs}


@pytest.mark.parametrize("name", sorted(FIXED))
def test_the_floor_excludes_every_vulnerable_version(name):
    fixed, advisory = FIXED[name]
    req = _requirements()[name]
    last_bad = Version(fixed).release[:-1] + (Version(fixed).release[-1] - 1,)
    vulnerable = Version(".".join(map(str, last_bad)))
    assert not req.specifier.contains(vulnerable), f"{req} admits {vulnerable} ({advisory})"
    assert req.specifier.contains(Version(fixed))


def test_the_installed_pyarrow_is_past_the_floor():
    installed = Version(metadata.version("pyarrow"))
    assert installed >= Version(FIXED["pyarrow"][0]), f"pyarrow {installed} installed ({FIXED['pyarrow'][1]})"
