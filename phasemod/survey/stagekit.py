"""What every survey stage module shares: stacking per-target tables, status lookups, atomic writes.

Kept free of the science packages, so that a stage job imports only what its
own stage needs (issue 18: start-up was a third of the job time).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from phasemod.ids import check_target_id
from phasemod.survey.batch import log

__all__ = ["held_rows", "index_of", "stack", "primary_mass", "written", "release_freed_memory", "freeing"]

# glibc's malloc_trim, where the C library has one (None elsewhere: then nothing is released early)
_LIBC_NAME = ctypes.util.find_library("c")  # looked up once: it may run ldconfig, in every job's start-up
_LIBC = ctypes.CDLL(_LIBC_NAME) if _LIBC_NAME else None
_MALLOC_TRIM = getattr(_LIBC, "malloc_trim", None)


def held_rows(table) -> int:
    """Light-curve rows a stage holds (0 for no table)."""
    return 0 if table is None else len(table)


def index_of(status: pd.DataFrame) -> dict:
    """Target id -> index label of its (first) row of a status table, built once."""
    index = {}
    for label, target in zip(status.index, status["target"]):
        index.setdefault(target, label)
    return index


def stack(results: dict) -> pd.DataFrame:
    """One long table of ``{target: table}`` with a leading ``target`` column (empty: only that column)."""
    kept = [(t, df) for t, df in results.items() if len(df)]
    if not kept:
        return pd.DataFrame({"target": pd.Series(dtype=str)})
    # one copy of the rows, the target column inserted after: a batch's light curves are ~10^6-10^7 rows, and
    # adding the column to every frame and reordering the columns after the concat held three more copies of them
    frames = [df.drop(columns="target") if "target" in df.columns else df for _, df in kept]
    out = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0].reset_index(drop=True)
    del frames
    out.insert(0, "target", pd.Series([t for t, _ in kept]).repeat([len(df) for _, df in kept]).to_numpy())
    return out


def primary_mass(m1: dict | None, target: str, config: dict) -> float:
    """Primary mass [Msun] of a target: the targets table's, else the ``m1`` setting."""
    mass = (m1 or {}).get(target)
    return float(config["m1"]) if mass is None or not np.isfinite(mass) else float(mass)


def written(what: str, target: str, folder, suffix: str, write) -> str:
    """Write ``folder/{target}{suffix}`` with ``write(path)``, atomically; a failure becomes a note.

    The file is written under a temporary name and renamed, so a failure
    never leaves a half-written file under the final name.  A failure
    (full or read-only disk, a name the file system refuses, an invalid id)
    is logged and returned as a note for ``fit_message``, never raised: the
    fit itself succeeded and must not lose its candidate row.

    Returns
    -------
    str
        ``""`` when written, else what was not written and why.
    """
    tmp = None
    try:
        final = Path(folder) / f"{check_target_id(target)}{suffix}"
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f".{final.stem}.tmp{final.suffix}")  # same suffix: numpy and matplotlib go by it
        write(tmp)
        os.replace(tmp, final)
    except Exception as exc:  # noqa: BLE001 - a file must not cost the detection
        if tmp is not None:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
        log.warning("%s: %s not written (%s: %s)", target, what, type(exc).__name__, exc)
        return f"{what} not written ({type(exc).__name__}: {exc})"
    return ""


#: Trim only once the job has grown this much [MB] since the last trim: trimming after every
#: target cost ~0.06 CPU s per Kepler star (the freed pages are faulted in again by the next one).
TRIM_GROWTH_MB = 150.0
_trimmed_at = {"rss_mb": 0.0}


def _rss_mb() -> float:
    """This process's resident memory [MB] (Linux ``/proc``; infinite where there is none, so it always trims)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        return float("inf")


def release_freed_memory(force: bool = False) -> None:
    """Give the memory freed so far back to the system: Arrow's pool and glibc's heap.

    * Arrow's memory pool keeps what it has freed, e.g. the buffers of a batch's
      light-curve table that ``read_table`` has turned into pandas columns (~170 MB
      for 50 Kepler stars); ``release_unused`` returns them.
    * A stage's per-target temporaries (light-curve-sized arrays, spectra,
      design matrices) are freed after each target, but glibc keeps the freed
      heap pages whenever a small object the stage keeps (a target's table, a
      status row) sits above them, so a batch job grew by ~15 MB per Kepler
      star (the frequency stage of 50 stars: 1.43 GB); ``malloc_trim`` (glibc
      only; elsewhere nothing) returns them.

    Only when the process has grown by :data:`TRIM_GROWTH_MB` since the last
    time (or ``force``); no result changes (docs/performance/memory/).
    """
    if not force and _rss_mb() < _trimmed_at["rss_mb"] + TRIM_GROWTH_MB:
        return
    pa.default_memory_pool().release_unused()
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)
    _trimmed_at["rss_mb"] = _rss_mb()


def freeing(func):
    """``func(target)``, then :func:`release_freed_memory`: the per-target step a stage gives ``run_stage``."""

    @functools.wraps(func)
    def one(target):
        try:
            return func(target)
        finally:
            release_freed_memory()

    return one
