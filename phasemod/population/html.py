"""HTML pages of the population rule for the Snakemake report: a survey summary and a sortable candidate table.

Both are single self-contained files (no external script or style sheet), so
they open from the report's zip or from the results folder alike; every value
is escaped.

Inside the Snakemake report (``snakemake --report report.html``) every page is
an item of its own, shown in a frame from a ``data:`` URL, where a relative
link leads nowhere (the browser blocks it).  There a page turns its links to
the other pages into plain text and says where the report's menu has them
(:data:`REPORT_MENU`, the categories of rules/population.smk); in the results
folder the links work as links.  Chromium shows no ``data:`` page longer than
:data:`DATA_URL_LIMIT` characters (a blank frame): :func:`write_page` logs a
warning for a page that would not show.
"""

from __future__ import annotations

import base64
import html
import logging
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pandas as pd

__all__ = ["REPORT_MENU", "DATA_URL_LIMIT", "table_html", "image_html", "report_note", "write_page",
           "summary_page", "candidates_page"]

#: Where the Snakemake report's menu has each page (Results, then the category given in rules/population.smk).
REPORT_MENU = {"summary": "Results \u2192 Survey summary \u2192 summary.html",
               "candidates": "Results \u2192 Survey summary \u2192 candidates.html",
               "candidate": "Results \u2192 Candidates \u2192 {}.html"}
#: Longest URL Chromium navigates to (2 MiB, its url::kMaxURLChars): a longer data: page is blocked, a blank frame.
DATA_URL_LIMIT = 2 * 1024 * 1024
#: Prefix of the report's data URI of an HTML item (snakemake.report.common.data_uri_from_file) with its file name.
_DATA_URI_PREFIX = len("data:text/html;charset=utf8;filename=;base64,")
# In the report (a data: URL) a relative link is blocked: show its text, and the menu path as its tooltip and note.
_REPORT_SCRIPT = """<script>
if (location.protocol === 'data:') {
  document.querySelectorAll('a[data-menu]').forEach(function (a) {
    var s = document.createElement('span');
    s.className = 'menu-link';
    s.textContent = a.textContent;
    s.title = 'in the report menu: ' + a.dataset.menu;
    a.replaceWith(s);
  });
  document.querySelectorAll('.report-note').forEach(function (n) { n.hidden = false; });
}
</script>"""

_SORT_SCRIPT = """<script>
document.querySelectorAll('table.sortable th').forEach(function (th, col) {
  th.style.cursor = 'pointer';
  th.addEventListener('click', function () {
    var table = th.closest('table'), body = table.tBodies[0];
    var rows = Array.from(body.rows), asc = th.dataset.asc !== 'true';
    rows.sort(function (a, b) {
      var x = a.cells[col].dataset.v, y = b.cells[col].dataset.v;
      var nx = parseFloat(x), ny = parseFloat(y);
      var c = (isNaN(nx) || isNaN(ny)) ? x.localeCompare(y) : nx - ny;
      return asc ? c : -c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
    th.dataset.asc = asc;
  });
});
</script>"""
_STYLE = ("<style>body{font-family:sans-serif;font-size:13px;margin:1em}table{border-collapse:collapse}"
          "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}th{background:#eee}</style>")


def _cell(value) -> tuple[str, str]:
    """(sort key, shown text) of one value."""
    if isinstance(value, (bool, np.bool_)):
        return str(int(value)), "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(value), str(value)
    if isinstance(value, (float, np.floating)):
        if not np.isfinite(value):
            return "nan", "" if np.isnan(value) else str(value)
        return repr(float(value)), f"{value:.4g}"
    text = "" if value is None or (isinstance(value, float) and np.isnan(value)) else str(value)
    return text, text


def image_html(path, alt: str) -> str:
    """A figure embedded in the page (base64 PNG, so the page stands alone), or a note where it does not exist."""
    if path is None or not Path(path).is_file():
        return f"<p><i>{html.escape(alt)}: no figure</i></p>"
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}" style="max-width:100%">' \
           f"<figcaption>{html.escape(alt)}</figcaption></figure>"


