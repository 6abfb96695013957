"""Issue 17: per-mode zero points of Kepler + TESS joint delays (phasemod.timedelays.zero_points), as wired.

A Kepler + TESS hare (3000-d orbit, TESS FFIs of the Kepler field) is simulated twice with the same draws, once
with a passband phase offset per mode in the TESS points (a few degrees; Kepler and TESS see a mode at slightly
different phases).  The joint delays (:func:`phasemod.timedelays.joint.joint_time_delays`, the path of the survey
and of ``phasemod.analyse``) must recover the injected offsets (as delays, relative to their weighted mean: the
common part is the instrument's zero point in the fit), leave the per-mode delays agreeing, and give an orbit fit
with P and a1 sin i / c within their errors.  A single star's joint TESS delays must scatter as their errors say.
"""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from phasemod import fitting
from phasemod.config import settings
from phasemod.constants import DAY
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.simulate.tess import simulate_tess_star
from phasemod.timedelays.hound import find_modes, target_time_delays
from phasemod.timedelays.joint import joint_time_delays, tess_delays_against_kepler
from phasemod.timedelays.zero_points import mode_zero_points

ORBIT = dict(porb=3000.0, asini=300.0, e=0.2, varpi=1.0, phi_p=0.3)
SECTORS = "14;15;26;40;41;53;54;55"
#: passband phase offsets [rad] of the eight modes in TESS (0-3.4 degrees)
OFFSETS = np.array([0.03, -0.05, 0.0, 0.06, -0.02, 0.04, -0.06, 0.01])


def _joint(offsets, **kw):
    lc, truth = simulate_tess_star({**ORBIT, "n_modes": 8, "noise_mmag": 0.3}, SECTORS, "ffi", with_kepler=True,
                                   seed=1, target="joint", tess_phase_offsets=offsets)
    delays, modes, info = joint_time_delays(lc["time"], lc["flux"], lc["sector"], **kw)
    assert info["cycle_count_unambiguous"]
    return truth, delays, modes, info


@pytest.fixture(scope="module")
def hares():
    """(plain, with passband offsets, with offsets but no per-mode zero points): each (truth, delays, modes, info)."""
    return _joint(None), _joint(OFFSETS), _joint(OFFSETS, per_mode_zero_points=False)


def _levels(delays):
    """Each mode's TESS level about the segments' common delay: (chi2 of the levels, levels [s])."""
    rows = delays[(delays["instrument"] == "tess") & (delays["mode"] != "mean")]
    mean = delays[(delays["instrument"] == "tess") & (delays["mode"] == "mean")].set_index("segment_start")["tau"]
    d = rows["tau"].to_numpy() - mean.reindex(rows["segment_start"]).to_numpy()
    w = 1.0 / rows["tau_err"].to_numpy() ** 2
    g = pd.DataFrame({"mode": rows["mode"].to_numpy(), "wd": w * d, "w": w}).groupby("mode").sum()
    level = g["wd"] / g["w"]
    return float(np.sum(level**2 * g["w"])), level


def test_the_joint_delays_recover_injected_per_mode_passband_offsets(hares):
    (truth, plain, modes, info0), (_, shifted, modes_s, info), (_, raw, _, _) = hares
    np.testing.assert_allclose(modes["frequency"], modes_s["frequency"])  # the Kepler part is the same
    table0, table = pd.DataFrame(info0["mode_zero_points"]), pd.DataFrame(info["mode_zero_points"])
    assert table["free"].all()  # sigma_zp (the frequency error over the gap) >= the level's error for every mode
    assert modes_s.loc[modes_s["tess_kept"].eq(True), "tess_offset"].notna().all()
    # the injected offsets as delays: phase + dphi in TESS moves the delay by -dphi / (2 pi nu)
    nu_true = truth["modes"]["nu"].to_numpy()
    j = np.array([np.argmin(np.abs(nu_true - f)) for f in table["frequency"]])
    injected = -OFFSETS[j] / (2 * np.pi * table["frequency"].to_numpy()) * DAY
    weights = 1.0 / table["level_err"].to_numpy() ** 2
    injected_rel = injected - np.sum(weights * injected) / np.sum(weights)
    assert np.ptp(injected_rel) > 20.0  # tens of seconds between modes: far more than the levels' errors
    recovered = table["offset"].to_numpy() - table0["offset"].to_numpy()  # the same noise in both
    # to within one constant (the mean-zero condition's weights are the modes' TESS weights)
    assert np.ptp(recovered - injected_rel) < 1.0, recovered - injected_rel
    # each offset against its own error: the plain hare's offsets are the frequency errors across the gap
    assert np.all(np.abs(table0["offset"]) < 4.0 * np.hypot(table0["sigma_zp"], table0["level_err"]))
    # without the per-mode zero points the modes disagree; with them they agree
    chi2_raw, _ = _levels(raw)
    chi2_fixed, _ = _levels(shifted)
    assert chi2_raw > 100.0 and chi2_fixed < 1.0


