"""Survey catalogues gathered from the per-batch tables (DESIGN.md contracts).

``targets.parquet`` has exactly one row per target of the survey with its
``status`` (``binary``, ``long_period_candidate``, ``not_detected``,
``unsuitable``, ``failed``), the ``reason``, the stage it ended in, the
number of modes, the segment length and the time-delay noise, plus the
detection statistics.  ``detection_limits.parquet`` (long form over the
period grid), ``completeness.parquet``, ``frequencies.parquet`` and
``timedelays.parquet`` are the per-target tables stacked.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import astropy.units as u
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from astropy.table import Table

from phasemod.detection.completeness import COMPLETENESS_COLUMNS
from phasemod.detection.injection import INJECTION_COLUMNS
from phasemod.detection.limits import LIMIT_COLUMNS
from phasemod.survey import plots
from phasemod.survey.rows import TargetRows
from phasemod.tables import METADATA_KEY, read_table, stack_tables, write_table

TARGET_COLUMNS = {
    "target": ("", "target id"),
    "status": ("", "binary | long_period_candidate | not_detected | unsuitable | failed"),
    "stage": ("", "last stage run on the target"),
    "reason": ("", "why the target has this status"),
    "n_modes": ("", "number of pulsation modes used for the time delays"),
    "segment_days": ("d", "time-delay segment length"),
    "segment_reason": ("", "why the segment length differs from the configured one"),
    "modes_left_out": ("c/d", "frequencies (JSON list) left out of the delays: the orbit-adapted segments do not "
                       "resolve them from a stronger mode"),
    "partners_fitted": ("c/d", "unresolved partner frequencies (JSON list) fitted with the modes in every segment"),
    "n_beats_removed": ("", "beat signals of unresolved mode pairs prewhitened from the delays"),
    "n_segments": ("", "segments in the weighted-mean time-delay curve"),
    "td_noise": ("s", "median 1-sigma error of the weighted-mean time delays"),
    "detection_method": ("", "coherent (mean delays) | sign_blind (modes' powers, two pulsators) | curvature | none"),
    "snr": ("", "S/N of the highest non-spurious time-delay peak"),
    "fap": ("", "false-alarm probability of that peak (against the star's own orbit-free curves where computed, else analytic)"),
    "fap_null": ("", "false-alarm probability of that peak against the star's own orbit-free curves (NaN if not computed)"),
    "null_snr_mean": ("", "mean highest-peak S/N of the star's orbit-free curves (about 3 for white noise; higher for red noise)"),
    "n_beat_peaks": ("", "time-delay peaks common to the modes but rejected as beats: the modes carrying them swing in amplitude as much as in phase (e.g. rotational multiplets)"),
    "beat_fraction": ("", "share of the reported peak's phase modulation in modes whose amplitudes swing with it (0 for an orbit, ~1 for a beat; NaN if not measured)"),
    "peak_period": ("d", "period of that peak"),
    "peak_amplitude": ("s", "amplitude of that peak"),
    "noise": ("s", "noise level of the time-delay amplitude spectrum"),
    "asini_limit_min": ("s", "smallest minimum-detectable a1 sin i / c over the period grid"),
    "m1": ("Msun", "primary mass used for the mass limits"),
    "kic": ("", "Kepler Input Catalogue id (FITS KEPLERID; the targets table's for a mast row without one)"),
    "ra": ("deg", "right ascension, J2000 (FITS RA_OBJ); NaN for text and simulated inputs"),
    "dec": ("deg", "declination, J2000 (FITS DEC_OBJ); NaN for text and simulated inputs"),
    "kepmag": ("mag", "Kepler magnitude Kp (FITS KEPMAG); NaN for text and simulated inputs"),
}
FREQUENCY_COLUMNS = {
    "frequency": ("c/d", "mode frequency"),
    "frequency_err": ("c/d", "1-sigma error (Montgomery & O'Donoghue 1999)"),
    "amplitude": ("mmag", "semi-amplitude"),
    "amplitude_err": ("mmag", "1-sigma error"),
    "phase": ("rad", "phase of A cos(2 pi nu (t - t_ref) + phi)"),
    "phase_err": ("rad", "1-sigma error"),
    "snr": ("", "amplitude signal-to-noise ratio"),
    "t_ref": ("d", "phase reference time, BJD - 2400000"),
    "use": ("", "mode used for time delays (else prewhitened only)"),
    "alias_ambiguous": ("", "Nyquist alias choice uncertain (runner-up close to the chosen peak)"),
    "close_pair": ("", "index of an unresolved partner (closer than 1/segment length), -1 if none"),
}
#: Units of the fitted quantities (DESIGN.md); each also has _err_minus/_err_plus.
FITTED_UNITS = {
    "porb": ("d", "orbital period"),
    "asini": ("s", "projected semi-major axis of the pulsator, a1 sin i / c"),
    "e": ("", "eccentricity"),
    "varpi": ("rad", "argument of periastron of the pulsator"),
    "phi_p": ("", "phase of periastron, (t_p - t_ref) / P mod 1"),
    "t_p": ("d", "time of periastron, BJD - 2400000"),
    "gradient": ("s/d", "linear drift of the time delays (Sect 3.2)"),
    "tau0": ("s", "time-delay offset"),
    "jitter": ("s", "extra white noise of the time delays"),
    "mass_function": ("Msun", "mass function f(m1, m2, sin i)"),
    "k1": ("km/s", "RV semi-amplitude of the pulsator"),
    "m2_min": ("Msun", "minimum companion mass (sin i = 1) for m1"),
    "error_scale": ("", "factor k of the time-delay errors, sqrt(k^2 sigma^2 + jitter^2) (1 when not fitted)"),
}
CANDIDATE_COLUMNS = {"target": ("", "target id")}
for _name, (_unit, _desc) in FITTED_UNITS.items():
    CANDIDATE_COLUMNS[_name] = (_unit, f"{_desc}: posterior median")
    CANDIDATE_COLUMNS[f"{_name}_err_minus"] = (_unit, f"{_desc}: median - 15.9th percentile")
    CANDIDATE_COLUMNS[f"{_name}_err_plus"] = (_unit, f"{_desc}: 84.1st percentile - median")
CANDIDATE_COLUMNS.update(
    {
        "t_ref": ("d", "reference time of phi_p and of the gradient, BJD - 2400000"),
        "m1": ("Msun", "primary mass used for m2_min"),
        "snr": ("", "detection S/N of the time-delay peak"),
        "detection": ("", "detection status that sent the target to the fit"),
        "rhat_max": ("", "largest split R-hat over the parameters (converged < 1.01)"),
        "ess_min": ("", "smallest effective sample size over the parameters"),
        "converged": ("", "R-hat and ESS targets met; never report an unconverged fit silently"),
        "acceptance": ("", "mean Metropolis-Hastings acceptance rate"),
        "n_segments": ("", "time-delay segments fitted"),
        "segment_days": ("d", "segment length"),
        "chi2_red": ("", "reduced chi^2 of the best sample with the formal errors"),
        "p_longer_than_data": ("", "orbital period longer than the data span"),
        "period_ambiguous": ("", "other periods fit comparably well"),
        "prior_limited": ("", "parameters whose posterior reaches a prior bound"),
        "errors_underestimated": ("", "formal chi^2 improbable (p < 0.001)"),
        "jitter_fitted": ("", "a jitter term was fitted"),
        "pulsators": ("", "1, or 2 for a PB2 system"),
        "used_rv": ("", "radial velocities were fitted too"),
        "fit_message": ("", "sampler convergence message and warnings"),
    }
)

#: Joint-fit (Sect 4) columns: RVs and two pulsators (NaN where not applicable).
JOINT_FITTED_UNITS = {
    "gamma": ("km/s", "systemic velocity (RV fits)"),
    "rv_jitter": ("km/s", "extra RV white noise"),
    "asini2": ("s", "a2 sin i / c of star 2 (PB2/SB2)"),
    "q": ("", "mass ratio m2 / m1 = a1 sin i / a2 sin i (PB2/SB2)"),
    "k2": ("km/s", "RV semi-amplitude of star 2"),
    "mass_function2": ("Msun", "mass function of star 2, (m1 sin i)^3 / (m1 + m2)^2"),
    "varpi2": ("rad", "argument of periastron of star 2 (varpi + pi)"),
    "m1_sin3i": ("Msun", "m1 sin^3 i from both orbits"),
    "m2_sin3i": ("Msun", "m2 sin^3 i from both orbits"),
}
for _name, (_unit, _desc) in JOINT_FITTED_UNITS.items():
    CANDIDATE_COLUMNS[_name] = (_unit, f"{_desc}: posterior median")
    CANDIDATE_COLUMNS[f"{_name}_err_minus"] = (_unit, f"{_desc}: median - 15.9th percentile")
    CANDIDATE_COLUMNS[f"{_name}_err_plus"] = (_unit, f"{_desc}: 84.1st percentile - median")
CANDIDATE_COLUMNS.update(
    {
        "n_rv": ("", "radial velocities fitted (both stars)"),
        "n_segments2": ("", "time-delay segments of star 2 fitted (PB2)"),
        "modes_star1": ("", "modes (indices into frequencies.parquet) assigned to star 1 (PB2)"),
        "modes_star2": ("", "modes assigned to star 2 (PB2)"),
    }
)

TIMEDELAY_COLUMNS = {
    "mode": ("", "mode index (the order of the used rows of frequencies.parquet) or 'mean'"),
    "frequency": ("c/d", "mode frequency (NaN for the mean)"),
    "time": ("d", "mean time of the segment's points, BJD - 2400000"),
    "segment_start": ("d", "segment start, BJD - 2400000"),
    "segment_end": ("d", "segment end, BJD - 2400000"),
    "tau": ("s", "time delay (> 0: light arrives late)"),
    "tau_err": ("s", "1-sigma error"),
    "n_points": ("", "light-curve points in the segment"),
    "time_rms": ("d", "rms of the segment's point times about their mean: the orbit fit averages its model "
                      "over a window sqrt(12) x this long (a segment with gaps smears less than its length)"),
    "instrument": ("", "kepler or tess: the mission of the segment (Kepler + TESS stars only, else empty)"),
}


def _concat(frames):
    frames = [f for f in frames if len(f)]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame({"target": pd.Series(dtype=str)})


#: Catalogue name -> (batch table name, column metadata) of the catalogues that are batch tables stacked.
STACKED = {
    "frequencies": ("frequencies", FREQUENCY_COLUMNS),
    "timedelays": ("timedelays", TIMEDELAY_COLUMNS),
    "detection_limits": ("limits", LIMIT_COLUMNS),
    "completeness": ("completeness", COMPLETENESS_COLUMNS),
    "candidates": ("candidates", CANDIDATE_COLUMNS),
    "injections": ("injections", INJECTION_COLUMNS),
}
#: Batch tables the ``targets`` catalogue is made from (one batch at a time by :func:`merge_batches`).
TARGET_INPUTS = ("status", "stars", "frequencies", "info", "detections", "limits")


def _target_rows(status, freqs, info, detections, limits) -> list:
    """One ``targets`` row (a dict) per row of ``status``, from the tables of the same targets."""
    # one index per table, not a scan of every table for every target
    freq_rows, info_rows, det_rows, lim_rows = map(TargetRows, (freqs, info, detections, limits))
    rows = []
    for r in status.itertuples(index=False):
        f, lim = freq_rows(r.target), lim_rows(r.target)
        i, d = info_rows.first(r.target), det_rows.first(r.target)
        left_out = json.loads(i.get("modes_left_out") or "[]")
        rows.append(
            {
                "target": r.target,
                "status": r.status,
                "stage": r.stage,
                "reason": r.reason,
                "n_modes": int(f["use"].sum()) - len(left_out) if len(f) else 0,
                "segment_days": i.get("segment_length", np.nan),
                "segment_reason": i.get("segment_reason", ""),
                "modes_left_out": json.dumps(left_out),
                "partners_fitted": i.get("partners_fitted") or "[]",
                "n_beats_removed": int(i.get("n_beats_removed", 0)),
                "n_segments": int(d.get("n_segments", 0) or 0),
                "td_noise": d.get("td_noise", np.nan),
                "detection_method": d.get("detection_method") if isinstance(d.get("detection_method"), str) else "none",
                "snr": d.get("snr", np.nan),
                "fap": d.get("fap", np.nan),
                "fap_null": d.get("fap_null", np.nan),
                "null_snr_mean": d.get("null_snr_mean", np.nan),
                "n_beat_peaks": int(np.nan_to_num(float(d.get("n_beat_peaks", 0) or 0))),
                "beat_fraction": d.get("beat_fraction", np.nan),
                "peak_period": d.get("peak_period", np.nan),
                "peak_amplitude": d.get("peak_amplitude", np.nan),
                "noise": d.get("noise", np.nan),
                "asini_limit_min": float(np.min(lim["asini_limit"])) if len(lim) else np.nan,
                "m1": d.get("m1", np.nan),
            }
        )
    return rows


def _targets_table(rows: list, stars: pd.DataFrame) -> pd.DataFrame:
    """The ``targets`` catalogue from :func:`_target_rows` and the stacked star tables."""
    star_columns = ["kic", "ra", "dec", "kepmag"]
    stars = stars.reindex(columns=["target"] + star_columns).drop_duplicates("target")
    targets = pd.DataFrame(rows, columns=[c for c in TARGET_COLUMNS if c not in star_columns])
    # a left join: every target of the status table, in its order, whether or not ingest found its star
    targets = targets.merge(stars, on="target", how="left", validate="one_to_one")
    return targets.astype({"kic": "Int64", "ra": float, "dec": float, "kepmag": float})[list(TARGET_COLUMNS)]


def gather(tables: dict) -> dict:
    """Stack batch tables into the survey catalogues, in memory (:func:`merge_batches` streams files).

    Parameters
    ----------
    tables : dict
        Lists of per-batch DataFrames under ``status`` (the last stage's
        status), ``stars``, ``frequencies``, ``timedelays``, ``info``
        (time-delay choices), ``detections``, ``limits``, ``completeness``,
        ``candidates`` and ``injections``.

    Returns
    -------
    dict
        ``{name: (DataFrame, column metadata)}`` for ``targets``,
        ``frequencies``, ``timedelays``, ``detection_limits``,
        ``completeness``, ``candidates`` and ``injections``.
    """
    stacked = {name: _concat(frames) for name, frames in tables.items()}
    rows = _target_rows(*(stacked[name] for name in ("status", "frequencies", "info", "detections", "limits")))
    out = {"targets": (_targets_table(rows, _concat(tables.get("stars", []))), TARGET_COLUMNS)}
    for name, (batch_name, columns) in STACKED.items():
        out[name] = (stacked.get(batch_name, _concat([])), columns)
    return out


class _Staged:
    """Temporary files beside their destinations, renamed into place only when every one is complete.

    ``with _Staged() as temporary: write(temporary(final))``: on success each
    temporary file is renamed onto its destination (each rename is atomic);
    on any failure every temporary file is removed and nothing is replaced.
    """

    def __init__(self):
        self.staged = []

    def __call__(self, final) -> Path:
        final = Path(final)
        final.parent.mkdir(parents=True, exist_ok=True)
        # keep the suffix: matplotlib picks the format from it
        tmp = final.with_name(f".{final.stem}.{os.getpid()}.new{final.suffix}")
        self.staged.append((tmp, final))
        return tmp

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback):
        if kind is not None:
            for tmp, _ in self.staged:
                tmp.unlink(missing_ok=True)
            return False
        for tmp, final in self.staged:
            os.replace(tmp, final)
        return False


def write_catalogues(tables: dict, paths: dict, provenance: dict, figure=None) -> None:
    """Write every catalogue of :func:`gather` (and the survey-limits figure), all or nothing.

    Everything is first written to temporary files beside its destination;
    only when all of them are complete are they renamed into place (each
    rename is atomic).  A failure on the way (a full disk, a figure that
    cannot be drawn) leaves the previous catalogues as they were, and no
    temporary file behind.

    Parameters
    ----------
    tables : dict
        ``{name: (DataFrame, column metadata)}`` from :func:`gather`.
    paths : dict
        ``{name: destination}`` for every name of ``tables``.
    provenance : dict
        Stored in every table (:func:`phasemod.tables.write_table`).
    figure : path, optional
        Destination of :func:`phasemod.survey.plots.plot_survey_limits` of
        the ``detection_limits`` table (drawn even when it is empty).
    """
    with _Staged() as temporary:
        for name, (frame, columns) in tables.items():
            write_table(frame, temporary(paths[name]), provenance, columns)
        if figure is not None:
            plots.plot_survey_limits(tables["detection_limits"][0], temporary(figure))


#: Columns of the detection limits that the survey-limits figure draws.
FIGURE_COLUMNS = ["target", "porb", "m2_limit"]


def merge_batches(batch_paths: dict, paths: dict, provenance: dict, figure=None) -> None:
    """The survey catalogues from the batch files, one batch in memory at a time, all or nothing.

    What ``write_catalogues(gather(tables))`` writes for the same batches,
    but in memory that does not grow with the number of batches: the stacked
    catalogues are streamed file by file (:func:`phasemod.tables.stack_tables`),
    the ``targets`` rows are made batch by batch (a target's rows are all in
    its own batch), and the figure reads back only the columns it draws.

    Parameters
    ----------
    batch_paths : dict
        ``{batch table name: [path per batch]}``, the lists in the same batch
        order, for every name of :data:`TARGET_INPUTS` and of :data:`STACKED`.
    paths : dict
        ``{catalogue name: destination}`` for ``targets`` and every name of :data:`STACKED`.
    provenance : dict
        Stored in every table.
    figure : path, optional
        Destination of :func:`phasemod.survey.plots.plot_survey_limits`.
    """
    rows, stars = [], []
    n_batches = len(batch_paths["status"])
    for k in range(n_batches):
        batch = {name: read_table(batch_paths[name][k]) for name in TARGET_INPUTS}
        rows += _target_rows(*(batch[name] for name in ("status", "frequencies", "info", "detections", "limits")))
        stars.append(batch["stars"])
    targets = _targets_table(rows, _concat(stars))
    with _Staged() as temporary:
        write_table(targets, temporary(paths["targets"]), provenance, TARGET_COLUMNS)
        staged = {}
        for name, (batch_name, columns) in STACKED.items():
            staged[name] = stack_tables(batch_paths[batch_name], temporary(paths[name]), provenance, columns)
        if figure is not None:
            present = pq.read_schema(staged["detection_limits"]).names
            limits = pq.read_table(staged["detection_limits"], columns=[c for c in FIGURE_COLUMNS if c in present])
            plots.plot_survey_limits(limits.to_pandas(), temporary(figure))


def export_table(parquet_path, out_path, format=None):
    """Write a catalogue Parquet file as FITS or VOTable (for TOPCAT users), with units.

    Parameters
    ----------
    parquet_path : str or Path
        A catalogue written by :func:`phasemod.tables.write_table`.
    out_path : str or Path
        Output file (``.fits`` or ``.vot``/``.xml``).
    format : {"fits", "votable"}, optional
        Taken from the extension if not given.

    Returns
    -------
    astropy.table.Table
        The written table (units and descriptions from the Parquet field
        metadata, provenance JSON under ``meta["PHASEMOD"]``).
    """
    arrow = pq.read_table(parquet_path)
    frame = arrow.to_pandas()
    for name in frame.columns:  # FITS has no object columns: strings stay strings, missing become ""
        if frame[name].dtype == object:
            frame[name] = frame[name].fillna("").astype(str)
    table = Table.from_pandas(frame)
    for field in arrow.schema:
        meta = field.metadata or {}
        unit = meta.get(b"unit", b"").decode()
        if unit:
            table[field.name].unit = u.Unit(unit.replace("Msun", "solMass"), parse_strict="warn")
        table[field.name].description = meta.get(b"description", b"").decode()
    raw = (arrow.schema.metadata or {}).get(METADATA_KEY, b"{}")
    provenance = json.loads(raw)
    table.meta["PHASEMOD"] = json.dumps({k: v for k, v in provenance.items() if k != "config"}, sort_keys=True)
    out_path = Path(out_path)
    fmt = format or ("fits" if out_path.suffix.lower() in (".fits", ".fit") else "votable")
    table.write(out_path, format=fmt, overwrite=True)
    return table
