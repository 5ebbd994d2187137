"""Wheel speed and acceleration from encoder counts (paper 000 Eq. 51-52), filtered.

Eq. 51 gives the speed from pulse counts over a sampling period and Eq. 52 the
acceleration as the second difference of successive readings. On quantised counts the
second difference is mostly quantisation noise (one count over T^2 is hundreds of
rad/s^2 at 1 kHz), so the differences go through Butterworth low-pass filters
(``FilterSpec``; order 0 turns a filter off, as in the ideal 'paper' profile).

For piecewise-constant accelerations (torques held over each period), the second
difference is exactly T^2 (a_{k-1} + a_{k-2}) / 2: the AFC loop pairs its measured
torque the same way (``PairedTorque``) so that Eq. 46 compares like with like.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FilterSpec:
    """A Butterworth low-pass: ``order`` 0 is a pass-through."""

    order: int = 0
    cutoff_hz: float = 50.0

    def __post_init__(self) -> None:
        if self.order < 0 or self.order > 8:
            raise ValueError(f"filter order {self.order!r}: expected 0..8")
        if not self.cutoff_hz > 0.0:
            raise ValueError(f"filter cutoff_hz {self.cutoff_hz!r}: must be > 0")


class LowPass:
    """Cascaded second-order sections (transposed direct form II) on plain floats.

    Coefficients come from ``scipy.signal.butter(..., output='sos')`` at construction;
    ``scipy.signal.sosfilt`` is the reference in the tests.
    """

    __slots__ = ("sections", "state")

    def __init__(self, spec: FilterSpec, rate_hz: float) -> None:
        self.sections: list[tuple[float, ...]] = []
        if spec.order > 0:
            from scipy.signal import butter

            nyq = 0.5 * rate_hz
            if spec.cutoff_hz >= nyq:
                raise ValueError(f"filter cutoff {spec.cutoff_hz} Hz must be below Nyquist {nyq} Hz")
            sos = butter(spec.order, spec.cutoff_hz, fs=rate_hz, output="sos")
            self.sections = [tuple(float(c) for c in (s[0], s[1], s[2], s[4], s[5])) for s in sos]
        self.state = [[0.0, 0.0] for _ in self.sections]

    def __call__(self, x: float) -> float:
        for (b0, b1, b2, a1, a2), z in zip(self.sections, self.state):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        return x

    def reset(self) -> None:
        for z in self.state:
            z[0] = z[1] = 0.0


class WheelStateEstimator:
    """Angle, speed and acceleration of both wheels from their encoder counts."""

    __slots__ = ("rad_per_count", "period", "prev", "prev_t", "prev_speed", "n", "f_speed", "f_accel")

    def __init__(self, rad_per_count: float, period: float, speed_filter: FilterSpec, accel_filter: FilterSpec) -> None:
        rate = 1.0 / period
        self.rad_per_count = rad_per_count
        self.period = period
        self.prev = (0.0, 0.0)
        self.prev_t = 0.0
        self.prev_speed = (0.0, 0.0)
        self.n = 0
        self.f_speed = (LowPass(speed_filter, rate), LowPass(speed_filter, rate))
        self.f_accel = (LowPass(accel_filter, rate), LowPass(accel_filter, rate))

    def update(self, counts: tuple[float, float], t: float | None = None):
        """Return (angles, speeds, accelerations), each a (right, left) pair.

        ``t`` is the reading's timestamp: the differences divide by the time since the
        previous reading, so a reading refused in between does not double a speed.
        """
        k = self.rad_per_count
        th_r, th_l = counts[0] * k, counts[1] * k
        if self.n == 0:
            self.prev = (th_r, th_l)
            self.prev_t = t if t is not None else 0.0
        self.n += 1
        dt = self.period
        if t is not None:
            if self.n > 1 and t > self.prev_t:
                dt = t - self.prev_t
            self.prev_t = t
        inv_t = 1.0 / dt
        # Eq. 51: speed over the last period; Eq. 52: its difference.
        s_r = (th_r - self.prev[0]) * inv_t
        s_l = (th_l - self.prev[1]) * inv_t
        a_r = (s_r - self.prev_speed[0]) * inv_t if self.n > 2 else 0.0
        a_l = (s_l - self.prev_speed[1]) * inv_t if self.n > 2 else 0.0
        self.prev = (th_r, th_l)
        self.prev_speed = (s_r, s_l)
        fs, fa = self.f_speed, self.f_accel
        return (th_r, th_l), (fs[0](s_r), fs[1](s_l)), (fa[0](a_r), fa[1](a_l))


class PairedTorque:
    """Measured torque Kt*I averaged over the two periods the second difference spans,
    then filtered exactly like the acceleration (so Eq. 46 compares like with like)."""

    __slots__ = ("prev", "f")

    def __init__(self, accel_filter: FilterSpec, rate_hz: float) -> None:
        self.prev = (0.0, 0.0)
        self.f = (LowPass(accel_filter, rate_hz), LowPass(accel_filter, rate_hz))

    def update(self, tau_r: float, tau_l: float) -> tuple[float, float]:
        p_r, p_l = self.prev
        self.prev = (tau_r, tau_l)
        return self.f[0](0.5 * (tau_r + p_r)), self.f[1](0.5 * (tau_l + p_l))
