"""Workflow wrapper: high-pass filter of one batch (phasemod.survey.hound_stages.filter_batch)."""

from phasemod.survey import hound_stages as stages
from phasemod.survey.batch import setup_logging
from phasemod.provenance import provenance
from phasemod.tables import read_table, write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
config = dict(sm.params.items())
lightcurves, status = stages.filter_batch(read_table(sm.input.lightcurves), read_table(sm.input.status), config)
prov = provenance(config, stage="filter", batch=sm.wildcards.batch)
write_table(lightcurves, sm.output.lightcurves, prov)
write_table(status, sm.output.status, prov)
