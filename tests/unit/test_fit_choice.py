"""The fit-choice policy (phasemod.fitting.choose.fit_target, paper Sect 4): PB1 or PB2, with or without RVs.

The policy is tested on its decisions, not on the fits: the three fits it can
call (``fit_orbit``, ``fit_joint``, ``pb2.fit_pb2``) are replaced by spies that
record which one ran and with which options.  The mode split itself is real
(:func:`phasemod.fitting.pb2.assign_modes` on simulated per-mode delays).
"""

import numpy as np
import pandas as pd
import pytest

from phasemod import orbit
from phasemod.config import defaults
from phasemod.fitting import choose, pb2
from phasemod.simulate.delays import delay_curve

M1 = defaults()["m1"]
SETTINGS = defaults()["fit"]


def per_mode_delays(stars=(1, 1, 2), porb=100.0, asini=150.0, e=0.3, varpi=1.0, phi_p=0.2, q=1.1):
    """Per-mode delays (``mode`` "0", "1", ...) of the given stars plus their ``mean`` rows.

    Star 2's modes have a2 sin i = a1 sin i / q and varpi + pi (antiphase).
    """
    parts = []
    for k, star in enumerate(stars):
        a, w = (asini, varpi) if star == 1 else (orbit.secondary_asini(asini, q), orbit.secondary_varpi(varpi))
        t, _ = delay_curve(porb, a, e, w, phi_p, dt=10.0, sigma=15.0, seed=k, name=f"mode{k}")
        parts.append(t.assign(mode=str(k), tau=t["tau"] + 11.0 * k))
    table = pd.concat(parts, ignore_index=True)
    mean = table.groupby("time", as_index=False).agg(segment_start=("segment_start", "first"),
                                                     segment_end=("segment_end", "first"), tau=("tau", "mean"),
                                                     tau_err=("tau_err", "mean"))
    out = pd.concat([table, mean.assign(mode="mean")], ignore_index=True)
    out.attrs.update(parts[0].attrs)
    return out


def rvs():
    return pd.DataFrame({"time": [55000.0, 55010.0, 55033.0, 55071.0], "rv": [1.0, -2.0, 3.0, 0.5],
                         "rv_err": [0.3, 0.3, 0.3, 0.3]})


@pytest.fixture
def spies(monkeypatch):
    """Replace the three fits by recorders; each returns a marker instead of a result."""
    calls = []

    def spy(kind):
        def fit(delays, **kwargs):
            calls.append((kind, kwargs))
            if kind == "pb2":
                return kind, pd.DataFrame({"mode": ["0"], "star": [1]})
            return kind
        return fit

    monkeypatch.setattr(choose, "fit_orbit", spy("orbit"))
    monkeypatch.setattr(choose, "fit_joint", spy("joint"))
    monkeypatch.setattr(pb2, "fit_pb2", spy("pb2"))
    return calls


def choose_fit(delays, settings=None, **kwargs):
    return choose.fit_target(delays, dict(SETTINGS, **(settings or {})), seed=3, target="t", m1=M1, **kwargs)


# --------------------------------------------------------------------------
# Which fit
# --------------------------------------------------------------------------
def test_pb2_setting_decides_when_the_table_is_silent():
    assert choose.pb2_wanted("auto") is None
    assert choose.pb2_wanted(True) is True and choose.pb2_wanted(False) is False
    # the targets table's pulsators overrides the setting; NaN (not given) does not
    assert choose.pb2_wanted(False, 2) is True and choose.pb2_wanted(True, 1) is False
    assert choose.pb2_wanted("auto", np.nan) is None


def test_mean_delays_of_one_star_get_the_delays_only_fit(spies):
    delays = per_mode_delays(stars=(1,))
    choice = choose_fit(delays[delays["mode"] == "mean"])
    assert [c[0] for c in spies] == ["orbit"] and choice.result == "orbit" and choice.note == ""
    assert choice.assignment is None


