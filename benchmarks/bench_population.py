"""Population statistics on synthetic surveys with known answers (issue 19; no light curves).

    python benchmarks/bench_population.py [n_targets] [n_seeds] [truth_m2_prior] [truth_m2_lo]

1. One survey of ``n_targets`` (default 2000) stars, binary fraction 0.5, log-uniform P over
   10-3000 d and m2 over 0.0125-2 Msun, isotropic inclinations, a known completeness per star
   (phasemod.population.synthetic): each bin's corrected fraction against the truth, in sigma.
2. Coverage: the same 300 stars with their companions redrawn ``n_seeds`` times (default 200):
   how often each bin's 68 per cent interval holds the truth.

``truth_m2_prior`` (``log_uniform``, the default, or ``uniform``) is the distribution the companions'
masses are drawn from; the analysis always assumes the default ``population.m2_prior`` (log-uniform),
so ``uniform`` measures what a wrong m2 prior costs.

    python benchmarks/bench_population.py pipeline OUT_FOLDER [n_stars] [fraction]

    python benchmarks/bench_population.py eccentric [n_targets]

draws ``n_targets`` (default 2000) stars whose companions have e uniform on 0-0.95 (the injections
0-0.8) and leaves detected companions beyond 967 d (span / 1.5 cycles) unfitted long-period
candidates: the fractions with ``population.eccentricity`` set to the companions' distribution and
left at the injections', and the long-period row against the truth.

    python benchmarks/bench_population.py pipeline OUT_FOLDER [n_stars] [fraction]

writes a simulated population for the whole light-curve pipeline instead: ``OUT_FOLDER/targets.csv``
(``n_stars`` simulated stars, default 150; with probability ``fraction``, default 0.5, a companion
of log-uniform P over 10-3000 d, log-uniform m2 over 0.08-2 Msun, isotropic inclination, e uniform
over 0-0.6 around m1 = 1.8 Msun; 0.1-1 mmag noise, 6-12 modes), ``OUT_FOLDER/truth.csv`` (the
companions) and ``OUT_FOLDER/config.yaml``; run it with
``snakemake all --cores 2 --configfile OUT_FOLDER/config.yaml`` and score it with
``python benchmarks/bench_population.py score OUT_FOLDER``.
"""

import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.population import draws as pdraws
from phasemod.population.config import PopulationConfig
from phasemod.population.statistics import (
    Sample, completeness_matrix, fraction_table, joint_fraction_table, mass_cells, period_cells, population_tables,
    sample)
from phasemod.population.geometry import asini_of_masses
from phasemod.population.synthetic import synthetic_survey, true_fraction
from phasemod.seeding import target_rng

#: The simulated population of the pipeline run: P [d], m2 [Msun] (log-uniform), e (uniform), m1 [Msun].
PIPELINE_TRUTH = {"porb": (10.0, 3000.0), "m2": (0.08, 2.0), "e": (0.0, 0.6), "m1": 1.8}


def z_of(frame, survey):
    truth = np.array([true_fraction(survey, *r) for r in frame[["porb_lo", "porb_hi", "m2_lo", "m2_hi"]].to_numpy()])
    err = np.where(frame["fraction"] > truth, frame["fraction_err_minus"], frame["fraction_err_plus"])
    return (frame["fraction"].to_numpy() - truth) / err, truth


