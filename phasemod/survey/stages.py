"""Survey stages over a batch of targets: the functions the workflow scripts call.

Each stage takes the previous stage's tables (long format, one ``target``
column) and the config, and returns its own tables plus a per-target status
table (:mod:`phasemod.survey.batch`).  Scripts only read and write files around these.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from phasemod.photometry import filtering, frequencies
from phasemod.timedelays import timedelay
from phasemod.survey.batch import Unsuitable, log, run_stage
from phasemod.io.canonical import validate_lightcurve
from phasemod.tables import target_row


def _rows(frame: pd.DataFrame, target: str) -> pd.DataFrame:
    return frame[frame["target"] == target]


def _stack(results: dict) -> pd.DataFrame:
    frames = [df.assign(target=t) for t, df in results.items() if len(df)]
    if not frames:
        return pd.DataFrame({"target": pd.Series(dtype=str)})
    out = pd.concat(frames, ignore_index=True)
    return out[["target"] + [c for c in out.columns if c != "target"]]


RV_COLUMNS = ["component", "time", "rv", "rv_err"]


def load_target(row: dict, config: dict):
    """Canonical light curve of one targets-table row (``source`` = simulate | file | mast).

    Returns
    -------
    lightcurve : pandas.DataFrame
    rvs : pandas.DataFrame
        The simulator's radial velocities of a ``simulate`` row with
        ``n_rv`` / ``n_rv2`` epochs (columns :data:`RV_COLUMNS`: component 1
        or 2, time [BJD - 2400000], rv and rv_err [km/s]); empty otherwise
        (observed RVs come from the ``rv_path`` files).
    """
    source = str(row.get("source", "")).strip()
    no_rvs = pd.DataFrame({c: pd.Series(dtype=float) for c in RV_COLUMNS})
    if source == "simulate":
        from phasemod.simulate.lightcurve import simulate_star

        spec = {k: v for k, v in row.items() if k not in ("target", "source", "path", "kic", "rv_path", "rv2_path")}
        spec = {**config.get("simulate", {}).get("defaults", {}), **spec}
        lc, truth = simulate_star(spec, seed=int(config["seed"]), target=str(row["target"]))
        rvs = [truth[f"rv{k}"].assign(component=k) for k in (1, 2) if truth.get(f"rv{k}") is not None]
        return lc, pd.concat(rvs, ignore_index=True)[RV_COLUMNS] if rvs else no_rvs
    # Per-target overrides of the text format detection (DESIGN.md targets table).
    formats = {k: row.get(k) for k in ("time_format", "flux_type") if isinstance(row.get(k), str) and row.get(k).strip()}
    if source == "file":
        from phasemod.io import read_lightcurve

        return read_lightcurve(str(row["path"]), **config.get("ingest", {}), **formats), no_rvs
    if source == "mast":
        from phasemod.io import read_lightcurve
        from phasemod.io.mast import download_kepler_lightcurves

        mast = dict(config.get("mast", {}))
        cache_dir = mast.pop("cache_dir")
        got = download_kepler_lightcurves(int(row["kic"]), cache_dir, **mast)
        return read_lightcurve(list(got.paths), **config.get("ingest", {})), no_rvs
    raise ValueError(f"unknown source {source!r} (expected simulate, file or mast)")


def ingest_batch(targets: pd.DataFrame, config: dict):
    """Light curves of a batch of targets (long format), the simulated targets' RVs, and their status.

    Returns
    -------
    lightcurves, rvs, status : pandas.DataFrame
        ``rvs``: the RVs that ``simulate`` rows observe (``target`` plus
        :data:`RV_COLUMNS`), for the fit stage.
    """
    rows = {str(r["target"]): r for r in targets.to_dict("records")}
    rvs = {}

    def one(target):
        lc, rv = load_target(rows[target], config)
        validate_lightcurve(lc, target)
        rvs[target] = rv
        return lc

    results, status = run_stage(rows, "ingest", one)
    rv_table = _stack(rvs)
    for c in RV_COLUMNS:
        if c not in rv_table:
            rv_table[c] = pd.Series(dtype=float)
    return _stack(results), rv_table, status


def filter_batch(lightcurves: pd.DataFrame, status: pd.DataFrame, config: dict):
    """High-passed light curves (paper Sect 2.2.1) of every target that got this far."""
    opts = config["filter"]

    def one(target):
        lc = _rows(lightcurves, target)
        flux = filtering.highpass_lightcurve(
            lc["time"].to_numpy(), lc["flux"].to_numpy(), opts["cutoff"], opts["width"], opts["n_protect"]
        )
        return lc.drop(columns="target").assign(flux=flux)

    results, status = run_stage(status["target"], "filter", one, upstream=status)
    return _stack(results), status


def frequencies_batch(lightcurves: pd.DataFrame, status: pd.DataFrame, config: dict):
    """Pulsation modes of every target; ``unsuitable`` if none passes the S/N limit."""
    opts = config["frequencies"]
    seg = config["timedelays"]["segment_length"]

    def one(target):
        lc = _rows(lightcurves, target)
        modes = frequencies.extract_frequencies(
            lc["time"].to_numpy(),
            lc["flux"].to_numpy(),
            fmin=opts["fmin"],
            fmax=opts["fmax"],
            max_modes=opts["max_modes"],
            min_snr=opts["min_snr"],
            noise_width=opts["noise_width"],
            segment_length=seg,
        )
        if len(modes) == 0:
            raise Unsuitable(f"no mode above S/N {opts['min_snr']} in {opts['fmin']}-{opts['fmax']} c/d")
        return modes.assign(mode=np.arange(len(modes)).astype(str), t_ref=modes.attrs["t_ref"])

    results, status = run_stage(status["target"], "frequencies", one, upstream=status)
    return _stack(results), status


def delays_for_target(lc: pd.DataFrame, modes: pd.DataFrame, opts: dict):
    """Time delays of one target with automatic segment length and beat removal.

    1. The light curve minus the picks not used for delays (weaker modes and
       unresolved partners, at their global amplitudes and phases) is cut into
       segments of the configured length and the used modes' delays measured.
    2. If the delays show a significant periodicity, the segment length is
       adapted to it (:func:`phasemod.timedelays.timedelay.adaptive_time_delays`); for a
       short orbit the weaker mode of each pair the shorter segments cannot
       resolve is left out (``modes_left_out``).
    3. Beat signals of unresolved pairs are prewhitened from the affected
       modes' delays (:func:`phasemod.timedelays.timedelay.remove_beat_signals`).

    Returns
    -------
    delays : pandas.DataFrame
        As :func:`phasemod.timedelays.timedelay.measure_time_delays`.
    info : dict
        ``segment_length`` [d], ``segment_reason``, ``period_estimate`` [d],
        ``period_snr``, ``modes_left_out`` (their frequencies [c/d]),
        ``partners_fitted`` (frequencies [c/d] fitted with the modes in every
        segment), ``beats`` (list of dicts).
    """
    time, flux = lc["time"].to_numpy(), lc["flux"].to_numpy()
    t_ref = float(modes["t_ref"].iloc[0])
    used = modes[modes["use"]]
    seg = float(opts["segment_length"])
    span = lc["time"].iloc[-1] - lc["time"].iloc[0]
    # Picks that look like the orbit's phase-modulation sidelobes of a used mode, or of a strong
    # unresolved partner (fitted with the modes in every segment), stay in the light curve: they
    # are the orbit's signal.  The other unused picks go to adaptive_time_delays, which fits the
    # strong unresolved partners per segment and subtracts the rest.
    ratio = float(opts.get("partner_min_ratio", 0.1))
    near = ~modes["use"].to_numpy() & timedelay.fitted_partners(modes, used["frequency"], used["amplitude"], seg, ratio)
    sidelobe = frequencies.phase_modulation_sidelobes(modes.assign(use=modes["use"] | near), seg,
                                                      tolerance=1.5 / span)
    others = modes[~modes["use"].to_numpy() & ~sidelobe]
    delays, info = timedelay.adaptive_time_delays(
        time,
        flux,
        used["frequency"].to_numpy(),
        t_ref,
        used["phase"].to_numpy(),
        segment_length=seg,
        min_coverage=opts["min_coverage"],
        min_segments=opts["min_segments"],
        auto_segment=opts.get("auto_segment", True),
        snr_min=opts.get("auto_segment_snr", 5.0),
        amplitudes=used["amplitude"].to_numpy(),
        partners=others[["frequency", "amplitude", "phase"]],
        min_partner_ratio=ratio,
    )
    info["modes_left_out"] = [float(used["frequency"].iloc[k]) for k in info["modes_left_out"]]
    beats = []
    if opts.get("remove_beats", True):
        delays, beats = timedelay.remove_beat_signals(delays, modes.reset_index(drop=True))
    return delays, {**info, "beats": beats}


def timedelays_batch(lightcurves: pd.DataFrame, modes: pd.DataFrame, status: pd.DataFrame, config: dict):
    """Per-mode and weighted-mean time delays of every target, and how they were made."""
    opts = config["timedelays"]
    infos = {}

    def one(target):
        delays, info = delays_for_target(_rows(lightcurves, target), _rows(modes, target), opts)
        n_seg = int((delays["mode"] == "mean").sum())
        if n_seg < opts["min_segments"]:
            raise Unsuitable(f"only {n_seg} segments with data (need {opts['min_segments']})")
        infos[target] = pd.DataFrame(
            [
                {
                    "segment_length": info["segment_length"],
                    "segment_reason": info["segment_reason"],
                    "period_estimate": info["period_estimate"],
                    "period_snr": info["period_snr"],
                    "modes_left_out": json.dumps(info["modes_left_out"]),
                    "partners_fitted": json.dumps(info.get("partners_fitted", [])),
                    "n_beats_removed": len(info["beats"]),
                    "beats": json.dumps(info["beats"]),
                }
            ]
        )
        return delays

    results, status = run_stage(status["target"], "timedelays", one, upstream=status)
    return _stack(results), _stack(infos), status


def detect_batch(
    delays: pd.DataFrame,
    status: pd.DataFrame,
    config: dict,
    m1: dict | None = None,
    lightcurves: pd.DataFrame | None = None,
    modes: pd.DataFrame | None = None,
):
    """Detection, detection limits and completeness of every target with time delays.

    Parameters
    ----------
    delays : pandas.DataFrame
        The batch's time delays (per-mode and mean rows, ``target`` column).
    status : pandas.DataFrame
        The time-delay stage's status table.
    config : dict
        ``seed``, ``m1`` (default primary mass [Msun]), ``detect``,
        ``limits`` (``porb_min``, ``porb_max``, ``n_porb``) and
        ``completeness`` sections.
    m1 : dict, optional
        Per-target primary masses [Msun] from the targets table.
    lightcurves, modes : pandas.DataFrame, optional
        The batch's high-passed light curves and frequency tables, for the
        whole-hound injections (:mod:`phasemod.detection.injection`) of
        ``completeness.lightcurve_injections`` orbits for each of the first
        ``lightcurve_targets_per_batch`` ``not_detected`` targets, with
        a1 sin i / c between ``lightcurve_asini_factors`` times the target's
        smallest detection limit.

    Returns
    -------
    detections, limits, completeness, injections, status : pandas.DataFrame
        ``status`` of a classified target is its detection status
        (``binary``, ``long_period_candidate``, ``not_detected``,
        ``unsuitable``) with the detection's reason.
    """
    from phasemod.detection import completeness, detect, injection, limits

    det_cfg = detect.DetectConfig.from_mapping(config.get("detect", {}))
    comp_opts = dict(config.get("completeness", {}))
    n_lc = int(comp_opts.pop("lightcurve_injections", 0))
    lc_targets_left = int(comp_opts.pop("lightcurve_targets_per_batch", 2))  # the subset: first N not detected
    lc_factors = comp_opts.pop("lightcurve_asini_factors", [1.0, 10.0])
    comp_cfg = completeness.CompletenessConfig.from_mapping(comp_opts)
    lim_cfg = config.get("limits", {})
    grid = limits.period_grid(lim_cfg.get("porb_min", 10.0), lim_cfg.get("porb_max", 3000.0), lim_cfg.get("n_porb", 40))
    m1 = m1 or {}
    outputs = {"detections": {}, "limits": {}, "completeness": {}, "injections": {}}

    def one(target):
        nonlocal lc_targets_left
        d = _rows(delays, target).drop(columns="target")
        row = detect.classify(d, det_cfg, target=target, seed=int(config["seed"]))
        mass = m1.get(target)
        mass = float(config.get("m1", 1.8)) if mass is None or not np.isfinite(mass) else float(mass)
        lim = limits.detection_limits(d, porb=grid, m1=mass, config=det_cfg, target=target, detection=row)
        cells, info = completeness.inject_and_recover(
            d, comp_cfg, det_cfg, detection=row, seed=int(config["seed"]), target=target
        )
        if len(cells):
            lim = limits.add_completeness_limits(lim, completeness.completeness_contour(cells, 0.5))
        row["m1"] = mass
        row["completeness_seconds"] = info.get("seconds", np.nan)
        outputs["detections"][target] = pd.DataFrame([row]).drop(columns="target")
        outputs["limits"][target] = lim.drop(columns="target", errors="ignore")
        outputs["completeness"][target] = cells.drop(columns="target", errors="ignore")
        finite = lim["asini_limit"][np.isfinite(lim["asini_limit"])] if len(lim) else []
        # only where nothing was found: a binary's own orbit would hide the injection
        if n_lc and lc_targets_left > 0 and lightcurves is not None and len(finite) and row["status"] == "not_detected":
            lc_targets_left -= 1
            lc, m = _rows(lightcurves, target), _rows(modes, target)
            asini_range = (lc_factors[0] * float(np.min(finite)), lc_factors[1] * float(np.min(finite)))
            inj = injection.whole_hound_recovery(
                lc["time"].to_numpy(), lc["flux"].to_numpy(), m, n_lc, asini_range,
                detect_config=det_cfg, seed=int(config["seed"]), target=target,
            )
            outputs["injections"][target] = inj.drop(columns="target")
        if row["status"] == "unsuitable":
            raise Unsuitable(row["reason"])
        return row

    results, status = run_stage(status["target"], "detect", one, upstream=status)
    for target, row in results.items():
        k = status.index[status["target"] == target][0]
        status.loc[k, ["status", "reason"]] = [row["status"], row["reason"]]
    names = ("detections", "limits", "completeness", "injections")
    return (*(_stack(outputs[name]) for name in names), status)


def figures_batch(limits: pd.DataFrame, cells: pd.DataFrame, outdir) -> pd.DataFrame:
    """Per-target detection-limit and completeness figures (PNG) into ``outdir``.

    Each target is one timed :func:`~phasemod.survey.batch.run_stage` step, so a
    figure that cannot be drawn is a ``failed`` row of the returned status
    table (stage ``figures``) and never costs the batch its catalogue rows.

    Returns
    -------
    pandas.DataFrame
        Status rows (:data:`phasemod.survey.batch.STATUS_COLUMNS`), one per target.
    """
    from pathlib import Path

    from phasemod.survey import plots

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)

    def one(target):
        lim = _rows(limits, target)
        plots.plot_detection_limit(lim, outdir / f"{target}_limits.png", target=target)
        c = _rows(cells, target) if len(cells) else cells
        if len(c):
            plots.plot_completeness(c, outdir / f"{target}_completeness.png", target=target, limits=lim)

    _, status = run_stage(sorted(set(limits["target"])) if len(limits) else [], "figures", one)
    return status


def fit_batch(delays: pd.DataFrame, detections: pd.DataFrame, status: pd.DataFrame, config: dict, m1=None,
              chains_dir=None, rv_paths=None, pulsators=None, figures_dir=None, simulated_rvs=None):
    """MCMC orbits of the batch's detected binaries (phasemod.fitting.fit.fit_orbit / fit_joint, phasemod.fitting.pb2).

    Only targets whose detection status is ``binary`` (and, with
    ``fit.include_long_period``, ``long_period_candidate``) are fitted; the
    others keep their status.  A fit that raises makes the target ``failed``
    with the reason; a fit that does not converge is kept and flagged
    (``converged = False`` and the sampler's message in ``fit_message``).

    Which fit (paper Sect 4):

    * RV files in the targets table (``rv_path``, ``rv2_path``) switch on the
      joint time-delay + RV fit (:func:`phasemod.fitting.fit.fit_joint`; ``used_rv``);
    * two pulsators (PB2): with ``fit.pb2`` = ``auto`` (default) the per-mode
      delays are split between the stars (:func:`phasemod.fitting.pb2.assign_modes`)
      and, when both stars have a mode at ``fit.pb2_min_significance``, both
      stars' delays are fitted together (:func:`phasemod.fitting.pb2.fit_pb2`);
      ``true`` forces a PB2 fit, ``false`` never tries; a targets-table
      ``pulsators`` of 1 or 2 decides for that star;
    * otherwise :func:`phasemod.fitting.fit.fit_orbit` as before.

    Parameters
    ----------
    delays, detections, status : pandas.DataFrame
        The batch's time delays, detection rows and detection status.
    config : dict
        ``seed``, ``m1`` and the ``fit`` section (``include_long_period``,
        ``rv_jitter``, ``pb2``, ``pb2_min_significance`` and keyword arguments
        of :func:`phasemod.fitting.fit.fit_orbit`).
    m1 : dict, optional
        Per-target primary masses [Msun].
    chains_dir : path, optional
        Where each fit's chains go (``{target}.npz``).
    figures_dir : path, optional
        Where each fit's orbit figure goes (``{target}_orbit.png``: delays and
        measured or predicted RVs against time and orbital phase,
        :func:`phasemod.survey.plots.plot_orbit_rv`).  A figure that fails is logged
        and does not fail the fit.
    rv_paths : dict, optional
        ``{target: {"rv_path": path or None, "rv2_path": path or None}}``.
    pulsators : dict, optional
        ``{target: 1 or 2}`` from the targets table (missing/NaN: decide from the delays).
    simulated_rvs : pandas.DataFrame, optional
        RVs the simulator observed for ``simulate`` targets (:func:`ingest_batch`);
        used like RV files (a target's ``rv_path`` / ``rv2_path`` take precedence).

    Returns
    -------
    candidates, status : pandas.DataFrame
    """
    import inspect
    from pathlib import Path

    from phasemod.fitting import fit, pb2
    from phasemod.io.rv import read_rv

    opts = dict(config.get("fit", {}))
    wanted = {"binary"} | ({"long_period_candidate"} if opts.pop("include_long_period", True) else set())
    rv_jitter = bool(opts.pop("rv_jitter", True))
    pb2_mode = opts.pop("pb2", "auto")
    pb2_sig = float(opts.pop("pb2_min_significance", 5.0))
    joint_keys = set(inspect.signature(fit.fit_joint).parameters)
    joint_opts = {k: v for k, v in opts.items() if k in joint_keys}
    m1 = m1 or {}
    rv_paths = rv_paths or {}
    pulsators = pulsators or {}
    for folder in (chains_dir, figures_dir):
        if folder is not None:
            Path(folder).mkdir(parents=True, exist_ok=True)
    to_fit = status.loc[status["status"].isin(wanted), "target"]

    def _path(value):
        return str(value).strip() if isinstance(value, (str, Path)) and str(value).strip() else None

    def _simulated_rv(target, component):
        if simulated_rvs is None or not len(simulated_rvs):
            return None
        rows = simulated_rvs[(simulated_rvs["target"] == target) & (simulated_rvs["component"] == component)]
        return rows[["time", "rv", "rv_err"]].reset_index(drop=True) if len(rows) else None

    def one(target):
        d = _rows(delays, target).drop(columns="target")
        mass = m1.get(target)
        mass = float(config.get("m1", 1.8)) if mass is None or not np.isfinite(mass) else float(mass)
        paths = rv_paths.get(target, {})
        rv1 = read_rv(_path(paths.get("rv_path"))) if _path(paths.get("rv_path")) else _simulated_rv(target, 1)
        rv2 = read_rv(_path(paths.get("rv2_path"))) if _path(paths.get("rv2_path")) else _simulated_rv(target, 2)
        n_puls = pulsators.get(target)
        n_puls = None if n_puls is None or not np.isfinite(float(n_puls)) else int(n_puls)
        want_pb2 = {True: True, False: False}.get(pb2_mode, None) if n_puls is None else n_puls == 2
        assignment = None
        modes = [m for m in pd.unique(d["mode"].astype(str)) if m != "mean"] if "mode" in d else []
        if want_pb2 is not False and len(modes) >= 2:
            try:
                assignment = pb2.assign_modes(d, min_significance=pb2_sig)
            except (pb2.PB2Error, ValueError, np.linalg.LinAlgError):
                if want_pb2:
                    raise
                assignment = None  # auto: no usable per-mode delays, fit one star
            if assignment is not None and not ((assignment["star"] == 1).any() and (assignment["star"] == 2).any()):
                if want_pb2:
                    raise pb2.PB2Error(f"{target}: pulsators = 2 but the delays show modes of only one star")
                assignment = None
        common = dict(seed=int(config["seed"]), target=target, m1=mass)
        result, pb2_note = None, ""
        if assignment is not None:
            try:
                result, assignment = pb2.fit_pb2(d, rv1=rv1, rv2=rv2, min_significance=pb2_sig,
                                                 rv_jitter=rv_jitter, **common, **joint_opts)
            except Exception as exc:  # noqa: BLE001 - an automatic PB2 guess must not cost the orbit
                if want_pb2:
                    raise
                pb2_note = f"automatic PB2 split not fitted ({type(exc).__name__}: {exc}); one star fitted"
                log.warning("%s: %s", target, pb2_note)
                assignment = None
        if result is None and (rv1 is not None or rv2 is not None):
            result = fit.fit_joint(d, rv1=rv1, rv2=rv2, rv_jitter=rv_jitter, **common, **joint_opts)
        elif result is None:
            result = fit.fit_orbit(d, **common, **opts)
        if chains_dir is not None:
            fit.save_chains(result, Path(chains_dir) / f"{target}.npz")
        if figures_dir is not None:
            _orbit_figure(result, Path(figures_dir) / f"{target}_orbit.png", target)
        row = result.row()
        if pb2_note:
            row["fit_message"] = f"{row['fit_message']}; {pb2_note}"
        det = target_row(detections, target)
        row.update(snr=det.get("snr", np.nan), detection=status.loc[status["target"] == target, "status"].iloc[0])
        row.setdefault("pulsators", 1)
        row.setdefault("used_rv", False)
        if assignment is not None:
            row["modes_star1"] = ";".join(assignment.loc[assignment["star"] == 1, "mode"])
            row["modes_star2"] = ";".join(assignment.loc[assignment["star"] == 2, "mode"])
        return pd.DataFrame([row]).drop(columns="target")

    results, fit_status = run_stage(to_fit, "fit", one)
    status = status.copy()
    for r in fit_status.itertuples(index=False):
        k = status.index[status["target"] == r.target][0]
        status.loc[k, ["stage", "seconds"]] = ["fit", r.seconds]
        if r.status != "ok":
            status.loc[k, ["status", "reason"]] = ["failed", r.reason]
    return _stack(results), status


def _orbit_figure(result, path, target):
    """Draw the orbit figure of a fit; a plotting error is logged, never fatal to the fit."""
    from phasemod.survey import plots

    try:
        plots.plot_orbit_rv(result, path, title=target)
    except Exception as exc:  # noqa: BLE001 - a figure must not cost the catalogue row
        log.warning("%s: orbit figure not drawn (%s: %s)", target, type(exc).__name__, exc)


def star_time_delays(time, flux, max_modes=10, segment_length=10.0, **options):
    """The hound's first half for one star, exactly as the survey runs it.

    High-pass filter (:func:`phasemod.photometry.filtering.highpass_lightcurve`),
    frequency extraction (:func:`phasemod.photometry.frequencies.extract_frequencies`)
    and time delays (:func:`delays_for_target`) with the survey defaults.

    Parameters
    ----------
    time, flux : array_like
        Light curve: BJD - 2400000 [d] and flux [mmag].
    max_modes : int, optional
        Modes used for the delays.
    segment_length : float, optional
        Configured segment length [d] (adapted to the orbit unless
        ``auto_segment=False``).
    **options
        Other ``timedelays`` options (``min_coverage``, ``min_segments``,
        ``auto_segment``, ``remove_beats``, ...).

    Returns
    -------
    modes : pandas.DataFrame
        The frequency table (with its ``t_ref``).
    delays : pandas.DataFrame
        Per-mode and weighted-mean delays.
    info : dict
        Segment-length choice and beats removed.

    Examples
    --------
    >>> from phasemod.io import read_lightcurve                        # doctest: +SKIP
    >>> lc = read_lightcurve("../shared/data/kepler/kic9651065_lc.txt")  # doctest: +SKIP
    >>> modes, delays, info = star_time_delays(lc["time"], lc["flux"], max_modes=9)  # doctest: +SKIP
    """
    time = np.asarray(time, dtype=float)
    flux = filtering.highpass_lightcurve(time, np.asarray(flux, dtype=float))
    modes = frequencies.extract_frequencies(time, flux, max_modes=max_modes, segment_length=segment_length)
    modes = modes.assign(t_ref=modes.attrs["t_ref"])
    opts = {"segment_length": segment_length, "min_coverage": 0.5, "min_segments": 10, **options}
    delays, info = delays_for_target(pd.DataFrame({"time": time, "flux": flux}), modes, opts)
    return modes, delays, info
