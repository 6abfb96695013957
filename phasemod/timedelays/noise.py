"""A noise model of real time delays: each mode's own white scatter and its excess (wander, beats).

The formal phase errors of a segment fit describe white photometric noise
only.  Real delta Scuti modes do more: some wander in phase on their own
(intrinsic phase and amplitude modulation), an unresolved neighbour makes one
mode's delays beat, a partner subtracted at a fixed phase leaves a residue.
None of this is common to all modes, and an orbit is (paper eq 3 does not
depend on the mode).  So each mode's noise is measured on its **deviation
from the other modes**:

    d_j(t) = tau_j(t) - beta_j g_{-j}(t) - (offset + gradient),

where ``beta_j g_{-j}`` is the signal common to the other modes, fitted
with two shapes: their weighted mean and the leading singular vector of
their delays (each whitened by its errors and freed of its offset and
gradient).  The orbit
cancels in ``d_j`` whether the mode shows it in phase (one pulsating star)
or in antiphase (a mode of the companion in a binary of two pulsators, PB2,
where a mean of the other modes could cancel).
From ``d_j``:

* the **white scale** ``s_j``: with three or more modes, from the robust
  scatter of the successive differences of every pair of modes
  (:func:`pairwise_white_scales`; successive differences ignore anything
  slower than a few segments, and the difference of two modes holds no
  orbit), which may be below 1: the formal errors of a rich spectrum's
  segment fits include the weak modes left in the residuals and can be
  several times the real scatter; with two modes, from the successive
  differences of ``d_j`` in units of their formal errors (never below 1);
* the **excess** ``r_j`` [s]: what the variance of ``d_j`` holds beyond the
  white part ``s_j^2 sigma_j^2`` and the other modes' noise in ``m_{-j}``
  (red wander, beats, leakage).

The effective error of mode ``j`` in a segment is then
``sqrt(s_j^2 sigma_j^2 + r_j^2)``; :func:`apply_noise_model` writes it as
``tau_err`` (the formal error stays as ``tau_err_formal``) and recomputes the
weighted mean, so that a mode whose delays are dominated by its own wander or
beat no longer dominates the mean because its formal errors are small, and
the detection's mode-consistency test and the orbit fits see errors that
describe the delays.  With a single mode there is no other mode to compare with: the white
scale comes from the mode's own successive differences and the excess is 0.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import optimize

from phasemod.timedelays.segments import recompute_mean_delays, weighted_mean_delay

__all__ = [
    "NOISE_COLUMNS", "mode_noise", "apply_noise_model", "deviations_of", "null_delays", "mode_deviations",
    "pairwise_white_scales", "rank_one_responses", "tied_sign_groups",
]

#: Columns of :func:`mode_noise` {column: (unit, description)}.
NOISE_COLUMNS = {
    "mode": ("", "mode label of the time-delay table"),
    "white_scale": ("", "white scatter of the mode's delays in units of their formal errors"),
    "excess": ("s", "rms of the mode's delays beyond white noise, not shared with the other modes"),
    "beta": ("s", "rms of the other modes' common signal fitted in this mode's delays (sign: in phase or antiphase with their mean)"),
    "n_segments": ("", "segments used for the estimate"),
}

#: MAD -> standard deviation of a Gaussian.
_MAD_TO_SIGMA = 1.4826


def _matrices(delays: pd.DataFrame):
    """Mode names, segment times [d], scaled times (-0.5..0.5), delays and errors [s] (segments x modes), usable flags."""
    modes = delays[delays["mode"] != "mean"]
    label, time = modes["mode"].to_numpy(), modes["time"].to_numpy(dtype=float)
    tau_rows = modes["tau"].to_numpy(dtype=float)
    names = sorted(set(label)) if all(isinstance(v, str) for v in label) else None
    t, row = np.unique(time, return_inverse=True)
    if names is not None and np.isfinite(tau_rows).all():
        # the pivot tables of the table (one value per segment and mode, every delay finite) as arrays
        col = np.searchsorted(np.array(names, dtype=object), label)
        cell = row * len(names) + col
        if np.unique(cell).size == cell.size:
            y_all = np.full((t.size, len(names)), np.nan)
            e_all = np.full((t.size, len(names)), np.nan)
            y_all[row, col] = tau_rows
            e_all[row, col] = modes["tau_err"].to_numpy(dtype=float)
            return _scaled(names, t, y_all, e_all)
    tau = modes.pivot_table(index="time", columns="mode", values="tau", aggfunc="first")
    err = modes.pivot_table(index="time", columns="mode", values="tau_err", aggfunc="first").reindex_like(tau)
    return _scaled(list(tau.columns), tau.index.to_numpy(dtype=float), tau.to_numpy(dtype=float),
                   err.to_numpy(dtype=float))


def _scaled(names, t, y_all, e_all):
    span = max(t[-1] - t[0], 1e-9) if t.size else 1.0
    x = (t - t.mean()) / span if t.size else t
    ok_all = np.isfinite(y_all) & np.isfinite(e_all) & (e_all > 0)
    return names, t, x, y_all, e_all, ok_all


def _white_scale(resid: np.ndarray, err: np.ndarray, shared_var: float = 0.0) -> float:
    """White scale ``s`` (>= 1) of ``resid``: robust scatter of successive differences.

    ``resid`` has white noise of variance ``s^2 err^2 + shared_var`` per point
    (``shared_var`` [s^2]: the other modes' noise carried into it); slow
    signals cancel in successive differences.
    """
    if resid.size < 4:
        return 1.0
    diff = np.diff(resid)
    q2 = (_MAD_TO_SIGMA * np.median(np.abs(diff - np.median(diff)))) ** 2
    s2 = (q2 - 2.0 * shared_var) / np.mean(err[1:] ** 2 + err[:-1] ** 2)
    return float(np.sqrt(max(1.0, s2)))


#: Relative variance of a (clipped) variance estimate from N points is ~ _VAR_COST / N.
_VAR_COST = 2.0
#: Lowest white scale accepted from the pairwise estimate (formal errors ten times too large).
_MIN_SCALE = 0.1


def _robust_var(x: np.ndarray, clip: float = 4.0) -> float:
    """Variance of ``x`` without its outliers: the mean square within ``clip`` robust sigma (MAD) of the median."""
    centre = np.median(x)
    sigma = _MAD_TO_SIGMA * np.median(np.abs(x - centre))
    kept = x[np.abs(x - centre) <= clip * sigma] if sigma > 0 else x
    return float(np.mean((kept - kept.mean()) ** 2)) if kept.size > 1 else 0.0


def pairwise_white_scales(y_all: np.ndarray, e_all: np.ndarray, ok_all: np.ndarray) -> np.ndarray:
    """Each mode's white scale from the successive differences of every pair of modes.

    For modes ``j`` and ``k`` the successive differences of ``tau_j - tau_k``
    (or of ``tau_j + tau_k``, whichever scatters less: the two stars of a PB2
    show the orbit in antiphase) hold neither an orbit nor anything slow, only
    the two modes' white noise: their robust variance ``V_jk / 2 = s_j^2
    <sigma_j^2> + s_k^2 <sigma_k^2>``.  With three or more modes the scales
    follow from all pairs at once (the "three-cornered hat" of clock
    comparisons), by non-negative least squares weighted by each pair's
    precision.  The formal errors of a segment fit come from the residual
    rms of the whole segment, which in a rich delta Scuti spectrum holds the
    weak modes that were not prewhitened; they leak little into a mode's
    phase, so the formal errors can be several times the real scatter, and a
    scale below 1 is allowed (down to ``_MIN_SCALE``, and never below the
    estimate's own 1-sigma uncertainty).

    Parameters
    ----------
    y_all, e_all : numpy.ndarray
        Delays and formal errors [s], segments x modes.
    ok_all : numpy.ndarray
        Usable entries (bool, same shape).

    Returns
    -------
    numpy.ndarray
        White scale per mode; NaN for every mode when there are fewer than
        three modes, and for a mode in no usable pair.
    """
    n_modes = y_all.shape[1]
    scales = np.full(n_modes, np.nan)
    if n_modes < 3:
        return scales
    rows, values, counts = [], [], []
    for j in range(n_modes):
        for k in range(j + 1, n_modes):
            both = ok_all[:, j] & ok_all[:, k]
            step = both[1:] & both[:-1]  # consecutive segments measured in both modes
            if step.sum() < 8:
                continue
            dj, dk = np.diff(y_all[:, j])[step], np.diff(y_all[:, k])[step]
            vj = (0.5 * (e_all[1:, j] ** 2 + e_all[:-1, j] ** 2))[step].mean()
            vk = (0.5 * (e_all[1:, k] ** 2 + e_all[:-1, k] ** 2))[step].mean()
            row = np.zeros(n_modes)
            row[j], row[k] = vj, vk
            rows.append(row)
            values.append(0.5 * min(_robust_var(dj - dk), _robust_var(dj + dk)))
            counts.append(int(step.sum()))
    if not rows:
        return scales
    a, b, counts = np.array(rows), np.array(values), np.array(counts, dtype=float)
    seen = a.any(axis=0)
    a = a[:, seen]
    # each pair's variance estimate has a relative error ~ sqrt(_VAR_COST / N): weight by the
    # predicted variance, iterated from the measured one
    pred = np.maximum(b, 1e-12)
    for _ in range(6):
        w = np.sqrt(counts / _VAR_COST) / pred
        s2 = optimize.nnls(a * w[:, None], b * w)[0]
        pred = np.maximum(a @ s2, 1e-12)
    w = counts / _VAR_COST / pred**2
    try:
        cov = np.linalg.inv((a * w[:, None]).T @ a)
        s2 = np.maximum(s2, np.sqrt(np.clip(np.diag(cov), 0.0, None)))
    except np.linalg.LinAlgError:
        pass
    scales[seen] = np.maximum(np.sqrt(s2), _MIN_SCALE)
    return scales


#: Passes of the estimate (each whitens the other modes by the previous pass's effective errors).
_PASSES = 3


def _one_pass(names, x, y_all, e_all, ok_all, whiten_err, pair_scales=None):
    """One estimate of every mode's white scale and excess (see :func:`mode_noise`).

    ``pair_scales`` (:func:`pairwise_white_scales`) are the white scales where
    finite; elsewhere the scale comes from the mode's deviation ``d_j`` (never below 1).

    Returns the rows and the deviations ``d_j`` [s] (segments x modes, NaN where not measured).
    """
    deviations = np.full_like(y_all, np.nan)
    # Each mode whitened, with its own offset and gradient removed: the others' common shape
    # is then the leading singular vector of the matrix of the other modes.
    white = np.zeros_like(y_all)
    for j in range(len(names)):
        ok = ok_all[:, j]
        if ok.sum() >= 3:
            w = whiten_err[ok, j]
            design = np.column_stack([np.ones(ok.sum()), x[ok]]) / w[:, None]
            coef = np.linalg.lstsq(design, y_all[ok, j] / w, rcond=None)[0]
            white[ok, j] = y_all[ok, j] / w - design @ coef
    rows = []
    for j, name in enumerate(names):
        y, e = y_all[:, j], e_all[:, j]
        others = [k for k in range(len(names)) if k != j]
        good = ok_all[:, j]
        n = int(good.sum())
        if n < 6:
            rows.append({"mode": name, "white_scale": 1.0, "excess": 0.0, "beta": np.nan, "n_segments": n})
            continue
        eg = e[good]
        base = [np.ones(n), x[good]]
        candidates = [(np.column_stack(base), 0.0, 0.0)]
        if others:
            # Two shapes of the others' common signal, the one that explains this mode better is
            # used: their weighted mean (an orbit all modes show in phase, even when one mode's
            # strong beat dominates the others' variance), or their leading singular vector (unit
            # noise per point in whitened units; an orbit the companion's modes of a PB2 show in
            # antiphase, which can cancel in the mean).  The vector's sign follows the first
            # other mode that carries it, so that antiphased modes get opposite signs of beta.
            m, me = weighted_mean_delay(y_all[:, others], whiten_err[:, others], axis=1)
            u, sv, vt = np.linalg.svd(white[:, others], full_matrices=False)
            lead = vt[0][np.flatnonzero(np.abs(vt[0]) > 0.3 / np.sqrt(len(others)))[0]]
            shape = (u[:, 0] * sv[0] * np.sign(lead))[good]
            m, me = np.nan_to_num(m[good]), np.nan_to_num(me[good])
            # the mean is subtracted as it is (beta = 1: a fitted scale would be diluted towards 0
            # by the mean's own noise, and leave part of the orbit in d_j); the vector is fitted
            candidates = [(np.column_stack(base), me**2, m), (np.column_stack(base + [shape]), 1.0, 0.0)]
        best = None
        for design, noise_var, offset in candidates:
            target = y[good] - offset
            coef = np.linalg.lstsq(design / eg[:, None], target / eg, rcond=None)[0]
            resid = target - design @ coef
            # against the noise each choice leaves: own errors plus the others' carried noise
            carried = noise_var if design.shape[1] == 2 else coef[-1] ** 2 * noise_var
            chi2 = np.sum(resid**2 / (eg**2 + carried))
            if best is None or chi2 < best[0]:
                best = (chi2, design, coef, resid, noise_var, offset)
        _, design, coef, resid, noise_var, offset = best
        if not others:
            beta, shared_var = np.nan, 0.0
        elif design.shape[1] == 2:  # the others' mean, as it is
            beta, shared_var = float(np.sqrt(np.mean(offset**2))), float(np.mean(noise_var))
        else:
            beta = float(coef[2] * np.sqrt(np.mean(design[:, 2] ** 2)))
            shared_var = float(coef[2] ** 2)
        deviations[good, j] = resid
        scale = _white_scale(resid, eg, shared_var)
        if pair_scales is not None and np.isfinite(pair_scales[j]):
            scale = float(pair_scales[j])
        # Excess variance beyond the white noise (the plain mean square: a trimmed one would hide
        # a beat).
        dof = max(n - design.shape[1], 1)
        total = np.sum(resid**2) / dof
        excess2 = total - (scale**2 * np.sum(eg**2) + n * shared_var) / n
        if pair_scales is not None and np.isfinite(pair_scales[j]) and 0 < excess2 < 2 * total * np.sqrt(2 / dof):
            # an excess within twice its own uncertainty is the pairwise scale's scatter: white
            scale = float(np.sqrt(scale**2 + excess2 / np.mean(eg**2)))
            excess2 = 0.0
        rows.append({"mode": name, "white_scale": scale, "excess": float(np.sqrt(max(excess2, 0.0))),
                     "beta": beta, "n_segments": n, "shared_var": shared_var})
    return rows, deviations


def mode_noise(delays: pd.DataFrame) -> pd.DataFrame:
    """White scale and excess noise of each mode's delays (see the module docstring).

    Parameters
    ----------
    delays : pandas.DataFrame
        Time-delay table (:func:`phasemod.timedelays.measure_time_delays`):
        per-mode rows (``mode``, ``time`` [d], ``tau`` [s], ``tau_err`` [s],
        the formal errors) and ``mode == "mean"`` rows (ignored).

    Returns
    -------
    pandas.DataFrame
        One row per mode with the columns of :data:`NOISE_COLUMNS`.
    """
    names, t, x, y_all, e_all, ok_all = _matrices(delays)
    # The others' common shape is built from the modes whitened by their *actual* noise, so that
    # it carries unit noise per point; the actual noise is what this estimates: iterate, starting
    # from the formal errors.
    pair_scales = pairwise_white_scales(y_all, e_all, ok_all)
    effective = e_all * np.where(np.isfinite(pair_scales), pair_scales, 1.0)[None, :]
    for _ in range(_PASSES):
        rows, _ = _one_pass(names, x, y_all, e_all, ok_all, effective, pair_scales)
        s_ = np.array([r["white_scale"] for r in rows])
        r_ = np.array([r["excess"] for r in rows])
        effective = np.sqrt((s_[None, :] * e_all) ** 2 + r_[None, :] ** 2)
    return pd.DataFrame(rows, columns=list(NOISE_COLUMNS))


def apply_noise_model(delays: pd.DataFrame, noise: pd.DataFrame | None = None) -> pd.DataFrame:
    """Per-mode effective errors ``sqrt(s_j^2 sigma^2 + r_j^2)`` and the mean recomputed with them.

    Parameters
    ----------
    delays : pandas.DataFrame
        Time-delay table with formal errors in ``tau_err``.
    noise : pandas.DataFrame, optional
        :func:`mode_noise` of ``delays`` (computed if not given).

    Returns
    -------
    pandas.DataFrame
        A copy with ``tau_err`` the effective error [s], ``tau_err_formal``
        the formal one [s] (the mean's formal error is that of the
        formal-weighted mean), and the ``mean`` rows recomputed.  The noise
        table is in ``attrs["mode_noise"]`` (a list of dicts).
    """
    noise = mode_noise(delays) if noise is None else noise
    out = delays.copy()
    if "tau_err_formal" not in out:
        out["tau_err_formal"] = out["tau_err"]
    by_mode = noise.set_index("mode")
    rows = out["mode"] != "mean"
    scale = out.loc[rows, "mode"].map(by_mode["white_scale"]).fillna(1.0).to_numpy()
    excess = out.loc[rows, "mode"].map(by_mode["excess"]).fillna(0.0).to_numpy()
    formal = out.loc[rows, "tau_err_formal"].to_numpy(dtype=float)
    out.loc[rows, "tau_err"] = np.sqrt((scale * formal) ** 2 + excess**2)
    out = recompute_mean_delays(out)
    out.attrs["mode_noise"] = noise.to_dict("records")
    return out


def deviations_of(delays: pd.DataFrame) -> dict:
    """Each mode's deviation from the signal common to the other modes, computed once.

    ``d_j`` of :func:`mode_noise` with the table's own errors (the effective
    ones after :func:`apply_noise_model`); :func:`null_delays` and
    :func:`mode_deviations` take it as ``deviations`` so that a caller
    needing both does the work once.

    Returns
    -------
    dict
        ``names``, ``time`` [d], ``errors`` [s] and ``usable`` (segments x
        modes), ``rows`` (per-mode fit records, with ``shared_var`` [s^2]) and
        ``deviations`` [s] (segments x modes, NaN where not measured); an
        empty dict with fewer than two modes or six segments.
    """
    names, t, x, y_all, e_all, ok_all = _matrices(delays)
    if len(names) < 2 or t.size < 6:
        return {}
    rows, dev = _one_pass(names, x, y_all, e_all, ok_all, np.where(ok_all, e_all, 1.0))
    out = {"names": names, "time": t, "errors": e_all, "usable": ok_all, "rows": rows, "deviations": dev,
           "responses": None}
    # the rank-one fit weighs each mode by its actual scatter about the others (the table's errors
    # may be formal ones, several times off): the plain deviations' variance beyond the carried part
    own = np.nanmean(np.where(ok_all, e_all, np.nan) ** 2, axis=0)
    carried = np.array([r.get("shared_var", 0.0) for r in rows])
    actual = np.nanmean(dev**2, axis=0) - carried
    factor = np.sqrt(np.clip(np.divide(actual, own, out=np.ones_like(own), where=own > 0), 0.1, 1e3))
    factor = np.where(np.isfinite(factor), factor, 1.0)
    fit = rank_one_responses(x, y_all, e_all, ok_all, scatter=e_all * factor[None, :],
                             groups=tied_sign_groups(delays, names))
    if fit is not None:
        # A common signal seen by several modes with unequal responses (a real orbit measured
        # unequally, the companion's modes of a PB2 in antiphase): every mode's deviation from the
        # others' estimate of it, scaled by its own jointly fitted response, so that nothing of the
        # signal is left in any deviation (subtracting the others' mean leaves (r_j - <r>) s).
        out["deviations"], shared = fit.pop("deviations"), fit.pop("shared_var")
        out["rows"] = [{**row, "shared_var": float(v)} if np.isfinite(v) else row for row, v in zip(rows, shared)]
        out["responses"] = fit
    return out


#: Modes whose response to the common signal must be significant (|z| of the regression on the
#: other modes' estimate) before the rank-one deviations replace the plain ones.
_RANK_ONE_MIN_MODES = 2
_RANK_ONE_MIN_Z = 5.0
_ALS_ITERATIONS = 40


def _detrended(x, y_all, e_all, ok_all):
    """Each mode's delays without its weighted offset and gradient (0 where not usable)."""
    out = np.zeros_like(y_all)
    for j in range(y_all.shape[1]):
        ok = ok_all[:, j]
        if ok.sum() >= 3:
            design = np.column_stack([np.ones(ok.sum()), x[ok]]) / e_all[ok, j][:, None]
            coef = np.linalg.lstsq(design, y_all[ok, j] / e_all[ok, j], rcond=None)[0]
            out[ok, j] = y_all[ok, j] - design @ coef * e_all[ok, j]
    return out


def _leave_one_out(y, w, r, j, var_y=None, groups=None):
    """The signal estimated from every mode but ``j`` with responses ``r`` [s], and its variance [s^2] per segment.

    The variance is that of weights ``w`` being inverse variances, or, with
    ``var_y`` (the delays' variances under another error model), under that one.
    With ``groups`` (:func:`tied_sign_groups`), the modes of ``j``'s group are
    left out too (where any other mode remains): a partner that beats with
    ``j`` carries the beat in antiphase.
    """
    keep = np.arange(r.size) != j
    if groups is not None and np.any(groups != groups[j]):
        keep = groups != groups[j]
    den = (w[:, keep] * r[keep] ** 2).sum(axis=1)
    num = (w[:, keep] * r[keep] * y[:, keep]).sum(axis=1)
    ok = den > 0
    s = np.divide(num, den, out=np.zeros_like(num), where=ok)
    spread = den if var_y is None else ((w[:, keep] * r[keep]) ** 2 * var_y[:, keep]).sum(axis=1)
    var = np.divide(spread, den**2, out=np.full_like(den, np.inf), where=ok)
    return s, var, ok


def rank_one_responses(x, y_all, e_all, ok_all, scatter=None, groups=None):
    """Every mode's response to one common signal, fitted jointly: ``tau_j(t) = r_j s(t) + noise``.

    A weighted rank-one fit (alternating least squares, signs free, so that
    the companion's modes of a PB2 get ``r < 0``), started from the leading
    singular vector of the whitened delays and refined with leave-one-out
    regressions: mode ``j``'s response is its regression on the signal the
    *other* modes give (``s_{-j}``, with their responses), corrected for the
    dilution by ``s_{-j}``'s own noise, so that a mode's own noise does not
    make its response.  Each mode's deviation is then ``tau_j - r_j s_{-j}``
    (offset and gradient removed), which holds no part of the signal when
    the responses are right, whatever they are.

    The fit is used only where the common signal is real: at least
    ``_RANK_ONE_MIN_MODES`` modes must follow the other modes' estimate at
    ``|z| >= _RANK_ONE_MIN_Z`` (one mode's own wander never passes: the
    others' estimate does not contain it).

    Parameters
    ----------
    x : numpy.ndarray
        Scaled segment times (-0.5..0.5).
    y_all, e_all : numpy.ndarray
        Delays and errors [s], segments x modes.
    ok_all : numpy.ndarray
        Usable entries (bool).
    scatter : numpy.ndarray, optional
        The delays' actual noise [s] (segments x modes) that weighs the fit
        and corrects its dilution (default ``e_all``); ``shared_var`` is
        given in the noise of ``e_all``, the errors the deviations are used with.
    groups : numpy.ndarray, optional
        :func:`tied_sign_groups` of the modes: the modes of a group beat with
        each other and are left out of each other's estimate of the signal.

    Returns
    -------
    dict or None
        ``r`` (responses, in units of their weighted rms, signed so that the
        weighted mean's is positive), ``z`` (each mode's
        leave-one-out significance), ``deviations`` [s] (segments x modes,
        NaN where not measured) and ``shared_var`` [s^2] (the mean variance
        that ``r_j s_{-j}`` carries into each deviation); None with fewer
        than three modes or no common signal.
    """
    n_modes = y_all.shape[1]
    if n_modes < 3:
        return None
    scatter = e_all if scatter is None else scatter
    w = np.where(ok_all, 1.0 / np.where(ok_all, scatter, 1.0) ** 2, 0.0)
    var_table = np.where(ok_all, e_all, 0.0) ** 2
    y = _detrended(x, y_all, np.where(ok_all, scatter, 1.0), ok_all)
    white = y * np.sqrt(w)
    vt = np.linalg.svd(white, full_matrices=False)[2]
    r = np.where(np.abs(vt[0]) > 0, np.sign(vt[0]), 1.0)
    for _ in range(_ALS_ITERATIONS):
        den = (w * r**2).sum(axis=1)
        s = np.divide((w * r * y).sum(axis=1), den, out=np.zeros(den.size), where=den > 0)
        ss = (w * s[:, None] ** 2).sum(axis=0)
        r = np.divide((w * s[:, None] * y).sum(axis=0), ss, out=np.zeros(n_modes), where=ss > 0)
        scale = np.sqrt(np.mean(r**2))
        if not scale > 0:
            return None
        r = r / scale
    z = np.zeros(n_modes)
    for _ in range(3):
        for j in range(n_modes):
            s_j, var_j, ok = _leave_one_out(y, w, r, j, groups=groups)
            ok = ok & ok_all[:, j]
            if ok.sum() < 6:
                continue
            wj = w[ok, j]
            sxx = np.sum(wj * s_j[ok] ** 2)
            sxy = np.sum(wj * s_j[ok] * y[ok, j])
            z[j] = sxy / np.sqrt(sxx) if sxx > 0 else 0.0
            # errors in the regressor dilute the slope towards 0: take the noise's share out
            signal = sxx - np.sum(wj * var_j[ok])
            if signal > 0.25 * sxx:
                r[j] = sxy / signal
    if np.sum(np.abs(z) >= _RANK_ONE_MIN_Z) < _RANK_ONE_MIN_MODES:
        return None
    deviations = np.full_like(y_all, np.nan)
    shared = np.full(n_modes, np.nan)
    for j in range(n_modes):
        s_j, var_j, ok = _leave_one_out(y, w, r, j, var_table, groups)
        good = ok & ok_all[:, j]
        if good.sum() < 6:
            continue
        d = y[good, j] - r[j] * s_j[good]
        e = e_all[good, j]
        design = np.column_stack([np.ones(good.sum()), x[good]])
        coef = np.linalg.lstsq(design / e[:, None], d / e, rcond=None)[0]
        deviations[good, j] = d - design @ coef
        shared[j] = float(np.mean(r[j] ** 2 * var_j[good]))
    # responses in units of their weighted rms, signed like the weighted mean's (the modes of the
    # star that carries the mean's weight at +1; a PB2's mean can nearly cancel)
    wm = w.sum(axis=0)
    norm = np.sqrt(np.sum(wm * r**2) / np.sum(wm)) * (1.0 if np.sum(wm * r) >= 0 else -1.0)
    norm = norm if abs(norm) > 0 else 1.0
    return {"r": r / norm, "z": z, "deviations": deviations, "shared_var": shared}


def null_delays(delays: pd.DataFrame, n_draws: int = 16, seed: int = 0, deviations: dict | None = None):
    """Orbit-free stand-ins for the weighted-mean delays: the star's own noise, red parts included.

    Each mode's deviation from the signal common to the other modes
    (``d_j`` of :func:`mode_noise`, where an orbit cancels) is combined with
    the weights of the mean and a random sign per mode and draw,
    ``sum_j w_j eps_j d_j``.  For noise independent between modes (white
    scatter, each mode's own wander, a beat in one mode) these curves have
    the noise spectrum of the weighted mean itself, at every frequency, but
    no orbit: the detection measures the mean's peaks against them
    (:class:`phasemod.detection.search.DelaySearch` ``noise_curves``).

    Parameters
    ----------
    delays : pandas.DataFrame
        Time-delay table whose ``tau_err`` are the errors the mean was formed
        with (the effective ones after :func:`apply_noise_model`).
    n_draws : int
        Sign patterns (curves) returned.
    seed : int
        Seed of the signs (the curves are a deterministic function of the table).
    deviations : dict, optional
        :func:`deviations_of` of ``delays``, if already computed.

    Returns
    -------
    time : numpy.ndarray
        Segment times [d] (those with at least one mode).
    curves : numpy.ndarray
        Shape (len(time), n_draws) [s]; None when fewer than two modes.
    """
    dev = deviations_of(delays) if deviations is None else deviations
    if not dev:
        return _matrices(delays)[1], None
    names, e_all, ok_all, rows = dev["names"], dev["errors"], dev["usable"], dev["rows"]
    d = dev["deviations"]
    w = np.where(ok_all & np.isfinite(d), 1.0 / np.where(ok_all, e_all, 1.0) ** 2, 0.0)
    wsum = w.sum(axis=1, keepdims=True)
    w = np.divide(w, wsum, out=np.zeros_like(w), where=wsum > 0)
    # d_j also carries the other modes' noise through the fitted shapes (shared_var per point):
    # shrink each deviation so that its white part is the mode's own, as in the mean.
    shared = np.array([r.get("shared_var", 0.0) for r in rows])
    own = np.nanmean(np.where(ok_all, e_all, np.nan) ** 2, axis=0)
    shrink = np.sqrt(own / (own + shared))
    # Two used modes that beat with each other move in antiphase and cancel in the weighted mean:
    # they share one sign, so that they cancel in the curves too.  With the rank-one deviations
    # they share the estimate of the signal (their group is left out of it), so the group is
    # shrunk as one: its own noise against the shared estimate's, carried with sum_j w_j r_j.
    group = tied_sign_groups(delays, names)
    fit = dev.get("responses")
    for g in np.unique(group):
        members = group == g
        if fit is None or members.sum() < 2:
            continue
        r, wbar = fit["r"][members], w[:, members].mean(axis=0)
        var_s = np.nanmean(np.divide(shared[members], r**2, out=np.full(r.size, np.nan), where=r != 0))
        own_g = np.sum(wbar**2 * own[members])
        carried = np.sum(wbar * r) ** 2 * var_s
        if np.isfinite(carried) and own_g > 0:
            shrink[members] = np.sqrt(own_g / (own_g + carried))
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=(len(names), n_draws))[group]
    curves = np.nan_to_num(w * d * shrink[None, :]) @ signs
    return dev["time"], curves


