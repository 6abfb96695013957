"""The one-star API: lightkurve and astropy light curves in, the survey's answer out, no time system guessed."""

import astropy.units as u
import lightkurve as lk  # a test extra: the one-star API must take its light curves
import numpy as np
import pandas as pd
import pytest
from astropy.time import Time
from astropy.timeseries import TimeSeries
from conftest import example_file

import phasemod
from phasemod.analysis import to_lightcurve
from phasemod.constants import BJD_REFERENCE, BKJD_OFFSET, BTJD_OFFSET
from phasemod.io import IngestError, lightcurve_from_arrays
from phasemod.simulate import simulate_star

TRUTH = dict(porb=60.0, asini=80.0, e=0.2, varpi=1.0, phi_p=0.3)
HOUND = {"frequencies": {"max_modes": 3}, "fit": {"n_steps": 1500, "n_burn": 1500}}


@pytest.fixture(scope="module")
def binary():
    lc, truth = simulate_star(dict(TRUTH, spectrum="radial3", n_modes=3, noise_mmag=0.3, quarters="1-8"),
                              seed=11, target="api")
    return lc, truth


def test_a_lightkurve_light_curve_in_bkjd_gives_the_injected_orbit(binary):
    lc, truth = binary
    # Kepler's own clock: BKJD, as lightkurve reads it from the FITS files
    time = Time(lc["time"].to_numpy() + BJD_REFERENCE - BKJD_OFFSET, format="bkjd", scale="tdb")
    klc = lk.LightCurve(time=time, flux=1.0 + 1e-3 * lc["flux"].to_numpy())
    star = phasemod.analyse(klc, target="api", config=HOUND)
    assert star.status == "binary"
    o = star.orbit
    assert o["porb"] == pytest.approx(TRUTH["porb"], rel=0.02)
    assert o["asini"] == pytest.approx(TRUTH["asini"], rel=0.1)
    # t_p in BJD - 2400000, not 54833 d off (the time system came from the Time object)
    offset = (o["t_p"] - truth["tp"] + o["porb"] / 2) % o["porb"] - o["porb"] / 2  # periastra are P apart
    assert abs(offset) < 3.0
    assert "binary" in str(star) and "P = " in str(star)


def test_astropy_timeseries_in_magnitudes_equals_the_canonical_light_curve(binary):
    lc, _ = binary
    mag = -1e-3 * lc["flux"].to_numpy() + 9.5  # mmag -> mag around Kp 9.5
    ts = TimeSeries(time=Time(lc["time"].to_numpy() + BJD_REFERENCE, format="jd", scale="tdb"), data={"flux": mag * u.mag})
    got = to_lightcurve(ts)
    assert np.allclose(got["time"], lc["time"], atol=1e-9)
    # per-quarter zero points differ, the signal does not
    resid = (got["flux"] - lc["flux"]).to_numpy()
    for q in np.unique(got["quarter"]):
        sel = (got["quarter"] == q).to_numpy()
        assert np.ptp(resid[sel]) < 1e-6


def test_arrays_must_name_their_time_system():
    t = np.linspace(120.0, 400.0, 5000)
    flux = 1 + 1e-3 * np.sin(2 * np.pi * 15.0 * t)
    with pytest.raises(IngestError, match="never guessed"):
        lightcurve_from_arrays(t, flux, time_format=None, flux_type="flux")
    with pytest.raises(IngestError, match="time_format"):
        to_lightcurve(t, flux)
    # the same numbers as TESS time are BJD 2457120 .., as Kepler time BJD 2454953 ..
    tess = lightcurve_from_arrays(t, flux, time_format="btjd", flux_type="flux")
    kepler = lightcurve_from_arrays(t, flux, time_format="bkjd", flux_type="flux")
    assert tess["time"].iloc[0] == pytest.approx(t[0] + BTJD_OFFSET - BJD_REFERENCE)
    assert kepler["time"].iloc[0] == pytest.approx(t[0] + BKJD_OFFSET - BJD_REFERENCE)


def test_a_real_star_from_its_file_without_the_fit():
    star = phasemod.analyse(example_file("kic9651065_lc.txt.xz"), target="KIC 9651065",
                            config={"frequencies": {"max_modes": 9}}, fit=False)
    # Murphy et al. 2018: P = 272.43 d
    assert star.status == "binary" and star.fit is None and star.orbit == {}
    assert star.detection["peak_period"] == pytest.approx(272.4, rel=0.05)
    assert isinstance(star.limits, pd.DataFrame) and (star.limits["asini_limit"] > 0).all()
    with pytest.raises(ValueError, match="no orbit fitted"):
        star.plot_orbit("never.png")
