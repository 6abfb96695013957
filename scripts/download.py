"""Workflow wrapper: every `mast` target of the targets table into the cache (phasemod.io.mast.download_targets)."""

import logging

import pandas as pd

from phasemod.io.mast import DownloadError, download_targets, normalize_tic
from phasemod.provenance import provenance
from phasemod.survey.batch import setup_logging
from phasemod.survey.targets import read_targets
from phasemod.tables import write_table

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
mast = dict(sm.params.mast)
cache_dir = mast.pop("cache_dir")
targets = read_targets(sm.input.targets)
mast_rows = targets[targets["source"] == "mast"] if "source" in targets else targets.iloc[:0]


def _given(column):
    """The non-empty cells of a column of the mast rows (a TESS-only row has no kic)."""
    return mast_rows[column][mast_rows[column].astype(str).str.strip() != ""] if column in mast_rows else []


kics = _given("kic") if "tic" in mast_rows else (mast_rows["kic"] if "kic" in mast_rows else [])
tics = _given("tic")
sectors = {}
if "sectors" in mast_rows:
    for tic, cell in zip(mast_rows.get("tic", []), mast_rows["sectors"]):
        if str(tic).strip() and str(cell).strip():
            try:
                sectors[normalize_tic(tic)] = str(cell)
            except DownloadError:
                pass  # a bad TIC id: download_targets reports it
report = download_targets(list(kics), cache_dir, log=logging.getLogger("phasemod.download"), tics=list(tics),
                          tic_sectors=sectors, **mast)
write_table(report, sm.params.report, provenance({"mast": sm.params.mast}, stage="download"))
failed = report[report["status"] == "failed"]
for row in failed.itertuples():
    star = f"KIC {row.kic}" if not pd.isna(row.kic) else f"TIC {row.tic}"
    logging.getLogger("phasemod.download").warning("%s not cached: %s", star, row.reason)
