"""Our catalogue against a published one, star by star (by KIC): found, missed, new, and do the orbits agree.

    python -m phasemod.population.crossmatch OURS PUBLISHED.csv [--out TABLE.csv] [--n-sigma 2]

``OURS`` is a results folder, its ``catalogue/`` folder, or our
``candidates.parquet`` (with ``targets.parquet`` beside it, which gives each
target's KIC and status); ``PUBLISHED`` is a CSV (or Parquet) table with one
row per published binary, e.g. the PM V table.  Published columns are
recognised by name, case-insensitively (:data:`ALIASES`): the KIC (``kic``,
``KIC``, ``KIC_ID``...), the period (``porb``, ``P``, ``Porb``...), a1 sin i / c
(``asini``, ``a1sini/c``...) and e, each with an error as ``<col>_err`` (or
``e_<col>``) or as ``<col>_err_minus`` / ``<col>_err_plus``.

Every KIC of either table is one row: ``found`` (in both), ``missed``
(published, not among our candidates: ``our_status`` says what we made of
the star, ``not_in_survey`` if we had no target with that KIC), ``new`` (our
candidate, not published).  For found stars each of P, a1 sin i / c and e
gets ``z = (ours - published) / sqrt(sigma_ours^2 + sigma_published^2)``,
each sigma taken on the side facing the other value, and agrees when
``|z| <= n_sigma``.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from phasemod.population.columns import CROSSMATCH_COLUMNS
from phasemod.tables import read_table

__all__ = ["ALIASES", "QUANTITIES", "read_published", "read_ours", "crossmatch", "summary_lines", "main"]

#: Quantities compared.
QUANTITIES = ("porb", "asini", "e")
#: Accepted published column names of each quantity (compared lower-case, without spaces).
ALIASES = {
    "kic": ("kic", "kic_id", "kicid", "kepid", "kic_number"),
    "porb": ("porb", "p", "p_orb", "period", "porb_d", "p_d"),
    "asini": ("asini", "a1sini/c", "a1sini_c", "a1sini", "asini_s", "a_sini"),
    "e": ("e", "ecc", "eccentricity"),
}


def kic_number(value):
    """The KIC id as an int from 9651065, '9651065', 'KIC 9651065', 'kplr009651065' (None if none)."""
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return None
    digits = re.sub(r"\D", "", str(value).split(".")[0] if isinstance(value, (float, np.floating)) else str(value))
    return int(digits) if digits else None


def _find(columns, names):
    lower = {re.sub(r"\s", "", c).lower(): c for c in columns}
    for n in names:
        if n in lower:
            return lower[n]
    return None


def read_published(path) -> pd.DataFrame:
    """A published table in the canonical columns ``kic``, and per quantity ``q``, ``q_err_minus``, ``q_err_plus``.

    Raises
    ------
    ValueError
        No KIC column.
    """
    path = Path(path)
    raw = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path, comment="#")
    kic_col = _find(raw.columns, ALIASES["kic"])
    if kic_col is None:
        raise ValueError(f"{path}: no KIC column (one of {ALIASES['kic']})")
    out = pd.DataFrame({"kic": [kic_number(v) for v in raw[kic_col]]})
    for q in QUANTITIES:
        col = _find(raw.columns, ALIASES[q])
        value = pd.to_numeric(raw[col], errors="coerce") if col else pd.Series(np.nan, index=raw.index)
        minus = plus = None
        if col:
            for suffix_m, suffix_p in (("_err_minus", "_err_plus"), ("_errm", "_errp"), ("_em", "_ep")):
                m, p = _find(raw.columns, [f"{col.lower()}{suffix_m}"]), _find(raw.columns, [f"{col.lower()}{suffix_p}"])
                if m and p:
                    minus, plus = pd.to_numeric(raw[m], errors="coerce").abs(), pd.to_numeric(raw[p], errors="coerce").abs()
                    break
            if minus is None:
                e = _find(raw.columns, [f"{col.lower()}_err", f"e_{col.lower()}", f"{col.lower()}_error", f"sigma_{col.lower()}"])
                if e:
                    minus = plus = pd.to_numeric(raw[e], errors="coerce").abs()
        out[q] = value.to_numpy(float)
        out[f"{q}_err_minus"] = (minus if minus is not None else pd.Series(np.nan, index=raw.index)).to_numpy(float)
        out[f"{q}_err_plus"] = (plus if plus is not None else pd.Series(np.nan, index=raw.index)).to_numpy(float)
    if out["kic"].isna().any():
        raise ValueError(f"{path}: rows without a KIC id: {list(np.flatnonzero(out['kic'].isna().to_numpy()))}")
    return out.drop_duplicates("kic")


def read_ours(path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Our (targets, candidates) from a results folder, its catalogue folder or candidates.parquet."""
    path = Path(path)
    if path.is_dir():
        folder = path / "catalogue" if (path / "catalogue" / "candidates.parquet").exists() else path
        cand_path = folder / "candidates.parquet"
    else:
        cand_path, folder = path, path.parent
    targets_path = folder / "targets.parquet"
    targets = read_table(targets_path) if targets_path.exists() else pd.DataFrame(columns=["target", "status", "kic"])
    return targets, read_table(cand_path)


_KIC_ID = re.compile(r"(?i)(kic|kplr)?[_ ]?\d+")


