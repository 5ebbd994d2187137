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

``TrackingAccumulator`` gives the same metrics from samples fed one at a time (the
real-time loop), in constant memory.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

__all__ = [
    "tracking_metrics",
    "quality_metrics",
    "overall_quality",
    "average_tracking_error_pct",
    "TrackingAccumulator",
    "METRIC_NAMES",
]

#: the numbers a run's metrics hold (``TrackingAccumulator.result``), as ``[[acceptance]]``
#: names them: a quality figure by its path, ``quality.x.SAE``
TRACKING_NAMES = (
    "n_samples",
    "mean_x_mm",
    "mean_y_mm",
    "mean_abs_mm",
    "max_mm",
    "rms_mm",
    "n_ate_x",
    "n_ate_y",
    "ate_x_pct",
    "ate_y_pct",
    "ate_pct",
)
QUALITY_NAMES = ("SAE", "SSE", "STAE", "STSE", "n_samples")
METRIC_NAMES = TRACKING_NAMES + tuple(f"quality.{ax}.{q}" for ax in ("x", "y") for q in QUALITY_NAMES)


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


def tracking_metrics(
    t,
    x_ref,
    y_ref,
    x,
    y,
    window: tuple[float, float] | None = None,
    ate_sample_period: float | None = 1.0,
    window_y: tuple[float, float] | None = None,
) -> dict:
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
    arrays = [_as_1d(n, a) for n, a in (("t", t), ("x_ref", x_ref), ("y_ref", y_ref), ("x", x), ("y", y))]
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
        out[key] = float(sum(math.log10(v) for v in vals)) if vals and all(v > 0.0 for v in vals) else None
    return out


# --- streaming: the same metrics, one sample at a time ------------------------------------
# A sample is the tuple (t, x_ref, y_ref, x, y, e_x, e_y), e = reference - actual (in m).

_BLOCK_MASK = 63  #: running sums are added plainly in blocks of 64 terms, then compensated
_ZERO4 = (0.0, 0.0, 0.0, 0.0)
_ZERO8 = _ZERO4 + _ZERO4
#: max_mm: samples whose math.hypot lies within this many ulps of the running maximum are
#: kept as candidates, at most _MAX_CANDIDATES distinct error vectors (TrackingAccumulator)
_MAX_BAND_ULPS = 8
_MAX_CANDIDATES = 32


class _Sums:
    """Compensated totals of a few float series (TwoSum: the rounding error of every
    addition is kept in ``lo``, so ``hi + lo`` is the sum of the added terms with an
    error of about one rounding, whatever their number)."""

    __slots__ = ("hi", "lo")

    def __init__(self, k: int) -> None:
        self.hi = [0.0] * k
        self.lo = [0.0] * k

    @staticmethod
    def _add(hi: list, lo: list, terms) -> None:
        for i, x in enumerate(terms):
            h = hi[i]
            s = h + x
            b = s - h
            lo[i] += (h - (s - b)) + (x - b)
            hi[i] = s

    def add(self, terms) -> None:
        """Add terms[i] to series i."""
        self._add(self.hi, self.lo, terms)

    def totals(self, *more) -> list[float]:
        """The sums after adding each tuple of ``more`` (to copies: the totals stay).
        NaN if a sum overflowed."""
        hi, lo = self.hi[:], self.lo[:]
        for terms in more:
            self._add(hi, lo, terms)
        return [h + l for h, l in zip(hi, lo)]


