"""Recorded lockstep runs (``rig run``, the reproductions, the demo).

The emulator advances exactly one control period per tick of the runtime's loop:
deterministic (same scenario, seed and code give the same numbers) and as fast as the
machine allows. A run whose state leaves the scenario's bounds ends early and says so.
"""

from __future__ import annotations

import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass, field

import numpy as np

from rig.analysis.tracking import tracked_point
from rig.robots.wmr.robot import prepared
from rig.robots.wmr.telemetry import WmrRows
from rig.runtime.recording import watch_recorders
from rig.scenario.wmr import Scenario
from telemetry.publisher import publish_run

CHANNELS = (
    "t",
    "x_ref",
    "y_ref",
    "phi_ref",
    "x",
    "y",
    "phi",
    "x_est",
    "y_est",
    "phi_est",
    "tau_cmd_r",
    "tau_cmd_l",
    "tau_r",
    "tau_l",
    "i_r",
    "i_l",
    "in_r",
    "in_l",
    "td_est_r",
    "td_est_l",
    "td_r",
    "td_l",
    "w_r",
    "w_l",
    "a_r",
    "a_l",
)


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
    faults: list = field(default_factory=list)  #: the watchdog's faults (see rig/runtime/safety.py)
    events: list = field(default_factory=list)  #: the watchdog's events: re-arms, arming (not in the summary)

    def summary(self) -> dict:
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "profile": self.profile,
            "disturbance": self.disturbance,
            "diverged": self.diverged,
            "t_diverged": self.t_diverged,
            "rejected": self.rejected,
            "faults": self.faults,
            "metrics": self.metrics,
            "simulated_s": float(self.data["t"][-1]) if len(self.data["t"]) else 0.0,
            "wall_s": self.wall_s,
        }


class RunRecorder:
    """A loop sink keeping every ``record_every``-th period's ``CHANNELS`` (``rig run``'s
    plots and results). It holds the whole run in memory: real-time and long runs
    publish telemetry instead."""

    def __init__(self, hardware, record_every: int = 1, progress: str | None = None, duration: float = 0.0) -> None:
        self.emu = hardware.emulator
        self.every = record_every
        self.rows: list = []
        self.progress, self.duration = progress, duration
        self.next_report = time.perf_counter() + 2.0

    def __call__(self, s) -> None:
        k, t = s.k, s.t
        if k % self.every == 0:
            emu, ref, cmd, meas = self.emu, s.reference, s.command, s.reading
            x, y = tracked_point(s)
            d = s.controller.diag
            tr, tl = emu.applied_torque()
            dr, dl = emu.disturbance_torque()
            self.rows.append(
                (
                    t,
                    ref.x,
                    ref.y,
                    ref.phi,
                    x,
                    y,
                    emu.plant.phi,
                    d.pose[0],
                    d.pose[1],
                    d.pose[2],
                    cmd.torque[0],
                    cmd.torque[1],
                    tr,
                    tl,
                    meas.current[0],
                    meas.current[1],
                    d.inertia[0],
                    d.inertia[1],
                    d.disturbance[0],
                    d.disturbance[1],
                    dr,
                    dl,
                    d.wheel_speed[0],
                    d.wheel_speed[1],
                    d.wheel_accel[0],
                    d.wheel_accel[1],
                )
            )
        if self.progress and k % 1000 == 0 and time.perf_counter() > self.next_report:
            self.next_report = time.perf_counter() + 2.0
            print(f"  {self.progress}: {t:7.1f} / {self.duration:.0f} s", file=sys.stderr, flush=True)

    def data(self) -> dict[str, np.ndarray]:
        table = np.asarray(self.rows, dtype=float).reshape(-1, len(CHANNELS))
        return {c: table[:, i] for i, c in enumerate(CHANNELS)}


def run_lockstep(
    scenario: Scenario,
    controller: str | None = None,
    *,
    disturbance: bool = True,
    duration_s: float | None = None,
    record_every: int = 1,
    progress: bool = False,
    ate_window=None,
    telemetry: dict | None = None,
) -> RunResult:
    """Run one controller on one scenario in lockstep, recording ``CHANNELS``; the
    profile is the scenario's own. The loop is the runtime's (``rig.runtime.loop``).
    ``telemetry``: the keyword arguments of ``telemetry.publisher.publish_run`` to
    publish the run over Zenoh as well."""
    name = controller or scenario.run.controller
    duration = duration_s if duration_s is not None else scenario.run.duration_s
    with ExitStack() as stack:
        loop = stack.enter_context(
            prepared(
                scenario,
                clock="lockstep",
                controller=name,
                disturbance=disturbance,
                duration_s=duration,
                ate_window=ate_window,
            )
        )
        rec = RunRecorder(loop.hw, record_every, name if progress else None, duration)
        loop.add_sink(rec)
        if telemetry is not None:
            pub = publish_run(
                stack,
                loop,
                scenario if disturbance else scenario.without_disturbance(),  # the config says what acted
                name,
                "lockstep",
                layout=WmrRows(scenario.controller.torque_constant),
                **{"ack_wait_s": scenario.telemetry.ack_wait_s, **telemetry},
            )
            watch_recorders(loop, pub, scenario.telemetry)  # [telemetry] require_recorder, recorder_lost
        res = loop.run()
    if res.error is not None:
        raise RuntimeError(f"{scenario.source}: the run failed: {res.error}")
    return RunResult(
        scenario.name,
        name,
        scenario.run.profile,
        disturbance and bool(scenario.disturbance_specs),
        rec.data(),
        res.metrics,
        res.diverged,
        res.t_diverged,
        res.wall_s,
        res.rejected,
        res.faults,
        res.events,
    )
