"""Workflow wrapper: detection, limits and completeness of one batch (phasemod.survey.detect_stage.detect_batch)."""

import pandas as pd

from phasemod.provenance import provenance
from phasemod.survey import detect_stage as stages
from phasemod.survey.batch import setup_logging
from phasemod.survey.targets import primary_masses, read_targets
from phasemod.tables import read_table, write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
config = dict(sm.params.items())
delays, lightcurves, modes = (read_table(p) for p in (sm.input.timedelays, sm.input.lightcurves, sm.input.frequencies))
detections, limits, cells, injections, status = stages.detect_batch(
    delays,
    read_table(sm.input.status),
    config,
    m1=primary_masses(read_targets(sm.input.targets), config["m1"]),
    lightcurves=lightcurves,
    modes=modes,
)
# vetting figures (config: figures); one that cannot be drawn is a note in its detection row
detections, vetting = stages.vetting_batch(detections, delays, modes, lightcurves, config, sm.output.vetting)
prov = provenance(config, stage="detect", batch=sm.wildcards.batch)
write_table(detections, sm.output.detections, prov)
write_table(limits, sm.output.limits, prov)
write_table(cells, sm.output.completeness, prov)
write_table(injections, sm.output.injections, prov)
write_table(status, sm.output.status, prov)
# limit and completeness figures of the candidates and a sample of the rest (config: figures)
figures = stages.figures_batch(limits, cells, sm.output.figures, detections=detections, config=config)
write_table(pd.concat([figures, vetting], ignore_index=True), sm.output.figure_status, prov)
