"""Provenance for every output: package version, git commit, config hash, time."""

from __future__ import annotations

import hashlib
import json
import subprocess
from datetime import datetime, timezone
from pathlib import Path

import phasemod


#: Config keys that say where things go, not what is computed: left out of the hash.
LOCATION_KEYS = ("results",)


def config_hash(config: dict) -> str:
    """SHA-256 of a config dict in canonical JSON form (sorted keys).

    The output folder (:data:`LOCATION_KEYS`) is left out: the same survey
    written elsewhere has the same hash.
    """
    science = {k: v for k, v in config.items() if k not in LOCATION_KEYS}
    text = json.dumps(science, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def git_commit(path: str | Path | None = None) -> str:
    """The git commit of the phasemod checkout ('unknown' outside its own repository).

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The checkout's root; by default the folder above the ``phasemod``
        package.

    Returns
    -------
    str
        ``HEAD`` of the repository whose top level is that folder.  A
        package installed or unpacked *inside another* repository (a
        site-packages folder in a user's project, a release tarball in a
        monorepo) is no checkout of phasemod: git would answer with the
        enclosing repository's ``HEAD``, so that is ``'unknown'`` too.
    """
    root = Path(path) if path else Path(phasemod.__file__).resolve().parent.parent
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--show-toplevel", "HEAD"], capture_output=True, text=True,
            timeout=5, check=True,
        )
        top, commit = out.stdout.split()
        if Path(top).resolve() != root.resolve():
            return "unknown"
    except (OSError, subprocess.SubprocessError, ValueError):
        return "unknown"
    return commit or "unknown"


def file_sha256(path: str | Path, chunk: int = 1 << 20) -> str:
    """SHA-256 hex digest of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def provenance(config: dict | None = None, stage: str = "", **extra) -> dict:
    """A JSON-serialisable provenance record.

    The creation time is deliberately *not* included unless asked for
    (``extra``), so that reruns with the same config write identical files.
    """
    record = {
        "package": "phasemod",
        "version": phasemod.__version__,
        "git_commit": git_commit(),
        "stage": stage,
    }
    if config is not None:
        record["config_hash"] = config_hash(config)
        record["config"] = config
    record.update(extra)
    return record


def utc_now() -> str:
    """Current UTC time, ISO 8601."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")