def main(n_targets=2000, n_seeds=200, truth_prior="log_uniform", m2_lo=0.0125):
    """The fractions of one large synthetic survey against the truth, then their coverage over seeded redraws.

    ``m2_lo`` [Msun] is the lowest companion mass drawn (0.08: no brown dwarfs, while the bins start at
    0.0125); against m2 both the per-bin (``corrected``) and the jointly inferred (``joint``) rows are scored.
    """
    t0 = time.time()
    m2_range = (float(m2_lo), 2.0)
    s = synthetic_survey(n_targets, 0.5, seed=1, pb2_fraction=0.1, m2_prior=truth_prior, m2_range=m2_range)
    out = population_tables(s.targets, s.candidates, s.completeness, s.limits, seed=1)
    print(f"## {n_targets} synthetic stars (m2 {truth_prior} over {m2_range[0]:g}-{m2_range[1]:g} Msun), "
          f"{len(s.candidates)} detected; statistics in {time.time() - t0:.1f} s\n")
    print("| axis | kind | bin | n detected | mean completeness | fraction | truth | (fraction - truth) / sigma |")
    print("|---|---|---|---|---|---|---|---|")
    for name, axis in (("fraction_period", "porb"), ("fraction_mass", "m2")):
        f = out[name][0]
        f = f[f["kind"] != "lower_limit"]  # the row P > span (long-period candidates) has no truth here
        z, truth = z_of(f, s)
        for r, zz, tt in zip(f.to_dict("records"), z, truth):
            b = f"{r['porb_lo']:g}-{r['porb_hi']:g} d" if axis == "porb" else f"{r['m2_lo']:g}-{r['m2_hi']:g} Msun"
            print(f"| {axis} | {r['kind']} | {b} | {r['n_detected']} | {r['completeness_mean']:.3f} | "
                  f"{r['fraction']:.4f} -{r['fraction_err_minus']:.4f} +{r['fraction_err_plus']:.4f} | {tt:.4f} | {zz:+.2f} |")
    summ = out["summary"][0].set_index("item")["value"]
    print(f"\ntotal (10-3000 d, 0.08-2 Msun): {summ['total_fraction']:.4f} -{summ['total_fraction_err_minus']:.4f} "
          f"+{summ['total_fraction_err_plus']:.4f}, truth {true_fraction(s, 10, 3000, 0.08, 2.0):.4f}")

    t0 = time.time()
    cfg = PopulationConfig.from_any({"n_sub": 4, "n_cosi": 12})
    base = synthetic_survey(300, 0.5, seed=0, layout_seed=7, m2_prior=truth_prior, m2_range=m2_range)
    smp0 = sample(base.targets, base.candidates, base.completeness, base.limits, cfg)
    cms = {"porb": completeness_matrix(smp0, period_cells(cfg), cfg.n_cosi),
           "m2": completeness_matrix(smp0, mass_cells(cfg), cfg.n_cosi)}
    estimators = [("porb", "corrected", fraction_table), ("m2", "corrected", fraction_table),
                  ("m2", "joint", joint_fraction_table)]
    z_all = {(axis, kind): [] for axis, kind, _ in estimators}
    for seed in range(n_seeds):
        s = synthetic_survey(300, 0.5, seed=seed, layout_seed=7, m2_prior=truth_prior, m2_range=m2_range)
        smp = Sample(smp0.targets, smp0.m1, smp0.functions, s.candidates, set(s.candidates["target"]), 0)
        d, _ = pdraws.draw_catalogue(smp.candidates, {}, 40, seed, prior=cfg.m2_prior, support=(0.0125, 2.0))
        med = d.groupby("target")[["porb", "m2"]].median().reset_index()
        for axis, kind, table in estimators:
            extra = (seed,) if kind == "joint" else ()
            z, _ = z_of(table(smp, cms[axis], d, med, axis, cfg, *extra), s)
            z_all[(axis, kind)].append(z)
    print(f"\n## coverage over {n_seeds} seeded surveys of 300 stars ({time.time() - t0:.0f} s)\n")
    for (axis, kind), zs in z_all.items():
        z = np.array(zs)
        print(f"{axis} {kind}: truth within 1 sigma {np.mean(np.abs(z) <= 1):.3f}, within 2 sigma "
              f"{np.mean(np.abs(z) <= 2):.3f} ({z.size} intervals); per bin within 1 sigma "
              f"{np.round(np.mean(np.abs(z) <= 1, axis=0), 2).tolist()}, within 2 "
              f"{np.round(np.mean(np.abs(z) <= 2, axis=0), 2).tolist()}")


