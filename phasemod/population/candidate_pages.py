"""One report page per candidate: its catalogue row, vetting figure, orbit figure and a corner plot of its posterior.

The vetting figure (rule ``detect``: spectrum with the modes, per-mode delays,
time-delay periodogram with threshold) and the orbit figure (rule ``fit``:
delays against time and phase with the posterior orbit) are the survey's
own files, embedded in the page (base64), so that each page stands alone in
the Snakemake report; the corner plot is drawn here from the candidate's
posterior draws (:mod:`phasemod.population.draws`: its chains where the file
exists).  A figure that does not exist is named as missing on the page.  Inside
the Snakemake report the link back to the candidate table becomes text naming
where the report's menu has it (:func:`phasemod.population.html.write_page`).
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from phasemod.ids import check_target_id
from phasemod.population.html import REPORT_MENU, image_html, report_note, table_html, write_page
from phasemod.survey.catalogue import CANDIDATE_COLUMNS

__all__ = ["CORNER_PARAMETERS", "corner_figure", "find_figures", "candidate_page", "candidate_pages"]

#: Parameters of the corner plot, with their axis labels.
CORNER_PARAMETERS = {"porb": "P [d]", "asini": "a1 sin i / c [s]", "e": "e", "m2": "m2 [Msun]"}


def corner_figure(draws: pd.DataFrame, path, title: str = ""):
    """A corner plot of one candidate's posterior draws (P, a1 sin i / c, e, and m2 over isotropic inclinations).

    Parameters
    ----------
    draws : pandas.DataFrame
        The candidate's rows of the population draws.
    path : path
        Output PNG.
    title : str
    """
    names = [n for n in CORNER_PARAMETERS if n in draws and np.isfinite(draws[n]).any()]
    k = len(names)
    fig = Figure(figsize=(1.9 * max(k, 1) + 0.6, 1.9 * max(k, 1) + 0.4))
    for i, yi in enumerate(names):
        for j, xj in enumerate(names[: i + 1]):
            ax = fig.add_subplot(k, k, i * k + j + 1)
            x = draws[xj].to_numpy(float)
            if i == j:
                ax.hist(x[np.isfinite(x)], bins=30, color="C0", histtype="step")
                q = np.nanpercentile(x, [15.9, 50, 84.1])
                for v, ls in zip(q, (":", "-", ":")):
                    ax.axvline(v, color="k", ls=ls, lw=0.7)
                ax.set_yticks([])
                ax.set_title(f"{CORNER_PARAMETERS[xj]} = {q[1]:.4g}", fontsize=7)
            else:
                ax.plot(x, draws[yi].to_numpy(float), ".", ms=1.5, alpha=0.4, color="C0")
            if i == k - 1:
                ax.set_xlabel(CORNER_PARAMETERS[xj], fontsize=7)
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(CORNER_PARAMETERS[yi], fontsize=7)
            elif j > 0:
                ax.set_yticklabels([])
            ax.tick_params(labelsize=6)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    FigureCanvasAgg(fig)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def find_figures(folders, target: str, suffix: str) -> Path | None:
    """The first ``{target}{suffix}`` under the folders (e.g. ``_vetting.png``, ``_orbit.png``), or None."""
    for folder in folders or ():
        path = Path(folder) / f"{target}{suffix}"
        if path.is_file():
            return path
    return None


def candidate_page(row: dict, system: dict, images: dict, path, back: str | None = None) -> Path:
    """One candidate's page: the population row, its catalogue row (with units) and the figures.

    Parameters
    ----------
    row : dict
        Its ``candidates.parquet`` row.
    system : dict
        Its ``systems`` row (population).
    images : dict
        ``{caption: path or None}``, in the order shown.
    path : path
        Output HTML.
    back : str, optional
        Relative link to the candidate table.
    """
    target = check_target_id(row["target"])
    catalogue = pd.DataFrame([{"column": k, "value": v, "unit": CANDIDATE_COLUMNS.get(k, ("", ""))[0],
                               "meaning": CANDIDATE_COLUMNS.get(k, ("", ""))[1]} for k, v in row.items()])
    catalogue["value"] = catalogue["value"].map(lambda v: v if isinstance(v, (int, float, np.number, bool)) else str(v))
    pop = pd.DataFrame([{"column": k, "value": v} for k, v in system.items()])
    nav = (f'<p><a id="back" href="{html.escape(back)}" data-menu="{html.escape(REPORT_MENU["candidates"])}">'
           "all candidates</a></p>" + report_note(f"the candidate table is in the menu under {REPORT_MENU['candidates']}.")
           if back else "")
    body = (f"{nav}<h2>Figures</h2>{''.join(image_html(p, c) for c, p in images.items())}"
            f"<h2>Population row</h2>{table_html(pop, sortable=False, table_id='population')}"
            f"<h2>Catalogue row (candidates.parquet)</h2>{table_html(catalogue, sortable=False, table_id='catalogue')}")
    return write_page(path, target, body)


def candidate_pages(candidates: pd.DataFrame, systems: pd.DataFrame, draws: pd.DataFrame, folder,
                    vetting_dirs=(), orbit_dirs=(), back: str | None = None) -> list:
    """A page (``{target}.html``) and a corner plot (``{target}_posterior.png``) for every candidate.

    Parameters
    ----------
    candidates, systems, draws : pandas.DataFrame
        ``candidates.parquet``, the population ``systems`` and ``draws``.
    folder : path
        Output folder (created, also when there is no candidate).
    vetting_dirs, orbit_dirs : iterable of path
        Folders of the survey's vetting (``{target}_vetting.png``) and orbit (``{target}_orbit.png``) figures.
    back : str, optional
        Relative link from a page to the candidate table.

    Returns
    -------
    list of Path
        The pages written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    by_target = dict(tuple(draws.groupby("target"))) if len(draws) else {}
    sys_rows = {r["target"]: r for r in systems.to_dict("records")} if len(systems) else {}
    pages = []
    for row in candidates.to_dict("records"):
        target = check_target_id(row["target"])
        if target not in sys_rows:
            continue
        corner = None
        if target in by_target:
            corner = corner_figure(by_target[target], folder / f"{target}_posterior.png", f"{target}: posterior draws")
        images = {"vetting: spectrum, per-mode delays, time-delay periodogram": find_figures(vetting_dirs, target, "_vetting.png"),
                  "orbit fit: delays against time and phase": find_figures(orbit_dirs, target, "_orbit.png"),
                  "posterior (m2 over isotropic inclinations)": corner}
        pages.append(candidate_page(row, sys_rows[target], images, folder / f"{target}.html", back))
    return pages
