"""Calibrate the detector with the whole hound on simulated light curves of realistic stars.

Single stars (no orbit) and binaries are drawn with the real-star effects of
the simulator (``StarSpec.realistic``: every l <= 4 mode, intrinsic phase and
amplitude wander, unresolved close pairs, combination frequencies), with the
effects' strengths, the noise and the orbits drawn from the ranges below.
Each light curve goes through the survey's own hound (high-pass filter,
frequencies, time delays, noise model) and detection
(:func:`phasemod.detection.classify`) with the default settings (or a
config file's), and the table of outcomes is written, with a summary: the
fraction of single stars flagged (any status but ``not_detected``) and the
fraction of binaries found, against the S/N threshold.

A third population, the *near-limit* binaries (``--near-limit N``), shows
what a threshold costs where it matters: binary ``nl{i}`` is single star
``cal{i}`` (the same modes, wander, partners, noise: the same simulated
light curve) with an orbit whose a1 sin i / c puts its time-delay peak at a
drawn S/N of 4-10 against that star's own delays
(:func:`phasemod.detection.calibration.near_limit_asini`, circular orbits,
median over phase, the star's own segments), with P log-uniform in
4-1500 d; so the table gives, at each null-FAP threshold, the singles
flagged beside the completeness of orbits near each star's detection limit.

Usage (reproducible: every draw comes from ``--seed`` and the star's index)::

    .venv/bin/python benchmarks/calibrate_detection.py --singles 200 --binaries 100 --jobs 2 \\
        --out docs/detection

writes ``docs/detection/calibration.csv``, ``calibration_summary.md`` and
``calibration.png``; docs/detection.md quotes the summary.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from phasemod.config import settings
from phasemod.provenance import git_commit
from phasemod.detection import classify
from phasemod.detection.calibration import near_limit_asini
from phasemod.seeding import target_rng
from phasemod.simulate import StarSpec, simulate_star
from phasemod.timedelays import apply_noise_model
from phasemod.timedelays.hound import NoModes, star_time_delays

#: Ranges of the drawn stars (log-uniform where two numbers span decades).
NOISE_MMAG = (0.03, 1.0)
WANDER_RMS_S = (1.0, 10.0)
WANDER_FRACTION = (0.0, 0.6)
PAIR_FRACTION = (0.0, 0.4)
PAIR_RATIO = (0.05, 0.8)
PORB_D = (4.0, 1500.0)
ASINI_S = (5.0, 300.0)
THRESHOLDS = (3.5, 4.0, 4.5, 5.0, 5.5, 6.0, 7.0)
#: Thresholds of the false-alarm probability against the star's own orbit-free curves (detect.null_fap).
NULL_FAPS = (1e-2, 5e-3, 3e-3, 2e-3, 1e-3, 3e-4, 1e-4)
#: Largest mass function [Msun] of a binary with a delta Scuti primary counted as physical (the draws
#: of P and a1 sin i / c are independent and reach f(M) of hundreds of Msun at P < 10 d).
FM_PHYSICAL = 5.0
#: Near-limit binaries: S/N of the orbit's peak by construction, eccentricity, and the largest a1 sin i / c [s]
#: (at P close to the segment length the smearing makes the limit diverge).
NEAR_SNR = (4.0, 10.0)
NEAR_ECC = (0.0, 0.3)
NEAR_ASINI_MAX = 300.0
#: Index offset of the near-limit binaries in the table's ordering (singles < 100000 <= binaries < 200000).
NEAR_OFFSET = 200000


def _loguniform(rng, lo, hi):
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def draw_spec(seed: int, index: int, binary: bool) -> dict:
    """The StarSpec fields of calibration star ``index`` (a single star or a binary)."""
    rng = target_rng(seed, f"cal{index:05d}", "calibrate/draw")
    fields = {
        "noise_mmag": _loguniform(rng, *NOISE_MMAG),
        "wander_fraction": float(rng.uniform(*WANDER_FRACTION)),
        "wander_delay_rms": _loguniform(rng, *WANDER_RMS_S),
        "pair_fraction": float(rng.uniform(*PAIR_FRACTION)),
        "pair_amp_ratio": _loguniform(rng, *PAIR_RATIO),
        "amp_max": _loguniform(rng, 1.0, 10.0),
    }
    if binary:
        fields.update(porb=_loguniform(rng, *PORB_D), asini=_loguniform(rng, *ASINI_S),
                      e=float(rng.uniform(0.0, 0.7)), varpi=float(rng.uniform(0, 2 * np.pi)),
                      phi_p=float(rng.uniform(0, 1)))
    return fields


def draw_near_limit(seed: int, index: int) -> dict:
    """Orbit of near-limit binary ``index`` (built on single star ``index``): P, the S/N wanted, e, varpi, phi_p."""
    rng = target_rng(seed, f"nl{index:05d}", "calibrate/near_limit")
    return {"porb": _loguniform(rng, *PORB_D), "snr_goal": float(rng.uniform(*NEAR_SNR)),
            "e": float(rng.uniform(*NEAR_ECC)), "varpi": float(rng.uniform(0, 2 * np.pi)),
            "phi_p": float(rng.uniform(0, 1))}


def hound_delays(seed, target, fields, cfg, cache, sim_target=None, keep=None):
    """The hound's delays of one star (and its segment length), from ``cache`` where it has them.

    The cache keeps the delays with their formal errors; the noise model is
    applied again on reading, so a cache stays valid when the noise model or
    the detection changes (not when the simulator or the earlier hound
    stages do: delete it then).  ``sim_target`` (default ``target``) is the
    id the light curve is simulated with: a near-limit binary is its single
    star's light curve with an orbit; ``keep`` (a dict) is written beside
    the delays (a near-limit binary's orbit, which depends on the detection
    of its single star at the time it was built).
    """
    table = cache / f"{target}.parquet" if cache else None
    if table is not None and table.exists():
        meta = json.loads(table.with_suffix(".json").read_text())
        delays = pd.read_parquet(table)
        if "tau_err_formal" in delays:
            delays = delays.assign(tau_err=delays["tau_err_formal"]).drop(columns="tau_err_formal")
        if cfg["timedelays"]["noise_model"]:
            delays = apply_noise_model(delays)
        return delays, meta.get("segment_length", meta.get("info", {}).get("segment_length"))
    if table is not None and table.with_suffix(".nomodes").exists():
        raise NoModes(table.with_suffix(".nomodes").read_text())
    spec = StarSpec.realistic(**fields)
    lc, _ = simulate_star(spec, seed=seed, target=target if sim_target is None else sim_target)
    try:
        _, delays, info = star_time_delays(lc["time"].to_numpy(), lc["flux"].to_numpy(), cfg)
    except NoModes as exc:
        if table is not None:
            table.with_suffix(".nomodes").write_text(str(exc))
        raise
    if table is not None:
        delays.to_parquet(table)
        meta = {"segment_length": float(info["segment_length"])}
        if keep is not None:
            meta["fields"] = keep
        table.with_suffix(".json").write_text(json.dumps(meta, default=float))
    return delays, info["segment_length"]


def near_limit_fields(seed, index, cfg, cache) -> dict:
    """StarSpec fields of near-limit binary ``index``: single ``cal{index}`` with an orbit at the S/N drawn."""
    base = f"cal{index:05d}"
    fields = draw_spec(seed, index, False)
    single, segment_length = hound_delays(seed, base, fields, cfg, cache)
    det = classify(single, cfg["detect"], target=base, seed=seed, segment_length=segment_length)
    orbit = draw_near_limit(seed, index)
    asini = float(near_limit_asini(single, orbit["porb"], orbit["snr_goal"], cfg["detect"], det, segment_length)[0])
    capped = not asini <= NEAR_ASINI_MAX
    return {**fields, **orbit, "asini": min(asini, NEAR_ASINI_MAX), "asini_capped": capped,
            "base_noise": float(det["noise"]), "base_segment_length": float(segment_length)}


def table_name(index: int, kind: str) -> str:
    """Row name of a star: ``cal{index}`` (singles, binaries) or ``nl{index}`` (near-limit binaries)."""
    return f"nl{index:05d}" if kind == "near" else f"cal{index:05d}"


def run_one(args) -> dict:
    """Simulate one star, run the hound and the detection; one row of outcomes."""
    seed, index, kind, config, cache = args
    target = table_name(index, kind)
    row = {"target": target, "binary": kind != "single", "population": kind}
    start = time.perf_counter()
    try:
        cfg = settings(config)
        if kind == "near":
            built = cache / f"{target}.json" if cache else None
            if built is not None and built.exists() and "fields" in json.loads(built.read_text()):
                fields = json.loads(built.read_text())["fields"]  # the orbit the cached light curve has
            else:
                fields = near_limit_fields(seed, index, cfg, cache)
            row.update(fields)
            spec_fields = {k: v for k, v in fields.items() if k not in ("snr_goal", "asini_capped", "base_noise",
                                                                        "base_segment_length")}
            delays, segment_length = hound_delays(seed, target, spec_fields, cfg, cache, sim_target=f"cal{index:05d}",
                                                  keep=fields)
        else:
            fields = draw_spec(seed, index, kind == "binary")
            row.update(fields)
            delays, segment_length = hound_delays(seed, target, fields, cfg, cache)
        det = classify(delays, cfg["detect"], target=target, seed=seed, segment_length=segment_length)
        row.update({k: det[k] for k in ("status", "detection_method", "snr", "peak_period", "consistency_p", "n_spurious",
                                     "fap_null", "reason")})
        row["segment_length"] = segment_length
    except NoModes as exc:
        row.update(status="no_modes", reason=str(exc))
    row["seconds"] = time.perf_counter() - start
    return row


def summary(table: pd.DataFrame, thresholds=THRESHOLDS) -> pd.DataFrame:
    """Singles flagged and binaries found against the S/N threshold.

    A star is flagged at threshold ``x`` if its status is not ``not_detected``
    and, for a coherent detection, its S/N is at least ``x`` (curvature and
    sign-blind detections have their own tests and count at every
    threshold); a binary is found if flagged.
    """
    def flagged(frame, x):
        hit = frame["status"].isin(["binary", "long_period_candidate"])
        by_peak = frame["detection_method"] == "coherent"  # sign-blind and curvature: their own tests
        return float((hit & (~by_peak | (frame["snr"] >= x))).mean()) if len(frame) else np.nan

    singles, binaries = table[~table["binary"]], table[_population(table) == "binary"]
    return pd.DataFrame([{"snr_threshold": x, "singles_flagged": flagged(singles, x), "n_singles": len(singles),
                          "binaries_found": flagged(binaries, x), "n_binaries": len(binaries)}
                         for x in thresholds])


def _population(table: pd.DataFrame) -> pd.Series:
    """single / binary / near per row (tables written before the near-limit population have no column)."""
    default = pd.Series(np.where(table["binary"], "binary", "single"), index=table.index)
    return table["population"].fillna(default) if "population" in table else default


def mass_function(porb, asini):
    """f(M) [Msun] of an orbit of period ``porb`` [d] and a1 sin i / c ``asini`` [s] (Kepler's third law)."""
    return (np.asarray(asini, dtype=float) / 499.004784) ** 3 / (np.asarray(porb, dtype=float) / 365.25) ** 2


def null_fap_summary(table: pd.DataFrame, thresholds=NULL_FAPS) -> pd.DataFrame:
    """Singles flagged and binaries found against the null-FAP threshold (``detect.null_fap``).

    A coherent detection counts at threshold ``x`` if its ``fap_null`` is
    below ``x`` (or was not computed: fewer than three modes); curvature
    and sign-blind detections count at every threshold.  Binaries are also
    counted among the physical ones (f(M) <= ``FM_PHYSICAL``) and among
    those with P >= 4 d and a1 sin i / c >= 20 s (the issue's completeness
    goal), and the near-limit binaries (``near_*``: all, by the S/N their
    orbit was built for, and those with a1 sin i / c >= 20 s).
    """
    def flagged(frame, x):
        hit = frame["status"].isin(["binary", "long_period_candidate"])
        by_peak = frame["detection_method"] == "coherent"
        fap = frame["fap_null"].astype(float)
        return (hit & (~by_peak | ~(fap >= x))) if len(frame) else pd.Series(dtype=bool)

    population = _population(table)
    singles, binaries, near = table[population == "single"], table[population == "binary"], table[population == "near"]
    physical = mass_function(binaries["porb"], binaries["asini"]) <= FM_PHYSICAL
    easy = (binaries["porb"] >= 4.0) & (binaries["asini"] >= 20.0)
    rows = []
    for x in thresholds:
        s, b = flagged(singles, x), flagged(binaries, x)
        k, n = int(s.sum()), len(singles)
        rows.append({"null_fap": x, "singles_flagged": k, "n_singles": n,
                     "singles_pct": 100.0 * k / n if n else np.nan,
                     # one-sided 95 % upper limit of the rate (Clopper-Pearson)
                     "singles_pct_upper95": 100.0 * float(stats.beta.ppf(0.95, k + 1, n - k)) if n else np.nan,
                     "binaries_found": int(b.sum()), "n_binaries": len(binaries),
                     "physical_found": int(b[physical].sum()), "n_physical": int(physical.sum()),
                     "p4_a20_found": int(b[easy].sum()), "n_p4_a20": int(easy.sum())})
        if len(near):
            hit = flagged(near, x)
            rows[-1].update({"near_found": int(hit.sum()), "n_near": len(near),
                             "near_pct": 100.0 * float(hit.mean())})
            for lo, hi in ((4, 6), (6, 8), (8, 10)):
                sel = (near["snr_goal"] >= lo) & (near["snr_goal"] < hi)
                rows[-1][f"near_snr{lo}_{hi}_pct"] = 100.0 * float(hit[sel].mean()) if sel.any() else np.nan
            sel = near["asini"] >= 20.0
            rows[-1].update({"near_a20_found": int(hit[sel].sum()), "n_near_a20": int(sel.sum())})
    return pd.DataFrame(rows)


def markdown_table(frame: pd.DataFrame) -> str:
    """A pipe table of ``frame`` (numbers to 4 significant digits)."""
    def cell(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(frame.columns) + " |", "|" + "---|" * frame.shape[1]]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def plot(table: pd.DataFrame, path: Path, threshold: float, by_fap: pd.DataFrame | None = None) -> None:
    """S/N of the three populations with the threshold; orbits found and missed; rates against the null FAP."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    population = _population(table)
    near = population == "near"
    fig, ax = plt.subplots(1, 3 if near.any() else 2, figsize=(15 if near.any() else 10, 4))
    bins = np.geomspace(1, 300, 40)
    for kind, label in (("single", "single stars"), ("binary", "binaries"), ("near", "near-limit binaries")):
        snr = table.loc[population == kind, "snr"].dropna()
        if snr.size:
            ax[0].hist(snr.clip(1, 300), bins=bins, histtype="step", label=f"{label} ({snr.size})")
    ax[0].axvline(threshold, color="k", ls="--", label=f"threshold {threshold:g}")
    ax[0].set(xscale="log", xlabel="S/N of the highest time-delay peak", ylabel="stars")
    ax[0].legend()
    found_all = table["status"].isin(["binary", "long_period_candidate"])
    for kind, marker in (("binary", "o"), ("near", "s")):
        sel = population == kind
        if not sel.any():
            continue
        b, found = table[sel], found_all[sel]
        ax[1].scatter(b.loc[found, "porb"], b.loc[found, "asini"], s=10, marker=marker, label=f"{kind}: found")
        ax[1].scatter(b.loc[~found, "porb"], b.loc[~found, "asini"], s=14, marker="x", label=f"{kind}: missed")
    ax[1].set(xscale="log", yscale="log", xlabel="P_orb [d]", ylabel="a1 sin i / c [s]",
              title="found at the table's null FAP")
    ax[1].legend(fontsize=7)
    if near.any() and by_fap is not None and "near_pct" in by_fap:
        x = by_fap["null_fap"]
        ax[2].plot(x, by_fap["singles_pct"], "o-", color="k", label="singles flagged [%]")
        ax[2].fill_between(x, 0, by_fap["singles_pct_upper95"], color="k", alpha=0.1, label="95 % upper limit")
        ax[2].axhline(0.3, color="r", ls=":", label="0.3 %")
        ax[2].set(xscale="log", xlabel="null-FAP threshold (detect.null_fap)", ylabel="singles flagged [%]")
        twin = ax[2].twinx()
        twin.plot(x, by_fap["near_pct"], "s-", color="C2", label="near-limit binaries found [%]")
        for col, style in (("near_snr4_6_pct", ":"), ("near_snr8_10_pct", "--")):
            if col in by_fap:
                twin.plot(x, by_fap[col], style, color="C2", label=col.replace("near_snr", "S/N ").replace("_pct", "")
                          .replace("_", "-"))
        twin.set(ylabel="near-limit binaries found [%]", ylim=(0, 100))
        lines = ax[2].get_legend_handles_labels()
        more = twin.get_legend_handles_labels()
        ax[2].legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="center left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--singles", type=int, default=200)
    parser.add_argument("--binaries", type=int, default=100)
    parser.add_argument("--binary-stride", type=int, default=1,
                        help="binary i is draw 100000 + stride * i (2 reuses a cache of the even draws)")
    parser.add_argument("--first-single", type=int, default=0,
                        help="index of the first single star (a second process can fill a shared --cache from elsewhere)")
    parser.add_argument("--near-limit", type=int, default=0,
                        help="near-limit binaries: single star i with an orbit at S/N 4-10 on its own delays")
    parser.add_argument("--first-near", type=int, default=0, help="single star the first near-limit binary is built on")
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--config", help="YAML/JSON file of survey settings (default: the defaults)")
    parser.add_argument("--out", default="docs/detection")
    parser.add_argument("--cache", help="folder keeping each star's hound delays: a rerun with other detection "
                        "settings (or noise model) then costs seconds per star, not the hound's 10-30 s")
    parser.add_argument("--cached-only", action="store_true",
                        help="only the stars whose hound delays are in --cache (a detection rerun without the hound)")
    args = parser.parse_args(argv)
    cache = Path(args.cache) if args.cache else None
    if cache:
        cache.mkdir(parents=True, exist_ok=True)
    config = {}
    if args.config:
        import yaml

        config = yaml.safe_load(Path(args.config).read_text())
    work = [(args.seed, i, "single", config, cache) for i in range(args.first_single, args.first_single + args.singles)]
    work += [(args.seed, 100000 + args.binary_stride * i, "binary", config, cache) for i in range(args.binaries)]
    work += [(args.seed, i, "near", config, cache) for i in range(args.first_near, args.first_near + args.near_limit)]
    if args.cached_only and cache:
        def cached(w):
            name = table_name(w[1], w[2])
            return (cache / f"{name}.parquet").exists() or (cache / f"{name}.nomodes").exists()

        work = [w for w in work if cached(w)]
    start = time.time()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # Rows are appended as stars finish (a killed run keeps them; a rerun does only the rest).
    partial = out / "calibration.partial.jsonl"
    done = {}
    if partial.exists():
        for line in partial.read_text().splitlines():
            row = json.loads(line)
            done[row["target"]] = row
    todo = [w for w in work if table_name(w[1], w[2]) not in done]
    with Pool(args.jobs) as pool, partial.open("a") as sink:
        for row in pool.imap_unordered(run_one, todo, chunksize=1):
            done[row["target"]] = row
            sink.write(json.dumps(row, default=float) + "\n")
            sink.flush()
    wanted = [table_name(w[1], w[2]) for w in work]
    table = pd.DataFrame([done[t] for t in wanted])
    table.to_csv(out / "calibration.csv", index=False)
    partial.unlink()
    thr = settings(config)["detect"]["snr_threshold"]
    summ = summary(table)
    meta = {"command": "benchmarks/calibrate_detection.py " + " ".join(sys.argv[1:] if argv is None else argv), "seed": args.seed,
            "singles": int((~table["binary"]).sum()), "binaries": int((_population(table) == "binary").sum()),
            "near_limit": int((_population(table) == "near").sum()), "wall_s": round(time.time() - start, 1),
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "detection_commit": git_commit()}
    by_fap = null_fap_summary(table)
    (out / "calibration_summary.md").write_text(
        f"<!-- {json.dumps(meta)} -->\n\n" + markdown_table(summ) + "\n\nAgainst the null-FAP threshold "
        f"(counts; physical: f(M) <= {FM_PHYSICAL:g} Msun):\n\n" + markdown_table(by_fap) + "\n")
    plot(table, out / "calibration.png", thr, by_fap)
    print(summ.to_string(index=False))
    print(by_fap.to_string(index=False))
    print(table["status"].value_counts().to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
