"""The survey workflow with RV files (paper Sect 4): simulated stars whose RVs the simulator wrote to files."""

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from phasemod.config import defaults
from phasemod.simulate import simulate_star
from phasemod.tables import read_table


@pytest.mark.slow
def test_workflow_with_rv_files(tmp_path):
    """Snakemake end to end: a simulated SB1 and a simulated PB2-SB2 whose RVs the simulator wrote to files."""
    repo = Path(__file__).resolve().parents[2]
    sim_defaults = defaults()["simulate"]["defaults"]
    stars = {
        "sb1": dict(porb=20.0, asini=40.0, e=0.1, varpi=2.0, phi_p=0.3, spectrum="radial3", n_modes=3,
                    quarters="1-8", n_rv=12, rv_err=0.5, gamma=7.0),
        "pb2": dict(porb=100.0, asini=150.0, e=0.5, varpi=1.0, phi_p=0.2, pulsators=2, q=1 / 0.9,
                    spectrum="radial3", n_modes=3, n_modes2=3, quarters="1-8", n_rv=10, n_rv2=10, rv_err=0.5,
                    gamma=-5.0),
    }
    rows = []
    for name, spec in stars.items():
        _, truth = simulate_star({**sim_defaults, **spec}, seed=0, target=name)  # the workflow's seed and target
        row = {"target": name, "source": "simulate", **spec}
        for key, col in (("rv1", "rv_path"), ("rv2", "rv2_path")):
            if truth[key] is not None:
                path = tmp_path / f"{name}_{key}.txt"
                truth[key].to_csv(path, sep=" ", index=False, header=False)
                row[col] = str(path)
        rows.append(row)
    targets = tmp_path / "targets.csv"
    pd.DataFrame(rows).to_csv(targets, index=False)
    results = tmp_path / "results"
    snakemake = Path(sys.executable).parent / "snakemake"
    proc = subprocess.run([str(snakemake), "--cores", "2", "--config", f"targets={targets}", f"results={results}",
                           "seed=0"], cwd=repo, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cands = read_table(results / "catalogue" / "candidates.parquet").set_index("target")
    sb1, pb2 = cands.loc["sb1"], cands.loc["pb2"]
    assert bool(sb1["used_rv"]) and sb1["pulsators"] == 1 and sb1["n_rv"] == 12
    assert abs(sb1["porb"] - 20.0) < 3 * sb1["porb_err_plus"] + 1e-3 and abs(sb1["gamma"] - 7.0) < 0.5
    assert bool(pb2["used_rv"]) and pb2["pulsators"] == 2 and pb2["n_rv"] == 20
    assert pb2["q"] == pytest.approx(1 / 0.9, rel=0.05) and pb2["asini2"] == pytest.approx(135.0, rel=0.05)
    assert pb2["modes_star1"] and pb2["modes_star2"]
