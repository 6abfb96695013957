# SLURM profile for snakemake-executor-plugin-slurm (>= 1.0, tested with 2.8):
#
#   snakemake --profile profiles/slurm
#
# Run it on a login node; every job below goes to SLURM with sbatch.
# EDIT the two lines marked "your cluster" (or override them on the command line,
# see README "Run on SLURM").  The values shipped here are those of the one-node
# test cluster of .ci/slurm.sh, where any account name is accepted.
executor: slurm
# At most this many SLURM jobs queued or running at once.
jobs: 100
# Shared file systems (NFS, Lustre) can show a job's outputs late.
latency-wait: 60
keep-going: true
rerun-incomplete: true

default-resources:
  slurm_account: phasemod # your cluster: `sacctmgr show assoc user=$USER` lists yours
  slurm_partition: debug # your cluster: `sinfo -s` lists the partitions
  cpus_per_task: 1
  mem_mb: 2000
  runtime: 60 # minutes

# Per batch of `batch_size` targets (config/config.yaml); runtime in minutes.
# Measured (Snakemake benchmarks, max RSS and wall time per batch job): the
# 7-hare default survey in one batch, <= 370 MB and <= 7 s per stage up to
# timedelays; the SLURM test's batches (2 targets x 3 quarters) <= 350 MB,
# detect 5-14 s; the 2000-star benchmark at the default batch_size of 50
# full-Kepler targets: largest batch job 716 MB, ~4.2 s of job time per star
# over all stages (docs/performance).  Memory and time grow with batch_size and
# quarters: the limits below leave a wide margin for 50 full-Kepler targets,
# slow nodes and MAST downloads.  Check {results}/benchmarks/ after a first
# run and adjust.
set-resources:
  ingest:
    mem_mb: 2000
    runtime: 60 # includes MAST downloads for `source = mast` rows
  filter:
    mem_mb: 2000
    runtime: 30
  frequencies:
    mem_mb: 3000
    runtime: 120
  timedelays:
    mem_mb: 3000
    runtime: 120
  detect:
    mem_mb: 3000
    runtime: 240 # injection-recovery completeness per target
  fit:
    mem_mb: 3000
    runtime: 240 # a few seconds per converged MCMC fit, binaries only
  catalogue:
    mem_mb: 4000 # reads every batch
    runtime: 30
  recovery:
    mem_mb: 2000 # compares the catalogues with simulated truths
    runtime: 10
  population:
    mem_mb: 4000 # reads the catalogues and the candidates' chains
    runtime: 30

# One SLURM job per `group-components` batches: the per-batch stages of a
# batch run one after the other inside one job (one queue wait, not five), and
# that many batches run side by side in it (cpus_per_task and mem_mb add up,
# runtimes add up over the stages).  2000 targets, batch_size 50: 64 batches
# of ~31 targets, 5 batches per job: 13 jobs of 5 CPUs, plus one catalogue job.  `--cores N` on the
# command line caps a job at N CPUs (batches beyond N then run in series inside
# it, with a longer runtime request).  The catalogue joins every batch and
# stays out of the group.
groups:
  ingest: survey_batch
  filter: survey_batch
  frequencies: survey_batch
  timedelays: survey_batch
  detect: survey_batch
  fit: survey_batch
group-components:
  survey_batch: 5

# No accounting database needed: job status from `squeue` (finished jobs stay
# visible for the cluster's MinJobAge, 300 s by default, far longer than the
# status-check interval below).  Clusters with slurmdbd may use `sacct`.
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 5
# Job names "phasemod_<run id>" in squeue.
slurm-jobname-prefix: phasemod