def test_auto_finds_two_pulsators_in_antiphase(spies):
    choice = choose_fit(per_mode_delays(stars=(1, 1, 2)))
    assert [c[0] for c in spies] == ["pb2"] and choice.result == "pb2"
    assert choice.assignment is not None and choice.note == ""


def test_auto_keeps_one_star_when_the_modes_move_together(spies):
    choice = choose_fit(per_mode_delays(stars=(1, 1, 1)))
    assert [c[0] for c in spies] == ["orbit"] and choice.note == ""


def test_pulsators_1_or_pb2_false_never_splits(spies):
    delays = per_mode_delays(stars=(1, 1, 2))
    choose_fit(delays, pulsators=1)
    choose_fit(delays, settings={"pb2": False})
    assert [c[0] for c in spies] == ["orbit", "orbit"]


def test_pulsators_2_forces_pb2_and_raises_when_the_delays_show_one_star(spies):
    choose_fit(per_mode_delays(stars=(1, 1, 2)), settings={"pb2": False}, pulsators=2)
    assert [c[0] for c in spies] == ["pb2"]
    with pytest.raises(pb2.PB2Error, match="only one star"):
        choose_fit(per_mode_delays(stars=(1, 1, 1)), pulsators=2)
    assert len(spies) == 1  # no one-star fit in its place


def test_failed_automatic_pb2_falls_back_to_one_star_with_a_note(monkeypatch, spies):
    def broken(delays, **kwargs):
        raise ValueError("no start")

    monkeypatch.setattr(pb2, "fit_pb2", broken)
    choice = choose_fit(per_mode_delays(stars=(1, 1, 2)))
    assert [c[0] for c in spies] == ["orbit"]
    assert "automatic PB2 split not fitted (ValueError: no start); one star fitted" == choice.note
    # ... with RVs the one-star fit is the joint one
    choice = choose_fit(per_mode_delays(stars=(1, 1, 2)), rv1=rvs())
    assert spies[-1][0] == "joint" and choice.note.startswith("automatic PB2")
    # a PB2 that was asked for raises instead
    with pytest.raises(ValueError, match="no start"):
        choose_fit(per_mode_delays(stars=(1, 1, 2)), pulsators=2)


def test_rvs_switch_on_the_joint_fit(spies):
    delays = per_mode_delays(stars=(1,))
    mean = delays[delays["mode"] == "mean"]
    choose_fit(mean, rv1=rvs())
    choose_fit(mean, rv2=rvs())
    assert [c[0] for c in spies] == ["joint", "joint"]
    assert spies[0][1]["rv1"] is not None and spies[1][1]["rv2"] is not None
    assert spies[0][1]["rv_jitter"] is SETTINGS["rv_jitter"]


# --------------------------------------------------------------------------
# Every run setting reaches every kind of fit
# --------------------------------------------------------------------------
def test_every_run_setting_reaches_every_fit(spies):
    settings = {"max_period_factor": 2.5, "n_bins": 30, "rhat_target": 1.02, "ess_target": 123, "n_steps": 777,
                "jitter": False, "gradient": False}
    delays = per_mode_delays(stars=(1, 1, 2))
    choose_fit(delays, settings=settings)  # PB2
    choose_fit(delays[delays["mode"] == "mean"], settings=settings)  # one star
    choose_fit(delays[delays["mode"] == "mean"], settings=settings, rv1=rvs())  # one star + RVs
    assert [c[0] for c in spies] == ["pb2", "orbit", "joint"]
    for kind, kwargs in spies:
        for key, value in settings.items():
            assert kwargs[key] == value, (kind, key)
        assert kwargs["m1"] == M1 and kwargs["seed"] == 3 and kwargs["target"] == "t"
        # the settings that choose the fit are not passed on to it
        assert not set(choose.FIT_SETTINGS) - {"rv_jitter"} & set(kwargs)