def table_html(frame: pd.DataFrame, sortable: bool = True, table_id: str = "", links: dict | None = None,
               menu: dict | None = None) -> str:
    """One HTML table of ``frame`` (numbers to 4 significant digits, sortable by clicking a header).

    ``links``: ``{column: href template}`` (``{}`` is the cell's text, URL-quoted): that column's
    cells link there.  ``menu``: ``{column: template}`` (``{}`` is the cell's text) of where the
    report's menu has the linked page (:data:`REPORT_MENU`), shown instead of the link in the report.
    """
    links, menu = links or {}, menu or {}
    cls = ' class="sortable"' if sortable else ""
    ident = f' id="{html.escape(table_id)}"' if table_id else ""
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    rows = []
    for rec in frame.itertuples(index=False):
        cells = []
        for column, v in zip(frame.columns, rec):
            key, text = _cell(v)
            shown = html.escape(text)
            if column in links and text:
                where = f' data-menu="{html.escape(menu[column].format(text))}"' if column in menu else ""
                shown = f'<a href="{html.escape(links[column].format(quote(text)))}"{where}>{shown}</a>'
            cells.append(f'<td data-v="{html.escape(key)}">{shown}</td>')
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table{cls}{ident}><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def report_note(text: str) -> str:
    """A paragraph shown only inside the Snakemake report (hidden in the results folder), e.g. where its menu has a page."""
    return f'<p class="report-note" hidden><i>In this report: {html.escape(text)}</i></p>'


