"""Two pulsators (PB2): mode assignment, joint fit of both stars, KIC 10080943 (paper Table 4).

* synthetic per-mode delays (eq 12 series, phasemod.simulate.delays) of two
  stars in antiphase, scaled by the mass ratio;
* the simulator's PB2 of paper Fig pb2 (P = 100 d, e = 0.8, m1/m2 = 0.9)
  from its light curve, through the survey's time delays;
* KIC 10080943 (PB2-SB2) with both components' RVs against paper Table 4.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from phasemod import orbit
from phasemod.config import defaults
from phasemod.fitting import pb2
from phasemod.io import read_lightcurve
from phasemod.io.rv import read_rv
from phasemod.seeding import target_rng
from phasemod.simulate.delays import delay_curve
from phasemod.simulate.lightcurve import simulate_star
from phasemod.survey import stages
from phasemod.timedelays.hound import star_time_delays

#: the survey's primary mass [Msun] (config schema default)
M1 = defaults()["m1"]

DATA = Path(__file__).resolve().parents[2] / "data" / "examples"
FAST = dict(n_chains=4, n_steps=1000, n_burn=1000, max_steps=4000, ess_target=200)


def within(summary, name, truth, n_sigma, rel=0.0):
    err = summary[name + "_err_minus"] if summary[name] > truth else summary[name + "_err_plus"]
    return abs(summary[name] - truth) <= max(n_sigma * err, rel * abs(truth))


def per_mode_table(porb=100.0, asini=150.0, q=1 / 0.9, e=0.8, varpi=1.0, phi_p=0.2, sigmas=(20, 30, 60, 25, 40),
                   stars=(1, 1, 1, 2, 2), dt=10.0):
    """Per-mode delays: star 2's modes have a2 = a1 / q and varpi + pi; each mode its own noise and zero point."""
    parts = []
    for k, (sig, star) in enumerate(zip(sigmas, stars)):
        a, w = (asini, varpi) if star == 1 else (orbit.secondary_asini(asini, q), orbit.secondary_varpi(varpi))
        t, _ = delay_curve(porb, a, e, w, phi_p, dt=dt, sigma=sig, seed=k, name=f"mode{k}")
        t["tau"] += 17.0 * k  # arbitrary phase zero point of each mode
        parts.append(t.assign(mode=str(k)))
    table = pd.concat(parts, ignore_index=True)
    table.attrs.update(parts[0].attrs)
    return table


def test_modes_are_assigned_to_the_right_star():
    table = per_mode_table()
    # a pure-noise mode (from a third star, or unresolved) must stay unassigned
    noise = table[table["mode"] == "0"].assign(mode="9", tau=np.random.default_rng(0).normal(0, 50, 150)[:150],
                                               tau_err=50.0)
    table = pd.concat([table, noise], ignore_index=True)
    table.attrs.update(segment_length=10.0, t_ref=table["time"].mean())
    a = pb2.assign_modes(table, primary_mode="0")
    assert dict(zip(a["mode"], a["star"])) == {"0": 1, "1": 1, "2": 1, "3": 2, "4": 2, "9": 0}
    assert a.attrs["porb"] == pytest.approx(100.0, rel=0.02)
    # beta of star 2 = -a2 / a1 = -0.9; the ratio is a2 / a1 = 1 / q
    assert a.attrs["ratio"] == pytest.approx(0.9, abs=0.03)
    assert np.all(np.abs(a.loc[a["star"] == 2, "beta"] + 0.9) < 4 * a.loc[a["star"] == 2, "beta_err"])
    # the other primary flips the labels, not the physics
    b = pb2.assign_modes(table, primary_mode="3")
    assert dict(zip(b["mode"], b["star"]))["0"] == 2 and b.attrs["ratio"] == pytest.approx(1 / 0.9, abs=0.04)


