"""Do the orbit fits' error bars cover the truth?  Realistic binaries through the hound, fitted (issue 15 item 2).

Binaries are simulated with every real-star effect of the simulator
(``StarSpec.realistic``: all l <= 4 modes, intrinsic phase and amplitude
wander, unresolved close pairs, combination frequencies; their strengths,
the noise and the orbit drawn per star from the ranges below, as
``benchmarks/calibrate_detection.py`` draws them), go through the survey's
own hound (:func:`phasemod.timedelays.hound.star_time_delays`: filter,
frequencies, delays, noise model) and detection
(:func:`phasemod.detection.classify`), and every detected one is fitted with
the survey's own choice of fit (:func:`phasemod.fitting.choose.fit_target`,
default ``fit`` settings).  For P, a1 sin i / c, e and f(M) the pull
(fit - truth) / (the posterior error bar on the side of the truth,
:func:`phasemod.validation.scoring.pull`) is recorded; coverage is the
fraction of |pull| < 1 and < 2 (truth inside the 68.3 / 95.4 per cent
central posterior interval).

The expensive part (light curve + hound) is done once per star and its delay
table kept (``DIR/delays/<target>.parquet``), so another version of the fit
code can refit the very same delays (``refit``).  Every finished star is
appended to a jsonl file at once: a run that is killed loses nothing, and
the same command continues where it stopped.

Usage::

    .venv/bin/python benchmarks/bench_coverage.py run --out DIR --label before --budget 2400
    .venv/bin/python benchmarks/bench_coverage.py refit --out DIR --label after --budget 1800
    .venv/bin/python benchmarks/bench_coverage.py table --out DIR [--labels before,after]
    .venv/bin/python benchmarks/bench_coverage.py compare --out DIR --like before \
        --worker base:/tmp/fitbase --worker new [--worker new_b1000::fit.n_burn=1000]
    .venv/bin/python benchmarks/bench_coverage.py oracle --n 30 [--plain]

``oracle`` (issue 15 item 1) runs the hound on the same draws and compares each star's mean
delays with the true delay averaged over each segment's own time stamps, and the fit model at
the true orbit with that average (:func:`point_average_ratios`).

``run`` simulates stars 0, 1, 2, ... (skipping those done; ``--start`` and
``--step`` split them between processes sharing one ``--out``) until ``--n`` or
``--budget`` seconds and fits the detected ones under ``--label``; ``refit``
fits the stored delays of detected stars under a new label (``--set
fit.KEY=VALUE`` overrides a fit setting).  ``table`` prints coverage and
median pulls per label on the stars every label fitted.

Besides the pulls, each star's row carries diagnostics of its mean delays
against the *true* orbit (offset and gradient fitted out): the reduced chi^2
with the effective errors the fit uses and with the formal ones, and the
lag-1 autocorrelation of the normalised residuals (white noise: ~0).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from phasemod import orbit
from phasemod.config import settings
from phasemod.detection import classify
from phasemod.fitting.choose import fit_target
from phasemod.fitting.likelihood import DelayData, time_delay_model
from phasemod.seeding import target_rng
from phasemod.simulate import StarSpec, simulate_star
from phasemod.timedelays.hound import NoModes, star_time_delays
from phasemod.validation.scoring import DETECTED_STATUSES, PERIOD_TOLERANCE, pull

SEED = 2026
NOISE_MMAG = (0.03, 1.0)
WANDER_RMS_S = (1.0, 10.0)
WANDER_FRACTION = (0.0, 0.6)
PAIR_FRACTION = (0.0, 0.4)
PAIR_RATIO = (0.05, 0.8)
PORB_D = (10.0, 3000.0)
ASINI_S = (10.0, 300.0)
E_RANGE = (0.0, 0.8)
ELEMENTS = ("porb", "asini", "e", "mass_function")


def _loguniform(rng, lo, hi):
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def target_name(index: int) -> str:
    return f"cov{index:05d}"


def draw_spec(seed: int, index: int) -> dict:
    """StarSpec fields of binary ``index`` (every draw from the seed and the index)."""
    rng = target_rng(seed, target_name(index), "coverage/draw")
    fields = {
        "noise_mmag": _loguniform(rng, *NOISE_MMAG),
        "wander_fraction": float(rng.uniform(*WANDER_FRACTION)),
        "wander_delay_rms": _loguniform(rng, *WANDER_RMS_S),
        "pair_fraction": float(rng.uniform(*PAIR_FRACTION)),
        "pair_amp_ratio": _loguniform(rng, *PAIR_RATIO),
        "amp_max": _loguniform(rng, 1.0, 10.0),
    }
    porb = _loguniform(rng, *PORB_D)
    asini = _loguniform(rng, *ASINI_S)
    # keep f(M) physical for an A star (< 1 Msun)
    while orbit.mass_function(porb, asini) > 1.0:
        asini *= 0.5
    fields.update(porb=porb, asini=asini, e=float(rng.uniform(*E_RANGE)), varpi=float(rng.uniform(0, 2 * np.pi)),
                  phi_p=float(rng.uniform(0, 1)))
    return fields


def truth_diagnostics(delays: pd.DataFrame, truth: dict) -> dict:
    """chi^2_red and lag-1 autocorrelation of the mean delays about the true orbit (offset, gradient fitted)."""
    out = {}
    try:
        d = DelayData.from_table(delays)
    except ValueError:
        return out
    mean = delays[delays["mode"].astype(str) == "mean"].sort_values("time")
    mean = mean[np.isfinite(mean["tau"]) & np.isfinite(mean["tau_err"]) & (mean["tau_err"] > 0)]
    model = time_delay_model(d.time, truth["porb"], truth["asini"], truth["e"], truth["varpi"], truth["tp"],
                             segment_length=d.segment_length)
    r = d.tau - model
    for key, err in (("eff", d.tau_err), ("formal", mean.get("tau_err_formal", mean["tau_err"]).to_numpy(float))):
        if err.size != r.size:
            continue
        design = np.column_stack([np.ones(d.n), d.time - d.t_ref]) / err[:, None]
        coef = np.linalg.lstsq(design, r / err, rcond=None)[0]
        z = r / err - design @ coef
        out[f"chi2red_{key}"] = float(z @ z / max(d.n - 2, 1))
        if key == "eff":
            out["lag1_corr"] = float(np.corrcoef(z[:-1], z[1:])[0, 1])
            out["resid_rms_s"] = float(np.std(z * err))
    out["n_segments"] = int(d.n)
    out["span_d"] = float(d.span)
    out["median_err_s"] = float(np.median(d.tau_err))
    return out


def oracle_amplitude(delays: pd.DataFrame, truth: dict) -> dict:
    """The true orbit's shape fitted to the mean delays with only its amplitude (and offset, gradient) free.

    ``amp_ratio`` = fitted / true amplitude, ``amp_z`` = (ratio - 1) / its error with the delays' own
    errors: the best any orbit fit of these delays can do, so a bias or tail here is the delays', not the fit's.
    """
    d = DelayData.from_table(delays)
    m = time_delay_model(d.time, truth["porb"], truth["asini"], truth["e"], truth["varpi"], truth["tp"],
                         segment_length=d.segment_length)
    design = np.column_stack([m, np.ones(d.n), d.time - d.t_ref]) / d.tau_err[:, None]
    coef = np.linalg.lstsq(design, d.tau / d.tau_err, rcond=None)[0]
    sd = float(np.sqrt(np.linalg.inv(design.T @ design)[0, 0]))
    return {"amp_ratio": float(coef[0]), "amp_z": float((coef[0] - 1.0) / sd)}


def simulate_one(seed: int, index: int, config: dict, folder: Path) -> dict:
    """Light curve -> hound -> detection of binary ``index``; the delay table saved when detected."""
    target = target_name(index)
    fields = draw_spec(seed, index)
    row = {"target": target, "index": index, **fields}
    clock = time.perf_counter()
    try:
        spec = StarSpec.realistic(**fields)
        lc, truth = simulate_star(spec, seed=seed, target=target)
        row["tp"] = float(truth["tp"])
        row["mass_function"] = float(truth["mass_function"])
        _, delays, info = star_time_delays(lc["time"].to_numpy(), lc["flux"].to_numpy(), config)
        det = classify(delays, config["detect"], target=target, seed=seed, segment_length=info["segment_length"])
        row.update(status=det["status"], detection_method=det.get("detection_method", ""),
                   snr=float(det.get("snr", np.nan)), segment_length=float(info["segment_length"]),
                   n_modes=int((delays["mode"].astype(str) != "mean").groupby(delays["mode"]).any().sum()),
                   sidelobes_from_orbit=len(info.get("sidelobes_from_orbit", [])),
                   neighbours_modulated=len(info.get("neighbours_modulated", [])))
        row.update(truth_diagnostics(delays, {**fields, "tp": truth["tp"]}))
        if det["status"] in DETECTED_STATUSES:
            (folder / "delays").mkdir(parents=True, exist_ok=True)
            delays.to_parquet(folder / "delays" / f"{target}.parquet")
    except NoModes as exc:
        row.update(status="no_modes", reason=str(exc))
    row["hound_s"] = time.perf_counter() - clock
    return row


def fit_one(star: dict, delays: pd.DataFrame, config: dict, label: str) -> dict:
    """Fit one detected star's delays as the survey does; pulls and coverage flags."""
    row = {"target": star["target"], "label": label}
    clock, cpu = time.perf_counter(), time.process_time()
    try:
        choice = fit_target(delays, config["fit"], seed=int(config["seed"]), target=star["target"],
                            m1=float(config["m1"]))
        fit = choice.result.row()
        row.update(converged=bool(fit["converged"]), rhat_max=float(fit["rhat_max"]),
                   ess_min=float(fit["ess_min"]), pulsators=int(fit.get("pulsators", 1)),
                   chi2_red=float(fit["chi2_red"]), p_longer_than_data=bool(fit["p_longer_than_data"]),
                   jitter=float(fit.get("jitter", np.nan)), error_scale=float(fit.get("error_scale", np.nan)),
                   n_steps=int(choice.result.sampler.chains.shape[1]),
                   n_burn=int(choice.result.sampler.n_burn), message=str(fit["fit_message"])[:300],
                   e_consistent_with_zero=bool(choice.result.flags.get("e_consistent_with_zero", False)))
        for name in ELEMENTS:
            row[f"{name}_fit"] = float(fit[name])
            row[f"{name}_pull"] = float(pull(fit, name, float(star[name])))
    except Exception as exc:  # noqa: BLE001 - a failed fit is a result too
        row.update(failed=True, reason=f"{type(exc).__name__}: {exc}")
    row["fit_s"] = time.perf_counter() - clock
    row["fit_cpu_s"] = time.process_time() - cpu
    return row


