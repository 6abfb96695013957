"""Survey stages over a batch of targets: the functions the workflow scripts call.

Wiring only: each stage takes the previous stage's tables (long format, one
``target`` column) and the survey settings, runs the science of
:mod:`phasemod.io`, :mod:`phasemod.photometry`, :mod:`phasemod.timedelays`,
:mod:`phasemod.detection` and :mod:`phasemod.fitting` on each target, and
returns its own tables plus a per-target status table
(:mod:`phasemod.survey.batch`).  Scripts only read and write files around these.
Every stage completes its ``config`` with :func:`phasemod.config.settings`, so
any subset of the settings may be given.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod import detection
from phasemod.config import settings
from phasemod.detection import completeness, injection, limits
from phasemod.fitting import save_chains
from phasemod.fitting.choose import fit_target
from phasemod.io.canonical import validate_lightcurve
from phasemod.io.rv import read_rv
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.survey import plots
from phasemod.survey.batch import Unsuitable, log, run_stage
from phasemod.survey.catalogue import TargetRows
from phasemod.survey.memory import KEPLER_HARE_POINTS, MemoryGuard, TooLarge, points_that_fit, simulated_points
from phasemod.survey.sources import RV_COLUMNS, load_target
from phasemod.survey.targets import check_target_id
from phasemod.timedelays.hound import NoModes, find_modes, target_time_delays
from phasemod.timedelays.joint import is_kepler_and_tess, tess_delays_against_kepler


def _rows(table) -> int:
    """Light-curve rows a stage holds (0 for no table)."""
    return 0 if table is None else len(table)


def _load_within_memory(row: dict, config: dict, guard: MemoryGuard, held_rows: int, largest: int):
    """:func:`load_target` of one row, refused (:class:`TooLarge`) before it outgrows the job's memory.

    Every stage that holds a light curve checks it (:class:`MemoryGuard`), so
    a target too large for the memory of a batch job ends as a ``failed``
    row that says so, and the batch goes on, instead of the whole batch job
    being killed.  At ingest the light curve is not read yet: a simulated
    star is counted from its sectors and cadence before it is simulated, a
    file's reader gets the most points that still fit as its cap, and once
    read, it and the largest star read before must fit every later stage
    with all the batch's rows read so far.
    """
    expected = simulated_points(row)
    if expected > KEPLER_HARE_POINTS:  # a TESS hare: counted before it is simulated
        guard.check(expected, held_rows=held_rows + expected, stage="survey", expected=True)
    cap = int(config["ingest"]["max_points"])
    fit = cap if guard.job_mb is None else min(cap, points_that_fit(guard.job_mb, held_rows))
    capped = config if fit >= cap else {**config, "ingest": {**config["ingest"], "max_points": max(fit, 1)}}
    try:
        lc, rv = load_target(row, capped)
    except Exception as exc:
        if fit < cap and "ingest.max_points" in str(exc):
            raise TooLarge(f"more than the {fit} points that fit in job_memory_mb = {guard.job_mb:.0f} with "
                           f"{held_rows} light-curve rows of the batch read ({exc})") from None
        raise
    guard.check(len(lc), held_rows=held_rows + len(lc), stage="survey")
    if largest > len(lc):  # the batch's largest star must still fit its later stages with these rows held
        try:
            guard.check(largest, held_rows=held_rows + len(lc), stage="survey")
        except TooLarge as exc:
            raise TooLarge(f"{len(lc)} points: with its rows held, the batch's largest star read before would "
                           f"not fit ({exc})") from None
    return lc, rv


def _index_of(status: pd.DataFrame) -> dict:
    """Target id -> index label of its (first) row of a status table, built once."""
    index = {}
    for label, target in zip(status.index, status["target"]):
        index.setdefault(target, label)
    return index


def _stack(results: dict) -> pd.DataFrame:
    frames = [df.assign(target=t) for t, df in results.items() if len(df)]
    if not frames:
        return pd.DataFrame({"target": pd.Series(dtype=str)})
    out = pd.concat(frames, ignore_index=True)
    return out[["target"] + [c for c in out.columns if c != "target"]]


def _mass(m1: dict | None, target: str, config: dict) -> float:
    """Primary mass [Msun] of a target: the targets table's, else the ``m1`` setting."""
    mass = (m1 or {}).get(target)
    return float(config["m1"]) if mass is None or not np.isfinite(mass) else float(mass)


