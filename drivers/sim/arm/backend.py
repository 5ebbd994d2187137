"""The emulated arm behind the hardware interface, stepped in lockstep or advancing with
the wall clock in its own thread (the runners of ``drivers.sim.backend`` over
``VirtualArm``). Commands carry the joint torques; the current sensors are calibrated at
zero current before the run, as the WMR's are. The scenario's sensor faults (``stale``,
``nan``, ``encoder_jump``, ``encoder_frozen``, ``current_spike``, with ``wheel`` =
``joint1``, ``joint2`` or ``both``) apply to its readings.
"""

from __future__ import annotations

from drivers.interface import HardwareContext
from drivers.sim.arm.plant import ArmEmulatorConfig, VirtualArm
from drivers.sim.backend import EmulatorHardware, ThreadedEmulatorHardware
from drivers.sim.faults import SENSOR_KINDS, Fault

#: the fault kinds the emulated arm injects (a jammed joint is not modelled)
FAULT_KINDS = SENSOR_KINDS


def open_arm(ctx: HardwareContext) -> VirtualArm:
    """The arm a run describes, its current sensors calibrated at zero current."""
    emu = VirtualArm(ctx.emulator or ArmEmulatorConfig())
    emu.calibrate_current_offset(ctx.calibration_samples)
    return emu


def arm_faults(ctx: HardwareContext) -> tuple[Fault, ...]:
    return tuple(f for f in ctx.faults if f.kind in FAULT_KINDS)


class ArmHardware(EmulatorHardware):
    """The arm in lockstep."""

    name = "arm"

    @classmethod
    def open(cls, ctx: HardwareContext) -> ArmHardware:
        return cls(open_arm(ctx), ctx.limits, ctx.period, arm_faults(ctx))


class ThreadedArmHardware(ThreadedEmulatorHardware):
    """The arm in its own thread."""

    name = "arm-threaded"

    @classmethod
    def open(cls, ctx: HardwareContext) -> ThreadedArmHardware:
        return cls(open_arm(ctx), ctx.limits, ctx.period, arm_faults(ctx), ctx.phase, ctx.time_source)
