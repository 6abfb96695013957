# The catalogue rule's outputs are update(): Snakemake neither deletes them
# before the job nor after a failure (it restores its backup), and the script
# writes them all or nothing, so a failing rerun keeps the previous good
# catalogue (README "Restart after a crash or kill").
rule catalogue:
    input:
        status=batch_files("status_fit"),
        stars=batch_files("star_info"),
        candidates=batch_files("candidates"),
        frequencies=batch_files("frequencies"),
        timedelays=batch_files("timedelays"),
        info=batch_files("timedelay_info"),
        detections=batch_files("detections"),
        limits=batch_files("detection_limits"),
        completeness=batch_files("completeness"),
        injections=batch_files("injections"),
    output:
        targets=update(f"{RESULTS}/catalogue/targets.parquet"),
        candidates=update(f"{RESULTS}/catalogue/candidates.parquet"),
        frequencies=update(f"{RESULTS}/catalogue/frequencies.parquet"),
        timedelays=update(f"{RESULTS}/catalogue/timedelays.parquet"),
        detection_limits=update(f"{RESULTS}/catalogue/detection_limits.parquet"),
        completeness=update(f"{RESULTS}/catalogue/completeness.parquet"),
        injections=update(f"{RESULTS}/catalogue/injections.parquet"),
        figure=update(
            report(
                f"{RESULTS}/figures/survey_limits.png",
                caption="../report/survey.rst",
                category="Survey",
            )
        ),
    log:
        f"{RESULTS}/logs/catalogue.log",
    benchmark:
        f"{RESULTS}/benchmarks/catalogue.tsv"
    params:
        config=config,
    script:
        "../scripts/catalogue.py"