#: Columns of the per-target star table of :func:`ingest_batch` (units in
#: :data:`phasemod.survey.catalogue.TARGET_COLUMNS`).
STAR_COLUMNS = ("target", "kic", "ra", "dec", "kepmag")


def _first_value(inputs, key) -> float:
    """The first finite ``key`` of a light curve's input records, NaN if none has one."""
    for record in inputs:
        value = record.get(key)
        if value is not None and np.isfinite(float(value)):
            return float(value)
    return np.nan


def _star_info(row: dict, lc: pd.DataFrame | None) -> dict:
    """KIC, RA, Dec [deg] and Kp [mag] of one target, from its FITS headers (NaN where unknown).

    A ``mast`` row whose headers give no KIC keeps the table's (the star it
    downloaded); text files and simulated stars carry none of these.
    """
    inputs = (lc.attrs.get("provenance") or {}).get("inputs", []) if lc is not None else []
    kic = _first_value(inputs, "kepler_id")
    if not np.isfinite(kic) and str(row.get("source", "")).strip() == "mast":
        kic = float(pd.to_numeric(pd.Series([row.get("kic")]), errors="coerce").iloc[0])
    return {"target": str(row["target"]), "kic": kic, "ra": _first_value(inputs, "ra_obj"),
            "dec": _first_value(inputs, "dec_obj"), "kepmag": _first_value(inputs, "kepmag")}


def ingest_batch(targets: pd.DataFrame, config: dict):
    """Light curves of a batch of targets (long format), the simulated targets' RVs, the stars and their status.

    Returns
    -------
    lightcurves, rvs, stars, status : pandas.DataFrame
        ``rvs``: the RVs that ``simulate`` rows observe (``target`` plus
        :data:`phasemod.survey.sources.RV_COLUMNS`), for the fit stage.
        ``stars``: one row per target (:data:`STAR_COLUMNS`): ``kic``
        (nullable integer), ``ra``, ``dec`` [deg] and ``kepmag`` [mag] from
        the FITS primary headers (``KEPLERID``, ``RA_OBJ``, ``DEC_OBJ``,
        ``KEPMAG``); missing (NaN) for text and simulated inputs, for headers
        without them and for targets that failed.
    """
    config = settings(config)
    rows = {str(r["target"]): r for r in targets.to_dict("records")}
    rvs, read = {}, {}
    guard, held = MemoryGuard("ingest", config), {"rows": 0, "largest": 0}

    def one(target):
        check_target_id(target)  # ids name files downstream; a caller may not have used read_targets
        lc, rv = _load_within_memory(rows[target], config, guard, held["rows"], held["largest"])
        validate_lightcurve(lc, target)
        rvs[target] = rv
        read[target] = lc
        held.update(rows=held["rows"] + len(lc), largest=max(held["largest"], len(lc)))
        return lc

    results, status = run_stage(rows, "ingest", one)
    rv_table = _stack(rvs)
    for c in RV_COLUMNS:
        if c not in rv_table:
            rv_table[c] = pd.Series(dtype=float)
    stars = pd.DataFrame([_star_info(row, read.get(t)) for t, row in rows.items()], columns=list(STAR_COLUMNS))
    stars = stars.astype({"target": str, "kic": "Int64", "ra": float, "dec": float, "kepmag": float})
    return _stack(results), rv_table, stars, status