def test_the_fit_of_joint_delays_with_per_mode_offsets_finds_the_orbit(hares):
    _, (_, shifted, _, _), _ = hares
    mean = shifted[shifted["mode"] == "mean"]
    fit = fitting.fit_orbit(mean, m1=1.8, seed=1, target="offsets", n_steps=400, n_burn=400, max_steps=800).summary
    for name in ("porb", "asini"):
        err = fit[name + "_err_plus"] if fit[name] < ORBIT[name] else fit[name + "_err_minus"]
        assert abs(fit[name] - ORBIT[name]) < 2.5 * err, (name, fit[name], err)


def test_the_tess_mean_only_moves_by_a_constant(hares):
    """What per-mode offsets do to the mean delays: one constant (the instrument's zero point takes it)."""
    (_, plain, _, _), (_, shifted, _, _), _ = hares
    tess = lambda d: d[(d["instrument"] == "tess") & (d["mode"] == "mean")].set_index("segment_start")["tau"]  # noqa: E731
    diff = (tess(shifted) - tess(plain)).to_numpy()
    # the modes' offsets differ by tens of seconds; their weighted mean moves every TESS segment alike
    assert np.std(diff) < 0.5, (np.median(diff), np.std(diff))


#: single stars (Kepler Q0-17 and 13 Kepler-field FFI sectors: 30-min, 10-min, 200-s; 8 modes, 0.3 mmag): the
#: first has a 1.42-mmag mode 0.094 c/d from a used one (a partner the 10-d segments fit, as in Kepler), the
#: second a 2.0-mmag mode 0.033 c/d from a used one (unresolved in a segment and in sector 26 alone: tied to it)
SINGLES = {"partner": (1, "joint_single", "tess_partners_fitted"), "neighbour": (2, "s2", "tess_neighbours_tied")}


def _single(seed, target):
    lc, _ = simulate_tess_star({"porb": None, "asini": 0.0, "n_modes": 8, "noise_mmag": 0.3},
                               "14;15;26;40;41;53;54;55;74;75;80;81;82", "ffi", with_kepler=True, seed=seed,
                               target=target)
    return lc


def _tess_chi2(delays):
    """chi^2 and degrees of freedom of the TESS per-mode delays about each mode's own level (no orbit)."""
    rows = delays[(delays["instrument"] == "tess") & (delays["mode"] != "mean")]
    chi2, dof = 0.0, 0
    for _, g in rows.groupby("mode"):
        w = 1.0 / g["tau_err"].to_numpy() ** 2
        tau = g["tau"].to_numpy()
        chi2 += float(np.sum(w * (tau - np.sum(w * tau) / w.sum()) ** 2))
        dof += len(g) - 1
    return chi2, dof


