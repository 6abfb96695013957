"""Detection limits (phasemod.detection.limits) against the paper's Sect 3.1.4 and against injections."""

import numpy as np
import pandas as pd
import pytest

from phasemod import detection, orbit
from phasemod.config import defaults
from phasemod.constants import MJUP_IN_MSUN
from phasemod.detection import completeness, limits
from phasemod.tables import read_table, write_table

SEG = 10.0
M1 = 1.8  # the paper's primary mass [Msun] (Fig limits)


def star(seed, scale=1.0, span=1470.0):
    """A single star's mean delays (white noise), as a table."""
    rng = np.random.default_rng(seed)
    t, err = detection.simulated_sampling(rng, span=span)
    err = err * scale
    d = pd.DataFrame({"time": t, "tau": err * rng.standard_normal(t.size), "tau_err": err})
    d.attrs["segment_length"] = SEG
    return d


@pytest.fixture(scope="module")
def single():
    d = star(1)
    row = detection.classify(d, target="s1")
    lim = limits.detection_limits(d, target="s1", detection=row)
    return d, row, lim


def fresh_detections(d, porb, asini, rng, n):
    """Fraction of circular orbits (random phase) detected in fresh noise on the star's sampling."""
    t, err = d["time"].to_numpy(), d["tau_err"].to_numpy()
    s = detection.DelaySearch(t, err, SEG)
    curves = limits.circular_curves(t, porb, rng.random(n), SEG) * asini
    out = s.evaluate(curves + err[:, None] * rng.standard_normal((t.size, n)))
    return out["status"] != "not_detected"


# --- the paper's numbers (Fig limits, m1 = 1.8 Msun, sin i = 1) -----------------


def test_brown_dwarf_limit_of_twenty_seconds_is_reached_at_300_days():
    # "0.07 Msun (75 MJup) ... detectable even in unfavourable cases [20 s] if P exceeds 300 d"
    assert limits.mass_limit(300.0, 20.0, M1) == pytest.approx(0.07, rel=0.05)
    p = np.geomspace(300.0, 3000.0, 20)
    assert np.all(limits.mass_limit(p, 20.0, M1) <= 0.0705)
    assert limits.mass_limit(250.0, 20.0, M1) > 0.07


def test_m0_dwarfs_are_detectable_beyond_twenty_days_at_twenty_seconds():
    # "M0 stars, with masses around 0.6 Msun, are generally detectable at periods above 20 d"
    assert limits.mass_limit(20.0, 20.0, M1) < 0.6
    assert limits.mass_limit(15.0, 20.0, M1) > 0.6


def test_jupiter_masses_at_the_data_length_for_one_to_five_second_limits():
    # "Jupiter-mass companions at orbital periods comparable to the data set length" (1 s),
    # "1470 d ... a practical limit of about 2-10 MJup, depending on the pulsation properties"
    mj = limits.mass_limit(1470.0, np.array([1.0, 5.0]), M1) / MJUP_IN_MSUN
    assert 0.8 < mj[0] < 2.0
    assert 2.0 < mj[1] < 10.0


def test_mass_limit_is_the_root_of_the_mass_function_cubic():
    p, a, m1 = 123.0, 7.5, 2.1
    m2 = limits.mass_limit(p, a, m1)
    fm = orbit.mass_function(p, a)
    roots = np.roots([1.0, -fm, -2 * fm * m1, -fm * m1**2])  # m2^3 = f (m1 + m2)^2
    assert m2 == pytest.approx(max(r.real for r in roots if abs(r.imag) < 1e-12), rel=1e-10)
    assert limits.mass_limit(100.0, np.inf, M1) == np.inf and np.isnan(limits.mass_limit(100.0, np.nan, M1))