def filter_batch(lightcurves: pd.DataFrame, status: pd.DataFrame, config: dict):
    """High-passed light curves (paper Sect 2.2.1) of every target that got this far."""
    config = settings(config)
    opts = config["filter"]
    lc_rows, guard = TargetRows(lightcurves), MemoryGuard("filter", config, _rows(lightcurves))

    def one(target):
        lc = guard(lc_rows(target))
        flux = highpass_lightcurve(
            lc["time"].to_numpy(), lc["flux"].to_numpy(), opts["cutoff"], opts["width"], opts["n_protect"]
        )
        return lc.drop(columns="target").assign(flux=flux)

    results, status = run_stage(status["target"], "filter", one, upstream=status)
    return _stack(results), status


def frequencies_batch(lightcurves: pd.DataFrame, status: pd.DataFrame, config: dict):
    """Pulsation modes of every target; ``unsuitable`` if none passes the S/N limit."""
    config = settings(config)
    lc_rows, guard = TargetRows(lightcurves), MemoryGuard("frequencies", config, _rows(lightcurves))

    def one(target):
        lc = guard(lc_rows(target))
        if is_kepler_and_tess(lc):  # Kepler + TESS: the modes come from Kepler (phasemod.timedelays.joint)
            lc = lc[lc["sector"] < 0]
        try:
            return find_modes(lc["time"], lc["flux"], config["frequencies"], config["timedelays"]["segment_length"])
        except NoModes as exc:
            raise Unsuitable(str(exc)) from None

    results, status = run_stage(status["target"], "frequencies", one, upstream=status)
    return _stack(results), status


def _kepler_and_tess_delays(lc: pd.DataFrame, modes: pd.DataFrame, opts: dict):
    """Delays of a Kepler + TESS light curve: Kepler's as for a Kepler star, TESS's against Kepler's modes.

    If no mode's frequency is precise enough across the gap, or the modes do not fix the cycle
    count (one mode alone never does), the Kepler delays alone (the reason says so).
    """
    kepler = (lc["sector"] < 0).to_numpy()
    delays, info = target_time_delays(lc["time"].to_numpy()[kepler], lc["flux"].to_numpy()[kepler], modes, opts)
    try:
        joint, _, extra = tess_delays_against_kepler(lc["time"], lc["flux"], lc["sector"], modes, delays, info, opts)
    except ValueError as exc:
        info["segment_reason"] = f"{info['segment_reason']}; Kepler + TESS: TESS not used ({exc})".lstrip("; ")
        return delays.assign(instrument="kepler"), info
    if not extra["cycle_count_unambiguous"]:
        info["segment_reason"] = (f"{info['segment_reason']}; Kepler + TESS: TESS not used (the cycle count across "
                                  f"the gap is ambiguous, margin {extra['cycle_margin']:.3g} with "
                                  f"{extra['n_modes_tess']} mode(s))").lstrip("; ")
        return delays.assign(instrument="kepler"), info
    note = (f"Kepler + TESS: {extra['n_modes_tess']} mode(s) across the gap, cycle count unambiguous "
            f"(margin {extra['cycle_margin']:.3g})")
    extra["segment_reason"] = f"{info['segment_reason']}; {note}".lstrip("; ")
    return joint, extra