def _read(path: Path) -> dict:
    out = {}
    if path.exists():
        for line in path.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                out[r["target"]] = r
    return out


def _config(sets) -> dict:
    cfg = {}
    for item in sets or []:
        key, value = item.split("=", 1)
        section, name = key.split(".", 1)
        cfg.setdefault(section, {})[name] = yaml.safe_load(value)
    return settings(cfg)


def _append(path: Path, row: dict) -> None:
    with path.open("a") as sink:
        sink.write(json.dumps(row, default=float) + "\n")


def cmd_run(args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = _config(args.set)
    stars = _read(out / "stars.jsonl")
    fits_path = out / f"fits_{args.label}.jsonl"
    fits = _read(fits_path)
    clock = time.time()
    for index in range(args.start, args.n, args.step):
        if time.time() - clock > args.budget:
            break
        target = target_name(index)
        if target not in stars:
            stars[target] = simulate_one(args.seed, index, config, out)
            _append(out / "stars.jsonl", stars[target])
        star = stars[target]
        if star.get("status") in DETECTED_STATUSES and target not in fits:
            delays = pd.read_parquet(out / "delays" / f"{target}.parquet")
            fits[target] = fit_one(star, delays, config, args.label)
            _append(fits_path, fits[target])
            f = fits[target]
            print(f"{target} P {star['porb']:8.1f} a {star['asini']:6.1f} e {star['e']:.2f} "
                  f"pulls {[round(f.get(n + '_pull', np.nan), 2) for n in ELEMENTS]} conv {f.get('converged')} "
                  f"{f['fit_s']:.1f}s", flush=True)
        else:
            print(f"{target} {star.get('status')}", flush=True)


def cmd_refit(args) -> None:
    out = Path(args.out)
    config = _config(args.set)
    stars = _read(out / "stars.jsonl")
    fits_path = out / f"fits_{args.label}.jsonl"
    fits = _read(fits_path)
    only = None
    if args.like:  # the stars another label fitted, in its order
        only = list(_read(out / f"fits_{args.like}.jsonl"))
    clock = time.time()
    order = only if only is not None else sorted(stars)
    for target in order:
        if time.time() - clock > args.budget:
            break
        star = stars.get(target)
        if star is None or star.get("status") not in DETECTED_STATUSES or target in fits:
            continue
        delays = pd.read_parquet(out / "delays" / f"{target}.parquet")
        fits[target] = fit_one(star, delays, config, args.label)
        _append(fits_path, fits[target])
        f = fits[target]
        print(f"{target} pulls {[round(f.get(n + '_pull', np.nan), 2) for n in ELEMENTS]} "
              f"conv {f.get('converged')} {f['fit_s']:.1f}s", flush=True)


def cmd_worker(args) -> None:
    """Fit the stars named on stdin, one JSON row per line on stdout (for ``compare``)."""
    out = Path(args.out)
    config = _config(args.set)
    stars = _read(out / "stars.jsonl")
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        target = line.strip()
        if target:
            delays = pd.read_parquet(out / "delays" / f"{target}.parquet")
            print(json.dumps(fit_one(stars[target], delays, config, args.label), default=float), flush=True)


def cmd_compare(args) -> None:
    """Fit the same stars with several codes or settings, interleaved star by star.

    Each ``--worker LABEL[:PYTHONPATH[:SET;SET...]]`` is a process of its own
    (``PYTHONPATH`` a checkout of another commit, e.g. ``git worktree add``),
    numba and BLAS on one thread; every star goes to all of them in turn (the
    order reversed every other star) after one warm-up fit each, so that on a
    shared machine all see the same load.  CPU seconds per fit are
    ``time.process_time`` of the fit alone; rows go to ``fits_<LABEL>.jsonl``.
    """
    import os
    import subprocess

    out = Path(args.out)
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1")
    targets = list(_read(out / f"fits_{args.like}.jsonl"))[: args.n]
    workers = []
    for spec in args.worker:
        label, path, sets = (spec.split(":", 2) + ["", ""])[:3]
        cmd = [sys.executable, str(Path(__file__).resolve()), "worker", "--out", str(out), "--label", label]
        for item in filter(None, sets.split(";")):
            cmd += ["--set", item]
        wenv = dict(env, PYTHONPATH=path) if path else env
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=wenv)
        proc.stdout.readline()
        workers.append((label, proc, out / f"fits_{label}.jsonl"))

    def fit(proc, target):
        proc.stdin.write(target + "\n")
        proc.stdin.flush()
        return json.loads(proc.stdout.readline())

    for _, proc, _ in workers:  # numba caches loaded, first-call costs paid
        fit(proc, targets[0])
    for i, target in enumerate(targets):
        for label, proc, path in (workers if i % 2 == 0 else workers[::-1]):
            row = fit(proc, target)
            row["load1"] = os.getloadavg()[0]
            _append(path, row)
            print(f"{target} {label} CPU {row['fit_cpu_s']:.2f} s conv {row.get('converged')} "
                  f"steps {row.get('n_steps')}", flush=True)
    for _, proc, _ in workers:
        proc.stdin.close()
        proc.wait()


