"""Classification of one target from its time delays (paper Sect 3.1).

:func:`classify` runs the search of :mod:`phasemod.detection.search` on the
weighted-mean delays and decides the target's status:

* ``binary``: the highest peak passes ``snr_threshold`` and is common to all
  modes (:func:`phasemod.detection.consistency.mode_consistency`), with at
  least ``min_cycles_binary`` cycles in the data;
* ``long_period_candidate``: such a peak at a longer period, or significant
  curvature (F test) common to all modes;
* ``not_detected``: neither, or a significant peak that stays inconsistent
  after ``max_peaks`` prewhitenings;
* ``unsuitable``: too few segments for the search.

Spurious peaks
--------------
An inconsistent peak (``p < consistency_alpha``) is a beat of unresolved
modes (paper Sect 3.1.2): a sinusoid at its frequency joins the null model,
which prewhitens it with its side lobes (the paper's preferred treatment),
and the next highest peak is examined, up to ``max_peaks`` times.  The
prewhitened frequencies are in the row (``spurious_frequencies``, read back
with :func:`spurious_list`), so that the limits and the completeness search
the same curve.

Default threshold
-----------------
``snr_threshold = 4.0`` against the mean noise (the classical S/N 4 of
Breger et al. 1993, here in the same amplitude units) with
``curvature_alpha = 1e-3``.  Measured on 20,000 simulated single stars per
sampling (:func:`phasemod.detection.calibration.simulated_sampling`: 3 per
cent of segments missing, per-segment errors log-normal with 30 per cent
scatter), the fraction flagged (any status but ``not_detected``) is 0.27 per
cent for 144 ten-day segments over 1470 d (0.17 binary, 0.09 long-period),
0.37 per cent for 69 segments over 700 d and 0.43 per cent for 284 five-day
segments; the 99th percentile of the highest-peak S/N is 3.7-3.8 (analytic
3.72-3.78).  With a beat in one of ten modes that gives S/N ~10-40 in the
weighted mean (flagged 85-98 per cent of the time without the mode check),
0-0.5 per cent are flagged.  Circular orbits (P = 30-1000 d) are found half
of the time at a1 sin i / c = 4.2 x noise and 97 per cent at 6 x noise
(e = 0.5: 4.9 and 85 per cent).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.detection.config import DetectConfig
from phasemod.detection.consistency import mode_consistency
from phasemod.detection.search import (
    DelaySearch,
    legendre_basis,
    mean_delays,
    mode_curves,
    segment_length_of,
    sinusoid_basis,
)
from phasemod.detection.significance import null_fap, null_snr_for_fap, permutation_fap
from phasemod.detection.signblind import sign_blind_peak, sign_blind_spectrum
from phasemod.seeding import target_rng
from phasemod.timedelays import beat_signature, deviations_of, mode_deviations, null_delays

__all__ = ["STATUSES", "DETECTION_COLUMNS", "classify", "spurious_list"]

#: The statuses :func:`classify` returns.
STATUSES = ("binary", "long_period_candidate", "not_detected", "unsuitable")

#: Column metadata {column: (unit, description)} of the rows :func:`classify`
#: returns (merge into targets.parquet; ``snr`` also goes to candidates.parquet).
DETECTION_COLUMNS = {
    "target": ("", "target id"),
    "status": ("", "binary | long_period_candidate | not_detected | unsuitable"),
    "reason": ("", "why the detection step gave this status"),
    "snr": ("", "S/N of the highest non-spurious time-delay peak (amplitude / mean-equivalent noise)"),
    "fap": ("", "false-alarm probability of that peak (against the star's own orbit-free curves if computed, else permutation, else analytic)"),
    "fap_null": ("", "false-alarm probability of that peak against the star's own orbit-free curves (Gumbel tail; NaN if not computed)"),
    "null_snr_mean": ("", "mean highest-peak S/N of the star's orbit-free curves (about 3 for white noise)"),
    "null_snr_std": ("", "standard deviation of that S/N"),
    "fap_analytic": (
        "",
        "white-noise false-alarm probability of the peak (Baluev 2008 bound, noise-estimate error included)",
    ),
    "peak_frequency": ("c/d", "frequency of the highest non-spurious peak in the time-delay spectrum"),
    "peak_period": ("d", "1 / peak_frequency"),
    "peak_amplitude": ("s", "amplitude of that peak"),
    "noise": ("s", "noise level of the time-delay spectrum (median x 1.0645, peak and harmonics masked)"),
    "snr_threshold": ("", "S/N threshold of a detection"),
    "snr_threshold_effective": ("", "the larger of snr_threshold and the S/N whose FAP against the star's own orbit-free curves is null_fap (what its completeness and limits use)"),
    "td_noise": ("s", "median 1-sigma error of the weighted-mean time delays"),
    "td_scatter": ("s", "rms of the line-subtracted weighted-mean time delays"),
    "n_segments": ("", "segments in the weighted-mean time-delay curve"),
    "span": ("d", "time span of the time-delay curve"),
    "segment_days": ("d", "segment length Delta t"),
    "fmin": ("c/d", "lowest searched orbital frequency"),
    "fmax": ("c/d", "highest searched orbital frequency"),
    "bandwidth": ("", "resolution elements searched, W = (fmax - fmin) T_eff (analytic FAP)"),
    "curvature_fap": ("", "F-test probability of the polynomial against a straight line (F in units of the orbit-free curves' mean F where curvature was found)"),
    "delta_bic": ("", "BIC(line) - BIC(polynomial); > 0 favours curvature"),
    "consistency_p": (
        "",
        "chi^2 probability that the detected signal is common to all modes (1 if not tested)",
    ),
    "n_spurious": (
        "",
        "peaks rejected as not common to all modes (beats of unresolved modes) and prewhitened",
    ),
    "spurious_frequencies": ("c/d", "';'-separated frequencies of the rejected (prewhitened) peaks"),
    "n_beat_peaks": ("", "of those, peaks rejected because the modes carrying them swing in amplitude as much as in phase (beats with unresolved neighbours, e.g. rotational multiplets)"),
    "beat_fraction": ("", "share of the reported peak's phase modulation in modes whose amplitudes swing with it (0 for an orbit, ~1 for a beat; NaN if not measured)"),
    "detection_method": ("", "coherent (mean delays) | sign_blind (modes' powers, two pulsators) | curvature | none"),
    "sign_blind_period": ("d", "period of the highest peak of the sign-blind search (if it ran)"),
    "sign_blind_power": ("", "sign-blind statistic at that peak (sum over modes of power / noise power; mean n for noise)"),
    "sign_blind_fap": ("", "false-alarm probability of that peak (white noise, Gamma tail over the searched band)"),
}


def spurious_list(row) -> list:
    """The prewhitened spurious frequencies [c/d] of a :func:`classify` row, as a list."""
    text = row.get("spurious_frequencies", "") if hasattr(row, "get") else ""
    return [float(x) for x in str(text or "").split(";") if x.strip() and x.strip().lower() != "nan"]


def _row_template(target, cfg) -> dict:
    """An ``unsuitable`` row with every column of :data:`DETECTION_COLUMNS`, to be filled in."""
    row = {k: np.nan for k in DETECTION_COLUMNS}
    row.update(
        target=str(target),
        status="unsuitable",
        reason="",
        snr_threshold=cfg.snr_threshold,
        snr_threshold_effective=cfg.snr_threshold,
        n_spurious=0,
        n_beat_peaks=0,
        spurious_frequencies="",
        consistency_p=1.0,
        n_segments=0,
        detection_method="none",
    )
    return row


def _beat_fraction(delays: pd.DataFrame, frequency: float, cfg: DetectConfig) -> float:
    """Share of the phase modulation at ``frequency`` [c/d] in beating modes (NaN if switched off or unmeasurable)."""
    if cfg.beat_fraction <= 0:
        return np.nan
    return float(beat_signature(delays, frequency, am_snr_min=cfg.beat_am_snr)["fraction"])


def _masked_text(n_spurious: int, n_beats: int) -> str:
    """The reason's note on prewhitened peaks."""
    if not n_spurious:
        return ""
    beats = f", {n_beats} of them beats (amplitude modulated with the phase)" if n_beats else ""
    return f"; {n_spurious} peak(s) not common to all modes prewhitened{beats}"


