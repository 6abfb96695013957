rule recovery:
    input:
        # the batches' rows, not the table: reordering its rows reruns nothing
        targets=batch_files("targets", ".csv"),
        catalogue=f"{RESULTS}/catalogue/targets.parquet",
        candidates=f"{RESULTS}/catalogue/candidates.parquet",
    output:
        table=f"{RESULTS}/validation/recovery.parquet",
        text=f"{RESULTS}/validation/recovery.txt",
    log:
        f"{RESULTS}/logs/recovery.log",
    benchmark:
        f"{RESULTS}/benchmarks/recovery.tsv"
    script:
        "../scripts/recovery.py"