def coverage_table(stars: pd.DataFrame, fits: dict, span: float = 1470.0) -> pd.DataFrame:
    """Coverage and median pulls per label and element: all fits, those whose P is within 5 per cent of the
    truth (:data:`phasemod.validation.scoring.PERIOD_TOLERANCE`, as the validation report), split at P = span."""
    rows = []
    for label, table in fits.items():
        t = table.merge(stars[["target", "porb"]], on="target", suffixes=("", "_true"))
        t = t[~t.get("failed", pd.Series(False, index=t.index)).fillna(False).astype(bool)]
        recovered = np.abs(t["porb_fit"] / t["porb"] - 1.0) < PERIOD_TOLERANCE
        for subset, mask in (("all", np.ones(len(t), bool)), ("P recovered", recovered),
                             ("P recovered, P <= span", recovered & (t["porb"] <= span)),
                             ("P recovered, P > span", recovered & (t["porb"] > span)),
                             ("P recovered, converged", recovered & t["converged"].astype(bool))):
            s = t[np.asarray(mask, bool)]
            row = {"label": label, "subset": subset, "fits": len(s),
                   "unconverged": int((~s["converged"].astype(bool)).sum())}
            for name in ELEMENTS:
                p = s[f"{name}_pull"].to_numpy(float)
                p = p[np.isfinite(p)]
                row[f"{name} 1s"] = float(np.mean(np.abs(p) < 1)) if p.size else np.nan
                row[f"{name} 2s"] = float(np.mean(np.abs(p) < 2)) if p.size else np.nan
                row[f"{name} med"] = float(np.median(p)) if p.size else np.nan
            row["median fit s"] = float(s["fit_s"].median()) if len(s) else np.nan
            if "fit_cpu_s" in s:
                row["median fit CPU s"] = float(s["fit_cpu_s"].median()) if len(s) else np.nan
                row["p95 fit CPU s"] = float(s["fit_cpu_s"].quantile(0.95)) if len(s) else np.nan
            rows.append(row)
    return pd.DataFrame(rows)


