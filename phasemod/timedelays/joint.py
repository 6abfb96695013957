"""Kepler + TESS time delays: Kepler's frequencies held, the TESS phases measured against them.

A Kepler-field star re-observed by TESS has a gap of 5-10 yr between the
missions.  Fitting frequencies over the whole baseline picks one of many
fringes of the window (spacing 1 / 10 yr); instead (issue 17, item 4):

1. the high-passed light curve's Kepler part gives the modes and their
   delays exactly as the survey measures a Kepler star
   (:func:`phasemod.timedelays.hound.find_modes`, :func:`~phasemod.timedelays.hound.target_time_delays`);
2. the TESS part is cut into segments and each used mode's phase is measured
   at the Kepler frequency against the Kepler phase (same ``t_ref``), the other
   picks fitted in every segment (strong unresolved partners) or subtracted
   visit by visit (:func:`tess_light`), as Kepler's delays have them;
3. the cycle count across the gap: each mode's TESS delays are known only
   modulo its period 1/nu (the phase wraps).  A mode's statistical
   extrapolation error is ``frequency_err x gap`` cycles, which must be well
   below one (``max_cycle_error``); the whole cycles each mode has slipped
   (the orbit moves the star by far more than 1/nu over the gap: Kepler's
   frequencies absorb the orbit's slope) are found together, as the shifts of
   whole periods that bring every mode's TESS delays to one common delay (a
   vernier: each mode wraps at its own 1/nu), and the choice must be clear
   (the next best costs ``min_margin`` times more chi-square);
4. each mode's TESS delays get a zero point of their own where its frequency's
   error over the gap (or a passband offset) shifts them
   (:func:`phasemod.timedelays.zero_points.mode_zero_points`);
5. the result is one delay table (``instrument`` = ``kepler`` or ``tess``) for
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
from phasemod.photometry.cadence import fastest_cadence, piece_bounds
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.photometry.frequencies import nonlinear_fit, sinusoids
from phasemod.timedelays.adaptive import fitted_partners
from phasemod.timedelays.hound import find_modes, partners_and_sidelobes, target_time_delays
from phasemod.timedelays.segments import (
    delay_table,
    make_segments,
    measure_time_delays,
    weighted_mean_delay,
    wrap_phase,
)
from phasemod.timedelays.zero_points import mode_zero_points

__all__ = ["joint_time_delays", "tess_delays_against_kepler", "is_kepler_and_tess", "cycle_shifts", "tess_light",
           "tied_time_delays", "VISIT_GAP"]

#: Gap [d] that separates two TESS visits (runs of consecutive sectors: 1-d downlinks between them).
VISIT_GAP = 5.0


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


def tess_light(time, flux, modes, fitted, subtract, visit_gap: float = VISIT_GAP):
    """TESS flux minus the picks that are neither measured nor fitted in its segments, visit by visit.

    Kepler's delays are measured on the light curve less its unused picks (weaker modes,
    combinations) at their global amplitudes and phases; across the 5-10-yr gap those
    phases are not known (the orbit's delay and each frequency's error move them), so
    in TESS each visit (a run of consecutive sectors, split at gaps over ``visit_gap``)
    fits them again at their Kepler frequencies, together with every other pick it
    resolves (so that none leaks into another), and subtracts the ones in ``subtract``.
    Left in the light curve, they made the TESS segments' residuals, and so their delay
    errors, several times too large (issue 17: a 1.4-mmag mode 0.09 c/d from a used one
    left a 1.0-mmag residual for 0.3-mmag noise).

    Parameters
    ----------
    time, flux : numpy.ndarray
        The TESS points [d], high-passed flux [mmag].
    modes : pandas.DataFrame
        The frequency table (``frequency`` [c/d], ``amplitude`` [mmag]).
    fitted, subtract : numpy.ndarray of bool
        Per row of ``modes``: picks fitted in each visit (measured modes, partners fitted in
        the segments, ...), and those of them and others subtracted.
    visit_gap : float, optional
        [d].

    Returns
    -------
    numpy.ndarray
        The flux with the ``subtract`` picks taken out [mmag].
    """
    f = modes["frequency"].to_numpy(float)
    amp = modes["amplitude"].to_numpy(float)
    light = np.array(flux, dtype=float)
    candidates = np.flatnonzero(fitted | subtract)
    if not subtract.any():
        return light
    for piece in piece_bounds(time, visit_gap):
        t, y = time[piece], light[piece]
        span = t[-1] - t[0] if t.size > 1 else 0.0
        if span <= 0:
            continue
        # strongest first, each at least 1 / span from those taken: a visit fits what it resolves
        taken = []
        for k in candidates[np.argsort(-amp[candidates], kind="stable")]:
            if all(abs(f[k] - f[j]) >= 1.0 / span for j in taken):
                taken.append(k)
        taken = np.array(taken, dtype=int)
        sub = subtract[taken]
        if not sub.any() or t.size <= 2 * taken.size + 1:
            continue
        arg = 2.0 * np.pi * np.multiply.outer(t - t[0], f[taken])
        design = np.hstack([np.cos(arg), np.sin(arg), np.ones((t.size, 1))])
        coef, *_ = np.linalg.lstsq(design, y, rcond=None)
        m = taken.size
        light[piece] = y - np.cos(arg[:, sub]) @ coef[:m][sub] - np.sin(arg[:, sub]) @ coef[m:2 * m][sub]
    return light


def tied_time_delays(time, flux, freqs, reference_phases, ties, segment_length, min_coverage, t_ref, extra_freqs=()):
    """Per-mode delays of TESS segments in which each mode carries its unresolved Kepler neighbours.

    A pick closer to a mode than a segment resolves (and no partner the segments can fit) beats
    with it; Kepler's delays subtract it with its phase from the four Kepler years, but across the
    gap that phase is not known, and a TESS visit of one sector does not resolve it either (0.03 c/d
    in 27 d).  Its phase relative to its mode is known, though: the orbit delays both alike (their
    frequencies differ by far less than 1 / delay), so mode ``j`` is fitted in every segment as the
    template ``sum_k r_k cos(2 pi nu_k (t - t_ref) + psi_k + phi)`` over itself (``r = 1, psi = 0``)
    and its neighbours (``r_k = A_k / A_j``, ``psi_k = phi_k - phi_j`` from Kepler), one amplitude
    and one phase ``phi`` free, as :func:`~phasemod.timedelays.segments.fit_phases` fits one sinusoid.

    Parameters
    ----------
    time, flux : numpy.ndarray
        The TESS points [d], flux [mmag] (sorted).
    freqs, reference_phases : numpy.ndarray
        The modes [c/d] and their Kepler phases [rad] (``t_ref``).
    ties : list of list of (float, float, float)
        Per mode, its neighbours' (frequency [c/d], amplitude ratio, phase relative to the mode [rad]).
    segment_length, min_coverage, t_ref : float
        As :func:`~phasemod.timedelays.segments.measure_time_delays`.
    extra_freqs : array_like, optional
        Frequencies [c/d] fitted freely in every segment beside the modes.

    Returns
    -------
    pandas.DataFrame
        As :func:`~phasemod.timedelays.segments.measure_time_delays`.
    """
    freqs = np.asarray(freqs, dtype=float)
    extra = np.atleast_1d(np.asarray(extra_freqs, dtype=float))
    segments = make_segments(time, segment_length, min_coverage)
    if not segments:
        raise ValueError("no segment has enough data for time delays")
    n_seg, m = len(segments), freqs.size
    n_par = 2 * (m + extra.size) + 1
    amp, phase, phase_err = (np.full((n_seg, m), np.nan) for _ in range(3))
    for i, seg in enumerate(segments):
        t, y = time[seg.first:seg.stop], flux[seg.first:seg.stop]
        if t.size <= n_par:
            continue
        cos, sin = [], []
        for j in range(m):
            x = 2.0 * np.pi * freqs[j] * (t - t_ref)
            c, s_ = np.cos(x), np.sin(x)
            for f_k, r_k, psi_k in ties[j]:
                xk = 2.0 * np.pi * f_k * (t - t_ref) + psi_k
                c, s_ = c + r_k * np.cos(xk), s_ + r_k * np.sin(xk)
            cos.append(c)
            sin.append(s_)
        xe = 2.0 * np.pi * np.multiply.outer(t - t_ref, extra)
        design = np.column_stack([*cos, *sin, np.cos(xe), np.sin(xe), np.ones(t.size)])
        coef, _, rank, _ = np.linalg.lstsq(design, y, rcond=None)
        if rank < n_par:
            continue
        resid = y - design @ coef
        cov = np.linalg.inv(design.T @ design) * (resid @ resid / (t.size - n_par))
        a, b = coef[:m], coef[m:2 * m]
        var_a, var_b = np.diag(cov)[:m], np.diag(cov)[m:2 * m]
        cov_ab = cov[np.arange(m), m + np.arange(m)]
        amp[i] = np.hypot(a, b)
        phase[i] = np.arctan2(-b, a)
        phase_err[i] = np.sqrt((b * b * var_a + a * a * var_b - 2 * a * b * cov_ab) / amp[i] ** 4)
    dphi = np.where(np.isfinite(phase), wrap_phase(phase - np.asarray(reference_phases, dtype=float)), np.nan)
    return delay_table(time, segments, freqs, dphi, phase_err, amp, t_ref, segment_length)


def joint_time_delays(time, flux, sector, config=None, max_cycle_error: float = 0.1, min_margin: float = 10.0,
                      tess_segment_length: float | None = None, other_picks: bool = True,
                      per_mode_zero_points: bool = True):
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
    other_picks, per_mode_zero_points : bool, optional
        See :func:`tess_delays_against_kepler` (both on by default).

    Returns
    -------
    delays : pandas.DataFrame
        The Kepler delays (as the survey's) and the TESS delays of the modes kept, long format
        (``mode`` index or ``"mean"``), with an ``instrument`` column (``kepler``, ``tess``).
    modes : pandas.DataFrame
        Kepler's frequency table, with per used mode ``gap`` [d], ``cycle_error`` [cycles],
        ``cycle_shift`` [periods added to its TESS delays] and ``tess_kept``; with the per-mode
        zero points ``tess_offset``, ``tess_offset_err`` [s] (subtracted from its TESS delays)
        and ``tess_offset_free``.
    info : dict
        The Kepler delays' info (segment length, ...) and ``cycle_chi2``, ``cycle_margin``,
        ``cycle_count_unambiguous``, ``tess_segment_length``, ``n_modes_tess``,
        ``tess_partners_fitted`` (frequencies [c/d] fitted beside the modes in every TESS segment)
        and ``mode_zero_points`` (records of :func:`~phasemod.timedelays.zero_points.mode_zero_points`'
        table, None without them).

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
                                      tess_segment_length, other_picks, per_mode_zero_points)


def tess_delays_against_kepler(time, flux, sector, modes, kepler_delays, info, timedelays: dict,
                               max_cycle_error: float = 0.1, min_margin: float = 10.0,
                               tess_segment_length: float | None = None, other_picks: bool = True,
                               per_mode_zero_points: bool = True):
    """Steps 2-4 of :func:`joint_time_delays`, from Kepler's modes and delays already measured.

    ``flux`` is high-passed; ``modes``, ``kepler_delays`` and ``info`` are what
    :func:`~phasemod.timedelays.hound.find_modes` and
    :func:`~phasemod.timedelays.hound.target_time_delays` gave for the Kepler points.
    ``other_picks``: the picks not measured in TESS are fitted in its segments (strong
    unresolved partners, :func:`~phasemod.timedelays.adaptive.fitted_partners`, and used modes
    not kept for TESS), tied to their mode (picks a segment does not resolve from it:
    :func:`tied_time_delays`) or subtracted visit by visit (:func:`tess_light`); the orbit's
    sidelobes stay.  ``per_mode_zero_points``: the modes' TESS delays get zero points of their own where
    they need them (:func:`phasemod.timedelays.zero_points.mode_zero_points`; the table is
    ``info["mode_zero_points"]``, the modes table's ``tess_offset``, ``tess_offset_err`` [s] and
    ``tess_offset_free``).  Returns as :func:`joint_time_delays`.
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
    extra, ties = np.array([]), []
    if other_picks:
        extra, ties, ft = _other_picks(modes, used, kept, measured.to_numpy(), tt, ft, time[kepler], hp[kepler],
                                       td, seg)
    if any(ties):
        tdel = tied_time_delays(tt, ft, freqs, used.loc[kept, "phase"].to_numpy(), ties, seg, td["min_coverage"],
                                t_ref, extra)
    else:
        tdel = measure_time_delays(tt, ft, freqs, segment_length=seg, min_coverage=td["min_coverage"], t_ref=t_ref,
                                   reference_phases=used.loc[kept, "phase"].to_numpy(), extra_freqs=extra)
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
    zero_points = None
    if per_mode_zero_points:
        delays, zero_points = mode_zero_points(delays, out)
        rows = used["index"].to_numpy()[zero_points["mode"].astype(int).to_numpy()]
        for column, values in (("tess_offset", zero_points["offset"]), ("tess_offset_err", zero_points["offset_err"]),
                               ("tess_offset_free", zero_points["free"])):
            out[column] = pd.Series(dtype=float if column != "tess_offset_free" else object)
            out.loc[rows, column] = values.to_numpy()
    info = {**info, "tess_segment_length": seg, "cycle_chi2": chi2, "cycle_margin": margin,
            "cycle_count_unambiguous": bool(margin >= min_margin), "n_modes_tess": int(kept.sum()),
            "tess_partners_fitted": [float(x) for x in extra],
            "tess_neighbours_tied": [float(f) for tie in ties for f, _, _ in tie],
            "mode_zero_points": None if zero_points is None else zero_points.to_dict("records")}
    return delays, out, info


