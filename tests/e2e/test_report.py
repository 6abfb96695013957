"""The Snakemake report of a survey holds the population pages, and they show what they should.

The report (``snakemake --report report.html``) is one HTML file whose items are a JSON object
(``var results = {...}``) with each file as a base64 data URI; the population rule's pages are read
from there and parsed as in tests/unit/test_population_report.py (links, figures, tables).
"""

import base64
import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = Path(sys.executable).parent / "snakemake"
_spec = importlib.util.spec_from_file_location("population_report_pages",
                                               REPO / "tests" / "unit" / "test_population_report.py")
_pages = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_pages)
Page = _pages.Page


def _snakemake(targets, results, *extra):
    cmd = [str(SNAKEMAKE), "--cores", "2", *extra, "--config", f"targets={targets}", f"results={results}",
           "batch_size=2"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stderr[-3000:]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("report_survey")
    rows = [
        {"target": "rep_binary", "source": "simulate", "porb": 60.0, "asini": 80.0, "e": 0.3, "varpi": 2.0,
         "phi_p": 0.4, "quarters": "1-4", "spectrum": "radial3"},
        {"target": "rep_single", "source": "simulate", "quarters": "1-4", "noise_mmag": 0.5},
    ]
    targets = root / "targets.csv"
    pd.DataFrame(rows).to_csv(targets, index=False)
    results = root / "results"
    _snakemake(targets, results)
    _snakemake(targets, results, "--report", str(root / "report.html"))
    text = (root / "report.html").read_text(errors="replace")
    start = re.search(r'var results = (\{")', text).start(1)  # the report's items (not the JS library's)
    items, _ = json.JSONDecoder().raw_decode(text[start:])
    pages = {}
    for path, item in items.items():
        if item.get("mime_type") == "text/html" and "/population/" in path:
            data = item["data_uri"].split("base64,", 1)[1]
            out = root / "pages" / Path(path).relative_to(results / "population")
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(base64.b64decode(data))
            pages[out.relative_to(root / "pages").as_posix()] = out
    return results, pages


def test_the_report_holds_the_summary_the_candidate_table_and_a_page_per_candidate(report):
    results, pages = report
    candidates = pd.read_parquet(results / "catalogue" / "candidates.parquet")
    assert list(candidates["target"]) == ["rep_binary"]
    assert set(pages) == {"summary.html", "candidates.html", "candidates/rep_binary.html"}
    summary = Page(pages["summary.html"])
    status = {r[0]: int(r[1]) for r in summary.tables["status"]["rows"][1:]}
    assert status["targets"] == 2 and status["binary"] == 1 and status["not_detected"] == 1
    assert len(summary.images) == 6  # five population figures and the survey's detection limits
    table = Page(pages["candidates.html"]).tables["candidates"]
    assert "sortable" in table["class"] and [r[0] for r in table["rows"][1:]] == ["rep_binary"]
    page = Page(pages["candidates/rep_binary.html"])
    alts = [alt for alt, _ in page.images]
    assert [a.split(":")[0].split(" ")[0] for a in alts] == ["vetting", "orbit", "posterior"]
    catalogue = {r[0]: r[1] for r in page.tables["catalogue"]["rows"][1:]}
    assert float(catalogue["porb"]) == pytest.approx(candidates["porb"].iloc[0], rel=1e-3)
    assert float(catalogue["porb"]) == pytest.approx(60.0, rel=0.05)  # and it is the injected orbit
