rule ingest:
    input:
        targets=batch_path("targets.csv"),
    output:
        lightcurves=batch_path("lightcurves.parquet"),
        rvs=batch_path("simulated_rvs.parquet"),
        star_info=batch_path("star_info.parquet"),
        status=batch_path("status_ingest.parquet"),
    log:
        f"{RESULTS}/logs/ingest/{{batch}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/ingest/{{batch}}.tsv"
    params:
        seed=config["seed"],
        simulate=config["simulate"],
        ingest=config["ingest"],
        # the archive a light curve comes from reruns ingest when changed; how it is fetched
        # (timeouts, retries, caps, offline: the rest of `mast`, read by the script) does not
        archive=config["mast"]["base_url"],
    script:
        "../scripts/ingest.py"
