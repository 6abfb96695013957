"""Population statistics (issue 19) on synthetic catalogues whose answers are known.

No light curve is simulated: :mod:`phasemod.population.synthetic` draws the
catalogues (targets, candidates, completeness, limits) of a survey with a
known binary fraction, log-uniform periods and companion masses, isotropic
inclinations and a known completeness per target, and the tests check that
the corrected fractions return the truth within their stated errors, and that
those errors are honest (coverage of the 68 per cent interval over seeded
draws).
"""

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from phasemod import orbit
from phasemod.population import draws as pdraws
from phasemod.population.config import PopulationConfig
from phasemod.population.eccentricity import eccentricity_nodes, first_harmonic
from phasemod.population.fraction import FRACTION_GRID, fraction_posterior, summarise_posterior
from phasemod.population.geometry import asini_of_masses, inclination_weights, m2_of_mass_function
from phasemod.population.sensitivity import GridCompleteness, LimitCompleteness
from phasemod.population.statistics import (
    Sample,
    completeness_matrix,
    fraction_table,
    mass_cells,
    period_cells,
    population_tables,
    sample,
)
from phasemod.population.synthetic import synthetic_survey, true_completeness, true_fraction

# coarser quadrature than the survey's defaults: the tests' synthetic completeness is smooth
FAST = {"n_sub": 4, "n_cosi": 12, "n_draws": 40}


def test_asini_of_masses_inverts_the_mass_function():
    porb, m1, m2 = np.array([12.5, 272.0, 1500.0]), 1.8, np.array([0.02, 0.5, 1.7])
    for sin_i in (1.0, 0.6):
        a = asini_of_masses(porb, m1, m2, sin_i)
        back = m2_of_mass_function(orbit.mass_function(porb, a), m1, np.sqrt(1 - sin_i**2))
        np.testing.assert_allclose(back, m2, rtol=1e-9)
    # an equal-mass pair at sin i = 1: a1 = a / 2
    a_total = np.cbrt(1.3271244e20 * 3.6 * (100.0 * 86400.0) ** 2 / (4 * np.pi**2))
    assert asini_of_masses(100.0, 1.8, 1.8) == pytest.approx(a_total / 2 / 299_792_458.0, rel=1e-12)


def test_isotropic_draws_weighted_by_the_jacobian_are_the_m2_posterior():
    # A population with log-uniform m2 and isotropic i; among the systems with a1 sin i / c near a value,
    # the true m2 are distributed as the weighted isotropic draws of companion_masses say.
    rng = np.random.default_rng(3)
    m1, porb, n = 1.8, 100.0, 2_000_000
    m2 = np.exp(rng.uniform(np.log(0.0125), np.log(2.0), n))
    a = asini_of_masses(porb, m1, m2, np.sqrt(1 - rng.uniform(0, 1, n) ** 2))
    a0 = 40.0
    true_m2 = m2[np.abs(np.log(a / a0)) < 0.01]
    got, _ = pdraws.companion_masses(np.full(20000, porb), np.full(20000, a0), np.full(20000, np.nan), m1,
                                     np.random.default_rng(4), "log_uniform", support=(0.0125, 2.0))
    edges = np.quantile(true_m2, [0, 0.2, 0.4, 0.6, 0.8, 1.0])
    share = np.histogram(got, edges)[0] / got.size
    np.testing.assert_allclose(share, 0.2, atol=0.02)
    # without the Jacobian weight the shares are measurably off (the test can fail)
    w = inclination_weights(np.array([0.1, 1.5]), m1)
    assert w[1] / w[0] > 1.3