def timedelays_batch(lightcurves: pd.DataFrame, modes: pd.DataFrame, status: pd.DataFrame, config: dict):
    """Per-mode and weighted-mean time delays of every target, and how they were made."""
    config = settings(config)
    opts = config["timedelays"]
    infos = {}
    lc_rows, mode_rows = TargetRows(lightcurves), TargetRows(modes)
    guard = MemoryGuard("timedelays", config, _rows(lightcurves))

    def one(target):
        lc = guard(lc_rows(target))
        if is_kepler_and_tess(lc):
            delays, info = _kepler_and_tess_delays(lc, mode_rows(target), opts)
        else:
            delays, info = target_time_delays(lc["time"], lc["flux"], mode_rows(target), opts)
        n_seg = int((delays["mode"] == "mean").sum())
        if n_seg < opts["min_segments"]:
            raise Unsuitable(f"only {n_seg} segments with data (need {opts['min_segments']})")
        infos[target] = pd.DataFrame(
            [
                {
                    "segment_length": info["segment_length"],
                    "segment_reason": info["segment_reason"],
                    "period_estimate": info["period_estimate"],
                    "period_snr": info["period_snr"],
                    "modes_left_out": json.dumps(info["modes_left_out"]),
                    "partners_fitted": json.dumps(info.get("partners_fitted", [])),
                    "n_beats_removed": len(info["beats"]),
                    "beats": json.dumps(info["beats"]),
                }
            ]
        )
        return delays

    results, status = run_stage(status["target"], "timedelays", one, upstream=status)
    return _stack(results), _stack(infos), status


def detect_batch(
    delays: pd.DataFrame,
    status: pd.DataFrame,
    config: dict,
    m1: dict | None = None,
    lightcurves: pd.DataFrame | None = None,
    modes: pd.DataFrame | None = None,
):
    """Detection, detection limits and completeness of every target with time delays.

    Parameters
    ----------
    delays : pandas.DataFrame
        The batch's time delays (per-mode and mean rows, ``target`` column).
    status : pandas.DataFrame
        The time-delay stage's status table.
    config : dict
        Survey settings: ``seed``, ``m1`` (default primary mass [Msun]),
        ``detect``, ``limits``, ``completeness`` and ``injections``; the
        whole-hound injections also use ``frequencies`` and ``timedelays``.
    m1 : dict, optional
        Per-target primary masses [Msun] from the targets table.
    lightcurves, modes : pandas.DataFrame, optional
        The batch's high-passed light curves and frequency tables, for the
        whole-hound injections (:mod:`phasemod.detection.injection`) of
        ``injections.per_target`` orbits for each of the first
        ``injections.targets_per_batch`` ``not_detected`` targets (null:
        every one), with
        a1 sin i / c between ``injections.asini_factors`` times the target's
        smallest detection limit.

    Returns
    -------
    detections, limits, completeness, injections, status : pandas.DataFrame
        ``status`` of a classified target is its detection status
        (``binary``, ``long_period_candidate``, ``not_detected``,
        ``unsuitable``) with the detection's reason.
    """
    config = settings(config)
    det_cfg = detection.DetectConfig.from_mapping(config["detect"])
    comp_cfg = completeness.CompletenessConfig.from_mapping(config["completeness"])
    inj = config["injections"]
    # the subset: the first N not detected (None: every one)
    lc_targets_left = np.inf if inj["targets_per_batch"] is None else int(inj["targets_per_batch"])
    lim_cfg = config["limits"]
    grid = limits.period_grid(lim_cfg["porb_min"], lim_cfg["porb_max"], lim_cfg["n_porb"])
    outputs = {"detections": {}, "limits": {}, "completeness": {}, "injections": {}}
    delay_rows = TargetRows(delays)
    lc_rows = TargetRows(lightcurves if lightcurves is not None else pd.DataFrame())
    mode_rows = TargetRows(modes if modes is not None else pd.DataFrame())
    guard = MemoryGuard("detect", config, _rows(lightcurves))

    def one(target):
        nonlocal lc_targets_left
        d = delay_rows(target).drop(columns="target")
        row = detection.classify(d, det_cfg, target=target, seed=int(config["seed"]))
        mass = _mass(m1, target, config)
        lim = limits.detection_limits(d, porb=grid, m1=mass, config=det_cfg, target=target, detection=row)
        cells, info = completeness.inject_and_recover(
            d, comp_cfg, det_cfg, detection=row, seed=int(config["seed"]), target=target
        )
        if len(cells):
            lim = limits.add_completeness_limits(lim, completeness.completeness_contour(cells, 0.5))
        row["m1"] = mass
        row["completeness_seconds"] = info.get("seconds", np.nan)
        outputs["detections"][target] = pd.DataFrame([row]).drop(columns="target")
        outputs["limits"][target] = lim.drop(columns="target", errors="ignore")
        outputs["completeness"][target] = cells.drop(columns="target", errors="ignore")
        finite = lim["asini_limit"][np.isfinite(lim["asini_limit"])] if len(lim) else []
        # only where nothing was found: a binary's own orbit would hide the injection
        if (inj["per_target"] and lc_targets_left > 0 and lightcurves is not None and len(finite)
                and row["status"] == "not_detected"):
            lc_targets_left -= 1
            lc, m = guard(lc_rows(target)), mode_rows(target)
            factors = inj["asini_factors"]
            asini_range = (factors[0] * float(np.min(finite)), factors[1] * float(np.min(finite)))
            found = injection.whole_hound_recovery(
                lc["time"].to_numpy(), lc["flux"].to_numpy(), m, int(inj["per_target"]), asini_range,
                config=config, seed=int(config["seed"]), target=target,
            )
            outputs["injections"][target] = found.drop(columns="target")
        if row["status"] == "unsuitable":
            raise Unsuitable(row["reason"])
        return row

    results, status = run_stage(status["target"], "detect", one, upstream=status)
    index = _index_of(status)
    for target, row in results.items():
        status.loc[index[target], ["status", "reason"]] = [row["status"], row["reason"]]
    names = ("detections", "limits", "completeness", "injections")
    return (*(_stack(outputs[name]) for name in names), status)


