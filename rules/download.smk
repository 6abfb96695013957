# Fill the MAST cache for a survey on compute nodes without internet: run on a
# node with internet (a login node), never as a cluster job:
#   snakemake download --cores 1
# then run the survey with mast.offline (README "Run on SLURM").  It has no
# output file, so it runs every time it is asked for (stars already in the
# cache cost no transfer); it is not part of `all`.


localrules:
    download,


rule download:
    input:
        targets=config["targets"],
    log:
        f"{RESULTS}/logs/download.log",
    params:
        report=f"{RESULTS}/download/report.parquet",
        mast=config["mast"],
    script:
        "../scripts/download.py"
