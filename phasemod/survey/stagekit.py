"""What every survey stage module shares: stacking per-target tables, status lookups, atomic writes.

Kept free of the science packages, so that a stage job imports only what its
own stage needs (issue 18: start-up was a third of the job time).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.ids import check_target_id
from phasemod.survey.batch import log

__all__ = ["held_rows", "index_of", "stack", "primary_mass", "written"]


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
