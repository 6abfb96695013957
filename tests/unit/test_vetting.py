"""Vetting figures (issue 14 item 5): one figure per target that shows what the detection saw.

The figure of a simulated binary is read back from its artists: the modes used
for the delays are marked at their frequencies, the threshold is drawn at
snr_threshold x noise, the periodogram is the detection's own search and its
peak is at the detected period; a sign-blind detection gets the sign-blind
panel; the detect stage draws one per candidate (and a sample of the rest, or
all, or none: config ``figures``), and a figure that fails is a note in the
detection row, never a lost target.
"""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from phasemod import detection, orbit, timedelays
from phasemod.config import settings
from phasemod.detection.signblind import sign_blind_spectrum
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.simulate import simulate_star
from phasemod.survey import plots, stages
from phasemod.timedelays.hound import star_time_delays

QUARTERS = tuple(range(1, 9))  # two years: the hound is fast and the orbit has 12 cycles
PORB = 60.0


def hound(spec, name):
    lc, _ = simulate_star({"l_max": 1, "quarters": QUARTERS, **spec}, seed=3, target=name)
    cfg = settings({})
    f = cfg["filter"]
    flux = highpass_lightcurve(lc["time"].to_numpy(), lc["flux"].to_numpy(), f["cutoff"], f["width"], f["n_protect"])
    modes, delays, _ = star_time_delays(lc["time"], lc["flux"])
    row = detection.classify(delays, cfg["detect"], target=name, seed=3)
    return {"time": lc["time"].to_numpy(), "flux": flux, "modes": modes, "delays": delays, "row": row}


@pytest.fixture(scope="module")
def binary():
    star = hound({"porb": PORB, "asini": 40.0, "e": 0.1, "n_modes": 6}, "vet_binary")
    assert star["row"]["status"] == "binary" and star["row"]["detection_method"] == "coherent"
    return star


@pytest.fixture(scope="module")
def single():
    star = hound({"porb": None, "n_modes": 6}, "vet_single")
    assert star["row"]["status"] == "not_detected"
    return star


def artist(fig, gid):
    found = fig.findobj(lambda a: a.get_gid() == gid)
    assert len(found) == 1, f"{len(found)} artists with gid {gid!r}"
    return found[0]


def axes(fig):
    return {ax.get_gid().removeprefix("ax:") for ax in fig.axes}


def figure(star, **kw):
    return plots.vetting_figure(star["modes"], star["time"], star["flux"], star["delays"], star["row"], **kw)