def figures_batch(limits: pd.DataFrame, cells: pd.DataFrame, outdir, detections: pd.DataFrame | None = None,
                  config: dict | None = None) -> pd.DataFrame:
    """Detection-limit and completeness figures (PNG) of the batch's chosen targets into ``outdir``.

    Which targets: with ``detections`` (the batch's detection rows), those of
    :func:`limits_targets` (the ``figures.limits`` and
    ``figures.limits_sample`` settings of ``config``: every candidate and a
    sample of the rest by default); without, every target of ``limits`` (on
    request: ``figures.limits: all`` gives the same).  A target gets
    ``{target}_limits.png`` and, where it has completeness cells,
    ``{target}_completeness.png``.

    Each target is one timed :func:`~phasemod.survey.batch.run_stage` step, so a
    figure that cannot be drawn is a ``failed`` row of the returned status
    table (stage ``figures``) and never costs the batch its catalogue rows.
    Each figure is written under a temporary name and renamed, so a failure
    or a kill never leaves a half-written figure under its final name.
    ``outdir`` is created even when no figure is drawn (the workflow's
    directory() output).

    Returns
    -------
    pandas.DataFrame
        Status rows (:data:`phasemod.survey.batch.STATUS_COLUMNS`), one per target drawn.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)

    lim_rows, cell_rows = TargetRows(limits), TargetRows(cells)

    def one(target):
        check_target_id(target)  # never a path from an unchecked id
        lim = lim_rows(target)
        c = cell_rows(target) if len(cells) else cells
        drawn = [("limits figure", "_limits.png", lambda path: plots.plot_detection_limit(lim, path, target=target))]
        if len(c):
            drawn.append(("completeness figure", "_completeness.png",
                          lambda path: plots.plot_completeness(c, path, target=target, limits=lim)))
        for what, suffix, draw in drawn:  # each atomically: a failure leaves no file under the final name
            note = _written(what, target, outdir, suffix, draw)
            if note:
                raise RuntimeError(note)

    with_limits = set(limits["target"]) if len(limits) else set()
    if detections is None:
        targets = sorted(with_limits)
    else:
        targets = [t for t in limits_targets(detections, config or {}) if t in with_limits]
    _, status = run_stage(targets, "figures", one)
    return status


#: Detection statuses whose targets are candidates (``figures.vetting: candidates``).
CANDIDATE_STATUSES = ("binary", "long_period_candidate")


def chosen_targets(detections: pd.DataFrame, which: str, sample: int) -> list:
    """The targets of a batch that get a figure: ``which`` = ``candidates``, ``all`` or ``none``.

    ``candidates``: detection status ``binary`` or ``long_period_candidate``;
    ``all``: every detection row; ``none``: no target.  Unless ``none``,
    also the first ``sample`` other targets of the batch (``not_detected``
    first, in the batch's order: the batches are made from hashed ids, so
    this is a fair sample), so that a person sees what the non-detections
    look like too.

    Returns
    -------
    list of str
        Target ids, in the order of ``detections``.
    """
    if which == "none" or not len(detections):
        return []
    targets = detections["target"].astype(str).tolist()
    statuses = detections["status"].astype(str).tolist()
    if which == "all":
        return targets
    chosen = {t for t, s in zip(targets, statuses) if s in CANDIDATE_STATUSES}
    rest = [t for t, s in zip(targets, statuses) if t not in chosen and s == "not_detected"]
    rest += [t for t, s in zip(targets, statuses) if t not in chosen and s != "not_detected"]
    chosen |= set(rest[: int(sample)])
    return [t for t in targets if t in chosen]


def vetting_targets(detections: pd.DataFrame, config: dict) -> list:
    """Which targets of a batch get a vetting figure (``figures.vetting``, ``figures.vetting_sample``).

    :func:`chosen_targets` of those settings: by default every candidate and one other target.

    Returns
    -------
    list of str
        Target ids, in the order of ``detections``.
    """
    opts = settings(config)["figures"]
    return chosen_targets(detections, opts["vetting"], opts["vetting_sample"])


def limits_targets(detections: pd.DataFrame, config: dict) -> list:
    """Which targets of a batch get detection-limit and completeness figures (``figures.limits``, ``figures.limits_sample``).

    :func:`chosen_targets` of those settings: by default every candidate and
    one other target, the same one that gets the sampled vetting figure
    while the two samples are equal.  The limits of every target are in
    ``detection_limits.parquet`` and the survey's figure
    (``figures/survey_limits.png``) either way.

    Returns
    -------
    list of str
        Target ids, in the order of ``detections``.
    """
    opts = settings(config)["figures"]
    return chosen_targets(detections, opts["limits"], opts["limits_sample"])


def vetting_batch(detections: pd.DataFrame, delays: pd.DataFrame, modes: pd.DataFrame, lightcurves: pd.DataFrame,
                  config: dict, outdir):
    """Vetting figures (:func:`phasemod.survey.plots.vetting_figure`) of the batch's chosen targets into ``outdir``.

    Which targets: :func:`vetting_targets`.  Each figure is written
    atomically to ``outdir/{target}_vetting.png`` (a failure leaves no file
    under that name) and each target is one timed step
    (:func:`~phasemod.survey.batch.run_stage`, stage ``vetting``): a figure
    that cannot be drawn or written is a ``failed`` status row and a note in
    the target's detection row (``figure_note``), never a lost target.

    Parameters
    ----------
    detections, delays, modes, lightcurves : pandas.DataFrame
        The batch's detection rows, time delays, frequency tables and
        high-passed light curves (``target`` column each).
    config : dict
        Survey settings (``figures``, and the ``frequencies``,
        ``timedelays`` and ``detect`` the detection ran with).
    outdir : path
        The batch's vetting-figure folder (created, even if no figure is drawn).

    Returns
    -------
    detections : pandas.DataFrame
        A copy with ``figure_note`` (``""`` unless a figure failed: what was
        not written and why).
    status : pandas.DataFrame
        Status rows (:data:`phasemod.survey.batch.STATUS_COLUMNS`) of the
        targets drawn, with the seconds each figure cost.
    """
    config = settings(config)
    outdir = Path(outdir)
    detections = detections.copy()
    detections["figure_note"] = ""
    try:  # the workflow's directory() output exists even without a figure
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # each figure that cannot be written says so in its note
        log.warning("vetting: cannot create %s (%s)", outdir, exc)
    delay_rows, mode_rows, lc_rows = TargetRows(delays), TargetRows(modes), TargetRows(lightcurves)
    det_rows = TargetRows(detections)
    notes = {}
    guard = MemoryGuard("vetting", config, _rows(lightcurves))

    def draw(target, path):
        lc = guard(lc_rows(target))
        plots.vetting_figure(
            mode_rows(target).drop(columns="target").reset_index(drop=True),
            lc["time"].to_numpy(), lc["flux"].to_numpy(),
            delay_rows(target).drop(columns="target"), det_rows.first(target), config=config, path=path,
            target=target,
        )

    def one(target):
        note = _written("vetting figure", target, outdir, "_vetting.png", lambda path: draw(target, path))
        if note:
            notes[target] = note
            raise RuntimeError(note)

    _, status = run_stage(vetting_targets(detections, config), "vetting", one)
    if notes:
        detections["figure_note"] = detections["target"].map(notes).fillna("")
    return detections, status


def fit_batch(delays: pd.DataFrame, detections: pd.DataFrame, status: pd.DataFrame, config: dict, m1=None,
              chains_dir=None, rv_paths=None, pulsators=None, figures_dir=None, simulated_rvs=None):
    """MCMC orbits of the batch's detected binaries (:func:`phasemod.fitting.choose.fit_target`).

    Only targets whose detection status is ``binary`` (and, with
    ``fit.include_long_period``, ``long_period_candidate``) are fitted; the
    others keep their status.  A fit that raises makes the target ``failed``
    with the reason; a fit that does not converge is kept and flagged
    (``converged = False`` and the sampler's message in ``fit_message``).
    A fitted orbit is never lost to a file: when its chains or its figure
    cannot be written (full or read-only disk, an id that is not a valid file
    name, :func:`phasemod.survey.targets.check_target_id`), the candidate row
    is kept and ``fit_message`` says what was not written and why.
    Which fit (PB1 or PB2, with or without RVs) is the policy of
    :mod:`phasemod.fitting.choose`.

    Parameters
    ----------
    delays, detections, status : pandas.DataFrame
        The batch's time delays, detection rows and detection status.
    config : dict
        Survey settings: ``seed``, ``m1`` and the ``fit`` section.
    m1 : dict, optional
        Per-target primary masses [Msun].
    chains_dir : path, optional
        Where each fit's chains go (``{target}.npz``).
    figures_dir : path, optional
        Where each fit's orbit figure goes (``{target}_orbit.png``: delays and
        measured or predicted RVs against time and orbital phase,
        :func:`phasemod.survey.plots.plot_orbit_rv`).
    rv_paths : dict, optional
        ``{target: {"rv_path": path or None, "rv2_path": path or None}}``
        (:func:`phasemod.survey.targets.rv_paths`).
    pulsators : dict, optional
        ``{target: 1 or 2}`` of observed stars
        (:func:`phasemod.survey.targets.observed_pulsators`); others are decided from the delays.
    simulated_rvs : pandas.DataFrame, optional
        RVs the simulator observed for ``simulate`` targets (:func:`ingest_batch`);
        used like RV files (a target's ``rv_path`` / ``rv2_path`` take precedence).

    Returns
    -------
    candidates, status : pandas.DataFrame
    """
    config = settings(config)
    opts = config["fit"]
    wanted = {"binary"} | ({"long_period_candidate"} if opts["include_long_period"] else set())
    rv_paths = rv_paths or {}
    pulsators = pulsators or {}
    for folder in (chains_dir, figures_dir):
        if folder is not None:
            try:  # the workflow's directory() outputs exist even without a binary
                Path(folder).mkdir(parents=True, exist_ok=True)
            except OSError as exc:  # each file that cannot be written says so in its fit_message
                log.warning("fit: cannot create %s (%s)", folder, exc)
    to_fit = status.loc[status["status"].isin(wanted), "target"]
    delay_rows, det_rows = TargetRows(delays), TargetRows(detections)
    rv_rows = TargetRows(simulated_rvs if simulated_rvs is not None else pd.DataFrame())
    detection_status = {t: status.loc[k, "status"] for t, k in _index_of(status).items()}

    def _rv(target, component):
        path = rv_paths.get(target, {}).get("rv_path" if component == 1 else "rv2_path")
        if isinstance(path, (str, Path)) and str(path).strip():
            return read_rv(str(path).strip())
        mine = rv_rows(target)
        if not len(mine):
            return None
        rows = mine[mine["component"] == component]
        return rows[["time", "rv", "rv_err"]].reset_index(drop=True) if len(rows) else None

    def one(target):
        d = delay_rows(target).drop(columns="target")
        choice = fit_target(d, opts, seed=int(config["seed"]), target=target, m1=_mass(m1, target, config),
                            rv1=_rv(target, 1), rv2=_rv(target, 2), pulsators=pulsators.get(target))
        result, assignment = choice.result, choice.assignment
        notes = [choice.note] if choice.note else []
        if chains_dir is not None:
            notes.append(_written("chains", target, chains_dir, ".npz", lambda path: save_chains(result, path)))
        if figures_dir is not None:
            notes.append(_written("orbit figure", target, figures_dir, "_orbit.png",
                                  lambda path: plots.plot_orbit_rv(result, path, title=target)))
        row = result.row()
        for note in filter(None, notes):
            row["fit_message"] = f"{row['fit_message']}; {note}"
        det = det_rows.first(target)
        row.update(snr=det.get("snr", np.nan), detection=detection_status[target])
        row.setdefault("pulsators", 1)
        row.setdefault("used_rv", False)
        if assignment is not None:
            row["modes_star1"] = ";".join(assignment.loc[assignment["star"] == 1, "mode"])
            row["modes_star2"] = ";".join(assignment.loc[assignment["star"] == 2, "mode"])
        return pd.DataFrame([row]).drop(columns="target")

    results, fit_status = run_stage(to_fit, "fit", one)
    status = status.copy()
    index = _index_of(status)
    for r in fit_status.itertuples(index=False):
        k = index[r.target]
        status.loc[k, ["stage", "seconds"]] = ["fit", r.seconds]
        if r.status != "ok":
            status.loc[k, ["status", "reason"]] = ["failed", r.reason]
    return _stack(results), status


def _written(what: str, target: str, folder, suffix: str, write) -> str:
    """Write ``folder/{target}{suffix}`` with ``write(path)``, atomically; a failure becomes a note.

    The file is written under a temporary name and renamed, so a failure
    never leaves a half-written file under the final name.  A failure
    (full or read-only disk, a name the file system refuses, an invalid id)
    is logged and returned as a note for ``fit_message``, never raised: the
    fit itself succeeded and must not lose its candidate row.

    Returns
    -------
    str
        ``""`` when written, else what was not written and why.
    """
    tmp = None
    try:
        final = Path(folder) / f"{check_target_id(target)}{suffix}"
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f".{final.stem}.tmp{final.suffix}")  # same suffix: numpy and matplotlib go by it
        write(tmp)
        os.replace(tmp, final)
    except Exception as exc:  # noqa: BLE001 - a file must not cost the detection
        if tmp is not None:
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
        log.warning("%s: %s not written (%s: %s)", target, what, type(exc).__name__, exc)
        return f"{what} not written ({type(exc).__name__}: {exc})"
    return ""
