"""Real Kepler data: KIC 9651065 in two text formats, and the 2010 legacy FITS file."""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

import numpy as np
import pytest
from astropy.io import fits
from scipy.ndimage import median_filter

from phasemod.io import IngestError, read_lightcurve
from phasemod.io.checksums import read_sha256sums, verify_sha256sums
from phasemod.io.compressed import read_text_bytes
from phasemod.io.quarters import KEPLER_QUARTERS_BKJD

DATA = Path(__file__).resolve().parents[2] / "data" / "examples"
pytestmark = pytest.mark.realdata
MAG_FILE = DATA / "kic9651065_lc.txt.xz"
FLUX_FILE = DATA / "9651065_bkjd_flux.txt.xz"
LEGACY = DATA / "kplr000757076-2009166043257_llc.fits"
HALF_CADENCE = 0.5 * 1765.4629 / 86400.0


@pytest.fixture(scope="module")
def mag_lc():
    return read_lightcurve(MAG_FILE)


@pytest.fixture(scope="module")
def flux_lc():
    return read_lightcurve(FLUX_FILE)


@pytest.fixture(scope="module")
def modes():
    """Published modes of KIC 9651065: rows of (frequency, err, amplitude [mmag], err, phase, err)."""
    lines = (DATA / "kic9651065_metadata.csv").read_text().splitlines()
    values = np.array([float(x) for x in lines[1].split(",")])
    return values.reshape(-1, 6)


def _fit(time, flux, freqs, t_ref=0.0):
    """Least-squares sinusoids at fixed frequencies: A and phi of A cos(2 pi f (t - t_ref) + phi)."""
    arg = 2 * np.pi * np.outer(time - t_ref, freqs)
    design = np.column_stack([np.ones(time.size), np.cos(arg), np.sin(arg)])
    coef, *_ = np.linalg.lstsq(design, flux, rcond=None)
    a, b = coef[1 : 1 + len(freqs)], coef[1 + len(freqs) :]
    return np.hypot(a, b), np.arctan2(-b, a)


def _common(a, b):
    """Indices of the points of b nearest to each point of a, and which pairs are the same cadence."""
    ta, tb = a["time"].to_numpy(), b["time"].to_numpy()
    j = np.clip(np.searchsorted(tb, ta), 1, tb.size - 1)
    j = np.where(np.abs(tb[j - 1] - ta) < np.abs(tb[j] - ta), j - 1, j)
    same = np.abs(tb[j] - ta) < HALF_CADENCE
    return j, same


def test_example_data_checksums_and_provenance():
    # the shipped files are intact ...
    assert all(verify_sha256sums(DATA / "SHA256SUMS").values())
    # ... and their contents are the upstream files unchanged (the light curves only compressed)
    for name, digest in read_sha256sums(DATA / "ORIGINAL_SHA256SUMS").items():
        shipped = DATA / name if (DATA / name).exists() else DATA / f"{name}.xz"
        assert hashlib.sha256(read_text_bytes(shipped)).hexdigest() == digest, name


def test_formats_detected(mag_lc, flux_lc):
    mag = mag_lc.attrs["provenance"]["inputs"][0]
    flux = flux_lc.attrs["provenance"]["inputs"][0]
    assert (mag["time_format"], mag["flux_type"]) == ("bjd-2400000", "mag")
    assert (flux["time_format"], flux["flux_type"]) == ("bkjd", "flux")
    assert mag["n_rows"] == 64028 and flux["n_rows"] == 65266
    assert len(mag_lc) > 0.999 * 64028 and len(flux_lc) > 0.999 * 65266


def test_quarters_assigned(mag_lc, flux_lc):
    assert sorted(set(mag_lc["quarter"])) == list(range(17))  # Q0-Q16
    assert sorted(set(flux_lc["quarter"])) == list(range(18))  # Q0-Q17
    for q, part in flux_lc.groupby("quarter"):
        start, end = KEPLER_QUARTERS_BKJD[q]
        bkjd = part["time"].to_numpy() - 54833.0
        assert start - 0.01 <= bkjd.min() and bkjd.max() <= end + 0.01


def test_time_stamps_agree(mag_lc, flux_lc):
    j, same = _common(mag_lc, flux_lc)
    assert same.sum() > 63_000
    dt = (flux_lc["time"].to_numpy()[j] - mag_lc["time"].to_numpy())[same]
    assert np.abs(dt).max() * 86400 < 1.0  # seconds


def test_same_signal(mag_lc, flux_lc):
    """Brightness from magnitudes (sign flipped) and from flux agree point by point.

    The two files were detrended differently (Q1 of the magnitude file keeps a slow trend:
    4.1 mmag rms against 1.9 in the flux file), so both are compared in the pulsation band,
    after subtracting a 1-d running median (49 cadences), as the high-pass stage would.
    """
    j, same = _common(mag_lc, flux_lc)
    x = mag_lc["flux"].to_numpy()[same]
    y = flux_lc["flux"].to_numpy()[j][same]
    x, y = x - median_filter(x, 49, mode="nearest"), y - median_filter(y, 49, mode="nearest")
    assert np.corrcoef(x, y)[0, 1] > 0.98


