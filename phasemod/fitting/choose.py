"""Which orbit fit a detected binary gets (paper Sect 4): PB1 or PB2, with or without RVs.

The policy, in order:

1. Two pulsators (PB2) are tried when the ``pb2`` setting asks for it
   (``true``), or when it is ``auto`` and the per-mode delays split into two
   groups in antiphase (:func:`phasemod.fitting.pb2.assign_modes`); a
   targets-table ``pulsators`` of 1 or 2 overrides the setting for that star.
2. An automatic (``auto``) PB2 split that cannot be made or fitted falls back
   to one star and says why (``note``); a PB2 that was asked for raises.
3. One star with RV files (``rv1``/``rv2``) gets the joint time-delay + RV fit.
4. Otherwise the delays-only fit.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pandas as pd

from phasemod.fitting import pb2
from phasemod.fitting.engine import fit_joint, fit_orbit
from phasemod.fitting.result import FitResult

__all__ = ["FIT_SETTINGS", "FitChoice", "pb2_wanted", "fit_target"]

log = logging.getLogger("phasemod")

# The ``fit`` settings that choose the fit rather than run it.
FIT_SETTINGS = ("include_long_period", "rv_jitter", "pb2", "pb2_min_significance")


def pb2_wanted(pb2_setting, pulsators=None):
    """Whether to fit two pulsators: True (must), False (never) or None (decide from the delays).

    Parameters
    ----------
    pb2_setting : {"auto", True, False}
        The ``fit.pb2`` setting.
    pulsators : int, optional
        The targets table's ``pulsators`` (1 or 2) for an observed star; it overrides the setting.
    """
    if pulsators is not None and np.isfinite(float(pulsators)):
        return int(pulsators) == 2
    return {True: True, False: False}.get(pb2_setting)


@dataclass
class FitChoice:
    """The fit a target got: its result, the PB2 mode assignment (if any) and why a PB2 guess was dropped."""

    result: FitResult
    assignment: pd.DataFrame | None = None
    note: str = ""


def _mode_split(delays, want, min_significance, target):
    """The PB2 assignment of the modes, or None when one star explains them (``want`` None: auto)."""
    modes = [m for m in pd.unique(delays["mode"].astype(str)) if m != "mean"] if "mode" in delays else []
    if want is False or len(modes) < 2:
        return None
    try:
        assignment = pb2.assign_modes(delays, min_significance=min_significance)
    except (pb2.PB2Error, ValueError, np.linalg.LinAlgError):
        if want:
            raise
        return None  # auto: no usable per-mode delays, fit one star
    if not ((assignment["star"] == 1).any() and (assignment["star"] == 2).any()):
        if want:
            raise pb2.PB2Error(f"{target}: pulsators = 2 but the delays show modes of only one star")
        return None
    return assignment


def fit_target(delays: pd.DataFrame, fit: dict, *, seed: int, target: str, m1: float,
               rv1=None, rv2=None, pulsators=None) -> FitChoice:
    """Fit one detected binary with the fit the policy above chooses.

    Parameters
    ----------
    delays : pandas.DataFrame
        The target's per-mode and mean delays.
    fit : dict
        The ``fit`` settings (:func:`phasemod.config.settings`).
    seed, target : int, str
        Seed of the target's random draws.
    m1 : float
        Primary mass [Msun].
    rv1, rv2 : pandas.DataFrame, optional
        RVs (time, rv, rv_err [km/s]) of star 1 and star 2.
    pulsators : int, optional
        The targets table's ``pulsators`` of an observed star.

    Returns
    -------
    FitChoice
    """
    want = pb2_wanted(fit["pb2"], pulsators)
    sig = float(fit["pb2_min_significance"])
    # every run setting reaches every kind of fit
    run = {k: v for k, v in fit.items() if k not in FIT_SETTINGS}
    run.update(seed=int(seed), target=target, m1=float(m1))
    assignment = _mode_split(delays, want, sig, target)
    note = ""
    if assignment is not None:
        try:
            result, assignment = pb2.fit_pb2(delays, rv1=rv1, rv2=rv2, min_significance=sig,
                                             rv_jitter=bool(fit["rv_jitter"]), **run)
            return FitChoice(result, assignment)
        except Exception as exc:  # noqa: BLE001 - an automatic PB2 guess must not cost the orbit
            if want:
                raise
            note = f"automatic PB2 split not fitted ({type(exc).__name__}: {exc}); one star fitted"
            log.warning("%s: %s", target, note)
    if rv1 is not None or rv2 is not None:
        return FitChoice(fit_joint(delays, rv1=rv1, rv2=rv2, rv_jitter=bool(fit["rv_jitter"]), **run), note=note)
    return FitChoice(fit_orbit(delays, **run), note=note)
