"""Workflow wrapper: light curves of one batch of targets (phasemod.survey.ingest_stage.ingest_batch)."""

from phasemod.provenance import provenance
from phasemod.survey import ingest_stage as stages
from phasemod.survey.batch import setup_logging
from phasemod.survey.targets import read_targets
from phasemod.tables import write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
config = {**{k: v for k, v in sm.params.items() if k != "archive"}, "mast": sm.config["mast"]}
targets = read_targets(sm.input.targets)  # this batch's rows only (rules/common.smk)
lightcurves, rvs, stars, status = stages.ingest_batch(targets, config)
prov = provenance(config, stage="ingest", batch=sm.wildcards.batch)
write_table(lightcurves, sm.output.lightcurves, prov)
write_table(rvs, sm.output.rvs, prov)
write_table(stars, sm.output.star_info, prov)
write_table(status, sm.output.status, prov)
