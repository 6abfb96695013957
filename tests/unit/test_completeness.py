"""Injection and recovery into a target's own delays (phasemod.detection.completeness)."""


import numpy as np
import pandas as pd
import pytest

from phasemod import detection, orbit
from phasemod.config import defaults
from phasemod.detection import completeness, limits

SEG = 10.0


def star(seed, signal=None):
    rng = np.random.default_rng(seed)
    t, err = detection.simulated_sampling(rng)
    tau = err * rng.standard_normal(t.size)
    if signal is not None:
        tau = tau + signal(t)
    d = pd.DataFrame({"time": t, "tau": tau, "tau_err": err})
    d.attrs["segment_length"] = SEG
    return d


@pytest.fixture(scope="module")
def single():
    d = star(1)
    return d, detection.classify(d, target="s1")


def test_default_grid_is_the_documented_one(single):
    # (its cost is measured in benchmarks/, not here: a timed test fails on a loaded machine)
    d, row = single
    cells, info = completeness.inject_and_recover(d, detection=row, target="s1")
    assert info["n_injections"] == 12 * 10 * 10 == cells["n_injected"].sum()
    assert len(cells) == 120 and (cells["n_injected"] == 10).all()
    assert list(cells.columns) == list(completeness.COMPLETENESS_COLUMNS)


def test_completeness_rises_from_zero_to_one_and_matches_the_analytic_limit(single):
    d, row = single
    circular = {"eccentricity": {"distribution": "fixed", "value": 0.0}, "n_per_cell": 40}
    cells, _ = completeness.inject_and_recover(d, config=circular, detection=row, target="s1")
    mid = cells[(cells["porb"] > 30) & (cells["porb"] < 1000)]
    assert (mid[mid["asini"] == mid["asini"].max()]["fraction"] == 1.0).all()
    assert (mid[mid["asini"] == mid["asini"].min()]["fraction"] <= 0.05).all()
    contour = completeness.completeness_contour(cells)
    c = contour[(contour["porb"] > 30) & (contour["porb"] < 1000)]
    lim = limits.detection_limits(d, porb=c["porb"].to_numpy(), detection=row)
    ratio = c["asini"].to_numpy() / lim["asini_limit"].to_numpy()
    assert np.all(np.abs(ratio - 1) < 0.2), ratio  # measured within ~8 per cent


def test_eccentric_orbits_are_harder_to_find(single):
    # Paper Fig detection_eccentricity: power moves from the orbital frequency into harmonics.
    d, row = single
    grid = {"porb_min": 50.0, "porb_max": 500.0, "n_porb": 3, "n_per_cell": 60}
    lo, _ = completeness.inject_and_recover(
        d,
        config={**grid, "eccentricity": {"distribution": "fixed", "value": 0.0}},
        detection=row,
        target="s1",
    )
    hi, _ = completeness.inject_and_recover(
        d,
        config={**grid, "eccentricity": {"distribution": "fixed", "value": 0.8}},
        detection=row,
        target="s1",
    )
    c_lo = completeness.completeness_contour(lo)["asini"].to_numpy()
    c_hi = completeness.completeness_contour(hi)["asini"].to_numpy()
    assert np.all(c_hi > 1.15 * c_lo)


def test_draws_are_seeded_by_target(single):
    d, row = single
    a, _, ia = completeness.inject_and_recover(d, detection=row, seed=7, target="s1", return_injections=True)
    b, _, ib = completeness.inject_and_recover(d, detection=row, seed=7, target="s1", return_injections=True)
    _, _, ic = completeness.inject_and_recover(d, detection=row, seed=7, target="s2", return_injections=True)
    pd.testing.assert_frame_equal(a, b)
    assert ia["porb"].equals(ib["porb"]) and not ia["porb"].equals(ic["porb"])
    # cells hold what they say
    assert ((ia["porb"] >= a["porb_lo"].min()) & (ia["porb"] <= a["porb_hi"].max())).all()
    assert ia["e"].between(0.0, 0.8).all() and ia["varpi"].between(0.0, 2 * np.pi).all()


def test_a_targets_own_signal_is_not_credited_to_the_injections():
    # A binary at 173 d: every injected curve is "detected", but not because of the injection.
    d = star(2, lambda t: orbit.time_delay_series(t, 173.0, 10.0, 0.0, 0.0, t[0], segment_length=SEG))
    row = detection.classify(d, target="b")
    assert row["status"] == "binary"
    cells, _ = completeness.inject_and_recover(
        d, detection=row, target="b", config={"n_porb": 4, "n_per_cell": 20}
    )
    low = cells[cells["asini"] == cells["asini"].min()]
    assert (low["fraction"] <= 0.05).all()


def test_harmonics_needed_keeps_eq12_accurate():
    t = np.linspace(0, 1470, 147)
    for e in (0.0, 0.3, 0.6, 0.8, 0.9):
        n = completeness.harmonics_needed(e)
        ref = orbit.time_delay_series(t, 300.0, 100.0, e, 1.0, 10.0, n_max=300, segment_length=SEG)
        got = orbit.time_delay_series(t, 300.0, 100.0, e, 1.0, 10.0, n_max=n, segment_length=SEG)
        assert np.max(np.abs(got - ref)) < 0.01 * 100.0, (e, n)