def eccentric(n_targets=2000):
    """Companions of e up to 0.95 and unfitted long-period candidates: e assumed right and left at the injections'."""
    s = synthetic_survey(n_targets, 0.5, seed=3, e_range=(0.0, 0.95), long_period_beyond=1450.0 / 1.5)
    print(f"## {n_targets} stars, e uniform on 0-0.95, {len(s.candidates)} fitted, "
          f"{(s.targets['status'] == 'long_period_candidate').sum()} unfitted long-period candidates\n")
    print("| e assumed | axis | bin | fraction | truth | z |\n|---|---|---|---|---|---|")
    for label, assumed in (("0-0.95 (right)", {"distribution": "uniform", "low": 0.0, "high": 0.95}),
                           ("injections' 0-0.8", None)):
        t0 = time.time()
        out = population_tables(s.targets, s.candidates, s.completeness, s.limits, {"eccentricity": assumed}, seed=1,
                                injected_eccentricity=s.injected_eccentricity)
        for name, axis in (("fraction_period", "porb"), ("fraction_mass", "m2")):
            f = out[name][0]
            for r in f.to_dict("records"):
                if r["kind"] == "lower_limit":
                    truth = true_fraction(s, r["porb_lo"], 3000.0, 0.0125, 2.0)
                    print(f"| {label} | porb | > {r['porb_lo']:.0f} d (lower limit) | {r['fraction']:.4f} "
                          f"-{r['fraction_err_minus']:.4f} +{r['fraction_err_plus']:.4f} | {truth:.4f} | |")
                    continue
                truth = true_fraction(s, r["porb_lo"], r["porb_hi"], r["m2_lo"], r["m2_hi"])
                err = r["fraction_err_minus"] if r["fraction"] > truth else r["fraction_err_plus"]
                b = f"{r['porb_lo']:g}-{r['porb_hi']:g} d" if axis == "porb" else f"{r['m2_lo']:g}-{r['m2_hi']:g} Msun"
                print(f"| {label} | {axis} | {b} | {r['fraction']:.4f} -{r['fraction_err_minus']:.4f} "
                      f"+{r['fraction_err_plus']:.4f} | {truth:.4f} | {(r['fraction'] - truth) / err:+.2f} |")
        summ = out["summary"][0].set_index("item")["value"]
        print(f"| {label} | total | 10-3000 d, 0.08-2 Msun | {summ['total_fraction']:.4f} "
              f"-{summ['total_fraction_err_minus']:.4f} +{summ['total_fraction_err_plus']:.4f} | "
              f"{true_fraction(s, 10, 3000, 0.08, 2.0):.4f} | ({time.time() - t0:.0f} s) |")