def _tie(tk, fk, modes, j, group):
    """(frequency, amplitude ratio, relative phase) of the picks ``group`` tied to mode ``j`` (rows of ``modes``).

    The extraction refines only the used modes' frequencies; a weaker pick keeps its
    prewhitening frequency, good to a few 1e-6 c/d, which over a 10-yr gap turns its phase
    relative to the mode by degrees.  The mode and its neighbours are fitted again together
    (non-linearly) on the Kepler points, the other picks subtracted at their fitted values.
    """
    f, a, ph = (modes[c].to_numpy(float) for c in ("frequency", "amplitude", "phase"))
    t_ref = float(modes["t_ref"].iloc[0])
    own = [j, *group]
    rest = np.setdiff1d(np.arange(f.size), own)
    values = fk - (sinusoids(tk, f[rest], a[rest], ph[rest], t_ref) if rest.size else 0.0)
    try:
        nf, na, nph, _, _ = nonlinear_fit(tk, values, f[own], a[own], ph[own], t_ref)
    except (np.linalg.LinAlgError, ValueError):
        nf, na, nph = f[own], a[own], ph[own]
    if not (np.all(np.isfinite(nf)) and np.all(np.abs(nf - f[own]) < 1.0 / max(np.ptp(tk), 1.0))):
        nf, na, nph = f[own], a[own], ph[own]  # the refit wandered: the extraction's values
    return [(float(nf[i]), float(na[i] / na[0]), float(nph[i] - nph[0])) for i in range(1, len(own))]


