"""A kind's tracking (a ``controller.contract.Monitor``): the metrics of
``rig.analysis.metrics`` fed each period, and the bounds beyond which a run has
diverged.

``PlanarTracking`` compares two coordinates of the reference with the same two of the
tracked point: the floor position of the WMR and the pendulum (m; metrics in mm), the
arm's two joint angles (rad; the same figures are then mrad). The tracked point is the
emulator's truth where there is one (``metrics_source`` "truth"), else the controller's
estimate, ``diag.pose``.
"""

from __future__ import annotations

import math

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
    Without a truth the metrics use the estimate and nothing bounds the run."""

    __slots__ = ("acc", "max_error", "max_speed", "source", "error")

    def __init__(self, max_error: float = math.inf, max_speed: float = math.inf, window=None) -> None:
        self.acc = TrackingAccumulator(window=window)
        self.max_error, self.max_speed = max_error, max_speed
        self.source: str | None = None  #: "truth" or "estimate", from the first period
        self.error = math.nan  #: this period's |reference - tracked point|

    def __call__(self, sample) -> str | None:
        ref, tr = sample.reference, sample.truth
        x, y = tracked_point(sample)
        if self.source is None:
            self.source = "estimate" if tr is None else "truth"
        self.acc.add(sample.t, ref.x, ref.y, x, y)
        self.error = e = math.hypot(ref.x - x, ref.y - y)
        if tr is not None:
            w = self.max_speed
            if not (e <= self.max_error and abs(tr.w_r) <= w and abs(tr.w_l) <= w):
                return "diverged"
        return None

    def finish(self, result) -> None:
        result.metrics = self.acc.result()
        result.metrics_source = self.source or "estimate"
