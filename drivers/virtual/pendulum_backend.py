"""The emulated pendulum behind the hardware interface, stepped in lockstep or advancing
with the wall clock in its own thread (the WMR emulator's two backends, on the pendulum:
``EmulatorHardware`` and ``ThreadedEmulatorHardware`` drive any emulator with
``read``, ``write``, ``advance``).

Commands carry the motors' voltages (``Command.voltage``); a reading carries the IMU's
newest sample, through the scenario's IMU faults. ``open`` first holds the robot at rest
for ``calibration_samples`` periods, motors off, and keeps the IMU's samples
(``capture``): the stationary capture the tilt filter starts from.
"""

from __future__ import annotations

from drivers.interface import HardwareContext
from drivers.virtual.backend import EmulatorHardware, OwnTruth, ThreadedEmulatorHardware
from drivers.virtual.faults import RUNTIME_KINDS, ImuFaultInjector
from drivers.virtual.pendulum import PendulumEmulatorConfig, VirtualPendulum


class _Pendulum(OwnTruth):
    name = "pendulum"

    @classmethod
    def open(cls, ctx: HardwareContext):
        emu = VirtualPendulum(ctx.emulator or PendulumEmulatorConfig())
        capture = []
        for _ in range(ctx.calibration_samples):
            emu.advance(ctx.period)
            capture.append(emu.imu_sample)
        emu.t, emu._periods = 0.0, 0  # the run's clock starts after the capture
        emu._imu_next = emu.imu.dt
        capture = [s.__class__(s.source, s.t - capture[-1].t, s.rx - capture[-1].t, s.accel, s.gyro, s.valid)
                   for s in capture]
        emu.imu_sample = capture[-1] if capture else None  # the IMU's newest, as the run starts
        faults = tuple(f for f in ctx.faults if f.kind not in RUNTIME_KINDS)
        extra = {} if cls.lockstep else {"phase": ctx.phase}
        hw = cls(emu, ctx.limits, ctx.period, faults, **extra)
        hw.faults = ImuFaultInjector(faults)
        hw.capture = capture
        return hw

    def hardware_torque_target(self) -> tuple[float, float]:
        """The voltages the drives hold (the pendulum's motors are voltage-driven), V."""
        return tuple(float(v) for v in self.emulator.u)


class PendulumHardware(_Pendulum, EmulatorHardware):
    name = "pendulum"


class ThreadedPendulumHardware(_Pendulum, ThreadedEmulatorHardware):
    name = "pendulum-threaded"
