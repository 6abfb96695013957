"""Validation: scoring catalogues against simulated truth (hare and hounds), and the report.

``scoring``
    The one definition of the truth (what a binary is), of a detection, a
    correct classification, a recovered period and a pull; the per-target
    score table and the default survey's recovery table.
``summaries``
    Survey-level statistics of a score table: completeness, false alarms on
    single stars, pulls, biases, convergence, failures.
``report``
    The Markdown report with its figures (``python -m phasemod.validation``).
"""

from phasemod.validation import report, scoring, summaries
from phasemod.validation.report import stage_costs, write_report
from phasemod.validation.scoring import (
    DETECTED_STATUSES,
    MIN_E_FOR_ANGLES,
    PARAMETERS,
    PERIOD_TOLERANCE,
    RECOVERY_COLUMNS,
    TESTED_STATUSES,
    classified_correctly,
    group_of,
    is_true_binary,
    period_recovered,
    pull,
    recovery_table,
    score_table,
    summary_lines,
    truth_table,
)
from phasemod.validation.summaries import (
    bias_summary,
    binned_completeness,
    convergence_summary,
    failure_summary,
    pull_statistics,
    pull_summary,
    single_star_false_alarms,
    wilson_interval,
)

__all__ = [
    "DETECTED_STATUSES",
    "TESTED_STATUSES",
    "PARAMETERS",
    "PERIOD_TOLERANCE",
    "MIN_E_FOR_ANGLES",
    "RECOVERY_COLUMNS",
    "group_of",
    "is_true_binary",
    "truth_table",
    "classified_correctly",
    "pull",
    "score_table",
    "period_recovered",
    "recovery_table",
    "summary_lines",
    "wilson_interval",
    "binned_completeness",
    "single_star_false_alarms",
    "pull_statistics",
    "pull_summary",
    "bias_summary",
    "convergence_summary",
    "failure_summary",
    "stage_costs",
    "write_report",
    "report",
    "scoring",
    "summaries",
]