def _other_picks(modes, used, kept, measured, tt, ft, tk, fk, td, seg):
    """(frequencies fitted in every TESS segment beside the modes, ties, TESS flux less the picks subtracted).

    In every segment: used modes measured in Kepler but not kept for TESS (their frequencies are too
    loose to count cycles, still resolved modes) and the strong unresolved partners of the measured
    modes (as the Kepler delays fit them, with TESS's cadence).  Tied to a kept mode
    (:func:`tied_time_delays`): the other picks, and the used modes the segments leave out, within
    1 / segment length of it (weaker than it).  Subtracted visit by visit (:func:`tess_light`): the
    rest of the unused picks.  The orbit's sidelobes
    (:func:`~phasemod.timedelays.hound.partners_and_sidelobes`) stay.
    """
    # positions, not labels: a survey batch's modes keep the index of the batch's table
    rows = modes.index.get_indexer(used["index"].to_numpy())
    modes = modes.reset_index(drop=True)
    n = len(modes)
    is_used = np.zeros(n, bool)
    is_used[rows] = True
    span = float(tk.max() - tk.min()) if tk.size > 1 else 1.0
    # the picks' reflections are those of the Kepler data they were found in
    _, sidelobe = partners_and_sidelobes(modes, {**td, "segment_length": seg}, span, fastest_cadence(tk))
    loose = np.zeros(n, bool)
    loose[rows[measured & ~kept]] = True
    left_out = np.zeros(n, bool)
    left_out[rows[~measured]] = True
    others = ~is_used & ~sidelobe
    on = used[measured]
    partner = np.zeros(n, bool)
    if others.any():
        partner[np.flatnonzero(others)] = fitted_partners(
            modes[others], on["frequency"].to_numpy(float), on["amplitude"].to_numpy(float), seg,
            float(td["partner_min_ratio"]), cadence=fastest_cadence(tt))
    extra = loose | partner
    # picks within a segment's resolution of a kept mode (not fitted as partners): tied to that mode
    f, a, ph = (modes[c].to_numpy(float) for c in ("frequency", "amplitude", "phase"))
    kept_rows = rows[kept]
    groups = [[] for _ in kept_rows]
    tied = np.zeros(n, bool)
    for k in np.flatnonzero((others & ~partner) | left_out):
        sep = np.abs(f[kept_rows] - f[k])
        j = int(np.argmin(sep))
        if sep[j] < 1.0 / seg and a[k] < a[kept_rows[j]]:
            groups[j].append(k)
            tied[k] = True
    ties = [_tie(tk, fk, modes, kept_rows[j], group) if group else [] for j, group in enumerate(groups)]
    subtract = ((others & ~partner) | left_out) & ~tied
    fitted = np.zeros(n, bool)
    fitted[kept_rows] = True
    light = tess_light(tt, ft, modes, fitted | extra, subtract)
    return f[extra], ties, light
