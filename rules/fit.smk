rule fit:
    input:
        targets=batch_path("targets.csv"),
        timedelays=batch_path("timedelays.parquet"),
        detections=batch_path("detections.parquet"),
        status=batch_path("status_detect.parquet"),
        simulated_rvs=batch_path("simulated_rvs.parquet"),
        rv=lambda wc: batch_rv_files(batch_targets(wc)),
    output:
        candidates=batch_path("candidates.parquet"),
        status=batch_path("status_fit.parquet"),
        chains=directory(f"{RESULTS}/chains/{{batch}}"),
        figures=report(
            directory(f"{RESULTS}/figures/orbits/{{batch}}"),
            patterns=["{name}.png"],
            caption="../report/orbits.rst",
            category="Orbits",
        ),
    log:
        f"{RESULTS}/logs/fit/{{batch}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/fit/{{batch}}.tsv"
    params:
        seed=config["seed"],
        m1=config["m1"],
        fit=config["fit"],
    script:
        "../scripts/fit.py"
