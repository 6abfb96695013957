# Settings, targets table and batching shared by every stage.
from phasemod.config import settings
from phasemod.survey.targets import batch_rv_files, n_batches, read_targets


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
BATCHES = [f"{i:04d}" for i in range(n_batches(TARGETS, config["batch_size"]))]


def batch_path(name):
    """Path of a per-batch file of a stage."""
    return f"{RESULTS}/batches/{{batch}}/{name}"


def batch_files(name):
    """Every batch's Parquet table ``name`` (input of the catalogue)."""
    return expand(f"{RESULTS}/batches/{{batch}}/{name}.parquet", batch=BATCHES)