def test_fraction_posterior_is_the_beta_posterior_for_equal_completeness():
    n, k = 200, 30
    d = np.zeros(n, bool)
    d[:k] = True
    for c in (1.0, 0.5):
        s = summarise_posterior(fraction_posterior(np.full(n, c), d))
        if c == 1.0:  # uniform prior, binomial likelihood: Beta(k + 1, n - k + 1)
            beta = stats.beta(k + 1, n - k + 1)
            assert s["fraction"] == pytest.approx(beta.median(), abs=1e-3)
            assert s["fraction"] - s["fraction_err_minus"] == pytest.approx(beta.ppf(0.159), abs=1e-3)
            assert s["fraction"] + s["fraction_err_plus"] == pytest.approx(beta.ppf(0.841), abs=1e-3)
        else:  # half the companions are found: the fraction is twice the detected share
            assert s["fraction_mode"] == pytest.approx(2 * k / n, abs=2e-3)
    # nothing found: an upper bound, mode at zero
    s = summarise_posterior(fraction_posterior(np.full(n, 1.0), np.zeros(n, bool)))
    assert s["fraction_mode"] < 1e-3 and s["fraction_upper95"] == pytest.approx(stats.beta(1, n + 1).ppf(0.95), abs=1e-3)
    assert FRACTION_GRID.min() > 0 and FRACTION_GRID.max() < 1


def test_grid_completeness_interpolates_and_limit_completeness_steps():
    s = synthetic_survey(3, 0.0, seed=1)
    rows = s.completeness[s.completeness["target"] == "syn00000"]
    f = GridCompleteness(rows.sample(frac=1.0, random_state=1))  # row order does not matter
    thr = s.truth["threshold"].iloc[0]
    p, a = np.array([50.0, 300.0, 700.0]), np.array([0.5, 1.0, 3.0]) * thr
    # the synthetic injections drew e uniform on 0-0.8: the grid is the completeness averaged over them
    xi = first_harmonic(eccentricity_nodes(s.injected_eccentricity)).ravel()
    truth = np.mean([true_completeness(p, a * x, thr) for x in xi], axis=0)
    np.testing.assert_allclose(f(p, a), truth, atol=0.08)
    assert f(np.array([100.0]), np.array([1e-3]))[0] < 0.05 and f(np.array([100.0]), np.array([1e6]))[0] > 0.99
    lim = LimitCompleteness(s.limits[s.limits["target"] == "syn00000"])
    assert list(lim(np.array([100.0, 100.0]), np.array([0.5, 2.0]) * thr)) == [0.0, 1.0]


def _z(frame, survey):
    truth = np.array([true_fraction(survey, *r) for r in frame[["porb_lo", "porb_hi", "m2_lo", "m2_hi"]].to_numpy()])
    err = np.where(frame["fraction"] > truth, frame["fraction_err_minus"], frame["fraction_err_plus"])
    return (frame["fraction"].to_numpy() - truth) / err, truth


def test_a_synthetic_survey_returns_its_binary_fraction_within_the_errors():
    s = synthetic_survey(800, 0.45, seed=11, n_unsearched=7, pb2_fraction=0.2)
    out = population_tables(s.targets, s.candidates, s.completeness, s.limits, FAST, seed=5)
    period, mass = out["fraction_period"][0], out["fraction_mass"][0]
    assert (period["n_targets"] == 800).all()  # unsuitable targets count nowhere
    assert list(period["kind"]) == ["corrected"] * 5 + ["lower_limit"] and period["n_detected"].iloc[-1] == 0
    period = period.iloc[:5]
    for frame in (period, mass):
        z, truth = _z(frame, s)
        assert np.all(np.abs(z) < 3.0), (frame, truth)
    # the correction matters: the raw detected share is far below the truth where completeness is low
    truth = _z(period, s)[1]
    k = int(np.argmin(period["completeness_mean"].to_numpy()))
    assert period["completeness_mean"].iloc[k] < 0.4 and period["fraction_raw"].iloc[k] < 0.5 * truth[k]
    summary = out["summary"][0].set_index("item")["value"]
    total = true_fraction(s, 10.0, 3000.0, 0.08, 2.0)
    err = summary["total_fraction_err_plus"] if summary["total_fraction"] < total else summary["total_fraction_err_minus"]
    assert abs(summary["total_fraction"] - total) < 3 * err
    systems = out["systems"][0]
    assert len(systems) == len(s.candidates) and systems["counted"].all()
    pb2 = systems[systems["pulsators"] == 2]
    assert len(pb2) and (pb2["m2_source"] == "q").all()
    np.testing.assert_allclose(pb2["q_measured"], s.candidates.set_index("target").loc[pb2["target"], "q"], rtol=0.05)


