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
NULL_FAPS = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4)
#: Largest mass function [Msun] of a binary with a delta Scuti primary counted as physical (the draws
#: of P and a1 sin i / c are independent and reach f(M) of hundreds of Msun at P < 10 d).
FM_PHYSICAL = 5.0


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


def hound_delays(seed, target, fields, cfg, cache):
    """The hound's delays of one star (and its segment length), from ``cache`` where it has them.

    The cache keeps the delays with their formal errors; the noise model is
    applied again on reading, so a cache stays valid when the noise model or
    the detection changes (not when the simulator or the earlier hound
    stages do: delete it then).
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
    lc, _ = simulate_star(spec, seed=seed, target=target)
    try:
        _, delays, info = star_time_delays(lc["time"].to_numpy(), lc["flux"].to_numpy(), cfg)
    except NoModes as exc:
        if table is not None:
            table.with_suffix(".nomodes").write_text(str(exc))
        raise
    if table is not None:
        delays.to_parquet(table)
        table.with_suffix(".json").write_text(json.dumps({"segment_length": float(info["segment_length"])}))
    return delays, info["segment_length"]


def run_one(args) -> dict:
    """Simulate one star, run the hound and the detection; one row of outcomes."""
    seed, index, binary, config, cache = args
    target = f"cal{index:05d}"
    fields = draw_spec(seed, index, binary)
    row = {"target": target, "binary": binary, **fields}
    start = time.perf_counter()
    try:
        cfg = settings(config)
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

    singles, binaries = table[~table["binary"]], table[table["binary"]]
    return pd.DataFrame([{"snr_threshold": x, "singles_flagged": flagged(singles, x), "n_singles": len(singles),
                          "binaries_found": flagged(binaries, x), "n_binaries": len(binaries)}
                         for x in thresholds])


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
    goal).
    """
    def flagged(frame, x):
        hit = frame["status"].isin(["binary", "long_period_candidate"])
        by_peak = frame["detection_method"] == "coherent"
        fap = frame["fap_null"].astype(float)
        return (hit & (~by_peak | ~(fap >= x))) if len(frame) else pd.Series(dtype=bool)

    singles, binaries = table[~table["binary"]], table[table["binary"]]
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
    return pd.DataFrame(rows)


def markdown_table(frame: pd.DataFrame) -> str:
    """A pipe table of ``frame`` (numbers to 4 significant digits)."""
    def cell(v):
        return f"{v:.4g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(frame.columns) + " |", "|" + "---|" * frame.shape[1]]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def plot(table: pd.DataFrame, path: Path, threshold: float) -> None:
    """S/N of single stars and binaries, with the threshold."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    bins = np.geomspace(1, 300, 40)
    for binary, label in ((False, "single stars"), (True, "binaries")):
        snr = table.loc[table["binary"] == binary, "snr"].dropna()
        ax[0].hist(snr.clip(1, 300), bins=bins, histtype="step", label=f"{label} ({snr.size})")
    ax[0].axvline(threshold, color="k", ls="--", label=f"threshold {threshold:g}")
    ax[0].set(xscale="log", xlabel="S/N of the highest time-delay peak", ylabel="stars")
    ax[0].legend()
    b = table[table["binary"]]
    found = b["status"].isin(["binary", "long_period_candidate"])
    ax[1].scatter(b.loc[found, "porb"], b.loc[found, "asini"], s=10, label="found")
    ax[1].scatter(b.loc[~found, "porb"], b.loc[~found, "asini"], s=14, marker="x", label="missed")
    ax[1].set(xscale="log", yscale="log", xlabel="P_orb [d]", ylabel="a1 sin i / c [s]")
    ax[1].legend()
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
    work = [(args.seed, i, False, config, cache) for i in range(args.first_single, args.first_single + args.singles)]
    work += [(args.seed, 100000 + args.binary_stride * i, True, config, cache) for i in range(args.binaries)]
    if args.cached_only and cache:
        work = [w for w in work if (cache / f"cal{w[1]:05d}.parquet").exists() or (cache / f"cal{w[1]:05d}.nomodes").exists()]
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
    todo = [w for w in work if f"cal{w[1]:05d}" not in done]
    with Pool(args.jobs) as pool, partial.open("a") as sink:
        for row in pool.imap_unordered(run_one, todo, chunksize=1):
            done[row["target"]] = row
            sink.write(json.dumps(row, default=float) + "\n")
            sink.flush()
    wanted = [f"cal{w[1]:05d}" for w in work]
    table = pd.DataFrame([done[t] for t in wanted])
    table.to_csv(out / "calibration.csv", index=False)
    partial.unlink()
    thr = settings(config)["detect"]["snr_threshold"]
    summ = summary(table)
    meta = {"command": "benchmarks/calibrate_detection.py " + " ".join(sys.argv[1:] if argv is None else argv), "seed": args.seed,
            "singles": int((~table["binary"]).sum()), "binaries": int(table["binary"].sum()), "wall_s": round(time.time() - start, 1),
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "detection_commit": git_commit()}
    by_fap = null_fap_summary(table)
    (out / "calibration_summary.md").write_text(
        f"<!-- {json.dumps(meta)} -->\n\n" + markdown_table(summ) + "\n\nAgainst the null-FAP threshold "
        f"(counts; physical: f(M) <= {FM_PHYSICAL:g} Msun):\n\n" + markdown_table(by_fap) + "\n")
    plot(table, out / "calibration.png", thr)
    print(summ.to_string(index=False))
    print(by_fap.to_string(index=False))
    print(table["status"].value_counts().to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