def test_noise_peaks_of_two_to_three_seconds_make_five_seconds_detectable():
    # Paper: "the highest noise peaks in the Fourier transform of the time delays are at
    # about 2-3 s, from which we conclude that a binary with a1 sin i / c > 5 s would be detectable"
    d = star(2)
    s = detection.DelaySearch(d["time"].to_numpy(), d["tau_err"].to_numpy(), SEG)
    highest = s.peak_statistics(d["tau"].to_numpy())["peak_amplitude"][0]
    k = 2.5 / highest  # scale the star so that its highest noise peak is 2.5 s
    d = d.assign(tau=d["tau"] * k, tau_err=d["tau_err"] * k)
    row = detection.classify(d)
    assert row["status"] == "not_detected"
    lim = limits.detection_limits(d, detection=row, porb=np.geomspace(30, 1000, 12))
    assert np.all(lim["asini_limit"] < 5.0) and np.all(lim["asini_limit"] > 2.5)
    rng = np.random.default_rng(3)
    porb = np.exp(rng.uniform(np.log(50), np.log(1000), 400))
    assert np.mean(fresh_detections(d, porb, rng.uniform(5.0, 10.0, 400), rng, 400)) > 0.95  # "> 5 s"
    assert np.mean(fresh_detections(d, porb, 5.0, rng, 400)) > 0.7  # at 5 s itself (measured ~0.85)


# --- shape of the limit curve -------------------------------------------------------


def test_limit_is_flat_for_white_noise_and_rises_by_the_smearing_factor(single):
    _, row, lim = single
    mid = lim[(lim["porb"] > 50) & (lim["porb"] < 700)]["asini_limit"]
    assert mid.max() / mid.min() < 1.12  # "the same at all periods" (white noise)
    # the level: a peak at the S/N threshold, sqrt(snr^2 - 2/pi) times the noise
    assert mid.median() == pytest.approx(np.sqrt(4.0**2 - 2 / np.pi) * row["noise"], rel=0.05)
    p = np.array([25.0, 250.0])
    two = limits.detection_limits(single[0], porb=p, detection=row)["asini_limit"].to_numpy()
    # eq 12: a circular orbit is smeared by sinc(pi Delta t / P)
    assert two[0] / two[1] == pytest.approx(np.sinc(SEG / 250.0) / np.sinc(SEG / 25.0), rel=0.08)
    assert lim.loc[lim["porb"] == 10.0, "asini_limit"].iloc[0] == np.inf  # P = Delta t: averaged away
    assert lim.loc[lim["porb"] == 10.0, "m2_limit"].iloc[0] == np.inf
    # longer than the data: only an arc is seen, the limit rises again
    assert lim["asini_limit"].iloc[-1] > 1.5 * mid.median()


def test_circular_curves_are_eq12_for_zero_eccentricity():
    t = np.linspace(0.0, 500.0, 50)
    got = limits.circular_curves(t, [37.0], [0.3], SEG)[:, 0]
    want = orbit.time_delay_series(t, 37.0, 1.0, 0.0, 0.0, t[0] + 0.3 * 37.0, n_max=5, segment_length=SEG)
    np.testing.assert_allclose(got, want, atol=1e-12)


# --- the limit is where half of the orbits are found ---------------------------------


def test_detection_efficiency_is_near_one_well_above_and_one_half_at_the_limit(single):
    d, row, _ = single
    rng = np.random.default_rng(4)
    p = np.exp(rng.uniform(np.log(30), np.log(1000), 400))
    a = limits.detection_limits(d, porb=p, detection=row)["asini_limit"].to_numpy()
    eff = {k: np.mean(fresh_detections(d, p, k * a, rng, 400)) for k in (0.5, 1.0, 2.0)}
    assert eff[2.0] > 0.98
    assert 0.35 < eff[1.0] < 0.65
    assert eff[0.5] < 0.05


def test_long_period_limit_holds_through_the_curvature_test(single):
    d, row, lim = single
    rng = np.random.default_rng(5)
    p = np.full(300, 3000.0)
    a = lim["asini_limit"].iloc[-1]
    hits = fresh_detections(d, p, a, rng, 300)
    assert 0.3 < np.mean(hits) < 0.7
    # at P = 2 T some phases show an arc that a straight line absorbs (~5 per cent of them)
    assert np.mean(fresh_detections(d, p, 3 * a, rng, 300)) > 0.85


# --- the table -----------------------------------------------------------------------


