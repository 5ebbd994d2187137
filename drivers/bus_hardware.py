"""The robot on its buses (backend ``can+mavlink``): CiA 402 wheel drives over CAN and
an IMU over MAVLink, behind the one hardware interface.

The same backend drives the emulated robot of ``rig emulate`` (its drives are served on
a socketcand server on 127.0.0.1) and a real robot (a socketcand daemon, or a CAN
adapter python-can drives directly: socketcan, pcan, slcan, ...). Settings come from
the scenario's ``[hardware]`` table (``BusSettings``; ``rig control --can-... --mavlink``
override them).

Each period: ``read()`` takes the drives' answer to the last SYNC (waiting at most
``tpdo_wait`` of a period for it; a reading is stamped with the period boundary its SYNC
marked, so a missing answer shows as an older reading, and the watchdog's stale check
decides) and polls the IMU; ``write()`` sends the torque targets in RPDO1 and the SYNC
for the next boundary. A reading is flagged invalid while a drive reports a fault
(statusword or EMCY), a drive's heartbeat is overdue, the CAN receive thread has died,
or a configured IMU is silent or frozen beyond ``imu_timeout_ms``; the watchdog then
holds the motors in the safe state. The IMU is the one source ``[hardware.imu]`` names
(``drivers.imu_config.ImuConfig``: message, system and component id, signing; others
on the link are counted and dropped) and its samples reach the controller turned by
its mount.

The drives stop on their own if this controller dies or hangs (issue 18): the master
produces its heartbeat (``master_node_id``, ``master_heartbeat_ms``) and configures
each drive to watch it (``heartbeat_consumer_ms``) and the SYNC
(``sync_loss_periods``), with the CiA 402 reactions ``abort_connection_option``
(0x6007), ``quick_stop_option`` (0x605A) and ``fault_reaction_option`` (0x605E);
``drive_failsafe = false`` turns all that off for drives that lack the objects.
``_safe_stop()`` (the base class's ``trip()``, from another thread) is
``Cia402Drives.safe_stop``.

Units: the drives' target torque and torque actual are per mille of their rated torque
(0x6076, motor side), current actual per mille of their rated current (0x6075);
``gear_ratio`` and ``gear_efficiency`` (default: the scenario's ``[motor]``) turn motor
torque into wheel torque; position actual is the encoder's count.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

from drivers.imu_config import ImuConfig
from drivers.interface import Command, HardwareContext, HardwareInterface, Limits, Measurement

#: bits on the wire of a standard data frame with n data bytes, without stuffing:
#: SOF, 11-bit id, RTR, IDE, r0, DLC (4), CRC (15) and its delimiter, ACK (2), EOF (7), 3 of intermission
FRAME_BITS_OVERHEAD = 47


@dataclass(frozen=True)
class BusSettings:
    can_interface: str = "socketcand"  #: python-can interface (socketcand, socketcan, pcan, slcan, virtual, ...)
    can_channel: str = "can0"
    can_host: str = "127.0.0.1"  #: socketcand only
    can_port: int = 29536  #: socketcand only
    can_bitrate: int = 1_000_000  #: the bus's bit rate (the load figure refers to it)
    eds: str = ""  #: the drives' EDS ("": the shipped afc-rig-drive.eds)
    node_ids: tuple = (1, 2)  #: (right, left)
    heartbeat_ms: int = 100  #: the drives' heartbeat period, written to 0x1017
    heartbeat_timeout_ms: float = 350.0  #: a heartbeat older than this: the drive is lost
    sdo_timeout_ms: float = 500.0
    tpdo_wait: float = 0.5  #: how long read() waits for the last SYNC's answer, in periods
    mavlink: str = "udpin:127.0.0.1:14550"  #: the IMU's link ("": no IMU)
    mavlink_baud: int = 115200  #: serial links only
    imu_timeout_ms: float = 50.0  #: an IMU sample older than this: the IMU is lost
    imu_start_timeout_ms: float = 1000.0  #: the first IMU sample must come within this at start
    gear_ratio: float = 0.0  #: 0: the scenario's [motor] gear_ratio
    gear_efficiency: float = 0.0  #: 0: the scenario's [motor] gear_efficiency
    drive_failsafe: bool = True  #: the drives stop on their own when they lose this master (the fields below)
    master_node_id: int = 127  #: the master's own node id: its heartbeat is 0x700 + this
    master_heartbeat_ms: int = 50  #: the master's heartbeat period
    heartbeat_consumer_ms: int = 200  #: the drives' consumer time for it (0x1016; 0: not watched)
    sync_loss_periods: int = 10  #: no SYNC for this many periods: the master is lost (0x2101; 0: off)
    abort_connection_option: int = 1  #: 0x6007: 0 no action, 1 fault signal, 2 disable voltage, 3 quick stop
    quick_stop_option: int = 2  #: 0x605A, CiA 402's codes 0-8
    fault_reaction_option: int = 2  #: 0x605E, CiA 402's codes 0-4
    imu: ImuConfig = field(default_factory=ImuConfig)  #: [hardware.imu]: the IMU's mounting and MAVLink source

    #: integer fields with their own ranges (inclusive) and what the values mean
    RANGES: ClassVar[dict[str, tuple[int, int, str]]] = {
        "master_node_id": (1, 127, "a CANopen node id no drive has"),
        "master_heartbeat_ms": (1, 65535, "ms"),
        "heartbeat_consumer_ms": (0, 65535, "ms, 0: the drives do not watch the heartbeat"),
        "sync_loss_periods": (0, 255, "periods, 0: the drives do not watch the SYNC"),
        "abort_connection_option": (0, 3, "CiA 402 0x6007: 0 none, 1 fault signal, 2 disable voltage, 3 quick stop"),
        "quick_stop_option": (0, 8, "CiA 402 0x605A"),
        "fault_reaction_option": (0, 4, "CiA 402 0x605E"),
    }

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any], source: str = "[hardware]") -> BusSettings:
        """From a ``[hardware]`` table (``backend`` aside); errors name the field and value."""
        known = {f.name: f for f in fields(cls)}
        kw = {}
        for key, value in d.items():
            if key == "backend":
                continue
            if key not in known:
                raise ValueError(
                    f"{source}: field 'hardware.{key}': bad value {value!r}: unknown field "
                    f"(known: backend, {', '.join(known)})"
                )
            default = known[key].default
            if key == "imu":
                value = _imu(value, source)
            elif key in cls.RANGES:
                lo, hi, what = cls.RANGES[key]
                if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                    raise ValueError(
                        f"{source}: field 'hardware.{key}': bad value {value!r}: "
                        f"expected an integer {lo}..{hi} ({what})"
                    )
            elif isinstance(default, bool):
                if not isinstance(value, bool):
                    raise ValueError(f"{source}: field 'hardware.{key}': bad value {value!r}: expected true or false")
            elif isinstance(default, tuple):
                ok = (
                    isinstance(value, (list, tuple))
                    and len(value) == 2
                    and all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 127 for v in value)
                )
                if not ok or value[0] == value[1]:
                    raise ValueError(
                        f"{source}: field 'hardware.{key}': bad value {value!r}: "
                        "expected two distinct node ids 1..127 (right, left)"
                    )
                value = tuple(value)
            elif isinstance(default, str):
                if not isinstance(value, str):
                    raise ValueError(f"{source}: field 'hardware.{key}': bad value {value!r}: expected a string")
            else:
                is_int = isinstance(default, int)
                if (
                    isinstance(value, bool)
                    or not isinstance(value, int if is_int else (int, float))
                    or not math.isfinite(value)
                    or value < 0
                    or (value == 0 and default != 0)
                ):
                    raise ValueError(
                        f"{source}: field 'hardware.{key}': bad value {value!r}: expected "
                        f"{'an integer' if is_int else 'a number'} > 0"
                    )
            kw[key] = value
        s = cls(**kw)
        if not 0 < s.tpdo_wait < 1:
            raise ValueError(
                f"{source}: field 'hardware.tpdo_wait': bad value {s.tpdo_wait!r}: "
                "expected a fraction of a period in (0, 1)"
            )
        if s.master_node_id in s.node_ids:
            raise ValueError(
                f"{source}: field 'hardware.master_node_id': bad value {s.master_node_id!r}: "
                f"a drive has it (node_ids {list(s.node_ids)})"
            )
        if s.drive_failsafe and s.heartbeat_consumer_ms and s.heartbeat_consumer_ms <= s.master_heartbeat_ms:
            raise ValueError(
                f"{source}: field 'hardware.heartbeat_consumer_ms': bad value {s.heartbeat_consumer_ms!r}: "
                f"expected more than master_heartbeat_ms ({s.master_heartbeat_ms}), or the drives lose a live master"
            )
        return s

    def failsafe(self):
        """The ``Cia402Drives`` failsafe these settings ask for (None: off)."""
        from drivers.can.master import DriveFailsafe

        if not self.drive_failsafe:
            return None
        return DriveFailsafe(
            consumer_ms=self.heartbeat_consumer_ms,
            sync_loss_periods=self.sync_loss_periods,
            abort_connection=self.abort_connection_option,
            quick_stop=self.quick_stop_option,
            fault_reaction=self.fault_reaction_option,
        )


def _imu(table: Any, source: str) -> ImuConfig:
    """``[hardware.imu]`` as an ``ImuConfig``; errors name the field and value."""
    known = [f.name for f in fields(ImuConfig) if f.init]
    if not isinstance(table, Mapping):
        raise ValueError(f"{source}: field 'hardware.imu': bad value {table!r}: expected a table")
    for key, value in table.items():
        if key not in known:
            raise ValueError(
                f"{source}: field 'hardware.imu.{key}': bad value {value!r}: unknown field (known: {', '.join(known)})"
            )
    try:
        return ImuConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in table.items()})
    except (TypeError, ValueError) as exc:
        raise ValueError(re.sub(r"^field '", f"{source}: field 'hardware.imu.", str(exc))) from None


def frame_bits(dlc: int) -> int:
    return FRAME_BITS_OVERHEAD + 8 * dlc


class BusHardware(HardwareInterface):
    name = "can+mavlink"
    lockstep = False

    def __init__(
        self,
        drives,
        imu=None,
        *,
        settings: BusSettings,
        gear: float,
        limits: Limits | None = None,
        period: float = 1e-3,
    ) -> None:
        """``gear``: motor torque -> wheel torque (ratio x efficiency)."""
        super().__init__(limits, period)
        self.drives, self.imu, self.settings = drives, imu, settings
        self._period_ns = int(round(period * 1e9))
        self._t0_ns = time.perf_counter_ns()
        self._wait_s = settings.tpdo_wait * period
        self._amps = tuple(ma * 1e-6 for ma in drives.rated_current_ma)  # A per per mille
        self._permille = tuple(1e3 / (mnm * 1e-3 * gear) for mnm in drives.rated_torque_mnm)  # per N m at the wheel
        self.problems: dict[str, int] = {}  #: why readings were flagged invalid, counted
        self.first_problems: dict[str, dict] = {}  #: kind -> run times of its first reading and its cause
        self.last_problem = ""
        self._wall0 = time.perf_counter()
        self._t0_mono = time.monotonic()  #: t = 0 on the monotonic clock the master's receive thread stamps

    @classmethod
    def open(cls, ctx: HardwareContext) -> BusHardware:
        from drivers.can.eds import SHIPPED_EDS
        from drivers.can.master import Cia402Drives, open_bus

        s = BusSettings.from_mapping(ctx.settings)
        mp = ctx.emulator.motor
        gear = (s.gear_ratio or mp.gear_ratio) * (s.gear_efficiency or mp.gear_efficiency)
        bus = open_bus(s.can_interface, s.can_channel, bitrate=s.can_bitrate, host=s.can_host, port=s.can_port)
        imu = drives = None
        try:
            drives = Cia402Drives(
                bus,
                s.node_ids,
                s.eds or SHIPPED_EDS,
                period=ctx.period,
                heartbeat_ms=s.heartbeat_ms,
                heartbeat_timeout_s=s.heartbeat_timeout_ms * 1e-3,
                sdo_timeout_s=s.sdo_timeout_ms * 1e-3,
                master_node_id=s.master_node_id,
                master_heartbeat_ms=s.master_heartbeat_ms,
                failsafe=s.failsafe(),
            )
            drives.configure()
            if s.mavlink:
                from drivers.mavlink.link import ImuLink

                imu = ImuLink(s.mavlink, baud=s.mavlink_baud, timeout_s=s.imu_timeout_ms * 1e-3, source=s.imu)
            drives.start()  # enabled, and the sample at t = 0 taken
            if imu is not None:
                imu.wait_first(s.imu_start_timeout_ms * 1e-3)
        except BaseException:
            if imu is not None:
                imu.close()
            if drives is not None:
                drives.close()
            else:
                bus.shutdown()
            raise
        return cls(drives, imu, settings=s, gear=gear, limits=ctx.limits, period=ctx.period)

    def start(self, t0_ns: int) -> None:
        self._t0_ns = t0_ns
        self._wall0 = time.perf_counter()
        self._t0_mono = time.monotonic() - (time.perf_counter_ns() - t0_ns) * 1e-9

    def _read(self) -> Measurement:
        s = self.drives.latest(self._wait_s)
        now = (time.perf_counter_ns() - self._t0_ns) * 1e-9
        problem = self.drives.health()
        sample = None
        if self.imu is not None:
            sample = self.imu.poll(now)
            if problem is None and not self.imu.fresh(now):
                problem = ("imu", "IMU silent or frozen" if sample is not None else "no IMU sample yet")
            sample = self.settings.imu.mount.apply(sample)  # into the robot's frame
        a = self._amps
        m = Measurement(
            s.period_index * self.period,
            (float(s.position[0]), float(s.position[1])),
            (s.current[0] * a[0], s.current[1] * a[1]),
            problem is None,
            imu=sample,
        )
        if problem is not None:
            kind = problem[0]
            self.problems[kind] = self.problems.get(kind, 0) + 1
            self.last_problem = problem[1]
            if kind not in self.first_problems:
                self.first_problems[kind] = {"t": now, "cause_t": self._cause_t(kind), "detail": problem[1]}
        return m

    def ready(self) -> str | None:
        """The drives' health (receive thread, EMCY, a drive in FAULT, a lost heartbeat)
        and the IMU's freshness, before a re-arm."""
        if self.drives.stopped:
            return (
                "the drives were stopped from outside the loop (a hung period, or an e-stop while it hung): "
                "the master's heartbeat is off until they are configured again; start a new run"
            )
        problem = self.drives.health()
        if problem is not None:
            return problem[1]
        now = (time.perf_counter_ns() - self._t0_ns) * 1e-9
        if self.imu is not None and not self.imu.fresh(now):
            return "IMU silent or frozen"
        return None

    def _cause_t(self, kind: str) -> float | None:
        """When the cause of a first invalid reading reached the controller, in run time:
        the EMCY's reception, the last heartbeat, the IMU's last valid sample (None: not
        known, or nothing came). With ``t`` it separates the controller's reaction from
        the bus's and the robot's delays."""
        d = self.drives
        if kind == "emcy":
            stamps = [t for nid, code, t in d.emcy if nid in d.emcy_active and code & 0xFF00]
        elif kind == "heartbeat":
            stamps = [min(d.heartbeat.values())] if d.heartbeat else []
        elif kind == "imu":
            return self.imu.imu.rx if self.imu.imu is not None else None
        else:
            return None
        return max(stamps) - self._t0_mono if stamps else None

    def _write(self, cmd: Command) -> None:
        j = (time.perf_counter_ns() - self._t0_ns) // self._period_ns  # the period under way
        r, l = cmd.torque
        p = self._permille
        self.drives.send((r * p[0], l * p[1]), cmd.enable, max(0, j + 1))

    def hardware_torque_target(self) -> tuple[float, float]:
        """The torques the drives were last told to hold, N m at the wheel."""
        c = self.last_command
        return c.torque if c.enable else (0.0, 0.0)

    def bus_load(self) -> dict:
        """Frames and bits per second on the CAN bus since ``start``, and that load as
        a share of the bit rate (frames as sent, without bit stuffing: a lower bound;
        worst-case stuffing adds up to 20 %); heartbeats: the drives' and the master's."""
        d = self.drives
        wall = max(1e-9, time.perf_counter() - self._wall0)
        lays = d.layouts
        per_sync = sum(
            frame_bits(lay["rpdo1"].size) + frame_bits(lay["tpdo1"].size) + frame_bits(lay["tpdo2"].size)
            for lay in lays
        ) + frame_bits(1)
        n = d.counts["syncs"]
        beats = len(lays) * wall / max(1e-3, self.settings.heartbeat_ms * 1e-3)
        beats += wall / max(1e-3, d.master_heartbeat_ms * 1e-3) if d.master_heartbeat_ms > 0 else 0.0  # the master's
        bits = n * per_sync + beats * frame_bits(1)
        return {
            "frames_per_s": (n * (1 + 3 * len(lays)) + beats) / wall,
            "bits_per_s": bits / wall,
            "load": bits / wall / self.settings.can_bitrate,
            "bitrate": self.settings.can_bitrate,
            "bits_per_period": per_sync,
        }

    def stats(self) -> dict:
        out = {
            **super().stats(),
            "can": self.drives.stats(),
            "bus_load": self.bus_load(),
            "invalid_reasons": dict(self.problems),
            "first_problems": dict(self.first_problems),
            "last_problem": self.last_problem,
        }
        if self.imu is not None:
            out["imu"] = self.imu.stats()
        return out

    @property
    def errors(self) -> tuple:
        """A failing bus: the OS's errors and python-can's (``CanError`` is no OSError)."""
        import can

        return (OSError, can.CanError)

    def _safe_stop(self) -> None:
        """Stop the drives from another thread while the loop may be stuck in the bus
        (``Cia402Drives.safe_stop``: the heartbeat stopped, quick stop and zero torque
        if the send lock comes within 50 ms). Never raises."""
        try:
            self.drives.safe_stop()
        except Exception:
            pass

    def _close(self) -> None:
        try:
            self.drives.close()
        finally:
            if self.imu is not None:
                self.imu.close()
