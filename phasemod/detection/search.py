"""The time-delay search on one sampling: spectrum, noise level, peak and curvature statistics.

A companion makes every pulsation mode arrive late and early by the same
number of seconds (paper eq 3 does not depend on the mode frequency), so the
weighted-mean time delays of a target are searched for

1. **a periodic signal**: the highest peak of their amplitude spectrum over
   the orbital-frequency range ``fmin = 1/T`` (one cycle in the span ``T``) to
   ``fmax = 1/(2 Delta t) - 1/T`` (one resolution element below the segment
   Nyquist frequency, where the spectrum of near-regular segment sampling
   stops being Rayleigh distributed), compared with the noise level of the
   same spectrum; and
2. **curvature** (orbits longer than the data): a cubic polynomial against a
   straight line, by an F (likelihood-ratio) test.

The null model is *offset + gradient + white noise*: a constant is arbitrary
(the paper's tau_0) and a gradient is what a slightly wrong pulsation
frequency produces (paper Sect 3.2, eq 30), so both are fitted out (weighted
least squares) before either test.  A straight-line drift alone is therefore
never a detection.

Noise level
-----------
The median amplitude over the search range, after masking +-1/T around the
peak and its first ``mask_harmonics`` harmonics (an eccentric orbit spreads
its power over harmonics, paper Fig detection_eccentricity), multiplied by
``sqrt(pi / (4 ln 2)) = 1.0645``, the mean/median ratio of the Rayleigh
distribution, so that the S/N is expressed against the *mean* noise
amplitude as in :func:`phasemod.photometry.spectrum.noise_level`.  The median ignores
the few strong spurious peaks (beats of unresolved modes, paper Sect 3.1.2)
that would raise a mean.

This module also reads the delay tables (:func:`mean_delays`,
:func:`mode_curves`, :func:`segment_length_of`) and holds the model bases
(:func:`legendre_basis`, :func:`sinusoid_basis`) that the classification
and the mode-consistency check share with the search.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from phasemod.detection.config import DetectConfig
from phasemod.detection.significance import NOISE_EFFICIENCY, analytic_fap

__all__ = [
    "MEDIAN_TO_MEAN",
    "DelaySearch",
    "mean_delays",
    "mode_curves",
    "segment_length_of",
    "legendre_basis",
    "sinusoid_basis",
    "running_median",
]

#: Mean / median of a Rayleigh distribution, sqrt(pi / (4 ln 2)).
MEDIAN_TO_MEAN = float(np.sqrt(np.pi / (4.0 * np.log(2.0))))


# --------------------------------------------------------------------------
# input tables
# --------------------------------------------------------------------------


def _clean(frame: pd.DataFrame, what: str):
    """(time, tau, tau_err) of a delay table, sorted by time, unusable rows dropped."""
    missing = [c for c in ("time", "tau", "tau_err") if c not in frame.columns]
    if missing:
        raise ValueError(f"{what}: time-delay table lacks column(s) {missing}")
    t = frame["time"].to_numpy(dtype=float)
    y = frame["tau"].to_numpy(dtype=float)
    e = frame["tau_err"].to_numpy(dtype=float)
    good = np.isfinite(t) & np.isfinite(y) & np.isfinite(e) & (e > 0)
    order = np.argsort(t[good], kind="stable")
    return t[good][order], y[good][order], e[good][order]


def mean_delays(delays: pd.DataFrame):
    """The weighted-mean time-delay curve of a :func:`phasemod.timedelays.measure_time_delays` table.

    Parameters
    ----------
    delays : pandas.DataFrame
        Long table with ``time`` [d], ``tau`` [s], ``tau_err`` [s] and, if it
        holds several modes, ``mode`` (``"mean"`` rows are used).

    Returns
    -------
    time, tau, tau_err : numpy.ndarray
        Sorted by time; rows with NaN or non-positive errors dropped.
    """
    frame = delays[delays["mode"].astype(str) == "mean"] if "mode" in delays.columns else delays
    return _clean(frame, "mean_delays")


def mode_curves(delays: pd.DataFrame) -> list:
    """Per-mode (time, tau, tau_err) curves; empty if the table holds only the mean."""
    if "mode" not in delays.columns:
        return []
    modes = delays[delays["mode"].astype(str) != "mean"]
    return [_clean(g, f"mode {m}") for m, g in modes.groupby(modes["mode"].astype(str), sort=True)]


def segment_length_of(delays: pd.DataFrame, default: float | None = None) -> float:
    """Segment length Delta t [d] of a time-delay table.

    From ``delays.attrs["segment_length"]``, else the median of
    ``segment_end - segment_start``, else ``default``.
    """
    if "segment_length" in getattr(delays, "attrs", {}):
        return float(delays.attrs["segment_length"])
    if {"segment_start", "segment_end"} <= set(delays.columns) and len(delays):
        return float(np.median(delays["segment_end"] - delays["segment_start"]))
    if default is None:
        raise ValueError(
            "segment_length_of: the table has no segment_start/segment_end and no default was given"
        )
    return float(default)


# --------------------------------------------------------------------------
# model bases
# --------------------------------------------------------------------------


def legendre_basis(x: np.ndarray, degree: int) -> np.ndarray:
    """Columns P_0(x) .. P_degree(x) for x in [-1, 1] (well conditioned)."""
    return np.polynomial.legendre.legvander(x, degree)


def sinusoid_basis(f0: float, mid: float):
    """``basis(time) -> (n, 2)``: cos and sin at frequency ``f0`` [c/d] about the time ``mid`` [d]."""
    return lambda tt: np.column_stack(
        [np.cos(2 * np.pi * f0 * (tt - mid)), np.sin(2 * np.pi * f0 * (tt - mid))]
    )


# --------------------------------------------------------------------------
# the search on one sampling, vectorised over many delay curves
# --------------------------------------------------------------------------


class DelaySearch:
    """Detection statistics for delay curves sampled at one set of segment times.

    Everything that depends only on the sampling (frequency grid, Fourier
    matrices, least-squares bases) is computed once, so that thousands of
    curves (injections, permutations, simulations) cost a few matrix
    products.

    Parameters
    ----------
    time : array_like
        Segment times [d] (sorted).
    tau_err : array_like
        1-sigma errors of the delays [s] (weights 1/tau_err^2 if weighted).
    segment_length : float
        Delta t [d].
    config : DetectConfig or dict, optional
    prewhiten : sequence of float
        Frequencies [c/d] of spurious signals (beats of unresolved modes):
        sinusoids at these frequencies join the null model (offset +
        gradient), so they are fitted out of every curve before both tests,
        side lobes included, and +-1/T around each is excluded from the
        peak search and the noise level.
    noise_curves : array_like, shape (N, B), optional
        Orbit-free curves with the noise of the delays, e.g. the star's own
        sign-randomised mode deviations
        (:func:`phasemod.timedelays.noise.null_delays`).  Their mean power
        spectrum, a running median over +-10/T, gives a noise level at each frequency
        (:attr:`null_noise`, mean-amplitude units); a peak is then measured
        against the larger of it and the median-based noise, and the highest
        peak is the one of highest S/N.  Red noise (modes wandering in phase)
        raises the noise where it lives, at long periods, instead of
        passing there as an orbit; and the curvature test's F statistic is
        divided by the curves' mean F (:attr:`curvature_scale`, >= 1).

    Attributes
    ----------
    freq : numpy.ndarray
        Searched frequencies [c/d].
    span : float
        T = time[-1] - time[0] [d].
    fmin, fmax : float
        Search range [c/d].
    bandwidth : float
        W of :func:`analytic_fap`: (fmax - fmin) sqrt(4 pi var_w(t)).
    t_mid : float
        Centre of the span [d], the reference time of the bases.
    null_noise : numpy.ndarray or None
        Noise level [s] (mean amplitude) at each of :attr:`freq` from
        ``noise_curves``; None without them.
    curvature_scale : float
        Mean F statistic of the curvature test on ``noise_curves`` (at least
        1; 1 without them): the test's F is divided by it.
    """

    def __init__(self, time, tau_err, segment_length, config=None, prewhiten=(), noise_curves=None):
        self.config = cfg = DetectConfig.from_any(config)
        t = np.asarray(time, dtype=float)
        err = np.asarray(tau_err, dtype=float)
        if t.ndim != 1 or t.shape != err.shape:
            raise ValueError("DelaySearch: time and tau_err must be 1-d arrays of equal length")
        if t.size < cfg.min_segments:
            raise ValueError(f"DelaySearch: {t.size} segments, need at least {cfg.min_segments}")
        if not (np.all(np.isfinite(err)) and np.all(err > 0)):
            raise ValueError("DelaySearch: tau_err must be finite and positive")
        self.time, self.tau_err = t, err
        self.segment_length = float(segment_length)
        self.span = float(t[-1] - t[0])
        if not (self.span > 0 and self.segment_length > 0):
            raise ValueError("DelaySearch: need a positive time span and segment length")
        self.fmin = cfg.fmin_cycles / self.span
        self.fmax = float(cfg.fmax) if cfg.fmax is not None else 0.5 / self.segment_length - 1.0 / self.span
        if not self.fmax > self.fmin:
            raise ValueError(
                f"DelaySearch: empty search range {self.fmin:.5g}-{self.fmax:.5g} c/d "
                f"(span {self.span:.1f} d, segments {self.segment_length:g} d)"
            )
        df = 1.0 / (cfg.oversample * self.span)
        self.freq = self.fmin + df * np.arange(int(np.floor((self.fmax - self.fmin) / df)) + 1)
        w = 1.0 / err**2 if cfg.weighted else np.ones_like(err)
        tbar = np.sum(w * t) / w.sum()
        self.bandwidth = (self.fmax - self.fmin) * np.sqrt(
            4.0 * np.pi * np.sum(w * (t - tbar) ** 2) / w.sum()
        )
        self.n = t.size

        self.weights = w
        self._sw = np.sqrt(w)
        self.t_mid = 0.5 * (t[0] + t[-1])
        self.prewhiten = tuple(float(f) for f in prewhiten)
        x = (t - self.t_mid) / (0.5 * self.span)  # in [-1, 1]
        poly = legendre_basis(x, cfg.curvature_degree)
        waves = [g(2.0 * np.pi * f * (t - self.t_mid)) for f in self.prewhiten for g in (np.cos, np.sin)]
        basis = np.column_stack([poly[:, :2], *waves, poly[:, 2:]])
        # Orthonormal basis in the weighted metric; QR keeps the column order,
        # so the first n_null columns span the null model (line + prewhitened
        # sinusoids) and the rest the curvature terms beyond it.
        q, _ = np.linalg.qr(self._sw[:, None] * basis)
        self._q = q
        self.n_null = 2 + len(waves)
        if self.n - q.shape[1] < 5:
            raise ValueError(f"DelaySearch: {self.n} segments are too few for {q.shape[1]} model terms")
        self._fourier = None  # the (cos, sin) matrices of the search grid, made when first needed
        self.null_noise = None
        self.curvature_scale = 1.0
        if noise_curves is not None:
            power = np.mean(self.amplitudes(noise_curves) ** 2, axis=1)
            # A running median over +-10/T keeps the broad (red) part of the noise and ignores
            # narrow peaks: what of an orbit leaks into the curves (few modes, unequal responses)
            # must not hide it, and a beat in one mode is the consistency test's business.
            broad = running_median(power, max(1, int(round(10.0 * cfg.oversample))))
            # A signal the curves carry as strongly as the mean (a beat or combination in one mode
            # that the mode check let through) is not an orbit either: the curves' power averaged
            # over +-2/T counts at half its amplitude, so a peak needs twice what they show there,
            # while an orbit that leaks into them in part (typically a third of its amplitude) passes.
            half = max(1, int(round(2.0 * cfg.oversample)))
            kernel = np.ones(2 * half + 1)
            narrow = np.convolve(power, kernel, mode="same") / np.convolve(np.ones_like(power), kernel, mode="same")
            # Rayleigh amplitudes: mean = sqrt(pi)/2 x rms
            self.null_noise = 0.5 * np.sqrt(np.pi) * np.sqrt(np.maximum(broad, 0.25 * narrow))
            # Red noise bends the orbit-free curves too: their mean F statistic (1 for white noise)
            # scales the curvature test's.
            self.curvature_scale = float(max(1.0, np.mean(self.curvature_statistics(noise_curves)["f_stat"])))

    # -- building blocks ---------------------------------------------------
    def whitened_residuals(self, values) -> np.ndarray:
        """sqrt(w) * (values - weighted least-squares null model), shape (N, B)."""
        y = np.asarray(values, dtype=float)
        y = y[:, None] if y.ndim == 1 else y
        if y.shape[0] != self.n:
            raise ValueError(f"DelaySearch: expected {self.n} delays per curve, got {y.shape[0]}")
        yw = self._sw[:, None] * y
        null = self._q[:, : self.n_null]
        return yw - null @ (null.T @ yw)

    def residuals(self, values) -> np.ndarray:
        """values minus their weighted fit of the null model (line + prewhitened sinusoids) [s], (N, B)."""
        return self.whitened_residuals(values) / self._sw[:, None]

    def amplitudes(self, values) -> np.ndarray:
        """Amplitude spectrum [s] of the line-subtracted curves on :attr:`freq`, shape (K, B).

        Identical to :func:`phasemod.photometry.spectrum.amplitude_spectrum` of
        :meth:`residuals` with weights 1/tau_err^2 (or none).
        """
        r = self.whitened_residuals(values)
        cos, sin = self._fourier_matrices()
        return np.hypot(cos @ r, sin @ r)

    def _fourier_matrices(self):
        """cos and sin of the search grid times the weights, shape (K, N), acting on sqrt(w) * residual.

        Made on first use: a search that only needs other frequencies
        (:meth:`amplitude_at`, the sign-blind statistic) never pays for them.
        """
        if self._fourier is None:
            arg = 2.0 * np.pi * np.multiply.outer(self.freq, self.time - self.t_mid)
            scale = 2.0 / self.weights.sum()
            self._fourier = (np.cos(arg) * (scale * self._sw), np.sin(arg) * (scale * self._sw))
        return self._fourier

    def amplitude_at(self, values, freq) -> np.ndarray:
        """Amplitudes [s] of the residual curves at arbitrary frequencies [c/d], shape (len(freq), B)."""
        r = self.whitened_residuals(values)
        arg = (
            2.0
            * np.pi
            * np.multiply.outer(np.atleast_1d(np.asarray(freq, dtype=float)), self.time - self.t_mid)
        )
        scale = (2.0 / self.weights.sum()) * self._sw
        return np.hypot((np.cos(arg) * scale) @ r, (np.sin(arg) * scale) @ r)

    def refine_peak(self, values, f0) -> float:
        """Frequency [c/d] of the maximum of the spectrum of one curve within +-1/(2T) of ``f0``.

        The search may leave [fmin, fmax]: a signal just outside the range
        shows its peak at the edge of the grid.
        """
        fine = f0 + np.linspace(-0.5, 0.5, 61) / self.span
        fine = fine[fine > 0]
        return float(fine[np.argmax(self.amplitude_at(values, fine)[:, 0])])

    def frequency_mask(self, exclude=()) -> np.ndarray:
        """Boolean mask of :attr:`freq`: False within +-1/T of a prewhitened or ``exclude`` frequency [c/d]."""
        keep = np.ones(self.freq.size, dtype=bool)
        exclude = () if exclude is None else tuple(np.atleast_1d(np.asarray(exclude, dtype=float)))
        for f in self.prewhiten + exclude:
            keep &= np.abs(self.freq - f) >= 1.0 / self.span
        if not keep.any():
            raise ValueError("DelaySearch: the excluded frequencies mask the whole search range")
        return keep

    def peak_statistics(self, values, exclude=()) -> dict:
        """Highest peak, noise level and S/N of each curve.

        Parameters
        ----------
        values : array_like, shape (N,) or (N, B)
            Delay curves [s].
        exclude : sequence of float
            Frequencies [c/d] masked (+-1/T) from both peak search and noise.

        Returns
        -------
        dict of numpy.ndarray, shape (B,)
            ``peak_frequency`` [c/d], ``peak_amplitude`` [s], ``noise`` [s]
            (mean-equivalent), ``snr``, ``fap_analytic``; and ``amp`` (K, B).
        """
        amp = self.amplitudes(values)
        return self._peaks_from_amplitudes(amp, self.frequency_mask(exclude))

    def _peaks_from_amplitudes(self, amp, keep) -> dict:
        cfg = self.config
        search = np.where(keep[:, None], amp, -np.inf)
        idx = np.argmax(search, axis=0)
        cols = np.arange(amp.shape[1])
        fpk = self.freq[idx]
        apk = amp[idx, cols]
        # Mask the peak and its harmonics (+-1/T) from the noise estimate.
        ratio = self.freq[:, None] / fpk[None, :]
        n = np.rint(ratio)
        near = (n >= 1) & (n <= cfg.mask_harmonics) & (np.abs(self.freq[:, None] - n * fpk) < 1.0 / self.span)
        use = keep[:, None] & ~near
        # Never estimate the noise from too few points: fall back to masking the peak only.
        few = use.sum(axis=0) < 0.25 * keep.sum()
        if few.any():
            use[:, few] = keep[:, None] & (np.abs(self.freq[:, None] - fpk[few]) >= 1.0 / self.span)
        noise = MEDIAN_TO_MEAN * _masked_median(amp, use)
        if self.null_noise is not None:
            # the noise at each frequency: the star's own orbit-free curves, never below the median level
            level = np.maximum(self.null_noise[:, None], noise[None, :])
            ratio = np.where(keep[:, None], amp / level, -np.inf)
            idx = np.argmax(ratio, axis=0)
            fpk, apk, noise = self.freq[idx], amp[idx, cols], level[idx, cols]
        snr = apk / noise
        return {
            "peak_frequency": fpk,
            "peak_amplitude": apk,
            "noise": noise,
            "snr": snr,
            "fap_analytic": analytic_fap(
                snr, self.bandwidth, NOISE_EFFICIENCY * use.sum(axis=0) / cfg.oversample
            ),
            "amp": amp,
        }

    def curvature_statistics(self, values) -> dict:
        """F test of a polynomial of ``curvature_degree`` against a straight line.

        Returns
        -------
        dict of numpy.ndarray, shape (B,)
            ``delta_chi2`` (chi^2 decrease, in units of the weights),
            ``f_stat``, ``curvature_fap`` (F-distribution tail probability;
            exact for Gaussian white noise of any scale), ``delta_bic``
            (BIC(line) - BIC(polynomial) with the noise scale free; > 0
            favours curvature).
        """
        r = self.whitened_residuals(values)
        k = self.config.curvature_degree - 1
        dof = self.n - (k + self.n_null)
        chi2_line = np.sum(r * r, axis=0)
        coef = self._q[:, self.n_null :].T @ r
        dchi2 = np.sum(coef * coef, axis=0)
        chi2_poly = np.maximum(chi2_line - dchi2, 1e-300)
        f_stat = (dchi2 / k) / (chi2_poly / dof) / self.curvature_scale
        with np.errstate(divide="ignore"):
            dbic = self.n * np.log(chi2_line / chi2_poly) - k * np.log(self.n)
        return {
            "delta_chi2": dchi2,
            "f_stat": f_stat,
            "curvature_fap": stats.f.sf(f_stat, k, dof),
            "delta_bic": dbic,
            "reduced_chi2_poly": chi2_poly / dof,
        }

    def curvature_threshold(self) -> float:
        """F statistic at which the curvature test fires (``curvature_alpha``)."""
        k = self.config.curvature_degree - 1
        return float(stats.f.isf(self.config.curvature_alpha, k, self.n - (k + self.n_null)))

    def evaluate(self, values, exclude=()) -> dict:
        """Both tests for each curve, and the flags of :func:`classify` (without the mode check).

        Returns
        -------
        dict of numpy.ndarray, shape (B,)
            Everything of :meth:`peak_statistics` and
            :meth:`curvature_statistics`, plus ``peak_detected`` (S/N above
            threshold), ``short_period`` (peak period <= T / min_cycles_binary),
            ``curvature_detected``, and ``status`` (``binary`` |
            ``long_period_candidate`` | ``not_detected``).
        """
        cfg = self.config
        out = self.peak_statistics(values, exclude)
        out.update(self.curvature_statistics(values))
        out["peak_detected"] = out["snr"] >= cfg.snr_threshold
        out["short_period"] = out["peak_frequency"] >= cfg.min_cycles_binary / self.span
        out["curvature_detected"] = out["curvature_fap"] < cfg.curvature_alpha
        status = np.full(out["snr"].shape, "not_detected", dtype=object)
        status[out["curvature_detected"]] = "long_period_candidate"
        status[out["peak_detected"] & ~out["short_period"]] = "long_period_candidate"
        status[out["peak_detected"] & out["short_period"]] = "binary"
        out["status"] = status
        return out


def running_median(values: np.ndarray, half: int) -> np.ndarray:
    """Median of ``values`` (NaN ignored) within +-``half`` points of each point (fewer at the edges).

    NaN where a window holds no number.  Each window sorted (NaN last) and
    its middle one or two numbers taken: ``numpy.nanmedian`` of the windows
    bit for bit, five times faster.
    """
    padded = np.pad(np.asarray(values, dtype=float), half, constant_values=np.nan)
    windows = np.sort(np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1), axis=1)
    n = np.sum(~np.isnan(windows), axis=1)
    lo = np.take_along_axis(windows, np.maximum((n - 1) // 2, 0)[:, None], axis=1)[:, 0]
    hi = np.take_along_axis(windows, (n // 2)[:, None], axis=1)[:, 0]
    return np.where(n > 0, 0.5 * (lo + hi), np.nan)


def _masked_median(values: np.ndarray, use: np.ndarray) -> np.ndarray:
    """Median of each column of ``values`` over the rows where ``use`` is True."""
    filled = np.where(use, values, np.inf)
    srt = np.sort(filled, axis=0)
    n = use.sum(axis=0)
    lo = np.take_along_axis(srt, ((n - 1) // 2)[None, :], axis=0)[0]
    hi = np.take_along_axis(srt, (n // 2)[None, :], axis=0)[0]
    return 0.5 * (lo + hi)
