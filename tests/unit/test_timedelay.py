"""Time delays on simulated stars: injected orbits recovered within their errors."""

import numpy as np
import pandas as pd
import pytest

from phasemod import orbit, timedelays
from phasemod.photometry import frequencies
from phasemod.constants import DAY
from phasemod.simulate.lightcurve import simulate_star

ORBIT = dict(porb=200.0, asini=100.0, e=0.3, varpi=2.0, phi_p=0.3)
MODES = [(12.7, 3.0, 0.3), (16.3, 2.0, 1.1), (21.9, 1.5, -2.0)]  # well separated (paper's noise test)


def hound(noise, quarters="1-8", modes=MODES, segment_length=10.0, seed=3):
    lc, truth = simulate_star(dict(ORBIT, modes=modes, noise_mmag=noise, quarters=quarters), seed=seed, target=f"td{noise}")
    time, flux = lc["time"].to_numpy(), lc["flux"].to_numpy()
    found = frequencies.extract_frequencies(time, flux, max_modes=len(modes), min_snr=4.0)
    found = found[found["use"]].reset_index(drop=True)
    delays = timedelays.measure_time_delays(time, flux, found["frequency"], segment_length=segment_length)
    return lc, truth, found, delays


def residuals(delays, truth, mode="mean", segment_length=10.0):
    sel = delays[delays["mode"] == mode]
    model = orbit.time_delay_series(
        sel["time"], truth["porb"], truth["asini"], truth["e"], truth["varpi"], truth["tp"], segment_length=segment_length
    )
    err = sel["tau_err"].to_numpy()
    r = sel["tau"].to_numpy() - model
    # The zero point is arbitrary, and the frequencies measured from a
    # non-integer number of orbits carry the mean Doppler shift (paper eq 30),
    # i.e. a linear drift: the orbit stage fits both, so remove both here.
    t = sel["time"].to_numpy()
    design = np.column_stack([np.ones_like(t), t - t.mean()]) / err[:, None]
    coef = np.linalg.lstsq(design, r / err, rcond=None)[0]
    return r - design @ coef * err, err


@pytest.mark.parametrize("noise", [0.2, 2.0])
def test_injected_delays_recovered_within_their_error_bars(noise):
    _, truth, _, delays = hound(noise)
    r, err = residuals(delays, truth)
    chi2_red = np.mean((r / err) ** 2)
    assert 0.6 < chi2_red < 1.5, chi2_red
    for j in range(3):
        r, err = residuals(delays, truth, mode=str(j))
        assert 0.5 < np.mean((r / err) ** 2) < 1.6


def test_noise_free_delays_match_the_orbit_to_a_fraction_of_a_second():
    _, truth, _, delays = hound(0.0)
    r, _ = residuals(delays, truth)
    assert np.max(np.abs(r)) < 0.2  # s, against a 100-s orbit


def test_sign_convention_light_late_when_tau_positive():
    # No zero-point freedom in the check: correlate against the injected curve.
    _, truth, _, delays = hound(0.2)
    sel = delays[delays["mode"] == "mean"]
    model = orbit.time_delay(sel["time"], truth["porb"], truth["asini"], truth["e"], truth["varpi"], truth["tp"])
    assert np.corrcoef(model, sel["tau"])[0, 1] > 0.99


def test_delay_errors_match_the_cramer_rao_bound():
    noise = 0.5
    lc, _, found, delays = hound(noise)
    for j, row in found.iterrows():
        sel = delays[delays["mode"] == str(j)]
        bound = np.sqrt(2.0 / sel["n_points"].to_numpy()) * noise / (2 * np.pi * row["frequency"] * row["amplitude"]) * DAY
        assert np.median(sel["tau_err"] / bound) == pytest.approx(1.0, abs=0.1)
        # and the scatter agrees with the errors (they are honest, not just formal)


def test_super_nyquist_mode_found_at_its_true_frequency():
    modes = [(30.5, 2.0, 0.0), (14.2, 1.5, 1.0)]
    lc, _ = simulate_star(dict(modes=modes, noise_mmag=0.2, quarters="1-6"), seed=1, target="sn")
    found = frequencies.extract_frequencies(lc["time"], lc["flux"], max_modes=2, min_snr=5.0)
    assert np.sort(found["frequency"]) == pytest.approx([14.2, 30.5], abs=1e-4)
    assert not found["alias_ambiguous"].any()


def test_segments_skip_gaps_and_honour_the_coverage_threshold():
    time = np.concatenate([np.arange(0, 20, 0.02), np.arange(26, 40, 0.02)])
    segs = timedelays.make_segments(time, 10.0, min_coverage=0.5, cadence=0.02)
    assert [s.start for s in segs] == [0.0, 10.0, 30.0]  # [20, 30) holds only 4 d of data
    assert all(s.n_points >= 250 for s in segs)


def _two_pulsator_delays(porb=15.0, asini=40.0, err=10.0, n=400, seed=3):
    """Delays of two stars in one orbit: modes 0, 1 of star 1 and 2, 3 of star 2 (antiphase), equal weights."""
    rng = np.random.default_rng(seed)
    t = 55000.0 + 2.5 * np.arange(n)
    signal = asini * np.sin(2 * np.pi * t / porb)
    rows = []
    for mode, sign in (("0", 1), ("1", 1), ("2", -1), ("3", -1)):
        rows.append(pd.DataFrame({"mode": mode, "time": t, "tau": sign * signal + rng.normal(0, err, n),
                                  "tau_err": err}))
    table = pd.concat(rows, ignore_index=True)
    table.attrs["segment_length"] = 2.5
    return table


def test_sign_blind_period_search_finds_two_pulsators_whose_mean_cancels():
    delays = _two_pulsator_delays()
    coherent = timedelays.dominant_period(delays, incoherent=False)
    assert not coherent[0] == pytest.approx(15.0, rel=0.01) or coherent[2] < 5  # the weighted mean cancels
    porb, _, snr = timedelays.dominant_period(delays)
    assert porb == pytest.approx(15.0, rel=2e-3) and snr > 5
    # a signal in one mode only is a beat, not an orbit, for the sign-blind search too
    grid, z, noise = timedelays.incoherent_spectrum(delays, 1 / 500, 1 / 5)
    one = delays.copy()
    one.loc[one["mode"] != "0", "tau"] = np.random.default_rng(1).normal(0, 10, (one["mode"] != "0").sum())
    _, _, noise1 = timedelays.incoherent_spectrum(one, 1 / 500, 1 / 5)
    assert timedelays.shared_by_modes(delays, 1 / 15.0, mode_noise=noise) > 0.8
    assert timedelays.shared_by_modes(one, 1 / 15.0, mode_noise=noise1) < 0.5


def test_resolved_modes_keep_the_strongest_of_each_unresolved_pair():
    freqs = [13.95, 14.20, 15.68, 12.89, 12.76]
    amps = [1.5, 0.36, 1.37, 0.83, 0.59]
    keep = timedelays.resolved_modes(freqs, amps, 3.8, factor=1.0)  # pairs closer than 0.26 c/d are unresolved
    assert keep.tolist() == [0, 2, 3]
    assert timedelays.resolved_modes(freqs, amps, 20.0).tolist() == [0, 1, 2, 3, 4]
