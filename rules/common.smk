# Settings, targets table and batching shared by every stage.
import os

from phasemod.config import settings
from phasemod.survey.targets import (
    batch_members,
    batch_rv_files,
    read_targets,
    write_batch_tables,
)

# The environment every job inherits (set a variable beforehand to override):
# one thread per job: Snakemake runs --cores jobs side by side, and each job's
# BLAS (numpy's least squares) would otherwise start a thread per core and
# oversubscribe them (profile of issue 18: 1.8 CPU seconds per wall second in
# the frequency stage).  benchmarks/bench_startup.py gives its jobs the same.
JOB_ENVIRONMENT = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
for _var, _value in JOB_ENVIRONMENT.items():
    os.environ.setdefault(_var, _value)


configfile: "config/config.yaml"


# Every setting the config files and --config leave out takes its default from
# phasemod/config_schema.yaml (the one place for defaults), and all are validated.
config.update(settings(config))
for _key in ("targets", "results"):
    if _key not in config:
        raise ValueError(
            f"phasemod: the config needs `{_key}` (see config/config.yaml)"
        )

RESULTS = config["results"]
TARGETS = read_targets(config["targets"])
HAS_SIMULATED = (
    bool((TARGETS["source"] == "simulate").any()) if "source" in TARGETS else False
)
# Batches are keyed by target id (phasemod.survey.targets.batch_of), and each
# batch's rows go to its own table, written only when they changed: a batch's
# jobs take that table as input, so adding, removing or reordering rows reruns
# only the batches whose rows changed (README "Running a survey").
BATCH_TARGETS = batch_members(TARGETS, config["batch_size"])
BATCHES = write_batch_tables(
    config["targets"], f"{RESULTS}/batches", config["batch_size"]
)


def batch_path(name):
    """Path of a per-batch file of a stage."""
    return f"{RESULTS}/batches/{{batch}}/{name}"


def batch_targets(wildcards):
    """The rows of the batch ``wildcards.batch`` (none for a batch not in the survey)."""
    return BATCH_TARGETS.get(wildcards.batch, TARGETS.iloc[:0])


def batch_files(name, suffix=".parquet"):
    """Every batch's table ``name`` (input of the catalogue)."""
    return expand(f"{RESULTS}/batches/{{batch}}/{name}{suffix}", batch=BATCHES)
