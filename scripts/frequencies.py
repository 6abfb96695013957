"""Workflow wrapper: frequency extraction of one batch (phasemod.survey.hound_stages.frequencies_batch)."""

from phasemod.survey import hound_stages as stages
from phasemod.survey.batch import setup_logging
from phasemod.provenance import provenance
from phasemod.tables import read_table, write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
config = dict(sm.params.items())
modes, status = stages.frequencies_batch(read_table(sm.input.lightcurves), read_table(sm.input.status), config)
prov = provenance(config, stage="frequencies", batch=sm.wildcards.batch)
write_table(modes, sm.output.frequencies, prov)
write_table(status, sm.output.status, prov)
