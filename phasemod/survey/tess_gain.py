"""What TESS adds to a survey's Kepler stars: detection limits with and without the TESS delays.

For every target of a survey's ``catalogue/timedelays.parquet`` whose delays
have both ``instrument`` values (``kepler`` and ``tess``: Kepler + TESS stars
whose cycle count across the gap was unambiguous), the detection limits of
its Kepler delays alone and of the joint delays on the same periods
(:func:`phasemod.fitting.instruments.tess_gain`, 10-10,000 d by default)::

    .venv/bin/python -m phasemod.survey.tess_gain RESULTS [--config FILE] [--out FILE] [--figure FILE]

writes ``RESULTS/catalogue/tess_gain.csv`` (one row per target and period)
and, with ``--figure``, a plot of both limits per target.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from phasemod.config import settings
from phasemod.detection.limits import period_grid
from phasemod.fitting.instruments import GAIN_PERIODS, tess_gain

__all__ = ["gain_table", "plot_gain", "main"]


def gain_table(timedelays: pd.DataFrame, config=None, porb=None) -> pd.DataFrame:
    """:func:`~phasemod.fitting.instruments.tess_gain` of every Kepler + TESS target of a delay catalogue.

    Parameters
    ----------
    timedelays : pandas.DataFrame
        The survey's delays (``target``, ``instrument``, ... columns).
    config : mapping, optional
        Survey settings (``detect``, ``m1``, ``seed``).
    porb : array_like, optional
        Periods [d]; default 10-10,000 d.

    Returns
    -------
    pandas.DataFrame
        ``target`` and the columns of :func:`~phasemod.fitting.instruments.tess_gain`; empty
        (with those columns) where no target has TESS delays.
    """
    cfg = settings(config)
    porb = period_grid(*GAIN_PERIODS) if porb is None else np.asarray(porb, dtype=float)
    out = []
    if "instrument" in timedelays.columns:
        for target, rows in timedelays.groupby("target", sort=True):
            inst = rows["instrument"].astype(str).str.lower()
            if (inst == "kepler").any() and (inst == "tess").any():
                table = tess_gain(rows.drop(columns="target").reset_index(drop=True), porb=porb, m1=float(cfg["m1"]),
                                  config=cfg["detect"], target=str(target), seed=int(cfg["seed"]))
                out.append(table.assign(target=str(target)))
    columns = ["target", "porb", "asini_limit_kepler", "m2_limit_kepler", "asini_limit_joint", "m2_limit_joint",
               "gain", "best", "best_from", "offset_factor", "asini_limit_joint_offset"]
    return pd.concat(out, ignore_index=True)[columns] if out else pd.DataFrame(columns=columns)


def plot_gain(table: pd.DataFrame, path, target: str | None = None):
    """a1 sin i / c limits [s] against P [d] with and without TESS (one target of :func:`gain_table`)."""
    import matplotlib  # noqa: PLC0415 - matplotlib only where a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    rows = table if target is None or "target" not in table else table[table["target"] == target]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(rows["porb"], rows["asini_limit_kepler"], "o-", ms=3, label="Kepler alone")
    ax.loglog(rows["porb"], rows["asini_limit_joint"], "s-", ms=3, label="Kepler + TESS")
    if "asini_limit_joint_offset" in rows:
        ax.loglog(rows["porb"], rows["asini_limit_joint_offset"], "--", color="C1",
                  label="Kepler + TESS, free TESS zero point (estimate)")
    ax.set_xlabel("orbital period P [d]")
    ax.set_ylabel("detection limit a1 sin i / c [s]")
    ax.set_title(f"{target or ''}: what TESS adds".strip(": "))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def main(argv=None) -> int:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(prog="python -m phasemod.survey.tess_gain", description=__doc__.split("\n")[0])
    parser.add_argument("results", type=Path, help="the survey's results folder (with catalogue/timedelays.parquet)")
    parser.add_argument("--config", type=Path, help="the survey's settings (YAML) for the detection thresholds")
    parser.add_argument("--out", type=Path, help="output CSV (default RESULTS/catalogue/tess_gain.csv)")
    parser.add_argument("--figure", type=Path, help="a PNG of the first target's limits")
    args = parser.parse_args(argv)
    config = yaml.safe_load(args.config.read_text()) if args.config else None
    delays = pd.read_parquet(args.results / "catalogue" / "timedelays.parquet")
    table = gain_table(delays, config)
    out = args.out or args.results / "catalogue" / "tess_gain.csv"
    table.to_csv(out, index=False)
    print(f"{table['target'].nunique() if len(table) else 0} Kepler + TESS target(s): {out}")
    if args.figure and len(table):
        plot_gain(table, args.figure, table["target"].iloc[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