def test_mode_amplitudes_match_published(mag_lc, modes):
    amp, _ = _fit(mag_lc["time"].to_numpy(), mag_lc["flux"].to_numpy(), modes[:, 0])
    np.testing.assert_allclose(amp, modes[:, 2], rtol=0.05)


def test_flux_amplitudes_are_in_flux_units(flux_lc, modes):
    """1e3 (F/median - 1) differs from -1e3 dmag by dF/dm = ln(10)/2.5 = 0.921 for small amplitudes."""
    amp, _ = _fit(flux_lc["time"].to_numpy(), flux_lc["flux"].to_numpy(), modes[:, 0])
    np.testing.assert_allclose(amp / modes[:, 2], np.log(10) / 2.5, rtol=0.05)


def test_published_phases_and_brightness_sign(mag_lc, modes):
    """The published phases describe the *magnitude* series (fainter = positive) with times
    counted from BJD-2400000 = 55628.8 (all nine phases agree to < 0.01 rad there, a
    reference found by a search over t_ref).  Our brightness series must be exactly pi
    away from them (brighter = more negative magnitude = positive mmag), and the
    nine phases also check the time stamps to ~10 s at 36 c/d."""
    _, phase = _fit(mag_lc["time"].to_numpy(), mag_lc["flux"].to_numpy(), modes[:, 0], t_ref=55628.8)
    diff = np.angle(np.exp(1j * (phase - modes[:, 4] - np.pi)))
    assert np.abs(diff).max() < 0.05


# ---------------------------------------------------------------- legacy FITS


@pytest.fixture(scope="module")
def legacy_raw():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # two blank non-standard cards (SCPKEY, PARALLAX) in the 2010 header
        hdul = fits.open(LEGACY)
    with hdul:
        data = hdul[1].data
        return {
            "barytime": np.asarray(data["barytime"], float),
            "timcorr": np.asarray(data["timcorr"], float),
            "flux": np.asarray(data["ap_corr_flux"], float),
            "lc_start": hdul[1].header["LC_START"],
            "lc_end": hdul[1].header["LC_END"],
        }


def test_legacy_time_convention_understood(legacy_raw):
    """The header's rule barytime - timcorr/86400 - 0.5 = UTC MJD reproduces LC_START/LC_END
    and the Q1 dates of the Data Release 5 notes (MJD 54964.011 - 54997.481, 1639 cadences):
    barytime is a barycentric JD on the UTC scale, minus 2400000."""
    utc_mjd = legacy_raw["barytime"] - legacy_raw["timcorr"] / 86400 - 0.5
    assert utc_mjd[0] == pytest.approx(legacy_raw["lc_start"], abs=1e-6)
    assert utc_mjd[-1] == pytest.approx(legacy_raw["lc_end"], abs=1e-6)
    assert utc_mjd[0] == pytest.approx(54964.011, abs=5e-4)
    assert utc_mjd[-1] == pytest.approx(54997.481, abs=5e-4)
    assert utc_mjd.size == 1639


def test_legacy_file_read(legacy_raw):
    lc = read_lightcurve(LEGACY, min_span_days=0, clip_sigma=None)
    rec = lc.attrs["provenance"]["inputs"][0]
    assert rec["layout"] == "legacy-2010" and rec["kepler_id"] == 757076 and rec["quarter"] == 1
    assert set(lc["quarter"]) == {1}
    # gaps are -inf in the file and dropped as non-finite
    n_finite = int(np.isfinite(legacy_raw["flux"]).sum())
    assert len(lc) == n_finite and lc.attrs["provenance"]["dropped"]["non_finite"] == 1639 - n_finite
    bkjd = lc["time"].to_numpy() - 54833.0
    q1 = KEPLER_QUARTERS_BKJD[1]
    assert q1[0] - 0.01 < bkjd.min() and bkjd.max() < q1[1] + 0.01  # lands in Q1 2009
    # UTC -> TDB: + (TAI-UTC = 34 s in 2009) + 32.184 s
    finite = np.isfinite(legacy_raw["flux"])
    shift = (lc["time"].to_numpy() - legacy_raw["barytime"][finite]) * 86400
    np.testing.assert_allclose(shift, 66.184, atol=1e-4)
    # Kepler cadences are shared by all stars: the first Q1 stamp of KIC 9651065 (modern TDB
    # file) differs from this star's only by the barycentric correction between two
    # directions in the Kepler field (< 2 min).
    t9651065 = np.loadtxt(FLUX_FILE, usecols=0, max_rows=1000)
    first_q1 = t9651065[t9651065 > q1[0] - 0.01][0]
    assert abs(bkjd[0] - first_q1) * 86400 < 120
    # the flux is normalised to the median and has no pulsation (a red giant, ~0.2 mmag rms)
    assert abs(np.median(lc["flux"])) < 1e-9 and lc["flux"].std() < 1.0


def test_legacy_default_span_rejected_by_name():
    with pytest.raises(IngestError, match=r"kplr000757076-2009166043257_llc\.fits: time span 33\.47 d"):
        read_lightcurve(LEGACY)
