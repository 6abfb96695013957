"""Hare and hounds: compare a survey's catalogues with the truth of its simulated targets.

For every ``source = simulate`` row of the targets table, the truth is the row
itself (the orbit columns; a row without ``porb`` or with ``asini = 0`` is a
single star).  The recovery table says whether the target was classified
correctly and, for fitted binaries, how far each orbital element lies from its
true value in units of its posterior error (the pull).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from phasemod.orbit import mass_function
from phasemod.tables import target_row

RECOVERY_COLUMNS = {
    "target": ("", "target id"),
    "true_binary": ("", "the hare is a binary"),
    "status": ("", "the catalogue's status"),
    "correct": ("", "binary found as binary / long-period candidate, or single not detected"),
    "converged": ("", "the orbit fit converged (binaries only)"),
}
ELEMENTS = ("porb", "asini", "e", "mass_function")
for _name in ELEMENTS:
    RECOVERY_COLUMNS[f"{_name}_true"] = ("", f"true {_name}")
    RECOVERY_COLUMNS[f"{_name}_fit"] = ("", f"posterior median of {_name}")
    RECOVERY_COLUMNS[f"{_name}_pull"] = ("", f"(fit - true) / error of {_name}, error on the side of the truth")


def pull(summary: dict, name: str, truth: float, period: float | None = None) -> float:
    """(inferred - true) / (the error bar on the side of the truth).

    ``summary`` holds ``name``, ``name_err_minus`` and ``name_err_plus``
    (a fit's posterior summary or catalogue row); for a periodic parameter give
    its ``period`` (2 pi for varpi, 1 for phi_p) and the difference is wrapped.
    NaN when the error is missing or not positive.
    """
    value = summary.get(name, np.nan)
    diff = value - truth
    if period is not None:
        diff = (diff + period / 2) % period - period / 2
    err = summary.get(f"{name}_err_plus" if diff < 0 else f"{name}_err_minus", np.nan)
    return diff / err if err is not None and np.isfinite(err) and err > 0 else np.nan


def recovery_table(targets: pd.DataFrame, catalogue: pd.DataFrame, candidates: pd.DataFrame) -> pd.DataFrame:
    """One row per simulated target: classification and pulls (:data:`RECOVERY_COLUMNS`)."""
    rows = []
    for truth in targets[targets["source"] == "simulate"].to_dict("records"):
        target = str(truth["target"])
        porb, asini = truth.get("porb", np.nan), truth.get("asini", np.nan)
        binary = bool(np.isfinite(porb) and np.isfinite(asini) and asini > 0)
        status = target_row(catalogue, target).get("status", "missing")
        fit = target_row(candidates, target)
        row = {
            "target": target,
            "true_binary": binary,
            "status": status,
            "correct": (status in ("binary", "long_period_candidate")) if binary else status == "not_detected",
            "converged": bool(fit.get("converged", False)),
        }
        true_values = {"porb": porb, "asini": asini, "e": truth.get("e", np.nan)}
        true_values["mass_function"] = float(mass_function(porb, asini)) if binary else np.nan
        for name in ELEMENTS:
            row[f"{name}_true"] = true_values[name]
            row[f"{name}_fit"] = fit.get(name, np.nan)
            row[f"{name}_pull"] = pull(fit, name, true_values[name]) if binary and fit else np.nan
        rows.append(row)
    return pd.DataFrame(rows, columns=list(RECOVERY_COLUMNS))


def summary_lines(table: pd.DataFrame) -> list[str]:
    """A few lines a person reads at the end of a hare-and-hounds run."""
    lines = [f"hare and hounds: {int(table['correct'].sum())} of {len(table)} targets classified correctly"]
    for r in table.itertuples(index=False):
        kind = "binary" if r.true_binary else "single"
        text = f"  {r.target:16s} {kind:6s} -> {r.status:22s}"
        if r.true_binary and np.isfinite(r.porb_fit):
            text += (
                f" P {r.porb_fit:9.3f} (true {r.porb_true:g}, pull {r.porb_pull:+.1f})"
                f"  asini {r.asini_fit:7.2f} (true {r.asini_true:g}, pull {r.asini_pull:+.1f})"
                f"{'' if r.converged else '  NOT CONVERGED'}"
            )
        lines.append(text)
    return lines
