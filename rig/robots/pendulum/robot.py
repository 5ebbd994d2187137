"""``rig control`` for the pendulum robot (scenario files with ``kind = "pendulum"``,
bundled in ``rig/scenarios/pendulum/``): the same runtime as the WMR's, its clocks, watchdog
and limits (``rig.runtime.loop.ControlLoop``), over the emulated pendulum
(``drivers.sim.pendulum.backend``) and the pendulum's controllers
(``controller.pendulum.runtime``).

A scenario: ``[run]`` rate_hz, duration_s, controller (LQG, FUZZY, AFC), step_s,
calibration_s (the stationary capture before the run), max_position_error_m;
v_steps and sigma_steps (the four steps' references); ``[tilt]`` the Kalman tilt's
covariances (``TiltConfig``; ``rig calibrate tilt`` prints them from a stationary
capture); ``[lq]`` the Bryson bounds (``LqWeights``), ``[fuzzy]`` FLC1-FLC3's universes
(``FuzzyConfig``), ``[afc]`` the AFC scheme's (``AfcConfig``); ``[emulator]`` the emulated
robot (``PendulumEmulatorConfig``: ``[emulator.robot]`` Table VI, ``[emulator.imu]``,
``[emulator.encoder]``, ``[emulator.current_sensor]``, supply_v, imu_l, seed);
``[safety]`` any ``SafetyConfig`` field (the IMU checks: imu_stale_s, imu_accel_range,
imu_gyro_range, and imu_consistency(_deg, _s): ``controller.pendulum.consistency``, fed
the stationary capture first); ``[realtime]``; ``[[fault]]`` (the IMU faults imu_nan,
imu_frozen, imu_saturation, imu_gyro_stuck, imu_gyro_bias, the encoder/current faults,
overrun, estop); ``[hardware.imu]`` the robot's IMU as its driver reads it
(``drivers.imu_config.ImuConfig``: its mounting, applied before the tilt filter, and on
MAVLink its one source). Errors name the file, the field and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from controller.pendulum.controllers import SCHEMES
from controller.pendulum.fuzzy import FuzzyConfig
from controller.pendulum.runtime import INTERFACES, SIGMA_STEPS, V_STEPS
from drivers.imu_config import ImuConfig
from drivers.interface import HardwareContext
from drivers.sim.faults import RUNTIME_KINDS
from drivers.sim.pendulum.backend import (
    FAULT_KINDS,
    MavlinkPendulumHardware,
    PendulumHardware,
    ThreadedPendulumHardware,
)
from drivers.sim.pendulum.plant import PendulumEmulatorConfig
from rig.analysis.tracking import PlanarTracking
from rig.robots.kind import Kind, closed_on_error, find_in
from rig.robots.kind import load as load_kind
from rig.robots.pendulum import ros2
from rig.robots.pendulum.telemetry import PendulumRows
from rig.robots.pendulum.view import VIEW
from rig.runtime.bounds import bound, check
from rig.runtime.clock import make_clock
from rig.runtime.loop import make_loop
from rig.runtime.safety import Watchdog
from rig.scenario.wmr import SCENARIO_DIR

PENDULUM_DIR = SCENARIO_DIR / "pendulum"


@dataclass(frozen=True)
class PendulumRun:
    rate_hz: float = bound(100.0, gt=0)
    duration_s: float = bound(21.0, gt=0)
    controller: str = bound("LQG", choices=tuple(SCHEMES))
    step_s: float = bound(5.0, gt=0)
    calibration_s: float = bound(3.0, ge=0)
    max_position_error_m: float = bound(5.0, gt=0)
    #: the emulated pendulum has one fidelity (reported as such)
    profile: str = bound("realistic", choices=("realistic",))
    v_steps: tuple = V_STEPS  #: v_d of each step, m/s (section VII)
    sigma_steps: tuple = SIGMA_STEPS  #: sigma_d of each step, rad/s

    def __post_init__(self) -> None:
        check(self)


@dataclass(frozen=True)
class PendulumHardwareSection:
    """``[hardware]``: the robot's hardware as the drivers read it; ``[hardware.imu]``
    its IMU's mounting and MAVLink source."""

    imu: ImuConfig = field(default_factory=ImuConfig)


def find(path: str) -> Path | None:
    """The pendulum scenario ``path`` names, or None if it is not one."""
    found = find_in({"pendulum": PENDULUM}, path)
    return found[1] if found else None


def load(path: Path):
    return load_kind(PENDULUM, path)