def markdown(frame: pd.DataFrame) -> str:
    def cell(v):
        return f"{v:.2f}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(frame.columns) + " |", "|" + "---|" * frame.shape[1]]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in frame.itertuples(index=False)]
    return "\n".join(lines)


def cmd_table(args) -> None:
    out = Path(args.out)
    stars = pd.DataFrame(list(_read(out / "stars.jsonl").values()))
    labels = args.labels.split(",") if args.labels else sorted(
        p.stem[len("fits_"):] for p in out.glob("fits_*.jsonl"))
    fits = {lab: pd.DataFrame(list(_read(out / f"fits_{lab}.jsonl").values())) for lab in labels}
    common = set.intersection(*(set(f["target"]) for f in fits.values())) if fits else set()
    fits = {lab: f[f["target"].isin(common)] for lab, f in fits.items()}
    det = stars["status"].isin(DETECTED_STATUSES)
    print(f"stars simulated: {len(stars)}, detected: {int(det.sum())}, fitted by every label: {len(common)}")
    diag = stars[det].copy()
    oracle = [oracle_amplitude(pd.read_parquet(out / "delays" / f"{t}.parquet"), r)
              for t, r in zip(diag["target"], diag.to_dict("records"))]
    diag["amp_ratio"] = [o["amp_ratio"] for o in oracle]
    diag["amp_z"] = [o["amp_z"] for o in oracle]
    z = diag["amp_z"].to_numpy(float)
    print(f"  true orbit's shape, amplitude free (the delays' own bias): ratio median "
          f"{np.median(diag['amp_ratio']):.4f}, z median {np.median(z):+.2f}, |z| < 1: {np.mean(np.abs(z) < 1):.2f}, "
          f"|z| < 2: {np.mean(np.abs(z) < 2):.2f}")
    for col in ("chi2red_eff", "chi2red_formal", "lag1_corr"):
        if col in diag:
            q = np.nanpercentile(diag[col].to_numpy(float), [16, 50, 84])
            print(f"  {col} about the true orbit: median {q[1]:.2f} (16-84 %: {q[0]:.2f}-{q[2]:.2f})")
    print(markdown(coverage_table(stars, fits)))


