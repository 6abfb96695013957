"""The hound's stages over a batch of targets: high-pass filter, frequencies and time delays.

See :mod:`phasemod.survey.stages` for how the stages fit together.  Imports
only the photometry and time-delay science (no detection, fitting or
plotting): the filter, frequency and time-delay jobs start with these alone.
"""

from __future__ import annotations

import json

import pandas as pd

from phasemod.config import settings
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.survey.batch import Unsuitable, run_stage
from phasemod.survey.memory import MemoryGuard
from phasemod.survey.rows import TargetRows
from phasemod.survey.stagekit import freeing, held_rows, release_freed_memory, stack
from phasemod.timedelays.hound import NoModes, find_modes, target_time_delays
from phasemod.timedelays.joint import is_kepler_and_tess, tess_delays_against_kepler

__all__ = ["filter_batch", "frequencies_batch", "timedelays_batch"]


def filter_batch(lightcurves: pd.DataFrame, status: pd.DataFrame, config: dict):
    """High-passed light curves (paper Sect 2.2.1) of every target that got this far."""
    config = settings(config)
    opts = config["filter"]
    lc_rows, guard = TargetRows(lightcurves), MemoryGuard("filter", config, held_rows(lightcurves))

    def one(target):
        lc = guard(lc_rows(target))
        flux = highpass_lightcurve(
            lc["time"].to_numpy(), lc["flux"].to_numpy(), opts["cutoff"], opts["width"], opts["n_protect"]
        )
        return lc.drop(columns="target").assign(flux=flux)

    results, status = run_stage(status["target"], "filter", freeing(one), upstream=status)
    # this function's hold on the input goes before the output is stacked: a workflow job passes the batch's
    # table straight from read_table, so it is freed here instead of sitting beside two copies of itself
    del one, lc_rows, guard, lightcurves
    release_freed_memory(force=True)
    return stack(results), status


def frequencies_batch(lightcurves: pd.DataFrame, status: pd.DataFrame, config: dict):
    """Pulsation modes of every target; ``unsuitable`` if none passes the S/N limit."""
    config = settings(config)
    lc_rows, guard = TargetRows(lightcurves), MemoryGuard("frequencies", config, held_rows(lightcurves))

    def one(target):
        lc = guard(lc_rows(target))
        if is_kepler_and_tess(lc):  # Kepler + TESS: the modes come from Kepler (phasemod.timedelays.joint)
            lc = lc[lc["sector"] < 0]
        try:
            td = config["timedelays"]
            return find_modes(lc["time"], lc["flux"], config["frequencies"], td["segment_length"],
                              td["min_orbital_period"])
        except NoModes as exc:
            raise Unsuitable(str(exc)) from None

    results, status = run_stage(status["target"], "frequencies", freeing(one), upstream=status)
    return stack(results), status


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
    guard = MemoryGuard("timedelays", config, held_rows(lightcurves))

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

    results, status = run_stage(status["target"], "timedelays", freeing(one), upstream=status)
    return stack(results), stack(infos), status
