"""Workflow wrapper: gather the batches into the survey catalogues (phasemod.survey.catalogue).

The batch tables are streamed into the catalogues one batch at a time
(:func:`phasemod.survey.catalogue.merge_batches`: memory does not grow with
the survey), and the catalogues are written all or nothing; the rule marks
its outputs ``update`` so that Snakemake keeps the previous catalogue until
this job has succeeded (README "Restart after a crash or kill").
"""

from phasemod.provenance import provenance
from phasemod.survey import catalogue
from phasemod.survey.batch import setup_logging

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
names = ["status", "stars", "frequencies", "timedelays", "info", "detections", "limits", "completeness", "candidates", "injections"]
prov = provenance(sm.params.config, stage="catalogue")
outputs = ["targets", *catalogue.STACKED]
catalogue.merge_batches({name: list(sm.input[name]) for name in names}, {name: sm.output[name] for name in outputs},
                        prov, figure=sm.output.figure)
