"""A kind's tracking (a ``controller.contract.Monitor``): the metrics of
``rig.analysis.metrics`` fed each period, and the bounds beyond which a run has
diverged.

``PlanarTracking`` compares the reference's floor position (x, y) with the tracked
point's, for the WMR and the pendulum (m; metrics in mm); ``JointTracking`` the arm's two
joint angles (q1, q2: rad; metrics in mrad, named so). The tracked point is the
emulator's truth where there is one (``metrics_source`` "truth"), else the controller's
estimate (``diag.pose``, the arm's ``diag.estimate``).

``joint_metrics`` gives ``JointTracking``'s metrics of recorded arrays (``rig report``):
the same accumulation over the same samples; ``joint_rmse_rad`` each joint's RMSE from
them, as the arm's summary gives it.
"""

from __future__ import annotations

import math
from operator import attrgetter

from rig.analysis.metrics import TrackingAccumulator


def tracked_point(sample) -> tuple[float, float]:
    """The point the metrics track: the truth's (x, y), else the controller's estimate."""
    tr = sample.truth
    if tr is not None:
        return tr.x, tr.y
    pose = sample.controller.diag.pose
    return pose[0], pose[1]


class PlanarTracking:
    """Tracking over (x, y): ``max_error`` bounds |reference - truth| and ``max_speed``
    each of the truth's two rates (``w_r``, ``w_l``); past either the run diverged.
    Without a truth the metrics use the estimate (``diag.pose``) and nothing bounds the
    run. A subclass tracks other coordinates by naming them (``AXES``: the reference's
    and the truth's fields, ``RATES``, ``ESTIMATE``: the diagnostics' field, ``UNIT``)."""

    AXES = ("x", "y")
    RATES = ("w_r", "w_l")
    ESTIMATE = "pose"  #: the controller's estimate, its first two values the tracked axes
    UNIT = "mm"  #: the metrics' unit (TrackingAccumulator's figures are in 1e-3 of the axes')

    __slots__ = ("acc", "max_error", "max_speed", "source", "error", "_axes", "_rates")

    def __init__(self, max_error: float = math.inf, max_speed: float = math.inf, window=None) -> None:
        self.acc = TrackingAccumulator(window=window)
        self.max_error, self.max_speed = max_error, max_speed
        self.source: str | None = None  #: "truth" or "estimate", from the first period
        self.error = math.nan  #: this period's |reference - tracked point|
        self._axes, self._rates = attrgetter(*self.AXES), attrgetter(*self.RATES)

    def __call__(self, sample) -> str | None:
        tr = sample.truth
        rx, ry = self._axes(sample.reference)
        if tr is not None:
            x, y = self._axes(tr)
        else:
            est = getattr(sample.controller.diag, self.ESTIMATE)
            x, y = est[0], est[1]
        if self.source is None:
            self.source = "estimate" if tr is None else "truth"
        self.acc.add(sample.t, rx, ry, x, y)
        self.error = e = math.hypot(rx - x, ry - y)
        if tr is not None:
            w1, w2 = self._rates(tr)
            w = self.max_speed
            if not (e <= self.max_error and abs(w1) <= w and abs(w2) <= w):
                return "diverged"
        return None

    def finish(self, result) -> None:
        metrics = self.acc.result()
        if (self.UNIT, self.AXES) != (PlanarTracking.UNIT, PlanarTracking.AXES):
            metrics = _named(metrics, self.UNIT, self.AXES)
        result.metrics = metrics
        result.metrics_source = self.source or "estimate"
        result.extra["metrics_unit"], result.extra["metrics_axes"] = self.UNIT, self.AXES


def _named(metrics: dict, unit: str, axes: tuple[str, str]) -> dict:
    """``TrackingAccumulator``'s result with its unit (mm) and axes (x, y) renamed."""
    out = {}
    for key, v in metrics.items():
        if key == "quality":
            v = {axes[0]: v["x"], axes[1]: v["y"]} if v is not None else None
        key = key.replace("_mm", f"_{unit}").replace("_x", f"_{axes[0]}").replace("_y", f"_{axes[1]}")
        out[key] = v
    return out


class JointTracking(PlanarTracking):
    """Tracking over the arm's two joint angles (``q1``, ``q2``): ``max_error`` (rad)
    bounds |(e1, e2)| and ``max_speed`` (rad/s) each joint's rate (``dq1``, ``dq2``);
    without a truth, the controller's ``diag.estimate``. The metrics are
    ``PlanarTracking``'s in mrad: ``mean_abs_mrad``, ``max_mrad``, ``rms_mrad``,
    ``mean_q1_mrad``, ``ate_q1_pct``, ``quality.q1``..."""

    AXES = ("q1", "q2")
    RATES = ("dq1", "dq2")
    ESTIMATE = "estimate"
    UNIT = "mrad"
    __slots__ = ()


def joint_metrics(t, q1_ref, q2_ref, q1, q2) -> dict:
    """``JointTracking``'s metrics (mrad) of a run's recorded arrays: the periods' times,
    the joints' references and the tracked angles (the truth, else the estimate), fed to
    the same accumulation as the live run's, in the same order."""
    acc = TrackingAccumulator()
    for row in zip(*(list(map(float, a)) for a in (t, q1_ref, q2_ref, q1, q2))):
        acc.add(*row)
    return _named(acc.result(), "mrad", ("q1", "q2"))


def joint_rmse_rad(metrics: dict, span_s: float) -> list:
    """Each joint's RMSE (rad) from ``JointTracking``'s metrics over a run of ``span_s``
    (the last period's time): sqrt(SSE / span), SSE the error's integral
    (``quality.q1.SSE``); None for a joint without one."""
    q = metrics.get("quality") or {}
    span = max(span_s, 1e-9)
    return [math.sqrt(q[j]["SSE"] / span) if q.get(j) and q[j].get("SSE") is not None else None for j in ("q1", "q2")]
