"""Time delays from the phases of pulsation modes in light-curve segments.

Paper Sect 2.2.1 (after Murphy et al. 2014): the light curve is cut into
segments of length Delta t (default 10 d); in each, the amplitudes and phases
of all modes are fitted together at fixed frequencies by linear least squares;
a phase change Delta phi of mode j becomes the delay
``tau = -Delta phi / (2 pi nu_j)`` (DESIGN.md sign convention: tau > 0 means
the light arrives late), and the modes' delays are averaged with weights
``1 / sigma_tau^2``.

Phase model in every fit: ``A cos(2 pi nu (t - t_ref) + phi)``, with one
reference time ``t_ref`` for the whole light curve, so that the phases of all
segments are directly comparable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from phasemod.constants import DAY, KEPLER_LC_CADENCE

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Segment:
    """One light-curve segment: the slice of points it holds and its time range [d]."""

    start: float
    end: float
    first: int
    stop: int

    @property
    def n_points(self) -> int:
        return self.stop - self.first


def make_segments(time, segment_length=10.0, min_coverage=0.5, cadence=KEPLER_LC_CADENCE, origin=None):
    """Cut a sorted time series into consecutive segments of equal length.

    Parameters
    ----------
    time : array_like
        Sorted time stamps [d].
    segment_length : float, optional
        Delta t [d].
    min_coverage : float, optional
        Minimum fraction of the segment's cadences that must hold data;
        emptier segments (gaps, quarter ends) are skipped.
    cadence : float, optional
        Sampling interval [d], to turn a point count into coverage.
    origin : float, optional
        Start of the first segment [d]; the first time stamp by default.

    Returns
    -------
    list of Segment
    """
    time = np.asarray(time, dtype=float)
    if segment_length <= 0:
        raise ValueError("segment length must be positive")
    origin = time[0] if origin is None else float(origin)
    n_seg = int(np.floor((time[-1] - origin) / segment_length)) + 1
    starts = origin + segment_length * np.arange(n_seg + 1)
    bounds = np.searchsorted(time, starts)
    needed = min_coverage * segment_length / cadence
    segments = []
    for k in range(n_seg):
        first, stop = int(bounds[k]), int(bounds[k + 1])
        if stop - first >= max(needed, 3):
            segments.append(Segment(starts[k], starts[k] + segment_length, first, stop))
    return segments


def fit_phases(time, flux, freqs, t_ref):
    """Fit all modes at fixed frequencies by linear least squares.

    Parameters
    ----------
    time, flux : array_like
        Times [d] and flux [mmag].
    freqs : array_like
        Mode frequencies [c/d].
    t_ref : float
        Phase reference time [d].

    Returns
    -------
    amp, phase, amp_err, phase_err : numpy.ndarray
        Amplitudes [mmag] and phases [rad] of ``A cos(2 pi nu (t - t_ref) + phi)``
        with 1-sigma errors from the least-squares covariance scaled by the
        residual variance.
    """
    time = np.asarray(time, dtype=float)
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    arg = TWO_PI * np.multiply.outer(time - t_ref, freqs)
    design = np.hstack([np.cos(arg), np.sin(arg), np.ones((time.size, 1))])
    coef, _, rank, _ = np.linalg.lstsq(design, flux, rcond=None)
    n_par = design.shape[1]
    if rank < n_par or time.size <= n_par:
        raise np.linalg.LinAlgError("segment cannot resolve the modes (rank-deficient fit)")
    resid = flux - design @ coef
    sigma2 = resid @ resid / (time.size - n_par)
    cov = np.linalg.inv(design.T @ design) * sigma2
    m = freqs.size
    a, b = coef[:m], coef[m : 2 * m]
    var_a, var_b = np.diag(cov)[:m], np.diag(cov)[m : 2 * m]
    cov_ab = cov[np.arange(m), m + np.arange(m)]
    # A cos(x + phi) = A cos(phi) cos(x) - A sin(phi) sin(x)  ->  a = A cos phi, b = -A sin phi
    amp = np.hypot(a, b)
    phase = np.arctan2(-b, a)
    amp_err = np.sqrt((a * a * var_a + b * b * var_b + 2 * a * b * cov_ab) / amp**2)
    phase_err = np.sqrt((b * b * var_a + a * a * var_b - 2 * a * b * cov_ab) / amp**4)
    return amp, phase, amp_err, phase_err


def wrap_phase(phase):
    """Wrap angles [rad] to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(phase, dtype=float), TWO_PI)


