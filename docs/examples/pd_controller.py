"""A controller of your own for the rig: a PD law on the wheel angles toward the angles
the reference path implies, with no model, no AFC and no estimator beyond a difference.
Run it with the command line or from Python:

    rig control robot-circle --clock lockstep --controller docs/examples/pd_controller.py:WheelPD
    from rig.api import run
    run("robot-circle", controller="docs/examples/pd_controller.py:WheelPD").metrics
"""

from __future__ import annotations

import math

from controller.contract import Command, Measurement


class WheelPD:
    """tau = kp (theta_ref - theta) + kd (omega_ref - omega) per wheel, from the
    reference's forward speed and yaw rate (kinematics of a differential drive)."""

    def __init__(self, config, pose0, kp: float = 40.0, kd: float = 4.0) -> None:
        self.r, self.b = config.robot.r, config.robot.b
        self.rad_per_count = config.rad_per_count
        self.kp, self.kd = kp, kd
        self.reset()

    def reset(self) -> None:
        self.theta_ref = [0.0, 0.0]
        self.origin: tuple | None = None
        self.last: tuple | None = None

    def step(self, m: Measurement, ref) -> Command:
        theta = (m.encoder_counts[0] * self.rad_per_count, m.encoder_counts[1] * self.rad_per_count)
        if self.origin is None:
            self.origin = theta
        v = math.hypot(ref.dx, ref.dy)
        w_ref = ((v + self.b * ref.dphi) / self.r, (v - self.b * ref.dphi) / self.r)  # right, left rad/s
        omega = (0.0, 0.0)
        if self.last is not None:
            dt = m.t - self.last[0]
            omega = ((theta[0] - self.last[1][0]) / dt, (theta[1] - self.last[1][1]) / dt)
            self.theta_ref = [self.theta_ref[i] + w_ref[i] * dt for i in range(2)]
        self.last = (m.t, theta)
        tau = [
            self.kp * (self.theta_ref[i] - (theta[i] - self.origin[i])) + self.kd * (w_ref[i] - omega[i])
            for i in range(2)
        ]
        return Command((tau[0], tau[1]))
