"""The hound for one star: modes, then time delays, exactly as the survey runs them.

The survey's frequency and time-delay stages (:mod:`phasemod.survey.stages`),
the whole-hound injections (:mod:`phasemod.detection.injection`) and the
one-star API (:func:`star_time_delays`) all call these functions with the
same settings (:func:`phasemod.config.settings`), so an injected orbit meets
the very hound that the survey's stars met.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.config import settings
from phasemod.constants import DAY, KEPLER_LC_CADENCE
from phasemod.photometry.cadence import fastest_cadence
from phasemod.photometry.filtering import highpass_lightcurve
from phasemod.photometry.frequencies import extract_frequencies, phase_modulation_sidelobes
from phasemod.timedelays import adaptive_time_delays, apply_noise_model, fitted_partners, remove_beat_signals
from phasemod.timedelays.segments import TRIG_CACHE_POINTS

__all__ = ["NoModes", "find_modes", "partners_and_sidelobes", "harmonic_amplitudes", "orbit_sidelobes", "neighbours", "delay_curve",
           "modulated_sinusoids",
           "MAX_SECOND_PASS_ERROR_GROWTH", "formal_error_growth",
           "MIRROR_AMPLITUDE_FACTOR", "MAX_SIDELOBE_RATIO", "target_time_delays", "filtered_star_delays", "star_time_delays"]


class NoModes(ValueError):
    """No pulsation mode passes the S/N limit in the search band: the star has no time delays."""


def find_modes(time, flux, frequencies: dict, segment_length: float, min_orbital_period: float | None = None
               ) -> pd.DataFrame:
    """Pulsation modes of a high-passed light curve (the survey's frequency stage).

    Parameters
    ----------
    time, flux : array_like
        BJD - 2400000 [d] and high-passed flux [mmag].
    frequencies : dict
        The ``frequencies`` settings (``fmin``, ``fmax`` [c/d], ``max_modes``,
        ``min_snr``, ``noise_width`` [c/d]).
    segment_length : float
        The configured segment length [d] (which close pairs count as resolved).
    min_orbital_period : float, optional
        ``timedelays.min_orbital_period`` [d]: picks that are the phase-modulation sidelobes of
        orbits this short or longer are never used as modes (default: the schema's).

    Returns
    -------
    pandas.DataFrame
        :func:`phasemod.photometry.frequencies.extract_frequencies`' table with
        a ``mode`` label ("0", "1", ...) and its ``t_ref`` [d] as a column.

    Raises
    ------
    NoModes
        No mode above ``min_snr`` in the band.
    """
    modes = extract_frequencies(
        np.asarray(time, dtype=float),
        np.asarray(flux, dtype=float),
        fmin=frequencies["fmin"],
        fmax=frequencies["fmax"],
        max_modes=frequencies["max_modes"],
        min_snr=frequencies["min_snr"],
        noise_width=frequencies["noise_width"],
        segment_length=segment_length,
        **({} if min_orbital_period is None else {"sidelobe_period": float(min_orbital_period)}),
    )
    if len(modes) == 0:
        raise NoModes(f"no mode above S/N {frequencies['min_snr']} in {frequencies['fmin']}-{frequencies['fmax']} c/d")
    return modes.assign(mode=np.arange(len(modes)).astype(str), t_ref=modes.attrs["t_ref"])


def partners_and_sidelobes(modes: pd.DataFrame, timedelays: dict, span: float, cadence: float = KEPLER_LC_CADENCE):
    """Which unused picks are strong unresolved partners, and which the orbit's own sidelobes.

    Parameters
    ----------
    modes : pandas.DataFrame
        The star's frequency table (``frequency`` [c/d], ``amplitude`` [mmag], ``use``).
    timedelays : dict
        The ``timedelays`` settings (``segment_length`` [d], ``partner_min_ratio``,
        ``min_orbital_period`` [d]).
    span : float
        Time span of the light curve [d] (sidelobe spacings agree to 1.5 / span).
    cadence : float, optional
        Sampling interval [d] of the data the picks come from (its Nyquist reflections:
        :func:`phasemod.photometry.cadence.fastest_cadence` of their time stamps).

    Returns
    -------
    near, sidelobe : numpy.ndarray of bool
        One flag per row: an unused pick 0.5-1 / segment_length from a used mode with at least
        ``partner_min_ratio`` of its amplitude (:func:`phasemod.timedelays.fitted_partners`);
        a phase-modulation sidelobe of a used mode or of such a partner
        (:func:`phasemod.photometry.frequencies.phase_modulation_sidelobes`).
    """
    use = modes["use"].to_numpy().astype(bool)
    used = modes[use]
    seg = float(timedelays["segment_length"])
    near = ~use & fitted_partners(modes, used["frequency"], used["amplitude"], seg,
                                  float(timedelays["partner_min_ratio"]), cadence)
    # Sidelobes are looked for out to 1 / min_orbital_period from each mode, not only within one
    # segment's resolution: an orbit shorter than the segments has its sidelobes further out, and
    # subtracting them would delete it from the delays of the short segments the orbit then gets.
    window = min(seg, float(timedelays["min_orbital_period"]))
    sidelobe = phase_modulation_sidelobes(modes.assign(use=use | near), window, tolerance=1.5 / span, cadence=cadence)
    return near, sidelobe


def harmonic_amplitudes(delays: pd.DataFrame, mode: str, porb: float, n_harmonics: int):
    """Amplitudes [s] of the harmonics ``k / porb`` (k = 1..n) in one mode's delays, unsmeared, and their errors [s].

    A least-squares fit of an offset, a slope and the n harmonics (cosine and sine) to the
    mode's delays with their errors; each amplitude is divided by the segments' smearing
    ``sinc(k segment_length / porb)`` (paper eq 12).  NaN where the mode has too few segments.
    """
    sel = delays[delays["mode"].astype(str) == mode]
    t, tau, err = (sel[c].to_numpy(float) for c in ("time", "tau", "tau_err"))
    ok = np.isfinite(tau) & np.isfinite(err) & (err > 0)
    t, tau, err = t[ok], tau[ok], err[ok]
    k = np.arange(1, int(n_harmonics) + 1)
    if t.size < 2 * k.size + 4:
        return np.full(k.size, np.nan), np.full(k.size, np.nan)
    arg = 2 * np.pi * np.multiply.outer(t - t.mean(), k / porb)
    design = np.column_stack([np.ones(t.size), t - t.mean(), np.cos(arg), np.sin(arg)]) / err[:, None]
    coef, *_ = np.linalg.lstsq(design, tau / err, rcond=None)
    cov = np.linalg.pinv(design.T @ design)
    c, s_ = coef[2 : 2 + k.size], coef[2 + k.size :]
    amp = np.hypot(c, s_)
    var = np.diag(cov)
    sd = np.sqrt(0.5 * (var[2 : 2 + k.size] + var[2 + k.size :]))
    smear = np.abs(np.sinc(k * float(delays.attrs.get("segment_length", 0.0)) / porb))
    smear = np.maximum(smear, 0.1)
    return amp / smear, sd / smear


#: A pick and its mirror image about a used mode (``2 nu_j - nu``) whose amplitudes agree within this
#: factor are that mode's two k-th sidelobes (:func:`orbit_sidelobes`).
MIRROR_AMPLITUDE_FACTOR = 1.5
#: ... if each is at most this fraction of the mode's amplitude (J1 / J0 = 0.5 at alpha ~ 1 rad).
MAX_SIDELOBE_RATIO = 0.5


def orbit_sidelobes(modes: pd.DataFrame, candidates, porb: float, window: float, tolerance: float,
                    delays: pd.DataFrame, max_harmonic: int = 5, factor: float = 3.0) -> np.ndarray:
    """Which candidate picks lie where, and as strong as, the orbit the delays show puts a used mode's sidelobes.

    The delays' own periodicity ``porb`` predicts the multiplets ``nu_j +- k / porb``
    (k = 1 .. ``max_harmonic``) of every used mode ``j``, with relative amplitudes
    ``J1(alpha_k) / J0 ~ alpha_k / 2 = pi nu_j a_k`` for a harmonic of amplitude
    ``a_k`` in that mode's delays (:func:`harmonic_amplitudes`, measured on the
    mode's own delays, so that the two stars of a PB2 each predict their own, or
    on the weighted mean, for a mode whose own sidelobes were both subtracted in
    the first pass and whose delays show no orbit any more).  A
    candidate pick at one of them (within ``tolerance`` x (1 + k) / 2 [c/d]) whose
    amplitude ratio to that mode lies within ``factor`` of the prediction (the
    prediction's own 2-sigma range widened so) is the orbit's signal, whatever else
    it might also be taken for (a chance match of a combination of two stronger
    picks is the common case: subtracting it at a fixed phase removes part of that
    mode's phase modulation, half of it for a first sidelobe).  A candidate is
    kept too where a pick lies at its mirror image ``2 nu_j - nu`` (the other
    side of the multiplet) with an amplitude within
    :data:`MIRROR_AMPLITUDE_FACTOR` of its own, and its amplitude ratio to the
    mode is at most :data:`MAX_SIDELOBE_RATIO`: the pair is that mode's phase
    modulation, whatever its delays still show.

    Parameters
    ----------
    modes : pandas.DataFrame
        The frequency table (``frequency`` [c/d], ``amplitude`` [mmag], ``use``).
    candidates : array_like of bool
        One flag per row: the picks to test (e.g. those about to be subtracted).
    porb : float
        Orbital period the delays show [d].
    window : float
        Only offsets below 1 / ``window`` [c/d] count (the segments' resolution or
        ``min_orbital_period``, as in :func:`partners_and_sidelobes`).
    tolerance : float
        Frequency match of a first sidelobe [c/d] (1.5 / span); the k-th harmonic
        is allowed (1 + k) / 2 times as much (the period estimate's error grows with k).
    delays : pandas.DataFrame
        The first pass's delays (mode ``"p"`` is the p-th used row of ``modes``).

    Returns
    -------
    numpy.ndarray of bool
        One flag per row of ``modes``.
    """
    f = modes["frequency"].to_numpy(float)
    amp = modes["amplitude"].to_numpy(float)
    use = modes["use"].to_numpy().astype(bool)
    out = np.zeros(f.size, bool)
    if not (np.isfinite(porb) and porb > 0):
        return out
    harmonics = np.arange(1, int(max_harmonic) + 1)
    used = np.flatnonzero(use)
    predicted = {}
    for i in np.flatnonzero(np.asarray(candidates, dtype=bool) & ~use):
        for p, j in enumerate(used):
            d = abs(f[i] - f[j])
            if d == 0 or d >= 1.0 / window:
                continue
            n = int(np.argmin(np.abs(d - harmonics / porb)))
            if abs(d - harmonics[n] / porb) >= tolerance * (1 + harmonics[n]) / 2:
                continue
            for key in (str(p), "mean"):
                if key not in predicted:
                    predicted[key] = harmonic_amplitudes(delays, key, porb, harmonics.size)
            ratio = amp[i] / amp[j]
            for key in (str(p), "mean"):
                a_k, sd_k = predicted[key][0][n], predicted[key][1][n]
                lo = np.pi * f[j] * max(a_k - 2 * sd_k, 0.0) / DAY / factor
                hi = np.pi * f[j] * (a_k + 2 * sd_k) / DAY * factor
                if np.isfinite(a_k) and lo <= ratio <= hi:
                    out[i] = True
            # Or its mirror image is there: a pick at nu_j -+ k / P of about the same strength.  Phase
            # modulation puts its k-th sidelobes on both sides of the mode, equally strong (to first order
            # in alpha); where the first pass subtracted both sidelobes of the strongest modes (the usual
            # case for a short orbit with large ones), their delays and the mean have lost the orbit and
            # predict nothing (rat012 of the oracle test: 0.0 and 0.5 of the orbit in the two strongest
            # modes).  A partner of the mode that happens to lie at k / P has no such twin.
            mirror = 2.0 * f[j] - f[i]
            twin = np.flatnonzero(~use & (np.abs(f - mirror) < tolerance * (1 + harmonics[n]) / 2))
            if (not out[i] and ratio <= MAX_SIDELOBE_RATIO and twin.size
                    and np.any(np.abs(np.log(amp[twin] / amp[i])) <= np.log(MIRROR_AMPLITUDE_FACTOR))):
                out[i] = True
            if out[i]:
                break
    return out


def neighbours(modes: pd.DataFrame, candidates, freqs, length: float) -> np.ndarray:
    """Which candidate picks lie within 1 / ``length`` [c/d] of one of the modes ``freqs`` [c/d] (unresolved by the segments)."""
    f = modes["frequency"].to_numpy(float)
    freqs = np.asarray(freqs, dtype=float)
    close = np.any(np.abs(f[:, None] - freqs[None, :]) < 1.0 / float(length), axis=1) if freqs.size else np.zeros(f.size, bool)
    return np.asarray(candidates, dtype=bool) & close


def delay_curve(time, delays: pd.DataFrame, porb: float = np.nan, mode: str = "mean", max_harmonic: int = 5):
    """The delays of one mode (or the weighted mean) as a curve at every time stamp [s].

    With an orbital period, the unsmeared harmonics ``k / porb`` of :func:`harmonic_amplitudes`
    (those below the segments' Nyquist frequency 0.5 / segment_length, at most
    ``max_harmonic``) plus an offset and a slope, evaluated at ``time``; without one
    (or with too few segments), the delays interpolated linearly between the segments
    (held constant beyond them).

    Parameters
    ----------
    time : array_like
        Time stamps [d].
    delays : pandas.DataFrame
        A delay table (``time`` [d], ``tau``, ``tau_err`` [s], ``mode``).
    porb : float, optional
        Orbital period the delays show [d].
    mode : str, optional
        Which mode's delays (``"mean"``: the weighted mean).

    Returns
    -------
    numpy.ndarray
        tau [s] at ``time``.
    """
    time = np.asarray(time, dtype=float)
    sel = delays[delays["mode"].astype(str) == mode].sort_values("time")
    sel = sel[np.isfinite(sel["tau"]) & np.isfinite(sel["tau_err"]) & (sel["tau_err"] > 0)]
    t, tau, err = (sel[c].to_numpy(float) for c in ("time", "tau", "tau_err"))
    length = float(delays.attrs.get("segment_length", 0.0))
    n = int(min(max_harmonic, np.floor(0.5 * porb / length))) if np.isfinite(porb) and porb > 0 and length > 0 else 0
    if n < 1 or t.size < 2 * n + 4:
        return np.interp(time, t, tau) if t.size else np.zeros(time.size)
    k = np.arange(1, n + 1)
    arg = 2 * np.pi * np.multiply.outer(t - t.mean(), k / porb)
    design = np.column_stack([np.ones(t.size), t - t.mean(), np.cos(arg), np.sin(arg)])
    coef, *_ = np.linalg.lstsq(design / err[:, None], tau / err, rcond=None)
    smear = np.maximum(np.abs(np.sinc(k * length / porb)), 0.1)
    coef[2:] = coef[2:] / np.concatenate([smear, smear])
    arg = 2 * np.pi * np.multiply.outer(time - t.mean(), k / porb)
    return np.column_stack([np.ones(time.size), time - t.mean(), np.cos(arg), np.sin(arg)]) @ coef


def modulated_sinusoids(time, freqs, amplitudes, phases, t_ref, tau):
    """Sinusoids of the global fit, phase-modulated by a delay curve, as the star's light really is.

    A pick fitted with a fixed phase over the whole light curve, ``A cos(2 pi nu (t - t_ref) + phi)``,
    is a mode whose light arrives with the orbit's delay ``tau(t)``: its complex amplitude over
    the whole data is the true one times ``M = < exp(-2 pi i nu tau) >``.  This returns
    ``Re[(A e^{i phi} / M) exp(2 pi i nu (t - t_ref - tau(t)))]`` summed over the picks.

    Parameters
    ----------
    time : array_like
        Time stamps [d].
    freqs, amplitudes, phases : array_like
        The picks' frequencies [c/d], amplitudes [mmag] and phases [rad] at ``t_ref``.
    t_ref : float
        Phase reference time [d].
    tau : array_like
        The delay at each time stamp [s] (:func:`delay_curve`).

    Returns
    -------
    numpy.ndarray
        Flux [mmag] at ``time``.
    """
    time = np.asarray(time, dtype=float)
    tau = np.asarray(tau, dtype=float) / DAY
    out = np.zeros(time.size)
    for nu, a, ph in zip(np.atleast_1d(freqs), np.atleast_1d(amplitudes), np.atleast_1d(phases)):
        modulation = np.exp(-2j * np.pi * nu * tau)
        z = a * np.exp(1j * ph) / np.mean(modulation)
        out += np.real(z * np.exp(2j * np.pi * nu * (time - t_ref)) * modulation)
    return out


#: Largest median (over the measured modes) ratio of a mode's median formal delay error in the second
#: pass to the first's for the second pass to be kept.  Subtracting a neighbour with the orbit's phase
#: modulation leaves less in the light curve than subtracting it at a fixed phase; a second pass whose
#: errors grow several times over has subtracted something that is not there (a wrong delay curve:
#: cal100080's grew 10-50 times).  Errors may grow a little where a sidelobe kept in the light curve
#: changes within a segment (a second sidelobe of an orbit 4 segments long: cov00010 of
#: benchmarks/bench_coverage.py, 1.8, with the better delays), so the limit is well above that.
MAX_SECOND_PASS_ERROR_GROWTH = 3.0


def formal_error_growth(first: pd.DataFrame, second: pd.DataFrame) -> float:
    """Median over the modes both tables measure of (median tau_err in ``second``) / (median tau_err in ``first``).

    1 when nothing changed; NaN-free (1.0 when no mode is in both).
    """
    ratios = []
    a = first[first["mode"].astype(str) != "mean"].groupby("mode")["tau_err"].median()
    b = second[second["mode"].astype(str) != "mean"].groupby("mode")["tau_err"].median()
    for mode in a.index.intersection(b.index):
        if np.isfinite(a[mode]) and a[mode] > 0 and np.isfinite(b[mode]):
            ratios.append(b[mode] / a[mode])
    return float(np.median(ratios)) if ratios else 1.0


def target_time_delays(time, flux, modes: pd.DataFrame, timedelays: dict):
    """Time delays of one star with automatic segment length and beat removal.

    1. The light curve minus the picks not used for delays (weaker modes and
       unresolved partners, at their global amplitudes and phases) is cut into
       segments of the configured length and the used modes' delays measured.
    2. If the delays show a significant periodicity, the segment length is
       adapted to it (:func:`phasemod.timedelays.adaptive_time_delays`); for a
       short orbit the weaker mode of each pair the shorter segments cannot
       resolve is left out (``modes_left_out``).
    3. Beat signals of unresolved pairs are prewhitened from the affected
       modes' delays (:func:`phasemod.timedelays.remove_beat_signals`).
    With ``modulated_neighbours``, the delays are measured a second time with the
    segments and modes of the first: no unused pick within 1 / segment length of a
    measured mode, and no mode left out, is subtracted at a fixed phase then (it
    carries the orbit too, and its phase-modulation sidelobes left behind would
    leak into that mode's delays).  A pick at ``nu_j +- k / P``
    of a used mode, for the period the first pass's delays show
    (:func:`orbit_sidelobes`), is the orbit's own sidelobe and stays in the light
    curve; any other such neighbour is subtracted phase-modulated by the first
    pass's mean delays (:func:`modulated_sinusoids`; the orbit's harmonics fitted to them,
    unsmeared, where they show one, else interpolated: :func:`delay_curve`).

    4. With ``noise_model``, each mode's errors become its effective errors
       (white scale and excess measured against the other modes,
       :func:`phasemod.timedelays.apply_noise_model`) and the mean is
       recomputed with them.

    Parameters
    ----------
    time, flux : array_like
        BJD - 2400000 [d] and high-passed flux [mmag].
    modes : pandas.DataFrame
        The star's frequency table (:func:`find_modes`).
    timedelays : dict
        The ``timedelays`` settings.

    Returns
    -------
    delays : pandas.DataFrame
        As :func:`phasemod.timedelays.measure_time_delays`.
    info : dict
        ``segment_length`` [d], ``segment_reason``, ``period_estimate`` [d],
        ``period_snr``, ``modes_left_out`` (their frequencies [c/d]),
        ``partners_fitted`` (frequencies [c/d] fitted with the modes in every
        segment), ``beats`` (list of dicts), ``sidelobes_from_orbit`` (picks kept as the
        orbit's sidelobes in the second pass) and ``neighbours_modulated`` (picks subtracted
        with the orbit's phase modulation) [c/d]; with the noise model the per-mode
        noise table is in ``delays.attrs["mode_noise"]``.
    """
    time, flux = np.asarray(time, dtype=float), np.asarray(flux, dtype=float)
    opts = timedelays
    t_ref = float(modes["t_ref"].iloc[0])
    used = modes[modes["use"]]
    seg = float(opts["segment_length"])
    span = time[-1] - time[0]
    # Picks that look like the orbit's phase-modulation sidelobes of a used mode, or of a strong
    # unresolved partner (fitted with the modes in every segment), stay in the light curve: they
    # are the orbit's signal.  The other unused picks go to adaptive_time_delays, which fits the
    # strong unresolved partners per segment and subtracts the rest.
    ratio = float(opts["partner_min_ratio"])
    _, sidelobe = partners_and_sidelobes(modes, opts, span, fastest_cadence(time))
    unused = ~modes["use"].to_numpy().astype(bool)

    def beat_free(delays, sidelobes):
        if not opts["remove_beats"]:
            return delays, []
        return remove_beat_signals(delays, modes.reset_index(drop=True), sidelobes=sidelobes)

    subtract = unused & ~sidelobe
    # the modes' cosines and sines on these time stamps, shared by both passes and every segment length
    columns = {} if time.size <= TRIG_CACHE_POINTS else None
    f_used, a_used, p_used = (used[c].to_numpy(float) for c in ("frequency", "amplitude", "phase"))
    delays, info = adaptive_time_delays(
        time, flux, f_used, t_ref, p_used, segment_length=seg, min_coverage=opts["min_coverage"],
        min_segments=opts["min_segments"], auto_segment=opts["auto_segment"], snr_min=opts["auto_segment_snr"],
        amplitudes=a_used, partners=modes[subtract][["frequency", "amplitude", "phase"]], min_partner_ratio=ratio,
        columns=columns,
    )
    left_out = [int(k) for k in info["modes_left_out"]]
    info["modes_left_out"] = [float(f_used[k]) for k in left_out]
    delays, beats = beat_free(delays, sidelobe)
    rescued = np.zeros(len(modes), bool)
    modulated = np.zeros(len(modes), bool)
    if opts["modulated_neighbours"] and (subtract.any() or left_out):
        # Second pass (issue 15 item 1): no pick the segments do not resolve from a measured mode is
        # subtracted at a fixed phase.  A pick where, and as strong as, the orbit the delays show puts a
        # sidelobe is that orbit's signal and stays in the light curve; any other such neighbour (and a
        # mode left out because the segments do not resolve it) is a mode of the same star, whose light
        # carries the same delays: it is subtracted phase-modulated by the first pass's delays.  Same
        # segments, same measured modes; the partners fitted in every segment are fitted again.
        length = float(info["segment_length"])
        orbit = float(info["period_estimate"]) if info["period_snr"] >= float(opts["auto_segment_snr"]) else np.nan
        if np.isfinite(orbit):
            rescued = orbit_sidelobes(modes, subtract, orbit, min(length, float(opts["min_orbital_period"])),
                                      1.5 / span, delays)
        kept = np.setdiff1d(np.arange(f_used.size), left_out)
        fitted = np.isin(modes["frequency"].to_numpy(float), np.asarray(info["partners_fitted"], dtype=float))
        modulated = neighbours(modes, subtract & ~rescued & ~fitted, f_used[kept], length)
        if rescued.any() or modulated.any() or left_out:
            near = modes[modulated]
            sub = [np.concatenate([near[c].to_numpy(float), x[left_out]])
                   for c, x in (("frequency", f_used), ("amplitude", a_used), ("phase", p_used))]
            # The curve from the first pass's delays with their effective errors: a mode whose phases slip by
            # whole cycles (one beside the Nyquist frequency, which short segments cannot tell from its
            # reflection) must not carry its formal weight into it (cal100080: a curve of +-10^4 s, and the
            # neighbours subtracted as sinusoids 1 / |<exp(-2 pi i nu tau)>| times too strong).
            guide = apply_noise_model(delays) if opts["noise_model"] else delays
            light = flux - modulated_sinusoids(time, *sub, t_ref, delay_curve(time, guide, orbit))
            second, _ = adaptive_time_delays(
                time, light, f_used[kept], t_ref, p_used[kept], segment_length=length,
                min_coverage=opts["min_coverage"], min_segments=opts["min_segments"], auto_segment=False,
                amplitudes=a_used[kept], partners=modes[subtract & ~rescued & ~modulated][["frequency", "amplitude", "phase"]],
                min_partner_ratio=ratio, columns=columns,
            )
            labels = {str(j): str(k) for j, k in enumerate(kept)}
            second["mode"] = second["mode"].map(lambda m: labels.get(m, m))
            growth = formal_error_growth(delays, second)
            info["second_pass_error_growth"] = growth
            if growth <= MAX_SECOND_PASS_ERROR_GROWTH:
                info["partners_fitted"] = second.attrs.get("partners_fitted", [])
                delays, beats = beat_free(second, sidelobe | rescued)
            else:  # the subtraction made the light worse than the fixed-phase one did: keep the first pass
                rescued, modulated = np.zeros(len(modes), bool), np.zeros(len(modes), bool)
    info["sidelobes_from_orbit"] = [float(x) for x in modes["frequency"][rescued]]
    info["neighbours_modulated"] = [float(x) for x in modes["frequency"][modulated]]
    if opts["noise_model"]:
        delays = apply_noise_model(delays)
    return delays, {**info, "beats": beats}


def filtered_star_delays(time, flux, config=None):
    """Modes and time delays of an already high-passed light curve (the survey from its filter stage on).

    Parameters
    ----------
    time, flux : array_like
        BJD - 2400000 [d] and high-passed flux [mmag].
    config : mapping, optional
        Survey settings (any subset; :func:`phasemod.config.settings` fills in the rest).

    Returns
    -------
    modes, delays, info
        As :func:`find_modes` and :func:`target_time_delays`.
    """
    cfg = settings(config)
    td = cfg["timedelays"]
    modes = find_modes(time, flux, cfg["frequencies"], td["segment_length"], td["min_orbital_period"])
    delays, info = target_time_delays(time, flux, modes, td)
    return modes, delays, info


def star_time_delays(time, flux, config=None):
    """The hound's first half for one star, exactly as the survey runs it.

    High-pass filter (:func:`phasemod.photometry.filtering.highpass_lightcurve`),
    frequency extraction (:func:`find_modes`) and time delays
    (:func:`target_time_delays`), with the survey's settings.

    Parameters
    ----------
    time, flux : array_like
        Light curve: BJD - 2400000 [d] and flux [mmag].
    config : mapping, optional
        Survey settings, any subset (e.g. ``{"frequencies": {"max_modes": 9}}``);
        the rest are the defaults of :func:`phasemod.config.settings`.

    Returns
    -------
    modes : pandas.DataFrame
        The frequency table (with its ``t_ref``).
    delays : pandas.DataFrame
        Per-mode and weighted-mean delays.
    info : dict
        Segment-length choice and beats removed.

    Examples
    --------
    >>> from phasemod.io import read_lightcurve                                  # doctest: +SKIP
    >>> lc = read_lightcurve("kic9651065_lc.txt")                                 # doctest: +SKIP
    >>> modes, delays, info = star_time_delays(lc["time"], lc["flux"], {"frequencies": {"max_modes": 9}})  # doctest: +SKIP
    """
    cfg = settings(config)
    time = np.asarray(time, dtype=float)
    f = cfg["filter"]
    flux = highpass_lightcurve(time, np.asarray(flux, dtype=float), f["cutoff"], f["width"], f["n_protect"])
    return filtered_star_delays(time, flux, cfg)
