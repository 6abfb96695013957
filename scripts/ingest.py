"""Workflow wrapper: light curves of one batch of targets (phasemod.survey.stages.ingest_batch)."""

import pandas as pd

from phasemod.survey import stages
from phasemod.survey.batch import batch_slice, setup_logging
from phasemod.provenance import provenance
from phasemod.tables import write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
targets = pd.read_csv(sm.input.targets, dtype={"target": str}, comment="#")
config = {"seed": sm.params.seed, "simulate": sm.params.simulate, "ingest": sm.params.ingest, "mast": sm.params.mast}
lightcurves, rvs, status = stages.ingest_batch(batch_slice(targets, sm.wildcards.batch, sm.params.batch_size), config)
prov = provenance(config, stage="ingest", batch=sm.wildcards.batch)
write_table(lightcurves, sm.output.lightcurves, prov)
write_table(rvs, sm.output.rvs, prov)
write_table(status, sm.output.status, prov)