def test_the_errors_are_honest_over_many_seeded_surveys():
    # The same 300 targets (their completeness), companions redrawn 40 times: the 68 per cent
    # interval of each bin's fraction holds the truth in about 68 per cent of the draws
    # (benchmarks/bench_population.py runs 200 draws).
    cfg = PopulationConfig.from_any(FAST)
    base = synthetic_survey(300, 0.5, seed=0, layout_seed=7)
    smp0 = sample(base.targets, base.candidates, base.completeness, base.limits, cfg)
    c_period = completeness_matrix(smp0, period_cells(cfg), cfg.n_cosi)
    c_mass = completeness_matrix(smp0, mass_cells(cfg), cfg.n_cosi)
    inside = {"porb": [], "m2": []}
    for seed in range(40):
        s = synthetic_survey(300, 0.5, seed=seed, layout_seed=7)
        smp = Sample(smp0.targets, smp0.m1, smp0.functions, s.candidates, set(s.candidates["target"]), 0)
        d, _ = pdraws.draw_catalogue(smp.candidates, {}, 20, seed, prior=cfg.m2_prior, support=(0.0125, 2.0))
        med = d.groupby("target")[["porb", "m2"]].median().reset_index()
        for axis, cm in (("porb", c_period), ("m2", c_mass)):
            z, _ = _z(fraction_table(smp, cm, d, med, axis, cfg), s)
            inside[axis] += list(np.abs(z) <= 1.0)
    cover_p, cover_m = np.mean(inside["porb"]), np.mean(inside["m2"])
    # 200 intervals per axis: a binomial spread of 0.033; the bins of one draw are correlated: allow 0.12.
    # Against m2 the intervals are conservative (measured over 200 draws: 0.85 within 1 sigma, 0.995 within
    # 2; against P 0.71 and 0.98): the mixture over isotropic inclinations widens them more than the
    # scatter of the estimate (docs/population.md).  They must never be too narrow.
    assert 0.56 < cover_p < 0.80, cover_p
    assert 0.60 < cover_m < 0.93, cover_m


def test_a_survey_without_candidates_gives_every_table():
    s = synthetic_survey(50, 0.0, seed=2, n_unsearched=2)
    assert s.candidates.empty
    out = population_tables(s.targets, s.candidates.iloc[:0], s.completeness, s.limits, FAST)
    period = out["fraction_period"][0]
    assert len(period) == 5 + 1 and (period["n_detected"] == 0).all()  # five bins and P > span
    assert (period["fraction_upper95"] < 0.5).all() and (period["fraction_mode"] < 1e-3).all()
    assert out["systems"][0].empty and len(out["histograms"][0])
    # and without any target either
    empty = pd.DataFrame({"target": pd.Series(dtype=str), "status": pd.Series(dtype=str)})
    out = population_tables(empty, pd.DataFrame(), pd.DataFrame(), pd.DataFrame(), FAST)
    assert (out["fraction_period"][0]["n_targets"] == 0).all()


