"""Settings of the detection step: the survey config's ``detect`` section as a typed object.

Every default comes from the config schema (``phasemod/config_schema.yaml``,
read by :func:`phasemod.config.defaults`), so that a library call without a
config and a survey without a ``detect`` section detect alike.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from phasemod.config import defaults

__all__ = ["DetectConfig"]

#: The schema's ``detect`` section: the one place where these defaults are written.
_SCHEMA = defaults("detect")


def _default(name: str):
    return field(default=_SCHEMA[name])


@dataclass(frozen=True)
class DetectConfig:
    """Settings of the detection step (the config's ``detect`` section).

    The defaults are those of the config schema (``docs/config.md``).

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
        of their errors (see :func:`phasemod.detection.consistency.mode_consistency`).
    consistency_antiphase : bool
        Accept modes that show the signal in antiphase (PB2 binaries).
    null_noise : bool
        Measure peaks against the star's own orbit-free noise spectrum
        (:func:`phasemod.timedelays.null_delays`) as well as the median noise.
    null_fap : float
        A coherent peak is a detection only if its false-alarm probability
        against the star's own orbit-free curves
        (:func:`phasemod.detection.significance.null_fap`) is below this;
        0 switches the test off.
    null_draws : int
        Orbit-free curves (random sign patterns) of that test.
    beat_fraction : float
        A peak whose phase modulation lies at least at this share in modes
        whose amplitudes swing with it (:func:`phasemod.timedelays.beat_signature`)
        is a beat and prewhitened; 0 switches the test off.
    beat_am_snr : float
        S/N of a mode's amplitude modulation from which it counts as beating.
    sign_blind_fap : float
        False-alarm probability of a sign-blind (PB2) detection
        (:mod:`phasemod.detection.signblind`); 0 switches the search off.
    max_peaks : int
        At most this many spurious peaks are prewhitened; a significant,
        inconsistent peak left after that makes the target ``not_detected``.
    n_permutations : int
        Permutations for the permutation FAP (0: analytic FAP only).
    min_segments : int
        Fewer usable segments make the target ``unsuitable``.
    """

    snr_threshold: float = _default("snr_threshold")
    fmin_cycles: float = _default("fmin_cycles")
    fmax: float | None = _default("fmax")
    oversample: float = _default("oversample")
    weighted: bool = _default("weighted")
    mask_harmonics: int = _default("mask_harmonics")
    min_cycles_binary: float = _default("min_cycles_binary")
    curvature_degree: int = _default("curvature_degree")
    curvature_alpha: float = _default("curvature_alpha")
    consistency_alpha: float = _default("consistency_alpha")
    consistency_tolerance: float = _default("consistency_tolerance")
    consistency_antiphase: bool = _default("consistency_antiphase")
    null_noise: bool = _default("null_noise")
    null_fap: float = _default("null_fap")
    null_draws: int = _default("null_draws")
    beat_fraction: float = _default("beat_fraction")
    beat_am_snr: float = _default("beat_am_snr")
    sign_blind_fap: float = _default("sign_blind_fap")
    max_peaks: int = _default("max_peaks")
    n_permutations: int = _default("n_permutations")
    min_segments: int = _default("min_segments")

    @classmethod
    def from_mapping(cls, mapping=None, **overrides) -> DetectConfig:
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

    @classmethod
    def from_any(cls, config=None) -> DetectConfig:
        """A DetectConfig from None (the defaults), a DetectConfig (itself) or a mapping."""
        if config is None:
            return cls()
        if isinstance(config, cls):
            return config
        return cls.from_mapping(config)

    def for_target(self, detection) -> DetectConfig:
        """These settings with the S/N threshold of one target (its ``snr_threshold_effective``).

        A target whose own orbit-free curves reach high S/N (red noise) has a
        higher effective threshold than the configured one
        (:func:`phasemod.detection.classification.classify`); its detection
        limits and completeness must use it, or they promise orbits the
        detection would not report.
        """
        value = (detection or {}).get("snr_threshold_effective", np.nan)
        value = float(value) if value is not None else np.nan
        if not np.isfinite(value) or value <= self.snr_threshold:
            return self
        return replace(self, snr_threshold=value)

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
        if not 0 <= self.null_fap < 1:
            raise ValueError(f"detect config: null_fap must be in [0, 1), got {self.null_fap}")
        if not 0 <= self.beat_fraction <= 1:
            raise ValueError(f"detect config: beat_fraction must be in [0, 1], got {self.beat_fraction}")
        if self.null_draws < 10:
            raise ValueError(f"detect config: null_draws must be >= 10, got {self.null_draws}")
        if self.max_peaks < 1 or self.min_segments < 5 or self.mask_harmonics < 1:
            raise ValueError("detect config: need max_peaks >= 1, mask_harmonics >= 1 and min_segments >= 5")

    def as_dict(self) -> dict:
        """The settings as a plain dict (the ``detect`` section)."""
        return asdict(self)
