"""Frequency extraction on simulated light curves: window peaks, errors, limits."""

import numpy as np
import pytest

from phasemod.photometry import frequencies
from phasemod.simulate import simulate_star


def test_a_single_strong_mode_yields_no_spectral_window_picks():
    # One 5-mmag mode over four quarters with download gaps: its spectral window
    # has sidelobes far above the noise, none of which may become a "mode".
    lc, _ = simulate_star(dict(modes=[(17.3, 5.0, 0.4)], noise_mmag=0.3, quarters="1-4"), seed=3, target="window")
    found = frequencies.extract_frequencies(lc["time"], lc["flux"], max_modes=10, min_snr=6.0)
    assert len(found) == 1
    assert found["frequency"][0] == pytest.approx(17.3, abs=1e-4)
    assert found["amplitude"][0] == pytest.approx(5.0, rel=0.01)


def test_montgomery_odonoghue_errors_match_the_scatter_of_repeated_realisations():
    estimates = []
    errors = []
    for k in range(12):
        lc, _ = simulate_star(dict(modes=[(15.7, 1.0, 0.3), (21.2, 0.6, 2.0)], noise_mmag=2.0, quarters="2"), seed=k, target="mo99")
        # one quarter cannot tell Nyquist aliases apart (too little barycentric
        # modulation), so search below the Nyquist frequency here
        found = frequencies.extract_frequencies(lc["time"], lc["flux"], fmax=24.0, max_modes=2, min_snr=4.0)
        found = found[found["use"]].sort_values("frequency")
        estimates.append(found[["frequency", "amplitude", "phase"]].to_numpy())
        errors.append(found[["frequency_err", "amplitude_err", "phase_err"]].to_numpy())
    estimates, errors = np.array(estimates), np.array(errors)
    scatter = estimates.std(axis=0, ddof=1)
    quoted = errors.mean(axis=0)
    # 12 realisations: the sample std is good to ~20 per cent (1 sigma)
    np.testing.assert_allclose(scatter[:, :2], quoted[:, :2], rtol=0.5)
    # and the truths lie within the quoted errors on average
    truth = np.array([[15.7, 1.0], [21.2, 0.6]])
    pulls = (estimates[:, :, :2] - truth) / errors[:, :, :2]
    assert np.all(np.abs(pulls.mean(axis=0)) < 1.0)
    assert np.all(pulls.std(axis=0) < 1.6)


def test_extraction_stops_at_the_snr_limit_and_respects_max_modes():
    modes = [(10.0 + 1.7 * k, 2.0 * 0.8**k, 0.1 * k) for k in range(8)]
    lc, _ = simulate_star(dict(modes=modes, noise_mmag=0.2, quarters="1-2"), seed=4, target="limits")
    found = frequencies.extract_frequencies(lc["time"], lc["flux"], max_modes=5, min_snr=10.0)
    assert found["use"].sum() == 5
    used = np.sort(found.loc[found["use"], "frequency"])
    np.testing.assert_allclose(used, [m[0] for m in modes[:5]], atol=1e-3)  # the five strongest
    assert (found["snr"] >= 8).all()
    assert len(found) <= 8  # nothing below the noise is picked


def test_no_mode_gives_an_empty_table():
    lc, _ = simulate_star(dict(modes=[(40.0, 0.001, 0.0)], noise_mmag=1.0, quarters="1"), seed=1, target="flat")
    found = frequencies.extract_frequencies(lc["time"], lc["flux"], fmin=5, fmax=30)
    assert len(found) == 0 and "use" in found.columns