def test_candidates_are_drawn_from_their_chains_where_the_file_exists(tmp_path):
    s = synthetic_survey(40, 0.6, seed=3)
    row = s.candidates.iloc[0].to_dict()
    rng = np.random.default_rng(0)
    chain = np.zeros((2, 500, 3))
    chain[..., 0] = rng.normal(2 * row["porb"], 0.01, (2, 500))  # the chains say twice the catalogue's period
    chain[..., 1] = row["asini"]
    chain[..., 2] = 0.1
    path = tmp_path / "0000" / f"{row['target']}.npz"
    path.parent.mkdir()
    np.savez(path, chains=chain, names=np.array(["porb", "asini", "e"]), sampled_names=np.array(["ln_porb"]),
             target=np.array(row["target"]), t_ref=np.float64(0.0), summary=np.array("{}"), settings=np.array("{}"),
             flags=np.array("{}"), diagnostics=np.array(json.dumps({})))
    files = pdraws.chain_files([tmp_path, tmp_path / "missing"])
    out = population_tables(s.targets, s.candidates, s.completeness, s.limits, FAST, chains=files)
    sys_ = out["systems"][0].set_index("target")
    assert sys_.loc[row["target"], "draws_from"] == "chains"
    d = out["draws"]
    assert d[d["target"] == row["target"]]["porb"].median() == pytest.approx(2 * row["porb"], rel=1e-3)
    others = sys_.drop(row["target"])
    assert (others["draws_from"] == "quantiles").all()
    # use_chains false: the catalogue's quantiles
    out = population_tables(s.targets, s.candidates, s.completeness, s.limits, {**FAST, "use_chains": False}, chains=files)
    d = out["draws"]
    assert d[d["target"] == row["target"]]["porb"].median() == pytest.approx(row["porb"], rel=0.05)


def test_config_rejects_bad_bins():
    with pytest.raises(ValueError):
        PopulationConfig.from_any({"porb_bins": [10.0, 5.0]})
    with pytest.raises(ValueError):
        PopulationConfig.from_any({"nonsense": 1})
    assert PopulationConfig.from_any({"population": {"n_draws": 3}}).n_draws == 3


def test_crossmatch_tabulates_found_missed_new_and_agreement(tmp_path):
    from phasemod.population import crossmatch as cm
    from phasemod.tables import write_table

    targets = pd.DataFrame({"target": ["KIC1000001", "starB", "starC", "starD", "KIC1000005"],
                            "status": ["binary", "binary", "not_detected", "binary", "unsuitable"],
                            "kic": pd.array([pd.NA, 1000002, 1000003, 1000004, pd.NA], dtype="Int64")})
    cands = pd.DataFrame({
        "target": ["KIC1000001", "starB", "starD"],
        "porb": [100.0, 50.0, 20.0], "porb_err_minus": [1.0, 0.5, 0.1], "porb_err_plus": [1.0, 0.5, 0.1],
        "asini": [100.0, 30.0, 10.0], "asini_err_minus": [3.0, 1.0, 1.0], "asini_err_plus": [4.0, 1.0, 1.0],
        "e": [0.3, 0.1, 0.0], "e_err_minus": [0.02, 0.05, 0.0], "e_err_plus": [0.02, 0.05, 0.1]})
    # published: star 1 agrees (z_P = 1.5 / hypot(1, 2) = 0.67), star 2's period is off by 10 sigma,
    # star 3 we did not detect, star 5 we could not search, star 6 was not in our survey; star D is new
    pub = pd.DataFrame({"KIC": ["KIC 1000001", "1000002", "1000003", "1000005", "kplr001000006"],
                        "Porb": [101.5, 55.0, 300.0, 40.0, 12.0], "Porb_err": [2.0, 0.5, 3.0, 1.0, 0.1],
                        "a1sini/c": [95.0, 30.5, 50.0, 20.0, 5.0], "a1sini/c_err": [3.0, 1.0, 1.0, 1.0, 1.0],
                        "e": [0.33, 0.1, 0.2, 0.1, 0.0], "e_err_minus": [0.02, 0.05, 0.05, 0.05, 0.05],
                        "e_err_plus": [0.02, 0.05, 0.05, 0.05, 0.05]})
    pub_path = tmp_path / "published.csv"
    pub.to_csv(pub_path, index=False)
    table = cm.crossmatch(targets, cands, cm.read_published(pub_path)).set_index("kic")
    assert table["match"].to_dict() == {1000001: "found", 1000002: "found", 1000003: "missed", 1000004: "new",
                                        1000005: "missed", 1000006: "missed"}
    assert table.loc[1000003, "our_status"] == "not_detected" and table.loc[1000005, "our_status"] == "unsuitable"
    assert table.loc[1000006, "our_status"] == "not_in_survey"
    # ours below the published value: our plus error and their minus error
    assert table.loc[1000001, "porb_z"] == pytest.approx(-1.5 / np.hypot(1.0, 2.0))
    assert table.loc[1000001, "asini_z"] == pytest.approx(5.0 / np.hypot(3.0, 3.0))
    assert table.loc[1000001, "e_z"] == pytest.approx(-0.03 / np.hypot(0.02, 0.02))
    assert bool(table.loc[1000001, "porb_agrees"]) and bool(table.loc[1000001, "e_agrees"])
    assert table.loc[1000002, "porb_z"] == pytest.approx(-5.0 / np.hypot(0.5, 0.5))
    assert not bool(table.loc[1000002, "porb_agrees"]) and bool(table.loc[1000002, "asini_agrees"])
    assert pd.isna(table.loc[1000004, "porb_agrees"])
    lines = cm.summary_lines(table.reset_index())
    assert lines[0] == "found 2, missed 3, new 1" and lines[1] == "porb: 1 of 2 found stars agree within 2 sigma"
    # the command line on catalogue files
    cat = tmp_path / "res" / "catalogue"
    write_table(targets, cat / "targets.parquet")
    write_table(cands, cat / "candidates.parquet")
    out = tmp_path / "x.csv"
    assert cm.main([str(tmp_path / "res"), str(pub_path), "--out", str(out)]) == 0
    assert len(pd.read_csv(out)) == 6
    with pytest.raises(ValueError, match="KIC"):
        bad = tmp_path / "bad.csv"
        pd.DataFrame({"P": [1.0]}).to_csv(bad, index=False)
        cm.read_published(bad)