def test_group_delays_average_one_star():
    table = per_mode_table(sigmas=(20, 20, 20, 20, 20))
    a = pb2.assign_modes(table, primary_mode="0")
    g1 = pb2.group_delays(table, a, 1)
    assert len(g1) == 150 and g1["tau_err"].iloc[0] == pytest.approx(20 / np.sqrt(3))
    assert g1.attrs["modes"] == ["0", "1", "2"]
    with pytest.raises(pb2.PB2Error, match="star 2"):
        pb2.group_delays(table, a.assign(star=1), 2)
    with pytest.raises(pb2.PB2Error, match="at least 2 modes"):
        pb2.assign_modes(table[table["mode"] == "0"])


def test_pb2_joint_fit_gives_the_mass_ratio():
    # paper Fig pb2: P = 100 d, e = 0.8, m1 / m2 = 0.9 (q = m2 / m1 = 1.11; a2 = 0.9 a1).  5-d segments:
    # with 10-d ones periastron falls between segments and the e-asini tail needs far longer chains
    table = per_mode_table(dt=5.0)
    res, a = pb2.fit_pb2(table, primary_mode="0", target="pb2", **dict(FAST, n_burn=3000, max_steps=6000), m1=M1)
    s = res.summary
    assert res.converged, res.message
    truth = {"porb": 100.0, "asini": 150.0, "asini2": 135.0, "e": 0.8, "varpi": 1.0, "q": 1 / 0.9,
             "varpi2": 1.0 + np.pi}
    for name, value in truth.items():
        assert within(s, name, value, 3.0), (name, s[name], s[name + "_err_minus"])
    assert s["mass_function2"] == pytest.approx(float(orbit.mass_function(100.0, s["asini2"])), rel=1e-2)
    row = res.row()
    assert row["pulsators"] == 2 and row["n_segments2"] == 300 and not row["used_rv"]


# --------------------------------------------------------------------------
# Orbits as long as the data and very eccentric (hare_0266, kepsim00826)
# --------------------------------------------------------------------------
def _long_pb2_systems(n=6):
    """P 1000-2000 d on 1500 d of data, e 0.7-0.9, a1 80-250 s, q 0.6-1: the systems whose PB2 fits failed."""
    rng = target_rng(0, "pb2-long", "truths")
    out = []
    for k in range(n):
        out.append(dict(porb=float(rng.uniform(1000, 2000)), e=float(rng.uniform(0.7, 0.9)),
                        varpi=float(rng.uniform(0, 2 * np.pi)), phi_p=float(rng.uniform()),
                        asini=float(rng.uniform(80, 250)), q=1 / float(rng.uniform(0.6, 1.0))))
    return out


@pytest.mark.parametrize("k", range(6))
def test_long_eccentric_pb2_starts_inside_the_prior(k):
    """Before: 7 of 8 such fits raised "starting point(s) have zero probability" (the period came from one
    mode's peak in [2.5 dt, T/2], was clamped to 0.8-1.25 x that, and the joint least squares left ln P
    unbounded).  Now: the sign-blind period search, the normal prior range and bounded least squares."""
    truth = _long_pb2_systems()[k]
    table = per_mode_table(**truth)
    res, a = pb2.fit_pb2(table, primary_mode="0", target=f"pb2-long-{k}", m1=M1, n_chains=4, n_steps=300,
                         n_burn=300, max_steps=300)
    assert dict(zip(a["mode"], a["star"])) == {"0": 1, "1": 1, "2": 1, "3": 2, "4": 2}
    lo, hi = res.settings["porb_range"]
    assert lo <= 20.0 and hi == pytest.approx(4 * res.data.span, rel=1e-9) and hi > 4 * 1480
    s = res.summary
    # a short run, so generous: the orbit is the injected one, not an alias
    assert s["porb"] == pytest.approx(truth["porb"], rel=0.3)
    assert s["e"] == pytest.approx(truth["e"], abs=0.15)
    assert s["asini2"] / s["asini"] == pytest.approx(1 / truth["q"], rel=0.2)