def write_page(path, title: str, body: str) -> Path:
    """Write one self-contained page (title, body, the sort and report scripts); warn if the report could not show it.

    Parameters
    ----------
    path : path
        Output HTML (its folder is created).
    title : str
        Page title, also its heading.
    body : str
        HTML of the body.

    Returns
    -------
    pathlib.Path
    """
    page = (f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>{_STYLE}</head>"
            f"<body><h1>{html.escape(title)}</h1>{body}{_SORT_SCRIPT}{_REPORT_SCRIPT}</body></html>").encode("utf-8")
    path = Path(path)
    uri_chars = _DATA_URI_PREFIX + len(path.name) + 4 * ((len(page) + 2) // 3)
    if uri_chars > DATA_URL_LIMIT:
        logging.warning("%s: %d characters as the report's data: URL, over Chromium's %d: the report will show it as "
                        "a blank frame (open it from the results folder)", path, uri_chars, DATA_URL_LIMIT)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(page)
    return path


def summary_page(summary: pd.DataFrame, fraction_period: pd.DataFrame, fraction_mass: pd.DataFrame, path,
                 figures: dict | None = None, candidates_href: str | None = None) -> Path:
    """The survey summary: counts by status, the headline binary fraction, the fraction tables and the figures.

    Parameters
    ----------
    summary, fraction_period, fraction_mass : pandas.DataFrame
        The population tables.
    path : path
        Output HTML.
    figures : dict, optional
        ``{caption: PNG path}``: the population figures and the survey's detection limits,
        embedded in order (a missing file is named as missing).
    candidates_href : str, optional
        Relative link to the candidate table page.
    """
    items = summary.set_index("item") if len(summary) else pd.DataFrame(columns=["value", "text"])
    counts = summary[summary["item"].str.startswith("status_") | (summary["item"] == "targets")] if len(summary) else summary
    counts = counts.assign(status=counts["item"].str.replace("status_", "", regex=False),
                           targets=counts["value"].astype(int))[["status", "targets"]] if len(counts) else counts

    def value(key):
        return float(items.loc[key, "value"]) if key in items.index else np.nan

    f, lo, hi = value("total_fraction"), value("total_fraction_err_minus"), value("total_fraction_err_plus")
    limit = fraction_period[fraction_period["kind"] == "lower_limit"] if "kind" in fraction_period else \
        fraction_period.iloc[:0]
    fraction_period_bins = fraction_period.drop(limit.index)
    m2 = fraction_period[["m2_lo", "m2_hi"]].iloc[0].tolist() if len(fraction_period) else [np.nan, np.nan]
    p = [fraction_period_bins["porb_lo"].min(), fraction_period_bins["porb_hi"].max()] if len(fraction_period_bins) \
        else [np.nan] * 2
    cols = ["porb_lo", "porb_hi", "m2_lo", "m2_hi", "n_targets", "n_detected", "completeness_mean", "n_effective",
            "fraction", "fraction_err_minus", "fraction_err_plus", "fraction_upper95", "kind"]
    body = [
        "<h2>Targets by status</h2>", table_html(counts, sortable=False, table_id="status"),
        "<h2>Binary fraction</h2>",
        f'<p id="total">Completeness-corrected fraction of searched targets with a companion of '
        f"P = {p[0]:g}-{p[1]:g} d and m2 = {m2[0]:g}-{m2[1]:g} Msun: "
        f"<b>{f:.3f}</b> (-{lo:.3f} / +{hi:.3f}, 68 per cent).</p>",
        "<h3>against period</h3>", table_html(fraction_period.reindex(columns=cols), table_id="fraction_period"),
        "".join(f'<p id="long_period">Orbits longer than the data (P &gt; {r.porb_lo:.0f} d, the median span '
                '/ detect.min_cycles_binary): '
                f"{int(r.n_detected)} long_period_candidate targets of {int(r.n_targets)}, a fraction of at least "
                f"{r.fraction:.3f} (-{r.fraction_err_minus:.3f} / +{r.fraction_err_plus:.3f}; completeness taken "
                "as 1, row kind lower_limit).</p>" for r in limit.itertuples()),
        "<h3>against companion mass</h3>", table_html(fraction_mass.reindex(columns=cols), table_id="fraction_mass"),
        "<h2>Numbers</h2>", table_html(summary, sortable=False, table_id="summary"),
    ]
    if candidates_href:
        body.insert(2, f'<p><a id="candidates_link" href="{html.escape(candidates_href)}" '
                       f'data-menu="{html.escape(REPORT_MENU["candidates"])}">The candidate table</a> '
                       "(one page per candidate from there).</p>"
                       + report_note(f"the candidate table is in the menu under {REPORT_MENU['candidates']}, each "
                                     f"candidate's page under {REPORT_MENU['candidate'].format('{target}')}."))
    if figures:
        body += ["<h2>Figures</h2>", *(image_html(p, caption) for caption, p in figures.items())]
    return write_page(path, "phasemod survey summary", "".join(body))


#: Columns of the candidate table page, in order.
CANDIDATE_PAGE_COLUMNS = ("target", "status", "pulsators", "porb", "porb_err_minus", "porb_err_plus", "asini",
                          "asini_err_minus", "asini_err_plus", "e", "e_err_minus", "e_err_plus", "mass_function",
                          "m2_min", "m2", "q", "q_measured", "completeness_own", "converged", "draws_from")


def candidates_page(systems: pd.DataFrame, path, page_href: str | None = None) -> Path:
    """Every candidate in one sortable table (click a column header to sort).

    ``page_href``: template of the link from a target to its own page (e.g. ``"candidates/{}.html"``).
    """
    frame = systems.reindex(columns=list(CANDIDATE_PAGE_COLUMNS))
    note = report_note(f"each candidate's page is in the menu under {REPORT_MENU['candidate'].format('{target}')}.") \
        if page_href else ""
    body = (f"<p>{len(frame)} candidates; click a header to sort. Orbits: posterior medians and 68 per cent "
            "points; m2 and q over isotropic inclinations (q measured for PB2).</p>" + note
            + table_html(frame, table_id="candidates", links={"target": page_href} if page_href else None,
                         menu={"target": REPORT_MENU["candidate"]}))
    return write_page(path, "phasemod candidates", body)
