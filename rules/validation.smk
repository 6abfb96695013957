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
            "{params.python} -m phasemod.validation --targets {input.targets} --results {params.results}"
            " --report {output.report} --figures {params.figures} > {log} 2>&1"
