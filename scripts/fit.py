"""Workflow wrapper: MCMC orbits of one batch's binaries (phasemod.survey.fit_stage.fit_batch)."""

from phasemod.provenance import provenance
from phasemod.survey import fit_stage as stages
from phasemod.survey.batch import setup_logging
from phasemod.survey.targets import observed_pulsators, primary_masses, read_targets, rv_paths
from phasemod.tables import read_table, write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
config = dict(sm.params.items())
targets = read_targets(sm.input.targets)
candidates, status = stages.fit_batch(
    read_table(sm.input.timedelays),
    read_table(sm.input.detections),
    read_table(sm.input.status),
    config,
    m1=primary_masses(targets, config["m1"]),
    chains_dir=sm.output.chains,
    figures_dir=sm.output.figures,
    rv_paths=rv_paths(targets),
    pulsators=observed_pulsators(targets),
    simulated_rvs=read_table(sm.input.simulated_rvs),
)
prov = provenance(config, stage="fit", batch=sm.wildcards.batch)
write_table(candidates, sm.output.candidates, prov)
write_table(status, sm.output.status, prov)
