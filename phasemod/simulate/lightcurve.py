"""Synthetic light curves of delta Scuti stars in binaries (the paper's "hare", Sect 2.1).

The observed signal is paper eq 2 with the phases written out,

    L(t) = sum_j A_j cos(2 pi nu_j [t - t_ref - tau(t)] + phi_j),

sampled at Kepler's barycentric long-cadence time stamps, plus noise.  tau(t)
is the light-travel-time delay of eq 3 (seconds; ``tau > 0`` = light arrives
late), from the exact Kepler solution (:func:`phasemod.orbit.time_delay`) or,
as the paper injected it, from the 100-order Bessel series
(:func:`phasemod.orbit.time_delay_series`).  In a PB2 system both stars pulsate;
star 2 moves in anti-phase, ``a2 sin i / c = (a1 sin i / c) / q`` with
``q = m2 / m1`` and ``varpi2 = varpi1 + pi``, so its delays are ``-tau1 / q``.

Every random draw comes from :func:`phasemod.seeding.target_rng` with the
simulation seed, the target id and a purpose of its own (``simulate/modes1``,
``simulate/noise``, ...), so changing the noise level does not change the
modes, and each target is reproducible alone.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from phasemod import __version__ as PHASEMOD_VERSION
from phasemod import orbit
from phasemod.config import defaults
from phasemod.constants import DAY
from phasemod.io.canonical import make_lightcurve
from phasemod.seeding import target_rng
from phasemod.simulate.spectra import SPECTRUM_KINDS, make_spectrum, mode_table
from phasemod.simulate.timestamps import DEFAULT_BARYCENTRIC_AMPLITUDE, kepler_timestamps

__all__ = [
    "SIMULATOR_VERSION",
    "DEFAULT_T_REF",
    "TAU_METHODS",
    "StarSpec",
    "parse_quarters",
    "orbit_time_delay",
    "pulsation_signal",
    "white_noise",
    "red_noise",
    "low_frequency_signal",
    "draw_rv_times",
    "rv_epochs",
    "simulate_star",
    "truth_scalars",
]

#: Version of the simulator's output; bump when the same seed gives other numbers.
SIMULATOR_VERSION = "1.0"

#: Default reference time [BJD - 2400000] of the mode phases and of phi_p.
DEFAULT_T_REF = 55000.0

#: Ways to compute the injected delay: exact Kepler solution or Bessel series.
TAU_METHODS = ("exact", "series")

_RED_NOISE_KINDS = ("ar1", "random_walk")


# --------------------------------------------------------------------------
# The specification of one simulated star
# --------------------------------------------------------------------------
def parse_quarters(quarters) -> tuple[int, ...]:
    """Quarters from an iterable of ints or a string such as ``"0-17"``, ``"1,2,5-7"`` or ``"1;2"``."""
    if isinstance(quarters, str):
        out: list[int] = []
        for part in quarters.replace(";", ",").split(","):
            part = part.strip()
            if not part:
                continue
            if "-" in part:
                a, b = part.split("-", 1)
                out.extend(range(int(a), int(b) + 1))
            else:
                out.append(int(part))
        quarters = out
    elif isinstance(quarters, (int, np.integer)):
        quarters = [int(quarters)]
    return tuple(sorted({int(q) for q in quarters}))


@dataclass
class StarSpec:
    """Everything that defines one simulated star (a "hare").

    Orbit (a single star has ``porb=None`` or ``asini=0``):

    Attributes
    ----------
    porb : float or None
        Orbital period [d].
    asini : float
        a1 sin i / c of the (primary) pulsator [s].
    e : float
        Eccentricity, 0 <= e < 1.
    varpi : float
        Argument of periastron of star 1 [rad].
    phi_p : float
        Phase of periastron in [0, 1): t_p = t_ref + phi_p P.
    t_ref : float
        Reference time [BJD - 2400000] of phi_p and of the mode phases.
    pulsators : int
        1, or 2 for a PB2 system (both stars pulsate).
    q : float
        Mass ratio m2 / m1 (PB2 and RVs of star 2).
    m1 : float
        Primary mass [Msun], only for the derived m2_min in the truth.
    tau_method : {"exact", "series"}
        Exact Kepler delay, or the paper's Bessel series with ``n_max`` orders.
    n_max : int
        Orders of the series.

    Pulsations (star 2's ``*2`` fields default to star 1's settings):

    spectrum : {"typical", "radial3"}
        Kind of generated spectrum (ignored when ``modes`` is given).
    n_modes : int or None
        Number of modes of a "typical" spectrum; None = every mode generated.
    l_max : int
        Highest spherical degree of a "typical" spectrum (0-4).
    amp_max : float
        Amplitude scale [mmag] (the strongest mode is at most this).
    modes : optional
        Explicit modes of star 1: anything :func:`~phasemod.simulate.spectra.mode_table`
        takes, e.g. ``[(nu [c/d], A [mmag], phi [rad]), ...]``.
    spectrum2, n_modes2, amp_max2, modes2
        The same for star 2.

    Time stamps and noise:

    quarters : tuple of int
        Kepler quarters (0-17); a string like "1-4" is accepted.
    gaps : bool
        Leave out the monthly data-download gaps.
    barycentric_amplitude : float
        Amplitude of the barycentric light-time correction of the stamps [s].
    noise_mmag : float
        Gaussian white noise per point [mmag]; also the ``flux_err`` column.
    red_noise_mmag, red_noise_timescale, red_noise_kind
        Red noise: rms [mmag], timescale [d], "ar1" (Ornstein-Uhlenbeck) or
        "random_walk" (rms after one timescale).
    lowfreq_n, lowfreq_mmag, lowfreq_nu_range
        Number, amplitude [mmag] and frequency range [c/d] of low-frequency
        sinusoids (below 5 c/d, for the high-pass filter to remove).
    trend_mmag : float
        Amplitude of a slow polynomial trend over the whole light curve [mmag].

    Radial velocities:

    n_rv, n_rv2 : int
        Number of RV epochs of star 1 and star 2 (uniform over the light curve).
    rv_err : float
        RV uncertainty [km/s]; the RVs scatter by it.
    gamma : float
        Systemic velocity [km/s].
    """

    porb: float | None = None
    asini: float = 0.0
    e: float = 0.0
    varpi: float = 0.0
    phi_p: float = 0.0
    t_ref: float = DEFAULT_T_REF
    pulsators: int = 1
    q: float = 1.0
    m1: float = defaults()["m1"]  # the survey's primary mass [Msun] (phasemod/config_schema.yaml)
    tau_method: str = "exact"
    n_max: int = 100
    spectrum: str = "typical"
    n_modes: int | None = 12
    l_max: int = 4
    amp_max: float = 5.0
    modes: object = None
    spectrum2: str | None = None
    n_modes2: int | None = None
    amp_max2: float | None = None
    modes2: object = None
    quarters: tuple = field(default_factory=lambda: tuple(range(18)))
    gaps: bool = True
    barycentric_amplitude: float = DEFAULT_BARYCENTRIC_AMPLITUDE
    noise_mmag: float = 0.2
    red_noise_mmag: float = 0.0
    red_noise_timescale: float = 1.0
    red_noise_kind: str = "ar1"
    lowfreq_n: int = 0
    lowfreq_mmag: float = 0.0
    lowfreq_nu_range: tuple = (0.02, 3.0)
    trend_mmag: float = 0.0
    n_rv: int = 0
    n_rv2: int = 0
    rv_err: float = 1.0
    gamma: float = 0.0

    def __post_init__(self):
        self.quarters = parse_quarters(self.quarters)
        if self.porb is not None and not (math.isfinite(self.porb) and self.porb > 0):
            raise ValueError(f"StarSpec: porb must be a positive number of days or None, got {self.porb}")
        if not (math.isfinite(self.asini) and self.asini >= 0):
            raise ValueError(f"StarSpec: asini must be >= 0 s, got {self.asini}")
        if not 0.0 <= self.e < 1.0:
            raise ValueError(f"StarSpec: eccentricity must satisfy 0 <= e < 1, got {self.e}")
        if not 0.0 <= self.phi_p < 1.0:
            self.phi_p = float(np.mod(self.phi_p, 1.0))
        if self.pulsators not in (1, 2):
            raise ValueError(f"StarSpec: pulsators must be 1 or 2, got {self.pulsators}")
        if not self.q > 0:
            raise ValueError(f"StarSpec: mass ratio q must be > 0, got {self.q}")
        if self.tau_method not in TAU_METHODS:
            raise ValueError(f"StarSpec: tau_method must be one of {TAU_METHODS}, got {self.tau_method!r}")
        for kind in (self.spectrum, self.spectrum2):
            if kind is not None and kind not in SPECTRUM_KINDS:
                raise ValueError(f"StarSpec: spectrum must be one of {SPECTRUM_KINDS}, got {kind!r}")
        if self.red_noise_kind not in _RED_NOISE_KINDS:
            raise ValueError(f"StarSpec: red_noise_kind must be one of {_RED_NOISE_KINDS}")
        for name in ("noise_mmag", "red_noise_mmag", "lowfreq_mmag", "rv_err", "amp_max"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"StarSpec: {name} must be >= 0, got {getattr(self, name)}")

    @property
    def is_binary(self) -> bool:
        """True when an orbit is injected (a period and a non-zero a1 sin i / c)."""
        return self.porb is not None and self.asini > 0

    @property
    def tp(self) -> float:
        """Time of periastron t_p = t_ref + phi_p P [BJD - 2400000]; NaN without an orbit."""
        return float(orbit.periastron_time(self.phi_p, self.porb, self.t_ref)) if self.porb else math.nan

    @property
    def asini2(self) -> float:
        """a2 sin i / c = (a1 sin i / c) / q of star 2 [s]."""
        return float(orbit.secondary_asini(self.asini, self.q))

    @property
    def varpi2(self) -> float:
        """Argument of periastron of star 2, varpi + pi [rad]."""
        return float(orbit.secondary_varpi(self.varpi))

    @classmethod
    def from_dict(cls, values: dict, ignore_unknown: bool = False) -> "StarSpec":
        """Build a spec from a dict (a config entry or a targets-table row).

        Missing values (None, NaN, empty strings) take the defaults.

        Parameters
        ----------
        values : dict
            Field name -> value.
        ignore_unknown : bool, optional
            Skip keys that are not fields (e.g. ``target``, ``source``) instead
            of raising.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown and not ignore_unknown:
            raise ValueError(f"StarSpec: unknown parameters {unknown}; valid ones are {sorted(names)}")
        kwargs = {k: v for k, v in values.items() if k in names and not _missing(v)}
        for key in ("pulsators", "n_modes", "n_modes2", "l_max", "n_max", "lowfreq_n", "n_rv", "n_rv2"):
            if key in kwargs:
                kwargs[key] = int(kwargs[key])
        return cls(**kwargs)

    def to_dict(self) -> dict:
        """JSON-serialisable dict of every field (modes as lists of [nu, amp, phase, l])."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("modes", "modes2") and v is not None:
                v = mode_table(v, f.name).to_numpy().tolist()
            elif isinstance(v, tuple):
                v = list(v)
            elif isinstance(v, np.generic):
                v = v.item()
            out[f.name] = v
        return out


def _missing(value) -> bool:
    if value is None:
        return True
    if isinstance(value, str):
        return value.strip() == ""
    try:
        return bool(np.isscalar(value) and np.isnan(value))
    except TypeError:
        return False


# --------------------------------------------------------------------------
# Building blocks
# --------------------------------------------------------------------------
def orbit_time_delay(t, porb, asini, e, varpi, tp, method="exact", n_max=100):
    """Injected light-travel-time delay tau(t) [s] of paper eq 3.

    Parameters
    ----------
    t : array_like
        Times [BJD - 2400000].
    porb : float or None
        Orbital period [d]; None (or ``asini == 0``) gives zero delays.
    asini, e, varpi, tp
        a sin i / c [s], eccentricity, argument of periastron [rad], t_p [d].
    method : {"exact", "series"}, optional
        ``exact``: Kepler's equation solved once for all times
        (:func:`phasemod.orbit.time_delay`); ``series``: the Bessel series with
        ``n_max`` orders the paper injected with (eqs 4-5, i.e. eq 8 plus its
        mean), :func:`phasemod.orbit.time_delay_series`.
    n_max : int, optional
        Orders of the series.

    Returns
    -------
    numpy.ndarray
        tau [s].
    """
    t = np.asarray(t, dtype=float)
    if porb is None or not asini:
        return np.zeros_like(t)
    if method == "exact":
        return orbit.time_delay(t, porb, asini, e, varpi, tp)
    if method == "series":
        return orbit.time_delay_series(t, porb, asini, e, varpi, tp, n_max=n_max, include_mean=True)
    raise ValueError(f"unknown time-delay method {method!r}; choose one of {TAU_METHODS}")


def pulsation_signal(t, modes, tau=None, t_ref=DEFAULT_T_REF, chunk=8192) -> np.ndarray:
    """Sum of the modes, ``sum_j A_j cos(2 pi nu_j (t - t_ref - tau/86400) + phi_j)`` [mmag].

    Parameters
    ----------
    t : array_like
        Times [BJD - 2400000].
    modes : mode table or sequence
        See :func:`~phasemod.simulate.spectra.mode_table`.
    tau : array_like, optional
        Time delay at each time [s] (paper eq 2); none if omitted.
    t_ref : float, optional
        Reference time of the phases [BJD - 2400000].
    chunk : int, optional
        Points per block (bounds the memory of the time x mode matrix).

    Returns
    -------
    numpy.ndarray
        Flux [mmag].
    """
    m = mode_table(modes)
    x = np.asarray(t, dtype=float) - t_ref
    if tau is not None:
        x = x - np.asarray(tau, dtype=float) / DAY
    omega = 2.0 * np.pi * m["nu"].to_numpy()
    phase, amp = m["phase"].to_numpy(), m["amp"].to_numpy()
    out = np.empty(x.size)
    for i in range(0, x.size, chunk):
        out[i : i + chunk] = np.cos(np.multiply.outer(x[i : i + chunk], omega) + phase) @ amp
    return out


def white_noise(rng: np.random.Generator, n: int, sigma: float) -> np.ndarray:
    """Gaussian white noise of standard deviation ``sigma`` [mmag] at ``n`` points."""
    return rng.normal(0.0, sigma, n) if sigma > 0 else np.zeros(n)


def red_noise(rng: np.random.Generator, t, amplitude: float, timescale: float,
              kind: str = "ar1") -> np.ndarray:
    """Red noise on irregular time stamps [mmag].

    ``ar1``: an Ornstein-Uhlenbeck process sampled exactly, with stationary rms
    ``amplitude`` and correlation ``exp(-dt / timescale)`` (an AR(1) process for
    evenly spaced points, correct across gaps).  ``random_walk``: Brownian
    motion starting at 0 whose rms displacement after one ``timescale`` is
    ``amplitude``.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    t : array_like
        Increasing times [d].
    amplitude : float
        rms [mmag]; 0 gives zeros.
    timescale : float
        Correlation time [d], > 0.
    kind : {"ar1", "random_walk"}, optional
        Process.
    """
    t = np.asarray(t, dtype=float)
    if amplitude == 0 or t.size == 0:
        return np.zeros(t.size)
    if not timescale > 0:
        raise ValueError(f"red-noise timescale must be > 0 d, got {timescale}")
    dt = np.diff(t)
    eps = rng.normal(size=t.size)
    if kind == "random_walk":
        steps = amplitude * np.sqrt(dt / timescale) * eps[1:]
        return np.concatenate([[0.0], np.cumsum(steps)])
    if kind != "ar1":
        raise ValueError(f"unknown red-noise kind {kind!r}; choose one of {_RED_NOISE_KINDS}")
    a = np.exp(-dt / timescale)
    kick = (amplitude * np.sqrt(1.0 - a * a) * eps[1:]).tolist()
    a = a.tolist()
    x = [amplitude * eps[0]]
    for ai, ki in zip(a, kick):  # recursion across gaps; ~30 ms for a full Kepler light curve
        x.append(ai * x[-1] + ki)
    return np.array(x)


def low_frequency_signal(rng: np.random.Generator, t, n_sinusoids: int = 3, amplitude: float = 1.0,
                         nu_range=(0.02, 3.0), trend: float = 0.0, t_ref: float = DEFAULT_T_REF):
    """Low-frequency sinusoids and a slow trend, for the high-pass filter to remove.

    Frequencies are log-uniform in ``nu_range`` (keep it below 5 c/d),
    amplitudes uniform in [0.5, 1] x ``amplitude``, phases uniform.  The trend
    is ``trend * (c1 x + c2 (x^2 - 1/3))`` with ``x`` running from -1 to 1
    over the light curve and c1, c2 uniform in [-1, 1].

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    t : array_like
        Times [BJD - 2400000].
    n_sinusoids : int, optional
        Number of sinusoids.
    amplitude : float, optional
        Amplitude scale of the sinusoids [mmag].
    nu_range : (float, float), optional
        Frequency range [c/d].
    trend : float, optional
        Trend amplitude [mmag].
    t_ref : float, optional
        Phase reference time [BJD - 2400000].

    Returns
    -------
    signal : numpy.ndarray
        [mmag].
    components : pandas.DataFrame
        The sinusoids as a mode table (``l = -1``).
    """
    t = np.asarray(t, dtype=float)
    lo, hi = nu_range
    if n_sinusoids and not 0 < lo < hi:
        raise ValueError(f"low-frequency nu_range must satisfy 0 < low < high, got {nu_range}")
    n = int(n_sinusoids)
    comps = pd.DataFrame({
        "nu": np.exp(rng.uniform(np.log(lo), np.log(hi), n)) if n else np.array([]),
        "amp": amplitude * rng.uniform(0.5, 1.0, n),
        "phase": rng.uniform(-np.pi, np.pi, n),
        "l": np.full(n, -1),
    })
    signal = pulsation_signal(t, comps, t_ref=t_ref) if n and amplitude else np.zeros(t.size)
    c1, c2 = rng.uniform(-1.0, 1.0, 2)
    if trend and t.size > 1:
        x = 2.0 * (t - t.min()) / (t.max() - t.min()) - 1.0
        signal = signal + trend * (c1 * x + c2 * (x * x - 1.0 / 3.0))
    return signal, mode_table(comps, "low-frequency sinusoids") if n else comps


def draw_rv_times(rng: np.random.Generator, n: int, t_min: float, t_max: float) -> np.ndarray:
    """``n`` sorted RV epochs uniform in [t_min, t_max] [BJD - 2400000]."""
    return np.sort(rng.uniform(t_min, t_max, int(n)))


def rv_epochs(times, porb, asini, e, varpi, tp, rv_err=1.0, gamma=0.0, rng=None) -> pd.DataFrame:
    """Radial velocities of one star at given epochs, with Gaussian errors.

    ``rv = orbit.radial_velocity(t, ...) + N(0, rv_err)``; for star 2 of a PB2
    pass ``orbit.secondary_asini(asini1, q)`` and ``orbit.secondary_varpi(varpi1)``.

    Parameters
    ----------
    times : array_like
        Epochs [BJD - 2400000].
    porb : float or None
        Orbital period [d]; None (or ``asini == 0``) gives ``gamma`` plus noise.
    asini, e, varpi, tp
        a sin i / c [s], eccentricity, argument of periastron [rad], t_p [d].
    rv_err : float or array_like, optional
        1-sigma errors [km/s]; 0 gives exact velocities.
    gamma : float, optional
        Systemic velocity [km/s].
    rng : numpy.random.Generator, optional
        Needed when ``rv_err > 0``.

    Returns
    -------
    pandas.DataFrame
        Columns ``time`` [BJD - 2400000], ``rv`` [km/s], ``rv_err`` [km/s].
    """
    times = np.asarray(times, dtype=float)
    err = np.broadcast_to(np.asarray(rv_err, dtype=float), times.shape).copy()
    if porb is None or not asini:
        rv = np.full(times.shape, float(gamma))
    else:
        rv = orbit.radial_velocity(times, porb, asini, e, varpi, tp, gamma)
    if np.any(err > 0):
        if rng is None:
            raise ValueError("rv_epochs: an rng is needed to add errors (or set rv_err=0)")
        rv = rv + err * rng.normal(size=times.shape)
    return pd.DataFrame({"time": times, "rv": rv, "rv_err": err})


# --------------------------------------------------------------------------
# One star, end to end
# --------------------------------------------------------------------------
def simulate_star(spec: StarSpec | dict, seed: int = 0, target: str = "hare"):
    """Simulate the Kepler light curve (and optional RVs) of one star.

    Parameters
    ----------
    spec : StarSpec or dict
        The star; a dict goes through :meth:`StarSpec.from_dict`.
    seed : int, optional
        Simulation seed (the survey's config seed).
    target : str, optional
        Target id; with ``seed`` it fixes every random draw.

    Returns
    -------
    lc : pandas.DataFrame
        Canonical light curve (:mod:`phasemod.io.canonical`): ``time``
        [BJD - 2400000], ``flux`` [mmag], ``flux_err`` = ``noise_mmag``,
        ``quarter``; ``lc.attrs["provenance"]`` holds the simulator version,
        seed, target and every parameter.
    truth : dict
        Scalars: ``target, seed, is_binary, pulsators, porb, asini, e, varpi,
        phi_p, t_ref, tp, q, asini2, varpi2, mass_function, k1, k2, m2_min, m1,
        noise_mmag, n_modes, n_modes2, spectrum, tau_method, n_points,
        simulator_version``; and ``modes`` (DataFrame: star, l, nu, amp, phase
        of every injected mode), ``low_frequency`` (DataFrame of the
        low-frequency sinusoids), ``rv1`` / ``rv2`` (DataFrames time, rv,
        rv_err, or None), ``tau1`` / ``tau2`` (injected delays at each time
        stamp [s]; tau2 None for one pulsator).
    """
    if isinstance(spec, dict):
        spec = StarSpec.from_dict(spec)
    target = str(target)

    def rng(purpose):
        return target_rng(seed, target, "simulate/" + purpose)

    time, quarter = kepler_timestamps(spec.quarters, gaps=spec.gaps,
                                      barycentric_amplitude=spec.barycentric_amplitude)
    tp = spec.tp

    modes1 = (mode_table(spec.modes, "modes") if spec.modes is not None
              else make_spectrum(spec.spectrum, rng("modes1"), n_modes=spec.n_modes, l_max=spec.l_max,
                                 amp_max=spec.amp_max))
    tau1 = orbit_time_delay(time, spec.porb, spec.asini, spec.e, spec.varpi, tp, spec.tau_method, spec.n_max)
    flux = pulsation_signal(time, modes1, tau1, spec.t_ref)
    mode_parts = [modes1.assign(star=1)]
    modes2, tau2 = None, None
    if spec.pulsators == 2:
        if spec.modes2 is not None:
            modes2 = mode_table(spec.modes2, "modes2")
        else:
            modes2 = make_spectrum(spec.spectrum2 or spec.spectrum, rng("modes2"),
                                   n_modes=spec.n_modes2 if spec.n_modes2 is not None else spec.n_modes,
                                   l_max=spec.l_max,
                                   amp_max=spec.amp_max2 if spec.amp_max2 is not None else spec.amp_max,
                                   avoid=modes1["nu"].to_numpy())
        tau2 = orbit_time_delay(time, spec.porb, spec.asini2, spec.e, spec.varpi2, tp,
                                spec.tau_method, spec.n_max)
        flux = flux + pulsation_signal(time, modes2, tau2, spec.t_ref)
        mode_parts.append(modes2.assign(star=2))

    flux = flux + white_noise(rng("noise"), time.size, spec.noise_mmag)
    flux = flux + red_noise(rng("red_noise"), time, spec.red_noise_mmag, spec.red_noise_timescale,
                            spec.red_noise_kind)
    low, low_modes = low_frequency_signal(rng("low_frequency"), time, spec.lowfreq_n, spec.lowfreq_mmag,
                                          spec.lowfreq_nu_range, spec.trend_mmag, spec.t_ref)
    flux = flux + low

    orbit1 = (spec.porb, spec.asini, spec.e, spec.varpi, tp)
    orbit2 = (spec.porb, spec.asini2, spec.e, spec.varpi2, tp)
    rv1 = rv2 = None
    if spec.n_rv:
        r = rng("rv1")
        rv1 = rv_epochs(draw_rv_times(r, spec.n_rv, time[0], time[-1]), *orbit1, spec.rv_err, spec.gamma, r)
    if spec.n_rv2:
        r = rng("rv2")
        rv2 = rv_epochs(draw_rv_times(r, spec.n_rv2, time[0], time[-1]), *orbit2, spec.rv_err, spec.gamma, r)

    provenance = {
        "simulator": "phasemod.simulate",
        "simulator_version": SIMULATOR_VERSION,
        "phasemod_version": PHASEMOD_VERSION,
        "seed": int(seed),
        "target": target,
        "parameters": spec.to_dict(),
        "tp": None if math.isnan(tp) else tp,
    }
    lc = make_lightcurve(time, flux, np.full(time.size, float(spec.noise_mmag)), quarter, provenance)

    modes = pd.concat(mode_parts, ignore_index=True)[["star", "l", "nu", "amp", "phase"]]
    truth = truth_scalars(spec, seed, target, tp)
    truth.update(n_modes=len(modes1), n_modes2=0 if modes2 is None else len(modes2), n_points=int(time.size),
                 modes=modes, low_frequency=low_modes, rv1=rv1, rv2=rv2, tau1=tau1, tau2=tau2)
    return lc, truth


def truth_scalars(spec: StarSpec, seed, target, tp) -> dict:
    """The true parameters of a simulated system, one scalar each: a truth-table row.

    Parameters
    ----------
    spec : StarSpec
        The system simulated.
    seed : int
        The simulation seed.
    target : str
        Target id.
    tp : float
        Time of periastron [BJD - 2400000] (``spec.tp``); NaN without an orbit.

    Returns
    -------
    dict
        The orbit (``porb`` [d], ``asini`` [s], ``e``, ``varpi`` [rad],
        ``phi_p``, ``tp``), the second pulsator's ``q``, ``asini2`` [s] and
        ``varpi2`` [rad], the derived ``mass_function`` and ``m2_min``
        [Msun] and RV semi-amplitudes ``k1``, ``k2`` [km/s], ``m1`` [Msun],
        ``noise_mmag`` [mmag], the spectrum kind, ``tau_method`` and the
        simulator version.  NaN where a quantity does not apply (the orbit of
        a single star, the second star of a PB1 system); ``asini`` is 0 for a
        single star.
    """
    nan = math.nan
    binary = spec.is_binary
    fm = float(orbit.mass_function(spec.porb, spec.asini)) if binary else nan
    pb2 = spec.pulsators == 2
    return {
        "target": target,
        "seed": int(seed),
        "is_binary": binary,
        "pulsators": spec.pulsators,
        "porb": float(spec.porb) if spec.porb else nan,
        "asini": float(spec.asini) if binary else 0.0,
        "e": float(spec.e) if binary else nan,
        "varpi": float(spec.varpi) if binary else nan,
        "phi_p": float(spec.phi_p) if binary else nan,
        "t_ref": float(spec.t_ref),
        "tp": tp if binary else nan,
        "q": float(spec.q) if pb2 else nan,
        "asini2": spec.asini2 if (binary and pb2) else nan,
        "varpi2": spec.varpi2 if (binary and pb2) else nan,
        "mass_function": fm,
        "k1": float(orbit.semi_amplitude(spec.porb, spec.asini, spec.e)) if binary else nan,
        "k2": float(orbit.semi_amplitude(spec.porb, spec.asini2, spec.e)) if (binary and pb2) else nan,
        "m1": float(spec.m1),
        "m2_min": float(orbit.min_companion_mass(fm, spec.m1)) if binary else nan,
        "noise_mmag": float(spec.noise_mmag),
        "spectrum": "custom" if spec.modes is not None else spec.spectrum,
        "tau_method": spec.tau_method,
        "simulator_version": SIMULATOR_VERSION,
    }
