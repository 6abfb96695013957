"""Write the population tables, figures and report pages of a survey (the ``population`` rule)."""

from __future__ import annotations

import os
from pathlib import Path

from phasemod.population.candidate_pages import candidate_pages
from phasemod.population.draws import chain_files
from phasemod.population.html import candidates_page, summary_page
from phasemod.population.plots import population_figures
from phasemod.population.statistics import population_tables
from phasemod.tables import read_table, write_table

__all__ = ["TABLE_NAMES", "FIGURE_NAMES", "FIGURE_CAPTIONS", "relative_link", "run_population"]

#: Tables written (``{name}.parquet``).
TABLE_NAMES = ("fraction_period", "fraction_mass", "survey_completeness", "systems", "histograms", "summary")
#: Figures written (``{name}.png``).
FIGURE_NAMES = ("fraction_period", "fraction_mass", "ep_diagram", "mass_function", "mass_ratio")
#: Their captions on the summary page.
FIGURE_CAPTIONS = {
    "fraction_period": "binary fraction against orbital period (completeness-corrected)",
    "fraction_mass": "binary fraction against companion mass (isotropic inclinations)",
    "ep_diagram": "e-P diagram over the completeness at (P, e)",
    "mass_function": "mass functions",
    "mass_ratio": "mass ratios",
}


def relative_link(target, page) -> str:
    """The link from the HTML file ``page`` to the path ``target`` (relative to the page's folder, POSIX)."""
    return Path(os.path.relpath(Path(target).resolve(), Path(page).resolve().parent)).as_posix()


def run_population(catalogue: dict, tables_dir, figures_dir, pages: dict, config: dict, provenance: dict,
                   chains_dirs=(), vetting_dirs=(), orbit_dirs=(), limits_figure=None) -> dict:
    """Read a survey's catalogues and write its population tables, figures and pages.

    Parameters
    ----------
    catalogue : dict
        Paths of ``targets``, ``candidates``, ``completeness`` and ``detection_limits``.
    tables_dir, figures_dir : path
        Folders of the tables (``{name}.parquet``) and figures (``{name}.png``).
    pages : dict
        Paths of the ``summary`` and ``candidates`` HTML pages, and optionally
        ``per_candidate``: the folder of one page per candidate
        (:func:`phasemod.population.candidate_pages.candidate_pages`).
    config : dict
        The survey settings (``population``, ``seed``, ``m1``, ``completeness.eccentricity`` and
        ``detect.min_cycles_binary`` are used).
    provenance : dict
        Stored in every table.
    chains_dirs : iterable of path
        Folders with the fits' chain files.
    vetting_dirs, orbit_dirs : iterable of path
        Folders of the survey's vetting and orbit figures (for the per-candidate pages).
    limits_figure : path, optional
        The survey's detection-limit figure (``figures/survey_limits.png``), shown on the summary page.

    Returns
    -------
    dict
        The tables of :func:`phasemod.population.statistics.population_tables`.
    """
    frames = {name: read_table(path) for name, path in catalogue.items()}
    tables = population_tables(frames["targets"], frames["candidates"], frames["completeness"],
                               frames["detection_limits"], config.get("population"), chain_files(chains_dirs),
                               seed=int(config.get("seed", 0)), default_m1=float(config.get("m1", 1.8)),
                               injected_eccentricity=(config.get("completeness") or {}).get("eccentricity"),
                               min_cycles_binary=(config.get("detect") or {}).get("min_cycles_binary"))
    for name in TABLE_NAMES:
        frame, columns = tables[name]
        write_table(frame, Path(tables_dir) / f"{name}.parquet", provenance, columns)
    paths = population_figures(tables, figures_dir)
    figures = {FIGURE_CAPTIONS[name]: path for name, path in paths.items()}
    if limits_figure is not None:
        figures["detection limits of the whole sample (figures/survey_limits.png)"] = limits_figure

    summary_page(tables["summary"][0], tables["fraction_period"][0], tables["fraction_mass"][0], pages["summary"],
                 figures, relative_link(pages["candidates"], pages["summary"]))
    per = pages.get("per_candidate")
    candidates_page(tables["systems"][0], pages["candidates"],
                    relative_link(per, pages["candidates"]) + "/{}.html" if per else None)
    if per:
        candidate_pages(frames["candidates"], tables["systems"][0], tables["draws"], per, vetting_dirs, orbit_dirs,
                        relative_link(pages["candidates"], Path(per) / "page.html"))
    return tables