def pipeline_population(folder, n_stars=150, fraction=0.5, seed=19):
    """Write targets.csv, truth.csv and config.yaml of a simulated population for the whole pipeline."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = target_rng(seed, "", "pipeline_population")
    n = int(n_stars)
    has = rng.uniform(size=n) < fraction
    porb = np.exp(rng.uniform(*np.log(PIPELINE_TRUTH["porb"]), n))
    m2 = np.exp(rng.uniform(*np.log(PIPELINE_TRUTH["m2"]), n))
    cos_i = rng.uniform(size=n)
    asini = asini_of_masses(porb, PIPELINE_TRUTH["m1"], m2, np.sqrt(1.0 - cos_i**2))
    e = rng.uniform(*PIPELINE_TRUTH["e"], n)
    noise = np.exp(rng.uniform(np.log(0.1), np.log(1.0), n))
    rows = pd.DataFrame({
        "target": [f"pop{i:04d}" for i in range(n)], "source": "simulate",
        "porb": np.where(has, np.round(porb, 4), np.nan), "asini": np.where(has, np.round(asini, 4), 0.0),
        "e": np.where(has, np.round(e, 4), np.nan), "varpi": np.where(has, np.round(rng.uniform(0, 2 * np.pi, n), 4), np.nan),
        "phi_p": np.where(has, np.round(rng.uniform(size=n), 4), np.nan), "noise_mmag": np.round(noise, 4),
        "n_modes": rng.integers(6, 13, n), "spectrum": "typical", "l_max": 2, "pulsators": 1})
    rows.to_csv(folder / "targets.csv", index=False)
    pd.DataFrame({"target": rows["target"], "has_companion": has, "porb": porb, "m2": m2, "cos_i": cos_i,
                  "asini": asini, "e": e}).to_csv(folder / "truth.csv", index=False)
    (folder / "config.yaml").write_text(
        f"# simulated population (benchmarks/bench_population.py pipeline): f = {fraction}, {n} stars\n"
        f"targets: {folder / 'targets.csv'}\nresults: {folder / 'results'}\nbatch_size: 25\n"
        "injections:\n  per_target: 0\n")
    print(f"{n} stars, {int(has.sum())} with a companion: {folder}")


def pipeline_score(folder):
    """Each bin's fraction of the pipeline run against the truth drawn from (and the realised one)."""
    folder = Path(folder)
    truth = pd.read_csv(folder / "truth.csv")
    res = folder / "results" / "population"
    targets = pd.read_parquet(folder / "results" / "catalogue" / "targets.parquet")
    print("status counts:", targets["status"].value_counts().to_dict())
    frac = sum(truth["has_companion"]) / len(truth)
    (plo, phi), (mlo, mhi) = PIPELINE_TRUTH["porb"], PIPELINE_TRUTH["m2"]
    print("| axis | bin | n detected | mean completeness | fraction | truth (expected) | realised | z |")
    print("|---|---|---|---|---|---|---|---|")
    for name, axis in (("fraction_period", "porb"), ("fraction_mass", "m2")):
        f = pd.read_parquet(res / f"{name}.parquet")
        for r in f.to_dict("records"):
            if r.get("kind") == "lower_limit":  # companions of any m2 beyond the span: a lower limit
                r = {**r, "m2_lo": mlo, "m2_hi": mhi}
            share_p = max(0.0, np.log(min(r["porb_hi"], phi) / max(r["porb_lo"], plo))) / np.log(phi / plo)
            share_m = max(0.0, np.log(min(r["m2_hi"], mhi) / max(r["m2_lo"], mlo))) / np.log(mhi / mlo)
            expected = frac * share_p * share_m
            inside = truth["has_companion"] & truth["porb"].between(r["porb_lo"], r["porb_hi"]) \
                & truth["m2"].between(r["m2_lo"], r["m2_hi"])
            realised = inside.sum() / len(truth)
            err = r["fraction_err_minus"] if r["fraction"] > expected else r["fraction_err_plus"]
            b = f"{r['porb_lo']:g}-{r['porb_hi']:g} d" if axis == "porb" else f"{r['m2_lo']:g}-{r['m2_hi']:g} Msun"
            b += " (lower limit)" if r.get("kind") == "lower_limit" else ""
            print(f"| {axis} | {b} | {r['n_detected']} | {r['completeness_mean']:.3f} | {r['fraction']:.3f} "
                  f"-{r['fraction_err_minus']:.3f} +{r['fraction_err_plus']:.3f} | {expected:.3f} | {realised:.3f} | "
                  f"{(r['fraction'] - expected) / err:+.2f} |")
    summ = pd.read_parquet(res / "summary.parquet").set_index("item")["value"]
    print("summary:", {k: round(float(v), 4) for k, v in summ.items()})


if __name__ == "__main__":
    if sys.argv[1:2] == ["pipeline"]:
        pipeline_population(sys.argv[2], *(int(a) for a in sys.argv[3:4]), *(float(a) for a in sys.argv[4:5]))
    elif sys.argv[1:2] == ["eccentric"]:
        eccentric(*(int(a) for a in sys.argv[2:3]))
    elif sys.argv[1:2] == ["score"]:
        pipeline_score(sys.argv[2])
    else:
        main(*(int(a) for a in sys.argv[1:3]), *sys.argv[3:4], *(float(a) for a in sys.argv[4:5]))