def prepare(sc, clock: str, *, controller: str | None = None, duration_s: float | None = None, realtime=None):
    """(hardware, ControlLoop) for the scenario; the hardware is open: close it (``with hw``)."""
    from controller.pendulum.consistency import TiltConsistency
    from controller.pendulum.controllers import PendulumControllerConfig
    from controller.pendulum.runtime import PendulumSteps, RuntimePendulumController

    run = sc.run
    period = 1.0 / run.rate_hz
    sec = sc.sections
    # the controller knows its encoders' resolution (the robot's Table VI it keeps nominal)
    cfg = PendulumControllerConfig(
        rate_hz=run.rate_hz,
        tilt=sec["tilt"],
        lq=sec["lq"],
        fuzzy=sec["fuzzy"],
        afc=sec["afc"],
        counts_per_motor_rev=sec["emulator"].encoder.counts_per_rev,
    )
    ctx = HardwareContext(
        period=period,
        emulator=sec["emulator"],
        faults=sc.faults,
        calibration_samples=int(round(run.calibration_s * run.rate_hz)),
        phase=(realtime or sc.realtime).emulator_phase,
        settings={**sc.hardware, "imu": sec["hardware"].imu},
    )
    if sc.backend == "emulator+mavlink":
        if clock == "lockstep":
            raise ValueError("the emulator+mavlink backend runs in real time, not on the lockstep clock")
        cls = MavlinkPendulumHardware
    else:
        cls = PendulumHardware if clock == "lockstep" else ThreadedPendulumHardware
    ticker = make_clock(clock, period, realtime or sc.realtime)
    hw = cls.open(ctx)
    with closed_on_error(hw):
        ctrl = RuntimePendulumController(controller or run.controller, cfg)
        ctrl.calibrate(hw.capture)
        rad_per_count = 2 * math.pi / (cfg.counts_per_motor_rev * cfg.robot.k)
        duration = duration_s if duration_s is not None else run.duration_s
        watchdog = Watchdog(sc.safety, period, rad_per_count)
        if sc.safety.imu_consistency:
            tilt = ctrl.inner.estimator.tilt
            consistency = TiltConsistency(
                sc.safety.imu_consistency_s,
                math.radians(sc.safety.imu_consistency_deg),
                cfg.tilt.rate_hz,
                lambda: tilt.bias,
            )
            consistency.prime(hw.capture)
            watchdog.imu_consistency = consistency
        loop = make_loop(
            hw,
            ctrl,
            PendulumSteps(run.step_s, run.v_steps, run.sigma_steps),
            clock=ticker,
            watchdog=watchdog,
            duration_s=duration,
            faults=sc.faults,
            monitor=PlanarTracking(run.max_position_error_m),
            sinks=(TiltErrors(),),
        )
    return hw, loop


class TiltErrors:
    """A loop sink: the Kalman tilt's and the accelerometer-only tilt's errors against the
    emulator's truth, every period, as RMS (``result.extra["tilt_rms_error_deg"]``)."""

    __slots__ = ("n", "kalman", "accel")

    def __init__(self) -> None:
        self.n, self.kalman, self.accel = 0, 0.0, 0.0

    def __call__(self, sample) -> None:
        tr = sample.truth
        if tr is not None:
            d = sample.controller.diag
            e, a = d.theta3 - tr.theta3, d.accel_tilt - tr.theta3
            self.kalman += e * e
            self.accel += a * a
            self.n += 1

    def rms_deg(self) -> dict:
        n = max(1, self.n)
        return {
            "kalman": math.degrees(math.sqrt(self.kalman / n)),
            "accelerometer": math.degrees(math.sqrt(self.accel / n)),
            "periods": self.n,
        }

    def finish(self, result) -> None:
        result.extra["tilt_rms_error_deg"] = self.rms_deg()


def _report(loop, hw, result) -> dict:
    d = loop.ctrl.diag
    return {
        "pendulum": {
            "tilt_deg": math.degrees(d.theta3),
            "accel_tilt_deg": math.degrees(d.accel_tilt),
            "bias_rad_s": d.bias,
            "truth_tilt_deg": math.degrees(hw.emulator.truth().theta3),
            "tilt_rms_error_deg": result.extra["tilt_rms_error_deg"],
            **({"imu_consistency": _consistency(loop.wd.imu_consistency)} if loop.wd.imu_consistency else {}),
        }
    }


def _consistency(check) -> dict:
    """The IMU consistency check's figures over the run: its largest disagreement, its
    bound and window (``controller.pendulum.consistency``)."""
    return {
        "peak_deg": math.degrees(check.peak),
        "bound_deg": math.degrees(check.bound),
        "window_s": check.window_s,
    }


def _layout(sc):

    return PendulumRows()


def _sections() -> dict:
    from controller.pendulum.afc import AfcConfig
    from controller.pendulum.design import LqWeights
    from controller.pendulum.tilt import TiltConfig

    return {
        "tilt": TiltConfig,
        "lq": LqWeights,
        "fuzzy": FuzzyConfig,
        "afc": AfcConfig,
        "emulator": PendulumEmulatorConfig,
        "hardware": PendulumHardwareSection,
    }


PENDULUM = Kind(
    "pendulum",
    PendulumRun,
    tuple(SCHEMES),
    prepare,
    _layout,
    _report,
    sections=_sections(),
    fault_kinds=FAULT_KINDS + RUNTIME_KINDS,
    backends=("emulator", "emulator+mavlink"),
    interfaces=INTERFACES,
    view=VIEW,
    ros2=ros2.convert,
)
