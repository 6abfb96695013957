rule ingest:
    input:
        targets=config["targets"],
    output:
        lightcurves=batch_path("lightcurves.parquet"),
        rvs=batch_path("simulated_rvs.parquet"),
        status=batch_path("status_ingest.parquet"),
    log:
        f"{RESULTS}/logs/ingest/{{batch}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/ingest/{{batch}}.tsv"
    params:
        seed=config["seed"],
        batch_size=config["batch_size"],
        simulate=config.get("simulate", {}),
        ingest=config.get("ingest", {}),
        mast=config.get("mast", {}),
    script:
        "../scripts/ingest.py"
