"""The IMU's consistency check: does the accelerometer's tilt follow the gyro's?

An EKF's innovation test (PX4 EKF2's test ratios, ArduPilot's innovation gate) compares
each measurement with the prediction and refuses the sensor once the normalised
innovation stays beyond a gate. Taken sample by sample on the pendulum that fails:
in motion the accelerometer's tilt error is the robot's own acceleration, a/g rad (a
0.4 m/s speed step: about 7 deg RMS for a second), far beyond any gate a wrongly
mounted, stuck or biased gyro could be told apart by. But that error is the
*acceleration*, and an acceleration's mean over a window is the speed change over the
window: a bounded speed's contribution to a windowed mean shrinks as 1/W. So the test
compares windowed means.

With the gyro-propagated tilt (the filter's prediction without its correction: the
pitch rate rho less the bias b the filter estimates, integrated),

    G_k = G_{k-1} + (rho_k - b_k) dt_k,        A_k = atan2(a_y, a_x) (unwrapped)

and the means of the last N = W f_s samples and of the N before them,

    dG = mean(G over the last N) - mean(G over the N before)   (the gyro's tilt change)
    dA = mean(A over the last N) - mean(A over the N before)   (the accelerometer's)

a healthy IMU gives dA - dG = (the change of the windows' mean acceleration error)
+ (the bias error) W: about dv / (g W) for a speed change dv (0.4 m/s over 2 s: 1.2
deg) and 0.005 rad/s x 2 s = 0.6 deg for a bias error five times the L3G4200D's
turn-on spread. A wrongly mounted IMU (the tilt about another axis than the gyro's
pitch axis), a stuck pitch-rate axis while the robot moves, or a bias step the filter
has not absorbed (b W, e.g. 0.1 rad/s over 2 s: 11 deg) break it: |dA - dG| beyond
the bound is an ``imu`` fault, both figures in its message. The test spans 2 W of
samples (the stationary capture before the run fills them, ``prime``), so a fault is
found within 2 W of its start once the disagreement it causes over W exceeds the bound.

The arithmetic is a few float operations a sample (running sums over a ring of 2 N
values), no numpy: it runs each period in front of the controller.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from controller.pendulum.tilt import accel_tilt, pitch_rate

TWO_PI = 2.0 * math.pi


class TiltConsistency:
    """The windowed comparison above, fed one IMU sample a period (``check``, or the
    object called); the same sample again (no new one arrived) is not counted twice.

    ``window_s``: W; ``bound_rad``: the largest |dA - dG| a healthy IMU shows;
    ``rate_hz``: the IMU's sample rate f_s; ``bias``: the filter's gyro bias estimate
    (rad/s on the pitch rate), read when a sample arrives."""

    def __init__(
        self, window_s: float, bound_rad: float, rate_hz: float, bias: Callable[[], float] = lambda: 0.0
    ) -> None:
        if not (window_s > 0 and bound_rad > 0 and rate_hz > 0):
            raise ValueError(f"TiltConsistency: window {window_s!r} s, bound {bound_rad!r} rad, rate {rate_hz!r} Hz")
        self.window_s, self.bound, self.rate_hz, self.bias = window_s, bound_rad, rate_hz, bias
        self.n = max(1, round(window_s * rate_hz))
        self.reset()

    def reset(self) -> None:
        m = 2 * self.n
        self._acc, self._gyro = [0.0] * m, [0.0] * m  #: the ring: the older window, then the newer
        self._i = 0  #: the oldest slot
        self.samples = 0
        self._sums = [0.0, 0.0, 0.0, 0.0]  #: A over the older, A over the newer, G over the older, G newer
        self._g = 0.0  #: G_k
        self._a: float | None = None  #: A_k (unwrapped)
        self._t: float | None = None
        self._rho = 0.0  #: the last sample's pitch rate
        self.gyro_change = 0.0  #: dG, rad
        self.accel_change = 0.0  #: dA, rad
        self.peak = 0.0  #: the largest disagreement judged since the reset, rad

    def step(self, t: float, rho: float, accel_angle: float, bias: float) -> None:
        """One sample at time ``t``: the pitch rate, the accelerometer's tilt, the bias."""
        if self._t is not None and t == self._t:
            return
        h = 1.0 / self.rate_hz
        dt = h if self._t is None else t - self._t
        self._t = t
        # a sample is the gyro's mean over its interval; over samples missed (a pause, lost
        # packets) the rate is taken as the mean of the two ends the test saw
        self._g += (
            (rho - bias) * dt if dt <= 1.5 * h else (rho - bias) * h + (0.5 * (rho + self._rho) - bias) * (dt - h)
        )
        self._rho = rho
        if self._a is None:
            self._a = accel_angle
        else:  # unwrapped: a tilt through +-180 deg is a change of a few degrees, not 360
            d = accel_angle - self._a
            self._a += d - TWO_PI * round(d / TWO_PI)
        n, i, s = self.n, self._i, self._sums
        j = (i + n) % (2 * n)  # the newer window's oldest, about to join the older one
        aj, gj = self._acc[j], self._gyro[j]
        s[0] += aj - self._acc[i]
        s[1] += self._a - aj
        s[2] += gj - self._gyro[i]
        s[3] += self._g - gj
        self._acc[i], self._gyro[i] = self._a, self._g
        self._i = (i + 1) % (2 * n)
        self.samples += 1
        self.accel_change = (s[1] - s[0]) / n
        self.gyro_change = (s[3] - s[2]) / n

    def prime(self, samples) -> None:
        """Start the windows from a stationary capture (its IMU samples, oldest first),
        so that the test is judged from the run's first sample on."""
        for s in samples:
            self.step(s.t, pitch_rate(s.gyro), accel_tilt(s.accel), self.bias())

    @property
    def disagreement(self) -> float:
        """|dA - dG|, rad (0 until 2 W of samples)."""
        return abs(self.accel_change - self.gyro_change) if self.samples >= 2 * self.n else 0.0

    def check(self, sample) -> str | None:
        """Feed an IMU sample (``drivers.interface.ImuSample``: ``t``, ``accel``, ``gyro``);
        why the IMU is inconsistent, or None."""
        self.step(sample.t, pitch_rate(sample.gyro), accel_tilt(sample.accel), self.bias())
        d = self.disagreement
        if d > self.peak:
            self.peak = d
        if d <= self.bound:
            return None
        return (
            f"IMU inconsistent: over {self.window_s:g} s windows the gyro-propagated tilt changed "
            f"{math.degrees(self.gyro_change):+.1f} deg and the accelerometer's {math.degrees(self.accel_change):+.1f} "
            f"deg (bound {math.degrees(self.bound):g} deg): a wrong mounting, a stuck or biased gyro"
        )

    __call__ = check  #: the watchdog's ``imu_consistency``
