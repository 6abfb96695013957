"""Survey-level statistics of a scored hare-and-hounds survey.

Every function takes the per-target table of
:func:`phasemod.validation.scoring.score_table` (whose definitions of a
binary, a detection, a fitted orbit and a pull they use as they stand) and
reduces it to one number or a small table for the validation report:

* detection completeness in bins of a1 sin i / c or P (:func:`binned_completeness`);
* false alarms on single stars (:func:`single_star_false_alarms`);
* pull statistics per orbital element (:func:`pull_statistics`, :func:`pull_summary`);
* biases of the fitted elements (:func:`bias_summary`);
* the fraction of unconverged fits (:func:`convergence_summary`);
* failures by stage and reason (:func:`failure_summary`).

Fractions carry Wilson score intervals (:func:`wilson_interval`).
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from phasemod.validation.scoring import PARAMETERS, TESTED_STATUSES

__all__ = [
    "wilson_interval",
    "binned_completeness",
    "single_star_false_alarms",
    "pull_statistics",
    "pull_summary",
    "bias_summary",
    "convergence_summary",
    "failure_summary",
]


def wilson_interval(k: int, n: int, z: float = 1.0) -> tuple[float, float]:
    """Wilson score interval of a binomial fraction k / n (z = 1: the 68 per cent interval).

    Returns (nan, nan) for n = 0.
    """
    if n <= 0:
        return (np.nan, np.nan)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))


def binned_completeness(table: pd.DataFrame, column: str, edges) -> pd.DataFrame:
    """Fraction of true binaries detected in bins of ``column`` (e.g. asini, porb).

    Bins are [edges[i], edges[i+1]); targets outside every bin are left out.
    Failed targets count as not detected.

    Returns
    -------
    pandas.DataFrame
        lo, hi, n, n_detected, fraction, err_lo, err_hi (Wilson 68 per cent).
    """
    edges = np.asarray(edges, dtype=float)
    binaries = table[table["is_binary"]]
    values = binaries[column].to_numpy(float)
    detected = binaries["detected"].to_numpy(bool)
    rows = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (values >= lo) & (values < hi)
        n, k = int(inside.sum()), int(detected[inside].sum())
        ci = wilson_interval(k, n)
        rows.append(
            {
                "lo": lo,
                "hi": hi,
                "n": n,
                "n_detected": k,
                "fraction": k / n if n else np.nan,
                "err_lo": ci[0],
                "err_hi": ci[1],
            }
        )
    return pd.DataFrame(rows)


def single_star_false_alarms(table: pd.DataFrame) -> dict:
    """False alarms of a survey on its true single stars: those it calls binary or long-period candidate.

    Targets that failed or were unsuitable are left out of the denominator
    (they were never tested).  This is the survey's outcome against its
    truth; the false-alarm rate of the detection statistic alone, on white
    noise, is :func:`phasemod.detection.calibration.simulated_false_alarm_rate`.

    Returns
    -------
    dict
        n_single, n_tested, n_false, rate, ci_lo, ci_hi (Wilson 68 per cent), false_targets.
    """
    singles = table[~table["is_binary"]]
    tested = singles[singles["status"].isin(TESTED_STATUSES)]
    false = tested[tested["detected"]]
    n, k = len(tested), len(false)
    lo, hi = wilson_interval(k, n)
    return {
        "n_single": len(singles),
        "n_tested": n,
        "n_false": k,
        "rate": k / n if n else np.nan,
        "ci_lo": lo,
        "ci_hi": hi,
        "false_targets": list(false["target"]),
    }


def pull_statistics(pulls) -> dict:
    """Summary of a set of pulls: n, mean, std, median, cover68 (|pull| < 1), cover95 (|pull| < 1.96).

    NaNs are dropped.  For honest Gaussian errors mean 0, std 1, cover68 0.683 and cover95 0.95.
    """
    x = np.asarray(pulls, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0, "mean": np.nan, "std": np.nan, "median": np.nan, "cover68": np.nan, "cover95": np.nan}
    return {
        "n": int(x.size),
        "mean": float(x.mean()),
        "std": float(x.std(ddof=1)) if x.size > 1 else np.nan,
        "median": float(np.median(x)),
        "cover68": float(np.mean(np.abs(x) < 1.0)),
        "cover95": float(np.mean(np.abs(x) < 1.96)),
    }


def pull_summary(table: pd.DataFrame, mask=None) -> pd.DataFrame:
    """:func:`pull_statistics` per scored element (``PARAMETERS``) over the rows in ``mask`` (default all)."""
    sub = table if mask is None else table[np.asarray(mask, dtype=bool)]
    rows = [{"parameter": name, **pull_statistics(sub[f"{name}_pull"])} for name in PARAMETERS]
    return pd.DataFrame(rows)


def bias_summary(table: pd.DataFrame, mask=None) -> pd.DataFrame:
    """Biases of the fitted elements over fitted binaries (in ``mask``, default all).

    porb, asini, mass_function: fractional error fit / true - 1; e: fit - true.
    Gives the median and the 16/84 per cent points of the error over targets.
    """
    sub = table[table["is_binary"] & table["fitted"]]
    if mask is not None:
        sub = table[np.asarray(mask, dtype=bool) & table["is_binary"] & table["fitted"]]
    rows = []
    for name, kind in (
        ("porb", "fractional"),
        ("asini", "fractional"),
        ("mass_function", "fractional"),
        ("e", "difference"),
    ):
        fit, true = sub[f"{name}_fit"].to_numpy(float), sub[name].to_numpy(float)
        err = fit / true - 1.0 if kind == "fractional" else fit - true
        err = err[np.isfinite(err)]
        q = np.percentile(err, [15.9, 50, 84.1]) if err.size else [np.nan] * 3
        rows.append(
            {
                "parameter": name,
                "kind": kind,
                "n": int(err.size),
                "median": float(q[1]),
                "p16": float(q[0]),
                "p84": float(q[2]),
            }
        )
    return pd.DataFrame(rows)


def convergence_summary(table: pd.DataFrame) -> dict:
    """Number of orbit fits and the fraction flagged unconverged."""
    fits = table[table["fitted"]]
    n = len(fits)
    n_bad = int((~fits["converged"].astype(bool)).sum())
    return {"n_fits": n, "n_unconverged": n_bad, "fraction_unconverged": n_bad / n if n else np.nan}


def _reason_kind(reason: str) -> str:
    """A reason with its numbers blanked, so that like failures group together."""
    text = re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", str(reason))
    return text[:90]


def failure_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Targets that ended ``failed``, ``unsuitable`` or ``missing``, counted by status, stage and reason."""
    bad = table[table["status"].isin(("failed", "unsuitable", "missing"))]
    if bad.empty:
        return pd.DataFrame(columns=["status", "stage", "reason", "n", "targets"])
    bad = bad.assign(reason_kind=bad["reason"].map(_reason_kind))
    out = (
        bad.groupby(["status", "stage", "reason_kind"])["target"]
        .agg(n="count", targets=lambda s: ", ".join(list(s)[:6]) + (" ..." if len(s) > 6 else ""))
        .reset_index()
        .rename(columns={"reason_kind": "reason"})
    )
    return out.sort_values("n", ascending=False).reset_index(drop=True)
