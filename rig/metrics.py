"""Tracking and quality metrics from recorded arrays.

Sign convention: the error is e = reference - actual (in both axes).  Papers 000
(Tables 6-7) and 001 report signed mean errors; with this convention a robot that lags
behind a reference moving in +x has a positive mean x error.  (The papers do not state
their convention; PD's negative entries in Tables 6-7 say only that its actual position
overshoots the reference in the paper's runs.)

Every metric is finite: if an input holds NaN or Inf (a diverged run), the metrics are
computed over the samples before the first non-finite one, and the result says so
("truncated": True, "n_samples").  Where a metric is undefined (no samples left, or the
ATE denominator |mean(reference)| is zero) its value is None, never NaN.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["tracking_metrics", "quality_metrics", "overall_quality", "average_tracking_error_pct"]


def _finite_prefix(*arrays: np.ndarray) -> int:
    """Length of the longest prefix on which every array is finite."""
    n = min(len(a) for a in arrays)
    ok = np.ones(n, dtype=bool)
    for a in arrays:
        ok &= np.isfinite(a[:n])
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else n


def _as_1d(name: str, a) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name}: must be a 1-D array, got shape {arr.shape}")
    return arr


def average_tracking_error_pct(reference: Sequence[float], actual: Sequence[float]) -> float | None:
    """Thesis (001 section 4.10.1, Table 5.5) ATE% of one axis over given samples:

    ATE% = |mean(actual) - mean(reference)| / |mean(reference)| * 100

    e.g. Table 5.1 (PD, x): (3.981716 - 3.965024) / 3.965024 * 100 = 0.42098 %.
    None if there are no samples or mean(reference) is 0.
    """
    ref = np.asarray(reference, dtype=float)
    act = np.asarray(actual, dtype=float)
    if ref.size == 0 or ref.size != act.size:
        return None
    mr = float(np.mean(ref))
    if mr == 0.0 or not math.isfinite(mr):
        return None
    val = abs(float(np.mean(act)) - mr) / abs(mr) * 100.0
    return val if math.isfinite(val) else None


def _ate_indices(t: np.ndarray, window: tuple[float, float], period: float | None) -> np.ndarray:
    """Indices of the ATE samples: all samples in the window (period None), or the
    samples nearest t_a, t_a + period, ..., <= t_b (inclusive), as the thesis tables
    read the values at whole seconds.  Targets outside the recorded (finite) span by more
    than half a sample step are skipped; a sample is used at most once."""
    ta, tb = window
    if t.size == 0:
        return np.zeros(0, dtype=int)
    if period is None:
        return np.flatnonzero((t >= ta) & (t <= tb))
    n_targets = int(math.floor((tb - ta) / period + 1e-9)) + 1
    targets = ta + period * np.arange(max(n_targets, 0))
    half = 0.5 * float(np.median(np.diff(t))) if t.size > 1 else 0.0
    targets = targets[(targets >= t[0] - half - 1e-12) & (targets <= t[-1] + half + 1e-12)]
    if targets.size == 0:
        return np.zeros(0, dtype=int)
    idx = np.clip(np.searchsorted(t, targets), 1, max(t.size - 1, 1))
    if t.size == 1:
        return np.zeros(1, dtype=int)
    left = idx - 1
    choose_left = np.abs(targets - t[left]) <= np.abs(t[idx] - targets)
    idx = np.where(choose_left, left, idx)
    return np.unique(idx)


def tracking_metrics(t, x_ref, y_ref, x, y, window: tuple[float, float] | None = None,
                     ate_sample_period: float | None = 1.0,
                     window_y: tuple[float, float] | None = None) -> dict:
    """Tracking metrics of a run (positions in m, reported lengths in mm).

    Error e = reference - actual (module docstring).  Over the samples with
    t_a <= t <= t_b of ``window`` (default: the whole run):

    * mean_x_mm, mean_y_mm: signed means of e_x, e_y (papers 000 Tables 6-7);
    * mean_abs_mm: mean of the Euclidean position error |e|;
    * max_mm: its maximum; rms_mm: sqrt(mean(e_x^2 + e_y^2)).

    The thesis average tracking error (001, Table 5.5):
    ATE% = |mean(actual) - mean(reference)| / |mean(reference)| * 100 per axis, with
    "ate_pct" = (ate_x_pct + ate_y_pct) / 2.  Its means are taken over the samples
    nearest t_a, t_a + ate_sample_period, ... <= t_b (inclusive), like the tables' values
    at whole seconds (Table 5.1: x at 7, 8, 9, 10 s); ``ate_sample_period=None`` uses
    every sample in the window.  The thesis uses different windows for x and y
    (Table 5.1 x 7-10 s, Table 5.3 y 46-50 s): ``window_y`` overrides ``window`` for
    ate_y_pct only.

    Also "n_samples" (samples used by the mean/max/rms metrics), "n_ate_x", "n_ate_y"
    and "truncated" (True if the run held NaN/Inf: everything is computed from the
    samples before the first non-finite one).  Undefined values are None.
    """
    arrays = [_as_1d(n, a) for n, a in
              (("t", t), ("x_ref", x_ref), ("y_ref", y_ref), ("x", x), ("y", y))]
    n_in = arrays[0].size
    if any(a.size != n_in for a in arrays):
        raise ValueError(f"arrays differ in length: {[a.size for a in arrays]}")
    if ate_sample_period is not None and not (ate_sample_period > 0 and math.isfinite(ate_sample_period)):
        raise ValueError(f"ate_sample_period: bad value {ate_sample_period!r}: must be > 0 or None")
    for name, w in (("window", window), ("window_y", window_y)):
        if w is not None and (len(w) != 2 or not all(math.isfinite(v) for v in w) or w[1] < w[0]):
            raise ValueError(f"{name}: bad value {w!r}: must be (t_a, t_b) with t_a <= t_b")
    k = _finite_prefix(*arrays)
    tt, xr, yr, xa, ya = (a[:k] for a in arrays)
    out: dict = {"truncated": k < n_in}

    if window is None:
        win = (float(tt[0]), float(tt[-1])) if k else (0.0, 0.0)
    else:
        win = (float(window[0]), float(window[1]))
    win_y = win if window_y is None else (float(window_y[0]), float(window_y[1]))

    sel = (tt >= win[0]) & (tt <= win[1])
    ex = (xr[sel] - xa[sel]) * 1000.0
    ey = (yr[sel] - ya[sel]) * 1000.0
    out["n_samples"] = int(ex.size)
    if ex.size:
        dist = np.hypot(ex, ey)
        out["mean_x_mm"] = float(np.mean(ex))
        out["mean_y_mm"] = float(np.mean(ey))
        out["mean_abs_mm"] = float(np.mean(dist))
        out["max_mm"] = float(np.max(dist))
        out["rms_mm"] = float(np.sqrt(np.mean(ex * ex + ey * ey)))
    else:
        for key in ("mean_x_mm", "mean_y_mm", "mean_abs_mm", "max_mm", "rms_mm"):
            out[key] = None
    for key in ("mean_x_mm", "mean_y_mm", "mean_abs_mm", "max_mm", "rms_mm"):
        if out[key] is not None and not math.isfinite(out[key]):  # overflow guard
            out[key] = None

    ix = _ate_indices(tt, win, ate_sample_period)
    iy = _ate_indices(tt, win_y, ate_sample_period)
    out["n_ate_x"] = int(ix.size)
    out["n_ate_y"] = int(iy.size)
    out["ate_x_pct"] = average_tracking_error_pct(xr[ix], xa[ix])
    out["ate_y_pct"] = average_tracking_error_pct(yr[iy], ya[iy])
    if out["ate_x_pct"] is None or out["ate_y_pct"] is None:
        out["ate_pct"] = None
    else:
        out["ate_pct"] = 0.5 * (out["ate_x_pct"] + out["ate_y_pct"])
    return out


def quality_metrics(t, e, scaled_by_dt: bool = True) -> dict:
    """Error integrals of the pendulum paper (004, Eq. 18-19).

    The paper's sums over the N samples are SAE = sum |e|, SSE = sum e^2,
    STAE = sum t |e|, STSE = sum t e^2 (``scaled_by_dt=False``, to compare with its
    Table V at its 100 Hz).  By default each term is weighted by its sample step
    dt_i = t_{i+1} - t_i (the last sample reuses the previous step), so the values are
    rectangle-rule integrals (int |e| dt, ...) independent of the sampling rate; for
    uniform sampling they are dt times the paper's sums.  Fewer than 2 samples: dt = 0.

    Also "n_samples" and "truncated" (NaN/Inf in t or e: computed up to the first
    non-finite sample).  A sum that overflows float (squares of huge finite errors)
    is None.
    """
    tt = _as_1d("t", t)
    ee = _as_1d("e", e)
    if tt.size != ee.size:
        raise ValueError(f"t and e differ in length: {tt.size} != {ee.size}")
    n_in = tt.size
    k = _finite_prefix(tt, ee)
    tt, ee = tt[:k], ee[:k]
    if scaled_by_dt:
        if k >= 2:
            dt = np.diff(tt)
            w = np.append(dt, dt[-1])
        else:
            w = np.zeros(k)
    else:
        w = np.ones(k)
    ae = np.abs(ee)
    se = ee * ee
    out = {
        "SAE": float(np.sum(ae * w)),
        "SSE": float(np.sum(se * w)),
        "STAE": float(np.sum(tt * ae * w)),
        "STSE": float(np.sum(tt * se * w)),
    }
    for key, v in out.items():
        if not math.isfinite(v):  # overflow of squares of huge finite errors
            out[key] = None
    out["n_samples"] = int(k)
    out["truncated"] = k < n_in
    return out


def overall_quality(per_error: Sequence[dict]) -> dict:
    """Eq. 20 (004): log10 of the product over the errors (e_v, e_sigma, ...) of each
    quality number, e.g. SAE_overall = log10(prod SAE(e)).  Computed as a sum of log10s;
    None where some factor is <= 0 (log undefined)."""
    out: dict = {}
    for key in ("SAE", "SSE", "STAE", "STSE"):
        vals = [float(d[key]) for d in per_error]
        out[key] = (float(sum(math.log10(v) for v in vals))
                    if vals and all(v > 0.0 for v in vals) else None)
    return out