def weighted_mean_delay(tau, tau_err, axis=0):
    """Inverse-variance weighted mean of per-mode delays and its error [s].

    NaN entries (modes not measured in a segment) carry no weight.
    """
    w = np.where(np.isfinite(tau) & np.isfinite(tau_err) & (tau_err > 0), 1.0 / tau_err**2, 0.0)
    tau = np.where(w > 0, tau, 0.0)
    wsum = np.sum(w, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum(w * tau, axis=axis) / wsum, 1.0 / np.sqrt(wsum)


def measure_time_delays(time, flux, freqs, segment_length=10.0, min_coverage=0.5, t_ref=None, reference_phases=None,
                        extra_freqs=()):
    """Per-mode and weighted-mean time delays of a light curve.

    Parameters
    ----------
    time, flux : array_like
        High-passed light curve: times [d], flux [mmag], sorted by time.
    freqs : array_like
        Mode frequencies [c/d] (from the full light curve, kept fixed).
    segment_length : float, optional
        Delta t [d].
    min_coverage : float, optional
        See :func:`make_segments`.
    t_ref : float, optional
        Phase reference time [d]; the mid-point of the data by default.
    reference_phases : array_like, optional
        Phases [rad] of the modes over the full light curve (same ``t_ref``);
        fitted here if not given.  Delays are measured against them, so each
        mode's delays scatter about zero when there is no orbit.
    extra_freqs : array_like, optional
        Frequencies [c/d] fitted in every segment alongside the modes but not
        reported: unresolved partners of the modes, whose own phases follow
        the orbit too, so that they neither leak into the modes' phases nor
        must be subtracted with a fixed phase.

    Returns
    -------
    pandas.DataFrame
        Long format, one row per (mode, segment) plus the weighted mean:
        ``mode`` (mode index as a string, or ``"mean"``), ``frequency`` [c/d]
        (NaN for the mean), ``time`` (mean time of the segment's points) [d],
        ``segment_start``, ``segment_end`` [d], ``n_points``, ``tau`` [s],
        ``tau_err`` [s], ``amplitude`` [mmag] (NaN for the mean).
    """
    time = np.asarray(time, dtype=float)
    flux = np.asarray(flux, dtype=float)
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    t_ref = 0.5 * (time[0] + time[-1]) if t_ref is None else float(t_ref)
    if reference_phases is None:
        _, reference_phases, _, _ = fit_phases(time, flux, freqs, t_ref)
    segments = make_segments(time, segment_length, min_coverage)
    if not segments:
        raise ValueError("no segment has enough data for time delays")
    n_seg, m = len(segments), freqs.size
    extra = np.atleast_1d(np.asarray(extra_freqs, dtype=float))
    fitted = np.concatenate([freqs, extra])
    dphi = np.full((n_seg, m), np.nan)
    dphi_err = np.full((n_seg, m), np.nan)
    amp = np.full((n_seg, m), np.nan)
    mids = np.empty(n_seg)
    for k, seg in enumerate(segments):
        sl = slice(seg.first, seg.stop)
        mids[k] = time[sl].mean()
        try:
            a, ph, _, ph_err = fit_phases(time[sl], flux[sl], fitted, t_ref)
        except np.linalg.LinAlgError:
            continue
        amp[k], dphi[k], dphi_err[k] = a[:m], wrap_phase(ph[:m] - reference_phases), ph_err[:m]
    # Unwrap along time so that delays growing past half a pulsation cycle stay continuous.
    good = np.isfinite(dphi)
    for j in range(m):
        dphi[good[:, j], j] = np.unwrap(dphi[good[:, j], j])
    tau = -dphi / (TWO_PI * freqs) * DAY
    tau_err = dphi_err / (TWO_PI * freqs) * DAY
    mean_tau, mean_err = weighted_mean_delay(tau, tau_err, axis=1)

    base = {
        "time": mids,
        "segment_start": [s.start for s in segments],
        "segment_end": [s.end for s in segments],
        "n_points": [s.n_points for s in segments],
    }
    frames = [
        pd.DataFrame({"mode": str(j), "frequency": freqs[j], **base, "tau": tau[:, j], "tau_err": tau_err[:, j], "amplitude": amp[:, j]})
        for j in range(m)
    ]
    frames.append(pd.DataFrame({"mode": "mean", "frequency": np.nan, **base, "tau": mean_tau, "tau_err": mean_err, "amplitude": np.nan}))
    table = pd.concat(frames, ignore_index=True)
    table = table[np.isfinite(table["tau"])].reset_index(drop=True)
    table.attrs["t_ref"] = t_ref
    table.attrs["segment_length"] = float(segment_length)
    return table


# --------------------------------------------------------------------------
# Choosing the segment length (paper Sect 2.2.1, Fig 1)
# --------------------------------------------------------------------------
def _mean_curve(delays, exclude=None):
    modes = delays[(delays["mode"] != "mean") & (delays["mode"] != exclude)]
    tau = modes.pivot(index="time", columns="mode", values="tau")
    err = modes.pivot(index="time", columns="mode", values="tau_err")
    m, e = weighted_mean_delay(tau.to_numpy(), err.to_numpy(), axis=1)
    good = np.isfinite(m) & np.isfinite(e)
    return tau.index.to_numpy()[good], m[good], e[good]


def shared_by_modes(delays: pd.DataFrame, freq: float, mode_noise: dict | None = None) -> float:
    """How much of a periodicity at ``freq`` [c/d] survives leaving out any one mode.

    An orbit moves every mode alike; a beat of an unresolved pair lives in
    one mode.  Returns the smallest ratio, over the modes, of the amplitude at
    ``freq`` of the weighted-mean delays without that mode to the amplitude
    with all modes (1 for a perfectly shared signal; ~0 for a single mode's
    beat).  With a single mode there is nothing to compare and 1 is returned.
    With ``mode_noise`` (the per-mode noise levels of :func:`incoherent_spectrum`)
    the sign-blind combination is compared instead (two pulsators, whose
    modes move in antiphase and whose weighted mean can cancel).
    """
    from phasemod.photometry import spectrum

    names = [m for m in delays["mode"].unique() if m != "mean"]
    if len(names) < 2:
        return 1.0
    if mode_noise is not None:
        z2 = {name: (_mode_amplitudes(delays, name, [freq])[0] / mode_noise[name]) ** 2 for name in names}
        full = np.sqrt(np.mean(list(z2.values())))
        return float(min(np.sqrt(np.mean([v for k, v in z2.items() if k != name])) / full for name in names))
    t, m, e = _mean_curve(delays)
    full = spectrum.amplitude_at(t, m, freq, weights=1 / e**2)
    ratios = []
    for name in names:
        t, m, e = _mean_curve(delays, exclude=name)
        ratios.append(spectrum.amplitude_at(t, m, freq, weights=1 / e**2) / full if t.size > 2 else 0.0)
    return float(min(ratios))


def _mode_amplitudes(delays: pd.DataFrame, name: str, freqs) -> np.ndarray:
    """Amplitude spectrum [s] of one mode's delays at ``freqs`` [c/d] (direct sums: a few thousand at most)."""
    from phasemod.photometry import spectrum

    rows = delays[delays["mode"] == name]
    return np.atleast_1d(spectrum.amplitude_at(rows["time"].to_numpy(), rows["tau"].to_numpy(), np.asarray(freqs),
                                               weights=1 / rows["tau_err"].to_numpy() ** 2))


def incoherent_spectrum(delays: pd.DataFrame, fmin: float, fmax: float, oversample: int = 10):
    """Sign-blind combination of the modes' delay spectra: ``Z(f) = sqrt(mean_j (A_j(f) / <A_j>)^2)``.

    Each mode's amplitude spectrum ``A_j`` is divided by its own mean over
    the range, so every mode weighs by its signal-to-noise.  Unlike the
    spectrum of the weighted-mean delays, ``Z`` keeps an orbit whose modes
    move in antiphase (two pulsators, PB2), at the price of a lower S/N for
    one pulsating star (no coherent sqrt(n) gain).

    Returns
    -------
    grid : numpy.ndarray
        Frequencies [c/d].
    z : numpy.ndarray
        Combined normalised amplitude (dimensionless; ~1.1 for pure noise).
    mode_noise : dict
        Each mode's mean amplitude [s] over the range (for :func:`shared_by_modes`).
    """
    from phasemod.photometry import spectrum

    names = [m for m in pd.unique(delays["mode"]) if m != "mean"]
    grid = spectrum.frequency_grid(_mean_curve(delays)[0], fmin, fmax, oversample=oversample)
    power, noise = np.zeros(grid.size), {}
    for name in names:
        amp = _mode_amplitudes(delays, name, grid)
        noise[name] = float(np.mean(amp))
        power += (amp / noise[name]) ** 2
    return grid, np.sqrt(power / max(len(names), 1)), noise


def dominant_period(delays: pd.DataFrame, pmin=None, pmax=None, oversample=10, n_peaks=5, min_shared=0.5,
                    incoherent=True):
    """Strongest periodicity of the weighted-mean delays that all modes share.

    The ``n_peaks`` highest local maxima of the spectrum are tried in turn; the
    first one that survives leaving out any single mode (:func:`shared_by_modes`
    >= ``min_shared``) is returned, so a beat signal confined to one mode is
    not taken for an orbit.  With ``incoherent`` (and two or more modes) the
    sign-blind combination of the modes' spectra (:func:`incoherent_spectrum`)
    is searched the same way, and its peak wins if its S/N is higher: the
    delays of two pulsators in one orbit are in antiphase, and their weighted
    mean can cancel.

    Parameters
    ----------
    delays : pandas.DataFrame
        Output of :func:`measure_time_delays`.
    pmin, pmax : float, optional
        Period range [d]; by default from twice the segment length (the
        segments' Nyquist limit) to the data span.

    Returns
    -------
    period : float
        Period of the peak [d] (NaN if no peak is shared).
    amplitude : float
        Its amplitude [s].
    snr : float
        Amplitude over the mean amplitude of the spectrum in the range (a
        robust noise level: it includes beat signals the formal errors miss),
        of the weighted-mean or of the sign-blind spectrum, whichever won;
        0 if no peak is shared.
    """
    from phasemod.photometry import spectrum

    t, tau, err = _mean_curve(delays)
    span = t[-1] - t[0]
    seg = delays.attrs.get("segment_length", 10.0)
    pmin = 2.0 * seg if pmin is None else pmin
    pmax = span if pmax is None else pmax
    grid, amp = spectrum.amplitude_spectrum(t, tau, fmin=1.0 / pmax, fmax=1.0 / pmin, oversample=oversample, weights=1 / err**2)
    noise = np.mean(amp)
    best = (np.nan, 0.0, 0.0)
    for k in _highest_maxima(amp, n_peaks):
        if shared_by_modes(delays, grid[k]) >= min_shared:
            best = (1.0 / grid[k], float(amp[k]), float(amp[k] / noise))
            break
    if not incoherent or delays.loc[delays["mode"] != "mean", "mode"].nunique() < 2:
        return best
    # two pulsators: modes in antiphase can cancel in the mean, not in the sign-blind combination
    grid, z, mode_noise = incoherent_spectrum(delays, 1.0 / pmax, 1.0 / pmin, oversample=oversample)
    for k in _highest_maxima(z, n_peaks):
        if shared_by_modes(delays, grid[k], mode_noise=mode_noise) >= min_shared:
            if z[k] / np.mean(z) > best[2]:
                best = (1.0 / grid[k], float(spectrum.amplitude_at(t, tau, grid[k], weights=1 / err**2)),
                        float(z[k] / np.mean(z)))
            break
    return best


def _highest_maxima(values: np.ndarray, n: int) -> np.ndarray:
    """Indices of the ``n`` highest local maxima of ``values``, highest first."""
    is_max = np.r_[values[0] > values[1], (values[1:-1] > values[:-2]) & (values[1:-1] >= values[2:]),
                   values[-1] > values[-2]]
    return np.flatnonzero(is_max)[np.argsort(-values[is_max])][:n]


def largest_phase_gap(mid_times, porb):
    """Largest gap [in orbital phase, 0-1] between segment mid-times folded on ``porb``."""
    phase = np.sort(np.mod(np.asarray(mid_times, dtype=float) / porb, 1.0))
    return float(np.max(np.diff(np.concatenate([phase, [phase[0] + 1.0]]))))


def choose_segment_length(
    time, porb, default=10.0, min_length=None, max_phase_gap=0.1, short_eta=0.25, floor=1.0, step=0.01
):
    """Segment length [d] suited to an orbit of period ``porb``.

    * Short orbits (``default / porb > short_eta``): shorten the segments to
      ``porb * short_eta``, but not below ``min_length`` (the reciprocal of the
      smallest separation of the modes used, so that each segment still
      resolves them) nor below ``floor``.
    * Otherwise, if folding the default segments on ``porb`` leaves a phase gap
      larger than ``max_phase_gap`` (a segment length commensurate with the
      orbit, the paper's Fig 1: 10.00 d against 9.92 d at P = 40 d), take the
      length closest to the default, between 0.85 and 1.15 times it, that
      covers the orbit best.

    Parameters
    ----------
    time : array_like
        Light-curve time stamps [d].
    porb : float
        Orbital period estimate [d].
    default : float, optional
        The configured segment length [d].
    min_length : float, optional
        Shortest length the mode separations allow [d].

    Returns
    -------
    length : float
        Chosen segment length [d].
    reason : str
        Why (empty when the default was kept).
    """
    time = np.asarray(time, dtype=float)
    lower = max(floor, min_length or 0.0)
    if default / porb > short_eta and default > lower:
        length = max(lower, porb * short_eta)
        return float(length), f"short orbit (P = {porb:.3g} d): segments shortened to {length:.3g} d"

    def gap(length):
        mids = time[0] + length * (np.arange(int((time[-1] - time[0]) / length)) + 0.5)
        return largest_phase_gap(mids, porb)

    if gap(default) <= max_phase_gap:
        return float(default), ""
    lengths = default + np.concatenate([[0.0], np.ravel(np.column_stack([-1, 1]) * np.arange(step, 0.15 * default, step)[:, None])])
    lengths = lengths[lengths >= lower]
    gaps = np.array([gap(x) for x in lengths])
    ok = np.flatnonzero(gaps <= max_phase_gap)
    best = lengths[ok[0]] if ok.size else lengths[np.argmin(gaps)]
    return float(best), (
        f"segment length {default:g} d nearly commensurate with P = {porb:.4g} d "
        f"(phase gap {gap(default):.2f}); using {best:.3f} d (gap {gap(best):.2f})"
    )


# --------------------------------------------------------------------------
# Spurious beat signals of unresolved mode pairs (paper Sect 3.1.2)
# --------------------------------------------------------------------------
def remove_beat_signals(delays: pd.DataFrame, modes: pd.DataFrame, snr_min=4.0, shared_snr=2.5):
    """Find and prewhiten beat signals from each mode's own delays.

    Two modes closer than 1 / segment length beat: the stronger one's phase
    (and so its delay) oscillates at their difference frequency.  For every
    used mode with an unresolved partner (any pick, used or not, closer than
    1 / segment length), its delay spectrum is evaluated at the beat frequency
    ``|nu_j - nu_k|``.  The signal is removed only if it is significant there
    (S/N >= ``snr_min`` against the mean amplitude of that mode's delay
    spectrum) and *no other mode* shows the same frequency (S/N < ``shared_snr``
    in each of them): an orbit moves every mode, and the partner of a mode in
    a binary is often the orbit's own phase-modulation sidelobe, whose "beat"
    is the orbital frequency.  A sinusoid at the beat frequency is then fitted
    to that mode's delays and subtracted, and the weighted mean recomputed.

    Parameters
    ----------
    delays : pandas.DataFrame
        Output of :func:`measure_time_delays`.
    modes : pandas.DataFrame
        Frequency table with ``frequency`` and ``use`` columns, in the mode
        order of ``delays`` (mode ``"j"`` is the j-th used row).

    Returns
    -------
    delays : pandas.DataFrame
        Corrected copy (weighted mean recomputed).
    actions : list of dict
        One record per prewhitened beat: mode, partner frequency, beat
        frequency [c/d], amplitude [s], S/N.
    """
    from phasemod.photometry import spectrum

    seg = float(delays.attrs.get("segment_length", 10.0))
    used = modes[modes["use"]].reset_index(drop=True)
    all_freqs = modes["frequency"].to_numpy()
    out = delays.copy()
    per_mode = {m: g for m, g in out.groupby("mode") if m != "mean"}

    def snr_at(sel, freq):
        t, tau, w = sel["time"].to_numpy(), sel["tau"].to_numpy(), 1 / sel["tau_err"].to_numpy() ** 2
        _, amp = spectrum.amplitude_spectrum(t, tau, fmin=0.0, fmax=0.5 / seg, oversample=2, weights=w)
        return spectrum.amplitude_at(t, tau, freq, weights=w) / np.mean(amp)

    actions = []
    for j, row in used.iterrows():
        key = str(j)
        if key not in per_mode:
            continue
        sel = per_mode[key]
        t, tau, err = sel["time"].to_numpy(), sel["tau"].to_numpy(), sel["tau_err"].to_numpy()
        partners = all_freqs[(np.abs(all_freqs - row["frequency"]) < 1.0 / seg) & (all_freqs != row["frequency"])]
        for partner in partners:
            beat = abs(partner - row["frequency"])
            if beat < 1.0 / (t[-1] - t[0]) or beat > 0.5 / seg:
                continue  # slower than the data span (a drift) or beyond the segments' Nyquist limit
            snr = snr_at(sel.assign(tau=tau), beat)
            if snr < snr_min or any(snr_at(g, beat) >= shared_snr for m, g in per_mode.items() if m != key):
                continue
            arg = 2 * np.pi * beat * (t - t.mean())
            design = np.column_stack([np.cos(arg), np.sin(arg)]) / err[:, None]
            coef = np.linalg.lstsq(design, tau / err, rcond=None)[0]
            tau = tau - (design @ coef) * err
            actions.append(
                {"mode": key, "partner": float(partner), "beat_frequency": float(beat), "amplitude": float(np.hypot(*coef)), "snr": float(snr)}
            )
        out.loc[sel.index, "tau"] = tau
    if actions:
        out = _recompute_mean(out)
    return out, actions


def _recompute_mean(delays: pd.DataFrame) -> pd.DataFrame:
    modes = delays[delays["mode"] != "mean"]
    mean = delays[delays["mode"] == "mean"].set_index("time")
    tau = modes.pivot(index="time", columns="mode", values="tau")
    err = modes.pivot(index="time", columns="mode", values="tau_err")
    m, e = weighted_mean_delay(tau.to_numpy(), err.to_numpy(), axis=1)
    new = pd.Series(m, index=tau.index)
    mean = mean.assign(tau=new.reindex(mean.index).to_numpy(), tau_err=pd.Series(e, index=tau.index).reindex(mean.index).to_numpy())
    out = pd.concat([modes, mean.reset_index()[delays.columns]], ignore_index=True)
    out.attrs.update(delays.attrs)
    return out


def resolved_modes(freqs, amplitudes, length: float, factor: float = 1.5) -> np.ndarray:
    """The strongest modes that segments ``length`` [d] long resolve from each other.

    Greedy by amplitude: a mode is kept if it is at least ``factor / length``
    [c/d] from every mode already kept (the phases of a pair closer than
    ~1/length cannot be told apart in one segment).

    Returns
    -------
    numpy.ndarray
        Sorted indices into ``freqs``.
    """
    freqs, amplitudes = np.asarray(freqs, dtype=float), np.asarray(amplitudes, dtype=float)
    keep = []
    for k in np.argsort(-amplitudes, kind="stable"):
        if all(abs(freqs[k] - freqs[j]) >= factor / length for j in keep):
            keep.append(int(k))
    return np.array(sorted(keep), dtype=int)


def adaptive_time_delays(
    time, flux, freqs, t_ref, reference_phases, segment_length=10.0, min_coverage=0.5, min_segments=10,
    auto_segment=True, snr_min=5.0, floor=1.0, amplitudes=None, short_eta=0.25, partners=None,
    min_partner_ratio=0.1,
):
    """Time delays with the segment length adapted to the orbit they show.

    1. Delays with the configured segment length; the strongest periodicity
       between 2 segment lengths and the data span.
    2. Short orbits alias at that length, so the delays are measured again
       with short segments and searched between their Nyquist limit and 2
       configured segment lengths.  Without ``amplitudes`` this is done only
       if every pair of modes is resolved by segments shorter than half the
       configured length (1.5 / smallest separation, at least ``floor``);
       with ``amplitudes`` the short segments are ``short_eta`` times the
       configured length (at least ``floor``) and only the strongest modes
       they resolve are used (:func:`resolved_modes`).
    3. If the more significant of the two peaks has S/N >= ``snr_min``, the
       segment length for that period follows
       :func:`choose_segment_length`, and the delays are measured again.
       With ``amplitudes``, an orbit that wants segments shorter than the
       closest pair of modes allows gets them: the weaker mode of each pair
       those segments do not resolve is left out (and subtracted from the
       light curve at its global amplitude and phase).

    Parameters
    ----------
    time, flux : array_like
        Light curve [d], [mmag] (weaker modes already subtracted if wanted).
    freqs, reference_phases : array_like
        Frequencies [c/d] and full-light-curve phases [rad] of the used modes.
    t_ref : float
        Phase reference time [d].
    amplitudes : array_like, optional
        Their full-light-curve amplitudes [mmag]; switch on the choice of
        resolved modes for short segments.
    partners : pandas.DataFrame, optional
        Picks not used for delays (``frequency``, ``amplitude``, ``phase``
        at ``t_ref``), still in ``flux``.  For every segment length, a pick
        that the segments do not resolve from a measured mode (closer than
        1 / length) but can still separate from it (at least 0.5 / length
        away), and that has at least ``min_partner_ratio`` of its amplitude,
        is fitted in every segment with the modes (:func:`measure_time_delays`
        ``extra_freqs``): subtracting it with its global phase would leave
        its own phase modulation beating in the mode's phases and bias the
        delays low.  The other picks are subtracted at their global amplitude
        and phase.

    Returns
    -------
    delays : pandas.DataFrame
        As :func:`measure_time_delays`; ``mode`` keeps the index into
        ``freqs`` when modes are left out.
    info : dict
        ``segment_length`` [d], ``segment_reason``, ``period_estimate`` [d],
        ``period_snr``, ``modes_left_out`` (indices into ``freqs``).
    """
    from phasemod.photometry.frequencies import sinusoids

    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    reference_phases = np.atleast_1d(np.asarray(reference_phases, dtype=float))

    amps = np.ones(freqs.size) if amplitudes is None else np.asarray(amplitudes, dtype=float)
    others = partners if partners is not None and len(partners) else None

    def measure(length, subset=None):
        subset = np.arange(freqs.size) if subset is None else np.asarray(subset)
        rest = np.setdiff1d(np.arange(freqs.size), subset)
        # modes left out, and picks neither fitted with the modes nor part of them, are subtracted
        sub_f, sub_a, sub_p = [freqs[rest]], [amps[rest]], [reference_phases[rest]]
        extra = np.zeros(0)
        if others is not None:
            fit_it = fitted_partners(others, freqs[subset], amps[subset], length, min_partner_ratio)
            extra = others["frequency"].to_numpy()[fit_it]
            kept = others[~fit_it]
            sub_f.append(kept["frequency"].to_numpy())
            sub_a.append(kept["amplitude"].to_numpy())
            sub_p.append(kept["phase"].to_numpy())
        sub_f, sub_a, sub_p = (np.concatenate(x) for x in (sub_f, sub_a, sub_p))
        f = flux - sinusoids(time, sub_f, sub_a, sub_p, t_ref) if sub_f.size else flux
        table = measure_time_delays(
            time, f, freqs[subset], segment_length=length, min_coverage=min_coverage, t_ref=t_ref,
            reference_phases=reference_phases[subset], extra_freqs=extra,
        )
        table.attrs["partners_fitted"] = [float(x) for x in extra]
        if rest.size:
            labels = {str(j): str(k) for j, k in enumerate(subset)}
            table["mode"] = table["mode"].map(lambda m: labels.get(m, m))
        return table

    delays = measure(segment_length)
    info = {"segment_length": float(segment_length), "segment_reason": "", "period_estimate": np.nan,
            "period_snr": np.nan, "modes_left_out": [], "partners_fitted": delays.attrs.get("partners_fitted", [])}
    if not auto_segment or (delays["mode"] == "mean").sum() < min_segments:
        return delays, info
    span = time[-1] - time[0]
    best = dominant_period(delays)
    sep = np.diff(np.sort(freqs))
    min_length = 1.0 / sep.min() if sep.size else floor
    if amplitudes is not None:
        short = max(floor, short_eta * segment_length)
        short_subset = resolved_modes(freqs, amplitudes, short)
    else:
        short, short_subset = max(floor, 1.5 * min_length), None
    if short < 0.5 * segment_length:
        short_delays = measure(short, short_subset)
        if (short_delays["mode"] == "mean").sum() >= min_segments:
            candidate = dominant_period(short_delays, pmin=2.0 * short, pmax=min(2.0 * segment_length, span))
            if candidate[2] > best[2]:
                best = candidate
    porb, _, snr = best
    info.update(period_estimate=porb, period_snr=snr)
    if not snr >= snr_min:
        return delays, info
    subset = None
    if amplitudes is not None and segment_length / porb > short_eta and porb * short_eta < min_length:
        length = max(floor, porb * short_eta)
        subset = resolved_modes(freqs, amplitudes, length, factor=1.0)
        reason = (f"short orbit (P = {porb:.3g} d): segments shortened to {length:.3g} d, leaving out "
                  f"{freqs.size - subset.size} mode(s) they do not resolve")
        info["modes_left_out"] = [int(k) for k in np.setdiff1d(np.arange(freqs.size), subset)]
    else:
        length, reason = choose_segment_length(time, porb, segment_length, min_length=min_length, floor=floor,
                                               short_eta=short_eta)
    if length != segment_length:
        delays = measure(length, subset)
    info.update(segment_length=length, segment_reason=reason, partners_fitted=delays.attrs.get("partners_fitted", []))
    return delays, info


def fitted_partners(others: pd.DataFrame, freqs, amps, length, min_ratio, cadence=KEPLER_LC_CADENCE):
    """Which picks of ``others`` to fit in every segment with the modes ``freqs`` [c/d] of amplitudes ``amps``.

    A pick is fitted if segments ``length`` [d] long do not resolve it from a
    mode (closer than 1 / length) but can still separate the two (at least
    0.5 / length apart), and it has at least ``min_ratio`` of that mode's
    amplitude (see :func:`adaptive_time_delays`).  Picks are taken strongest
    first, and none within 0.5 / length of a mode or of a partner already
    taken (a phase-modulation sidelobe of a partner belongs to the partner),
    and none where the mode or the pick is within 1 / length of a multiple of
    the Nyquist frequency ``0.5 / cadence``.

    Returns
    -------
    numpy.ndarray of bool
        One flag per row of ``others``.
    """
    f = others["frequency"].to_numpy()
    a = others["amplitude"].to_numpy()
    freqs, amps = np.asarray(freqs, dtype=float), np.asarray(amps, dtype=float)
    out = np.zeros(f.size, bool)
    taken = list(freqs)
    # within 1 / length of a multiple of the Nyquist frequency, a segment's near-regular sampling
    # mixes a frequency with its reflection: no partner is fitted there
    nyq = 0.5 / cadence
    clear = np.abs(f - nyq * np.round(f / nyq)) >= 1.0 / length
    clear_mode = np.abs(freqs - nyq * np.round(freqs / nyq)) >= 1.0 / length
    for k in np.argsort(-a, kind="stable"):
        sep = np.abs(f[k] - freqs)
        wanted = clear[k] and np.any((sep < 1.0 / length) & (sep >= 0.5 / length) & (a[k] >= min_ratio * amps)
                                     & clear_mode)
        if wanted and np.all(np.abs(f[k] - np.array(taken)) >= 0.5 / length):
            out[k] = True
            taken.append(f[k])
    return out
