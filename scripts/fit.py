"""Workflow wrapper: MCMC orbits of one batch's binaries (phasemod.survey.stages.fit_batch)."""

import pandas as pd

from phasemod.survey import stages
from phasemod.survey.batch import setup_logging
from phasemod.provenance import provenance
from phasemod.tables import read_table, write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
targets = pd.read_csv(sm.input.targets, dtype={"target": str}, comment="#")
m1 = dict(zip(targets["target"], targets["m1"])) if "m1" in targets else {}
# RV files switch on the joint fits (DESIGN.md targets table: rv_path, rv2_path)
rv_cols = [c for c in ("rv_path", "rv2_path") if c in targets]
rv_paths = {t: {c: row[c] for c in rv_cols} for t, row in targets.set_index("target").iterrows()} if rv_cols else {}
# `pulsators` of a simulate row is the hare's truth: the hound must find a PB2 by itself
observed = targets[targets["source"] != "simulate"] if "source" in targets else targets
pulsators = dict(zip(observed["target"], pd.to_numeric(observed["pulsators"], errors="coerce"))) \
    if "pulsators" in targets else {}
config = {"seed": sm.params.seed, "m1": sm.params.m1, "fit": sm.params.fit}
candidates, status = stages.fit_batch(
    read_table(sm.input.timedelays),
    read_table(sm.input.detections),
    read_table(sm.input.status),
    config,
    m1=m1,
    chains_dir=sm.output.chains,
    figures_dir=sm.output.figures,
    rv_paths=rv_paths,
    pulsators=pulsators,
    simulated_rvs=read_table(sm.input.simulated_rvs),
)
prov = provenance(config, stage="fit", batch=sm.wildcards.batch)
write_table(candidates, sm.output.candidates, prov)
write_table(status, sm.output.status, prov)
