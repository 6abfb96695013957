"""Workflow wrapper: gather the batches into the survey catalogues (phasemod.survey.catalogue).

Every batch table is read before anything is written, and the catalogues are
written all or nothing (:func:`phasemod.survey.catalogue.write_catalogues`);
the rule marks its outputs ``update`` so that Snakemake keeps the previous
catalogue until this job has succeeded (README "Restart after a crash or kill").
"""

from phasemod.survey import catalogue
from phasemod.survey.batch import setup_logging
from phasemod.provenance import provenance
from phasemod.tables import read_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
names = ["status", "stars", "frequencies", "timedelays", "info", "detections", "limits", "completeness", "candidates", "injections"]
tables = catalogue.gather({name: [read_table(p) for p in sm.input[name]] for name in names})
prov = provenance(sm.params.config, stage="catalogue")
catalogue.write_catalogues(tables, {name: sm.output[name] for name in tables}, prov, figure=sm.output.figure)
