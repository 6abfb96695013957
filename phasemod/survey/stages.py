"""Survey stages over a batch of targets: the functions the workflow scripts call.

Wiring only: each stage takes the previous stage's tables (long format, one
``target`` column) and the survey settings, runs the science of
:mod:`phasemod.io`, :mod:`phasemod.photometry`, :mod:`phasemod.timedelays`,
:mod:`phasemod.detection` and :mod:`phasemod.fitting` on each target, and
returns its own tables plus a per-target status table
(:mod:`phasemod.survey.batch`).  Scripts only read and write files around these.
Every stage completes its ``config`` with :func:`phasemod.config.settings`, so
any subset of the settings may be given.

Each stage lives in its own module, which imports only its own science, so
that a workflow job starts with what its stage needs (issue 18: at 2000 stars
the jobs' start-up was a third of their wall time):

* :mod:`phasemod.survey.ingest_stage`: :func:`ingest_batch`;
* :mod:`phasemod.survey.hound_stages`: :func:`filter_batch`,
  :func:`frequencies_batch`, :func:`timedelays_batch`;
* :mod:`phasemod.survey.detect_stage`: :func:`detect_batch`,
  :func:`vetting_batch`, :func:`figures_batch` and which targets get figures;
* :mod:`phasemod.survey.fit_stage`: :func:`fit_batch`.

This module gathers them all for callers that want every stage at once
(tests, benchmarks, a notebook); the workflow's scripts import the stage
modules themselves.
"""

from __future__ import annotations

from phasemod.survey import plots
from phasemod.survey.detect_stage import (
    CANDIDATE_STATUSES,
    chosen_targets,
    detect_batch,
    figures_batch,
    limits_targets,
    vetting_batch,
    vetting_targets,
)
from phasemod.survey.fit_stage import fit_batch
from phasemod.survey.hound_stages import filter_batch, frequencies_batch, timedelays_batch
from phasemod.survey.ingest_stage import STAR_COLUMNS, ingest_batch

__all__ = [
    "CANDIDATE_STATUSES",
    "STAR_COLUMNS",
    "chosen_targets",
    "detect_batch",
    "figures_batch",
    "filter_batch",
    "fit_batch",
    "frequencies_batch",
    "ingest_batch",
    "limits_targets",
    "plots",
    "timedelays_batch",
    "vetting_batch",
    "vetting_targets",
]
