"""Issue 17 (b): per-mode zero points of Kepler + TESS joint delays (phasemod.fitting.instruments.mode_zero_points).

A Kepler + TESS hare (3000-d orbit, TESS FFIs of the Kepler field) is simulated twice with the same draws, once
with a passband phase offset per mode in the TESS points (a few degrees; Kepler and TESS see a mode at slightly
different phases).  The per-mode zero points must recover the injected offsets (as delays, relative to their
weighted mean: the common part is the instrument's zero point in the fit), and leave the per-mode delays agreeing.
"""

import numpy as np
import pandas as pd
import pytest

from phasemod.constants import DAY
from phasemod.fitting.instruments import mode_zero_points
from phasemod.simulate.tess import simulate_tess_star
from phasemod.timedelays.joint import joint_time_delays

ORBIT = dict(porb=3000.0, asini=300.0, e=0.2, varpi=1.0, phi_p=0.3)
SECTORS = "14;15;26;40;41;53;54;55"
#: passband phase offsets [rad] of the eight modes in TESS (0-3.4 degrees)
OFFSETS = np.array([0.03, -0.05, 0.0, 0.06, -0.02, 0.04, -0.06, 0.01])


def _joint(offsets):
    lc, truth = simulate_tess_star({**ORBIT, "n_modes": 8, "noise_mmag": 0.3}, SECTORS, "ffi", with_kepler=True,
                                   seed=1, target="joint", tess_phase_offsets=offsets)
    delays, modes, info = joint_time_delays(lc["time"], lc["flux"], lc["sector"])
    assert info["cycle_count_unambiguous"]
    return truth, delays, modes


@pytest.fixture(scope="module")
def pair():
    return _joint(None), _joint(OFFSETS)


def _levels(delays):
    """Each mode's TESS level about the segments' common delay: (chi2 of the levels, levels [s])."""
    rows = delays[(delays["instrument"] == "tess") & (delays["mode"] != "mean")]
    mean = delays[(delays["instrument"] == "tess") & (delays["mode"] == "mean")].set_index("segment_start")["tau"]
    d = rows["tau"].to_numpy() - mean.reindex(rows["segment_start"]).to_numpy()
    w = 1.0 / rows["tau_err"].to_numpy() ** 2
    g = pd.DataFrame({"mode": rows["mode"].to_numpy(), "wd": w * d, "w": w}).groupby("mode").sum()
    level = g["wd"] / g["w"]
    return float(np.sum(level**2 * g["w"])), level


def test_per_mode_zero_points_recover_injected_passband_offsets(pair):
    (truth, plain, modes), (_, shifted, modes_s) = pair
    # the Kepler part is the same: same modes, same cycle errors
    np.testing.assert_allclose(modes["frequency"], modes_s["frequency"])
    _, table0 = mode_zero_points(plain, modes)
    fixed, table = mode_zero_points(shifted, modes_s)
    assert table["free"].all()  # sigma_zp >= the level's error for every mode of this hare (rule below)
    # the injected offsets as delays: phase + dphi in TESS moves the delay by -dphi / (2 pi nu)
    nu_true = truth["modes"]["nu"].to_numpy()
    j = np.array([np.argmin(np.abs(nu_true - f)) for f in table["frequency"]])
    injected = -OFFSETS[j] / (2 * np.pi * table["frequency"].to_numpy()) * DAY
    weights = 1.0 / table["level_err"].to_numpy() ** 2
    injected_rel = injected - np.sum(weights * injected) / np.sum(weights)
    assert np.ptp(injected_rel) > 20.0  # tens of seconds between modes: more than the levels' errors
    recovered = table["offset"].to_numpy() - table0["offset"].to_numpy()  # the same noise in both
    # to within one constant (the fit's weights of the mean-zero condition are the modes' TESS weights)
    assert np.ptp(recovered - injected_rel) < 1.0, recovered - injected_rel
    # after the per-mode zero points the modes agree as they did without the offsets
    chi2_shifted, _ = _levels(shifted)
    chi2_fixed, _ = _levels(fixed)
    chi2_plain, _ = _levels(plain)
    assert chi2_shifted > 10 * max(chi2_plain, 1.0)
    assert chi2_fixed < 1.0 and chi2_fixed <= chi2_plain + 1e-9


def test_the_tess_mean_only_moves_by_a_constant(pair):
    """What per-mode offsets do to the mean delays: one constant (the instrument's zero point takes it)."""
    (_, plain, _), (_, shifted, _) = pair
    tess = lambda d: d[(d["instrument"] == "tess") & (d["mode"] == "mean")].set_index("segment_start")["tau"]  # noqa: E731
    diff = (tess(shifted) - tess(plain)).to_numpy()
    # the modes' offsets differ by tens of seconds; their weighted mean moves every TESS segment alike
    assert np.std(diff) < 0.5, (np.median(diff), np.std(diff))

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