def _segment_length(delays: pd.DataFrame) -> float:
    """Segment length [d] of a delay table: its attribute, else the median segment or spacing."""
    if delays.attrs.get("segment_length"):
        return float(delays.attrs["segment_length"])
    if {"segment_start", "segment_end"} <= set(delays.columns):
        return float(np.nanmedian(delays["segment_end"] - delays["segment_start"]))
    t = np.unique(delays["time"].to_numpy(dtype=float))
    return float(np.median(np.diff(t))) if t.size > 1 else np.inf


def tied_sign_groups(delays: pd.DataFrame, names=None) -> np.ndarray:
    """Group index per mode: modes close enough in frequency to beat with each other share a group.

    Two used modes ``delta`` apart beat: each one's phase swings at
    ``delta`` because of the other, in antiphase, and with the weights of
    the mean (inverse variance, ~ amplitude squared) the two swings cancel in
    the weighted mean.  A beat the segments can follow is slower than their
    Nyquist frequency, ``delta < 1 / (2 segment length)``.

    Parameters
    ----------
    delays : pandas.DataFrame
        Time-delay table with a ``frequency`` column [c/d] (without one, every mode is its own group).
    names : list, optional
        Mode labels in the order wanted (default: the sorted labels).

    Returns
    -------
    numpy.ndarray
        Integer group per mode (the index of the group's first mode).
    """
    modes = delays[delays["mode"] != "mean"]
    names = sorted(set(modes["mode"])) if names is None else list(names)
    group = np.arange(len(names))
    if "frequency" not in modes or len(names) < 2:
        return group
    freq = modes.groupby("mode")["frequency"].first().reindex(names).to_numpy(dtype=float)
    limit = 0.5 / _segment_length(delays)
    for j in range(len(names)):
        for k in range(j):
            if np.isfinite(freq[j]) and np.isfinite(freq[k]) and abs(freq[j] - freq[k]) < limit:
                group[group == group[j]] = group[k]
    return group


def mode_deviations(delays: pd.DataFrame, deviations: dict | None = None) -> list:
    """Each mode's deviation from the signal common to the other modes, as per-mode curves.

    ``d_j`` of :func:`mode_noise` (an orbit cancels in it, in phase or in
    antiphase), with the table's errors: what is left of a mode's delays
    that the other modes do not share (its wander, a beat, leakage).

    Parameters
    ----------
    delays : pandas.DataFrame
        Time-delay table (effective errors in ``tau_err``).
    deviations : dict, optional
        :func:`deviations_of` of ``delays``, if already computed.

    Returns
    -------
    list of (time, deviation, tau_err)
        One tuple of arrays ([d], [s], [s]) per mode, where measured; empty with fewer than two modes.
    """
    dev = deviations_of(delays) if deviations is None else deviations
    if not dev:
        return []
    t, d, e_all, ok_all = dev["time"], dev["deviations"], dev["errors"], dev["usable"]
    curves = []
    for j in range(len(dev["names"])):
        good = ok_all[:, j] & np.isfinite(d[:, j])
        curves.append((t[good], d[good, j], e_all[good, j]))
    return curves
