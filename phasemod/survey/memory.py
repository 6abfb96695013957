"""How much memory a target needs in each stage, checked before the stage runs it.

A batch job runs every target of its batch in one process, so a target that
runs the process out of memory takes the whole batch down: the kernel's (or
SLURM's) out-of-memory kill is no exception that per-target isolation
(:func:`phasemod.survey.batch.run_stage`) could catch.  So every stage
estimates, before it starts a target, what the job will hold while that target
runs, and a target that would not fit in ``job_memory_mb`` (the batch job's
memory: the SLURM profile's ``mem_mb``) becomes a ``failed`` row with the
reason instead; the other targets go on.

The estimate, in MB (1e6 bytes), for a target of ``n`` points in stage ``s``::

    BASE_MB + HELD_FACTOR[s] * rows * LC_ROW_BYTES / 1e6 + MARGIN * (fixed[s] + per_point[s] * n / 1e6)

``BASE_MB`` is the process with phasemod, numpy, scipy, pandas and astropy
imported; ``rows`` are the light-curve rows of the batch the stage holds
(its input table, and at ingest everything read so far), ``HELD_FACTOR`` how
many copies of them it holds at its peak (the filter keeps its input, its
results and their concatenation); ``fixed`` and ``per_point`` are the stage's
own working memory (:data:`STAGE_COST`, measured with
``benchmarks/bench_stage_memory.py``: each stage in a fresh process on
simulated 1-min stars of 0.13, 0.52 and 2.04 million points), times ``MARGIN``.
The estimate is computed from counts only, so a rerun decides the same.

At ingest the number of points is known only once a light curve is read: a
file's reader is given the most points that still fit as its cap (it stops
reading there), a simulated TESS star's points are counted from its sectors
and cadence before it is simulated, and the light curves already read stay
budgeted, so a batch of many large stars keeps the ones that fit and fails
the rest, each with its reason.
"""

from __future__ import annotations

import math

import numpy as np

from phasemod.simulate.tess import resolve_tess_cadence
from phasemod.simulate.timestamps import TESS_SECTOR_DAYS, parse_sectors

__all__ = ["TooLarge", "BASE_MB", "LC_ROW_BYTES", "MARGIN", "STAGE_COST", "HELD_FACTOR", "KEPLER_HARE_POINTS",
           "TESS_MIN_FILL", "stage_need_mb", "survey_need_mb", "points_that_fit", "simulated_points", "MemoryGuard"]


class TooLarge(ValueError):
    """A target too large for its stage: a ``failed`` row, before the stage could run the job out of memory."""


#: Resident memory [MB] of a batch job's process before its first target (imports; measured 337 MB).
BASE_MB = 350.0
#: Bytes one light-curve row costs in a batch's long table as a stage holds it (time, flux, flux_err,
#: quarter, target; sector and cadence for TESS): measured 68 bytes a row for 50 Kepler stars (3.4
#: million rows) read from Parquet.
LC_ROW_BYTES = 72
#: Safety factor on each stage's measured working memory (other allocators, fragmentation, other data).
MARGIN = 1.5
#: Working memory of each stage for one target: (fixed [MB], per point [bytes]), above what the job
#: holds already. Measured on one simulated Kepler short-cadence star (1-min, 0.13 / 0.52 / 2.04 million
#: points, peak RSS minus RSS before the stage; docs/robustness.md): ingest of a text file 55 / 124 /
#: 247 MB, filter 68 / 127 / 298 MB, frequencies 166 / 277 / 415 MB, time delays 35 / 56 / 262 MB.
#: ``detect`` runs the whole hound on injected copies of a light curve (frequencies and time delays;
#: measured 173 MB with one injection at 0.52 million points), ``vetting`` draws one (not measured).
STAGE_COST = {
    "ingest": (50.0, 250.0),
    "filter": (50.0, 250.0),
    "frequencies": (130.0, 300.0),
    "timedelays": (30.0, 150.0),
    "detect": (130.0, 300.0),
    "vetting": (100.0, 250.0),
}
#: Copies of the batch's light curves a stage holds at its peak: ingest its results and their
#: concatenation; the filter its input, its results and theirs; the others their input.
HELD_FACTOR = {"ingest": 2, "filter": 3, "frequencies": 1, "timedelays": 1, "detect": 1, "vetting": 1}
#: Upper bound of the points of a simulated Kepler long-cadence star (Q0-17 are ~65,000).
KEPLER_HARE_POINTS = 70_000
#: Smallest share of a TESS sector's cadences a simulated star has (the downlink and momentum-dump gaps
#: remove ~8 per cent), so that a TESS hare certainly over ``ingest.max_points`` is refused unsimulated.
TESS_MIN_FILL = 0.85


def stage_need_mb(stage: str, n_points: int, held_rows: int) -> float:
    """Estimated peak memory [MB] of a job running ``stage`` on a target of ``n_points`` points.

    Parameters
    ----------
    stage : str
        A key of :data:`STAGE_COST`.
    n_points : int
        The target's points.
    held_rows : int
        Light-curve rows of the batch the stage holds (its input table; at
        ingest, the light curves read so far with this one).

    Returns
    -------
    float
        MB (1e6 bytes).
    """
    fixed, per_point = STAGE_COST[stage]
    held = HELD_FACTOR[stage] * held_rows * LC_ROW_BYTES / 1e6
    return BASE_MB + held + MARGIN * (fixed + per_point * n_points / 1e6)


