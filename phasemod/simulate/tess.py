"""TESS hares: the simulator's stars observed in TESS sectors, alone or after Kepler.

:func:`simulate_tess_star` samples a :class:`~phasemod.simulate.lightcurve.StarSpec`
on TESS time stamps (:func:`~phasemod.simulate.timestamps.tess_timestamps`:
sectors, cadences, mid-sector and momentum-dump gaps), optionally after its
Kepler quarters, with the same modes, orbit and noise draws as the Kepler
simulator; the light curve carries ``sector`` and ``cadence`` columns as the
TESS readers produce (:mod:`phasemod.io.canonical`).
"""

from __future__ import annotations

import numpy as np

from phasemod.io.canonical import make_lightcurve
from phasemod.simulate.lightcurve import StarSpec, pulsation_signal, simulate_star
from phasemod.simulate.timestamps import (
    ffi_cadence_s,
    kepler_timestamps,
    parse_sectors,
    tess_noise_mmag,
    tess_timestamps,
)

__all__ = ["resolve_tess_cadence", "tess_hare_timestamps", "simulate_tess_star"]

_KEPLER_LC_S = 1765.4629


def resolve_tess_cadence(cadence):
    """A cadence [s] or, for ``"ffi"``, the FFI cadence of each sector (:func:`ffi_cadence_s`)."""
    if cadence is None or (isinstance(cadence, str) and cadence.strip().lower() in ("", "2min")):
        return 120.0
    if isinstance(cadence, str) and cadence.strip().lower() == "ffi":
        return ffi_cadence_s
    if isinstance(cadence, str) and cadence.strip().lower() in ("20s", "fast"):
        return 20.0
    value = float(cadence)
    if not value > 0:
        raise ValueError(f"TESS cadence must be a positive number of seconds or 'ffi', got {cadence!r}")
    return value


def tess_hare_timestamps(sectors, cadence=120.0, kepler_quarters=None, barycentric_amplitude: float = 0.0):
    """Time stamps of a TESS hare (and of its Kepler quarters first, if given).

    Returns
    -------
    time : numpy.ndarray
        BJD - 2400000 [d], increasing.
    quarter, sector : numpy.ndarray of int16
        Kepler quarter (-1 for TESS points) and TESS sector (-1 for Kepler points).
    cadence : numpy.ndarray
        Sampling interval of each point [s].
    """
    t, sector, cad = tess_timestamps(parse_sectors(sectors), resolve_tess_cadence(cadence),
                                     barycentric_amplitude=barycentric_amplitude)
    quarter = np.full(t.size, -1, dtype="int16")
    if kepler_quarters is not None:
        tk, qk = kepler_timestamps(kepler_quarters)
        t = np.concatenate([tk, t])
        quarter = np.concatenate([qk.astype("int16"), quarter])
        sector = np.concatenate([np.full(tk.size, -1, dtype="int16"), sector])
        cad = np.concatenate([np.full(tk.size, _KEPLER_LC_S), cad])
    return t, quarter, sector.astype("int16"), cad


def simulate_tess_star(spec: StarSpec | dict, sectors, cadence=120.0, *, with_kepler: bool = False,
                       tmag: float | None = None, seed: int = 0, target: str = "hare", tess_phase_offsets=None):
    """Simulate a star observed by TESS (in ``sectors``), after Kepler with ``with_kepler``.

    Parameters
    ----------
    spec : StarSpec or dict
        The star (orbit, modes, noise); ``spec.quarters`` are its Kepler quarters
        when ``with_kepler``.
    sectors : int, str or iterable of int
        TESS sectors (``"14-26"``: the first northern year; consecutive sectors make a
        continuous-viewing-zone star).
    cadence : float or 'ffi', optional
        TESS cadence [s] (20, 120, 200, 600, 1800), or 'ffi' for each sector's FFI cadence.
    with_kepler : bool, optional
        Also the Kepler long-cadence quarters of ``spec.quarters`` (a Kepler-field star
        re-observed by TESS, ~10 yr later).
    tmag : float, optional
        TESS magnitude: the white noise of every point is then
        :func:`~phasemod.simulate.timestamps.tess_noise_mmag` of the first TESS sector's
        cadence (Kepler points keep ``spec.noise_mmag``'s level only without ``tmag``).
    seed, target : optional
        As :func:`~phasemod.simulate.lightcurve.simulate_star` (same draws for the same target).
    tess_phase_offsets : array_like, optional
        A passband phase offset [rad] per mode of the first star (``truth["modes"]`` order),
        added to its phase in the TESS points only: mode j's TESS delays move by
        ``-offset_j / (2 pi nu_j)``.  Exact for modes without wander (the default star);
        the draws are the same as without it.

    Returns
    -------
    lc : pandas.DataFrame
        Canonical light curve with ``sector`` and ``cadence`` columns.
    truth : dict
        As :func:`~phasemod.simulate.lightcurve.simulate_star`, with ``sectors`` and ``tess_cadence``.
    """
    if isinstance(spec, dict):
        spec = StarSpec.from_dict(spec)
    time, quarter, sector, cad = tess_hare_timestamps(sectors, cadence, spec.quarters if with_kepler else None)
    if tmag is not None:
        first = cad[sector >= 0][0]
        spec = StarSpec.from_dict({**spec.to_dict(), "noise_mmag": tess_noise_mmag(float(tmag), float(first))})
    lc, truth = simulate_star(spec, seed=seed, target=target, timestamps=(time, quarter))
    if tess_phase_offsets is not None:
        lc["flux"] = lc["flux"].to_numpy() + _passband_change(time, sector >= 0, truth, tess_phase_offsets)
    # simulate_star sorts nothing (the stamps are increasing): the columns line up with the stamps
    out = make_lightcurve(lc["time"], lc["flux"], lc["flux_err"], lc["quarter"], dict(lc.attrs["provenance"]),
                          sector=sector, cadence=cad)
    out.attrs["provenance"].update(tess_sectors=list(parse_sectors(sectors)), tess_cadence=str(cadence),
                                   with_kepler=bool(with_kepler), tmag=tmag)
    truth.update(sectors=list(parse_sectors(sectors)), tess_cadence=str(cadence), with_kepler=bool(with_kepler))
    return out, truth


def _passband_change(time, tess, truth, offsets):
    """Flux change [mmag] of the TESS points when the first star's modes have phases ``phase + offsets``."""
    modes = truth["modes"]
    modes = modes[modes["star"] == 1] if "star" in modes else modes
    offsets = np.asarray(offsets, dtype=float)
    if offsets.size != len(modes):
        raise ValueError(f"tess_phase_offsets: {offsets.size} values for {len(modes)} modes")
    t, tau = np.asarray(time, dtype=float)[tess], np.asarray(truth["tau1"], dtype=float)[tess]
    out = np.zeros(np.size(time))
    out[tess] = (pulsation_signal(t, modes.assign(phase=modes["phase"] + offsets), tau, truth["t_ref"])
                 - pulsation_signal(t, modes, tau, truth["t_ref"]))
    return out