def test_table_columns_units_and_masses(single):
    d, row, lim = single
    assert list(lim.columns) == list(limits.LIMIT_COLUMNS)
    assert len(lim) == 40 and lim["porb"].iloc[0] == 10.0 and lim["porb"].iloc[-1] == pytest.approx(3000.0)
    # no m1 given: the survey setting (schema default 1.8 Msun)
    assert defaults()["m1"] == M1 and (lim["m1"] == M1).all() and (lim["target"] == "s1").all()
    assert lim["td_noise"].iloc[0] == pytest.approx(np.median(d["tau_err"]))
    finite = np.isfinite(lim["asini_limit"])
    np.testing.assert_allclose(
        lim.loc[finite, "m2_limit"],
        limits.mass_limit(lim.loc[finite, "porb"], lim.loc[finite, "asini_limit"], M1),
    )
    assert (
        lim["asini_limit"] <= np.minimum(lim["asini_limit_peak"], lim["asini_limit_curvature"]) * 1.0001
    ).all()
    other = limits.detection_limits(d, detection=row, m1=1.5)
    assert (
        other.loc[finite, "m2_limit"] < lim.loc[finite, "m2_limit"]
    ).all()  # lighter primary, lighter companion


def test_period_grid_defaults_are_the_limits_settings():
    lim = defaults("limits")
    np.testing.assert_array_equal(
        limits.period_grid(), np.geomspace(lim["porb_min"], lim["porb_max"], lim["n_porb"])
    )
    np.testing.assert_array_equal(limits.period_grid(n=5), np.geomspace(lim["porb_min"], lim["porb_max"], 5))
    with pytest.raises(ValueError, match="period_grid"):
        limits.period_grid(100.0, 10.0)


def test_unsuitable_target_gives_an_empty_table():
    d = star(6, span=60.0)
    lim = limits.detection_limits(d)
    assert lim.empty and list(lim.columns) == list(limits.LIMIT_COLUMNS)


def test_completeness_contour_is_interpolated_in_log_space(single):
    _, _, lim = single
    contour = pd.DataFrame({"target": "s1", "porb": [20.0, 2000.0], "asini": [2.0, 8.0]})
    out = limits.add_completeness_limits(lim, contour)
    at = out.set_index("porb")
    p = lim["porb"].iloc[20]
    want = np.exp(np.interp(np.log(p), np.log([20, 2000]), np.log([2.0, 8.0])))
    assert at.loc[p, "asini_limit_c50"] == pytest.approx(want)
    assert at.loc[p, "m2_limit_c50"] == pytest.approx(limits.mass_limit(p, want, M1))
    assert np.isnan(at.loc[10.0, "asini_limit_c50"]) and np.isnan(at["asini_limit_c50"].iloc[-1])


def test_tables_round_trip_through_parquet_with_units(single, tmp_path):
    import duckdb
    import pyarrow.parquet as pq

    d, row, lim = single
    cells, _ = completeness.inject_and_recover(d, detection=row, target="s1", config={"n_per_cell": 2})
    tables = {
        "targets": (pd.DataFrame([row]), detection.DETECTION_COLUMNS),
        "detection_limits": (lim, limits.LIMIT_COLUMNS),
        "completeness": (cells, completeness.COMPLETENESS_COLUMNS),
    }
    for name, (frame, columns) in tables.items():
        assert set(frame.columns) == set(columns), name
        path = write_table(frame, tmp_path / f"{name}.parquet", {"stage": "detect"}, columns)
        schema = pq.read_schema(path)
        for col, (unit, _) in columns.items():
            assert schema.field(col).metadata[b"unit"].decode() == unit
        back = read_table(path)
        assert len(back) == len(frame) and back.attrs["provenance"]["stage"] == "detect"
        n = duckdb.sql(f"SELECT count(*) FROM read_parquet('{path}')").fetchall()[0][0]
        assert n == len(frame)
    back = read_table(tmp_path / "detection_limits.parquet")
    np.testing.assert_array_equal(back["asini_limit"], lim["asini_limit"])  # inf survives
    assert back["porb"].dtype == float and back["td_noise"].dtype == float