def _kic_of(target, kic=None):
    """A target's KIC: its ``kic`` cell, else its id where the id is a KIC number (``KIC9651065``)."""
    k = kic_number(kic) if kic is not None and pd.notna(kic) else None
    if k is None and _KIC_ID.fullmatch(str(target)):
        k = kic_number(target)
    return k


def _target_kic(targets: pd.DataFrame) -> dict:
    kics = targets["kic"] if "kic" in targets else [None] * len(targets)
    return {t: _kic_of(t, k) for t, k in zip(targets["target"], kics)}


def crossmatch(targets: pd.DataFrame, candidates: pd.DataFrame, published: pd.DataFrame, n_sigma: float = 2.0
               ) -> pd.DataFrame:
    """One row per KIC of our candidates or the published table (columns :data:`CROSSMATCH_COLUMNS`).

    Parameters
    ----------
    targets, candidates : pandas.DataFrame
        Our ``targets.parquet`` (``target``, ``status``, ``kic``) and ``candidates.parquet``.
        A target without a ``kic`` whose id is a KIC number (``KIC9651065``) counts as that KIC.
    published : pandas.DataFrame
        :func:`read_published`.
    n_sigma : float
        Agreement threshold on |z|.
    """
    kic_of = _target_kic(targets) if len(targets) else {}
    for t in candidates["target"] if len(candidates) else []:
        if t not in kic_of:
            kic_of[t] = _kic_of(t)
    status = dict(zip(targets["target"], targets["status"])) if len(targets) else {}
    target_of = {k: t for t, k in kic_of.items() if k is not None}
    ours = candidates.assign(kic=[kic_of.get(t) for t in candidates["target"]]) if len(candidates) else \
        pd.DataFrame(columns=["target", "kic"])
    ours = ours[ours["kic"].notna()].drop_duplicates("kic").set_index("kic")
    pub = published.set_index("kic")
    rows = []
    for kic in sorted(set(ours.index) | set(pub.index)):
        in_ours, in_pub = kic in ours.index, kic in pub.index
        target = ours.loc[kic, "target"] if in_ours else target_of.get(kic)
        row = {"kic": int(kic), "match": "found" if in_ours and in_pub else "new" if in_ours else "missed",
               "target": target, "our_status": status.get(target, "not_in_survey") if target else "not_in_survey"}
        for q in QUANTITIES:
            o = ours.loc[kic] if in_ours else None
            p = pub.loc[kic] if in_pub else None
            ov = float(o[q]) if o is not None and q in o and pd.notna(o[q]) else np.nan
            pv = float(p[q]) if p is not None and pd.notna(p[q]) else np.nan
            above = ov > pv  # each error on the side facing the other value
            oe = float(o.get(f"{q}_err_minus" if above else f"{q}_err_plus", np.nan)) if o is not None else np.nan
            pe = float(p[f"{q}_err_plus" if above else f"{q}_err_minus"]) if p is not None else np.nan
            comb = np.hypot(np.nan_to_num(oe, nan=0.0), np.nan_to_num(pe, nan=0.0))
            z = (ov - pv) / comb if np.isfinite(ov) and np.isfinite(pv) and comb > 0 else np.nan
            row.update({f"{q}_ours": ov, f"{q}_ours_err": oe, f"{q}_published": pv, f"{q}_published_err": pe,
                        f"{q}_z": z, f"{q}_agrees": (bool(abs(z) <= n_sigma) if np.isfinite(z) else pd.NA)})
        rows.append(row)
    frame = pd.DataFrame(rows, columns=list(CROSSMATCH_COLUMNS))
    for q in QUANTITIES:
        frame[f"{q}_agrees"] = frame[f"{q}_agrees"].astype("boolean")
    return frame


def summary_lines(table: pd.DataFrame, n_sigma: float = 2.0) -> list[str]:
    """A few lines for reviewers: counts of found / missed / new and how many orbits agree."""
    counts = table["match"].value_counts()
    lines = [f"found {counts.get('found', 0)}, missed {counts.get('missed', 0)}, new {counts.get('new', 0)}"]
    found = table[table["match"] == "found"]
    for q in QUANTITIES:
        agrees = found[f"{q}_agrees"].dropna()
        lines.append(f"{q}: {int(agrees.sum())} of {len(agrees)} found stars agree within {n_sigma:g} sigma")
    missed = table[table["match"] == "missed"]["our_status"].value_counts()
    if len(missed):
        lines.append("missed, our status: " + ", ".join(f"{k} {v}" for k, v in missed.items()))
    return lines


def main(argv=None) -> int:
    """The command line: print the summary, write the table (CSV, or Parquet for a .parquet name)."""
    parser = argparse.ArgumentParser(prog="python -m phasemod.population.crossmatch", description=__doc__.split("\n")[0])
    parser.add_argument("ours", help="results folder, catalogue folder or candidates.parquet")
    parser.add_argument("published", help="published catalogue (CSV or Parquet), one row per binary")
    parser.add_argument("--out", help="write the table here (.csv or .parquet)")
    parser.add_argument("--n-sigma", type=float, default=2.0, help="agreement threshold on |z| (default 2)")
    args = parser.parse_args(argv)
    targets, candidates = read_ours(args.ours)
    table = crossmatch(targets, candidates, read_published(args.published), args.n_sigma)
    print("\n".join(summary_lines(table, args.n_sigma)))
    if args.out:
        out = Path(args.out)
        table.to_parquet(out, index=False) if out.suffix == ".parquet" else table.to_csv(out, index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