def _finite_or_none(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _ate_pct_of_sums(n: int, sum_ref: float, sum_act: float) -> float | None:
    """``average_tracking_error_pct`` of n samples given their sums."""
    if n == 0:
        return None
    mr = sum_ref / n
    if mr == 0.0 or not math.isfinite(mr):
        return None
    return _finite_or_none(abs(sum_act / n - mr) / abs(mr) * 100.0)


class _AteAll:
    """ATE samples for ``ate_sample_period=None``: every sample with t_a <= t <= t_b
    (window None: every sample).  Sums (x_ref, y_ref, x, y) over them.  The same
    interface as ``_AteTargets``, whose extra arguments it does not need."""

    __slots__ = ("tb", "n", "part", "sums", "next_event")

    def __init__(self, window: tuple[float, float] | None) -> None:
        ta, self.tb = window if window is not None else (-math.inf, math.inf)
        self.n = 0
        self.part = _ZERO4
        self.sums = _Sums(4)
        self.next_event = ta  #: TrackingAccumulator calls on_sample once t >= next_event

    def start(self, sample: tuple) -> None:
        if sample[0] >= self.next_event:
            self.on_sample(0, sample, None)

    def on_sample(self, i: int, sample: tuple, prev: tuple | None) -> None:
        t, xr, yr, xa, ya, _, _ = sample
        if t > self.tb:
            self.next_event = math.inf
            return
        a, b, c, d = self.part
        self.part = (a + xr, b + yr, c + xa, d + ya)
        self.n += 1
        if not self.n & _BLOCK_MASK:
            self.sums.add(self.part)
            self.part = _ZERO4

    def result(self, n: int, prev: tuple | None, last: tuple | None) -> tuple[int, list[float]]:
        """(number of ATE samples, [sum x_ref, sum y_ref, sum x, sum y])."""
        return self.n, self.sums.totals(self.part)


class _AteTargets:
    """ATE samples for a period P: the sample nearest each target t_a + j P <= t_b
    (j = 0, 1, ...), ties to the earlier sample, each sample counted once, targets
    farther than half a sample step outside the recorded span skipped; as
    ``_ate_indices``.  Sums (x_ref, y_ref, x, y) over them.

    A target is resolved when the first sample at or after it arrives: it is then
    bracketed by that sample and the previous one.  The targets at or before the first
    sample all fall on it, and those after the last sample on the last one; whether
    they count depends on the half step and the end of the run, so ``result`` decides.

    ``window=None`` is (first t, last t): t_a is known at the first sample, t_b only at
    the end, and so is the number of targets, floor((t_b - t_a) / P + 1e-9) + 1.  A
    target before the last sample is counted once that formula, evaluated at the
    latest t, includes it; until then (a rounding case, only near t_b's 1e-9 slack
    when t_a is large against P) it waits in ``deferred``.

    The half step is half the last sample step where ``_ate_indices`` takes half the
    median step: the two are equal for uniform sampling, which the control loop gives.
    """

    __slots__ = (
        "ta",
        "tb",
        "period",
        "last_j",
        "j",
        "low",
        "first",
        "n",
        "sums",
        "last_idx",
        "has0",
        "deferred",
        "next_event",
    )

    def __init__(self, window: tuple[float, float] | None, period: float) -> None:
        self.period = period
        if window is None:
            self.ta = self.tb = self.last_j = None
        else:
            self.ta, self.tb = window
            self.last_j = math.floor((self.tb - self.ta) / period + 1e-9)
        self.j = 0  #: first target not yet resolved
        self.low: float | None = None  #: last target at or before the first sample
        self.first: tuple | None = None
        self.n = 0
        self.sums = _Sums(4)
        self.last_idx = -1
        self.has0 = False
        self.deferred: deque = deque()
        self.next_event = -math.inf

    def _target(self, j: int) -> float:
        return self.ta + self.period * j

    def _last_j_at(self, t_last: float) -> int:
        """Index of the last target if the run ended at t_last."""
        if self.tb is not None:
            return self.last_j
        return math.floor((t_last - self.ta) / self.period + 1e-9)

    def _set_next(self) -> None:
        if self.deferred:
            self.next_event = -math.inf
        elif self.tb is not None and self.j > self.last_j:
            self.next_event = math.inf
        else:
            self.next_event = self._target(self.j)

    def _commit(self, idx: int, sample: tuple) -> None:
        # resolved targets come in time order, so a repeated sample is the last one
        if idx != self.last_idx:
            self.last_idx = idx
            self.has0 = self.has0 or idx == 0
            self.n += 1
            self.sums.add(sample[1:5])

    def start(self, sample: tuple) -> None:
        t0 = sample[0]
        self.first = sample
        if self.tb is None:
            self.ta = self.low = t0
            self.j = 1
        else:
            last = self.last_j
            j = min(max(math.floor((t0 - self.ta) / self.period), -1), last)
            while j < last and self._target(j + 1) <= t0:
                j += 1
            while j >= 0 and self._target(j) > t0:
                j -= 1
            self.low = self._target(j) if j >= 0 else None
            self.j = j + 1
        self._set_next()

    def on_sample(self, i: int, sample: tuple, prev: tuple) -> None:
        t, tp = sample[0], prev[0]
        j_end = self._last_j_at(t)
        j, tau = self.j, self._target(self.j)
        while tau <= t and (self.tb is None or j <= self.last_j):
            idx, chosen = (i - 1, prev) if abs(tau - tp) <= abs(t - tau) else (i, sample)
            if self.deferred or j > j_end:
                self.deferred.append((j, idx, chosen))
            else:
                self._commit(idx, chosen)
            j += 1
            tau = self._target(j)
        self.j = j
        while self.deferred and self.deferred[0][0] <= j_end:
            _, idx, chosen = self.deferred.popleft()
            self._commit(idx, chosen)
        self._set_next()

    def result(self, n: int, prev: tuple | None, last: tuple | None) -> tuple[int, list[float]]:
        """(number of ATE samples, [sum x_ref, sum y_ref, sum x, sum y]) of the run so
        far: n samples, the last two being prev and last."""
        if n == 0:
            return 0, [0.0] * 4
        t0, tl = self.first[0], last[0]
        half = 0.5 * (tl - prev[0]) if n > 1 else 0.0
        used = {self.last_idx, 0} if self.has0 else {self.last_idx}
        extra: dict[int, tuple] = {}
        if self.low is not None and self.low >= t0 - half - 1e-12 and 0 not in used:
            extra[0] = self.first
        # targets deferred at the last sample are past the run's last target, and so is j
        tau = self._target(self.j)
        if self.j <= self._last_j_at(tl) and tau <= tl + half + 1e-12:
            if n == 1:
                idx, s = 0, last
            elif abs(tau - prev[0]) <= abs(tl - tau):
                idx, s = n - 2, prev
            else:
                idx, s = n - 1, last
            if idx not in used:
                extra[idx] = s
        return self.n + len(extra), self.sums.totals(*(s[1:5] for s in extra.values()))


class TrackingAccumulator:
    """``tracking_metrics`` and ``quality_metrics`` of a run fed one sample at a time,
    in O(1) memory, for a control loop that may run for hours.

    ``add(t, x_ref, y_ref, x, y)`` once a period (plain floats, t non-decreasing);
    ``result()`` at any time returns, for the samples added so far, what
    ``tracking_metrics(t, x_ref, y_ref, x, y, window, ate_sample_period, window_y)``
    returns, plus "quality": {"x": quality_metrics(t, x_ref - x), "y":
    quality_metrics(t, y_ref - y)}: the same keys and None rules; "truncated",
    "n_samples", the ATE counts and max_mm exactly; the means, rms, ATE and integrals
    to a relative 1e-12 (they are sums in another order).  ``result`` leaves the state
    alone: ``add`` may go on.

    Finite prefixes: the tracking metrics stop at the first sample with a non-finite
    input, the x (y) integrals at the first with a non-finite t or x_ref - x (y_ref - y),
    as in the array functions.  A stream's result is frozen when it stops; the others
    go on.

    Sums: plain sums of blocks of 64 terms, added to the totals with TwoSum (so the
    error is ~64 ulp of sum |term| at any length; numpy's pairwise sums err by
    ~log2(n) ulp).  A sum that overflows gives None, as in the array functions (the two
    agree whenever the terms share their sign; with mixed signs near the float limit
    the summation order may decide whether a partial sum overflows).

    max_mm: numpy's hypot (the C library's) and math.hypot differ by an ulp now and
    then, so the error vectors within _MAX_BAND_ULPS ulps of the running math.hypot
    maximum are kept (at most _MAX_CANDIDATES distinct ones) and the maximum is
    numpy's hypot over them: numpy's exactly, unless more distinct vectors than that
    lie within a few ulps of the maximum.

    ATE: as ``_ate_indices``, except that half the last sample step replaces half the
    median step (equal for uniform sampling, which the control loop gives); see
    ``_AteTargets``.
    """

    __slots__ = (
        "_ta",
        "_tb",
        "_ate_x",
        "_ate_y",
        "_ate",
        "_next_event",
        "_n_in",
        "_n",
        "_live",
        "_prev",
        "_last",
        "_t_part",
        "_t_sums",
        "_n_sel",
        "_max_d",
        "_band",
        "_cands",
        "_q_part",
        "_q_sums",
        "_track_out",
        "_qx_out",
        "_qy_out",
    )

    def __init__(
        self,
        window: tuple[float, float] | None = None,
        ate_sample_period: float | None = 1.0,
        window_y: tuple[float, float] | None = None,
    ) -> None:
        period = ate_sample_period
        if period is not None and not (period > 0 and math.isfinite(period)):
            raise ValueError(f"ate_sample_period: bad value {period!r}: must be > 0 or None")
        for name, w in (("window", window), ("window_y", window_y)):
            if w is not None and (len(w) != 2 or not all(math.isfinite(v) for v in w) or w[1] < w[0]):
                raise ValueError(f"{name}: bad value {w!r}: must be (t_a, t_b) with t_a <= t_b")
        win = None if window is None else (float(window[0]), float(window[1]))
        win_y = None if window_y is None else (float(window_y[0]), float(window_y[1]))

        def channel(w):
            return _AteAll(w) if period is None else _AteTargets(w, float(period))

        # window None selects every sample of the prefix: t_0 <= t <= t_last
        self._ta, self._tb = win if win is not None else (-math.inf, math.inf)
        self._ate_x = channel(win)
        self._ate_y = self._ate_x if win_y is None else channel(win_y)  # the same samples
        self._ate = (self._ate_x,) if win_y is None else (self._ate_x, self._ate_y)
        self._next_event = -math.inf  #: the earliest t at which an ATE channel has work
        self._n_in = 0  #: samples added
        self._n = 0  #: samples processed: the finite prefix of the streams still live
        self._live = True
        #: the last two samples (t, x_ref, y_ref, x, y, e_x, e_y), e = reference - actual
        self._prev = self._last = (-math.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._t_part = _ZERO4  #: block sums of e_x, e_y, |e|, e_x^2 + e_y^2 (mm), in the window
        self._t_sums = _Sums(4)
        self._n_sel = 0
        self._max_d = self._band = -math.inf
        self._cands: dict[tuple[float, float], float] = {}
        #: block sums of |e| w, e^2 w, t |e| w, t e^2 w for x, then for y
        self._q_part = _ZERO8
        self._q_sums = _Sums(8)
        #: a stopped stream's frozen result (None while it is live)
        self._track_out: dict | None = None
        self._qx_out: dict | None = None
        self._qy_out: dict | None = None

    def add(self, t: float, x_ref: float, y_ref: float, x: float, y: float) -> None:
        """One sample.  t must not decrease (ValueError)."""
        last = self._last
        tp, _, _, _, _, pex, pey = last
        if t < tp and t != -math.inf:  # -inf is a non-finite sample, not a step back
            raise ValueError(f"t decreased: {t!r} after {tp!r}")
        self._n_in += 1
        if not self._live:
            return
        ex = x_ref - x
        ey = y_ref - y
        # t, e_x, e_y finite implies every input finite
        if (t + ex + ey) * 0.0 != 0.0 and not self._end_prefixes(t, x_ref, y_ref, x, y, ex, ey):
            return
        sample = (t, x_ref, y_ref, x, y, ex, ey)
        i = self._n
        if t >= self._next_event:
            self._ate_event(i, sample, last)
        if i:  # the previous sample's integral terms, weighted by the step to this one
            w = t - tp
            ax = abs(pex)
            sx = pex * pex
            ay = abs(pey)
            sy = pey * pey
            q1, q2, q3, q4, q5, q6, q7, q8 = self._q_part
            self._q_part = (
                q1 + ax * w,
                q2 + sx * w,
                q3 + tp * ax * w,
                q4 + tp * sx * w,
                q5 + ay * w,
                q6 + sy * w,
                q7 + tp * ay * w,
                q8 + tp * sy * w,
            )
        if self._ta <= t <= self._tb:
            ex *= 1000.0
            ey *= 1000.0
            d = math.hypot(ex, ey)
            if d >= self._band:
                self._near_max(ex, ey, d)
            a, b, c, q = self._t_part
            self._t_part = (a + ex, b + ey, c + d, q + (ex * ex + ey * ey))
            self._n_sel += 1
        self._prev = last
        self._last = sample
        self._n = i = i + 1
        if not i & _BLOCK_MASK:
            self._t_sums.add(self._t_part)
            self._t_part = _ZERO4
            self._q_sums.add(self._q_part)
            self._q_part = _ZERO8

    def _end_prefixes(self, t, xr, yr, xa, ya, ex, ey) -> bool:
        """A sample with something non-finite (or whose t + e_x + e_y overflowed): freeze
        the result of each stream that it ends.  True if some stream is still live.
        The stopped streams' sums go on receiving terms, unread."""
        fin = math.isfinite
        if self._track_out is None and not (fin(t) and fin(xr) and fin(yr) and fin(xa) and fin(ya)):
            self._track_out = self._tracking_result()
        if self._qx_out is None and not (fin(t) and fin(ex)):
            self._qx_out = self._quality_result(0)
        if self._qy_out is None and not (fin(t) and fin(ey)):
            self._qy_out = self._quality_result(1)
        self._live = self._track_out is None or self._qx_out is None or self._qy_out is None
        return self._live

    def _ate_event(self, i: int, sample: tuple, prev: tuple) -> None:
        t = sample[0]
        nxt = math.inf
        for ch in self._ate:
            if i == 0:
                ch.start(sample)
            elif t >= ch.next_event:
                ch.on_sample(i, sample, prev)
            if ch.next_event < nxt:
                nxt = ch.next_event
        self._next_event = nxt

    def _near_max(self, ex: float, ey: float, d: float) -> None:
        """A max_mm candidate (see the class docstring)."""
        cands = self._cands
        if d > self._max_d:
            self._max_d = d
            self._band = d - _MAX_BAND_ULPS * math.ulp(d) if d < math.inf else d
            for key in [k for k, v in cands.items() if v < self._band]:
                del cands[key]
        cands[(ex, ey)] = d
        if len(cands) > _MAX_CANDIDATES:
            del cands[min(cands, key=cands.__getitem__)]

    def _tracking_result(self) -> dict:
        n = self._n
        out: dict = {"truncated": n < self._n_in, "n_samples": self._n_sel}
        keys = ("mean_x_mm", "mean_y_mm", "mean_abs_mm", "max_mm", "rms_mm")
        if self._n_sel:
            m = self._n_sel
            s_ex, s_ey, s_d, s_sq = self._t_sums.totals(self._t_part)
            ce = np.array(list(self._cands), dtype=float)
            d_max = float(np.max(np.hypot(ce[:, 0], ce[:, 1])))
            vals = (s_ex / m, s_ey / m, s_d / m, d_max, math.sqrt(s_sq / m))
            out.update((k, _finite_or_none(v)) for k, v in zip(keys, vals))
        else:
            out.update((k, None) for k in keys)
        nx, sx = self._ate_x.result(n, self._prev, self._last)
        ny, sy = (nx, sx) if self._ate_y is self._ate_x else self._ate_y.result(n, self._prev, self._last)
        out["n_ate_x"] = nx
        out["n_ate_y"] = ny
        out["ate_x_pct"] = _ate_pct_of_sums(nx, sx[0], sx[2])
        out["ate_y_pct"] = _ate_pct_of_sums(ny, sy[1], sy[3])
        if out["ate_x_pct"] is None or out["ate_y_pct"] is None:
            out["ate_pct"] = None
        else:
            out["ate_pct"] = 0.5 * (out["ate_x_pct"] + out["ate_y_pct"])
        return out

    def _quality_result(self, axis: int) -> dict:
        """quality_metrics of axis 0 (x) or 1 (y): the sums so far plus the last
        sample's terms, weighted by the previous step (0 for a lone sample)."""
        n = self._n
        if n:
            tl, e = self._last[0], self._last[5 + axis]
            w = tl - self._prev[0] if n > 1 else 0.0
            a, s = abs(e), e * e
            last_terms = (0.0,) * (4 * axis) + (a * w, s * w, tl * a * w, tl * s * w)
            totals = self._q_sums.totals(self._q_part, last_terms)[4 * axis : 4 * axis + 4]
        else:
            totals = [0.0] * 4
        out: dict = {k: _finite_or_none(v) for k, v in zip(("SAE", "SSE", "STAE", "STSE"), totals)}
        out["n_samples"] = n
        out["truncated"] = n < self._n_in
        return out

    def result(self) -> dict:
        """The metrics of the samples added so far (see the class docstring)."""
        out = dict(self._track_out) if self._track_out is not None else self._tracking_result()
        out["quality"] = {
            ax: dict(frozen) if frozen is not None else self._quality_result(k)
            for k, (ax, frozen) in enumerate((("x", self._qx_out), ("y", self._qy_out)))
        }
        return out
