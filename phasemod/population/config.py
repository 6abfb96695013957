"""Settings of the population statistics: the survey config's ``population`` section as a typed object.

Every default comes from the config schema (``phasemod/config_schema.yaml``,
read by :func:`phasemod.config.defaults`), so a library call without a config
and a survey without a ``population`` section give the same tables.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np

from phasemod.config import defaults

__all__ = ["PopulationConfig"]

#: The schema's ``population`` section: the one place where these defaults are written.
_SCHEMA = defaults("population")


def _default(name: str):
    value = _SCHEMA[name]
    return field(default_factory=lambda: list(value)) if isinstance(value, list) else field(default=value)


@dataclass(frozen=True)
class PopulationConfig:
    """Settings of :mod:`phasemod.population` (the config's ``population`` section; docs/config.md).

    Attributes
    ----------
    porb_bins : list of float
        Edges [d] of the period bins (log-uniform periods within a bin).
    m2_bins : list of float
        Edges [Msun] of the companion-mass bins.
    m2_range : list of float
        ``[lo, hi]`` [Msun]: companions counted in the fraction against period.
    m2_prior : {"log_uniform", "uniform"}
        Distribution of m2 within a bin, for the completeness average and the
        inclination marginalisation of a detected binary.
    n_draws : int
        Posterior draws per candidate.
    use_chains : bool
        Draw from the chain files where they exist.
    n_cosi, n_sub : int
        Quadrature points: in cos i, and per bin in log P and in m2.
    converged_only : bool
        Count only converged fits.
    min_completeness : float
        Floor of a detected target's bin-averaged completeness.
    eccentricity : dict or None
        Eccentricities assumed for companions whose e is unknown (the bins' completeness), as
        ``completeness.eccentricity``; None: the injections' own distribution.
    n_ecc : int
        First-harmonic amplitude factors of that average (:mod:`phasemod.population.eccentricity`).
    long_period : bool
        Add the row of orbits longer than the data (``long_period_candidate`` targets) to the
        fraction against period.
    """

    porb_bins: list = _default("porb_bins")
    m2_bins: list = _default("m2_bins")
    m2_range: list = _default("m2_range")
    m2_prior: str = _default("m2_prior")
    n_draws: int = _default("n_draws")
    use_chains: bool = _default("use_chains")
    n_cosi: int = _default("n_cosi")
    n_sub: int = _default("n_sub")
    converged_only: bool = _default("converged_only")
    min_completeness: float = _default("min_completeness")
    eccentricity: dict | None = _default("eccentricity")
    n_ecc: int = _default("n_ecc")
    long_period: bool = _default("long_period")

    def __post_init__(self):
        for name in ("porb_bins", "m2_bins", "m2_range"):
            edges = np.asarray(getattr(self, name), dtype=float)
            if edges.size < 2 or np.any(edges <= 0) or np.any(np.diff(edges) <= 0):
                raise ValueError(f"population.{name}: need at least two increasing positive edges, got {list(edges)}")
        if self.m2_prior not in ("log_uniform", "uniform"):
            raise ValueError(f"population.m2_prior: log_uniform or uniform, not {self.m2_prior!r}")

    @classmethod
    def from_any(cls, config=None) -> PopulationConfig:
        """From None (the defaults), a PopulationConfig (itself), the ``population`` section or a whole config.

        Raises
        ------
        ValueError
            An unknown key.
        """
        if config is None:
            return cls()
        if isinstance(config, cls):
            return config
        values = dict(config.get("population", config) if "population" in config else config)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"population config: unknown key(s) {unknown}; known: {sorted(known)}")
        return cls(**values)

    def as_dict(self) -> dict:
        """The settings as a plain dict (the ``population`` section)."""
        return asdict(self)
