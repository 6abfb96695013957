"""Offline compute nodes (README "Run on SLURM"): `snakemake download` on a node with internet
fills the MAST cache, then the survey runs with `mast.offline` where no archive can be reached.

Against the loopback mirror (tests/mast_mirror.py) only; the "compute node" sees the archive's
address refuse every connection.
"""

import socket
import subprocess
import sys
from pathlib import Path

import pandas as pd

from phasemod.tables import read_table

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"
sys.path.insert(0, str(REPO / "tests"))
from mast_mirror import MastMirror, build_mirror, fake_lightcurve  # noqa: E402

STARS = (9651065, 6780873)  # in the archive
NOT_ARCHIVED = 1  # no such star: the download reports it, the survey fails it alone


def snakemake(*args, results: Path, targets: Path):
    cmd = [str(SNAKEMAKE), "--cores", "1", *args, "--config", f"targets={targets}", f"results={results}"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout + proc.stderr


def test_download_on_the_login_node_then_an_offline_survey_on_nodes_without_internet(tmp_path, monkeypatch):
    for var in ("http_proxy", "https_proxy", "all_proxy", "HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY"):
        monkeypatch.delenv(var, raising=False)
    build_mirror(tmp_path / "archive", {kic: fake_lightcurve(kic) for kic in STARS})
    targets = tmp_path / "targets.csv"
    rows = [{"target": f"kic{kic}", "source": "mast", "kic": kic} for kic in (*STARS, NOT_ARCHIVED)]
    pd.DataFrame(rows + [{"target": "hare", "source": "simulate", "kic": ""}]).to_csv(targets, index=False)
    results, cache = tmp_path / "results", tmp_path / "cache"
    # README "Run on SLURM": one config file for both steps; `download` goes online whatever `offline` says
    settings = tmp_path / "cluster.yaml"

    # login node: `snakemake download`, a local job that is no part of `all`
    assert "rule download:" not in snakemake("-n", results=results, targets=targets)
    with MastMirror(tmp_path / "archive") as archive:
        settings.write_text(f"mast:\n  base_url: {archive.base_url}\n  cache_dir: {cache}\n  retries: 0\n  offline: true\n")
        out = snakemake("download", "--configfile", str(settings), results=results, targets=targets)
        port = archive.port
    assert "localrule download:" in out
    report = read_table(results / "download" / "report.parquet").set_index("kic")
    assert report.loc[list(STARS), "status"].eq("ok").all() and report.loc[list(STARS), "files"].eq(3).all()
    assert report.loc[NOT_ARCHIVED, "status"] == "failed" and "HTTP 404" in report.loc[NOT_ARCHIVED, "reason"]
    assert len(list(cache.rglob("*_llc.fits"))) == 6

    # compute nodes: the archive's address refuses every connection (bound, never listening)
    with socket.socket() as closed:
        closed.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        closed.bind(("127.0.0.1", port))
        snakemake("--until", "ingest", "--configfile", str(settings), results=results, targets=targets)
    status = pd.concat(read_table(p) for p in results.rglob("status_ingest.parquet")).set_index("target")
    assert sorted(status.index) == ["hare", "kic1", "kic6780873", "kic9651065"]
    assert (status.drop(index="kic1")["status"] != "failed").all(), status["reason"]
    assert status.loc["kic1", "status"] == "failed"
    assert "KIC 1: not in the cache" in status.loc["kic1", "reason"]
    assert "run `snakemake download` on a node with internet first" in status.loc["kic1", "reason"]
    logs = "".join(p.read_text() for p in (results / "logs" / "ingest").glob("*.log"))
    assert "offline: 3 of 3 long-cadence files read from the cache" in logs and "retry" not in logs
