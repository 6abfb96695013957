"""Workflow wrapper: completeness-corrected population statistics of the survey (phasemod.population)."""

import logging
from pathlib import Path

from phasemod.population.outputs import run_population
from phasemod.provenance import provenance
from phasemod.survey.batch import setup_logging

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
tables = run_population(
    {name: sm.input[name] for name in ("targets", "candidates", "completeness", "detection_limits")},
    Path(sm.output.tables[0]).parent, Path(sm.output.figures[0]).parent,
    {"summary": sm.output.summary_page, "candidates": sm.output.candidates_page, "per_candidate": sm.output.pages},
    sm.params.config, provenance(sm.params.config, stage="population"), chains_dirs=sm.input.chains,
    vetting_dirs=sm.input.vetting, orbit_dirs=sm.input.orbits, limits_figure=sm.input.survey_limits)
summary = tables["summary"][0].set_index("item")["value"]
logging.info("population: %d candidates counted; binary fraction %.3f -%.3f +%.3f", summary["candidates_counted"],
             summary["total_fraction"], summary["total_fraction_err_minus"], summary["total_fraction_err_plus"])
