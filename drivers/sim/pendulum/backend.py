"""The emulated pendulum behind the hardware interface, stepped in lockstep or advancing
with the wall clock in its own thread (the runners of ``drivers.sim.backend`` over
``VirtualPendulum``), and a third with its IMU on MAVLink.

Commands carry the motors' voltages (``Command.voltage``); a reading carries the IMU's
newest sample, through the scenario's IMU faults. ``open`` first holds the robot at rest
for ``calibration_samples`` periods, motors off, and keeps the IMU's samples
(``capture``): the stationary capture the tilt filter starts from.

``MavlinkPendulumHardware`` (backend ``emulator+mavlink``, real time): the emulator's
thread sends each IMU sample as HIGHRES_IMU over UDP on 127.0.0.1 once its time has come
(through the scenario's ``mavlink_crc`` / ``mavlink_garbage`` faults), and the
controller reads the IMU through the rig's MAVLink driver (``drivers.mavlink.link.ImuLink``)
as it reads a real one: decoding, bad packets, freshness. The capture goes the same way.
The drives stay in-process. The relay rides on the threaded runner's hooks
(``MavlinkImu``, a ``drivers.sim.backend.RunnerHooks``). The link reads the one source
``[hardware.imu]`` selects (``drivers.imu_config.ImuConfig``: message, system and
component id, signing), and the emulated IMU sends as that source.

The IMU's mounting (``[hardware.imu]`` ``mount_rpy_deg`` / ``axes``) is applied in one
place for every variant, ``_mounted``: to each reading's IMU sample as the controller
receives it (after the link and the IMU faults) and to the capture; the default mount
leaves the samples as they are.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

from drivers.imu_config import ImuConfig
from drivers.imu_mount import NO_MOUNT, ImuMount
from drivers.interface import HardwareContext, ImuSample, Limits, Measurement
from drivers.sim.backend import EmulatorHardware, Faults, RunnerHooks, ThreadedEmulatorHardware
from drivers.sim.faults import IMU_KINDS, MAVLINK_KINDS, RUNTIME_KINDS, SENSOR_KINDS, ImuFaultInjector, MavlinkFaults
from drivers.sim.pendulum.plant import PendulumEmulatorConfig, VirtualPendulum
from drivers.timebase import MONOTONIC, TimeSource

#: the faults the emulated pendulum injects: its sensors', its IMU's and (emulator+mavlink)
#: its MAVLink link's; the runtime's own (overrun, estop) are the loop's
FAULT_KINDS = SENSOR_KINDS + IMU_KINDS + MAVLINK_KINDS


def _faults(ctx: HardwareContext) -> tuple:
    return tuple(f for f in ctx.faults if f.kind not in RUNTIME_KINDS)


def imu_config(ctx: HardwareContext) -> ImuConfig:
    """The run's ``[hardware.imu]`` (``settings["imu"]``; default: the emulated IMU's)."""
    return ctx.settings.get("imu") or ImuConfig()


def _mounted(m: Measurement, mount: ImuMount) -> Measurement:
    """The reading with its IMU sample in the robot's frame: the one place the mount acts."""
    return m if mount.identity or m.imu is None else m._replace(imu=mount.apply(m.imu))


def _at_rest(ctx: HardwareContext, relay: ImuRelay | None = None) -> tuple[VirtualPendulum, list]:
    """The pendulum a run describes, held at rest for the capture, its clock started
    after it, and the capture as the controller receives it (through ``relay``), on
    the run's time base (its last sample at 0)."""
    emu = VirtualPendulum(ctx.emulator or PendulumEmulatorConfig())
    raw = emu.capture_at_rest(ctx.calibration_samples, ctx.period)
    capture = raw if relay is None else relay.relay(raw)
    capture = [replace(s, t=s.t - capture[-1].t, rx=s.t - capture[-1].t) for s in capture]
    emu.start_run(capture[-1] if capture else None)  # the IMU's newest, as the run starts
    return emu, capture


class PendulumHardware(EmulatorHardware):
    """The pendulum in lockstep; ``capture``: the stationary capture before the run (as
    the sensor sent it; ``mount``: the IMU's, applied to it and to every reading)."""

    name = "pendulum"

    def __init__(
        self,
        emulator: VirtualPendulum,
        capture: list,
        limits: Limits | None = None,
        period: float = 1e-3,
        faults: Faults = (),
        mount: ImuMount = NO_MOUNT,
    ) -> None:
        super().__init__(emulator, limits, period, faults)
        self.mount = mount
        self.capture = [mount.apply(s) for s in capture]

    @classmethod
    def open(cls, ctx: HardwareContext) -> PendulumHardware:
        emu, capture = _at_rest(ctx)
        return cls(emu, capture, ctx.limits, ctx.period, ImuFaultInjector(_faults(ctx)), imu_config(ctx).mount)

    def _read(self) -> Measurement:
        return _mounted(super()._read(), self.mount)


