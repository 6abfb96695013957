"""Workflow wrapper: compare the catalogues with the simulated targets' truth (phasemod.validation.scoring)."""

import pandas as pd

from phasemod.provenance import provenance
from phasemod.survey.batch import setup_logging
from phasemod.survey.targets import read_targets
from phasemod.tables import read_table, write_table
from phasemod.validation import scoring

sm = snakemake  # noqa: F821 - injected by Snakemake
setup_logging(sm.log[0])
# every batch's rows: the whole survey
targets = pd.concat([read_targets(p) for p in sm.input.targets], ignore_index=True)
table = scoring.recovery_table(targets, read_table(sm.input.catalogue), read_table(sm.input.candidates))
write_table(table, sm.output.table, provenance(stage="recovery"), scoring.RECOVERY_COLUMNS)
lines = scoring.summary_lines(table)
with open(sm.output.text, "w") as fh:
    fh.write("\n".join(lines) + "\n")
print("\n".join(lines))
