"""The emulated arm behind the hardware interface, stepped in lockstep or advancing with
the wall clock in its own thread (the WMR emulator's two backends, ``EmulatorHardware``
and ``ThreadedEmulatorHardware``, drive any emulator with ``read``, ``write``,
``advance``). Commands carry the joint torques; the current sensors are calibrated at
zero current before the run, as the WMR's are. The scenario's sensor faults (``stale``,
``nan``, ``encoder_jump``, ``encoder_frozen``, ``current_spike``, with ``wheel`` =
``joint1``, ``joint2`` or ``both``) apply to its readings.
"""

from __future__ import annotations

from drivers.interface import HardwareContext
from drivers.sim.arm.plant import ArmEmulatorConfig, VirtualArm
from drivers.sim.backend import EmulatorHardware, OwnTruth, ThreadedEmulatorHardware
from drivers.sim.faults import SENSOR_KINDS

#: the fault kinds the emulated arm injects (a jammed joint is not modelled)
FAULT_KINDS = SENSOR_KINDS


class _Arm(OwnTruth):
    name = "arm"

    @classmethod
    def open(cls, ctx: HardwareContext):
        emu = VirtualArm(ctx.emulator or ArmEmulatorConfig())
        emu.calibrate_current_offset(ctx.calibration_samples)
        faults = tuple(f for f in ctx.faults if f.kind in FAULT_KINDS)
        return cls(emu, ctx.limits, ctx.period, faults, **cls.timing(ctx))


class ArmHardware(_Arm, EmulatorHardware):
    name = "arm"


class ThreadedArmHardware(_Arm, ThreadedEmulatorHardware):
    name = "arm-threaded"
