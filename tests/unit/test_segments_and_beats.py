"""Segment-length choice (paper Fig 1), mode crowding and beat signals (Sect 3.1.2)."""

import numpy as np
import pandas as pd
import pytest
from scipy.special import j0, j1

from phasemod import orbit, timedelays
from phasemod.photometry import frequencies
from phasemod.photometry.cadence import snap_cadence
from phasemod.simulate import simulate_star
from phasemod.simulate.timestamps import kepler_timestamps
from phasemod.config import defaults
from phasemod.fitting.likelihood import segment_mean_delay
from phasemod.timedelays.hound import target_time_delays
from phasemod.timedelays.segments import fit_segments, trig_columns

TD_OPTIONS = defaults("timedelays")  # the survey's time-delay settings


def run_hound(spec, seed, target, **options):
    lc, truth = simulate_star(spec, seed=seed, target=target)
    modes = frequencies.extract_frequencies(lc["time"], lc["flux"], max_modes=10)
    delays, info = target_time_delays(lc["time"], lc["flux"], modes.assign(t_ref=modes.attrs["t_ref"]), {**TD_OPTIONS, **options})
    return lc, truth, modes, delays, info


def test_commensurate_segments_leave_phase_gaps_and_are_replaced():
    # Paper Fig 1: P = 40.00 d with 10.00-d segments samples only four orbital phases.
    time, _ = kepler_timestamps()
    mids = time[0] + 10.0 * (np.arange(140) + 0.5)
    assert timedelays.largest_phase_gap(mids, 40.0) == pytest.approx(0.25, abs=1e-6)
    length, reason = timedelays.choose_segment_length(time, 40.0, 10.0)
    assert length != 10.0 and 8.5 <= length <= 11.5 and "commensurate" in reason
    new_mids = time[0] + length * (np.arange(int(1470 / length)) + 0.5)
    assert timedelays.largest_phase_gap(new_mids, 40.0) <= 0.1
    # the paper's alternative, 9.92 d, is indeed much better than 10.00 d
    alt = time[0] + 9.92 * (np.arange(148) + 0.5)
    assert timedelays.largest_phase_gap(alt, 40.0) < 0.1


def test_non_commensurate_default_is_kept_and_short_orbits_get_short_segments():
    time, _ = kepler_timestamps()
    assert timedelays.choose_segment_length(time, 272.4, 10.0) == (10.0, "")
    length, reason = timedelays.choose_segment_length(time, 9.15, 10.0, min_length=1.4)
    assert length == pytest.approx(9.15 * 0.25) and "short orbit" in reason
    # never shorter than the mode separations allow
    length, _ = timedelays.choose_segment_length(time, 4.0, 10.0, min_length=3.0)
    assert length == 3.0


def test_short_orbit_found_and_segments_shortened_automatically():
    spec = dict(porb=12.5, asini=15.0, e=0.1, varpi=1.0, phi_p=0.2, noise_mmag=0.2, modes=[(14.2, 3.0, 0.0), (17.9, 2.0, 1.0), (21.3, 1.5, 2.0)])
    _, truth, _, delays, info = run_hound(spec, 4, "short")
    assert info["period_estimate"] == pytest.approx(12.5, rel=0.01)
    assert info["segment_length"] <= info["period_estimate"] / 4 + 1e-9  # 1/eta >= 4


@pytest.fixture(scope="module")
def crowded_single():
    # The paper's crowding experiment: l = 0..4, no binarity, no noise but a little.
    spec = dict(spectrum="typical", l_max=4, n_modes=None, noise_mmag=0.02, quarters="0-17")
    return run_hound(spec, 11, "crowded", auto_segment=False)


def test_crowded_single_star_shows_no_shared_orbit(crowded_single):
    _, _, modes, delays, info = crowded_single
    assert modes["close_pair"].ge(0).any(), "the l=2 modes should form unresolved pairs"
    period, amp, snr = timedelays.dominant_period(delays)
    assert not snr >= 5.0, f"spurious orbit at {period} d (S/N {snr})"


def test_unresolved_partners_are_subtracted_and_beats_removed(crowded_single):
    lc, _, modes, delays, info = crowded_single
    # Subtracting the unresolved l=2 partners before the segment fits makes the
    # delays far quieter than measuring the used modes alone.
    used = modes[modes["use"]]
    plain = timedelays.measure_time_delays(
        lc["time"], lc["flux"], used["frequency"], 10.0, t_ref=modes.attrs["t_ref"], reference_phases=used["phase"]
    )
    plain_noise = plain.loc[plain["mode"] == "mean", "tau"].std()
    stage_noise = delays.loc[delays["mode"] == "mean", "tau"].std()
    assert stage_noise < 0.5 * plain_noise