class ThreadedPendulumHardware(ThreadedEmulatorHardware):
    """The pendulum in its own thread; ``capture`` as ``PendulumHardware``'s."""

    name = "pendulum-threaded"

    def __init__(
        self,
        emulator: VirtualPendulum,
        capture: list,
        limits: Limits | None = None,
        period: float = 1e-3,
        faults: Faults = (),
        phase: float = 0.25,
        time_source: TimeSource = MONOTONIC,
        hooks: RunnerHooks | None = None,
        mount: ImuMount = NO_MOUNT,
    ) -> None:
        super().__init__(emulator, limits, period, faults, phase, time_source, hooks)
        self.mount = mount
        self.capture = [mount.apply(s) for s in capture]

    @classmethod
    def open(cls, ctx: HardwareContext) -> ThreadedPendulumHardware:
        emu, capture = _at_rest(ctx)
        faults = ImuFaultInjector(_faults(ctx))
        return cls(
            emu, capture, ctx.limits, ctx.period, faults, ctx.phase, ctx.time_source, mount=imu_config(ctx).mount
        )

    def _read(self) -> Measurement:
        return _mounted(super()._read(), self.mount)


class ImuRelay:
    """An emulated IMU's MAVLink path on loopback: ``send`` (the emulator's end, through
    the MAVLink faults) and ``poll`` (the controller's end, ``ImuLink``). ``device``:
    ``udpin:127.0.0.1:PORT`` for the controller's end; PORT 0 takes a free one.
    ``source``: what the link reads (``ImuConfig``); the emulator sends as it, unless
    ``sends`` says otherwise (another message, ids, key: a link it does not match)."""

    def __init__(
        self,
        device: str = "udpin:127.0.0.1:0",
        faults=(),
        *,
        seed: int = 0,
        source: ImuConfig | None = None,
        sends: ImuConfig | None = None,
    ) -> None:
        from drivers.mavlink.link import ImuLink, ImuSender

        if not device.startswith("udpin:"):
            raise ValueError(f"mavlink {device!r}: the emulated IMU sends over UDP: expected udpin:HOST:PORT")
        source = source or ImuConfig()
        self.link = ImuLink(device, source=source)
        try:
            host, port = self.link.conn.port.getsockname()[:2]  # type: ignore[attr-defined]  # pymavlink's
            self.device = f"udpin:{host}:{port}"
            self.sender = ImuSender.like(f"udpout:{host}:{port}", sends or source)
        except BaseException:
            self.link.close()
            raise
        self.faults = MavlinkFaults(faults, seed=seed)
        self.sent = 0

    def send(self, sample, faults: bool = True) -> None:
        msg = self.sender.encoder.encode(self.sender.message, sample.t, sample.accel, sample.gyro)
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


class MavlinkImu:
    """The threaded runner's hooks (``RunnerHooks``) for an IMU on MAVLink: each IMU
    sample sent through ``relay`` once its time has come, the reading's IMU replaced by
    the newest the controller's end has decoded. ``sent``: the newest sample sent (the
    capture's last went with the capture)."""

    def __init__(self, relay: ImuRelay, sent: ImuSample | None) -> None:
        self.relay = relay
        self.sent = sent

    def ticked(self, due: Measurement) -> None:
        s = due.imu
        if s is not None and s is not self.sent:
            self.sent = s
            self.relay.send(s)

    def received(self, m: Measurement, run_time: Callable[[], float]) -> Measurement:
        # stamped when read: the read may have waited (for the emulator's lock, for the
        # interpreter) since the runner chose the sample, and a sample sent meanwhile
        # arrived after it
        return m._replace(imu=self.relay.poll(run_time()))

    def stats(self) -> dict:
        return {"imu": self.relay.stats()}

    def close(self) -> None:
        try:
            self.relay.drain()  # what is still on its way is counted (stats after close are complete)
        finally:
            self.relay.close()


class MavlinkPendulumHardware(ThreadedPendulumHardware):
    """The threaded pendulum with its IMU on MAVLink (``MavlinkImu``); ``relay``: the link."""

    name = "pendulum+mavlink"

    def __init__(
        self,
        emulator: VirtualPendulum,
        capture: list,
        relay: ImuRelay,
        limits: Limits | None = None,
        period: float = 1e-3,
        faults: Faults = (),
        phase: float = 0.25,
        time_source: TimeSource = MONOTONIC,
        mount: ImuMount = NO_MOUNT,
    ) -> None:
        hooks = MavlinkImu(relay, emulator.imu_sample)  # the plant's newest: the capture's last
        super().__init__(emulator, capture, limits, period, faults, phase, time_source, hooks, mount)
        self.relay = relay

    @classmethod
    def open(cls, ctx: HardwareContext) -> MavlinkPendulumHardware:
        faults = _faults(ctx)
        seed = (ctx.emulator or PendulumEmulatorConfig()).seed + 1
        imu = imu_config(ctx)
        relay = ImuRelay(ctx.settings.get("mavlink") or "udpin:127.0.0.1:0", faults, seed=seed, source=imu)
        try:
            emu, capture = _at_rest(ctx, relay)
            injector = ImuFaultInjector(faults)
            hw = cls(emu, capture, relay, ctx.limits, ctx.period, injector, ctx.phase, ctx.time_source, imu.mount)
        except BaseException:
            relay.close()
            raise
        relay.link.imu = capture[-1] if capture else None  # the link's newest, on the run's time base
        return hw
