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

Real delta Scuti stars are not strictly periodic, and the detector must not
take what they do for an orbit.  Each of the following is an explicit option
of :class:`StarSpec` (all off by default, so that a star without them is the
same, bit for bit, as before they existed):

* intrinsic phase and amplitude wander of a fraction of the modes
  (``wander_*``): each chosen mode's own Ornstein-Uhlenbeck process in
  phase (given as an rms equivalent delay [s]) and in fractional amplitude,
  independent between modes, which is what tells it from an orbit;
* unresolved close pairs (``pair_*``): a partner within less than
  1 / (10 d) of some modes, beating in that mode's phases;
* combination frequencies (``combinations``, ``comb_coupling``) of the
  strongest modes, evaluated from their parents' instantaneous phases, so
  they are delayed by the orbit like their parents (and inherit the wander);
* the ``realistic`` spectrum kind (l <= 4 crowding, Kepler-like amplitudes);
  :data:`REALISTIC_STAR` and :meth:`StarSpec.realistic` combine them all.

Every random draw comes from :func:`phasemod.seeding.target_rng` with the
simulation seed, the target id and a purpose of its own (``simulate/modes1``,
``simulate/noise``, ``simulate/pairs1``, ``simulate/wander1``, ...), so
changing the noise level does not change the modes, switching on one effect
changes no other draw, and each target is reproducible alone.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.signal import lfilter

from phasemod import __version__ as PHASEMOD_VERSION
from phasemod import orbit
from phasemod.config import defaults
from phasemod.constants import DAY
from phasemod.io.canonical import make_lightcurve
from phasemod.seeding import target_rng
from phasemod.simulate.spectra import (
    SPECTRUM_KINDS,
    close_partners,
    combination_modes,
    make_spectrum,
    mode_table,
)
from phasemod.simulate.timestamps import DEFAULT_BARYCENTRIC_AMPLITUDE, kepler_timestamps

__all__ = [
    "SIMULATOR_VERSION",
    "DEFAULT_T_REF",
    "TAU_METHODS",
    "REALISTIC_STAR",
    "StarSpec",
    "parse_quarters",
    "orbit_time_delay",
    "pulsation_signal",
    "modulated_signal",
    "ou_process",
    "intrinsic_modulation",
    "white_noise",
    "red_noise",
    "low_frequency_signal",
    "draw_rv_times",
    "rv_epochs",
    "simulate_star",
    "star_modes",
    "truth_scalars",
    "REALISM_FIELDS",
    "TRUTH_MODE_COLUMNS",
]

#: Version of the simulator's output; bump when the same seed gives other numbers.
SIMULATOR_VERSION = "1.0"

#: Default reference time [BJD - 2400000] of the mode phases and of phi_p.
DEFAULT_T_REF = 55000.0

#: Ways to compute the injected delay: exact Kepler solution or Bessel series.
TAU_METHODS = ("exact", "series")

_RED_NOISE_KINDS = ("ar1", "random_walk")

#: What a real delta Scuti star does, as :class:`StarSpec` fields (issue 14): every
#: mode of l <= 4 with Kepler-like amplitudes, 30 per cent of the modes wandering
#: by 3 s rms in delay and 5 per cent in amplitude with a 100-d correlation time,
#: 20 per cent of the modes with an unresolved partner of 0.2 of their amplitude,
#: and the combinations of the three strongest modes at mu = 0.01 / mmag.
#: Use ``StarSpec.realistic(**fields)``; populations draw these per star instead
#: (:class:`phasemod.simulate.hares.HareDistributions`).
REALISTIC_STAR = {
    "spectrum": "realistic", "l_max": 4,
    "wander_fraction": 0.3, "wander_delay_rms": 3.0, "wander_timescale": 100.0, "wander_amp_frac": 0.05,
    "pair_fraction": 0.2, "pair_amp_ratio": 0.2, "pair_separation_min": 0.001, "pair_separation_max": 0.05,
    "combinations": 3, "comb_coupling": 0.01,
}

