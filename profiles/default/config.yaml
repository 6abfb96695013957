# Laptop profile (picked up automatically by `snakemake`): local execution,
# keep going past a failed batch, rerun on code or parameter changes.
keep-going: true
printshellcmds: false
rerun-incomplete: true
rerun-triggers: [mtime, params, input, software-env, code]
# The scheduler: Snakemake's default re-plans every second (max-jobs-per-timespan
# 100/1s) with an ILP over every ready job; in the 2000-star benchmark of
# 2026-12-24 (64 batches, 2 cores) that cost the scheduler process 40 per cent of
# a core, taken from the jobs.  Greedy selection is exact here (every job needs
# one core) and re-planning is still immediate when a job ends.
scheduler: greedy
max-jobs-per-timespan: 100/10s
