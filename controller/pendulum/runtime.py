"""The pendulum's controller as the runtime's control loop drives it
(``rig.runtime.loop.ControlLoop``): ``step(measurement, reference) -> Command`` with the
voltages, ``reset()``, ``diag.pose``, ``rejected`` and ``repeated`` counters, as the WMR's
``controller.wmr.schemes.Controller``; and the section VII step profile as a reference the
loop samples (speed and yaw rate, and the floor path they trace, for the loop's metrics).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from controller.contract import Command, Guard, Guards, Interfaces
from controller.pendulum.controllers import PendulumController, PendulumControllerConfig
from controller.pendulum.tilt import capture_signals, initial_state

INTERFACES = Interfaces(("wheel_right", "wheel_left"), command="voltage", extra=("imu",))  #: voltage drives, an IMU

V_STEPS = (0.4, 0.0, -0.2, 0.0)
SIGMA_STEPS = (0.5, 0.0, -1.2, 0.0)
NO_AFC = (math.nan, math.nan)


class StepRef(NamedTuple):
    t: float
    x: float
    y: float
    phi: float
    v: float
    sigma: float


class PendulumSteps:
    """v_d and sigma_d of section VII, each held ``step_s``, then at rest; x, y, phi the
    path a robot following them exactly traces from (0, 0, 0) (arcs and lines)."""

    def __init__(self, step_s: float = 5.0, v=V_STEPS, sigma=SIGMA_STEPS) -> None:
        self.step_s, self.v, self.sigma = step_s, tuple(v), tuple(sigma)
        self._starts = [(0.0, 0.0, 0.0)]
        for k in range(len(self.v)):
            self._starts.append(self._advance(self._starts[-1], self.v[k], self.sigma[k], step_s))

    @staticmethod
    def _advance(pose, v, sigma, dt):
        x, y, phi = pose
        if abs(sigma) < 1e-12:
            return x + v * dt * math.cos(phi), y + v * dt * math.sin(phi), phi
        r = v / sigma
        phi2 = phi + sigma * dt
        return x + r * (math.sin(phi2) - math.sin(phi)), y - r * (math.cos(phi2) - math.cos(phi)), phi2

    def sample(self, t: float) -> StepRef:
        k = min(int(t // self.step_s), len(self.v))
        if k >= len(self.v):
            x, y, phi = self._starts[-1]
            return StepRef(t, x, y, phi, 0.0, 0.0)
        x, y, phi = self._advance(self._starts[k], self.v[k], self.sigma[k], t - k * self.step_s)
        return StepRef(t, x, y, phi, self.v[k], self.sigma[k])


class PendulumDiagnostics(NamedTuple):
    pose: tuple  #: (x, y, psi, ...) by dead reckoning from the estimated speed and yaw rate
    theta3: float  #: the Kalman tilt
    accel_tilt: float  #: the accelerometer-only tilt
    gyro_rate: float
    bias: float
    voltage: tuple
    wheel_rates: tuple  #: theta1', theta2' (absolute), rad/s
    tilt_sd: float  #: the Kalman tilt's standard deviation, rad
    disturbance: tuple  #: the AFC scheme's estimated disturbance torques, N m (NaN for the others)
    inertia: float  #: the AFC scheme's LS inertia estimate, kg m^2 (NaN for the others)


class RuntimePendulumController(Guards):
    def __init__(self, scheme: str, config: PendulumControllerConfig = PendulumControllerConfig()) -> None:
        self.inner = PendulumController(scheme, config)
        self.name = scheme
        self.guard = Guard(needs_imu=True)
        self._pose = [0.0, 0.0, 0.0]
        self.diag = PendulumDiagnostics(
            (0.0,) * 6, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0), (0.0, 0.0), math.nan, NO_AFC, math.nan
        )

    def calibrate(self, capture) -> None:
        """Start the tilt filter from a stationary capture of IMU samples (at rest)."""
        if not capture:
            return
        theta0, bias0 = initial_state(*capture_signals(capture))
        self.inner.estimator.tilt.reset(theta0, bias0, steady=True)

    def reset(self) -> None:
        """After a re-arm: the schemes' integrators and the speed differences afresh; the
        tilt filter keeps its state (it never stopped seeing the IMU)."""
        self.inner.scheme.reset()
        self.inner.estimator._angles = None
        self.guard.restart()

    def step(self, m, ref) -> Command:
        last_t = self.guard.last_t
        held = self.guard.admit(m)
        if held is not None:
            return held
        u1, u2 = self.inner.step(m, (ref.v, ref.sigma))
        e = self.inner.estimator.est
        if last_t != -math.inf:
            dt = m.t - last_t
            p = self._pose
            p[0] += e.speed * math.cos(p[2]) * dt
            p[1] += e.speed * math.sin(p[2]) * dt
            p[2] += e.yaw_rate * dt
        afc = getattr(self.inner.scheme, "diag", None)
        self.diag = PendulumDiagnostics(
            (*self._pose, e.speed, e.yaw_rate, e.theta3_rate),
            e.theta3,
            e.accel_tilt,
            e.gyro_rate,
            e.bias,
            (u1, u2),
            e.wheel_rates,
            self.inner.estimator.tilt.sd,
            afc["disturbance"] if afc else NO_AFC,
            afc["inertia"] if afc else math.nan,
        )
        return self.guard.command(Command((0.0, 0.0), True, (float(u1), float(u2))))