@pytest.mark.parametrize("porb, e, lo, hi", [(400.0, 0.8, 392.0, 408.0), (1500.0, 0.8, 900.0, 2200.0),
                                             (3000.0, 0.5, 1000.0, 6000.0)])
def test_sign_blind_period_of_all_modes(porb, e, lo, hi):
    """Star 2's modes carry the orbit upside down; the summed S/N^2 spectra find it at any period the prior
    allows (up to 4 x the span), where one mode's peak was limited to half the span (750 d here).  Half an
    orbit (3000 d on 1500 d) peaks near the span: a start for the least squares, no more."""
    table = per_mode_table(porb=porb, asini=150.0, e=e, sigmas=(40, 60, 80, 30, 30))
    per = {m: g for m, g in table.groupby("mode")}
    got = pb2.sign_blind_period(per, float(table["time"].mean()))
    assert lo <= got <= hi


@pytest.mark.slow
def test_simulated_pb2_from_its_light_curve():
    """The simulator's Fig pb2 system end to end: light curve -> per-mode delays -> assignment -> fitting."""
    spec = dict(porb=100.0, asini=150.0, e=0.8, varpi=1.0, phi_p=0.2, pulsators=2, q=1 / 0.9, n_modes=3,
                n_modes2=3, noise_mmag=0.5, spectrum="radial3", n_rv=10, n_rv2=10, rv_err=0.5, gamma=5.0)
    lc, truth = simulate_star(spec, seed=1, target="pb2")
    modes, delays, _ = star_time_delays(lc["time"], lc["flux"], {"frequencies": {"max_modes": 6}})
    res, a = pb2.fit_pb2(delays, rv1=truth["rv1"], rv2=truth["rv2"], target="pb2", **FAST, m1=M1)
    # every mode assigned, to the star that carries it in the simulation
    injected = truth["modes"]
    for m, star in zip(a["mode"], a["star"]):
        nu = modes["frequency"].iloc[int(m)]
        k = int(np.argmin(np.abs(injected["nu"] - nu)))
        assert star == injected["star"].iloc[k], (m, nu, star)
    s = res.summary
    for name, value in {"porb": 100.0, "asini": 150.0, "asini2": truth["asini2"], "e": 0.8, "varpi": 1.0,
                        "q": 1 / 0.9, "gamma": 5.0}.items():
        assert within(s, name, value, 3.0, rel=0.01), (name, s[name], s[name + "_err_minus"])


# --------------------------------------------------------------------------
# KIC 10080943 (paper Table 4)
# --------------------------------------------------------------------------
#: paper Table 4, PM + RV: value, error.  The paper's a1 is the star of the RV file "b" here:
#: its a1 sin i / c = 43.22 s is the smaller orbit, while varpi = 6.0187 rad is component a's
#: (the b-star's is varpi + pi); we report star 1 = component a, so a1 <-> a2 and q -> 1/q.
TABLE4 = {"porb": (15.33619, 0.00004), "asini": (45.02, 0.02), "asini2": (43.22, 0.02), "e": (0.4539, 0.0003),
          "varpi": (6.0187, 0.0009), "q": (1 / 0.960, 0.001 / 0.960**2)}


@pytest.fixture(scope="module")
def kic10080943():
    lc_path = DATA / "kic10080943_lc.txt.xz"
    lc = read_lightcurve(lc_path)
    # blind, as in the survey: 10-d segments first; the 15.3-d orbit is found in short segments from the
    # sign-blind combination of the modes (the weighted mean of two pulsators in antiphase cancels)
    modes, delays, info = star_time_delays(lc["time"], lc["flux"], {"frequencies": {"max_modes": 9}})
    assert info["period_estimate"] == pytest.approx(15.336, rel=2e-3)
    assert info["segment_length"] < 0.3 * 15.336  # short segments: 1/eta > 3
    rva, rvb = read_rv(DATA / "kic10080943a_JDrv.txt"), read_rv(DATA / "kic10080943b_JDrv.txt")
    return modes, delays, rva, rvb


