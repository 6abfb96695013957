"""Per-mode phase zero points of the TESS delays of Kepler + TESS joint delays (issue 17, item 4).

The joint delays (:mod:`phasemod.timedelays.joint`) measure each mode's TESS
phases at its Kepler frequency against its Kepler phase.  Two things shift a
mode's TESS delays by a constant of its own: the frequency's error carried
over the 5-10-yr gap (``frequency_err x gap`` cycles, the cycle-count check's
``cycle_error``), and a passband phase offset (Kepler 420-900 nm, TESS
600-1000 nm: a mode's phase need not be the same in both; 1 degree at
20 c/d is 12 s).  The orbit is common to all modes, so those constants are
measured against the other modes' TESS delays, segment by segment:
:func:`mode_zero_points` fits them where they matter and takes them out, so
that the modes' TESS delays agree (the mode-consistency test of the detection,
the noise model and PB2 signs use the per-mode delays).  Their weighted mean,
the instrument's own zero point, is degenerate with the orbit across the gap
and is left to the orbit fit (:mod:`phasemod.fitting.instruments`).

This stage produces the delays, so the zero points are estimated here, where
:func:`phasemod.timedelays.joint.tess_delays_against_kepler` calls it (the
survey's time-delay stage and :func:`phasemod.analyse` both go through it).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from phasemod.constants import DAY
from phasemod.timedelays.segments import weighted_mean_delay

__all__ = ["mode_zero_points"]


def _two_way(tau, w, free, n_iter):
    """Offsets ``delta`` (0 where not ``free``) of ``tau[mode, segment] = c[segment] + delta[mode]``, and its chi^2."""
    big_w = w.sum(axis=1)
    delta = np.zeros(tau.shape[0])
    for _ in range(int(n_iter)):
        c = np.sum(w * (tau - delta[:, None]), axis=0) / np.maximum(w.sum(axis=0), 1e-300)
        new = np.where(free, np.sum(w * (tau - c[None, :]), axis=1) / big_w, 0.0)
        if free.all():
            new -= np.sum(big_w * new) / big_w.sum()
        done = np.max(np.abs(new - delta)) < 1e-9
        delta = new
        if done:
            break
    c = np.sum(w * (tau - delta[:, None]), axis=0) / np.maximum(w.sum(axis=0), 1e-300)
    return delta, float(np.sum(w * (tau - c[None, :] - delta[:, None]) ** 2))


def mode_zero_points(delays: pd.DataFrame, modes: pd.DataFrame, min_ratio: float = 1.0, instrument: str = "tess",
                     n_iter: int = 100, p_levels: float = 1e-3):
    """A zero point per mode for the TESS delays where the frequency's error across the gap calls for one.

    The joint delays (:func:`phasemod.timedelays.joint.joint_time_delays`) measure each mode's TESS
    phases at the Kepler frequency.  That frequency's error ``sigma_nu``, carried over the gap, shifts
    the mode's TESS delays by an unknown ``sigma_nu x gap / nu`` [d] of its own (the cycle-count
    check's ``cycle_error``, in cycles, over ``nu``), on top of any passband phase offset of the mode;
    the instrument's zero point in the fit takes only their weighted mean.  A mode gets a zero point of
    its own where that shift is not small against what its TESS delays measure:
    ``sigma_zp = cycle_error x 86400 / nu`` [s] at least ``min_ratio`` times the error of the mode's
    TESS level against the other modes (where it is smaller, the cycle count's "<< 1 cycle" holds at
    the data's precision, and an offset fitted would only add noise).  Where the modes' TESS levels
    disagree anyway (a passband offset on precise frequencies: the chi-square the offsets remove has a
    false-alarm probability below ``p_levels``), every mode gets one.

    The per-mode offsets are fitted to the TESS rows, ``tau[mode, segment] = c[segment] + delta[mode]``
    (the orbit is common to the modes, in ``c``), with ``delta = 0`` for the modes without one, or,
    where every mode has one, a weighted mean of zero (the common level stays the instrument's zero
    point).  The TESS delays of those modes are shifted by ``-delta`` and the TESS ``mean`` rows
    recomputed (their errors unchanged).

    Parameters
    ----------
    delays : pandas.DataFrame
        Joint delays (``mode``, ``instrument``, ``segment_start``, ``tau``, ``tau_err`` [s]).
    modes : pandas.DataFrame
        Their modes table (``frequency`` [c/d], ``use``, ``cycle_error`` [cycles], ``tess_kept``); the
        delays' mode labels index the used modes.
    min_ratio : float, optional
        ``sigma_zp`` over the level's error from which a mode gets its own zero point.
    instrument : str, optional
        The rows given per-mode zero points.
    n_iter : int, optional
        Alternating least-squares sweeps (the two-way fit converges in a few).
    p_levels : float, optional
        False-alarm probability of the levels' disagreement below which every mode gets a zero point.

    Returns
    -------
    delays : pandas.DataFrame
        A copy, the shifted modes' ``instrument`` rows and that instrument's ``mean`` rows changed.
    table : pandas.DataFrame
        One row per mode with TESS delays: ``mode``, ``frequency``, ``sigma_zp``, ``level_err``,
        ``offset``, ``offset_err`` [s] and ``free`` (given its own zero point).
    """
    out = delays.copy()
    used = modes[modes["use"].astype(bool)].reset_index(drop=True)
    sel = (out["instrument"] == instrument) & (out["mode"].astype(str) != "mean")
    rows = out[sel]
    labels = sorted(pd.unique(rows["mode"].astype(str)), key=int)
    seg = np.sort(pd.unique(rows["segment_start"]))
    tau = np.full((len(labels), seg.size), np.nan)
    w = np.zeros_like(tau)
    j_of = np.searchsorted(np.array(labels, dtype=int), rows["mode"].astype(int).to_numpy())
    k_of = np.searchsorted(seg, rows["segment_start"].to_numpy())
    tau[j_of, k_of] = rows["tau"].to_numpy(float)
    w[j_of, k_of] = 1.0 / rows["tau_err"].to_numpy(float) ** 2
    tau = np.where(w > 0, tau, 0.0)
    nu = used.loc[np.array(labels, dtype=int), "frequency"].to_numpy(float)
    sigma_zp = used.loc[np.array(labels, dtype=int), "cycle_error"].to_numpy(float) * DAY / nu
    big_w = w.sum(axis=1)
    # the error of a mode's TESS level against the others' (theirs combined in quadrature)
    level_err = np.sqrt(1.0 / big_w + 1.0 / np.maximum(big_w.sum() - big_w, 1e-300))
    free = sigma_zp >= min_ratio * level_err
    delta = np.zeros(len(labels))
    if len(labels) >= 2:
        if not free.all():  # do the levels disagree beyond their errors? (n_modes - 1 offsets remove chi^2)
            _, chi2_none = _two_way(tau, w, np.zeros(len(labels), bool), 1)
            _, chi2_all = _two_way(tau, w, np.ones(len(labels), bool), n_iter)
            if stats.chi2.sf(chi2_none - chi2_all, len(labels) - 1) < p_levels:
                free[:] = True
        if free.any():
            delta, _ = _two_way(tau, w, free, n_iter)
    else:
        free[:] = False
    shift = dict(zip(labels, delta))
    out.loc[sel, "tau"] = rows["tau"].to_numpy(float) - rows["mode"].astype(str).map(shift).to_numpy(float)
    # the instrument's mean rows again, from the shifted modes (same weights: same errors)
    shifted = out[sel]
    for start, group in shifted.groupby("segment_start"):
        m, _ = weighted_mean_delay(group["tau"].to_numpy(float), group["tau_err"].to_numpy(float))
        at = (out["instrument"] == instrument) & (out["mode"].astype(str) == "mean") & (out["segment_start"] == start)
        out.loc[at, "tau"] = m
    table = pd.DataFrame({"mode": labels, "frequency": nu, "sigma_zp": sigma_zp, "level_err": level_err,
                          "offset": delta, "offset_err": np.where(free, level_err, 0.0), "free": free})
    return out, table
