"""Faults the emulator injects at given times, so the rig's reactions can be tested
the way users test their own (scenario ``[[fault]]`` tables).

Sensor faults change what ``read()`` returns; the motor stall changes the physics:

=================  ==========================================================  ==================
kind               effect                                                      fields
=================  ==========================================================  ==================
``stale``          readings stop updating: the last one before ``t_start`` is   t_start, duration_s
                   returned, with its old timestamp
``nan``            the ``sensor`` ("encoder" or "current") of ``wheel`` reads    t_start, duration_s,
                   NaN                                                         sensor, wheel
``encoder_jump``   the encoder of ``wheel`` jumps by ``counts`` (and stays      t_start, counts, wheel
                   offset), as after a lost connector or EMI
``current_spike``  the current sensor of ``wheel`` reads ``current_a``           t_start, duration_s,
                                                                               current_a, wheel
``motor_stall``    the wheel is jammed: its speed is held at zero while the     t_start, duration_s,
                   motor keeps driving current into it                         wheel
=================  ==========================================================  ==================

``wheel`` is "right", "left" or "both" (default "right"); ``duration_s`` defaults to
``inf`` (until the end of the run). Windows are half-open, ``t_start <= t < t_start +
duration_s``, on the emulator's time. The runtime's own faults are applied by the loop,
not here: ``overrun`` (each period's work takes ``delay_ms`` longer, for
``duration_s``), ``estop`` (the emergency stop is pressed at ``t_start``) and ``hang``
(the period at ``t_start`` blocks for ``duration_s`` of wall time before its write, as
a driver call that hangs: the last command stays applied until the supervisor acts).

Bus faults are the emulated robot's, on its protocols (``rig emulate``; an in-process
emulator has no bus and ignores them). ``node`` is a drive's node id (0: every drive);
``count`` frames from ``t_start`` on:

===================  ========================================================  ===================
kind                 effect                                                    fields
===================  ========================================================  ===================
``can_lost``         the drives' next ``count`` TPDO frames are not sent         t_start, count, node
``can_late``         ... are sent ``delay_ms`` late                             t_start, count, node,
                                                                               delay_ms
``can_corrupt``      ... are sent one byte short (a wrong DLC)                  t_start, count, node
``drive_silent``     the drive stops answering: no PDOs, heartbeats or EMCY     t_start, node
``drive_emcy``       the drive faults: FAULT in its statusword and an EMCY       t_start, node, emcy
                     (``emcy``: "overcurrent", "sensor" or "general")
``mavlink_garbage``  ``garbage_bytes`` random bytes after every IMU message      t_start, duration_s,
                                                                               garbage_bytes
``mavlink_crc``      the next ``count`` IMU messages with a broken CRC           t_start, count
===================  ========================================================  ===================

IMU faults (robots with an IMU: the pendulum): ``imu_nan`` (its samples read NaN),
``imu_frozen`` (its samples stop updating: the last one before ``t_start`` stays, with its
old receive time), ``imu_saturation`` (the accelerometer's x axis reads ``accel_ms2``, as a
sensor at full scale does), ``imu_gyro_stuck`` (the gyro's pitch-rate axis, z, holds the
value it read at ``t_start`` while the others move), ``imu_gyro_bias`` (``gyro_rad_s`` is
added to the gyro's z axis, a bias step); each for ``duration_s`` from ``t_start``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from drivers.can.cia402 import EMCY_CODES
from drivers.interface import Measurement

SENSOR_KINDS = ("stale", "nan", "encoder_jump", "encoder_frozen", "current_spike")
PLANT_KINDS = ("motor_stall",)
RUNTIME_KINDS = ("overrun", "estop", "hang")
IMU_KINDS = ("imu_nan", "imu_frozen", "imu_saturation", "imu_gyro_stuck", "imu_gyro_bias")
BUS_KINDS = ("can_lost", "can_late", "can_corrupt", "drive_silent", "drive_emcy", "mavlink_garbage", "mavlink_crc")
HANG_MAX_S = 3600.0  #: the longest hang a scenario may inject (a run must end)
KINDS = SENSOR_KINDS + PLANT_KINDS + RUNTIME_KINDS + BUS_KINDS + IMU_KINDS
#: the arm names its joints as the WMR its wheels: joint1 is the first channel, joint2 the second
WHEELS = {
    "right": (True, False),
    "left": (False, True),
    "both": (True, True),
    "joint1": (True, False),
    "joint2": (False, True),
}
#: the fields each kind's table takes (beside ``kind``)
FIELDS = {
    "stale": ("t_start", "duration_s"),
    "nan": ("t_start", "duration_s", "sensor", "wheel"),
    "encoder_jump": ("t_start", "counts", "wheel"),
    "encoder_frozen": ("t_start", "duration_s", "wheel"),
    "current_spike": ("t_start", "duration_s", "current_a", "wheel"),
    "motor_stall": ("t_start", "duration_s", "wheel"),
    "overrun": ("t_start", "duration_s", "delay_ms"),
    "estop": ("t_start",),
    "hang": ("t_start", "duration_s"),
    "can_lost": ("t_start", "count", "node"),
    "can_late": ("t_start", "count", "node", "delay_ms"),
    "can_corrupt": ("t_start", "count", "node"),
    "drive_silent": ("t_start", "node"),
    "drive_emcy": ("t_start", "node", "emcy"),
    "mavlink_garbage": ("t_start", "duration_s", "garbage_bytes"),
    "mavlink_crc": ("t_start", "count"),
    "imu_nan": ("t_start", "duration_s"),
    "imu_frozen": ("t_start", "duration_s"),
    "imu_saturation": ("t_start", "duration_s", "accel_ms2"),
    "imu_gyro_stuck": ("t_start", "duration_s"),
    "imu_gyro_bias": ("t_start", "duration_s", "gyro_rad_s"),
}


@dataclass(frozen=True)
class Fault:
    kind: str
    t_start: float
    duration_s: float = math.inf
    wheel: str = "right"
    sensor: str = "encoder"  #: nan only
    counts: float = 0.0  #: encoder_jump only
    current_a: float = 0.0  #: current_spike only
    delay_ms: float = 0.0  #: overrun, can_late
    node: int = 0  #: bus faults: the drive's node id (0: every drive)
    count: int = 1  #: bus faults: frames or messages affected
    emcy: str = "general"  #: drive_emcy: the error (cia402.EMCY_CODES)
    garbage_bytes: int = 0  #: mavlink_garbage
    accel_ms2: float = 0.0  #: imu_saturation: what the accelerometer's x axis reads
    gyro_rad_s: float = 0.0  #: imu_gyro_bias: added to the gyro's z axis

    def hits(self, node: int) -> bool:
        return self.node in (0, node)

    @property
    def t_end(self) -> float:
        return self.t_start + self.duration_s

    def active(self, t: float) -> bool:
        return self.t_start <= t < self.t_end

    def describe(self) -> str:
        extra = {
            "nan": f" {self.wheel} {self.sensor}",
            "encoder_jump": f" {self.wheel} {self.counts:+g} counts",
            "encoder_frozen": f" {self.wheel}",
            "current_spike": f" {self.wheel} {self.current_a:g} A",
            "motor_stall": f" {self.wheel}",
            "overrun": f" +{self.delay_ms:g} ms",
            "can_late": f" +{self.delay_ms:g} ms",
            "drive_emcy": f" {self.emcy}",
            "imu_gyro_bias": f" {self.gyro_rad_s:+g} rad/s",
        }.get(self.kind, "")
        if self.kind in BUS_KINDS and "node" in FIELDS[self.kind]:
            extra += f" node {self.node or 'all'}"
        if "count" in FIELDS[self.kind]:
            extra += f" x{self.count}"
        until = "" if math.isinf(self.duration_s) else f" for {self.duration_s:g} s"
        return f"{self.kind}{extra} at {self.t_start:g} s{until}"


def _err(source: str, field: str, value: Any, why: str) -> ValueError:
    return ValueError(f"{source}: field {field!r}: bad value {value!r}: {why}")


def _number(d: Mapping, source: str, key: str, default=None, *, positive=False, allow_inf=False) -> float:
    if key not in d:
        if default is None:
            raise _err(source, key, None, "required field is missing")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise _err(source, key, v, "expected a finite number")
    if v < 0 or (positive and v == 0):
        raise _err(source, key, v, "must be > 0" if positive else "must be >= 0")
    return float(v)


def _int(d: Mapping, source: str, key: str, default, lo: int, hi: int) -> int:
    if key not in d:
        if default is None:
            raise _err(source, key, None, "required field is missing")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise _err(source, key, v, f"expected an integer {lo}..{hi}")
    return v


def from_mapping(d: Mapping[str, Any], source: str) -> Fault:
    """One ``[[fault]]`` table; errors name the source, the field and the value."""
    if not isinstance(d, Mapping):
        raise _err(source, "fault", d, "expected a table")
    kind = d.get("kind")
    if kind not in KINDS:
        raise _err(source, "kind", kind, f"expected one of {', '.join(KINDS)}")
    allowed = ("kind",) + FIELDS[kind]
    for key, value in d.items():
        if key not in allowed:
            raise _err(source, key, value, f"unknown field for kind {kind!r} (allowed: {', '.join(allowed)})")
    kw: dict[str, Any] = {"kind": kind, "t_start": _number(d, source, "t_start")}
    if "duration_s" in FIELDS[kind]:
        kw["duration_s"] = _number(d, source, "duration_s", math.inf, positive=True, allow_inf=True)
    if "wheel" in FIELDS[kind]:
        wheel = d.get("wheel", "right")
        if wheel not in WHEELS:
            raise _err(
                source, "wheel", wheel, "expected 'right', 'left' or 'both' (an arm: 'joint1', 'joint2' or 'both')"
            )
        kw["wheel"] = wheel
    if kind == "nan":
        sensor = d.get("sensor", "encoder")
        if sensor not in ("encoder", "current"):
            raise _err(source, "sensor", sensor, "expected 'encoder' or 'current'")
        kw["sensor"] = sensor
    elif kind == "encoder_jump":
        v = d.get("counts")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v == 0:
            raise _err(source, "counts", v, "expected a non-zero finite number of counts")
        kw["counts"] = float(v)
    elif kind == "current_spike":
        v = d.get("current_a")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise _err(source, "current_a", v, "expected a finite current, A")
        kw["current_a"] = float(v)
    if "node" in FIELDS[kind]:
        kw["node"] = _int(d, source, "node", 0, 0, 127)
    if "count" in FIELDS[kind]:
        kw["count"] = _int(d, source, "count", 1, 1, 10**6)
    if kind == "can_late":
        kw["delay_ms"] = _number(d, source, "delay_ms", positive=True)
    elif kind == "drive_emcy":
        emcy = d.get("emcy", "general")
        if emcy not in EMCY_CODES:
            raise _err(source, "emcy", emcy, f"expected one of {', '.join(EMCY_CODES)}")
        kw["emcy"] = emcy
    elif kind == "imu_saturation":
        kw["accel_ms2"] = _number(d, source, "accel_ms2", positive=True)
    elif kind == "imu_gyro_bias":
        v = d.get("gyro_rad_s")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v == 0:
            raise _err(source, "gyro_rad_s", v, "expected a non-zero finite rate, rad/s")
        kw["gyro_rad_s"] = float(v)
    elif kind == "mavlink_garbage":
        kw["garbage_bytes"] = _int(d, source, "garbage_bytes", None, 1, 4096)
    elif kind == "overrun":
        kw["delay_ms"] = _number(d, source, "delay_ms", positive=True)
        if "duration_s" not in d:
            raise _err(source, "duration_s", None, "required for an overrun (how long the loop is slowed)")
    elif kind == "hang":
        if not 0 < kw["duration_s"] <= HANG_MAX_S:
            raise _err(source, "duration_s", d.get("duration_s"), f"required for a hang: 0 < s <= {HANG_MAX_S:g}")
    return Fault(**kw)


def from_mappings(tables: Sequence[Mapping[str, Any]], source: str) -> tuple[Fault, ...]:
    if isinstance(tables, Mapping):
        tables = [tables]
    if not isinstance(tables, (list, tuple)):
        raise _err(source, "fault", tables, "expected [[fault]] tables")
    return tuple(from_mapping(t, f"{source}[{k}]") for k, t in enumerate(tables))


class FaultInjector:
    """Applies the sensor and plant faults of a run to the emulator."""

    def __init__(self, faults: Sequence[Fault]) -> None:
        self.sensor = tuple(f for f in faults if f.kind in SENSOR_KINDS)
        self.stalls = tuple(f for f in faults if f.kind in PLANT_KINDS)
        self._held: Measurement | None = None  # the last good reading before a stale fault
        self._last: Measurement | None = None
        self._frozen: dict[int, tuple] = {}  # encoder_frozen: the counts its encoders stopped at

    def __bool__(self) -> bool:
        return bool(self.sensor or self.stalls)

    def on_read(self, m: Measurement) -> Measurement:
        t = m.t
        stale = False
        (cr, cl), (ir, il) = m.encoder_counts, m.current
        for f in self.sensor:
            if f.kind == "encoder_jump":
                if t >= f.t_start:
                    r, l = WHEELS[f.wheel]
                    cr += f.counts if r else 0.0
                    cl += f.counts if l else 0.0
                continue
            if not f.active(t):
                continue
            r, l = WHEELS[f.wheel]
            if f.kind == "stale":
                stale = True
            elif f.kind == "nan":
                if f.sensor == "encoder":
                    cr, cl = (math.nan if r else cr), (math.nan if l else cl)
                else:
                    ir, il = (math.nan if r else ir), (math.nan if l else il)
            elif f.kind == "current_spike":
                ir, il = (f.current_a if r else ir), (f.current_a if l else il)
            elif f.kind == "encoder_frozen":  # the reading stays fresh; its counts stop moving
                held = self._frozen.setdefault(id(f), (cr, cl))
                cr, cl = (held[0] if r else cr), (held[1] if l else cl)
        if stale:
            if self._held is None:
                self._held = self._last or m
            return self._held
        self._held = None
        out = m._replace(encoder_counts=(cr, cl), current=(ir, il))
        self._last = out
        return out

    def stalled(self, t: float) -> tuple[bool, bool]:
        """Which wheels are jammed at time t."""
        r = l = False
        for f in self.stalls:
            if f.active(t):
                fr, fl = WHEELS[f.wheel]
                r, l = r or fr, l or fl
        return r, l


MAVLINK_KINDS = ("mavlink_garbage", "mavlink_crc")


class MavlinkFaults:
    """The scenario's MAVLink faults on an IMU's messages as they are sent (``apply``,
    at the sender's time ``t``): ``mavlink_crc`` breaks the CRC of the next ``count``
    messages from ``t_start``, ``mavlink_garbage`` appends ``garbage_bytes`` random bytes
    to every message in its window. Counted (``counts``)."""

    def __init__(self, faults: Sequence[Fault], seed: int = 0) -> None:

        self.faults = tuple(f for f in faults if f.kind in MAVLINK_KINDS)
        self._left = {id(f): f.count for f in self.faults}
        self._rng = np.random.default_rng(seed)
        self.counts = {"mavlink_bad_crc": 0, "mavlink_garbage_bytes": 0}

    def apply(self, msg: bytes, t: float) -> bytes:
        for f in self.faults:
            if f.kind == "mavlink_crc" and t >= f.t_start and self._left[id(f)] > 0:
                self._left[id(f)] -= 1
                self.counts["mavlink_bad_crc"] += 1
                msg = msg[:-1] + bytes([msg[-1] ^ 0xFF])
            elif f.kind == "mavlink_garbage" and f.active(t):
                msg += self._rng.integers(0, 256, f.garbage_bytes, dtype="uint8").tobytes()
                self.counts["mavlink_garbage_bytes"] += f.garbage_bytes
        return msg


class ImuFaultInjector(FaultInjector):
    """``FaultInjector`` plus the IMU faults, on ``Measurement.imu`` (an ``ImuSample``)."""

    def __init__(self, faults: Sequence[Fault]) -> None:
        super().__init__(faults)
        self.imu = tuple(f for f in faults if f.kind in IMU_KINDS)
        self._frozen = None
        self._stuck: dict[int, float] = {}  # imu_gyro_stuck: the z rate each fault holds

    def __bool__(self) -> bool:
        return bool(self.imu) or super().__bool__()

    def on_read(self, m: Measurement) -> Measurement:
        m = super().on_read(m) if (self.sensor or self.stalls) else m
        s = m.imu
        if s is None or not self.imu:
            return m
        frozen = False
        for f in self.imu:
            if not f.active(m.t):
                continue
            if f.kind == "imu_frozen":
                frozen = True
            elif f.kind == "imu_nan":
                s = replace(s, accel=(math.nan,) * 3, gyro=(math.nan,) * 3, valid=False)
            elif f.kind == "imu_gyro_stuck":
                s = replace(s, gyro=(*s.gyro[:2], self._stuck.setdefault(id(f), s.gyro[2])))
            elif f.kind == "imu_gyro_bias":
                s = replace(s, gyro=(*s.gyro[:2], s.gyro[2] + f.gyro_rad_s))
            else:
                s = replace(s, accel=(f.accel_ms2, *s.accel[1:]))
        if frozen:
            self._frozen = self._frozen or s
            s = self._frozen
        else:
            self._frozen = None
        return m._replace(imu=s)