def test_long_period_candidates_without_a_fit_are_counted_as_a_lower_limit_beyond_the_span():
    # Detected companions of P > 1000 d are left unfitted long_period_candidate targets (the survey's
    # default): they are in no period or mass bin, and the row P > span counts them over the searched.
    s = synthetic_survey(600, 0.5, seed=6, long_period_beyond=1000.0)
    lpc = set(s.targets.loc[s.targets["status"] == "long_period_candidate", "target"])
    assert len(lpc) > 10 and not lpc & set(s.candidates["target"])
    out = population_tables(s.targets, s.candidates, s.completeness, s.limits, FAST, seed=2)
    f, summ = out["fraction_period"][0], out["summary"][0].set_index("item")["value"]
    row = f[f["kind"] == "lower_limit"].iloc[0]
    assert (f["kind"] == "corrected").sum() == 5 and np.isinf(row["porb_hi"])
    assert summ["median_span_days"] == 1450.0 and row["porb_lo"] == pytest.approx(1450.0 / 1.5)  # min_cycles_binary
    assert row["n_detected"] == len(lpc) == summ["long_period_counted"] == summ["long_period_unfitted"]
    assert row["n_targets"] == 600 and row["fraction_raw"] == pytest.approx(len(lpc) / 600)
    # a lower limit: below the truth of every companion longer than 1000 d (their completeness < 1)
    truth = true_fraction(s, row["porb_lo"], 3000.0, 0.0125, 2.0)
    assert row["fraction"] - 2 * row["fraction_err_minus"] < truth
    assert row["fraction"] == pytest.approx(len(lpc) / 600, abs=2 * row["fraction_err_minus"])
    assert not lpc & set(out["systems"][0]["target"])
    # without the row, the table is the five bins
    plain = population_tables(s.targets, s.candidates, s.completeness, s.limits, {**FAST, "long_period": False}, seed=2)
    assert len(plain["fraction_period"][0]) == 5


