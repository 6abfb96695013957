"""Phase modulation with or without amplitude modulation: an orbit or a beat?

An orbit delays the light of a pulsation: its phase is modulated and its
amplitude is not (to first order in ``2 pi nu a sin i / c``; the paper's
Sect 2).  A weak unresolved neighbour at ``nu + delta`` (a rotational
multiplet component, a close mode, a combination frequency) beats with the
mode: the phase *and* the relative amplitude of the sum oscillate at
``delta``, with equal amplitudes (``r`` radians and ``r`` as a fraction, for
a neighbour of relative amplitude ``r``).  Several modes of one star split by
the same rotation beat at the same frequency, so the weighted-mean delays
show a periodicity common to several modes, indistinguishable from an orbit
by the delays alone.  Their amplitudes tell them apart:
:func:`modulation_at` measures, per mode, the phase modulation [rad] and
the relative amplitude modulation at one frequency from the segments'
phases and amplitudes, and :func:`beat_signature` combines the modes: the
ratio of amplitude to phase modulation (~1 for a beat, ~0 for an orbit)
and the significance of the amplitude modulation.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.photometry import spectrum

__all__ = ["modulation_at", "beat_signature"]

SECONDS_PER_DAY = 86400.0


def _sinusoid_fit(t, y, sigma, frequency):
    """Weighted fit of offset, gradient, cos and sin at ``frequency``; (cos, sin), their covariance."""
    span = max(float(np.ptp(t)), 1e-9)
    arg = 2.0 * np.pi * frequency * t
    design = np.column_stack([np.ones_like(t), (t - t.mean()) / span, np.cos(arg), np.sin(arg)])
    w = 1.0 / sigma**2
    normal = design.T @ (design * w[:, None])
    coef = np.linalg.solve(normal, design.T @ (w * y))
    resid = y - design @ coef
    # errors scaled by the reduced chi^2 where above 1: other signals in the curve are noise here
    red = max(1.0, float(np.sum(w * resid**2)) / max(t.size - 4, 1))
    return coef[2:], np.linalg.inv(normal)[2:, 2:] * red


def modulation_at(delays: pd.DataFrame, frequency: float, window_cycles: float = 10.0) -> pd.DataFrame:
    """Each mode's phase and amplitude modulation at ``frequency`` [c/d].

    Parameters
    ----------
    delays : pandas.DataFrame
        A :func:`~phasemod.timedelays.segments.measure_time_delays` table with
        per-mode rows carrying ``frequency`` [c/d], ``time`` [d], ``tau`` [s],
        ``tau_err`` [s] and ``amplitude`` (any unit: it is taken relative to
        the mode's median).
    frequency : float
        Modulation frequency [c/d].
    window_cycles : float
        Half-width, in resolution elements 1 / span, of the window around
        ``frequency`` whose mean amplitude is the amplitude modulation's
        local noise (the innermost 2 elements left out).

    Returns
    -------
    pandas.DataFrame
        One row per mode: ``mode``, ``nu`` [c/d], ``pm`` and ``pm_err``
        (amplitude of the phase modulation, ``2 pi nu tau``, and its 1-sigma
        error [rad]), ``pm_snr2`` (its chi^2 against zero, 2 degrees of
        freedom: the mode's share of the peak), ``am`` (relative amplitude
        modulation, dimensionless) and ``am_snr`` (``am`` over the mean
        amplitude of the amplitude modulation's spectrum near
        ``frequency``: a slow wander of the amplitude raises both, a beat only
        ``am``).  Empty if the table has no ``amplitude`` column or no
        per-mode rows of 8 segments or more.
    """
    columns = ["mode", "nu", "pm", "pm_err", "pm_snr2", "am", "am_snr"]
    if "amplitude" not in delays.columns or "mode" not in delays.columns:
        return pd.DataFrame(columns=columns)
    rows = []
    per_mode = delays[delays["mode"].astype(str) != "mean"]
    for name, group in per_mode.groupby(per_mode["mode"].astype(str), sort=True):
        group = group[np.isfinite(group["tau"]) & np.isfinite(group["tau_err"]) & (group["tau_err"] > 0)
                      & np.isfinite(group["amplitude"]) & (group["amplitude"] > 0)]
        if len(group) < 8:
            continue
        t = group["time"].to_numpy(float)
        nu = float(group["frequency"].iloc[0])
        to_rad = 2.0 * np.pi * nu / SECONDS_PER_DAY
        phase, phase_err = group["tau"].to_numpy(float) * to_rad, group["tau_err"].to_numpy(float) * to_rad
        amp = group["amplitude"].to_numpy(float)
        rel = amp / np.median(amp) - 1.0
        cp, cov_p = _sinusoid_fit(t, phase, phase_err, frequency)
        # the amplitudes weighted like the phases (white noise moves both alike, in radians and as a fraction)
        w = 1.0 / phase_err**2
        span = float(np.ptp(t))
        rel = rel - np.polyval(np.polyfit(t - t.mean(), rel, 1, w=np.sqrt(w)), t - t.mean())
        offsets = np.arange(-window_cycles, window_cycles + 0.1, 0.5) / span
        near = frequency + offsets[(np.abs(offsets) >= 2.0 / span) & (frequency + offsets > 0.5 / span)]
        am = spectrum.amplitude_at(t, rel, frequency, weights=w)
        noise = float(np.mean(spectrum.amplitude_at(t, rel, near, weights=w))) if near.size else np.nan
        rows.append({
            "mode": name, "nu": nu,
            "pm": float(np.hypot(*cp)), "pm_err": float(np.sqrt(0.5 * np.trace(cov_p))),
            "pm_snr2": float(cp @ np.linalg.solve(cov_p, cp)),
            "am": float(am), "am_snr": float(am / noise) if noise > 0 else np.nan,
        })
    return pd.DataFrame(rows, columns=columns)


def beat_signature(delays: pd.DataFrame, frequency: float, am_snr_min: float = 4.0, am_ratio_min: float = 0.5) -> dict:
    """How much of the phase modulation at ``frequency`` [c/d] is a beat's.

    A mode is *beat-like* at ``frequency`` when its amplitude modulation is
    a peak there (``am_snr >= am_snr_min`` against its own spectrum nearby)
    as large as a beat's (``am >= am_ratio_min * pm``: a beat moves the
    amplitude, as a fraction, as much as the phase in radians).  The modes
    are weighted by their share of the phase modulation (``pm_snr2``), so
    that a mode whose amplitude swings for other reasons (a frequency near
    the Nyquist frequency, a wandering amplitude) but that carries little of
    the peak does not veto an orbit the other modes show.

    Returns
    -------
    dict
        ``fraction`` (share of the phase modulation's chi^2 in beat-like
        modes, 0-1; NaN without segment amplitudes), ``n_modes``,
        ``beat_modes`` (their names), ``table`` (:func:`modulation_at`'s).
    """
    table = modulation_at(delays, frequency)
    if table.empty or not np.isfinite(table["pm_snr2"]).any() or table["pm_snr2"].sum() <= 0:
        return {"fraction": np.nan, "n_modes": int(len(table)), "beat_modes": [], "table": table}
    beat = (table["am_snr"] >= am_snr_min) & (table["am"] >= am_ratio_min * table["pm"])
    fraction = float(table.loc[beat, "pm_snr2"].sum() / table["pm_snr2"].sum())
    return {"fraction": fraction, "n_modes": int(len(table)), "beat_modes": table.loc[beat, "mode"].tolist(),
            "table": table}