def _null_curves(delays: pd.DataFrame, t: np.ndarray, n_draws: int = 16, seed: int = 0, deviations=None):
    """The star's orbit-free noise curves (:func:`phasemod.timedelays.null_delays`) at the mean's times ``t``."""
    if "mode" not in delays or (delays["mode"] != "mean").sum() == 0:
        return None
    tn, curves = null_delays(delays, n_draws=n_draws, seed=seed, deviations=deviations)
    if curves is None:
        return None
    frame = pd.DataFrame(curves, index=tn).reindex(t)
    return frame.fillna(0.0).to_numpy()


def classify(delays: pd.DataFrame, config=None, target: str = "", seed: int = 0, segment_length=None) -> dict:
    """Classify one target from its time delays.

    Parameters
    ----------
    delays : pandas.DataFrame
        A :func:`phasemod.timedelays.measure_time_delays` table (per-mode rows
        and ``mode == "mean"`` rows), or the mean curve alone (columns
        ``time`` [d], ``tau`` [s], ``tau_err`` [s]).  Per-mode rows enable
        the spurious-peak check.
    config : DetectConfig or dict, optional
    target : str
        Target id (in the row, and for the permutation generator).
    seed : int
        Config seed (permutation FAP only, via :func:`phasemod.seeding.target_rng`).
    segment_length : float, optional
        Delta t [d]; read from the table if not given.

    Returns
    -------
    dict
        One row with the keys of :data:`DETECTION_COLUMNS`: ``status`` is
        ``binary`` (a significant peak common to all modes, at least
        ``min_cycles_binary`` cycles in the data), ``long_period_candidate``
        (significant curvature common to all modes, or a significant peak at
        a longer period), ``not_detected``, or ``unsuitable`` (too few
        segments); ``reason`` says why in words.
    """
    cfg = DetectConfig.from_any(config)
    row = _row_template(target, cfg)
    t, y, e = mean_delays(delays)
    row["n_segments"] = int(t.size)
    if t.size < cfg.min_segments:
        row["reason"] = f"only {t.size} usable time-delay segments (need {cfg.min_segments})"
        return row
    seg = float(segment_length) if segment_length is not None else segment_length_of(delays)
    per_mode = "mode" in delays and bool((delays["mode"] != "mean").any())
    # the modes' deviations from each other, shared by the null curves and the sign-blind guard
    deviations = deviations_of(delays) if per_mode and (cfg.null_noise or cfg.null_fap > 0) else None
    null = _null_curves(delays, t, deviations=deviations) if cfg.null_noise else None
    try:
        search = DelaySearch(t, e, seg, cfg, noise_curves=null)
    except ValueError as exc:
        row["reason"] = str(exc)
        return row
    row.update(
        span=search.span,
        segment_days=seg,
        fmin=search.fmin,
        fmax=search.fmax,
        bandwidth=search.bandwidth,
        td_noise=float(np.median(e)),
        td_scatter=float(np.sqrt(np.mean(search.residuals(y)[:, 0] ** 2))),
    )
    modes = mode_curves(delays)
    mid, span = search.t_mid, search.span

    spurious = []  # refined frequencies [c/d] of peaks not common to all modes, or beats
    n_beats = 0  # of those, consistent peaks that the modes' amplitude modulation shows to be beats
    leftover = False  # a significant but inconsistent peak remains after max_peaks prewhitenings
    while True:
        peak = {k: float(v[0]) for k, v in search.peak_statistics(y).items() if k != "amp"}
        if peak["snr"] < cfg.snr_threshold or len(modes) < 2:
            break
        f0 = search.refine_peak(y, peak["peak_frequency"])
        check = mode_consistency(
            modes,
            sinusoid_basis(f0, mid),
            mid,
            span,
            cfg.weighted,
            cfg.consistency_tolerance,
            cfg.consistency_antiphase,
        )
        row["consistency_p"] = check["p"]
        consistent = check["p"] >= cfg.consistency_alpha
        # common to all modes, but an orbit only if the modes' amplitudes do not swing with it
        beat = _beat_fraction(delays, f0, cfg) if consistent else np.nan
        if consistent and not beat >= cfg.beat_fraction > 0:
            peak["peak_frequency"] = f0
            row["beat_fraction"] = beat
            break
        n_beats += int(consistent)
        if len(spurious) >= cfg.max_peaks:
            leftover = True
            break
        # Not an orbit: fit it out of the curve (with its side lobes) and look again.
        try:
            search = DelaySearch(t, e, seg, cfg, prewhiten=spurious + [f0], noise_curves=null)
        except ValueError:
            leftover = True
            break
        spurious.append(f0)
        row["consistency_p"] = 1.0
    row.update(
        snr=peak["snr"],
        fap_analytic=peak["fap_analytic"],
        fap=peak["fap_analytic"],
        peak_frequency=peak["peak_frequency"],
        peak_period=1.0 / peak["peak_frequency"],
        peak_amplitude=peak["peak_amplitude"],
        noise=peak["noise"],
        n_spurious=len(spurious),
        n_beat_peaks=n_beats,
        spurious_frequencies=";".join(f"{f:.6f}" for f in spurious),
    )
    if cfg.n_permutations > 0:
        rng = target_rng(seed, target, "detect-permutation")
        row["fap"] = permutation_fap(search, y, peak["snr"], cfg.n_permutations, rng)
    curv = {k: float(v[0]) for k, v in search.curvature_statistics(y).items()}
    row["curvature_fap"] = curv["curvature_fap"]
    row["delta_bic"] = curv["delta_bic"]
    masked = _masked_text(len(spurious), n_beats)
    period = 1.0 / peak["peak_frequency"]

    # The star's own orbit-free noise (red wander, beats, leakage): its curves' highest-peak S/N
    # gives the peak's FAP and the target's effective S/N threshold (its completeness and limits).
    # With two modes each one's deviation is the other's noise and response: an orbit seen
    # unequally by the two leaks into the curves (KIC 6780873, whose real 9.16-d orbit its curves
    # carried at S/N 9.5), so they need three modes or more.
    against, curves = None, None
    if cfg.null_fap > 0 and len(modes) >= 3:
        draws_seed = int(target_rng(seed, target, "detect-null").integers(2**31))
        curves = _null_curves(delays, t, cfg.null_draws, draws_seed, deviations=deviations)
    if curves is not None:
        against = null_fap(search, curves, peak["snr"])
        row.update(fap_null=against["fap"], fap=against["fap"], null_snr_mean=against["snr_mean"],
                   null_snr_std=against["snr_std"],
                   snr_threshold_effective=max(cfg.snr_threshold, null_snr_for_fap(cfg.null_fap, against["snr_mean"],
                                                                                   against["snr_std"])))

    if leftover:
        row["status"] = "not_detected"
        row["reason"] = (
            f"highest time-delay peak (P = {period:.4g} d, S/N {peak['snr']:.1f}) is not common to all modes "
            f"(consistency p = {row['consistency_p']:.2g}){masked}"
        )
        return row

    if against is not None and peak["snr"] >= cfg.snr_threshold and against["fap"] >= cfg.null_fap:
        row["status"] = "not_detected"
        row["reason"] = (
            f"highest time-delay peak (P = {period:.4g} d, S/N {peak['snr']:.1f}) is within the star's own "
            f"orbit-free noise (their S/N {against['snr_mean']:.1f} +- {against['snr_std']:.1f}; "
            f"FAP {against['fap']:.2g} >= {cfg.null_fap:g}){masked}"
        )
        # two pulsators whose delays nearly cancel in the mean: the sign-blind search still decides
        if cfg.sign_blind_fap > 0 and len(modes) >= 2:
            _sign_blind(row, modes, delays, seg, cfg, spurious, mid, span, masked, deviations)
        return row

    if peak["snr"] >= cfg.snr_threshold:
        row["detection_method"] = "coherent"
        if peak["peak_frequency"] >= cfg.min_cycles_binary / search.span:
            row["status"] = "binary"
            row["reason"] = (
                f"time-delay peak at P = {period:.4g} d with S/N {peak['snr']:.1f} "
                f">= {cfg.snr_threshold:g}{masked}"
            )
        else:
            row["status"] = "long_period_candidate"
            row["reason"] = (
                f"time-delay peak with S/N {peak['snr']:.1f} at P = {period:.4g} d, fewer than "
                f"{cfg.min_cycles_binary:g} cycles in {search.span:.0f} d{masked}"
            )
        return row

    if curv["curvature_fap"] < cfg.curvature_alpha and curves is not None and search.curvature_scale == 1.0:
        # Red noise bends the orbit-free curves too: the F statistic is measured in units of
        # theirs (their mean F; 1 for white noise).
        search.curvature_scale = float(max(1.0, np.mean(search.curvature_statistics(curves)["f_stat"])))
        curv = {k: float(v[0]) for k, v in search.curvature_statistics(y).items()}
        row["curvature_fap"] = curv["curvature_fap"]
        row["delta_bic"] = curv["delta_bic"]

    if curv["curvature_fap"] < cfg.curvature_alpha:
        deg = cfg.curvature_degree
        check = {"p": 1.0}
        if len(modes) >= 2:
            check = mode_consistency(
                modes,
                lambda tt: legendre_basis((tt - mid) / (0.5 * span), deg)[:, 2:],
                mid,
                span,
                cfg.weighted,
                cfg.consistency_tolerance,
                cfg.consistency_antiphase,
            )
        if check["p"] >= cfg.consistency_alpha:
            row["consistency_p"] = check["p"]
            row["status"] = "long_period_candidate"
            row["detection_method"] = "curvature"
            row["reason"] = (
                f"curvature beyond a straight line (degree-{deg} polynomial, "
                f"F-test p = {curv['curvature_fap']:.2g}, "
                f"delta BIC = {curv['delta_bic']:.1f}); highest peak S/N {peak['snr']:.1f}{masked}"
            )
            return row
        row["status"] = "not_detected"
        row["reason"] = (
            f"curvature (p = {curv['curvature_fap']:.2g}) not common to all modes "
            f"(consistency p = {check['p']:.2g}); "
            f"highest peak S/N {peak['snr']:.1f} < {cfg.snr_threshold:g}{masked}"
        )
        return row

    row["status"] = "not_detected"
    row["reason"] = (
        f"highest time-delay peak S/N {peak['snr']:.1f} < {cfg.snr_threshold:g}, "
        f"no significant curvature{masked}"
    )
    if cfg.sign_blind_fap > 0 and len(modes) >= 2:
        _sign_blind(row, modes, delays, seg, cfg, spurious, mid, span, masked, deviations)
    return row


