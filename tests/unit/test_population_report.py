"""The population rule's report pages, read as a browser would: parsed, links followed, figures decoded."""

import base64
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from phasemod.population.__main__ import main as population_main
from phasemod.population.outputs import FIGURE_NAMES, run_population
from phasemod.population.synthetic import synthetic_survey
from phasemod.tables import write_table

FAST = {"n_draws": 30, "n_sub": 3, "n_cosi": 8}
PNG = b"\x89PNG\r\n\x1a\n"


class Page(HTMLParser):
    """Tables (by id: rows of cell texts, and the links in each cell), links, images and scripts of a page."""

    def __init__(self, path):
        super().__init__()
        self.tables, self.links, self.images, self.scripts, self.text = {}, [], [], [], []
        self.table = self.cell = self.cell_links = None
        self.in_script = False
        self.feed(Path(path).read_text())

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self.table = self.tables.setdefault(attrs.get("id", ""), {"class": attrs.get("class", ""), "rows": [],
                                                                      "links": []})
        elif tag == "tr":
            self.table["rows"].append([])
            self.table["links"].append([])
        elif tag in ("td", "th"):
            self.cell, self.cell_links = [], []
        elif tag == "a":
            self.links.append(attrs["href"])
            if self.cell_links is not None:
                self.cell_links.append(attrs["href"])
        elif tag == "img":
            self.images.append((attrs.get("alt", ""), attrs["src"]))
        elif tag == "script":
            self.in_script = True
            self.scripts.append("")

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self.table["rows"][-1].append("".join(self.cell))
            self.table["links"][-1].append(self.cell_links)
            self.cell = self.cell_links = None
        elif tag == "script":
            self.in_script = False

    def handle_data(self, data):
        if self.in_script:
            self.scripts[-1] += data
        elif self.cell is not None:
            self.cell.append(data)
        else:
            self.text.append(data)


def _png(path, text):
    fig = Figure(figsize=(2, 1.5))
    fig.add_subplot(111).set_title(text)
    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=50)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    s = synthetic_survey(60, 0.7, seed=12, n_unsearched=2)
    cat = {name: write_table(frame, root / "catalogue" / f"{name}.parquet")
           for name, frame in (("targets", s.targets), ("candidates", s.candidates),
                               ("completeness", s.completeness), ("detection_limits", s.limits))}
    # the survey's own figures: a vetting and an orbit figure for every candidate but the last one
    with_figs = list(s.candidates["target"].iloc[:-1])
    for t in with_figs:
        _png(root / "figures" / "vetting" / "0000" / f"{t}_vetting.png", f"{t} vetting")
        _png(root / "figures" / "orbits" / "0000" / f"{t}_orbit.png", f"{t} orbit")
    _png(root / "figures" / "survey_limits.png", "limits")
    pages = {"summary": root / "population" / "summary.html", "candidates": root / "population" / "candidates.html",
             "per_candidate": root / "population" / "candidates"}
    run_population(cat, root / "population", root / "figures" / "population", pages, {"population": FAST, "seed": 3},
                   {"stage": "test"}, chains_dirs=[], vetting_dirs=[root / "figures" / "vetting" / "0000"],
                   orbit_dirs=[root / "figures" / "orbits" / "0000"], limits_figure=root / "figures" / "survey_limits.png")
    return s, pages, with_figs


def _check_links_and_images(path):
    page = Page(path)
    for href in page.links:
        assert (Path(path).parent / unquote(href)).is_file(), (path, href)
    for alt, src in page.images:
        assert src.startswith("data:image/png;base64,"), (path, alt)
        assert base64.b64decode(src.split(",", 1)[1])[:8] == PNG, (path, alt)
    return page