def test_the_binary_figure_marks_the_used_modes_the_threshold_and_the_peak(binary, tmp_path):
    path = tmp_path / "vet_binary_vetting.png"
    fig = figure(binary, path=path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20_000
    assert axes(fig) == {"spectrum", "zoom", "delays", "periodogram"}
    # (a) the used modes at the frequencies whose delays were measured
    measured = np.sort(binary["delays"].loc[binary["delays"]["mode"] != "mean", "frequency"].unique())
    np.testing.assert_allclose(np.sort(artist(fig, "modes_used").get_xdata()), measured, rtol=0, atol=1e-9)
    assert measured.size == int(binary["modes"]["use"].sum()) == 6
    # the orbit's sidelobes are recognised as such: at nu +- 1/P of a used mode
    side = np.asarray(artist(fig, "modes_sidelobe").get_xdata())
    assert side.size >= 2
    offsets = np.abs(side[:, None] - measured[None, :]).min(axis=1)
    assert np.all(np.abs(offsets * PORB - np.rint(offsets * PORB)) < 0.05) and np.all(np.rint(offsets * PORB) >= 1)
    # (b) every mode's curve, the mean and the detection's sinusoid
    for label in binary["delays"]["mode"].unique():
        if label != "mean":
            artist(fig, f"mode_delays:{label}")
    mean = binary["delays"][binary["delays"]["mode"] == "mean"].sort_values("time")
    np.testing.assert_allclose(artist(fig, "mean_delays").get_ydata(), mean["tau"])
    bars = np.array([seg[:, 1] for seg in artist(fig, "mean_delay_errors").get_segments()])
    np.testing.assert_allclose(0.5 * (bars[:, 1] - bars[:, 0]), mean["tau_err"])
    model = artist(fig, "peak_sinusoid")
    assert f"P = {1 / binary['row']['peak_frequency']:.4g} d" in model.get_label()
    # (c) threshold at snr_threshold x noise, the peak at the detected period, the FAP written on it
    row = binary["row"]
    np.testing.assert_allclose(artist(fig, "threshold").get_ydata(), row["snr_threshold"] * row["noise"], rtol=1e-12)
    np.testing.assert_allclose(artist(fig, "noise").get_ydata(), row["noise"], rtol=1e-12)
    peak = artist(fig, "peak")
    assert 1 / peak.get_xdata()[0] == pytest.approx(row["peak_period"], rel=1e-12)
    assert row["peak_period"] == pytest.approx(PORB, rel=0.01)
    assert peak.get_ydata()[0] == pytest.approx(row["peak_amplitude"], rel=0.02)
    # the periodogram is the detection's search: its maximum is the row's peak
    spec = artist(fig, "td_spectrum")
    f, a = spec.get_xdata(), spec.get_ydata()
    assert a.max() == pytest.approx(row["peak_amplitude"], rel=1e-9)
    assert 1 / f[np.argmax(a)] == pytest.approx(PORB, rel=0.01)
    assert f"FAP = {row['fap']:.2g}" in artist(fig, "fap_text").get_text()
    assert "sign_blind" not in axes(fig)


def test_a_non_detection_draws_its_highest_peak_dotted_and_no_sidelobes(single):
    fig = figure(single)
    row = single["row"]
    model = artist(fig, "peak_sinusoid")
    assert model.get_linestyle() == ":" and "not significant" in model.get_label()
    assert artist(fig, "threshold").get_ydata()[0] > artist(fig, "peak").get_ydata()[0]
    assert not fig.findobj(lambda a: a.get_gid() == "expected_sidelobes")
    assert f"S/N = {row['snr']:.2f}" in artist(fig, "fap_text").get_text()


def sign_blind_star(single):
    """Two equal pulsators: alternate modes in antiphase with balanced errors; the mean is flat."""
    rng = np.random.default_rng(21)
    d = single["delays"]
    t = np.sort(d.loc[d["mode"] == "mean", "time"].to_numpy())
    curve = orbit.time_delay_series(t, segment_length=10.0, porb=PORB, asini=15.0, e=0.1, varpi=1.0, tp=t[0] + 7.0)
    used = single["modes"].loc[single["modes"]["use"], "frequency"].to_numpy()
    sig = np.repeat([4.0, 7.0, 12.0], 2)
    err = sig[:, None] * np.ones(t.size)
    tau = err * rng.standard_normal(err.shape) + np.where(np.arange(6) % 2 == 0, 1.0, -1.0)[:, None] * curve
    mean, mean_err = timedelays.weighted_mean_delay(tau, err, axis=0)
    frames = [pd.DataFrame({"mode": str(j), "frequency": used[j], "time": t, "tau": tau[j], "tau_err": err[j]})
              for j in range(6)]
    frames.append(pd.DataFrame({"mode": "mean", "frequency": np.nan, "time": t, "tau": mean, "tau_err": mean_err}))
    delays = pd.concat(frames, ignore_index=True)
    delays.attrs["segment_length"] = 10.0
    return delays


def test_a_sign_blind_detection_gets_the_sign_blind_panel(single):
    delays = sign_blind_star(single)
    cfg = settings({})["detect"]
    row = detection.classify(delays, cfg, target="pb2")
    assert row["detection_method"] == "sign_blind", row["reason"]
    fig = plots.vetting_figure(single["modes"], single["time"], single["flux"], delays, row)
    assert axes(fig) == {"spectrum", "zoom", "delays", "periodogram", "sign_blind"}
    # the panel's statistic is the search's: its maximum is the row's power, at its period
    s = artist(fig, "sign_blind")
    f, power = s.get_xdata(), s.get_ydata()
    assert np.nanmax(power) == pytest.approx(row["sign_blind_power"], rel=1e-9)
    assert 1 / f[np.nanargmax(power)] == pytest.approx(row["sign_blind_period"], rel=1e-9)
    assert 1 / artist(fig, "sign_blind_peak").get_xdata()[0] == pytest.approx(row["sign_blind_period"])
    assert artist(fig, "sign_blind_mean").get_ydata()[0] == 6
    # the threshold is where the FAP of the search reaches detect.sign_blind_fap
    s_thr = artist(fig, "sign_blind_threshold").get_ydata()[0]
    _, _, n, bandwidth = sign_blind_spectrum(detection.mode_curves(delays), 10.0, cfg)
    fap = -np.expm1(bandwidth * np.sqrt(s_thr) * np.log1p(-stats.gamma.sf(s_thr, n)))
    assert fap == pytest.approx(cfg["sign_blind_fap"], rel=1e-6)
    assert row["sign_blind_power"] > s_thr
    # each mode's own sinusoid shows the two signs the mean cancels
    amps = []
    for j in range(6):
        y = artist(fig, f"mode_fit:{j}").get_ydata()
        amps.append(np.corrcoef(y, artist(fig, "mode_fit:0").get_ydata())[0, 1])
    assert np.all(np.sign(amps) == np.where(np.arange(6) % 2 == 0, 1, -1))
    assert f"sign-blind FAP = {row['sign_blind_fap']:.2g}" in artist(fig, "sign_blind_text").get_text()


# --------------------------------------------------------------------------
# The detect stage's vetting figures
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def batch(binary, single):
    stars = {"vet_binary": binary, "vet_single": single}
    cat = lambda key: pd.concat([s[key].assign(target=t) for t, s in stars.items()], ignore_index=True)
    lcs = pd.concat([pd.DataFrame({"target": t, "time": s["time"], "flux": s["flux"]}) for t, s in stars.items()],
                    ignore_index=True)
    dets = pd.DataFrame([s["row"] for s in stars.values()])
    return dets, cat("delays"), cat("modes"), lcs


@pytest.mark.parametrize("vetting, sample, drawn", [
    ("candidates", 0, {"vet_binary"}),
    ("candidates", 1, {"vet_binary", "vet_single"}),
    ("all", 0, {"vet_binary", "vet_single"}),
    ("none", 1, set()),
])
def test_the_detect_stage_draws_the_chosen_targets(batch, tmp_path, vetting, sample, drawn):
    dets, delays, modes, lcs = batch
    out = tmp_path / "vetting" / "0000"
    config = {"figures": {"vetting": vetting, "vetting_sample": sample}}
    rows, status = stages.vetting_batch(dets, delays, modes, lcs, config, out)
    assert out.is_dir()
    assert {p.name for p in out.iterdir()} == {f"{t}_vetting.png" for t in drawn}
    assert set(status["target"]) == drawn and (status["status"] == "ok").all()
    assert (status["stage"] == "vetting").all() and (status["seconds"] > 0).all()
    assert list(rows["target"]) == list(dets["target"]) and (rows["figure_note"] == "").all()
    pd.testing.assert_frame_equal(rows.drop(columns="figure_note"), dets)


def test_the_default_is_every_candidate_and_one_other_per_batch():
    assert settings({})["figures"] == {"vetting": "candidates", "vetting_sample": 1,
                                       "limits": "candidates", "limits_sample": 1}
    dets = pd.DataFrame({"target": list("abcde"),
                         "status": ["unsuitable", "not_detected", "binary", "long_period_candidate", "not_detected"]})
    assert stages.vetting_targets(dets, {}) == ["b", "c", "d"]
    assert stages.vetting_targets(dets, {"figures": {"vetting_sample": 0}}) == ["c", "d"]
    assert stages.vetting_targets(dets, {"figures": {"vetting_sample": 3}}) == list("abcde")


def test_a_figure_that_fails_is_a_note_and_never_a_lost_target(batch, tmp_path, monkeypatch):
    dets, delays, modes, lcs = batch
    out = tmp_path / "vetting"

    def broken(*args, **kwargs):
        raise FloatingPointError("cannot draw this")

    monkeypatch.setattr(plots, "vetting_figure", broken)
    rows, status = stages.vetting_batch(dets, delays, modes, lcs, {"figures": {"vetting": "all"}}, out)
    assert list(rows["target"]) == list(dets["target"])
    assert rows["figure_note"].str.contains("vetting figure not written .FloatingPointError: cannot draw this").all()
    assert (status["status"] == "failed").all() and status["reason"].str.contains("cannot draw this").all()
    assert not list(out.iterdir())  # no half-written file under any name
    pd.testing.assert_frame_equal(rows.drop(columns="figure_note"), dets)


def test_an_unwritable_folder_or_a_missing_light_curve_is_a_note(batch, tmp_path):
    dets, delays, modes, lcs = batch
    blocked = tmp_path / "a_file"
    blocked.write_text("not a folder")
    rows, status = stages.vetting_batch(dets, delays, modes, lcs, {}, blocked / "vetting")
    note = rows.set_index("target")["figure_note"]
    assert note["vet_binary"].startswith("vetting figure not written") and (status["status"] == "failed").all()
    rows, status = stages.vetting_batch(dets, delays, modes, lcs[lcs["target"] != "vet_binary"], {}, tmp_path / "v")
    note = rows.set_index("target")["figure_note"]
    assert note["vet_binary"].startswith("vetting figure not written") and note["vet_single"] == ""
    assert (tmp_path / "v" / "vet_single_vetting.png").exists()


def test_a_curvature_candidate_draws_its_polynomial(single):
    # an orbit much longer than the data: the same parabola in every mode
    d = single["delays"].copy()
    x = (d["time"] - d["time"].mean()) / (0.5 * np.ptp(d["time"]))
    # below the S/N threshold (here 6) as a peak, significant as curvature, also against this star's
    # own orbit-free curves (their mean F is ~2: 6 s was enough against white noise alone)
    d["tau"] = d["tau"] + 9.0 * x**3
    row = detection.classify(d, settings({"detect": {"snr_threshold": 6.0}})["detect"], target="long")
    assert row["status"] == "long_period_candidate" and row["detection_method"] == "curvature", row["reason"]
    fig = plots.vetting_figure(single["modes"], single["time"], single["flux"], d, row)
    model = artist(fig, "curvature_fit")
    mean = d[d["mode"] == "mean"].sort_values("time")
    # the weighted least-squares polynomial of the search's degree, which follows the injected cubic
    degree = settings({})["detect"]["curvature_degree"]
    coef = np.polyfit(mean["time"] - mean["time"].mean(), mean["tau"], degree, w=1 / mean["tau_err"])
    xm = model.get_xdata()
    np.testing.assert_allclose(model.get_ydata(), np.polyval(coef, xm - mean["time"].mean()), atol=1e-6)
    cubic = ((xm - d["time"].mean()) / (0.5 * np.ptp(d["time"]))) ** 3
    assert np.corrcoef(model.get_ydata(), cubic)[0, 1] > 0.9
    assert not fig.findobj(lambda a: a.get_gid() in ("peak_sinusoid", "expected_sidelobes"))


def test_an_unchecked_id_writes_nothing_outside_the_folder(batch, tmp_path):
    dets, delays, modes, lcs = batch
    rename = {"vet_binary": "../escape"}
    rows, status = stages.vetting_batch(dets.replace({"target": rename}), delays.replace({"target": rename}),
                                        modes.replace({"target": rename}), lcs.replace({"target": rename}),
                                        {"figures": {"vetting_sample": 0}}, tmp_path / "vetting" / "0000")
    assert "invalid target id" in rows.set_index("target").loc["../escape", "figure_note"]
    assert status["status"].tolist() == ["failed"] and not list(tmp_path.rglob("*.png"))


def test_limit_figures_go_to_the_candidates_and_the_same_sampled_target(tmp_path):
    """Issue 18: limit and completeness figures per candidate and a sample of the rest; all on request."""
    dets = pd.DataFrame({"target": list("abcde"),
                         "status": ["unsuitable", "not_detected", "binary", "long_period_candidate", "not_detected"]})
    assert stages.limits_targets(dets, {}) == stages.vetting_targets(dets, {}) == ["b", "c", "d"]
    assert stages.limits_targets(dets, {"figures": {"limits": "none"}}) == []
    assert stages.limits_targets(dets, {"figures": {"limits": "all"}}) == list("abcde")
    assert stages.limits_targets(dets, {"figures": {"limits_sample": 0, "vetting_sample": 3}}) == ["c", "d"]
    porb = [10.0, 100.0, 1000.0]
    with_limits = list("bcde")  # the unsuitable target has no limits
    limits = pd.DataFrame({"target": np.repeat(with_limits, 3), "porb": porb * 4, "asini_limit": [1.0, 5.0, 40.0] * 4,
                           "m2_limit": [0.01, 0.02, 0.1] * 4})
    cells = pd.DataFrame({"target": "c", "porb_lo": [10.0, 10.0], "porb_hi": [100.0, 100.0], "porb": [31.6, 31.6],
                          "asini_lo": [1.0, 10.0], "asini_hi": [10.0, 100.0], "asini": [3.2, 32.0],
                          "n_injected": [10, 10], "n_recovered": [2, 9], "fraction": [0.2, 0.9]})
    for which, drawn in (("candidates", {"b", "c", "d"}), ("none", set()), ("all", set(with_limits))):
        out = tmp_path / which
        status = stages.figures_batch(limits, cells, out, detections=dets, config={"figures": {"limits": which}})
        assert out.is_dir() and set(status["target"]) == drawn and (status["status"] == "ok").all()
        assert {p.name for p in out.iterdir()} == ({f"{t}_limits.png" for t in drawn}
                                                  | ({"c_completeness.png"} & {f"{t}_completeness.png" for t in drawn}))
    # without the detection rows (a library caller asking for the figures): every target with limits
    status = stages.figures_batch(limits, cells, tmp_path / "every")
    assert list(status["target"]) == with_limits
