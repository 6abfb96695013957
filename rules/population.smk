# Population statistics of the survey (issue 19): completeness-corrected binary
# fractions against period and companion mass, the e-P diagram, f(M) and q
# distributions, as tables, figures and report pages (phasemod.population).
POPULATION_TABLES = [
    "fraction_period",
    "fraction_mass",
    "survey_completeness",
    "systems",
    "histograms",
    "summary",
]
POPULATION_FIGURES = [
    "fraction_period",
    "fraction_mass",
    "ep_diagram",
    "mass_function",
    "mass_ratio",
]


rule population:
    input:
        targets=f"{RESULTS}/catalogue/targets.parquet",
        candidates=f"{RESULTS}/catalogue/candidates.parquet",
        completeness=f"{RESULTS}/catalogue/completeness.parquet",
        detection_limits=f"{RESULTS}/catalogue/detection_limits.parquet",
        chains=expand(f"{RESULTS}/chains/{{batch}}", batch=BATCHES),
        vetting=expand(f"{RESULTS}/figures/vetting/{{batch}}", batch=BATCHES),
        orbits=expand(f"{RESULTS}/figures/orbits/{{batch}}", batch=BATCHES),
        survey_limits=f"{RESULTS}/figures/survey_limits.png",
    output:
        tables=[f"{RESULTS}/population/{name}.parquet" for name in POPULATION_TABLES],
        figures=[
            report(
                f"{RESULTS}/figures/population/{name}.png",
                caption=f"../report/population_{name}.rst",
                category="Population",
            )
            for name in POPULATION_FIGURES
        ],
        summary_page=report(
            f"{RESULTS}/population/summary.html",
            caption="../report/population_summary.rst",
            category="Survey summary",
        ),
        candidates_page=report(
            f"{RESULTS}/population/candidates.html",
            caption="../report/population_candidates.rst",
            category="Survey summary",
        ),
        # one page per candidate: catalogue row, vetting and orbit figures, corner plot
        pages=report(
            directory(f"{RESULTS}/population/candidates"),
            patterns=["{name}.html"],
            caption="../report/population_candidate.rst",
            category="Candidates",
        ),
    log:
        f"{RESULTS}/logs/population.log",
    benchmark:
        f"{RESULTS}/benchmarks/population.tsv"
    params:
        config=config,
    script:
        "../scripts/population.py"
