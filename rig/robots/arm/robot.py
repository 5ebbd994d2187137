"""``rig control`` for the 2-DOF arm of paper 002 (scenario files with ``kind = "arm"``,
bundled in ``rig/scenarios/arm/``): the same runtime as the WMR's (``rig.robots.registry``), over the
emulated arm (``drivers.sim.arm.backend``) and the arm's controllers
(``controller.arm.runtime``).

A scenario: ``[run]`` (``ArmRun``: rate, duration, controller T1/T2/T3/PD-AFC-LS/
PD-AFC-LS-QC, fidelity profile, joint-angle noise variance, the reference's amplitude
and frequency, the divergence bounds); ``[fuzzy]`` any ``AdaptiveFuzzyConfig`` field
(its kind and rate come from the controller and the run); ``[afc]`` any
``ArmAfcConfig`` field; ``[disturbance]`` (``ArmDisturbance``, ``enabled = false``
for none); ``[safety]`` any ``SafetyConfig`` field (the encoder-jump bound, the
overcurrent and the stall checks, the joint torque limit); ``[realtime]``; ``[[fault]]``
(the sensor faults ``stale``, ``nan``, ``encoder_jump``, ``encoder_frozen``,
``current_spike`` with ``wheel`` = ``joint1``, ``joint2`` or ``both``; ``overrun``,
``estop``). Errors name the file, the field and the value.

Its tracking (``rig.analysis.tracking.JointTracking``) compares the joint angles with
their references, in mrad (``mean_abs_mrad``, ``max_mrad``, ... of the joint-space error
|(e1, e2)|); the summary adds each joint's RMSE in rad and the fuzzy controllers'
learned parameters' norms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controller.arm.adaptive import AdaptiveFuzzyConfig
from controller.arm.afc import ArmAfcConfig
from controller.arm.runtime import INTERFACES, SCHEMES, ArmSine, RuntimeArmController
from drivers.interface import HardwareContext, Limits
from drivers.sim.arm.backend import FAULT_KINDS, ArmHardware, ThreadedArmHardware
from drivers.sim.arm.plant import ArmDisturbance, ArmEmulatorConfig
from drivers.sim.faults import RUNTIME_KINDS
from drivers.sim.wmr.emulator import FIDELITY_PROFILES
from rig.analysis.tracking import JointTracking, joint_rmse_rad
from rig.robots.arm import ros2
from rig.robots.arm.telemetry import ArmRows
from rig.robots.arm.view import VIEW
from rig.robots.kind import Kind, closed_on_error
from rig.runtime.bounds import bound, check
from rig.runtime.clock import make_clock
from rig.runtime.loop import make_loop
from rig.runtime.safety import Watchdog


@dataclass(frozen=True)
class ArmRun:
    rate_hz: float = bound(1000.0, gt=0)
    duration_s: float = bound(20.0, gt=0)
    controller: str = bound("T3", choices=SCHEMES)
    profile: str = bound("paper", choices=FIDELITY_PROFILES)  #: the emulator's fidelity profile
    #: of the measured joint angles, rad^2 (paper 002 Table 1: 0, 0.05, 0.20)
    noise_variance: float = bound(0.0, ge=0)
    amplitude_rad: float = bound(1.0, ge=0)  #: y_r = amplitude sin(omega t) on both joints
    omega_rad_s: float = bound(1.0, ge=0)
    calibration_s: float = bound(0.1, ge=0)  #: the current sensors' zero-current calibration before the run
    max_joint_error_rad: float = bound(3.0, gt=0)  #: |(e1, e2)| beyond this: the run diverged (stopped)
    max_joint_rate_rad_s: float = bound(50.0, gt=0)  #: a joint faster than this: diverged
    seed: int = 0  #: the emulator's noise streams

    def __post_init__(self) -> None:
        check(self)


@dataclass(frozen=True)
class DisturbanceSection:
    """``[disturbance]``: the paper's sinusoidal joint disturbance (``ArmDisturbance``)."""

    enabled: bool = True
    amplitude_nm: tuple[float, float] = (1.0, 1.0)
    omega_rad_s: float = 1.0
    phase_rad: tuple[float, float] = (0.0, math.pi / 2)

    def disturbance(self):

        return ArmDisturbance(self.amplitude_nm, self.omega_rad_s, self.phase_rad) if self.enabled else None


def _sections() -> dict:

    return {"fuzzy": AdaptiveFuzzyConfig, "afc": ArmAfcConfig, "disturbance": DisturbanceSection}


def emulator_config(sc):

    run = sc.run
    return ArmEmulatorConfig(
        profile=run.profile,
        noise_variance=run.noise_variance,
        seed=run.seed,
        disturbance=sc.sections["disturbance"].disturbance(),
    )


def prepare(sc, clock: str, *, controller: str | None = None, duration_s: float | None = None, realtime=None):
    """(hardware, ControlLoop) for the scenario; the hardware is open: close it (``with hw``)."""

    run, s = sc.run, sc.safety
    period = 1.0 / run.rate_hz
    emu = emulator_config(sc)
    kt = emu.motor.wheel_torque_constant
    limits = Limits(
        torque_nm=s.torque_limit_nm,
        torque_rate_nm_per_s=s.torque_rate_limit_nm_per_s,
        current_a=s.current_limit_a,
        current_rate_a_per_s=s.current_rate_limit_a_per_s,
        torque_constant=kt,
    )
    rt = realtime or sc.realtime
    ctx = HardwareContext(
        period=period,
        limits=limits,
        emulator=emu,
        faults=sc.faults,
        calibration_samples=int(round(run.calibration_s * run.rate_hz)),
        phase=rt.emulator_phase,
    )
    ticker = make_clock(clock, period, rt)
    hw = (ArmHardware if clock == "lockstep" else ThreadedArmHardware).open(ctx)
    with closed_on_error(hw):
        rpc = hw.emulator.rad_per_count
        ctrl = RuntimeArmController(
            controller or run.controller, run.rate_hz, rpc, kt, sc.sections["fuzzy"], sc.sections["afc"]
        )
        duration = duration_s if duration_s is not None else run.duration_s
        loop = make_loop(
            hw,
            ctrl,
            ArmSine(run.amplitude_rad, run.omega_rad_s),
            clock=ticker,
            watchdog=Watchdog(s, period, rpc),
            duration_s=duration,
            faults=sc.faults,
            monitor=JointTracking(run.max_joint_error_rad, run.max_joint_rate_rad_s),
        )
    return hw, loop


def _report(loop, hw, result) -> dict:
    """Each joint's RMSE (rad, from the loop's error integrals), the last learned
    parameters' norms (the fuzzy controllers), the metrics' unit."""
    rmse = joint_rmse_rad(result.metrics, result.simulated_s)
    return {"arm": {"rmse_rad": rmse, "norms": loop.ctrl.scheme.norms()}}


def _layout(sc):

    return ArmRows()


ARM = Kind(
    "arm",
    ArmRun,
    SCHEMES,
    prepare,
    _layout,
    _report,
    _sections(),
    FAULT_KINDS + RUNTIME_KINDS,
    interfaces=INTERFACES,
    view=VIEW,
    ros2=ros2.convert,
)
