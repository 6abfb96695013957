# phasemod survey workflow: targets table -> light curves -> high-pass filter ->
# frequencies -> time delays -> detection and limits -> MCMC orbits -> catalogues.  Each stage runs once per batch of
# targets (config: batch_size), so a survey of thousands of stars costs tens of
# Python start-ups per stage, not thousands.


report: "report/workflow.rst"


include: "rules/common.smk"
include: "rules/ingest.smk"
include: "rules/filter.smk"
include: "rules/frequencies.smk"
include: "rules/timedelays.smk"
include: "rules/detect.smk"
include: "rules/fit.smk"
include: "rules/catalogue.smk"
include: "rules/population.smk"
include: "rules/recovery.smk"
include: "rules/validation.smk"
include: "rules/download.smk"


rule all:
    default_target: True
    input:
        f"{RESULTS}/catalogue/targets.parquet",
        f"{RESULTS}/catalogue/frequencies.parquet",
        f"{RESULTS}/catalogue/timedelays.parquet",
        f"{RESULTS}/catalogue/candidates.parquet",
        f"{RESULTS}/catalogue/detection_limits.parquet",
        f"{RESULTS}/catalogue/completeness.parquet",
        f"{RESULTS}/figures/survey_limits.png",
        # completeness-corrected binary fractions, e-P diagram, f(M) and q (rules/population.smk)
        f"{RESULTS}/population/summary.parquet",
        # hare and hounds: simulated targets are scored against their truth
        [f"{RESULTS}/validation/recovery.txt"] if HAS_SIMULATED else [],