@pytest.mark.parametrize("kind", list(SINGLES))
def test_a_single_stars_joint_tess_delays_scatter_as_their_errors_say(kind):
    seed, target, key = SINGLES[kind]
    single = _single(seed, target)
    delays, _, info = joint_time_delays(single["time"], single["flux"], single["sector"])
    chi2, dof = _tess_chi2(delays)
    assert dof > 150
    # 99.9 per cent two-sided band of chi^2 with dof degrees of freedom (the Kepler delays' own, 1.0-1.2, pass it)
    assert stats.chi2.ppf(0.0005, dof) < chi2 < stats.chi2.ppf(0.9995, dof), chi2 / dof
    assert info[key]  # the neighbour is fitted in every TESS segment, or tied to its mode
    # the old TESS segments (the other picks left in the light curve): chi^2 far off (errors 2-4 times too
    # large, the mode beside the neighbour beating)
    old, _, _ = joint_time_delays(single["time"], single["flux"], single["sector"], other_picks=False)
    assert _tess_chi2(old)[0] / dof > 3.0


def test_the_survey_stage_gives_the_same_joint_delays_with_a_batch_index():
    """In the survey a star's modes keep their rows' index in the batch's table (not 0..n-1)."""
    single = _single(*SINGLES["neighbour"][:2])
    direct, _, _ = joint_time_delays(single["time"], single["flux"], single["sector"])
    cfg = settings(None)
    f, td = cfg["filter"], cfg["timedelays"]
    t, sector = single["time"].to_numpy(), single["sector"].to_numpy()
    hp = highpass_lightcurve(t, single["flux"].to_numpy(), f["cutoff"], f["width"], f["n_protect"])
    k = sector < 0
    modes = find_modes(t[k], hp[k], cfg["frequencies"], td["segment_length"], td["min_orbital_period"])
    kdelays, info = target_time_delays(t[k], hp[k], modes, td)
    batch, _, _ = tess_delays_against_kepler(t, hp, sector, modes.set_axis(modes.index + 24), kdelays, info, td)
    pd.testing.assert_frame_equal(batch, direct)


def test_no_per_mode_zero_point_where_the_frequencies_hold_across_the_gap():
    """cycle_error x (1 / nu) well below the levels' errors: delays untouched, nothing fitted."""
    rows = []
    for k in range(6):
        for m, tau in (("0", 1.0), ("1", -1.0), ("mean", 0.0)):
            rows.append({"mode": m, "instrument": "tess", "segment_start": 10.0 * k, "tau": tau + 0.1 * k,
                         "tau_err": 2.0})
    rows.append({"mode": "0", "instrument": "kepler", "segment_start": -100.0, "tau": 0.0, "tau_err": 2.0})
    delays = pd.DataFrame(rows)
    modes = pd.DataFrame({"frequency": [15.0, 20.0], "use": [True, True], "cycle_error": [1e-5, 1e-5]})
    out, table = mode_zero_points(delays, modes)
    assert not table["free"].any()
    pd.testing.assert_frame_equal(out, delays)
    # with a frequency error of 0.01 cycles over the gap (58 s at 15 c/d) both modes get one, weighted mean 0
    out, table = mode_zero_points(delays, modes.assign(cycle_error=[0.01, 0.01]))
    assert table["free"].all()
    np.testing.assert_allclose(table["offset"], [1.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(out.loc[out["mode"] != "mean", "tau"].to_numpy()[:2], [0.0, 0.0], atol=1e-6)


def test_levels_that_disagree_get_zero_points_even_with_precise_frequencies():
    """A passband offset on modes whose frequencies hold across the gap: the levels tell, every mode gets one."""
    rows = [{"mode": m, "instrument": "tess", "segment_start": 10.0 * k, "tau": tau, "tau_err": 2.0}
            for k in range(6) for m, tau in (("0", 10.0), ("1", -10.0), ("mean", 0.0))]
    delays = pd.DataFrame(rows)
    modes = pd.DataFrame({"frequency": [15.0, 20.0], "use": [True, True], "cycle_error": [1e-5, 1e-5]})
    out, table = mode_zero_points(delays, modes)
    assert table["free"].all()
    np.testing.assert_allclose(table["offset"], [10.0, -10.0], atol=1e-6)
    np.testing.assert_allclose(out.loc[out["mode"] != "mean", "tau"], 0.0, atol=1e-6)
