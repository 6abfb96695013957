"""Figures: files are written and show exactly the table values (phasemod.survey.plots)."""

import numpy as np
import pandas as pd
import pytest

from phasemod import detection
from phasemod.detection import completeness, limits
from phasemod.survey import plots
from phasemod.constants import MJUP_IN_MSUN

SEG = 10.0


def star(seed, scale=1.0):
    rng = np.random.default_rng(seed)
    t, err = detection.simulated_sampling(rng)
    d = pd.DataFrame({"time": t, "tau": scale * err * rng.standard_normal(t.size), "tau_err": scale * err})
    d.attrs["segment_length"] = SEG
    return d


@pytest.fixture(scope="module")
def survey():
    lims, cells = [], []
    for k, scale in enumerate((0.5, 1.0, 3.0)):
        d = star(k, scale)
        name = f"t{k}"
        row = detection.classify(d, target=name)
        c, _ = completeness.inject_and_recover(d, detection=row, target=name, config={"n_per_cell": 4})
        lim = limits.detection_limits(d, target=name, detection=row)
        lims.append(limits.add_completeness_limits(lim, completeness.completeness_contour(c)))
        cells.append(c)
    return pd.concat(lims, ignore_index=True), pd.concat(cells, ignore_index=True)


def line(fig, gid):
    found = [a for ax in fig.axes for a in ax.get_children() if a.get_gid() == gid]
    assert len(found) == 1, f"no single artist with gid {gid!r}"
    return found[0]


def written(path):
    assert path.exists() and path.stat().st_size > 2000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_detection_limit_figure_shows_the_table(survey, tmp_path):
    lims, _ = survey
    path = tmp_path / "limits" / "t1.png"
    fig = plots.plot_detection_limit(lims, path, target="t1")
    written(path)
    rows = lims[lims["target"] == "t1"].sort_values("porb")
    finite = np.isfinite(rows["m2_limit"])
    xy = line(fig, "m2_limit").get_xydata()
    np.testing.assert_allclose(xy[:, 0], rows.loc[finite, "porb"])
    np.testing.assert_allclose(xy[:, 1], rows.loc[finite, "m2_limit"] / MJUP_IN_MSUN)
    c50 = rows[np.isfinite(rows["m2_limit_c50"])]
    np.testing.assert_allclose(
        line(fig, "m2_limit_c50").get_xydata()[:, 1], c50["m2_limit_c50"] / MJUP_IN_MSUN
    )
    band = line(fig, "brown_dwarfs")  # a Rectangle in (axes x, data y)
    assert band.get_y() == pytest.approx(13.0) and band.get_y() + band.get_height() == pytest.approx(80.0)
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"


def test_completeness_map_shows_the_fractions(survey, tmp_path):
    lims, cells = survey
    path = tmp_path / "t2_completeness.png"
    fig = plots.plot_completeness(cells, path, target="t2", limits=lims)
    written(path)
    c = cells[cells["target"] == "t2"]
    mesh = np.ma.filled(line(fig, "completeness").get_array(), np.nan).reshape(10, 12)
    for r in c.itertuples():
        i = np.searchsorted(np.sort(c["asini_lo"].unique()), r.asini_lo)
        j = np.searchsorted(np.sort(c["porb_lo"].unique()), r.porb_lo)
        assert mesh[i, j] == r.fraction
    con = completeness.completeness_contour(c)
    con = con[np.isfinite(con["asini"])]
    np.testing.assert_allclose(line(fig, "contour").get_xydata()[:, 1], con["asini"])
    lim = lims[(lims["target"] == "t2") & np.isfinite(lims["asini_limit"])]
    np.testing.assert_allclose(line(fig, "asini_limit").get_xydata()[:, 1], lim["asini_limit"])


def test_survey_figure_shows_every_target_and_the_median(survey, tmp_path):
    lims, _ = survey
    path = tmp_path / "survey.png"
    fig = plots.plot_survey_limits(lims, path)
    written(path)
    for name in ("t0", "t1", "t2"):
        rows = lims[(lims["target"] == name) & np.isfinite(lims["m2_limit"])]
        np.testing.assert_allclose(
            line(fig, f"target:{name}").get_xydata()[:, 1], rows["m2_limit"] / MJUP_IN_MSUN
        )
    med = lims[np.isfinite(lims["m2_limit"])].groupby("porb")["m2_limit"].median() / MJUP_IN_MSUN
    np.testing.assert_allclose(line(fig, "median").get_xydata()[:, 1], med.to_numpy())
    # noisier targets have higher limits: t2 (3x noise) above t0 (0.5x) everywhere
    y0 = line(fig, "target:t0").get_xydata()[:, 1]
    y2 = line(fig, "target:t2").get_xydata()[:, 1]
    assert np.all(y2 > y0)


def test_a_large_survey_draws_a_sample_of_lines_and_the_median_of_all(survey, tmp_path):
    """Beyond ``max_lines`` targets only every k-th is drawn; the median and band still hold every target."""
    lims, _ = survey
    fig = plots.plot_survey_limits(lims, tmp_path / "survey.png", max_lines=2)
    drawn = [a.get_gid() for a in fig.axes[0].lines if str(a.get_gid()).startswith("target:")]
    assert drawn == ["target:t0", "target:t2"]  # every 2nd of the sorted ids t0, t1, t2
    med = lims[np.isfinite(lims["m2_limit"])].groupby("porb")["m2_limit"].median() / MJUP_IN_MSUN
    np.testing.assert_allclose(line(fig, "median").get_xydata()[:, 1], med.to_numpy())
    assert line(fig, "median").get_label() == "median of 3 targets (lines: 2)"


def test_ambiguous_or_empty_tables_are_errors(survey, tmp_path):
    lims, _ = survey
    with pytest.raises(ValueError, match="say which one"):
        plots.plot_detection_limit(lims, tmp_path / "x.png")
    with pytest.raises(ValueError, match="no rows"):
        plots.plot_detection_limit(lims, tmp_path / "x.png", target="nope")


@pytest.mark.parametrize("case", ["no limits at all", "no column at all", "only infinite limits"])
def test_a_survey_without_detection_limits_still_gets_its_figure(survey, tmp_path, case):
    """Every target failed or was unsuitable: the figure (and so the catalogue rule) must not raise."""
    lims, _ = survey
    table = {"no limits at all": lims.iloc[:0],
             "no column at all": pd.DataFrame({"target": pd.Series(dtype=str)}),  # what gather() stacks from nothing
             "only infinite limits": lims.assign(m2_limit=np.inf)}[case]
    fig = plots.plot_survey_limits(table, tmp_path / "survey.png")
    assert (tmp_path / "survey.png").stat().st_size > 0
    assert "no" in line(fig, "note").get_text() and "detection limit" in line(fig, "note").get_text()