def _sign_blind(row: dict, modes, delays, seg, cfg, spurious, mid, span, masked, deviations=None) -> None:
    """Two pulsating stars whose delays cancel in the mean: the sign-blind search fills in ``row``.

    A binary if the sign-blind peak's FAP is below ``sign_blind_fap``, the
    modes agree on the signal up to sign (:func:`mode_consistency` with
    antiphase), at least one mode of each sign shows it at 3 sigma (one star
    alone is the coherent search's), and the period has
    ``min_cycles_binary`` cycles in the data; with three modes or more, the
    modes' deviations from each other (where an orbit cancels) must carry
    less than half of the statistic at the peak, and the peak must not be a
    beat (:func:`_beat_fraction`).
    """
    sb = sign_blind_peak(modes, seg, cfg, prewhiten=spurious)
    if not np.isfinite(sb["frequency"]):
        return
    row.update(sign_blind_period=1.0 / sb["frequency"], sign_blind_power=sb["power"], sign_blind_fap=sb["fap"])
    if sb["fap"] >= cfg.sign_blind_fap or sb["frequency"] < cfg.min_cycles_binary / span:
        return
    check = mode_consistency(modes, sinusoid_basis(sb["frequency"], mid), mid, span, cfg.weighted,
                             cfg.consistency_tolerance, antiphase=True)
    strong = check["significance"] >= 11.83  # chi^2_2 at 3 sigma (p = 0.0027)
    both_signs = np.any(strong & (check["signs"] > 0)) and np.any(strong & (check["signs"] < 0))
    if check["p"] < cfg.consistency_alpha or not both_signs:
        return
    if _beat_fraction(delays, sb["frequency"], cfg) >= cfg.beat_fraction > 0:
        return  # the modes' amplitudes swing with their phases: beats, not two stars in an orbit
    if len(modes) >= 3 and cfg.null_fap > 0:
        # The modes' own deviations from each other (where the orbit cancels, in either sign):
        # if they carry half the statistic at the peak, it is the modes' own signals, not an orbit.
        curves = [c for c in mode_deviations(delays, deviations) if c[0].size >= cfg.min_segments]
        freq, power, _, _ = sign_blind_spectrum(curves, seg, cfg, spurious)
        if freq.size and power[int(np.argmin(np.abs(freq - sb["frequency"])))] >= 0.5 * sb["power"]:
            return
    period = 1.0 / sb["frequency"]
    row.update(status="binary", detection_method="sign_blind", consistency_p=check["p"],
               peak_frequency=sb["frequency"], peak_period=period)
    n_minus = int(np.sum(check["signs"] < 0))
    row["reason"] = (
        f"sign-blind time-delay peak at P = {period:.4g} d (FAP {sb['fap']:.2g} over {sb['n_modes']} modes; "
        f"{sb['n_modes'] - n_minus} and {n_minus} modes in antiphase: two pulsating stars); "
        f"coherent peak S/N {row['snr']:.1f}, not a detection{masked}"
    )