def test_beat_in_one_mode_is_prewhitened_but_an_orbit_is_not():
    rng = np.random.default_rng(2)
    t = 55000 + 10.0 * np.arange(147) + 5.0
    err = np.full(t.size, 2.0)
    orbit_signal = 30.0 * np.sin(2 * np.pi * t / 300.0)
    beat = 25.0 * np.sin(2 * np.pi * 0.03 * t)  # mode 0 beats with a partner 0.03 c/d away
    rows = []
    for j, extra in enumerate([beat, 0.0, 0.0]):
        tau = orbit_signal + extra + rng.normal(0, 2.0, t.size)
        rows.append(pd.DataFrame({"mode": str(j), "time": t, "tau": tau, "tau_err": err}))
    m, e = timedelays.weighted_mean_delay(np.array([r["tau"] for r in rows]), np.array([r["tau_err"] for r in rows]))
    rows.append(pd.DataFrame({"mode": "mean", "time": t, "tau": m, "tau_err": e}))
    delays = pd.concat(rows, ignore_index=True)
    delays.attrs["segment_length"] = 10.0
    modes = pd.DataFrame(
        {
            "frequency": [15.0, 18.0, 21.0, 15.03, 18.0 + 1 / 300.0],
            "use": [True, True, True, False, False],
        }
    )
    cleaned, actions = timedelays.remove_beat_signals(delays, modes)
    assert [a["mode"] for a in actions] == ["0"]
    assert actions[0]["beat_frequency"] == pytest.approx(0.03)
    assert actions[0]["amplitude"] == pytest.approx(25.0, rel=0.1)
    mode0 = cleaned[cleaned["mode"] == "0"]
    assert np.std(mode0["tau"] - orbit_signal) < 3.0  # beat gone, orbit kept
    # the partner of mode 1 at the orbital frequency is shared by all modes: untouched
    mode1 = cleaned[cleaned["mode"] == "1"]
    np.testing.assert_array_equal(mode1["tau"], delays.loc[delays["mode"] == "1", "tau"])


def test_the_orbit_of_a_star_with_one_mode_is_not_removed_as_a_beat():
    # One used mode whose two picked partners are the orbit's sidelobes (nu +- 1/60 d): the
    # orbit is the only periodicity of its delays, and no other mode can share it.
    t = 55000 + 10.0 * np.arange(147) + 5.0
    err = np.full(t.size, 2.0)
    tau = 30.0 * np.sin(2 * np.pi * t / 60.0) + np.random.default_rng(3).normal(0, 2.0, t.size)
    delays = pd.concat([pd.DataFrame({"mode": m, "time": t, "tau": tau, "tau_err": err}) for m in ("0", "mean")],
                       ignore_index=True)
    delays.attrs["segment_length"] = 10.0
    modes = pd.DataFrame({"frequency": [15.0, 15.0 + 1 / 60.0, 15.0 - 1 / 60.0], "amplitude": [3.0, 0.05, 0.05],
                          "use": [True, False, False]})
    flags = frequencies.phase_modulation_sidelobes(modes, 10.0, tolerance=1e-4)
    assert flags.tolist() == [False, True, True]
    _, removed = timedelays.remove_beat_signals(delays, modes)
    assert removed, "without the sidelobe flags the orbit looks like a beat (the old behaviour)"
    kept, removed = timedelays.remove_beat_signals(delays, modes, sidelobes=flags)
    assert removed == []
    np.testing.assert_array_equal(kept["tau"], delays["tau"])


def test_an_orbit_shorter_than_the_segments_is_found_by_the_hound():
    # A 9.5-d, 30-s orbit: its sidelobes lie 0.105 c/d from the modes, beyond the 10-d segments'
    # resolution.  They must stay in the light curve (they carry the orbit), the segments shrink
    # to a quarter of the orbit, and the mean delays show the orbit at nearly its full amplitude
    # (segment averaging over P/4 keeps sinc(pi/4) = 0.90 of it).
    spec = {"porb": 9.5, "asini": 30.0, "e": 0.0, "noise_mmag": 0.2}
    lc, truth, modes, delays, info = run_hound(spec, 0, "short95", auto_segment=True)
    assert info["segment_length"] < 3.0
    mean = delays[delays["mode"] == "mean"]
    t, tau = mean["time"].to_numpy(), mean["tau"].to_numpy()
    arg = 2 * np.pi * t / 9.5
    design = np.column_stack([np.cos(arg), np.sin(arg), np.ones_like(t), t - t.mean()])
    coef = np.linalg.lstsq(design, tau, rcond=None)[0]
    assert np.hypot(coef[0], coef[1]) == pytest.approx(30.0 * np.sinc(info["segment_length"] / 9.5), rel=0.15)