def test_kic10080943_pm_rv_reproduces_table4(kic10080943):
    modes, delays, rva, rvb = kic10080943
    amps = dict(enumerate(modes.loc[modes["use"], "amplitude"]))
    amps = {str(i): a for i, a in amps.items()}  # delays label mode j = the j-th used mode
    res, a = pb2.fit_pb2(delays, rv1=rva, rv2=rvb, amplitudes=amps, target="KIC 10080943", **FAST, m1=M1)
    freq = delays.groupby("mode")["frequency"].first().to_dict()
    star_of = {round(freq[m], 2): s for m, s in zip(a["mode"], a["star"])}
    # modes the paper uses (13.95, 15.68, 12.89, 14.20, 19.64 c/d): the strong ones assigned, in antiphase
    assert star_of[13.95] != 0 and star_of[15.68] != 0 and star_of[12.89] != 0
    assert star_of[13.95] != star_of[15.68] and star_of[15.68] == star_of[12.89]
    assert star_of[13.95] == 1  # 13.95 c/d pulsates in component a (it follows the a RVs)
    s = res.summary
    for name, (value, err) in TABLE4.items():
        assert within(s, name, value, 3.0 * np.hypot(1, err / s[name + "_err_plus"]), rel=0.01), \
            (name, s[name], value)
    # t_p is the paper's 55782.242 +- 0.018 forwarded by whole periods
    n = np.round((s["t_p"] - 55782.242) / s["porb"])
    assert abs(s["t_p"] - n * s["porb"] - 55782.242) < 3 * np.hypot(0.018, s["t_p_err_plus"] + abs(n) * 4e-5)
    assert res.row()["pulsators"] == 2 and res.row()["used_rv"]


def test_failed_automatic_pb2_fit_falls_back_to_one_star(monkeypatch):
    """In a survey a wrong automatic mode split (a noisy mode in antiphase) must not cost the binary its
    orbit: if the PB2 fit fails, the stage fits one star and says so in ``fit_message``."""
    table = per_mode_table(porb=100.0, asini=150.0, e=0.3)
    table.attrs.update(segment_length=10.0, t_ref=table["time"].mean())
    mean = table.groupby("time", as_index=False).agg(segment_start=("segment_start", "first"),
                                                     segment_end=("segment_end", "first"), tau=("tau", "mean"),
                                                     tau_err=("tau_err", "mean"))
    delays = pd.concat([table, mean.assign(mode="mean")], ignore_index=True).assign(target="x")

    def broken(*args, **kwargs):
        raise ValueError("sample: starting point(s) [0, 1, 2, 3] have zero probability")

    monkeypatch.setattr(pb2, "fit_pb2", broken)
    status = pd.DataFrame({"target": ["x"], "status": ["binary"], "stage": ["detect"], "reason": [""],
                           "seconds": [0.0]})
    config = {"seed": 1, "m1": 1.8, "fit": dict(FAST, jitter=True, pb2="auto")}
    cands, st = stages.fit_batch(delays, pd.DataFrame({"target": ["x"], "snr": [30.0]}), status, config)
    assert st["status"].iloc[0] == "binary", st["reason"].iloc[0]
    row = cands.iloc[0]
    assert row["pulsators"] == 1 and "automatic PB2 split not fitted" in row["fit_message"]
    assert abs(row["porb"] - 100.0) < 5 * row["porb_err_plus"] + 1.0
    # forcing a PB2 (pulsators = 2 in the targets table) still reports the failure
    _, st2 = stages.fit_batch(delays, pd.DataFrame({"target": ["x"], "snr": [30.0]}), status, config,
                              pulsators={"x": 2})
    assert st2["status"].iloc[0] == "failed" and "zero probability" in st2["reason"].iloc[0]
