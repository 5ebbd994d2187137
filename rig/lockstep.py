"""Lockstep runs: the emulator advances exactly one control period per tick.

Deterministic (same scenario, seed and code give the same numbers) and as fast as the
machine allows. Each period is read -> update -> write, as the real-time runner does.
A run whose state leaves the scenario's bounds ends early and says so.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from controller.schemes import Controller
from drivers.virtual.emulator import VirtualWMR
from rig.metrics import quality_metrics, tracking_metrics
from rig.scenario import Scenario

CHANNELS = ("t", "x_ref", "y_ref", "phi_ref", "x", "y", "phi", "x_est", "y_est", "phi_est",
            "tau_cmd_r", "tau_cmd_l", "tau_r", "tau_l", "i_r", "i_l", "in_r", "in_l",
            "td_est_r", "td_est_l", "td_r", "td_l", "w_r", "w_l", "a_r", "a_l")


@dataclass
class RunResult:
    scenario: str
    controller: str
    profile: str
    disturbance: bool
    data: dict[str, np.ndarray]
    metrics: dict
    diverged: bool = False
    t_diverged: float | None = None
    wall_s: float = 0.0
    rejected: int = 0  #: readings or commands the controller refused (invalid, NaN, Inf)
    extra: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"scenario": self.scenario, "controller": self.controller, "profile": self.profile,
                "disturbance": self.disturbance, "diverged": self.diverged,
                "t_diverged": self.t_diverged, "rejected": self.rejected, "metrics": self.metrics,
                "simulated_s": float(self.data["t"][-1]) if len(self.data["t"]) else 0.0,
                "wall_s": self.wall_s}


def run_lockstep(scenario: Scenario, controller: str | None = None, *, disturbance: bool = True,
                 duration_s: float | None = None, record_every: int = 1, progress: bool = False,
                 ate_window=None) -> RunResult:
    """Run one controller on one scenario; the profile is the scenario's own."""
    name = controller or scenario.run.controller
    traj = scenario.trajectory()
    dist = scenario.disturbance(disturbance)
    ref0 = traj.sample(0.0)
    pose0 = (ref0.x, ref0.y, ref0.phi)
    period = 1.0 / scenario.run.rate_hz
    emu = VirtualWMR(scenario.emulator, pose0, dist, control_period=period)
    emu.calibrate_current_offset(scenario.run.current_calibration_samples)
    ctrl = Controller(name, scenario.controller, pose0)
    duration = duration_s if duration_s is not None else scenario.run.duration_s
    n_steps = max(2, int(round(duration / period)))
    rows = []
    record = rows.append
    bound = scenario.run.max_position_error_m
    wbound = scenario.run.max_wheel_speed_rad_s
    diverged, t_div = False, None
    wall0 = time.perf_counter()
    next_report = wall0 + 2.0
    plant = emu.plant
    for k in range(n_steps):
        t = k * period
        meas = emu.read()
        ref = traj.sample(t)
        cmd = ctrl.step(meas, ref)
        emu.write(cmd)
        if k % record_every == 0:
            x, y, phi = plant.point_pose
            d = ctrl.diag
            tr, tl = emu.applied_torque()
            dr, dl = emu.disturbance_torque()
            record((t, ref.x, ref.y, ref.phi, x, y, phi, d.pose[0], d.pose[1], d.pose[2],
                   cmd.torque[0], cmd.torque[1], tr, tl, meas.current[0], meas.current[1],
                   d.inertia[0], d.inertia[1], d.disturbance[0], d.disturbance[1], dr, dl,
                    d.wheel_speed[0], d.wheel_speed[1], d.wheel_accel[0], d.wheel_accel[1]))
            err = math.hypot(ref.x - x, ref.y - y)
            if not (err <= bound and abs(plant.w_r) <= wbound and abs(plant.w_l) <= wbound):
                diverged, t_div = True, t
                break
        emu.advance(period)
        if progress and k % 1000 == 0 and time.perf_counter() > next_report:
            next_report = time.perf_counter() + 2.0
            print(f"  {name}: {t:7.1f} / {duration:.0f} s", file=sys.stderr, flush=True)
    wall = time.perf_counter() - wall0
    table = np.asarray(rows, dtype=float).reshape(-1, len(CHANNELS))
    data = {c: table[:, i] for i, c in enumerate(CHANNELS)}
    metrics = tracking_metrics(data["t"], data["x_ref"], data["y_ref"], data["x"], data["y"],
                               window=ate_window)
    # error integrals (SAE, SSE, STAE, STSE) of each axis, in m (pendulum paper Eq. 18-19)
    metrics["quality"] = {ax: quality_metrics(data["t"], data[f"{ax}_ref"] - data[ax]) for ax in ("x", "y")}
    return RunResult(scenario.name, name, scenario.run.profile, dist is not None, data, metrics,
                     diverged, t_div, wall, ctrl.rejected)