def point_average_ratios(time, tau_true, delays: pd.DataFrame, truth: dict) -> dict:
    """The mean delays against the true delay averaged over each segment's own time stamps.

    ``meas_ratio`` (and ``meas_err``): slope of the measured mean delays on that average (offset
    and gradient fitted out, the delays' own errors): 1 for unbiased delays.  ``model_ratio``: slope
    of the fit model at the true orbit (its smearing windows from the table,
    :meth:`~phasemod.fitting.likelihood.DelayData.from_table`) on the same average: 1 when the model
    averages the orbit as the measurement does (paper eq 12).
    """
    mean = delays[delays["mode"].astype(str) == "mean"].sort_values("time")
    mean = mean[np.isfinite(mean["tau"]) & np.isfinite(mean["tau_err"]) & (mean["tau_err"] > 0)]
    first = np.searchsorted(time, mean["segment_start"].to_numpy(float))
    stop = np.searchsorted(time, mean["segment_end"].to_numpy(float))
    avg = np.array([tau_true[a:b].mean() for a, b in zip(first, stop)])
    t, err = mean["time"].to_numpy(float), mean["tau_err"].to_numpy(float)
    design = np.column_stack([avg, np.ones(t.size), t - t.mean()]) / err[:, None]
    coef = np.linalg.lstsq(design, mean["tau"].to_numpy(float) / err, rcond=None)[0]
    sd = float(np.sqrt(np.linalg.inv(design.T @ design)[0, 0]))
    d = DelayData.from_table(delays)
    model = time_delay_model(d.time, truth["porb"], truth["asini"], truth["e"], truth["varpi"], truth["tp"],
                             segment_length=d.segment_length)
    plain = np.column_stack([avg, np.ones(t.size), t - t.mean()])
    model_ratio = float(np.linalg.lstsq(plain, model, rcond=None)[0][0])
    return {"meas_ratio": float(coef[0]), "meas_err": sd, "model_ratio": model_ratio}