def survey_need_mb(n_points: int, held_rows: int) -> tuple[float, str]:
    """The most memory [MB] any stage after ingest needs for a batch of ``held_rows`` rows and a target of ``n_points``.

    Returns
    -------
    need : float
        MB (1e6 bytes).
    stage : str
        The stage that needs it.
    """
    return max((stage_need_mb(s, n_points, held_rows), s) for s in STAGE_COST)


def points_that_fit(job_mb: float, held_rows: int) -> int:
    """The most points one more target may have, with ``held_rows`` rows held, so that every stage fits in ``job_mb``.

    Returns
    -------
    int
        0 if even an empty light curve would not fit.
    """
    best = None
    for stage, (fixed, per_point) in STAGE_COST.items():
        # the target's own rows are held too: n points add n rows to what the stage holds
        room = job_mb - BASE_MB - HELD_FACTOR[stage] * held_rows * LC_ROW_BYTES / 1e6 - MARGIN * fixed
        per = (HELD_FACTOR[stage] * LC_ROW_BYTES + MARGIN * per_point) / 1e6
        n = math.floor(room / per) if room > 0 else 0
        best = n if best is None else min(best, n)
    return max(int(best), 0)


def _blank(value) -> bool:
    return value is None or (isinstance(value, str) and not value.strip()) or (
        isinstance(value, (float, np.floating)) and np.isnan(value))


def simulated_points(row: dict) -> int:
    """An upper bound of the points of a ``simulate`` row, from its sectors and cadence, before it is simulated.

    A Kepler hare has at most :data:`KEPLER_HARE_POINTS` (long cadence); a
    TESS hare (a ``sectors`` column) ``TESS_SECTOR_DAYS`` of its cadence per
    sector (``tess_cadence``: seconds, ``ffi`` or empty for 2 min), plus a
    Kepler hare's for ``mission = kepler+tess``.

    Returns
    -------
    int
        Points; 0 for a row that is not a ``simulate`` row (its reader counts).
    """
    if str(row.get("source", "")).strip() != "simulate":
        return 0
    if _blank(row.get("sectors")):
        return KEPLER_HARE_POINTS  # small: checked once simulated, with the points it has
    sectors = parse_sectors(str(row["sectors"]))
    cadence = resolve_tess_cadence(None if _blank(row.get("tess_cadence")) else row["tess_cadence"])
    n = sum(math.ceil(TESS_SECTOR_DAYS * 86400.0 / float(cadence(s) if callable(cadence) else cadence))
            for s in sectors)
    if str(row.get("mission") or "").strip().lower() == "kepler+tess":
        n += KEPLER_HARE_POINTS
    return int(n)


class MemoryGuard:
    """The memory check of one stage of one batch job: ``guard(lc)`` before a target's work.

    Parameters
    ----------
    stage : str
        A key of :data:`STAGE_COST`.
    config : dict
        Complete settings: ``job_memory_mb`` (None: no memory check) and
        ``ingest.max_points`` (always checked).
    held_rows : int, optional
        Light-curve rows of the batch the stage holds (its input table).
    """

    def __init__(self, stage: str, config: dict, held_rows: int = 0):
        self.stage = stage
        job = config.get("job_memory_mb")
        self.job_mb = None if job is None else float(job)
        self.max_points = int(config["ingest"]["max_points"])
        self.held_rows = int(held_rows)

    def check(self, n_points: int, held_rows: int | None = None, stage: str | None = None,
              expected: bool = False) -> None:
        """:class:`TooLarge` if a target of ``n_points`` exceeds ``ingest.max_points`` or the job's memory.

        Parameters
        ----------
        n_points : int
            The target's points.
        held_rows : int, optional
            Rows held instead of the guard's own (at ingest: with this target's).
        stage : str, optional
            ``"survey"``: check every stage (ingest, for what comes after it).
        expected : bool, optional
            ``n_points`` is an upper bound counted before the light curve
            exists (:func:`simulated_points`): only the memory is checked.
        """
        if n_points * (TESS_MIN_FILL if expected else 1.0) > self.max_points:
            size = f"at least {math.ceil(n_points * TESS_MIN_FILL)}" if expected else f"{n_points}"
            raise TooLarge(f"{size} points, more than ingest.max_points = {self.max_points} "
                           "(raise it only with the job's memory)")
        if self.job_mb is None:
            return
        rows = self.held_rows if held_rows is None else int(held_rows)
        if stage == "survey":
            need, which = survey_need_mb(n_points, rows)
        else:
            which = stage or self.stage
            need = stage_need_mb(which, n_points, rows)
        if need > self.job_mb:
            size = f"up to {n_points} points (from its sectors and cadence)" if expected else f"{n_points} points"
            raise TooLarge(
                f"{size} would need ~{need:.0f} MB in the {which} stage (with {rows} light-curve rows of the "
                f"batch held), more than job_memory_mb = {self.job_mb:.0f} (the batch job's memory; raise it "
                "with the SLURM profile's mem_mb, or lower batch_size)"
            )

    def __call__(self, lc):
        """``lc`` itself after :meth:`check` of its length (a light curve table)."""
        self.check(len(lc))
        return lc
