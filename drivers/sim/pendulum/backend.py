"""The emulated pendulum behind the hardware interface, stepped in lockstep or advancing
with the wall clock in its own thread (the WMR emulator's two backends, on the pendulum:
``EmulatorHardware`` and ``ThreadedEmulatorHardware`` drive any emulator with
``read``, ``write``, ``advance``), and a third with its IMU on MAVLink.

Commands carry the motors' voltages (``Command.voltage``); a reading carries the IMU's
newest sample, through the scenario's IMU faults. ``open`` first holds the robot at rest
for ``calibration_samples`` periods, motors off, and keeps the IMU's samples
(``capture``): the stationary capture the tilt filter starts from.

``MavlinkPendulumHardware`` (backend ``emulator+mavlink``, real time): the emulator's
thread sends each IMU sample as HIGHRES_IMU over UDP on 127.0.0.1 once its time has come
(through the scenario's ``mavlink_crc`` / ``mavlink_garbage`` faults), and the
controller reads the IMU through the rig's MAVLink driver (``drivers.mavlink.link.ImuLink``)
as it reads a real one: decoding, bad packets, freshness. The capture goes the same way.
The drives stay in-process.
"""

from __future__ import annotations

import time
from dataclasses import replace

from drivers.interface import HardwareContext, Measurement
from drivers.sim.backend import EmulatorHardware, OwnTruth, ThreadedEmulatorHardware
from drivers.sim.faults import IMU_KINDS, MAVLINK_KINDS, RUNTIME_KINDS, SENSOR_KINDS, ImuFaultInjector, MavlinkFaults
from drivers.sim.pendulum.plant import PendulumEmulatorConfig, VirtualPendulum

#: the faults the emulated pendulum injects: its sensors', its IMU's and (emulator+mavlink)
#: its MAVLink link's; the runtime's own (overrun, estop) are the loop's
FAULT_KINDS = SENSOR_KINDS + IMU_KINDS + MAVLINK_KINDS


class _Pendulum(OwnTruth):
    name = "pendulum"
    relay = None  #: the IMU's MAVLink link (MavlinkPendulumHardware)

    @classmethod
    def open(cls, ctx: HardwareContext):
        emu = VirtualPendulum(ctx.emulator or PendulumEmulatorConfig())
        raw = emu.capture_at_rest(ctx.calibration_samples, ctx.period)
        emu.t, emu._periods = 0.0, 0  # the run's clock starts after the capture
        emu._imu_next = emu.imu.dt
        faults = tuple(f for f in ctx.faults if f.kind not in RUNTIME_KINDS)
        relay = cls._open_relay(ctx, faults)
        try:
            capture = raw if relay is None else relay.relay(raw)
            capture = [replace(s, t=s.t - capture[-1].t, rx=s.t - capture[-1].t) for s in capture]
            emu.imu_sample = capture[-1] if capture else None  # the IMU's newest, as the run starts
            hw = cls(emu, ctx.limits, ctx.period, faults, **cls.timing(ctx))
        except BaseException:
            if relay is not None:
                relay.close()
            raise
        if relay is not None:  # the link's newest sample, on the run's time base as the capture is
            relay.link.imu = capture[-1] if capture else None
        hw.relay = relay
        hw.faults = ImuFaultInjector(faults)
        hw.capture = capture
        return hw

    @classmethod
    def _open_relay(cls, ctx: HardwareContext, faults) -> ImuRelay | None:
        return None

    def hardware_torque_target(self) -> tuple[float, float]:
        """The voltages the drives hold (the pendulum's motors are voltage-driven), V."""
        return tuple(float(v) for v in self.emulator.u)


class PendulumHardware(_Pendulum, EmulatorHardware):
    name = "pendulum"


class ThreadedPendulumHardware(_Pendulum, ThreadedEmulatorHardware):
    name = "pendulum-threaded"


class ImuRelay:
    """An emulated IMU's MAVLink path on loopback: ``send`` (the emulator's end, through
    the MAVLink faults) and ``poll`` (the controller's end, ``ImuLink``). ``device``:
    ``udpin:127.0.0.1:PORT`` for the controller's end; PORT 0 takes a free one."""

    def __init__(self, device: str = "udpin:127.0.0.1:0", faults=(), *, seed: int = 0) -> None:
        from drivers.mavlink.link import ImuLink, ImuSender

        if not device.startswith("udpin:"):
            raise ValueError(f"mavlink {device!r}: the emulated IMU sends over UDP: expected udpin:HOST:PORT")
        self.link = ImuLink(device)
        try:
            host, port = self.link.conn.port.getsockname()[:2]
            self.device = f"udpin:{host}:{port}"
            self.sender = ImuSender(f"udpout:{host}:{port}")
        except BaseException:
            self.link.close()
            raise
        self.faults = MavlinkFaults(faults, seed=seed)
        self.sent = 0

    def send(self, sample, faults: bool = True) -> None:
        msg = self.sender.encoder.highres_imu(sample.t, sample.accel, sample.gyro)
        self.sender.send(self.faults.apply(msg, sample.t) if faults else msg)
        self.sent += 1

    def poll(self, now: float):
        return self.link.poll(now)

    def drain(self) -> None:
        """Read whatever has arrived (loopback UDP: everything sent), for complete counts."""
        before = -1
        while before != self.link.decoder.bytes:
            before = self.link.decoder.bytes
            self.link.poll(0.0)

    def relay(self, samples, timeout_s: float = 2.0) -> list:
        """Send ``samples`` (a capture before the run: the faults, on the run's time,
        spare them) and read them back as the controller's end decodes them."""
        got: list = []
        end = time.monotonic() + timeout_s
        for s in samples:
            self.send(s, faults=False)
            self.link.poll(0.0, got)
        while len(got) < len(samples) and time.monotonic() < end:
            time.sleep(0.001)
            self.link.poll(0.0, got)
        if len(got) < len(samples):
            raise TimeoutError(
                f"IMU on {self.device}: {len(got)} of the capture's {len(samples)} samples "
                f"came back within {timeout_s:g} s"
            )
        return got

    def stats(self) -> dict:
        return {**self.link.stats(), "sent": self.sent, **self.faults.counts}

    def close(self) -> None:
        try:
            self.sender.close()
        finally:
            self.link.close()


class MavlinkPendulumHardware(ThreadedPendulumHardware):
    name = "pendulum+mavlink"

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._sent = self._samples[0].imu  #: the newest IMU sample sent (the capture's last went with it)

    @classmethod
    def _open_relay(cls, ctx: HardwareContext, faults) -> ImuRelay:
        seed = (ctx.emulator or PendulumEmulatorConfig()).seed + 1
        return ImuRelay(ctx.settings.get("mavlink") or "udpin:127.0.0.1:0", faults, seed=seed)

    def _ticked(self) -> None:
        s = self._samples[0].imu
        if s is not None and s is not self._sent:
            self._sent = s
            self.relay.send(s)

    def _received(self, m: Measurement, now: float) -> Measurement:
        # stamped when read: the read may have waited (for the emulator's lock, for the
        # interpreter) since ``now``, and a sample sent meanwhile arrived after it
        return m._replace(imu=self.relay.poll((self.time.now_ns() - self._t0_ns) * 1e-9))

    def stats(self) -> dict:
        return {**super().stats(), "imu": self.relay.stats()}

    def _close(self) -> None:
        try:
            super()._close()  # the emulator's thread stopped: nothing more is sent
            self.relay.drain()  # what is still on its way is counted (stats after close are complete)
        finally:
            self.relay.close()
