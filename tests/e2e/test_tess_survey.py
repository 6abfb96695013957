"""A small TESS survey through the workflow, from the loopback archive (tests/mast_mirror.py).

`snakemake download` fetches `tic` rows from the mirror's TESS layout (SPOC 2-min, QLP FFI), then the
survey runs offline: a TESS binary (the hare's orbit known) is found with its period and a1 sin i / c,
a single TESS star is not, a star not in the archive fails alone.
"""

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from phasemod.simulate.tess import simulate_tess_star
from phasemod.tables import read_table

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"
sys.path.insert(0, str(REPO / "tests"))
from mast_mirror import MastMirror, build_mirror, build_tess_mirror, fake_lightcurve, fake_tess_lightcurve  # noqa: E402

BINARY_TIC, SINGLE_TIC, MISSING_TIC = 307210830, 441462736, 7
BOTH_KIC, BOTH_TIC = 9651065, 164173105  # a Kepler-field star in both archives
ORBIT = dict(porb=12.0, asini=120.0, e=0.1, varpi=1.0, phi_p=0.3)


def snakemake(*args, results: Path, targets: Path):
    cmd = [str(SNAKEMAKE), "--cores", "2", *args, "--config", f"targets={targets}", f"results={results}"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout + proc.stderr


@pytest.mark.slow  # ~110 s on a busy 2-core machine: seven Snakemake jobs, ~8 s each of it imports
def test_tess_survey_from_the_mirror(tmp_path, monkeypatch):
    for var in ("http_proxy", "https_proxy", "all_proxy", "HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY"):
        monkeypatch.delenv(var, raising=False)
    # a binary in six 30-min FFI sectors of the primary mission (QLP), a single star in two 10-min sectors (SPOC)
    binary, _ = simulate_tess_star({**ORBIT, "n_modes": 6, "noise_mmag": 0.3}, "14-19", 1800.0, seed=3, target="bin")
    single, _ = simulate_tess_star({"n_modes": 6, "noise_mmag": 0.3}, "40-41", 600.0, seed=3, target="single")
    build_mirror(tmp_path / "archive", {BOTH_KIC: fake_lightcurve(BOTH_KIC, n_per_quarter=1500)})
    both = fake_tess_lightcurve(BOTH_TIC, (40,), 120.0, days=3.0)
    build_tess_mirror(tmp_path / "archive", {BINARY_TIC: {"qlp": binary}, SINGLE_TIC: {"spoc": single},
                                             BOTH_TIC: {"spoc": both}})
    rows = [{"target": "tess_binary", "source": "mast", "tic": BINARY_TIC, "sectors": "14-19"},
            {"target": "tess_single", "source": "mast", "tic": f"TIC {SINGLE_TIC}", "sectors": "39-41"},
            {"target": "tess_missing", "source": "mast", "tic": MISSING_TIC, "sectors": "14"},
            {"target": "kepler_and_tess", "source": "mast", "kic": BOTH_KIC, "tic": BOTH_TIC, "sectors": "40"}]
    targets = tmp_path / "targets.csv"
    pd.DataFrame(rows).to_csv(targets, index=False)
    results, cache = tmp_path / "results", tmp_path / "cache"
    settings = tmp_path / "settings.yaml"
    with MastMirror(tmp_path / "archive") as archive:
        settings.write_text(
            f"mast:\n  base_url: {archive.base_url}\n  tess_base_url: {archive.tess_base_url}\n  hlsp_base_url: {archive.hlsp_base_url}\n"
            f"  cache_dir: {cache}\n  retries: 0\n  offline: true\n"
            "injections:\n  targets_per_batch: 0\n"
            "completeness:\n  n_porb: 3\n  n_asini: 2\n  n_per_cell: 2\n"
            "figures:\n  vetting: none\n  vetting_sample: 0\n"
            "fit:\n  n_chains: 2\n  n_steps: 300\n  n_burn: 300\n  max_steps: 600\n"
            "timedelays:\n  segment_length: 4.0\n"
        )
        snakemake("download", "--configfile", str(settings), results=results, targets=targets)
    report = read_table(results / "download" / "report.parquet").set_index("tic")
    assert report.loc[BINARY_TIC, "status"] == "ok" and report.loc[BINARY_TIC, "files"] == 6
    assert report.loc[SINGLE_TIC, "status"] == "ok" and report.loc[SINGLE_TIC, "files"] == 2
    assert report.loc[MISSING_TIC, "status"] == "failed"
    assert report.loc[BOTH_TIC, "status"] == "ok" and report.loc[BOTH_TIC, "files"] == 1
    assert (report["kic"] == BOTH_KIC).sum() == 1 and report.loc[report["kic"] == BOTH_KIC, "files"].iloc[0] == 3

    # the survey, offline (the mirror is gone)
    snakemake("--configfile", str(settings), results=results, targets=targets)
    cat = read_table(results / "catalogue" / "targets.parquet").set_index("target")
    assert cat.loc["tess_binary", "status"] == "binary", cat.loc["tess_binary", "reason"]
    assert cat.loc["tess_single", "status"] in ("not_detected", "unsuitable"), cat.loc["tess_single", "reason"]
    assert cat.loc["tess_missing", "status"] == "failed"
    assert "not in the cache" in cat.loc["tess_missing", "reason"]
    cands = read_table(results / "catalogue" / "candidates.parquet").set_index("target")
    fit = cands.loc["tess_binary"]
    assert abs(fit["porb"] - ORBIT["porb"]) < 0.1
    assert abs(fit["asini"] - ORBIT["asini"]) < 4 * max(fit["asini_err_minus"], fit["asini_err_plus"], 1.0)
    lcs = pd.concat(read_table(p) for p in results.rglob("lightcurves.parquet"))
    assert set(lcs.loc[lcs["target"] == "tess_binary", "cadence"]) == {1800.0}
    assert set(lcs.loc[lcs["target"] == "tess_single", "sector"]) == {40, 41}
    # both missions in one light curve; its one mode cannot fix the cycle count across the gap,
    # so its delays are Kepler's and the reason says why
    assert set(lcs.loc[lcs["target"] == "kepler_and_tess", "sector"]) == {-1, 40}
    assert cat.loc["kepler_and_tess", "status"] != "failed", cat.loc["kepler_and_tess", "reason"]
    info = pd.concat(read_table(p) for p in results.rglob("timedelay_info.parquet")).set_index("target")
    assert "Kepler + TESS: TESS not used" in info.loc["kepler_and_tess", "segment_reason"]