def cmd_oracle(args) -> None:
    """Measured delays against the truth, segment by segment, for the first ``--n`` stars' draws (issue 15 item 1).

    ``--plain``: the same orbits and noise without wander, pairs and combinations.
    """
    rows = []
    for index in range(args.start, args.n, args.step):
        fields = draw_spec(args.seed, index)
        spec = StarSpec(**{k: fields[k] for k in ("porb", "asini", "e", "varpi", "phi_p", "noise_mmag", "amp_max")}) \
            if args.plain else StarSpec.realistic(**fields)
        lc, truth = simulate_star(spec, seed=args.seed, target=target_name(index))
        time_ = lc["time"].to_numpy()
        try:
            _, delays, info = star_time_delays(time_, lc["flux"].to_numpy(), _config(args.set))
        except NoModes:
            continue
        r = point_average_ratios(time_, truth["tau1"], delays, {**fields, "tp": truth["tp"]})
        rows.append(r)
        print(f"{target_name(index)} P {fields['porb']:7.1f} a {fields['asini']:6.1f} e {fields['e']:.2f} "
              f"segment {info['segment_length']:5.2f} measured/true {r['meas_ratio']:.4f} +- {r['meas_err']:.4f} "
              f"model/true {r['model_ratio']:.5f}", flush=True)
    x = np.array([r["meas_ratio"] for r in rows])
    w = 1.0 / np.array([r["meas_err"] for r in rows]) ** 2
    m = float(np.sum(w * x) / np.sum(w))
    print(f"{len(rows)} stars: measured/true weighted mean {m:.5f} +- {1 / np.sqrt(w.sum()):.5f} "
          f"(chi2_red {np.sum(w * (x - m) ** 2) / max(len(rows) - 1, 1):.2f}), median z "
          f"{np.median((x - 1) * np.sqrt(w)):+.2f}; model/true median {np.median([r['model_ratio'] for r in rows]):.5f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    for name in ("run", "refit", "table", "compare", "worker", "oracle"):
        p = sub.add_parser(name)
        p.add_argument("--out", required=name != "oracle")
        if name == "oracle":
            p.add_argument("--n", type=int, default=30)
            p.add_argument("--seed", type=int, default=SEED)
            p.add_argument("--start", type=int, default=0)
            p.add_argument("--step", type=int, default=1)
            p.add_argument("--plain", action="store_true", help="no wander, pairs or combinations")
            p.add_argument("--set", action="append")
        if name in ("run", "refit", "worker"):
            p.add_argument("--label", required=True)
            p.add_argument("--budget", type=float, default=2400.0, help="stop starting new stars after [s]")
            p.add_argument("--set", action="append", help="section.key=value (YAML value), e.g. fit.jitter=false")
        if name == "compare":
            p.add_argument("--like", required=True, help="fit the stars this label fitted, in its order")
            p.add_argument("--worker", action="append", required=True, help="LABEL[:PYTHONPATH[:SET;SET...]]")
            p.add_argument("--n", type=int, default=None, help="only the first N of those stars")
        if name == "run":
            p.add_argument("--n", type=int, default=100000)
            p.add_argument("--seed", type=int, default=SEED)
            p.add_argument("--start", type=int, default=0, help="first star index")
            p.add_argument("--step", type=int, default=1,
                           help="index step (two processes --start 0/1 --step 2 share one --out)")
        if name == "refit":
            p.add_argument("--like", help="refit the stars this label fitted, in its order")
        if name == "table":
            p.add_argument("--labels")
    args = parser.parse_args(argv)
    {"run": cmd_run, "refit": cmd_refit, "table": cmd_table, "compare": cmd_compare,
     "worker": cmd_worker, "oracle": cmd_oracle}[args.cmd](args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
