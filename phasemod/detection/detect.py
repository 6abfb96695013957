"""Detection of binary orbits in time-delay curves (paper Sect 3.1).

A companion makes every pulsation mode arrive late and early by the same
number of seconds (eq 3 does not depend on the mode frequency), so the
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

Spurious peaks
--------------
A peak that is not common to all modes is not an orbit: at the peak
frequency each mode's delays are fitted with offset, gradient and a sinusoid,
and the modes' sinusoid coefficients are tested for consistency
(:func:`mode_consistency`: chi^2 with the per-mode covariances, scaled up by
each mode's reduced chi^2 where above 1, plus a 25 per cent systematic
tolerance, and modes in antiphase allowed for binaries of two pulsators).
An inconsistent peak (``p < consistency_alpha``) is a beat of unresolved
modes (paper Sect 3.1.2): a sinusoid at its frequency joins the null model,
which prewhitens it with its side lobes (the paper's preferred treatment),
and the next highest peak is examined, up to ``max_peaks`` times.  The
curvature of a long-period candidate is checked the same way.

False alarms
------------
For white Gaussian delays the amplitude at one frequency is Rayleigh
distributed, ``P(A > s <A>) = exp(-pi s^2 / 4)``; the highest peak over the
range follows Baluev's (2008) bound, and the noise level estimated from the
same spectrum widens the tail further (:func:`analytic_fap` includes both).
Where the noise is white but not Gaussian, ``n_permutations > 0`` gives a
permutation FAP: the standardised residuals are shuffled among the segments.
:func:`false_alarm_rate` simulates single (non-binary) stars on a given
sampling to calibrate or check a threshold.

Default threshold
-----------------
``snr_threshold = 4.0`` against the mean noise (the classical S/N 4 of
Breger et al. 1993, here in the same amplitude units) with
``curvature_alpha = 1e-3``.  Measured on 20,000 simulated single stars per
sampling (:func:`simulated_sampling`: 3 per cent of segments missing,
per-segment errors log-normal with 30 per cent scatter), the fraction
flagged (any status but ``not_detected``) is 0.27 per cent for 144 ten-day
segments over 1470 d (0.17 binary, 0.09 long-period), 0.37 per cent for
69 segments over 700 d and 0.43 per cent for 284 five-day segments; the
99th percentile of the highest-peak S/N is 3.7-3.8 (analytic 3.72-3.78).
With a beat in one of ten modes that gives S/N ~10-40 in the weighted mean
(flagged 85-98 per cent of the time without the mode check), 0-0.5 per cent
are flagged.  Circular orbits (P = 30-1000 d) are found half of the time at
a1 sin i / c = 4.2 x noise and 97 per cent at 6 x noise (e = 0.5: 4.9 and
85 per cent).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np
import pandas as pd
from scipy import stats

from phasemod.seeding import target_rng

__all__ = [
    "MEDIAN_TO_MEAN",
    "NOISE_EFFICIENCY",
    "DETECTION_COLUMNS",
    "STATUSES",
    "DetectConfig",
    "DelaySearch",
    "mean_delays",
    "segment_length_of",
    "analytic_fap",
    "snr_for_fap",
    "mode_consistency",
    "permutation_fap",
    "classify",
    "spurious_list",
    "simulated_sampling",
    "false_alarm_rate",
]

#: Mean / median of a Rayleigh distribution, sqrt(pi / (4 ln 2)).
MEDIAN_TO_MEAN = float(np.sqrt(np.pi / (4.0 * np.log(2.0))))

#: Independent amplitudes per resolution element 1/T that the median of a
#: 10x oversampled grid is worth, in the noise-estimate error of
#: :func:`analytic_fap`.  Calibrated on 20,000 simulated white-noise curves
#: each of 69, 144 and 284 segments: with 2 the analytic FAP is within 25 per
#: cent of (and slightly above, i.e. conservative against) the simulated one
#: at S/N 3.4-4.2.
NOISE_EFFICIENCY = 2.0

#: The statuses :func:`classify` returns.
STATUSES = ("binary", "long_period_candidate", "not_detected", "unsuitable")


@dataclass(frozen=True)
class DetectConfig:
    """Settings of the detection step (the config's ``detect`` section).

    Attributes
    ----------
    snr_threshold : float
        Minimum S/N (peak amplitude / mean-equivalent noise) of a detection.
    fmin_cycles : float
        Lowest searched frequency, in cycles per data span (fmin = fmin_cycles / T).
    fmax : float or None
        Highest searched frequency [c/d]; None gives 1/(2 Delta t) - 1/T.
    oversample : float
        Frequency grid points per resolution element 1/T.
    weighted : bool
        Weight the spectrum and fits by 1/tau_err^2 (else equal weights).
    mask_harmonics : int
        Harmonics of the peak masked (+-1/T each) from the noise estimate.
    min_cycles_binary : float
        A significant peak at a period longer than T / min_cycles_binary is
        reported as ``long_period_candidate``: too few cycles to fix a period.
    curvature_degree : int
        Degree of the polynomial tested against a straight line (>= 2).
    curvature_alpha : float
        False-alarm probability of the curvature (F) test.
    consistency_alpha : float
        A peak (or curvature) whose per-mode coefficients disagree at
        p < consistency_alpha is spurious (not common to all modes).
    consistency_tolerance : float
        Relative disagreement between the modes' signals tolerated on top
        of their errors (see :func:`mode_consistency`).
    consistency_antiphase : bool
        Accept modes that show the signal in antiphase (PB2 binaries).
    max_peaks : int
        At most this many spurious peaks are prewhitened; a significant,
        inconsistent peak left after that makes the target ``not_detected``.
    n_permutations : int
        Permutations for the permutation FAP (0: analytic FAP only).
    min_segments : int
        Fewer usable segments make the target ``unsuitable``.
    """

    snr_threshold: float = 4.0
    fmin_cycles: float = 1.0
    fmax: float | None = None
    oversample: float = 10.0
    weighted: bool = True
    mask_harmonics: int = 10
    min_cycles_binary: float = 1.5
    curvature_degree: int = 3
    curvature_alpha: float = 1e-3
    consistency_alpha: float = 1e-3
    consistency_tolerance: float = 0.25
    consistency_antiphase: bool = True
    max_peaks: int = 3
    n_permutations: int = 0
    min_segments: int = 10

    @classmethod
    def from_mapping(cls, mapping=None, **overrides) -> "DetectConfig":
        """Build from a config dict (e.g. ``config["detect"]``); unknown keys are an error."""
        values = dict(mapping or {})
        values.update(overrides)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"detect config: unknown key(s) {unknown}; known: {sorted(known)}")
        cfg = cls(**values)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        """Raise ValueError on settings that cannot work."""
        if not self.snr_threshold > 0:
            raise ValueError(f"detect config: snr_threshold must be positive, got {self.snr_threshold}")
        if not self.oversample >= 1:
            raise ValueError(f"detect config: oversample must be >= 1, got {self.oversample}")
        if self.curvature_degree < 2:
            raise ValueError(f"detect config: curvature_degree must be >= 2, got {self.curvature_degree}")
        for name in ("curvature_alpha", "consistency_alpha"):
            if not 0 < getattr(self, name) < 1:
                raise ValueError(f"detect config: {name} must be in (0, 1), got {getattr(self, name)}")
        if self.max_peaks < 1 or self.min_segments < 5 or self.mask_harmonics < 1:
            raise ValueError("detect config: need max_peaks >= 1, mask_harmonics >= 1 and min_segments >= 5")

    def as_dict(self) -> dict:
        return asdict(self)


def _config(config) -> DetectConfig:
    if config is None:
        return DetectConfig()
    if isinstance(config, DetectConfig):
        return config
    return DetectConfig.from_mapping(config)


# --------------------------------------------------------------------------
# input tables
# --------------------------------------------------------------------------


def _clean(frame: pd.DataFrame, what: str):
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
    """The weighted-mean time-delay curve of a :func:`phasemod.timedelays.timedelay.measure_time_delays` table.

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


def _mode_curves(delays: pd.DataFrame) -> list:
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
# false-alarm probabilities
# --------------------------------------------------------------------------


def analytic_fap(snr, bandwidth, n_noise=None):
    """False-alarm probability of the highest peak for white Gaussian delays.

    With ``z = pi snr^2 / 4`` (the peak power in units of the noise power;
    ``snr`` is measured against the *mean* amplitude, and a single Rayleigh
    amplitude exceeds ``snr`` times its mean with probability ``exp(-z)``),
    the maximum over a continuous frequency range has (Baluev 2008, MNRAS
    385, 1279, the "Davies bound" for a periodogram with known noise)

        FAP(z) ~ 1 - (1 - exp(-z)) exp(-W sqrt(z) exp(-z)),

    where ``W = (fmax - fmin) T_eff`` and ``T_eff = sqrt(4 pi var(t))`` (about
    the time span for even sampling).  When the noise level is itself
    estimated from the spectrum (median of ``n_noise`` independent
    amplitudes, relative standard deviation ``1 / (2 ln 2 sqrt(n_noise))``),
    the S/N carries that error too; the FAP is then averaged over it
    (Gauss-Hermite quadrature).  This is what :class:`DelaySearch` does.

    Parameters
    ----------
    snr : float or array_like
        Peak amplitude / mean noise amplitude.
    bandwidth : float
        W, the number of resolution elements searched (dimensionless).
    n_noise : float or array_like, optional
        Independent frequencies in the noise estimate; None: noise known exactly.

    Returns
    -------
    float or numpy.ndarray
    """
    snr = np.asarray(snr, dtype=float)
    if n_noise is None:
        out = _fap_known(snr, bandwidth)
    else:
        delta = 1.0 / (2.0 * np.log(2.0) * np.sqrt(np.asarray(n_noise, dtype=float)))
        x, wts = np.polynomial.hermite_e.hermegauss(24)
        wts = wts / wts.sum()
        out = sum(w * _fap_known(snr * np.maximum(1.0 + delta * xi, 0.0), bandwidth) for xi, w in zip(x, wts))
    return float(out) if np.ndim(out) == 0 else out


def _fap_known(snr, bandwidth):
    z = 0.25 * np.pi * np.asarray(snr, dtype=float) ** 2
    p1 = np.exp(-z)
    tau = bandwidth * np.sqrt(z) * p1
    return np.clip(-np.expm1(np.log1p(-np.minimum(p1, 1.0 - 1e-16)) - tau), 0.0, 1.0)


def snr_for_fap(fap, bandwidth, n_noise=None):
    """S/N at which :func:`analytic_fap` equals ``fap`` (its inverse, by root finding)."""
    from scipy.optimize import brentq

    return float(brentq(lambda s: analytic_fap(s, bandwidth, n_noise) - fap, 0.5, 20.0, xtol=1e-6))


# --------------------------------------------------------------------------
# the search on one sampling, vectorised over many delay curves
# --------------------------------------------------------------------------


def _legendre_basis(x: np.ndarray, degree: int) -> np.ndarray:
    """Columns P_0(x) .. P_degree(x) for x in [-1, 1] (well conditioned)."""
    return np.polynomial.legendre.legvander(x, degree)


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
    """

    def __init__(self, time, tau_err, segment_length, config=None, prewhiten=()):
        self.config = cfg = _config(config)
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
        self._t0 = 0.5 * (t[0] + t[-1])
        self.prewhiten = tuple(float(f) for f in prewhiten)
        x = (t - self._t0) / (0.5 * self.span)  # in [-1, 1]
        poly = _legendre_basis(x, cfg.curvature_degree)
        waves = [g(2.0 * np.pi * f * (t - self._t0)) for f in self.prewhiten for g in (np.cos, np.sin)]
        basis = np.column_stack([poly[:, :2], *waves, poly[:, 2:]])
        # Orthonormal basis in the weighted metric; QR keeps the column order,
        # so the first n_null columns span the null model (line + prewhitened
        # sinusoids) and the rest the curvature terms beyond it.
        q, _ = np.linalg.qr(self._sw[:, None] * basis)
        self._q = q
        self.n_null = 2 + len(waves)
        if self.n - q.shape[1] < 5:
            raise ValueError(f"DelaySearch: {self.n} segments are too few for {q.shape[1]} model terms")
        arg = 2.0 * np.pi * np.multiply.outer(self.freq, t - self._t0)
        scale = 2.0 / w.sum()
        self._cos = np.cos(arg) * (scale * self._sw)  # acts on sqrt(w) * residual
        self._sin = np.sin(arg) * (scale * self._sw)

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
        return np.hypot(self._cos @ r, self._sin @ r)

    def amplitude_at(self, values, freq) -> np.ndarray:
        """Amplitudes [s] of the residual curves at arbitrary frequencies [c/d], shape (len(freq), B)."""
        r = self.whitened_residuals(values)
        arg = (
            2.0
            * np.pi
            * np.multiply.outer(np.atleast_1d(np.asarray(freq, dtype=float)), self.time - self._t0)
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

    def _masks(self, exclude) -> np.ndarray:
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
        return self._peaks_from_amplitudes(amp, self._masks(exclude))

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
        f_stat = (dchi2 / k) / (chi2_poly / dof)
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


def _masked_median(values: np.ndarray, use: np.ndarray) -> np.ndarray:
    """Median of each column of ``values`` over the rows where ``use`` is True."""
    filled = np.where(use, values, np.inf)
    srt = np.sort(filled, axis=0)
    n = use.sum(axis=0)
    lo = np.take_along_axis(srt, ((n - 1) // 2)[None, :], axis=0)[0]
    hi = np.take_along_axis(srt, (n // 2)[None, :], axis=0)[0]
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------
# is a signal common to all modes?
# --------------------------------------------------------------------------


def mode_consistency(mode_curves, basis, span_mid, span, weighted=True, tolerance=0.25, antiphase=True):
    """Do all modes show the same signal? (an orbit delays every mode equally)

    Each mode's delays are fitted by weighted least squares with an offset, a
    gradient and the columns of ``basis``; the basis coefficients of the
    modes are compared with their common (inverse-covariance weighted) mean.
    Each mode's covariance is multiplied by its reduced chi^2 where that
    exceeds 1, so that underestimated errors or other signals do not make
    a real orbit look inconsistent, and a systematic term
    ``(tolerance |common|)^2`` is added to it: in real stars the modes'
    delay curves agree to ~10-20 per cent only (unresolved neighbours,
    intrinsic phase wander; e.g. KIC 9651065, whose nine modes give
    a1 sin i / c = 160-280 s), which formal errors of a few seconds would
    call inconsistent.  A beat in one mode, with nothing in the others,
    still deviates by ~1/tolerance times that term in every other mode.

    Parameters
    ----------
    mode_curves : list of (time, tau, tau_err)
        Per-mode delays ([d], [s], [s]).
    basis : callable
        ``basis(time) -> (n, k)`` array, e.g. cos and sin at the peak frequency.
    span_mid, span : float
        Centre and length [d] of the whole curve (scales the gradient column).
    weighted : bool
        Weights 1/tau_err^2 (else equal weights).
    tolerance : float
        Relative systematic disagreement allowed between modes.
    antiphase : bool
        Let each mode match the common signal or its negative: in a binary
        of two pulsators (PB2) the modes of the companion show the orbit in
        antiphase (varpi + pi).  A beat in one mode still stands out against
        the modes that show nothing.

    Returns
    -------
    dict
        ``chi2``, ``dof``, ``p`` (chi^2 tail probability; 1.0 with fewer
        than two usable modes), ``worst_mode`` (index into ``mode_curves``
        of the largest contribution, -1 if none), ``coefficients`` (list of
        per-mode arrays).
    """
    coefs, covs, index = [], [], []
    for j, (t, y, e) in enumerate(mode_curves):
        if t.size < 8:
            continue
        b = np.asarray(basis(t), dtype=float)
        design = np.column_stack([np.ones_like(t), (t - span_mid) / span, b])
        if t.size <= design.shape[1] + 2:
            continue
        sw = 1.0 / e if weighted else np.ones_like(e)
        a = design * sw[:, None]
        coef, _, rank, _ = np.linalg.lstsq(a, y * sw, rcond=None)
        if rank < design.shape[1]:
            continue
        resid = (y - design @ coef) * sw
        red = resid @ resid / (t.size - design.shape[1])
        if not weighted:
            cov = np.linalg.inv(a.T @ a) * red
        else:
            cov = np.linalg.inv(a.T @ a) * max(1.0, red)
        k = b.shape[1]
        coefs.append(coef[-k:])
        covs.append(cov[-k:, -k:])
        index.append(j)
    if len(coefs) < 2:
        return {
            "chi2": 0.0,
            "dof": 0,
            "p": 1.0,
            "worst_mode": -1,
            "coefficients": coefs,
            "signs": np.ones(len(coefs)),
        }
    k = coefs[0].size
    # Start from the most significant mode's signal; signs align antiphased modes.
    signif = [c @ np.linalg.solve(v, c) for c, v in zip(coefs, covs)]
    common = coefs[int(np.argmax(signif))].copy()
    signs = np.ones(len(coefs))
    for _ in range(4):  # the tolerance and signs depend on the common signal: iterate
        if antiphase:
            signs = np.where([c @ common >= 0 for c in coefs], 1.0, -1.0)
        aligned = [s_ * c for s_, c in zip(signs, coefs)]
        floor = (tolerance * np.linalg.norm(common)) ** 2 * np.eye(k)
        inv = [np.linalg.inv(v + floor) for v in covs]
        common = np.linalg.solve(sum(inv), sum(i @ c for i, c in zip(inv, aligned)))
    terms = np.array([(c - common) @ i @ (c - common) for c, i in zip(aligned, inv)])
    dof = k * (len(coefs) - 1)
    chi2 = float(terms.sum())
    return {
        "chi2": chi2,
        "dof": dof,
        "p": float(stats.chi2.sf(chi2, dof)),
        "worst_mode": int(index[int(np.argmax(terms))]),
        "coefficients": coefs,
        "signs": signs,
    }


def permutation_fap(search: DelaySearch, tau, snr_observed, n_permutations, rng, exclude=()) -> float:
    """Permutation false-alarm probability of the highest peak.

    The line-subtracted delays, divided by their errors, are shuffled among
    the segments (each segment keeps its own error), which destroys any
    coherent signal but keeps the distribution of the noise; the FAP is
    ``(1 + #{max S/N >= observed}) / (1 + n_permutations)``.

    Parameters
    ----------
    search : DelaySearch
    tau : array_like
        Observed delays [s].
    snr_observed : float
    n_permutations : int
    rng : numpy.random.Generator
    exclude : sequence of float
        Masked frequencies [c/d], as in the observed search.
    """
    z = search.residuals(tau)[:, 0] / search.tau_err
    perm = np.argsort(rng.random((search.n, int(n_permutations))), axis=0)
    trials = z[perm] * search.tau_err[:, None]
    snr = search.peak_statistics(trials, exclude)["snr"]
    return float((1 + np.count_nonzero(snr >= snr_observed)) / (1 + n_permutations))


# --------------------------------------------------------------------------
# classification of one target
# --------------------------------------------------------------------------

#: Column metadata {column: (unit, description)} of the rows :func:`classify`
#: returns (merge into targets.parquet; ``snr`` also goes to candidates.parquet).
DETECTION_COLUMNS = {
    "target": ("", "target id"),
    "status": ("", "binary | long_period_candidate | not_detected | unsuitable"),
    "reason": ("", "why the detection step gave this status"),
    "snr": ("", "S/N of the highest non-spurious time-delay peak (amplitude / mean-equivalent noise)"),
    "fap": ("", "false-alarm probability of that peak (permutation if computed, else analytic)"),
    "fap_analytic": (
        "",
        "white-noise false-alarm probability of the peak (Baluev 2008 bound, noise-estimate error included)",
    ),
    "peak_frequency": ("c/d", "frequency of the highest non-spurious peak in the time-delay spectrum"),
    "peak_period": ("d", "1 / peak_frequency"),
    "peak_amplitude": ("s", "amplitude of that peak"),
    "noise": ("s", "noise level of the time-delay spectrum (median x 1.0645, peak and harmonics masked)"),
    "snr_threshold": ("", "S/N threshold of a detection"),
    "td_noise": ("s", "median 1-sigma error of the weighted-mean time delays"),
    "td_scatter": ("s", "rms of the line-subtracted weighted-mean time delays"),
    "n_segments": ("", "segments in the weighted-mean time-delay curve"),
    "span": ("d", "time span of the time-delay curve"),
    "segment_days": ("d", "segment length Delta t"),
    "fmin": ("c/d", "lowest searched orbital frequency"),
    "fmax": ("c/d", "highest searched orbital frequency"),
    "bandwidth": ("", "resolution elements searched, W = (fmax - fmin) T_eff (analytic FAP)"),
    "curvature_fap": ("", "F-test probability of the polynomial against a straight line (white noise)"),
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
}


def _sinusoid_basis(f0, mid):
    return lambda tt: np.column_stack(
        [np.cos(2 * np.pi * f0 * (tt - mid)), np.sin(2 * np.pi * f0 * (tt - mid))]
    )


def spurious_list(row) -> list:
    """The prewhitened spurious frequencies [c/d] of a :func:`classify` row, as a list."""
    text = row.get("spurious_frequencies", "") if hasattr(row, "get") else ""
    return [float(x) for x in str(text or "").split(";") if x.strip() and x.strip().lower() != "nan"]


def _row_template(target, cfg) -> dict:
    row = {k: np.nan for k in DETECTION_COLUMNS}
    row.update(
        target=str(target),
        status="unsuitable",
        reason="",
        snr_threshold=cfg.snr_threshold,
        n_spurious=0,
        spurious_frequencies="",
        consistency_p=1.0,
        n_segments=0,
    )
    return row


def classify(delays: pd.DataFrame, config=None, target: str = "", seed: int = 0, segment_length=None) -> dict:
    """Classify one target from its time delays.

    Parameters
    ----------
    delays : pandas.DataFrame
        A :func:`phasemod.timedelays.timedelay.measure_time_delays` table (per-mode rows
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
    cfg = _config(config)
    row = _row_template(target, cfg)
    t, y, e = mean_delays(delays)
    row["n_segments"] = int(t.size)
    if t.size < cfg.min_segments:
        row["reason"] = f"only {t.size} usable time-delay segments (need {cfg.min_segments})"
        return row
    seg = float(segment_length) if segment_length is not None else segment_length_of(delays)
    try:
        search = DelaySearch(t, e, seg, cfg)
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
    modes = _mode_curves(delays)
    mid, span = search._t0, search.span

    spurious = []  # refined frequencies [c/d] of peaks not common to all modes
    leftover = False  # a significant but inconsistent peak remains after max_peaks prewhitenings
    while True:
        peak = {k: float(v[0]) for k, v in search.peak_statistics(y).items() if k != "amp"}
        if peak["snr"] < cfg.snr_threshold or len(modes) < 2:
            break
        f0 = search.refine_peak(y, peak["peak_frequency"])
        check = mode_consistency(
            modes,
            _sinusoid_basis(f0, mid),
            mid,
            span,
            cfg.weighted,
            cfg.consistency_tolerance,
            cfg.consistency_antiphase,
        )
        row["consistency_p"] = check["p"]
        if check["p"] >= cfg.consistency_alpha:
            peak["peak_frequency"] = f0
            break
        if len(spurious) >= cfg.max_peaks:
            leftover = True
            break
        # Not an orbit: fit it out of the curve (with its side lobes) and look again.
        try:
            search = DelaySearch(t, e, seg, cfg, prewhiten=spurious + [f0])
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
        spurious_frequencies=";".join(f"{f:.6f}" for f in spurious),
    )
    if cfg.n_permutations > 0:
        rng = target_rng(seed, target, "detect-permutation")
        row["fap"] = permutation_fap(search, y, peak["snr"], cfg.n_permutations, rng)
    curv = {k: float(v[0]) for k, v in search.curvature_statistics(y).items()}
    row["curvature_fap"] = curv["curvature_fap"]
    row["delta_bic"] = curv["delta_bic"]
    masked = f"; {len(spurious)} peak(s) not common to all modes prewhitened" if spurious else ""
    period = 1.0 / peak["peak_frequency"]

    if leftover:
        row["status"] = "not_detected"
        row["reason"] = (
            f"highest time-delay peak (P = {period:.4g} d, S/N {peak['snr']:.1f}) is not common to all modes "
            f"(consistency p = {row['consistency_p']:.2g}){masked}"
        )
        return row

    if peak["snr"] >= cfg.snr_threshold:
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

    if curv["curvature_fap"] < cfg.curvature_alpha:
        deg = cfg.curvature_degree
        check = {"p": 1.0}
        if len(modes) >= 2:
            check = mode_consistency(
                modes,
                lambda tt: _legendre_basis((tt - mid) / (0.5 * span), deg)[:, 2:],
                mid,
                span,
                cfg.weighted,
                cfg.consistency_tolerance,
                cfg.consistency_antiphase,
            )
        if check["p"] >= cfg.consistency_alpha:
            row["consistency_p"] = check["p"]
            row["status"] = "long_period_candidate"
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
    return row


# --------------------------------------------------------------------------
# simulated single stars: calibration of the threshold
# --------------------------------------------------------------------------


def simulated_sampling(rng, span=1470.0, segment_length=10.0, missing=0.03, err=2.0, err_scatter=0.3):
    """Segment times and errors of a simulated Kepler-like time-delay curve.

    Parameters
    ----------
    rng : numpy.random.Generator
    span : float
        Data length [d] (Kepler: ~1470 d, i.e. 147 ten-day segments).
    segment_length : float
        Delta t [d].
    missing : float
        Fraction of segments dropped at random (data gaps).
    err : float
        Median 1-sigma delay error [s].
    err_scatter : float
        Log-normal scatter (natural log) of the per-segment errors.

    Returns
    -------
    time, tau_err : numpy.ndarray
        Segment mean times [d] (mid-points jittered by up to 0.5 d, as the
        mean time of a segment's points is) and errors [s].
    """
    n = int(round(span / segment_length))
    mids = segment_length * (np.arange(n) + 0.5) + rng.uniform(-0.5, 0.5, n)
    keep = rng.random(n) >= missing
    keep[[0, -1]] = True  # keep the span
    t = mids[keep]
    return t, err * np.exp(err_scatter * rng.standard_normal(t.size))


def false_alarm_rate(time, tau_err, segment_length, config=None, n_trials=1000, rng=None, chunk=500) -> dict:
    """Fraction of simulated single stars (white Gaussian delays) that get flagged.

    Parameters
    ----------
    time, tau_err : array_like
        The sampling [d] and per-segment errors [s] to simulate on.
    segment_length : float
        Delta t [d].
    config : DetectConfig or dict, optional
    n_trials : int
    rng : numpy.random.Generator, optional
    chunk : int
        Curves per vectorised batch (memory ~ chunk x frequencies x 8 bytes x 3).

    Returns
    -------
    dict
        ``binary``, ``long_period_candidate``, ``flagged`` (rates), ``n_trials``,
        ``snr`` (the max S/N of every trial, for quantiles) and
        ``curvature_fap`` (every trial's curvature probability).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    search = DelaySearch(time, tau_err, segment_length, config)
    status, snr, cfap = [], [], []
    for start in range(0, n_trials, chunk):
        b = min(chunk, n_trials - start)
        y = search.tau_err[:, None] * rng.standard_normal((search.n, b))
        out = search.evaluate(y)
        status.append(out["status"])
        snr.append(out["snr"])
        cfap.append(out["curvature_fap"])
    status = np.concatenate(status)
    return {
        "n_trials": int(n_trials),
        "binary": float(np.mean(status == "binary")),
        "long_period_candidate": float(np.mean(status == "long_period_candidate")),
        "flagged": float(np.mean(status != "not_detected")),
        "snr": np.concatenate(snr),
        "curvature_fap": np.concatenate(cfap),
    }
