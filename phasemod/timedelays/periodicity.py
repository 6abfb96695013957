"""Periodicities in time delays: the orbit's signature, told apart from one mode's beat.

An orbit moves every mode alike, so a periodicity of the weighted-mean
delays is taken for an orbit only if it survives leaving out any one mode
(:func:`shared_by_modes`).  Two pulsators in one orbit (PB2) move in
antiphase and can cancel in the weighted mean; the sign-blind combination
of the modes' delay spectra (:func:`incoherent_spectrum`) keeps them.
:func:`dominant_period` searches both.  These periods guide the choice of
segment length (:mod:`phasemod.timedelays.adaptive`); the detection itself
is :mod:`phasemod.detection`'s.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.photometry import spectrum
from phasemod.timedelays.modulation import beat_signature, mode_series
from phasemod.timedelays.segments import weighted_mean_delay

__all__ = ["shared_by_modes", "incoherent_spectrum", "dominant_period"]


class _Curves:
    """The per-mode delays of one table as arrays, taken out once.

    The weighted-mean curve with every mode, or without one
    (:func:`shared_by_modes` leaves out each in turn, at every candidate
    peak), comes from one (segment time x mode) matrix instead of a pivot of
    the table per call; the columns are the modes in sorted order, as the
    pivot had them, so the weighted sums are the same.
    """

    def __init__(self, delays: pd.DataFrame):
        rows = delays[delays["mode"] != "mean"]
        mode = rows["mode"].to_numpy()
        time = rows["time"].to_numpy(float)
        self.names = [m for m in pd.unique(delays["mode"]) if m != "mean"]  # order of first appearance
        columns = sorted(set(self.names))  # the pivot's column order
        self.column = {name: k for k, name in enumerate(columns)}
        self.times, row = np.unique(time, return_inverse=True)
        col = np.array([self.column[m] for m in mode], dtype=int)
        self.tau = np.full((self.times.size, len(columns)), np.nan)
        self.err = np.full((self.times.size, len(columns)), np.nan)
        self.present = np.zeros((self.times.size, len(columns)), bool)
        self.present[row, col] = True
        self.tau[row, col] = rows["tau"].to_numpy(float)
        self.err[row, col] = rows["tau_err"].to_numpy(float)
        # each mode's own rows, in table order (as delays[delays["mode"] == name] gives them)
        self.rows = {name: np.flatnonzero(mode == name) for name in self.names}
        self.mode_t = {name: time[i] for name, i in self.rows.items()}
        tau_all, err_all = rows["tau"].to_numpy(float), rows["tau_err"].to_numpy(float)
        self.mode_tau = {name: tau_all[i] for name, i in self.rows.items()}
        self.mode_err = {name: err_all[i] for name, i in self.rows.items()}

    def mean_curve(self, exclude=None):
        """Times, weighted-mean delays and errors of the modes but ``exclude`` (as a pivot of the table)."""
        if exclude is not None and exclude in self.column:
            keep = np.array([k != self.column[exclude] for k in range(self.tau.shape[1])])
            tau, err = self.tau[:, keep], self.err[:, keep]
            present = self.present[:, keep].any(axis=1)  # the pivot's index: times some other mode has
            tau, err, times = tau[present], err[present], self.times[present]
        else:
            tau, err, times = self.tau, self.err, self.times
        m, e = weighted_mean_delay(tau, err, axis=1)
        good = np.isfinite(m) & np.isfinite(e)
        return times[good], m[good], e[good]

    def mode_amplitudes(self, name, freqs) -> np.ndarray:
        """Amplitude spectrum [s] of one mode's delays at ``freqs`` [c/d] (direct sums)."""
        return np.atleast_1d(spectrum.amplitude_at(self.mode_t[name], self.mode_tau[name], np.asarray(freqs),
                                                   weights=1 / self.mode_err[name] ** 2))

    def all_mode_amplitudes(self, freqs) -> dict:
        """:meth:`mode_amplitudes` of every mode at ``freqs``, with one set of cosines for all modes."""
        weights = np.zeros(self.tau.shape)
        values = np.zeros(self.tau.shape)
        for name in self.names:
            k = self.column[name]
            ok = np.isfinite(self.tau[:, k])
            values[ok, k] = self.tau[ok, k]
            weights[ok, k] = 1 / self.err[ok, k] ** 2
        z = np.abs(spectrum.dft_columns(self.times, values, np.asarray(freqs), weights))
        return {name: z[:, self.column[name]] for name in self.names}


    def leave_one_out(self):
        """The weighted-mean curve with all modes, then without each (``names`` order), as columns on ``times``.

        Returns values, weights (0 where a curve has no point) and each curve's number of points;
        column ``k`` holds what :meth:`mean_curve` gives (all modes for k = 0, without
        ``names[k - 1]`` after), kept for every candidate frequency.
        """
        if not hasattr(self, "_loo"):
            values = np.zeros((self.times.size, len(self.names) + 1))
            weights = np.zeros_like(values)
            counts = []
            index = {t: i for i, t in enumerate(self.times.tolist())}
            for k, exclude in enumerate([None] + self.names):
                t, m, e = self.mean_curve(exclude)
                rows = np.array([index[x] for x in t.tolist()], dtype=int)
                values[rows, k], weights[rows, k] = m, 1 / e**2
                counts.append(t.size)
            self._loo = values, weights, np.array(counts)
        return self._loo


