"""The fit model averages the orbit over each segment as the delays do (paper eq 12; issue 15 item 1).

A segment's delay is the mean of the instantaneous delay over *its own time stamps*
(gaps, missing cadences and quarter ends included), not over a contiguous window
of ``n_points x cadence``: the fit model must smear the orbit with the same spread
of times, or a1 sin i / c comes out low by ~(1 - 0.9^2) (pi Delta t / P)^2 / 6
(0.3-0.9 per cent at P = 3-5 segment lengths with Kepler's ~5 per cent missing cadences).
"""

import numpy as np

from phasemod.constants import DAY, KEPLER_LC_CADENCE
from phasemod.fitting.likelihood import DelayData, time_delay_model
from phasemod.simulate import kepler_timestamps
from phasemod.simulate.lightcurve import orbit_time_delay
from phasemod.timedelays import measure_time_delays

NU, AMP = 17.3, 3.0  # c/d, mmag


def _slope(y, x, t):
    """Regression slope of y on x with an offset and a gradient in t fitted out."""
    design = np.column_stack([x, np.ones(t.size), t - t.mean()])
    return float(np.linalg.lstsq(design, y, rcond=None)[0][0])


def _star(porb, asini, e, varpi, tp):
    time, _ = kepler_timestamps(range(18))
    tau = orbit_time_delay(time, porb, asini, e, varpi, tp)
    flux = AMP * np.cos(2 * np.pi * NU * (time - tau / DAY - time.mean()) + 0.4)
    return time, tau, flux


def test_segment_delays_are_the_mean_over_their_points_and_the_model_smears_the_same():
    for porb, e, length in ((30.0, 0.0, 10.0), (30.0, 0.5, 10.0), (15.0, 0.3, 5.0)):
        time, tau, flux = _star(porb, 100.0, e, 1.1, 54970.0)
        delays = measure_time_delays(time, flux, [NU], segment_length=length)
        mean = delays[delays["mode"] == "mean"].sort_values("time")
        points = np.array([tau[(time >= a) & (time < b)].mean() for a, b in zip(mean["segment_start"], mean["segment_end"])])
        t = mean["time"].to_numpy()
        # the per-segment phase fit measures the average over the points (noise-free: to < 1e-3)
        assert abs(_slope(mean["tau"].to_numpy(), points, t) - 1.0) < 1e-3
        # the model with the table's own windows reproduces that average in amplitude (old windows: 1.005-1.009)
        data = DelayData.from_table(delays)
        model = time_delay_model(data.time, porb, 100.0, e, 1.1, 54970.0, segment_length=data.segment_length)
        assert abs(_slope(model, points, t) - 1.0) < 1e-3, (porb, e, length)
        # and its rms of the time stamps is that of the points
        first = mean.iloc[0]
        inside = time[(time >= first["segment_start"]) & (time < first["segment_end"])]
        assert np.isclose(first["time_rms"], inside.std(), rtol=1e-9)


def test_tables_without_the_rms_column_keep_the_covered_length():
    time, _, flux = _star(50.0, 50.0, 0.0, 0.0, 54970.0)
    delays = measure_time_delays(time, flux, [NU], segment_length=10.0).drop(columns="time_rms")
    data = DelayData.from_table(delays)
    mean = delays[delays["mode"] == "mean"].sort_values("time")
    expected = np.minimum(mean["segment_end"] - mean["segment_start"], mean["n_points"] * KEPLER_LC_CADENCE)
    assert np.allclose(data.segment_length, expected.to_numpy(), rtol=1e-3)
