"""Run one stage over a batch of targets, isolating failures per target.

A survey of thousands of stars runs each stage once per *batch* of targets (one
Python process, one import of numpy/scipy/astropy), not once per star.  Inside
a batch every target is processed on its own: an exception becomes a
``failed`` status row with the stage and the message, and the other targets
go on.  Targets that failed (or were unsuitable) in an earlier stage are
carried through untouched.
"""

from __future__ import annotations

import logging
import time
import traceback
from typing import Callable, Iterable

import pandas as pd

#: Columns of every stage's per-target status table.
STATUS_COLUMNS = ["target", "status", "stage", "reason", "seconds"]

log = logging.getLogger("phasemod")


class Unsuitable(Exception):
    """The target cannot be analysed for a scientific reason (not a bug, not bad input)."""


def run_stage(targets: Iterable[str], stage: str, func: Callable[[str], object], upstream: pd.DataFrame | None = None):
    """Apply ``func(target)`` to every target, collecting results and statuses.

    Parameters
    ----------
    targets : iterable of str
        Target ids of the batch.
    stage : str
        Stage name, recorded in the status rows.
    func : callable
        ``func(target) -> result``; raises :class:`Unsuitable` for a
        scientific dead end and any other exception for a failure.
    upstream : pandas.DataFrame, optional
        The previous stage's status table; targets whose status is not ``ok``
        are skipped and their row is passed on unchanged.

    Returns
    -------
    results : dict
        ``{target: result}`` for the targets that succeeded.
    status : pandas.DataFrame
        One row per target with :data:`STATUS_COLUMNS`.
    """
    previous = {} if upstream is None else {r.target: r for r in upstream.itertuples(index=False)}
    targets = list(targets)
    results, rows = {}, []
    for k, target in enumerate(targets, 1):
        prev = previous.get(target)
        if prev is not None and prev.status != "ok":
            rows.append({c: getattr(prev, c) for c in STATUS_COLUMNS})
            continue
        start = time.perf_counter()
        try:
            results[target] = func(target)
            status, reason = "ok", ""
        except Unsuitable as exc:
            status, reason = "unsuitable", f"{stage}: {exc}"
        except Exception as exc:  # noqa: BLE001 - one bad target must never stop a survey
            status, reason = "failed", f"{stage}: {type(exc).__name__}: {exc}"
            log.debug("%s failed in %s:\n%s", target, stage, traceback.format_exc())
        seconds = time.perf_counter() - start
        rows.append({"target": target, "status": status, "stage": stage, "reason": reason, "seconds": seconds})
        log.info("[%s %d/%d] %s: %s %s (%.2f s)", stage, k, len(targets), target, status, reason, seconds)
    return results, pd.DataFrame(rows, columns=STATUS_COLUMNS)


def setup_logging(path=None, level=logging.INFO) -> None:
    """Send phasemod's progress lines to a log file (and stderr, for the terminal)."""
    handlers = [logging.StreamHandler()]
    if path:
        handlers.append(logging.FileHandler(path, mode="w"))
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(message)s", handlers=handlers, force=True)
