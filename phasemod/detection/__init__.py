"""Detection: the time-delay search, classification, limits, completeness and injections (paper Sect 3.1).

Modules, in the order the detect stage uses them:

``config``
    :class:`DetectConfig`, the ``detect`` section of the survey settings.
``search``
    :class:`DelaySearch`: spectrum, noise level, highest peak and curvature
    test of delay curves on one sampling; the delay tables' readers.
``significance``
    False-alarm probability of a peak: analytic (Baluev 2008), by permutation, and against the star's own orbit-free curves.
``consistency``
    :func:`mode_consistency`: is a signal common to all modes?
``classification``
    :func:`classify`: the status of one target (binary, long-period candidate, ...).
``calibration``
    Simulated single stars: the false-alarm rate of the search on a sampling.
``limits``, ``completeness``, ``injection``
    Detection limits, injection-recovery into the delays, and into the light curve.
"""

from phasemod.detection import calibration, completeness, injection, limits
from phasemod.detection.calibration import simulated_false_alarm_rate, simulated_sampling
from phasemod.detection.classification import DETECTION_COLUMNS, STATUSES, classify, spurious_list
from phasemod.detection.config import DetectConfig
from phasemod.detection.consistency import mode_consistency
from phasemod.detection.search import (
    MEDIAN_TO_MEAN,
    DelaySearch,
    legendre_basis,
    mean_delays,
    mode_curves,
    segment_length_of,
    sinusoid_basis,
)
from phasemod.detection.significance import NOISE_EFFICIENCY, analytic_fap, null_fap, permutation_fap, snr_for_fap

__all__ = [
    "DetectConfig",
    "DelaySearch",
    "MEDIAN_TO_MEAN",
    "NOISE_EFFICIENCY",
    "DETECTION_COLUMNS",
    "STATUSES",
    "classify",
    "spurious_list",
    "mean_delays",
    "mode_curves",
    "segment_length_of",
    "legendre_basis",
    "sinusoid_basis",
    "mode_consistency",
    "analytic_fap",
    "snr_for_fap",
    "permutation_fap",
    "null_fap",
    "simulated_sampling",
    "simulated_false_alarm_rate",
    "calibration",
    "completeness",
    "injection",
    "limits",
]