def _mean_curve(delays, exclude=None):
    return _Curves(delays).mean_curve(exclude)


def _shared(curves: _Curves, freq: float, mode_noise: dict | None = None) -> float:
    names = curves.names
    if len(names) < 2:
        return 1.0
    if mode_noise is not None:
        amps = curves.all_mode_amplitudes([freq])
        z2 = {name: (amps[name][0] / mode_noise[name]) ** 2 for name in names}
        full = np.sqrt(np.mean(list(z2.values())))
        return float(min(np.sqrt(np.mean([v for k, v in z2.items() if k != name])) / full for name in names))
    # the amplitude at freq of the mean curve with all modes and without each, in one direct sum
    values, weights, counts = curves.leave_one_out()
    cols = np.flatnonzero((counts > 2) | (np.arange(counts.size) == 0))
    amp = np.zeros(counts.size)
    amp[cols] = np.abs(spectrum.dft_columns(curves.times, values[:, cols], [freq], weights[:, cols])[0])
    full = amp[0]
    ratios = [amp[k] / full if counts[k] > 2 else 0.0 for k in range(1, counts.size)]
    return float(min(ratios))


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
    return _shared(_Curves(delays), freq, mode_noise)


def _mode_amplitudes(delays: pd.DataFrame, name: str, freqs) -> np.ndarray:
    """Amplitude spectrum [s] of one mode's delays at ``freqs`` [c/d] (direct sums: a few thousand at most)."""
    return _Curves(delays).mode_amplitudes(name, freqs)


def _incoherent(curves: _Curves, fmin: float, fmax: float, oversample: int = 10):
    grid = spectrum.frequency_grid(curves.mean_curve()[0], fmin, fmax, oversample=oversample)
    power, noise = np.zeros(grid.size), {}
    amps = curves.all_mode_amplitudes(grid) if curves.names else {}
    for name in curves.names:
        amp = amps[name]
        noise[name] = float(np.mean(amp))
        power += (amp / noise[name]) ** 2
    return grid, np.sqrt(power / max(len(curves.names), 1)), noise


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
    return _incoherent(_Curves(delays), fmin, fmax, oversample)


def dominant_period(delays: pd.DataFrame, pmin=None, pmax=None, oversample=10, n_peaks=5, min_shared=0.5,
                    incoherent=True, beat_fraction=0.5):
    """Strongest periodicity of the weighted-mean delays that all modes share.

    The ``n_peaks`` highest local maxima of the spectrum are tried in turn; the
    first one that survives leaving out any single mode (:func:`shared_by_modes`
    >= ``min_shared``) and is not a beat (less than ``beat_fraction`` of it in
    modes whose amplitudes swing with their phases,
    :func:`phasemod.timedelays.beat_signature`; 0 switches that off) is
    returned, so a beat signal confined to one mode, or the beats of several
    modes with the same rotational splitting, are not taken for an orbit.  With ``incoherent`` (and two or more modes) the
    sign-blind combination of the modes' spectra (:func:`incoherent_spectrum`)
    is searched the same way, and its peak wins if its S/N is higher: the
    delays of two pulsators in one orbit are in antiphase, and their weighted
    mean can cancel.

    Parameters
    ----------
    delays : pandas.DataFrame
        Output of :func:`~phasemod.timedelays.segments.measure_time_delays`.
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
    curves = _Curves(delays)
    series = mode_series(delays) if beat_fraction > 0 else None
    t, tau, err = curves.mean_curve()
    span = t[-1] - t[0]
    seg = delays.attrs.get("segment_length", 10.0)
    pmin = 2.0 * seg if pmin is None else pmin
    pmax = span if pmax is None else pmax
    grid, amp = spectrum.amplitude_spectrum(t, tau, fmin=1.0 / pmax, fmax=1.0 / pmin, oversample=oversample, weights=1 / err**2)
    noise = np.mean(amp)
    best = (np.nan, 0.0, 0.0)
    def beat(freq):
        return beat_fraction > 0 and beat_signature(delays, freq, series=series)["fraction"] >= beat_fraction

    for k in _highest_maxima(amp, n_peaks):
        if _shared(curves, grid[k]) >= min_shared and not beat(grid[k]):
            best = (1.0 / grid[k], float(amp[k]), float(amp[k] / noise))
            break
    if not incoherent or delays.loc[delays["mode"] != "mean", "mode"].nunique() < 2:
        return best
    # two pulsators: modes in antiphase can cancel in the mean, not in the sign-blind combination
    grid, z, mode_noise = _incoherent(curves, 1.0 / pmax, 1.0 / pmin, oversample=oversample)
    for k in _highest_maxima(z, n_peaks):
        if _shared(curves, grid[k], mode_noise=mode_noise) >= min_shared and not beat(grid[k]):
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
