"""Write the targets table of the validation survey (hare and hounds at survey scale).

Every row is a ``source = simulate`` target whose columns fix the hare, so the
table itself is the truth the survey is scored against
(:mod:`phasemod.validation`).  Two parts:

* the paper's experiments (Murphy, Shibahashi & Bedding 2016), one group each,
  the group being the target id up to the first ``_``:

  - ``under``: undersampling of the orbit by the segments (Fig 7):
    a1 sin i / c = 200 s, varpi = 5 rad, e = 0.05 / 0.4 / 0.8, at P / (10-d
    segment) = 1/eta = 4, 10, 20 (the survey chooses the segment length
    itself, so 1/eta is set through P = 40, 100, 200 d);
  - ``noise``: three well-separated radial modes ("radial3") with white noise
    0, 0.2 and 2 mmag per point (Sect 4, oscillation_noise figure), orbit
    P = 300 d, a1 sin i / c = 100 s, e = 0.2;
  - ``crowd``: single stars with every mode of l = 0..l_max, l_max = 1..4
    (spurious peaks must not become detections);
  - ``detlim``: the detection-limit single star, 0.13 mmag noise, l = 0..4;
  - ``period``: P = 5 d to 3000 d on the 1500-d light curve;
  - ``pb2``: both stars pulsate;
  - ``rv``: binaries with 20 RV epochs (``n_rv``);

* ``hare``: a random catalogue of N systems drawn by
  :func:`phasemod.simulate.hares.hare_catalogue` (singles, PB1 and PB2
  binaries over P, a1 sin i / c, e, noise, amplitude and spectrum type), each
  written out as explicit columns.

Usage::

    python benchmarks/make_validation_targets.py --n-random 300 --out config/validation_targets.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod import orbit
from phasemod.simulate.hares import HareDistributions, hare_catalogue

#: Columns of the targets table (all StarSpec fields or target/source).
COLUMNS = ["target", "source", "porb", "asini", "e", "varpi", "phi_p", "noise_mmag", "n_modes",
           "spectrum", "l_max", "amp_max", "pulsators", "q", "n_rv"]

#: Seed of the random catalogue's draws (independent of the survey seed that seeds the simulation).
CATALOGUE_SEED = 909


def _row(target, **values):
    return {"target": target, "source": "simulate", **values}


def experiment_rows() -> list[dict]:
    """The paper's experiments as targets-table rows (see the module docstring)."""
    rows = []
    # Undersampling (Fig 7): 1/eta = P / 10 d.
    for e in (0.05, 0.4, 0.8):
        for ratio in (4, 10, 20):
            rows.append(_row(f"under_e{e:.2f}_r{ratio:02d}", porb=10.0 * ratio, asini=200.0, e=e, varpi=5.0,
                             phi_p=0.3, noise_mmag=0.2, n_modes=10, spectrum="typical", l_max=2, pulsators=1))
    # Noise: three radial modes.
    for noise in (0.0, 0.2, 2.0):
        rows.append(_row(f"noise_{noise:.1f}mmag", porb=300.0, asini=100.0, e=0.2, varpi=3.0, phi_p=0.5,
                         noise_mmag=noise, spectrum="radial3", pulsators=1))
    # Mode crowding without binarity: every mode up to l_max.
    for l_max in (1, 2, 3, 4):
        rows.append(_row(f"crowd_l{l_max}", asini=0.0, noise_mmag=0.2, spectrum="typical", l_max=l_max,
                         pulsators=1))
    # The detection-limit star: sigma = 0.13 mmag, l = 0..4, every mode.
    rows.append(_row("detlim_single", asini=0.0, noise_mmag=0.13, spectrum="typical", l_max=4, pulsators=1))
    # Periods from 5 d to 3000 d on the 1500-d light curve; a1 sin i / c capped at f(M) = 0.5 Msun.
    for porb in (5.0, 20.0, 100.0, 500.0, 1500.0, 3000.0):
        asini = min(150.0, (0.5 / orbit.mass_function(porb, 1.0)) ** (1.0 / 3.0))
        rows.append(_row(f"period_{porb:04.0f}d", porb=porb, asini=round(float(asini), 3), e=0.3, varpi=2.0,
                         phi_p=0.7, noise_mmag=0.2, n_modes=10, spectrum="typical", l_max=2, pulsators=1))
    # PB2: both stars pulsate (q = m2 / m1).
    for i, (porb, asini, e, q) in enumerate([(100.0, 80.0, 0.5, 0.9), (400.0, 150.0, 0.2, 0.7),
                                             (30.0, 40.0, 0.1, 0.8)]):
        rows.append(_row(f"pb2_{i + 1}", porb=porb, asini=asini, e=e, varpi=2.5, phi_p=0.1, noise_mmag=0.2,
                         n_modes=8, spectrum="typical", l_max=1, pulsators=2, q=q))
    # RVs: 20 epochs of the primary.
    for i, (porb, asini, e) in enumerate([(50.0, 30.0, 0.3), (272.0, 185.0, 0.47), (1000.0, 200.0, 0.6)]):
        rows.append(_row(f"rv_{i + 1}", porb=porb, asini=asini, e=e, varpi=2.2, phi_p=0.4, noise_mmag=0.2,
                         n_modes=10, spectrum="typical", l_max=2, pulsators=1, n_rv=20))
    return rows


def random_rows(n: int, seed: int = CATALOGUE_SEED) -> list[dict]:
    """``n`` random hares from :func:`hare_catalogue`, as explicit targets-table rows."""
    dist = HareDistributions(fraction_single=0.3, fraction_pb2=0.05, l_max=3)
    truth = hare_catalogue(n, seed=seed, distributions=dist, prefix="hare_")
    rows = []
    for r in truth.to_dict("records"):
        binary = bool(r["is_binary"])
        rows.append(_row(
            r["target"],
            porb=r["porb"] if binary else np.nan, asini=r["asini"] if binary else 0.0,
            e=r["e"] if binary else np.nan, varpi=r["varpi"] if binary else np.nan,
            phi_p=r["phi_p"] if binary else np.nan, noise_mmag=r["noise_mmag"],
            n_modes=r["n_modes"] if r["spectrum"] == "typical" else np.nan, spectrum=r["spectrum"],
            l_max=dist.l_max, amp_max=r["amp_max"], pulsators=int(r["pulsators"]),
            q=r["q"] if int(r["pulsators"]) == 2 else np.nan))
    return rows


def validation_targets(n_random: int = 300) -> pd.DataFrame:
    """The whole validation targets table (experiments, then ``n_random`` random hares)."""
    table = pd.DataFrame(experiment_rows() + random_rows(n_random), columns=COLUMNS)
    for col in ("n_modes", "pulsators", "n_rv", "l_max"):
        table[col] = table[col].astype("Int64")
    return table


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n-random", type=int, default=300, help="systems in the random hare catalogue")
    parser.add_argument("--out", default="config/validation_targets.csv", help="targets table to write")
    args = parser.parse_args(argv)
    table = validation_targets(args.n_random)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False, float_format="%.6g")
    print(f"wrote {args.out}: {len(table)} targets ({len(table) - args.n_random} experiments, "
          f"{args.n_random} random)")


if __name__ == "__main__":
    main()
