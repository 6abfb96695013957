"""The ingest stage over a batch of targets: light curves, simulated RVs and star information.

See :mod:`phasemod.survey.stages` for how the stages fit together.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.config import settings
from phasemod.io.canonical import validate_lightcurve
from phasemod.survey.batch import run_stage
from phasemod.survey.memory import KEPLER_HARE_POINTS, MemoryGuard, TooLarge, points_that_fit, simulated_points
from phasemod.survey.sources import RV_COLUMNS, load_target
from phasemod.survey.stagekit import freeing, stack
from phasemod.survey.targets import check_target_id

__all__ = ["STAR_COLUMNS", "ingest_batch"]


def _load_within_memory(row: dict, config: dict, guard: MemoryGuard, held_rows: int, largest: int):
    """:func:`load_target` of one row, refused (:class:`TooLarge`) before it outgrows the job's memory.

    Every stage that holds a light curve checks it (:class:`MemoryGuard`), so
    a target too large for the memory of a batch job ends as a ``failed``
    row that says so, and the batch goes on, instead of the whole batch job
    being killed.  At ingest the light curve is not read yet: a simulated
    star is counted from its sectors and cadence before it is simulated, a
    file's reader gets the most points that still fit as its cap, and once
    read, it and the largest star read before must fit every later stage
    with all the batch's rows read so far.
    """
    expected = simulated_points(row)
    if expected > KEPLER_HARE_POINTS:  # a TESS hare: counted before it is simulated
        guard.check(expected, held_rows=held_rows + expected, stage="survey", expected=True)
    cap = int(config["ingest"]["max_points"])
    fit = cap if guard.job_mb is None else min(cap, points_that_fit(guard.job_mb, held_rows))
    capped = config if fit >= cap else {**config, "ingest": {**config["ingest"], "max_points": max(fit, 1)}}
    try:
        lc, rv = load_target(row, capped)
    except Exception as exc:
        if fit < cap and "ingest.max_points" in str(exc):
            raise TooLarge(f"more than the {fit} points that fit in job_memory_mb = {guard.job_mb:.0f} with "
                           f"{held_rows} light-curve rows of the batch read ({exc})") from None
        raise
    guard.check(len(lc), held_rows=held_rows + len(lc), stage="survey")
    if largest > len(lc):  # the batch's largest star must still fit its later stages with these rows held
        try:
            guard.check(largest, held_rows=held_rows + len(lc), stage="survey")
        except TooLarge as exc:
            raise TooLarge(f"{len(lc)} points: with its rows held, the batch's largest star read before would "
                           f"not fit ({exc})") from None
    return lc, rv


#: Columns of the per-target star table of :func:`ingest_batch` (units in
#: :data:`phasemod.survey.catalogue.TARGET_COLUMNS`).
STAR_COLUMNS = ("target", "kic", "ra", "dec", "kepmag")


def _first_value(inputs, key) -> float:
    """The first finite ``key`` of a light curve's input records, NaN if none has one."""
    for record in inputs:
        value = record.get(key)
        if value is not None and np.isfinite(float(value)):
            return float(value)
    return np.nan


def _star_info(row: dict, lc: pd.DataFrame | None) -> dict:
    """KIC, RA, Dec [deg] and Kp [mag] of one target, from its FITS headers (NaN where unknown).

    A ``mast`` row whose headers give no KIC keeps the table's (the star it
    downloaded); text files and simulated stars carry none of these.
    """
    inputs = (lc.attrs.get("provenance") or {}).get("inputs", []) if lc is not None else []
    kic = _first_value(inputs, "kepler_id")
    if not np.isfinite(kic) and str(row.get("source", "")).strip() == "mast":
        kic = float(pd.to_numeric(pd.Series([row.get("kic")]), errors="coerce").iloc[0])
    return {"target": str(row["target"]), "kic": kic, "ra": _first_value(inputs, "ra_obj"),
            "dec": _first_value(inputs, "dec_obj"), "kepmag": _first_value(inputs, "kepmag")}


def ingest_batch(targets: pd.DataFrame, config: dict):
    """Light curves of a batch of targets (long format), the simulated targets' RVs, the stars and their status.

    Returns
    -------
    lightcurves, rvs, stars, status : pandas.DataFrame
        ``rvs``: the RVs that ``simulate`` rows observe (``target`` plus
        :data:`phasemod.survey.sources.RV_COLUMNS`), for the fit stage.
        ``stars``: one row per target (:data:`STAR_COLUMNS`): ``kic``
        (nullable integer), ``ra``, ``dec`` [deg] and ``kepmag`` [mag] from
        the FITS primary headers (``KEPLERID``, ``RA_OBJ``, ``DEC_OBJ``,
        ``KEPMAG``); missing (NaN) for text and simulated inputs, for headers
        without them and for targets that failed.
    """
    config = settings(config)
    rows = {str(r["target"]): r for r in targets.to_dict("records")}
    rvs, read = {}, {}
    guard, held = MemoryGuard("ingest", config), {"rows": 0, "largest": 0}

    def one(target):
        check_target_id(target)  # ids name files downstream; a caller may not have used read_targets
        lc, rv = _load_within_memory(rows[target], config, guard, held["rows"], held["largest"])
        validate_lightcurve(lc, target)
        rvs[target] = rv
        read[target] = lc
        held.update(rows=held["rows"] + len(lc), largest=max(held["largest"], len(lc)))
        return lc

    results, status = run_stage(rows, "ingest", freeing(one))
    rv_table = stack(rvs)
    for c in RV_COLUMNS:
        if c not in rv_table:
            rv_table[c] = pd.Series(dtype=float)
    stars = pd.DataFrame([_star_info(row, read.get(t)) for t, row in rows.items()], columns=list(STAR_COLUMNS))
    stars = stars.astype({"target": str, "kic": "Int64", "ra": float, "dec": float, "kepmag": float})
    return stack(results), rv_table, stars, status
