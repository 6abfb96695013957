"""Workflow wrapper: detection, limits and completeness of one batch (phasemod.survey.stages.detect_batch)."""

from phasemod.provenance import provenance
from phasemod.survey import stages
from phasemod.survey.batch import setup_logging
from phasemod.survey.targets import primary_masses, read_targets
from phasemod.tables import read_table, write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
config = dict(sm.params.items())
detections, limits, cells, injections, status = stages.detect_batch(
    read_table(sm.input.timedelays),
    read_table(sm.input.status),
    config,
    m1=primary_masses(read_targets(sm.input.targets), config["m1"]),
    lightcurves=read_table(sm.input.lightcurves),
    modes=read_table(sm.input.frequencies),
)
prov = provenance(config, stage="detect", batch=sm.wildcards.batch)
write_table(detections, sm.output.detections, prov)
write_table(limits, sm.output.limits, prov)
write_table(cells, sm.output.completeness, prov)
write_table(injections, sm.output.injections, prov)
write_table(status, sm.output.status, prov)
write_table(stages.figures_batch(limits, cells, sm.output.figures), sm.output.figure_status, prov)
