"""Workflow wrapper: every `mast` target of the targets table into the cache (phasemod.io.mast.download_targets)."""

import logging

from phasemod.io.mast import download_targets
from phasemod.provenance import provenance
from phasemod.survey.batch import setup_logging
from phasemod.survey.targets import read_targets
from phasemod.tables import write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
mast = dict(sm.params.mast)
cache_dir = mast.pop("cache_dir")
targets = read_targets(sm.input.targets)
kics = targets.loc[targets["source"] == "mast", "kic"] if {"source", "kic"} <= set(targets) else []
report = download_targets(list(kics), cache_dir, log=logging.getLogger("phasemod.download"), **mast)
write_table(report, sm.params.report, provenance({"mast": sm.params.mast}, stage="download"))
failed = report[report["status"] == "failed"]
for row in failed.itertuples():
    logging.getLogger("phasemod.download").warning("KIC %s not cached: %s", row.kic, row.reason)
