"""Workflow wrapper: gather the batches into the survey catalogues (phasemod.survey.catalogue)."""

from phasemod.survey import catalogue, plots
from phasemod.survey.batch import setup_logging
from phasemod.provenance import provenance
from phasemod.tables import read_table, write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
names = ["status", "frequencies", "timedelays", "info", "detections", "limits", "completeness", "candidates", "injections"]
tables = catalogue.gather({name: [read_table(p) for p in sm.input[name]] for name in names})
prov = provenance(sm.params.config, stage="catalogue")
for name, (frame, columns) in tables.items():
    write_table(frame, sm.output[name], prov, columns)
plots.plot_survey_limits(tables["detection_limits"][0], sm.output.figure)
