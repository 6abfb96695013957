rule detect:
    input:
        targets=batch_path("targets.csv"),
        timedelays=batch_path("timedelays.parquet"),
        status=batch_path("status_timedelays.parquet"),
        lightcurves=batch_path("filtered.parquet"),
        frequencies=batch_path("frequencies.parquet"),
    output:
        detections=batch_path("detections.parquet"),
        limits=batch_path("detection_limits.parquet"),
        completeness=batch_path("completeness.parquet"),
        injections=batch_path("injections.parquet"),
        status=batch_path("status_detect.parquet"),
        figure_status=batch_path("status_figures.parquet"),
        # limit and completeness figures per candidate and a sample of the rest (config: figures.limits)
        figures=report(
            directory(f"{RESULTS}/figures/batches/{{batch}}"),
            patterns=["{name}.png"],
            caption="../report/limits.rst",
            category="Detection limits",
        ),
        # one vetting figure per candidate and a sample of the rest (config: figures)
        vetting=report(
            directory(f"{RESULTS}/figures/vetting/{{batch}}"),
            patterns=["{name}_vetting.png"],
            caption="../report/vetting.rst",
            category="Vetting",
        ),
    log:
        f"{RESULTS}/logs/detect/{{batch}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/detect/{{batch}}.tsv"
    params:
        seed=config["seed"],
        m1=config["m1"],
        detect=config["detect"],
        limits=config["limits"],
        completeness=config["completeness"],
        # the whole-hound injections meet the survey's own hound
        injections=config["injections"],
        frequencies=config["frequencies"],
        timedelays=config["timedelays"],
        figures=config["figures"],
    script:
        "../scripts/detect.py"
