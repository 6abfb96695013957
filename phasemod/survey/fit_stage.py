"""The fit stage over a batch of targets: MCMC orbits of the detected binaries, their chains and figures.

See :mod:`phasemod.survey.stages` for how the stages fit together.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.config import settings
from phasemod.fitting import save_chains
from phasemod.fitting.choose import fit_target
from phasemod.io.rv import read_rv
from phasemod.survey import plots
from phasemod.survey.batch import log, run_stage
from phasemod.survey.rows import TargetRows
from phasemod.survey.stagekit import freeing, index_of, primary_mass, stack, written

__all__ = ["fit_batch"]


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
        RVs the simulator observed for ``simulate`` targets (:func:`phasemod.survey.ingest_stage.ingest_batch`);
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
    detection_status = {t: status.loc[k, "status"] for t, k in index_of(status).items()}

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
        choice = fit_target(d, opts, seed=int(config["seed"]), target=target, m1=primary_mass(m1, target, config),
                            rv1=_rv(target, 1), rv2=_rv(target, 2), pulsators=pulsators.get(target))
        result, assignment = choice.result, choice.assignment
        notes = [choice.note] if choice.note else []
        if chains_dir is not None:
            notes.append(written("chains", target, chains_dir, ".npz", lambda path: save_chains(result, path)))
        if figures_dir is not None:
            notes.append(written("orbit figure", target, figures_dir, "_orbit.png",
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

    results, fit_status = run_stage(to_fit, "fit", freeing(one))
    status = status.copy()
    index = index_of(status)
    for r in fit_status.itertuples(index=False):
        k = index[r.target]
        status.loc[k, ["stage", "seconds"]] = ["fit", r.seconds]
        if r.status != "ok":
            status.loc[k, ["status", "reason"]] = ["failed", r.reason]
    return stack(results), status
