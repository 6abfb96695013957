"""Population statistics on synthetic surveys with known answers (issue 19; no light curves).

    python benchmarks/bench_population.py [n_targets] [n_seeds] [truth_m2_prior]

1. One survey of ``n_targets`` (default 2000) stars, binary fraction 0.5, log-uniform P over
   10-3000 d and m2 over 0.0125-2 Msun, isotropic inclinations, a known completeness per star
   (phasemod.population.synthetic): each bin's corrected fraction against the truth, in sigma.
2. Coverage: the same 300 stars with their companions redrawn ``n_seeds`` times (default 200):
   how often each bin's 68 per cent interval holds the truth.

``truth_m2_prior`` (``log_uniform``, the default, or ``uniform``) is the distribution the companions'
masses are drawn from; the analysis always assumes the default ``population.m2_prior`` (log-uniform),
so ``uniform`` measures what a wrong m2 prior costs.
"""

import sys
import time

import numpy as np

from phasemod.population import draws as pdraws
from phasemod.population.config import PopulationConfig
from phasemod.population.statistics import (
    Sample, completeness_matrix, fraction_table, mass_cells, period_cells, population_tables, sample)
from phasemod.population.synthetic import synthetic_survey, true_fraction


def z_of(frame, survey):
    truth = np.array([true_fraction(survey, *r) for r in frame[["porb_lo", "porb_hi", "m2_lo", "m2_hi"]].to_numpy()])
    err = np.where(frame["fraction"] > truth, frame["fraction_err_minus"], frame["fraction_err_plus"])
    return (frame["fraction"].to_numpy() - truth) / err, truth


def main(n_targets=2000, n_seeds=200, truth_prior="log_uniform"):
    t0 = time.time()
    s = synthetic_survey(n_targets, 0.5, seed=1, pb2_fraction=0.1, m2_prior=truth_prior)
    out = population_tables(s.targets, s.candidates, s.completeness, s.limits, seed=1)
    print(f"## {n_targets} synthetic stars (m2 {truth_prior}), {len(s.candidates)} detected; "
          f"statistics in {time.time() - t0:.1f} s\n")
    print("| axis | bin | n detected | mean completeness | fraction | truth | (fraction - truth) / sigma |")
    print("|---|---|---|---|---|---|---|")
    for name, axis in (("fraction_period", "porb"), ("fraction_mass", "m2")):
        f = out[name][0]
        z, truth = z_of(f, s)
        for r, zz, tt in zip(f.to_dict("records"), z, truth):
            b = f"{r['porb_lo']:g}-{r['porb_hi']:g} d" if axis == "porb" else f"{r['m2_lo']:g}-{r['m2_hi']:g} Msun"
            print(f"| {axis} | {b} | {r['n_detected']} | {r['completeness_mean']:.3f} | "
                  f"{r['fraction']:.4f} -{r['fraction_err_minus']:.4f} +{r['fraction_err_plus']:.4f} | {tt:.4f} | {zz:+.2f} |")
    summ = out["summary"][0].set_index("item")["value"]
    print(f"\ntotal (10-3000 d, 0.08-2 Msun): {summ['total_fraction']:.4f} -{summ['total_fraction_err_minus']:.4f} "
          f"+{summ['total_fraction_err_plus']:.4f}, truth {true_fraction(s, 10, 3000, 0.08, 2.0):.4f}")

    t0 = time.time()
    cfg = PopulationConfig.from_any({"n_sub": 4, "n_cosi": 12})
    base = synthetic_survey(300, 0.5, seed=0, layout_seed=7, m2_prior=truth_prior)
    smp0 = sample(base.targets, base.candidates, base.completeness, base.limits, cfg)
    cms = {"porb": completeness_matrix(smp0, period_cells(cfg), cfg.n_cosi),
           "m2": completeness_matrix(smp0, mass_cells(cfg), cfg.n_cosi)}
    inside = {"porb": [], "m2": []}
    inside2 = {"porb": [], "m2": []}
    for seed in range(n_seeds):
        s = synthetic_survey(300, 0.5, seed=seed, layout_seed=7, m2_prior=truth_prior)
        smp = Sample(smp0.targets, smp0.m1, smp0.functions, s.candidates, set(s.candidates["target"]), 0)
        d, _ = pdraws.draw_catalogue(smp.candidates, {}, 40, seed, prior=cfg.m2_prior, support=(0.0125, 2.0))
        med = d.groupby("target")[["porb", "m2"]].median().reset_index()
        for axis, cm in cms.items():
            z, _ = z_of(fraction_table(smp, cm, d, med, axis, cfg), s)
            inside[axis] += list(np.abs(z) <= 1.0)
            inside2[axis] += list(np.abs(z) <= 2.0)
    print(f"\n## coverage over {n_seeds} seeded surveys of 300 stars ({time.time() - t0:.0f} s)\n")
    for axis in inside:
        print(f"{axis}: truth within 1 sigma {np.mean(inside[axis]):.3f}, within 2 sigma {np.mean(inside2[axis]):.3f} "
              f"({len(inside[axis])} intervals)")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]), *sys.argv[3:4])