#: The StarSpec fields of the real-star effects (zero fractions/counts = off).
REALISM_FIELDS = ("wander_fraction", "wander_delay_rms", "wander_timescale", "wander_amp_frac", "pair_fraction",
                  "pair_amp_ratio", "pair_separation_min", "pair_separation_max", "combinations", "comb_coupling")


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

    spectrum : {"typical", "radial3", "realistic"}
        Kind of generated spectrum (ignored when ``modes`` is given);
        "realistic" keeps every mode of l <= ``l_max`` with Kepler-like
        amplitudes (:func:`~phasemod.simulate.spectra.realistic_spectrum`).
    n_modes : int or "all"
        Number of modes of a "typical" spectrum (the strongest), or "all" =
        every mode generated (the paper's crowding experiments).  None given
        to the constructor means "all" too, but in :meth:`from_dict` (a
        config entry, a table row) None is a missing value and takes the
        default, 12: write "all".
    l_max : int
        Highest spherical degree of a "typical" spectrum (0-4).
    amp_max : float
        Amplitude scale [mmag] (the strongest mode is at most this).
    modes : optional
        Explicit modes of star 1: anything :func:`~phasemod.simulate.spectra.mode_table`
        takes, e.g. ``[(nu [c/d], A [mmag], phi [rad]), ...]``.
    spectrum2, n_modes2, amp_max2, modes2
        The same for star 2 (``n_modes2`` None = as star 1).

    What real stars do (issue 14), to each pulsating star's modes, each star
    and each mode drawn on its own; all off by default:

    wander_fraction : float
        Fraction of the (spectrum's) modes whose phase and amplitude wander,
        0-1; ``floor(fraction * n + 1/2)`` modes chosen at random.
    wander_delay_rms : float
        rms of each wandering mode's phase wander, as the equivalent delay
        [s]: the phase moves by -2 pi nu tau_w(t), tau_w an Ornstein-Uhlenbeck
        process of this stationary rms (1-10 s is typical of real stars).
    wander_timescale : float
        Correlation time of the wander [d] (tens to hundreds of days).
    wander_amp_frac : float
        rms of the fractional amplitude wander: A (1 + a(t)), a an
        independent Ornstein-Uhlenbeck process of the same correlation time.
    pair_fraction : float
        Fraction of the modes given an unresolved partner, 0-1
        (:func:`~phasemod.simulate.spectra.close_partners`).
    pair_amp_ratio : float
        Partner amplitude / mode amplitude, 0-1.
    pair_separation_min, pair_separation_max : float
        Range of the partner's distance from its mode [c/d], log-uniform;
        below 0.1 c/d no 10-d segment resolves the pair.
    combinations : int
        Number of strongest modes whose combination frequencies (2 nu_i,
        nu_i + nu_j, nu_i - nu_j) are added; 0 = none
        (:func:`~phasemod.simulate.spectra.combination_modes`).
    comb_coupling : float
        mu [1/mmag] of the combinations: amplitude mu A_i A_j (mu A_i^2 / 2
        for a harmonic).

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
    n_modes: int | None = 12  # or "all" (the annotation keeps the targets-table column numeric)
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
    wander_fraction: float = 0.0
    wander_delay_rms: float = 0.0
    wander_timescale: float = 100.0
    wander_amp_frac: float = 0.0
    pair_fraction: float = 0.0
    pair_amp_ratio: float = 0.2
    pair_separation_min: float = 0.001
    pair_separation_max: float = 0.05
    combinations: int = 0
    comb_coupling: float = 0.01

    def __post_init__(self):
        self.quarters = parse_quarters(self.quarters)
        self.n_modes = _mode_count(self.n_modes, "n_modes", none="all")
        self.n_modes2 = _mode_count(self.n_modes2, "n_modes2", none=None)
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
        for name in ("noise_mmag", "red_noise_mmag", "lowfreq_mmag", "rv_err", "amp_max", "wander_delay_rms",
                     "wander_amp_frac", "comb_coupling", "combinations"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"StarSpec: {name} must be >= 0, got {getattr(self, name)}")
        for name in ("wander_fraction", "pair_fraction", "pair_amp_ratio"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"StarSpec: {name} must be in [0, 1], got {getattr(self, name)}")
        if not self.wander_timescale > 0:
            raise ValueError(f"StarSpec: wander_timescale must be > 0 d, got {self.wander_timescale}")
        if not 0 < self.pair_separation_min <= self.pair_separation_max:
            raise ValueError("StarSpec: need 0 < pair_separation_min <= pair_separation_max [c/d], got "
                             f"{self.pair_separation_min}, {self.pair_separation_max}")

    @classmethod
    def realistic(cls, **fields) -> "StarSpec":
        """A star with every real-star effect of :data:`REALISTIC_STAR`; ``fields`` override any of them."""
        return cls(**{**REALISTIC_STAR, **fields})

    @property
    def wanders(self) -> bool:
        """True when some modes wander in phase or amplitude."""
        return self.wander_fraction > 0 and (self.wander_delay_rms > 0 or self.wander_amp_frac > 0)

    @property
    def has_pairs(self) -> bool:
        """True when some modes have an unresolved partner."""
        return self.pair_fraction > 0 and self.pair_amp_ratio > 0

    @property
    def has_combinations(self) -> bool:
        """True when combination frequencies are added."""
        return self.combinations > 0 and self.comb_coupling > 0

    @property
    def is_realistic(self) -> bool:
        """True when any of the real-star effects (wander, pairs, combinations) is on."""
        return self.wanders or self.has_pairs or self.has_combinations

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
        for f in dataclasses.fields(cls):  # a JSON list back into a tuple field (to_dict writes lists)
            if isinstance(kwargs.get(f.name), list) and f.name not in ("modes", "modes2"):
                kwargs[f.name] = tuple(kwargs[f.name])
        for key in ("pulsators", "n_modes", "n_modes2", "l_max", "n_max", "lowfreq_n", "n_rv", "n_rv2",
                    "combinations"):
            if key in kwargs and not (key.startswith("n_modes") and _is_all(kwargs[key])):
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


def _is_all(value) -> bool:
    return isinstance(value, str) and value.strip().lower() == "all"


def _mode_count(value, name, none):
    """A number of modes: a whole number >= 1 or "all"; ``none`` stands for None."""
    if value is None:
        return none
    if _is_all(value):
        return "all"
    if isinstance(value, str):
        value = float(value)
    if isinstance(value, (float, np.floating)) and float(value).is_integer():
        value = int(value)
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
        raise ValueError(f'StarSpec: {name} must be a whole number >= 1 or "all", got {value!r}')
    return int(value)


def _spectrum_count(n_modes):
    """The ``n_modes`` argument of the spectrum generators: None = every mode."""
    return None if n_modes == "all" else n_modes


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


def modulated_signal(t, modes, tau=None, t_ref=DEFAULT_T_REF, wander=None, combinations=None,
                     chunk=4096) -> np.ndarray:
    """Sum of modes with their own delays and amplitudes in time, and their combinations [mmag].

    Mode j is ``A_j (1 + a_j(t)) cos(theta_j(t))`` with
    ``theta_j = 2 pi nu_j (t - t_ref - (tau(t) + tau_j(t)) / 86400) + phi_j``:
    the orbit's delay ``tau`` is common to every mode, the intrinsic
    ``tau_j`` and ``a_j`` are the mode's own.  A combination of parents i, j
    is ``factor A_i(t) A_j(t) cos(theta_i(t) + sign theta_j(t))``, so it
    carries its parents' phase and amplitude modulation.  Without
    ``wander`` and ``combinations`` this is :func:`pulsation_signal` (to
    rounding).

    Parameters
    ----------
    t : array_like
        Times [BJD - 2400000].
    modes : mode table or sequence
        The modes (:func:`~phasemod.simulate.spectra.mode_table`).
    tau : array_like, optional
        The orbit's time delay at each time [s].
    t_ref : float, optional
        Reference time of the phases [BJD - 2400000].
    wander : dict, optional
        The modes' own modulation (:func:`intrinsic_modulation`): ``rows``
        (the modes that wander, rows of ``modes``), ``tau`` (shape
        (n_rows, n_times): their extra delays tau_j [s], i.e. the phase
        wander as an equivalent delay) and ``amp`` (same shape: their
        fractional amplitude changes a_j; the amplitude is clipped at 0).
    combinations : DataFrame, optional
        Rows ``i, j, sign, factor`` (:func:`~phasemod.simulate.spectra.combination_modes`),
        i and j being rows of ``modes``.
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
    if combinations is not None and len(combinations):
        ci, cj = combinations["i"].to_numpy(int), combinations["j"].to_numpy(int)
        csign, cfactor = combinations["sign"].to_numpy(float), combinations["factor"].to_numpy(float)
    else:
        ci = cj = np.array([], dtype=int)
    rows = np.asarray(wander["rows"], dtype=int) if wander is not None else np.array([], dtype=int)
    out = np.empty(x.size)
    for i in range(0, x.size, chunk):
        sl = slice(i, i + chunk)
        theta = np.multiply.outer(x[sl], omega) + phase
        a = np.broadcast_to(amp, theta.shape)
        if rows.size:
            theta[:, rows] -= wander["tau"][:, sl].T / DAY * omega[rows]
            a = a.copy()
            a[:, rows] *= np.clip(1.0 + wander["amp"][:, sl].T, 0.0, None)
        block = np.sum(a * np.cos(theta), axis=1)
        if ci.size:
            block += np.sum(cfactor * a[:, ci] * a[:, cj] * np.cos(theta[:, ci] + csign * theta[:, cj]), axis=1)
        out[sl] = block
    return out


def ou_process(rng: np.random.Generator, t, rms: float, timescale: float) -> np.ndarray:
    """A stationary Ornstein-Uhlenbeck process at the times ``t``.

    Zero mean, stationary rms ``rms``, correlation ``exp(-|dt| / timescale)``.
    It is sampled exactly on a uniform grid of step ``min(timescale / 50,
    0.5 d)`` over the span of ``t`` (an AR(1) recursion, run by
    :func:`scipy.signal.lfilter`) and interpolated linearly to ``t``: the
    process hardly changes over one step, and a few thousand grid points
    serve the ~65,000 stamps of a Kepler light curve.  The interpolation
    lowers the variance between grid points by at most
    ``step / (2 timescale)`` = 1 per cent.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source.
    t : array_like
        Increasing times [d].
    rms : float
        Stationary rms (any unit); 0 gives zeros.
    timescale : float
        Correlation time [d], > 0.

    Returns
    -------
    numpy.ndarray
        The process at ``t``.
    """
    t = np.asarray(t, dtype=float)
    if rms == 0 or t.size == 0:
        return np.zeros(t.size)
    if not timescale > 0:
        raise ValueError(f"Ornstein-Uhlenbeck timescale must be > 0 d, got {timescale}")
    step = min(timescale / 50.0, 0.5)
    n = int(np.ceil((t[-1] - t[0]) / step)) + 2
    a = math.exp(-step / timescale)
    eps = rng.standard_normal(n)
    drive = np.concatenate([[rms * eps[0]], rms * math.sqrt(1.0 - a * a) * eps[1:]])
    x = lfilter([1.0], [1.0, -a], drive)  # x[k] = a x[k-1] + drive[k]: stationary from the start
    return np.interp(t, t[0] + step * np.arange(n), x)


def intrinsic_modulation(rng: np.random.Generator, t, n_modes: int, fraction: float, delay_rms: float,
                         amp_frac: float, timescale: float, rng_amp: np.random.Generator | None = None) -> dict:
    """Each mode's own phase and amplitude wander: independent processes for a fraction of the modes.

    ``floor(fraction * n_modes + 1/2)`` modes are chosen at random; each
    gets an Ornstein-Uhlenbeck delay ``tau_j(t)`` of rms ``delay_rms`` [s]
    (phase -2 pi nu_j tau_j) and an independent fractional amplitude
    ``a_j(t)`` of rms ``amp_frac``, both of correlation time ``timescale``
    (:func:`ou_process`).  No two modes share a process: a common delay is
    an orbit, a mode's own is the star.

    Parameters
    ----------
    rng : numpy.random.Generator
        Random source of the choice of modes and of the phase wander.
    t : array_like
        Times [d].
    n_modes : int
        Number of modes.
    fraction : float
        Fraction of them that wander, 0-1.
    delay_rms : float
        rms equivalent delay of the phase wander [s].
    amp_frac : float
        rms fractional amplitude wander.
    timescale : float
        Correlation time [d].
    rng_amp : numpy.random.Generator, optional
        Random source of the amplitude wander (default ``rng``); a stream of
        its own keeps the phase wander the same whether or not the amplitude
        wanders.

    Returns
    -------
    dict
        ``rows`` (indices of the wandering modes, increasing), ``tau``
        (shape (n_rows, n_times): their extra delays [s]) and ``amp`` (same
        shape: their fractional amplitude changes), as
        :func:`modulated_signal` takes them.
    """
    t = np.asarray(t, dtype=float)
    rng_amp = rng if rng_amp is None else rng_amp
    k = int(np.floor(float(fraction) * n_modes + 0.5))
    rows = np.sort(rng.choice(n_modes, size=k, replace=False)) if k else np.array([], dtype=int)
    tau = np.array([ou_process(rng, t, delay_rms, timescale) for _ in rows]).reshape(k, t.size)
    amp = np.array([ou_process(rng_amp, t, amp_frac, timescale) for _ in rows]).reshape(k, t.size)
    return {"rows": rows.astype(int), "tau": tau, "amp": amp}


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
def simulate_star(spec: StarSpec | dict, seed: int = 0, target: str = "hare", timestamps=None):
    """Simulate the Kepler light curve (and optional RVs) of one star.

    Parameters
    ----------
    spec : StarSpec or dict
        The star; a dict goes through :meth:`StarSpec.from_dict`.
    seed : int, optional
        Simulation seed (the survey's config seed).
    target : str, optional
        Target id; with ``seed`` it fixes every random draw.
    timestamps : (array_like, array_like), optional
        (time [BJD - 2400000], quarter) to sample instead of the Kepler
        schedule of ``spec.quarters`` (e.g. TESS sectors:
        :func:`phasemod.simulate.tess.simulate_tess_star`).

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
        simulator_version`` and the real-star fields (:data:`REALISM_FIELDS`);
        and ``modes`` (DataFrame, :data:`TRUTH_MODE_COLUMNS`: star, l, nu,
        amp, phase of every injected sinusoid, its ``kind`` "mode",
        "partner" or "combination", the ``parents`` of a partner or
        combination, and the ``wander_delay_rms`` [s] and
        ``wander_amp_frac`` of a wandering mode), ``low_frequency``
        (DataFrame of the low-frequency sinusoids), ``rv1`` / ``rv2``
        (DataFrames time, rv, rv_err, or None), ``tau1`` / ``tau2``
        (injected orbit delays at each time stamp [s]; tau2 None for one
        pulsator), ``wander1`` / ``wander2`` (each star's mode wander as
        :func:`intrinsic_modulation` returns it, rows of that star's modes;
        None when no mode wanders).  ``n_modes`` / ``n_modes2`` count the
        spectrum's modes (partners and combinations not included).
    """
    if isinstance(spec, dict):
        spec = StarSpec.from_dict(spec)
    target = str(target)

    def rng(purpose):
        return target_rng(seed, target, "simulate/" + purpose)

    if timestamps is None:
        time, quarter = kepler_timestamps(spec.quarters, gaps=spec.gaps,
                                          barycentric_amplitude=spec.barycentric_amplitude)
    else:
        time, quarter = np.asarray(timestamps[0], dtype=float), np.asarray(timestamps[1])
    tp = spec.tp

    modes1, modes2 = star_modes(spec, seed, target)
    tau1 = orbit_time_delay(time, spec.porb, spec.asini, spec.e, spec.varpi, tp, spec.tau_method, spec.n_max)
    flux, parts1, wander1 = _star_light(spec, modes1, time, tau1, rng, 1)
    mode_parts = [parts1.assign(star=1)]
    tau2 = wander2 = None
    if spec.pulsators == 2:
        tau2 = orbit_time_delay(time, spec.porb, spec.asini2, spec.e, spec.varpi2, tp,
                                spec.tau_method, spec.n_max)
        flux2, parts2, wander2 = _star_light(spec, modes2, time, tau2, rng, 2)
        flux = flux + flux2
        mode_parts.append(parts2.assign(star=2))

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

    modes = pd.concat(mode_parts, ignore_index=True)[list(TRUTH_MODE_COLUMNS)]
    truth = truth_scalars(spec, seed, target, tp)
    truth.update(n_modes=len(modes1), n_modes2=0 if modes2 is None else len(modes2), n_points=int(time.size),
                 modes=modes, low_frequency=low_modes, rv1=rv1, rv2=rv2, tau1=tau1, tau2=tau2,
                 wander1=wander1, wander2=wander2)
    return lc, truth


def star_modes(spec: StarSpec, seed: int = 0, target: str = "hare"):
    """The spectra of the pulsating star(s) of ``spec``, as :func:`simulate_star` draws them.

    The modes of each star's spectrum only (explicit ``modes``, or the
    generated kind), before close partners and combinations are added.

    Parameters
    ----------
    spec : StarSpec
        The system.
    seed : int, optional
        Simulation seed.
    target : str, optional
        Target id.

    Returns
    -------
    modes1 : pandas.DataFrame
        Mode table of star 1.
    modes2 : pandas.DataFrame or None
        Mode table of star 2 of a PB2 system (kept 0.1 c/d clear of star 1's
        modes), None for one pulsator.
    """
    if spec.modes is not None:
        modes1 = mode_table(spec.modes, "modes")
    else:
        modes1 = make_spectrum(spec.spectrum, target_rng(seed, str(target), "simulate/modes1"),
                               n_modes=_spectrum_count(spec.n_modes), l_max=spec.l_max, amp_max=spec.amp_max)
    modes2 = None
    if spec.pulsators == 2:
        if spec.modes2 is not None:
            modes2 = mode_table(spec.modes2, "modes2")
        else:
            modes2 = make_spectrum(spec.spectrum2 or spec.spectrum, target_rng(seed, str(target), "simulate/modes2"),
                                   n_modes=_spectrum_count(spec.n_modes2 if spec.n_modes2 is not None
                                                           else spec.n_modes),
                                   l_max=spec.l_max,
                                   amp_max=spec.amp_max2 if spec.amp_max2 is not None else spec.amp_max,
                                   avoid=modes1["nu"].to_numpy())
    return modes1, modes2


#: Columns of the truth's mode table (``truth["modes"]``, ``modes.parquet`` of a hare catalogue).
TRUTH_MODE_COLUMNS = ("star", "l", "nu", "amp", "phase", "kind", "parents", "wander_delay_rms", "wander_amp_frac")


def _star_light(spec: StarSpec, modes, time, tau, rng, star: int):
    """One pulsating star's flux [mmag], its modes for the truth, and its modes' wander (or None).

    Without the real-star effects this is :func:`pulsation_signal`, exactly
    as before they existed.  With them: the close partners join the modes,
    a fraction of the spectrum's modes wander, and the combinations of the
    strongest modes (partners included) follow their parents.  The truth's
    ``kind`` is "mode", "partner" or "combination"; ``parents`` names the
    rows (of this star's modes) a partner or combination comes from
    ("3", "0+2", "2-0", "1+1").
    """
    base = mode_table(modes)
    nominal = base.assign(kind="mode", parents="", wander_delay_rms=0.0, wander_amp_frac=0.0)
    if not spec.is_realistic:
        return pulsation_signal(time, base, tau, spec.t_ref), nominal, None
    everything, parts = base, [nominal]
    if spec.has_pairs:
        partners = close_partners(base, rng(f"pairs{star}"), spec.pair_fraction, spec.pair_amp_ratio,
                                  (spec.pair_separation_min, spec.pair_separation_max))
        everything = pd.concat([base, mode_table(partners)], ignore_index=True)
        parts.append(mode_table(partners).assign(kind="partner", parents=partners["parent"].astype(str),
                                                 wander_delay_rms=0.0, wander_amp_frac=0.0))
    wander = None
    if spec.wanders:  # the spectrum's own modes wander; a partner keeps its phase
        wander = intrinsic_modulation(rng(f"wander{star}"), time, len(base), spec.wander_fraction,
                                      spec.wander_delay_rms, spec.wander_amp_frac, spec.wander_timescale,
                                      rng_amp=rng(f"wander_amp{star}"))
        parts[0].loc[wander["rows"], ["wander_delay_rms", "wander_amp_frac"]] = (spec.wander_delay_rms,
                                                                                  spec.wander_amp_frac)
    combos = None
    if spec.has_combinations:
        combos = combination_modes(everything, spec.combinations, spec.comb_coupling)
        names = [f"{i}{'+' if sg > 0 else '-'}{j}" for i, j, sg in zip(combos["i"], combos["j"], combos["sign"])]
        parts.append(mode_table(combos).assign(kind="combination", parents=names, wander_delay_rms=0.0,
                                               wander_amp_frac=0.0))
    flux = modulated_signal(time, everything, tau, spec.t_ref, wander, combos)
    return flux, pd.concat(parts, ignore_index=True), wander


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
        single star.  Then the real-star fields (:data:`REALISM_FIELDS`) as
        given.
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
        **{name: getattr(spec, name) for name in REALISM_FIELDS},
    }
