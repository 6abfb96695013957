"""Completeness through the whole hound: orbits injected into a target's light curve.

:mod:`phasemod.detection.completeness` injects orbits into a target's measured time
delays, which is fast and exact for the detection step.  This module checks
the rest of the chain on a subset of targets: an orbit is put into the light
curve itself, by replacing the fitted signal of the used modes with the same
signal arriving ``tau(t)`` later (paper eq 2), and the light curve goes again
through frequency extraction, time delays and detection, with the survey's
own settings (:func:`phasemod.timedelays.hound.filtered_star_delays`: the
light curve is already high-passed, so it is not filtered again).  It costs
one full hound per injection (~2 s), so the survey runs it for
``injections.per_target`` orbits on a subset of targets only.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod import orbit
from phasemod.detection.classification import classify
from phasemod.detection.config import DetectConfig
from phasemod.config import settings
from phasemod.constants import DAY
from phasemod.photometry.frequencies import sinusoids
from phasemod.seeding import target_rng
from phasemod.timedelays.hound import filtered_star_delays

INJECTION_COLUMNS = {
    "target": ("", "target id"),
    "porb": ("d", "injected orbital period"),
    "asini": ("s", "injected a1 sin i / c"),
    "e": ("", "injected eccentricity"),
    "varpi": ("rad", "injected argument of periastron"),
    "tp": ("d", "injected time of periastron, BJD - 2400000"),
    "status": ("", "detection status of the injected light curve"),
    "peak_period": ("d", "period of the detected time-delay peak"),
    "recovered": ("", "found as binary within 5 per cent of the period, or as long-period candidate beyond the data"),
}


def inject_orbit(time, flux, modes: pd.DataFrame, porb, asini, e, varpi, tp):
    """The light curve with an orbit added to its used modes (paper eq 2).

    Parameters
    ----------
    time, flux : array_like
        Light curve [d], [mmag].
    modes : pandas.DataFrame
        Frequency table (``frequency``, ``amplitude``, ``phase``, ``use``,
        ``t_ref``) of the light curve.
    porb, asini, e, varpi, tp : float
        The orbit (days, seconds, radians).

    Returns
    -------
    numpy.ndarray
        ``flux - model(t) + model(t - tau(t))`` [mmag].
    """
    time = np.asarray(time, dtype=float)
    used = modes[modes["use"]]
    t_ref = float(modes["t_ref"].iloc[0])
    args = (used["frequency"], used["amplitude"], used["phase"], t_ref)
    tau = orbit.time_delay(time, porb, asini, e, varpi, tp) / DAY
    return np.asarray(flux, dtype=float) - sinusoids(time, *args) + sinusoids(time - tau, *args)


def whole_hound_recovery(
    time,
    flux,
    modes: pd.DataFrame,
    n_injections: int,
    asini_range,
    porb_range=(20.0, 1000.0),
    e_max=0.8,
    config=None,
    seed=0,
    target="",
) -> pd.DataFrame:
    """Inject orbits into the light curve and run the hound and detection again.

    Parameters
    ----------
    time, flux : array_like
        The target's (high-passed) light curve [d], [mmag].
    modes : pandas.DataFrame
        Its frequency table.
    n_injections : int
        Orbits to inject (one full hound each).
    asini_range : (float, float)
        a1 sin i / c range [s], drawn log-uniformly (e.g. 1-10 times the
        target's detection limit).
    porb_range : (float, float), optional
        Period range [d], log-uniform.
    e_max : float, optional
        Eccentricities uniform in [0, e_max); angles uniform.
    config : mapping, optional
        The survey's settings (any subset; :func:`phasemod.config.settings`
        fills in the rest): the ``frequencies``, ``timedelays`` and ``detect``
        sections are the hound that the injected light curve meets.
    seed, target
        Draws from ``target_rng(seed, target, "injection")``.

    Returns
    -------
    pandas.DataFrame
        One row per injection, :data:`INJECTION_COLUMNS`.
    """
    cfg = settings(config)
    detect_config = DetectConfig.from_mapping(cfg["detect"])
    rng = target_rng(seed, target, "injection")
    time = np.asarray(time, dtype=float)
    span = time[-1] - time[0]
    rows = []
    for _ in range(int(n_injections)):
        porb = float(np.exp(rng.uniform(*np.log(porb_range))))
        asini = float(np.exp(rng.uniform(*np.log(asini_range))))
        e, varpi = float(rng.uniform(0.0, e_max)), float(rng.uniform(0.0, 2 * np.pi))
        tp = float(time[0] + rng.uniform(0.0, porb))
        injected = inject_orbit(time, flux, modes, porb, asini, e, varpi, tp)
        _, delays, _ = filtered_star_delays(time, injected, cfg)
        row = classify(delays, detect_config, target=target, seed=seed)
        found = row["status"] == "binary" and abs(row["peak_period"] / porb - 1) < 0.05
        found |= row["status"] == "long_period_candidate" and porb > span
        rows.append(
            {"target": target, "porb": porb, "asini": asini, "e": e, "varpi": varpi, "tp": tp,
             "status": row["status"], "peak_period": row["peak_period"], "recovered": bool(found)}
        )
    return pd.DataFrame(rows, columns=list(INJECTION_COLUMNS))
