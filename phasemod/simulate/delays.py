"""Simulated time-delay curves: the hound's second half tested without a light curve.

The delays of eq 12 (segment-averaged, :func:`phasemod.orbit.time_delay_series`)
at segment mid-times, with seeded Gaussian noise, in the long table format of
:func:`phasemod.timedelays.measure_time_delays` (``mode == "mean"`` rows).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod import orbit
from phasemod.seeding import target_rng

#: Default start [BJD - 2400000] and span [d] of a simulated delay curve (Kepler-like).
T0, SPAN = 54953.0, 1500.0


def delay_curve(
    porb, asini, e, varpi, phi_p, dt=10.0, sigma=5.0, seed=0, gradient=0.0, t_ref=None,
    noise=True, remove_line=False, name="sim", t0=T0, span=SPAN, n_max=400,
):
    """Segment-averaged delays of an orbit at segment mid-times.

    Parameters
    ----------
    porb, asini, e, varpi, phi_p : float
        The orbit: period [d], a1 sin i / c [s], eccentricity, argument of
        periastron [rad], phase of periastron (t_p = t_ref + phi_p P).
    dt : float, optional
        Segment length [d].
    sigma : float, optional
        1-sigma delay error [s] (the ``tau_err`` column, and the noise).
    seed : int, optional
        Seed; with ``name`` it fixes the noise (:func:`phasemod.seeding.target_rng`).
    gradient : float, optional
        Linear drift added [s/d] (paper Sect 3.2).
    t_ref : float, optional
        Reference time [d]; the middle of the span by default.
    noise : bool, optional
        Add the noise (False: an "Asimov" curve with error bars but no scatter).
    remove_line : bool, optional
        Subtract the least-squares line, as the light curve's frequency fit
        absorbs the linear part of the phases.
    t0, span : float, optional
        Start and length of the data [d].
    n_max : int, optional
        Harmonics of the series.

    Returns
    -------
    table : pandas.DataFrame
        ``mode`` ("mean"), ``time``, ``segment_start``, ``segment_end``,
        ``tau`` [s], ``tau_err`` [s]; ``attrs``: ``segment_length``, ``t_ref``.
    line : numpy.ndarray
        The removed line (slope [s/d], intercept [s]); zeros if none.
    """
    mid = np.arange(t0 + dt / 2, t0 + span - dt / 2 + 1e-9, dt)
    t_ref = t0 + span / 2 if t_ref is None else t_ref
    tp = orbit.periastron_time(phi_p, porb, t_ref)
    tau = orbit.time_delay_series(mid, porb, asini, e, varpi, tp, n_max=n_max, segment_length=dt)
    tau = tau + gradient * (mid - t_ref)
    line = np.zeros(2)
    if remove_line:
        line = np.polyfit(mid - t_ref, tau, 1)
        tau = tau - np.polyval(line, mid - t_ref)
    if noise:
        tau = tau + target_rng(seed, name, "noise").normal(0.0, sigma, mid.size)
    table = pd.DataFrame(
        {
            "mode": "mean",
            "time": mid,
            "segment_start": mid - dt / 2,
            "segment_end": mid + dt / 2,
            "tau": tau,
            "tau_err": np.full(mid.size, float(sigma)),
        }
    )
    table.attrs.update(segment_length=dt, t_ref=t_ref)
    return table, line
