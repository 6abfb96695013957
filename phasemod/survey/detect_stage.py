"""The detection stage over a batch of targets: detection, limits, completeness, injections and their figures.

See :mod:`phasemod.survey.stages` for how the stages fit together.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from phasemod import detection
from phasemod.config import settings
from phasemod.detection import completeness, injection, limits
from phasemod.survey import plots
from phasemod.survey.batch import Unsuitable, log, run_stage
from phasemod.survey.memory import MemoryGuard
from phasemod.survey.rows import TargetRows
from phasemod.survey.stagekit import freeing, held_rows, index_of, primary_mass, stack, written
from phasemod.survey.targets import check_target_id

__all__ = ["CANDIDATE_STATUSES", "chosen_targets", "detect_batch", "figures_batch", "limits_targets",
           "vetting_batch", "vetting_targets"]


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
    guard = MemoryGuard("detect", config, held_rows(lightcurves))

    def one(target):
        nonlocal lc_targets_left
        d = delay_rows(target).drop(columns="target")
        row = detection.classify(d, det_cfg, target=target, seed=int(config["seed"]))
        mass = primary_mass(m1, target, config)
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

    results, status = run_stage(status["target"], "detect", freeing(one), upstream=status)
    index = index_of(status)
    for target, row in results.items():
        status.loc[index[target], ["status", "reason"]] = [row["status"], row["reason"]]
    names = ("detections", "limits", "completeness", "injections")
    return (*(stack(outputs[name]) for name in names), status)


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
            note = written(what, target, outdir, suffix, draw)
            if note:
                raise RuntimeError(note)

    with_limits = set(limits["target"]) if len(limits) else set()
    if detections is None:
        targets = sorted(with_limits)
    else:
        targets = [t for t in limits_targets(detections, config or {}) if t in with_limits]
    _, status = run_stage(targets, "figures", freeing(one))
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
    guard = MemoryGuard("vetting", config, held_rows(lightcurves))

    def draw(target, path):
        lc = guard(lc_rows(target))
        plots.vetting_figure(
            mode_rows(target).drop(columns="target").reset_index(drop=True),
            lc["time"].to_numpy(), lc["flux"].to_numpy(),
            delay_rows(target).drop(columns="target"), det_rows.first(target), config=config, path=path,
            target=target,
        )

    def one(target):
        note = written("vetting figure", target, outdir, "_vetting.png", lambda path: draw(target, path))
        if note:
            notes[target] = note
            raise RuntimeError(note)

    _, status = run_stage(vetting_targets(detections, config), "vetting", freeing(one))
    if notes:
        detections["figure_note"] = detections["target"].map(notes).fillna("")
    return detections, status
