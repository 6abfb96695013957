"""Kepler + TESS time delays: Kepler's frequencies held, the TESS phases measured against them.

A Kepler-field star re-observed by TESS has a gap of 5-10 yr between the
missions.  Fitting frequencies over the whole baseline picks one of many
fringes of the window (spacing 1 / 10 yr); instead (issue 17, item 4):

1. the high-passed light curve's Kepler part gives the modes and their
   delays exactly as the survey measures a Kepler star
   (:func:`phasemod.timedelays.hound.find_modes`, :func:`~phasemod.timedelays.hound.target_time_delays`);
2. the TESS part is cut into segments and each used mode's phase is measured
   at the Kepler frequency against the Kepler phase (same ``t_ref``);
3. the cycle count across the gap: each mode's TESS delays are known only
   modulo its period 1/nu (the phase wraps).  A mode's statistical
   extrapolation error is ``frequency_err x gap`` cycles, which must be well
   below one (``max_cycle_error``); the whole cycles each mode has slipped
   (the orbit moves the star by far more than 1/nu over the gap: Kepler's
   frequencies absorb the orbit's slope) are found together, as the shifts of
   whole periods that bring every mode's TESS delays to one common delay (a
   vernier: each mode wraps at its own 1/nu), and the choice must be clear
   (the next best costs ``min_margin`` times more chi-square);
4. the result is one delay table (``instrument`` = ``kepler`` or ``tess``) for
   the orbit fit, which carries a zero point per instrument (different
   passbands shift a mode's phase; :mod:`phasemod.fitting.instruments`) and a
   common gradient term.

Nothing here fits an orbit (that is :mod:`phasemod.fitting`'s, a later stage).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.config import settings
from phasemod.constants import DAY
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.timedelays.hound import find_modes, target_time_delays
from phasemod.timedelays.segments import measure_time_delays, weighted_mean_delay

__all__ = ["joint_time_delays", "tess_delays_against_kepler", "is_kepler_and_tess", "cycle_shifts"]


def is_kepler_and_tess(lc) -> bool:
    """True for a light curve with Kepler points (``sector`` -1) and TESS points (``sector`` >= 1)."""
    if "sector" not in lc:
        return False
    sector = np.asarray(lc["sector"], dtype=float)
    return bool((sector < 0).any() and (sector >= 1).any())


def cycle_shifts(tau, tau_err, freqs, max_shift: int = 6):
    """Whole periods to add to each mode's delay so that all agree (the cycle count across a gap).

    Parameters
    ----------
    tau, tau_err : array_like
        One delay per mode [s] (e.g. each mode's mean TESS delay against Kepler), and its error.
    freqs : array_like
        Mode frequencies [c/d]: mode j's delay is known modulo ``86400 / freqs[j]`` s.
    max_shift : int, optional
        Largest shift of the strongest-weighted mode tried [periods].

    Returns
    -------
    shifts : numpy.ndarray of int
        Periods added to each mode.
    common : float
        The common delay [s] after the shifts (weighted mean).
    chi2 : float
        Chi-square of the modes about it.
    margin : float
        Chi-square of the next-best choice over the best (large: unambiguous). One mode
        alone fits any count: margin 1.
    """
    tau, err, freqs = (np.asarray(x, dtype=float) for x in (tau, tau_err, freqs))
    if tau.size < 2:  # nothing to compare with: every count fits
        return np.zeros(tau.size, dtype=int), float(tau[0]) if tau.size else np.nan, 0.0, 1.0
    period = DAY / freqs
    w = 1.0 / err**2
    ref = int(np.argmax(w))
    trials = []
    for k0 in range(-max_shift, max_shift + 1):
        target = tau[ref] + k0 * period[ref]
        n = np.rint((target - tau) / period).astype(int)
        shifted = tau + n * period
        mean = float(np.sum(w * shifted) / np.sum(w))
        chi2 = float(np.sum(w * (shifted - mean) ** 2))
        trials.append((chi2, k0, n, mean))
    trials.sort(key=lambda x: x[0])
    best, second = trials[0], trials[1]
    margin = second[0] / best[0] if best[0] > 0 else (np.inf if second[0] > 0 else 1.0)
    return best[2], best[3], best[0], float(margin)


def joint_time_delays(time, flux, sector, config=None, max_cycle_error: float = 0.1, min_margin: float = 10.0,
                      tess_segment_length: float | None = None):
    """Time delays of a Kepler + TESS light curve, on Kepler's frequencies and phases.

    Parameters
    ----------
    time, flux : array_like
        The light curve, BJD - 2400000 [d] and flux [mmag] (not yet high-passed).
    sector : array_like
        TESS sector of each point, -1 for Kepler points (the light curve's ``sector`` column).
    config : mapping, optional
        Survey settings (any subset; :func:`phasemod.config.settings` fills in the rest).
    max_cycle_error : float, optional
        Largest extrapolation error ``frequency_err x gap`` [cycles] of a mode kept for TESS.
    min_margin : float, optional
        Smallest chi-square ratio of the next-best cycle count over the best.
    tess_segment_length : float, optional
        Segment length of the TESS delays [d]; by default the Kepler delays' (chosen as the survey does).

    Returns
    -------
    delays : pandas.DataFrame
        The Kepler delays (as the survey's) and the TESS delays of the modes kept, long format
        (``mode`` index or ``"mean"``), with an ``instrument`` column (``kepler``, ``tess``).
    modes : pandas.DataFrame
        Kepler's frequency table, with per used mode ``gap`` [d], ``cycle_error`` [cycles],
        ``cycle_shift`` [periods added to its TESS delays] and ``tess_kept``.
    info : dict
        The Kepler delays' info (segment length, ...) and ``cycle_chi2``, ``cycle_margin``,
        ``cycle_count_unambiguous``, ``tess_segment_length``.

    Raises
    ------
    ValueError
        No Kepler or no TESS points; no mode's cycle count is safe across the gap.
    """
    cfg = settings(config)
    time, flux = np.asarray(time, dtype=float), np.asarray(flux, dtype=float)
    sector = np.asarray(sector)
    kepler = sector < 0
    if kepler.all() or not kepler.any():
        raise ValueError("joint_time_delays needs Kepler points (sector -1) and TESS points (sector >= 1)")
    f = cfg["filter"]
    hp = highpass_lightcurve(time, flux, f["cutoff"], f["width"], f["n_protect"])
    td = cfg["timedelays"]
    tk, fk = time[kepler], hp[kepler]
    modes = find_modes(tk, fk, cfg["frequencies"], td["segment_length"], td["min_orbital_period"])
    kdelays, info = target_time_delays(tk, fk, modes, td)
    return tess_delays_against_kepler(time, hp, sector, modes, kdelays, info, td, max_cycle_error, min_margin,
                                      tess_segment_length)


def tess_delays_against_kepler(time, flux, sector, modes, kepler_delays, info, timedelays: dict,
                               max_cycle_error: float = 0.1, min_margin: float = 10.0,
                               tess_segment_length: float | None = None):
    """Steps 2-4 of :func:`joint_time_delays`, from Kepler's modes and delays already measured.

    ``flux`` is high-passed; ``modes``, ``kepler_delays`` and ``info`` are what
    :func:`~phasemod.timedelays.hound.find_modes` and
    :func:`~phasemod.timedelays.hound.target_time_delays` gave for the Kepler points.
    Returns as :func:`joint_time_delays`.
    """
    time, hp, sector = np.asarray(time, dtype=float), np.asarray(flux, dtype=float), np.asarray(sector, dtype=float)
    kepler = sector < 0
    td = timedelays
    kdelays = kepler_delays
    t_ref = float(modes["t_ref"].iloc[0])
    used = modes[modes["use"]].reset_index()
    left_out = set(info.get("modes_left_out", []))
    measured = ~used["frequency"].isin(left_out)

    tt, ft = time[~kepler], hp[~kepler]
    gap = float(np.median(tt) - t_ref)
    cycle_error = used["frequency_err"].to_numpy() * abs(gap)
    kept = measured.to_numpy() & (cycle_error < max_cycle_error)
    if not kept.any():
        raise ValueError(f"no mode's frequency is precise enough to count cycles across the {gap:.0f}-d gap "
                         f"(smallest frequency_err x gap: {cycle_error.min():.3g} cycles >= {max_cycle_error})")
    seg = float(tess_segment_length or info["segment_length"])
    freqs = used.loc[kept, "frequency"].to_numpy()
    tdel = measure_time_delays(tt, ft, freqs, segment_length=seg, min_coverage=td["min_coverage"], t_ref=t_ref,
                               reference_phases=used.loc[kept, "phase"].to_numpy())
    per_mode = tdel[tdel["mode"] != "mean"].copy()
    # within TESS each mode's delays move by far less than half its period: unwrap them about their median
    period = DAY / freqs
    idx = per_mode["mode"].astype(int).to_numpy()
    med = per_mode.groupby("mode")["tau"].median()
    centre = med.reindex(per_mode["mode"]).to_numpy()
    per_mode["tau"] = centre + (per_mode["tau"].to_numpy() - centre + 0.5 * period[idx]) % period[idx] - 0.5 * period[idx]
    # the cycle count across the gap, from each mode's mean TESS delay
    mean_tau, mean_err = [], []
    for j in range(freqs.size):
        rows = per_mode[idx == j]
        m, e = weighted_mean_delay(rows["tau"].to_numpy(), rows["tau_err"].to_numpy())
        mean_tau.append(m)
        mean_err.append(e)
    shifts, _, chi2, margin = cycle_shifts(mean_tau, mean_err, freqs)
    per_mode["tau"] = per_mode["tau"].to_numpy() + shifts[idx] * period[idx]
    # labels: the Kepler mode labels (index into the used modes, as the Kepler table has)
    labels = np.flatnonzero(kept).astype(str)
    per_mode["mode"] = labels[idx]
    per_mode["frequency"] = freqs[idx]
    means = []
    for (start, end), rows in per_mode.groupby(["segment_start", "segment_end"], sort=True):
        m, e = weighted_mean_delay(rows["tau"].to_numpy(), rows["tau_err"].to_numpy())
        means.append({"mode": "mean", "frequency": np.nan, "time": float(np.average(rows["time"])),
                      "segment_start": start, "segment_end": end, "n_points": int(rows["n_points"].iloc[0]),
                      **({"time_rms": float(rows["time_rms"].iloc[0])} if "time_rms" in rows.columns else {}),
                      "tau": m, "tau_err": e, "amplitude": np.nan})
    tess = pd.concat([per_mode, pd.DataFrame(means)], ignore_index=True)[list(tdel.columns)]
    delays = pd.concat([kdelays.assign(instrument="kepler"), tess.assign(instrument="tess")], ignore_index=True)

    out = modes.copy()
    for column, values in (("gap", np.full(kept.size, gap)), ("cycle_error", cycle_error),
                           ("cycle_shift", np.where(kept, 0, 0)), ("tess_kept", kept)):
        out[column] = pd.Series(dtype=float if column != "tess_kept" else bool)
        out.loc[used["index"].to_numpy(), column] = values
    out.loc[used["index"].to_numpy()[kept], "cycle_shift"] = shifts
    info = {**info, "tess_segment_length": seg, "cycle_chi2": chi2, "cycle_margin": margin,
            "cycle_count_unambiguous": bool(margin >= min_margin), "n_modes_tess": int(kept.sum())}
    return delays, out, info