def test_phase_modulation_sidelobes_recognised():
    nu_orb = 1 / 300.0
    modes = pd.DataFrame(
        {
            "frequency": [15.0, 18.0, 15.0 + nu_orb, 15.0 - nu_orb, 18.0 + nu_orb, 21.0, 21.04, 18.04],
            "amplitude": [3.0, 2.0, 0.1, 0.1, 0.08, 2.0, 1.5, 1.0],
            "use": [True, True, False, False, False, True, False, False],
        }
    )
    flags = frequencies.phase_modulation_sidelobes(modes, 10.0, tolerance=1e-4)
    # the triplet of 15.0 and the matching sidelobe of 18.0 are the orbit's; the
    # strong partners of 21.0 and 18.0 at a shared 0.04 c/d spacing would need a
    # mass function of thousands of Msun: modes, to be subtracted
    np.testing.assert_array_equal(flags, [False, False, True, True, True, False, False, False])
    # an eccentric orbit's lone higher-order sidelobe (at 3 nu_orb, no partner at -3 nu_orb or on
    # another mode) is recognised through the first sidelobes' spacing; a lone pick at 2.5 nu_orb is not
    extra = pd.DataFrame({"frequency": [18.0 - 3 * nu_orb, 15.0 + 2.5 * nu_orb], "amplitude": [0.02, 0.02],
                          "use": [False, False]})
    flags = frequencies.phase_modulation_sidelobes(pd.concat([modes, extra], ignore_index=True), 10.0,
                                                   tolerance=1e-4)
    assert flags[-2] and not flags[-1]


def test_sidelobes_of_a_massive_short_orbit_are_kept():
    # A 40-d orbit with a1 sin i / c = 200 s (f(M) = 5.4 Msun, beyond the old 5-Msun cap):
    # alpha = 2 pi nu a1 sin i / c, first sidelobes at J1/J0 of the central peak.
    nu, nu_orb, asini = 15.0, 1 / 40.0, 200.0
    alpha = 2 * np.pi * nu * asini / 86400.0
    ratio = j1(alpha) / j0(alpha)
    modes = pd.DataFrame(
        {
            "frequency": [nu, nu + nu_orb, nu - nu_orb, 19.0],
            "amplitude": [3.0, 3.0 * ratio, 3.0 * ratio, 2.0],
            "use": [True, False, False, True],
        }
    )
    assert orbit.mass_function(40.0, asini) > 5.0
    flags = frequencies.phase_modulation_sidelobes(modes, 10.0, tolerance=1e-4)
    np.testing.assert_array_equal(flags, [False, True, True, False])


def _orbit_scale(delays, info, porb, asini, e, varpi, tp, mode="mean"):
    """Least-squares scale of the delays against the true segment-averaged orbit, and rms / error."""
    g = delays[delays["mode"] == mode]
    t, tau, err = g["time"].to_numpy(), g["tau"].to_numpy(), g["tau_err"].to_numpy()
    model = segment_mean_delay(t, porb, asini, e, varpi, tp, info["segment_length"])
    design = np.column_stack([model, np.ones_like(t), t - t.mean()]) / err[:, None]
    coef = np.linalg.lstsq(design, tau / err, rcond=None)[0]
    resid = tau / err - design @ coef
    return coef[0], float(np.sqrt(np.mean(resid**2)))


def test_strong_phase_modulation_with_crowded_modes_gives_unbiased_delays():
    """The default survey's 720-d hare (10 modes, l <= 2, a1 sin i / c = 250 s, e = 0.3).

    Two of its strong modes have an unresolved partner (25.381 / 25.439 and 28.784 / 28.865 c/d),
    and the eccentric orbit puts sidelobes at 2 and 3 times the orbital frequency, one picked at
    its Nyquist alias.  Subtracting those at fixed phases biased the weighted-mean delays low by
    4 per cent with chi2_red ~ 50; fitting the partners in every segment and keeping the
    harmonic sidelobes leaves the delays on the true orbit.
    """
    orbit = dict(porb=720.0, asini=250.0, e=0.3, varpi=4.0, phi_p=0.6)
    spec = dict(orbit, noise_mmag=0.2, n_modes=10, spectrum="typical", l_max=2, pulsators=1)
    _, truth, _, delays, info = run_hound(spec, 2016, "hare_long")
    assert len(info["partners_fitted"]) == 2
    args = (orbit["porb"], orbit["asini"], orbit["e"], orbit["varpi"], truth["tp"])
    scale, chi = _orbit_scale(delays, info, *args)
    assert scale == pytest.approx(1.0, abs=0.01) and chi < 1.5, (scale, chi)
    for mode in pd.unique(delays["mode"]):
        assert _orbit_scale(delays, info, *args, mode=mode)[1] < 1.5, mode  # no mode beats