def test_injection_curves_are_the_one_orbit_series_to_rounding():
    """All injections at once (coefficient table, Horner in exp(i l)) equal eq 12 orbit by orbit."""
    rng = np.random.default_rng(3)
    n = 300
    inj = pd.DataFrame({"porb": np.exp(rng.uniform(np.log(5.0), np.log(3000.0), n)),
                        "asini": np.exp(rng.uniform(0.0, np.log(500.0), n)),
                        "e": np.r_[0.0, 1e-9, 0.99, rng.uniform(0.0, 0.9, n - 3)],
                        "varpi": rng.uniform(0.0, 2 * np.pi, n), "phi_p": rng.uniform(0.0, 1.0, n)})
    t = np.sort(rng.uniform(100.0, 1570.0, 140))
    got = completeness.injection_curves(t, inj, SEG)
    assert got.shape == (t.size, n)
    for b, row in enumerate(inj.itertuples(index=False)):
        ref = orbit.time_delay_series(t, row.porb, row.asini, row.e, row.varpi, t[0] + row.phi_p * row.porb,
                                      n_max=completeness.harmonics_needed(row.e), segment_length=SEG)
        np.testing.assert_allclose(got[:, b], ref, rtol=0, atol=1e-12 * row.asini)
    e = np.linspace(0.0, 0.999, 20001)
    assert list(completeness.harmonics_counts(e)) == [completeness.harmonics_needed(x) for x in e]
    xi, theta = completeness.fourier_coefficient_table(inj["e"], inj["varpi"], completeness.harmonics_counts(inj["e"]))
    for b in (0, 1, 2, 10):
        k = completeness.harmonics_needed(inj["e"][b])
        x1, t1 = orbit.fourier_coefficients(inj["e"][b], inj["varpi"][b], k)
        np.testing.assert_allclose(xi[b, :k], x1, rtol=1e-11, atol=1e-15)
        np.testing.assert_allclose(np.exp(1j * theta[b, :k]) * x1, np.exp(1j * t1) * x1, atol=1e-13)
        assert not xi[b, k:].any()
    assert completeness.injection_curves(t, inj.iloc[:0], SEG).shape == (t.size, 0)


def test_contour_interpolates_the_first_crossing():
    cells = pd.DataFrame(
        {"target": "x", "porb": 100.0, "asini": [1.0, 2.0, 4.0, 8.0], "fraction": [0.0, 0.2, 0.8, 0.7]}
    )
    got = completeness.completeness_contour(cells)["asini"].iloc[0]
    assert got == pytest.approx(np.exp(np.log(2.0) + 0.5 * np.log(2.0)))  # halfway from 0.2 to 0.8 in log
    never = cells.assign(fraction=0.1)
    assert np.isnan(completeness.completeness_contour(never)["asini"].iloc[0])
    already = cells.assign(fraction=0.9)
    assert np.isnan(completeness.completeness_contour(already)["asini"].iloc[0])


def test_distributions_and_bad_config():
    rng = np.random.default_rng(0)
    x = completeness.draw_values(rng, {"distribution": "beta", "a": 0.867, "b": 3.03}, 20000)
    assert x.mean() == pytest.approx(0.867 / (0.867 + 3.03), abs=0.01)
    y = completeness.draw_values(rng, {"distribution": "loguniform", "low": 1.0, "high": 100.0}, 20000)
    assert np.median(y) == pytest.approx(10.0, rel=0.05)
    with pytest.raises(ValueError, match="unknown distribution"):
        completeness.draw_values(rng, {"distribution": "thermal"}, 3)
    with pytest.raises(ValueError, match="unknown key"):
        completeness.CompletenessConfig.from_mapping({"n_cells": 3})


def test_completeness_defaults_are_the_config_schema():
    cfg = completeness.CompletenessConfig()
    assert cfg.as_dict() == defaults("completeness")
    assert completeness.CompletenessConfig.from_any(None) == cfg
    assert completeness.CompletenessConfig.from_any(cfg) is cfg
    assert completeness.CompletenessConfig.from_any({"n_per_cell": 3}).n_per_cell == 3
    # each instance owns its distribution dicts
    assert completeness.CompletenessConfig().eccentricity is not cfg.eccentricity


def test_unsuitable_target_gives_an_empty_table():
    rng = np.random.default_rng(3)
    t, err = detection.simulated_sampling(rng, span=60.0)
    d = pd.DataFrame({"time": t, "tau": err, "tau_err": err})
    d.attrs["segment_length"] = SEG
    cells, info = completeness.inject_and_recover(d)
    assert cells.empty and info["n_injections"] == 0


def test_near_limit_asini_gives_orbits_the_signal_to_noise_asked_for():
    # The calibration's near-limit binaries (benchmarks/calibrate_detection.py --near-limit) are sized by
    # detection.calibration.near_limit_asini: circular orbits of that a1 sin i / c must show a peak of the
    # S/N asked for (median over orbital phase) in the search of the same star's delays, whatever its noise.
    rng = np.random.default_rng(7)
    t, err = detection.simulated_sampling(rng, err=3.0)

    def table(tau):
        d = pd.DataFrame({"time": t, "tau": tau, "tau_err": err})
        d.attrs["segment_length"] = 10.0
        return d

    noise_only = table(err * rng.standard_normal(t.size))
    for porb, snr in ((35.0, 5.0), (300.0, 8.0)):
        asini = detection.calibration.near_limit_asini(noise_only, [porb], snr)[0]
        measured = []
        for phase in np.linspace(0, 2 * np.pi, 24, endpoint=False):
            tau = orbit.time_delay_series(t, porb=porb, asini=asini, e=0.0, varpi=0.0, tp=t[0] + porb * phase / (2 * np.pi),
                                          segment_length=10.0) + err * rng.standard_normal(t.size)
            measured.append(detection.classify(table(tau))["snr"])
        # within 30 %: long orbits come out 10-25 % low (the calibration's near-limit binaries at P = 50-1500 d:
        # median 0.87-0.92 of the S/N asked for; not investigated), never 2x off
        assert np.median(measured) == pytest.approx(snr, rel=0.3), (porb, asini, np.median(measured))