def test_the_report_pages_show_the_status_counts_the_fraction_and_every_candidate(tmp_path):
    from html.parser import HTMLParser

    from phasemod.population.html import candidates_page, summary_page

    s = synthetic_survey(120, 0.5, seed=4, n_unsearched=3)
    out = population_tables(s.targets, s.candidates, s.completeness, s.limits, FAST)
    summary_page(out["summary"][0], out["fraction_period"][0], out["fraction_mass"][0], tmp_path / "s.html")
    candidates_page(out["systems"][0], tmp_path / "c.html")

    class Tables(HTMLParser):
        def __init__(self):
            super().__init__()
            self.tables, self.cell, self.text = {}, None, []

        def handle_starttag(self, tag, attrs):
            attrs = dict(attrs)
            if tag == "table":
                self.current = self.tables.setdefault(attrs.get("id", ""), [])
            elif tag == "tr":
                self.current.append([])
            elif tag in ("td", "th"):
                self.cell = []

        def handle_endtag(self, tag):
            if tag in ("td", "th"):
                self.current[-1].append("".join(self.cell))
                self.cell = None

        def handle_data(self, data):
            (self.cell if self.cell is not None else self.text).append(data)

    page = Tables()
    page.feed((tmp_path / "s.html").read_text())
    status = {r[0]: int(r[1]) for r in page.tables["status"][1:]}
    n_binary = int((s.targets["status"] == "binary").sum())
    assert status == {"targets": 123, "binary": n_binary, "long_period_candidate": 0, "not_detected": 120 - n_binary,
                      "unsuitable": 3, "failed": 0}
    total = out["summary"][0].set_index("item").loc["total_fraction", "value"]
    assert f"{total:.3f}" in "".join(page.text)
    # header, five bins (against period also the row of orbits longer than the data; against mass the
    # five bins once each on their own and once inferred jointly)
    assert len(page.tables["fraction_period"]) == 7 and len(page.tables["fraction_mass"]) == 11
    cands = Tables()
    cands.feed((tmp_path / "c.html").read_text())
    rows = cands.tables["candidates"]
    assert rows[0][0] == "target" and sorted(r[0] for r in rows[1:]) == sorted(s.candidates["target"])
    assert 'class="sortable"' in (tmp_path / "c.html").read_text()


@pytest.mark.parametrize("fraction", [0.6, 0.0])
def test_run_population_writes_every_output_also_without_candidates(tmp_path, fraction):
    from phasemod.population.outputs import FIGURE_NAMES, TABLE_NAMES, run_population
    from phasemod.tables import read_table, write_table

    s = synthetic_survey(12, fraction, seed=8, n_unsearched=1)
    cat = {}
    for name, frame in (("targets", s.targets), ("candidates", s.candidates), ("completeness", s.completeness),
                        ("detection_limits", s.limits)):
        cat[name] = write_table(frame, tmp_path / "catalogue" / f"{name}.parquet")
    vet = tmp_path / "vetting" / "0000"
    vet.mkdir(parents=True)
    first = s.candidates["target"].iloc[0] if len(s.candidates) else None
    if first:
        (vet / f"{first}_vetting.png").write_bytes(b"\x89PNG fake")
    pages = {"summary": tmp_path / "s.html", "candidates": tmp_path / "c.html", "per_candidate": tmp_path / "pages"}
    run_population(cat, tmp_path / "pop", tmp_path / "fig", pages, {"population": FAST, "seed": 1}, {"stage": "t"},
                   chains_dirs=[tmp_path / "no_chains"], vetting_dirs=[vet], orbit_dirs=[tmp_path / "none"])
    for name in TABLE_NAMES:
        frame = read_table(tmp_path / "pop" / f"{name}.parquet")
        assert frame.attrs["provenance"] == {"stage": "t"}
    for name in FIGURE_NAMES:
        assert (tmp_path / "fig" / f"{name}.png").stat().st_size > 1000
    written = sorted(p.name for p in (tmp_path / "pages").glob("*.html"))
    assert written == sorted(f"{t}.html" for t in s.candidates["target"])
    if first:
        text = (tmp_path / "pages" / f"{first}.html").read_text()
        assert text.count("<img") == 2 and "orbit fit: delays against time and phase: no figure" in text
        assert (tmp_path / "pages" / f"{first}_posterior.png").exists()