def test_batched_segment_fits_equal_the_per_segment_least_squares():
    # fit_segments (all segments through their normal equations at once) gives fit_phases'
    # numbers to rounding, and the same NaN rows where fit_phases refuses a segment.
    rng = np.random.default_rng(7)
    time = np.sort(rng.uniform(0.0, 60.0, 2500))
    freqs = np.array([12.3, 15.71, 15.79, 21.0])  # 15.71/15.79: a partner 0.8 / 10 d away
    flux = sum(a * np.cos(2 * np.pi * f * time + p) for a, f, p in zip([3, 1, 0.8, 0.5], freqs, [0.1, 2, -1, 0.5]))
    flux = flux + rng.normal(0, 0.2, time.size)
    segments = timedelays.make_segments(time, 10.0, 0.0)
    segments.append(timedelays.Segment(59.99, 60.0, time.size - 5, time.size))  # too few points: NaN
    t_ref = 30.0
    for cols in (None, trig_columns(time, freqs, t_ref, {})):
        amp, phase, err = fit_segments(time, flux, segments, freqs, t_ref, cols)
        for k, seg in enumerate(segments[:-1]):
            sl = slice(seg.first, seg.stop)
            a, p, _, e = timedelays.fit_phases(time[sl], flux[sl], freqs, t_ref)
            np.testing.assert_allclose(amp[k], a, rtol=1e-10)
            np.testing.assert_allclose(phase[k], p, rtol=0, atol=1e-10)
            np.testing.assert_allclose(err[k], e, rtol=1e-9)
        assert np.isnan(amp[-1]).all() and np.isnan(err[-1]).all()


def test_segment_coverage_counts_each_segment_on_its_own_cadence():
    # make_segments takes a segment's cadence from the known cadence most of its steps are, else
    # from their median (snap_cadence), as it did with the median of every segment.
    rng = np.random.default_rng(11)
    lc = np.arange(0.0, 30.0, 1765.46 / 86400)
    fast = 30.0 + np.arange(0.0, 12.0, 120.0 / 86400)
    odd = 42.0 + np.cumsum(rng.uniform(0.5, 3.0, 300)) / 1440  # 0.5-3 min steps: no known cadence
    time = np.concatenate([lc[rng.uniform(size=lc.size) > 0.3], fast, odd])
    for length in (0.7, 2.5, 10.0):
        for coverage in (0.0, 0.4, 0.8):
            got = timedelays.make_segments(time, length, coverage)
            starts = time[0] + length * np.arange(int((time[-1] - time[0]) / length) + 2)
            bounds = np.searchsorted(time, starts)
            want = []
            for k in range(starts.size - 1):
                first, stop = bounds[k], bounds[k + 1]
                step = snap_cadence(float(np.median(np.diff(time[first:stop])))) if stop - first >= 2 else 1765.46 / 86400
                if stop - first >= max(coverage * length / step, 3):
                    want.append((first, stop))
            assert [(s.first, s.stop) for s in got] == want


def test_recomputed_mean_delays_are_the_weighted_mean_of_the_modes():
    rng = np.random.default_rng(4)
    t = np.arange(20) * 10.0 + 5.0
    rows = [{"mode": m, "time": x, "tau": rng.normal(0, 5), "tau_err": rng.uniform(1, 3)}
            for m in ("0", "1", "2") for x in t if not (m == "1" and x in (25.0, 95.0))]
    rows += [{"mode": "mean", "time": x, "tau": 0.0, "tau_err": 1.0} for x in np.append(t, 300.0)]
    delays = pd.DataFrame(rows).sample(frac=1.0, random_state=1).reset_index(drop=True)
    out = timedelays.recompute_mean_delays(delays)
    mean = out[out["mode"] == "mean"].set_index("time")
    per_mode = delays[delays["mode"] != "mean"]
    for x in t:
        sel = per_mode[per_mode["time"] == x]
        w = 1 / sel["tau_err"] ** 2
        assert mean.loc[x, "tau"] == pytest.approx(float((w * sel["tau"]).sum() / w.sum()), rel=1e-12)
        assert mean.loc[x, "tau_err"] == pytest.approx(float(1 / np.sqrt(w.sum())), rel=1e-12)
    assert np.isnan(mean.loc[300.0, "tau"]) and np.isnan(mean.loc[300.0, "tau_err"])
    assert len(out) == len(delays)
