# Hare and hounds at survey scale: score a finished survey of simulated targets
# against their truth (the targets table) and write the validation report.
# Only defined when config["validation"] is set (config/validation.yaml):
#   snakemake all validation --cores 2 --configfile config/validation.yaml
import sys

if config.get("validation"):

    rule validation:
        input:
            targets=config["targets"],
            catalogue=f"{RESULTS}/catalogue/targets.parquet",
            candidates=f"{RESULTS}/catalogue/candidates.parquet",
        output:
            report=config["validation"]["report"],
            scores=f"{RESULTS}/validation/scores.parquet",
        log:
            f"{RESULTS}/logs/validation.log",
        benchmark:
            f"{RESULTS}/benchmarks/validation.tsv"
        params:
            figures=config["validation"]["figures"],
            results=RESULTS,
            python=sys.executable,  # the interpreter running Snakemake, which has phasemod
        shell:
            # every value quoted: paths with spaces work, and a config value never runs as a command
            "{params.python:q} -m phasemod.validation --targets {input.targets:q} --results {params.results:q}"
            " --report {output.report:q} --figures {params.figures:q} > {log:q} 2>&1"