def test_the_summary_page_shows_the_counts_the_figures_and_links_to_the_candidates(report):
    s, pages, _ = report
    page = _check_links_and_images(pages["summary"])
    counts = {r[0]: int(r[1]) for r in page.tables["status"]["rows"][1:]}
    truth = s.targets["status"].value_counts()
    assert counts["targets"] == len(s.targets) == 62
    for status in ("binary", "long_period_candidate", "not_detected", "unsuitable", "failed"):
        assert counts[status] == int(truth.get(status, 0)), status
    alts = [alt for alt, _ in page.images]
    assert len(alts) == len(FIGURE_NAMES) + 1 and "detection limits of the whole sample" in alts[-1]
    assert any("e-P diagram" in a for a in alts)
    assert [Path(unquote(h)).name for h in page.links] == ["candidates.html"]


def test_the_candidate_table_has_one_sortable_row_per_candidate_linking_to_its_page(report):
    s, pages, _ = report
    page = _check_links_and_images(pages["candidates"])
    table = page.tables["candidates"]
    assert "sortable" in table["class"] and any("addEventListener('click'" in js for js in page.scripts)
    header, rows = table["rows"][0], table["rows"][1:]
    assert header[0] == "target" and len(rows) == len(s.candidates) > 10
    assert sorted(r[0] for r in rows) == sorted(s.candidates["target"])
    for row, links in zip(rows, table["links"][1:]):
        assert [Path(unquote(h)).name for h in links[0]] == [f"{row[0]}.html"]
    # every cell carries the sort key of its value (numbers sort as numbers)
    text = Path(pages["candidates"]).read_text()
    assert text.count("data-v=") == len(rows) * len(header)


def test_each_candidate_page_shows_its_figures_and_its_catalogue_row(report):
    s, pages, with_figs = report
    written = sorted(p.stem for p in Path(pages["per_candidate"]).glob("*.html"))
    assert written == sorted(s.candidates["target"])
    for row in s.candidates.to_dict("records"):
        path = Path(pages["per_candidate"]) / f"{row['target']}.html"
        page = _check_links_and_images(path)
        alts = [alt for alt, _ in page.images]
        has = row["target"] in with_figs
        assert any(a.startswith("vetting") for a in alts) == has and any(a.startswith("orbit") for a in alts) == has
        assert any(a.startswith("posterior") for a in alts)  # drawn by the rule itself
        if not has:
            assert "vetting: spectrum, per-mode delays, time-delay periodogram: no figure" in "".join(page.text)
        catalogue = {r[0]: r[1] for r in page.tables["catalogue"]["rows"][1:]}
        assert set(catalogue) == set(row)
        for name in ("porb", "asini", "e"):
            assert float(catalogue[name]) == pytest.approx(row[name], rel=1e-3), (row["target"], name)
        population = {r[0]: r[1] for r in page.tables["population"]["rows"][1:]}
        assert population["target"] == row["target"] and np.isfinite(float(population["m2"]))
        assert [Path(unquote(h)).name for h in page.links] == ["candidates.html"]


def test_the_command_line_redraws_the_figures_of_a_results_folder(tmp_path, capsys):
    s = synthetic_survey(30, 0.6, seed=9)
    for name, frame in (("targets", s.targets), ("candidates", s.candidates), ("completeness", s.completeness),
                        ("detection_limits", s.limits)):
        write_table(frame, tmp_path / "results" / "catalogue" / f"{name}.parquet")
    config = tmp_path / "survey.yaml"
    config.write_text("population:\n  n_draws: 20\n  n_sub: 3\n  n_cosi: 8\n")
    tables = population_main([str(tmp_path / "results"), "--figures", str(tmp_path / "docs"), "--prefix", "population_",
                              "--configfile", str(config), "--tables", str(tmp_path / "tables")])
    for name in FIGURE_NAMES:
        assert (tmp_path / "docs" / f"population_{name}.png").read_bytes()[:8] == PNG
    counted = int(tables["summary"][0].set_index("item").loc["candidates_counted", "value"])
    assert counted == len(s.candidates) and f"{counted} candidates counted" in capsys.readouterr().out
    assert (tmp_path / "tables" / "fraction_period.parquet").is_file()
