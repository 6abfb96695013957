"""A 1-min light curve goes through the survey's stages (issue 20).

The accident: every light curve sampled faster than Kepler long cadence at a rate that is not one of
the known cadences (here exactly 60 s, as ground-based and many space photometers deliver) failed in
the high-pass filter with ``LinAlgError: SVD did not converge`` and became a ``failed`` row. Kepler's
own short cadence (58.85 s) passed only because it is on the list.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from phasemod.simulate.lightcurve import simulate_star
from phasemod.survey import stages


@pytest.fixture(scope="module")
def one_minute_binary(tmp_path_factory):
    step = 60.0 / 86400
    t = 55000.0 + np.arange(int(80.0 / step)) * step
    t = t[(t - 55000.0) % 20.0 < 19.5]  # a half-day gap every 20 d
    lc, _ = simulate_star({"porb": 10.0, "asini": 100.0, "n_modes": 4}, seed=2, target="m1",
                          timestamps=(t, np.full(t.size, 2)))
    path = tmp_path_factory.mktemp("sc") / "one_minute.txt"
    np.savetxt(path, np.column_stack([lc["time"], 1 + 1e-3 * lc["flux"], np.full(len(lc), 1e-4)]),
               fmt="%.8f %.10f %.2e", header="time flux flux_err")
    return path, len(lc)


def test_a_one_minute_binary_is_filtered_and_found(one_minute_binary):
    path, n = one_minute_binary
    targets = pd.DataFrame([{"target": "m1", "source": "file", "path": str(path)}])
    config = {"seed": 1, "ingest": {"min_span_days": 0}}
    lcs, _, _, status = stages.ingest_batch(targets, config)
    assert status.loc[0, "status"] == "ok", status.loc[0, "reason"]
    assert len(lcs) > 0.95 * n
    filtered, status = stages.filter_batch(lcs, status, config)
    assert status.loc[0, "status"] == "ok", status.loc[0, "reason"]  # was: filter: LinAlgError: SVD did not converge
    assert np.all(np.isfinite(filtered["flux"]))
    modes, status = stages.frequencies_batch(filtered, status, config)
    assert status.loc[0, "status"] == "ok", status.loc[0, "reason"]
    delays, _, status = stages.timedelays_batch(filtered, modes, status, config)
    assert status.loc[0, "status"] == "ok", status.loc[0, "reason"]
    detections, *_, status = stages.detect_batch(delays, status, {**config, "injections": {"per_target": 0}})
    assert status.loc[0, "status"] == "binary", status.loc[0, "reason"]
    assert detections.loc[0, "peak_period"] == pytest.approx(10.0, rel=0.03)
