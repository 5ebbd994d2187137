"""A recording as a ROS 2 bag: the rosbag2 profile of MCAP (a directory with
``metadata.yaml`` and one ``.mcap`` storage file), CDR serialization, standard message
types only, written with ``rosbags`` (imported where used: a heavy dependency).

What every robot's recording gives (its ``events`` stream):

- ``/rosout`` (``rcl_interfaces/msg/Log``): one message per event, its level by the
  event's kind (``LEVELS``: a fault is ERROR, a refused re-arm or an overrun WARN, the
  rest INFO), its logger ``afc_rig.<robot>``, its text ``<kind>: <reason>: <detail>``;
- ``/diagnostics`` (``diagnostic_msgs/msg/DiagnosticArray``): at each event, the run's
  safety state as one ``DiagnosticStatus`` named ``<robot>/safety`` (ERROR while a fault
  is latched, WARN while disarmed, OK once re-armed or armed), the event in its values.

A kind adds its own per-period streams through ``Bag`` and the message builders here
(``odometry``, ``joint_state``, ``imu``): ``rig/robots/<kind>/ros2.py``. Topics are
``/<robot>/...`` (docs/ros2.md lists them); frames ``odom`` -> ``base_link`` as REP-105
names them.

Time: every header stamp and every bag timestamp is Unix time, the run's start plus the
message's ``t`` (``Stamps``). The start is the ``loop`` stream's ``t0_unix_ns`` (a
real-time run's t = 0 on the wall clock); a recording without one (a lockstep run:
simulated time) takes the run id's UTC start time (``telemetry.session.new_run_id``, to
the millisecond), and one without a run id the epoch (said: ``stamps_from``).
"""

from __future__ import annotations

import calendar
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from telemetry.quaternion import about
from telemetry.replay import iter_stream

DISTRO = "ROS2_HUMBLE"  #: the typestore the message definitions come from (rosbags.typesys.Stores)
BAG_VERSION: Literal[8] = 8  #: the rosbag2 metadata version written (rosbags writes 8 or 9)

DEBUG, INFO, WARN, ERROR, FATAL = 10, 20, 30, 40, 50  #: rcl_interfaces/msg/Log's levels
#: an event's level on /rosout by its kind (the rest INFO)
LEVELS = {
    "fault": ERROR,
    "final write failed": ERROR,
    "rearm refused": WARN,
    "overrun": WARN,
    "recorder lost": WARN,
    "telemetry reconnected": WARN,
    "disarmed": WARN,
}
DIAG_OK, DIAG_WARN, DIAG_ERROR = 0, 1, 2  #: diagnostic_msgs/msg/DiagnosticStatus's levels

#: a covariance whose element 0 is -1: "no estimate" (sensor_msgs/msg/Imu's convention,
#: REP-145); all zeros is "estimate given, covariance unknown"
NO_ESTIMATE = (-1.0,) + (0.0,) * 8
UNKNOWN_COVARIANCE = (0.0,) * 9


class ExportError(RuntimeError):
    """The bag cannot be written (its directory exists, a write failed)."""


# ------------------------------------------------------------------ time
def run_start_ns(loop_rows: list[dict], run: str | None) -> tuple[int, str]:
    """(the run's t = 0 as Unix ns, where it came from): the first ``loop`` message's
    ``t0_unix_ns``, else the run id's UTC start (``YYYYmmddTHHMMSS.mmmZ-xxxx``), else 0."""
    for m in loop_rows:
        if m.get("t0_unix_ns"):
            return int(m["t0_unix_ns"]), "loop t0_unix_ns"
    if run:
        try:
            stamp, ms = run.split("-", 1)[0].rstrip("Z").split(".")
            s = calendar.timegm(time.strptime(stamp, "%Y%m%dT%H%M%S"))
            return (s * 1000 + int(ms)) * 1_000_000, "run id"
        except ValueError:
            pass
    return 0, "none (the epoch)"


@dataclass(frozen=True)
class Stamps:
    """A run's message times as Unix ns: ``t0_ns + t``."""

    t0_ns: int
    source: str

    def __call__(self, t: float) -> int:
        return self.t0_ns + round(t * 1e9)


# ------------------------------------------------------------------ the bag
@dataclass
class Bag:
    """A rosbag2 bag being written: ``topic`` declares a topic of a standard type (once),
    ``write`` serializes a message (built by the builders below) to CDR at its stamp.
    ``counts``: messages written per topic."""

    path: Path
    robot: str
    typestore: Any = None
    writer: Any = None
    connections: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)
    types: dict = field(default_factory=dict)

    def __enter__(self) -> Bag:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.errors import WriterError
        from rosbags.typesys import Stores, get_typestore

        self.typestore = get_typestore(getattr(Stores, DISTRO))
        try:
            self.writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
        except (WriterError, OSError) as exc:
            raise ExportError(f"cannot write {self.path}: {exc}") from None
        return self

    def __exit__(self, exc_type, *_) -> None:
        if exc_type is None:
            self.writer.close()
        else:  # no metadata for a bag cut short: the caller removes it
            self.writer.abort()

    def msg(self, msgtype: str, **fields):
        """A message of a standard type (``std_msgs/msg/Header``...) from its fields."""
        return self.typestore.types[msgtype](**fields)

    def topic(self, name: str, msgtype: str) -> None:
        if name not in self.connections:
            self.connections[name] = self.writer.add_connection(name, msgtype, typestore=self.typestore)
            self.counts[name], self.types[name] = 0, msgtype

    def write(self, name: str, stamp_ns: int, message) -> None:
        conn = self.connections[name]
        self.writer.write(conn, stamp_ns, self.typestore.serialize_cdr(message, conn.msgtype))
        self.counts[name] += 1

    def set_custom_data(self, key: str, value: str) -> None:
        self.writer.set_custom_data(key, value)

    # ------------------------------------------------------------ builders
    def header(self, stamp_ns: int, frame_id: str):
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        stamp = self.msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)
        return self.msg("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)

    def vector(self, x: float, y: float, z: float):
        return self.msg("geometry_msgs/msg/Vector3", x=num(x), y=num(y), z=num(z))

    def quaternion(self, q: tuple[float, float, float, float]):
        return self.msg("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3])


def num(v) -> float:
    """A recorded number (null: NaN, as the rig's JSON writes NaN)."""
    return math.nan if v is None else float(v)


def _array(values):
    return np.asarray([num(v) for v in values], dtype=np.float64)


def odometry(
    bag: Bag,
    stamp_ns: int,
    x: float | None,
    y: float | None,
    yaw: float | None,
    twist: tuple | None,
    *,
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
):
    """``nav_msgs/msg/Odometry``: the planar pose (x, y, yaw) of ``child_frame_id`` in
    ``frame_id`` and, where known, its twist (vx, vy, wz) in ``child_frame_id``'s axes;
    an unknown twist is zeros with covariance element 0 at -1 (as the Imu's convention).
    The pose's covariance is all zeros: unknown."""
    pose = bag.msg(
        "geometry_msgs/msg/Pose",
        position=bag.msg("geometry_msgs/msg/Point", x=num(x), y=num(y), z=0.0),
        orientation=bag.quaternion(about("z", num(yaw))),
    )
    vx, vy, wz = twist if twist is not None else (0.0, 0.0, 0.0)
    tw_cov = np.zeros(36)
    if twist is None:
        tw_cov[0] = -1.0
    return bag.msg(
        "nav_msgs/msg/Odometry",
        header=bag.header(stamp_ns, frame_id),
        child_frame_id=child_frame_id,
        pose=bag.msg("geometry_msgs/msg/PoseWithCovariance", pose=pose, covariance=np.zeros(36)),
        twist=bag.msg(
            "geometry_msgs/msg/TwistWithCovariance",
            twist=bag.msg("geometry_msgs/msg/Twist", linear=bag.vector(vx, vy, 0.0), angular=bag.vector(0.0, 0.0, wz)),
            covariance=tw_cov,
        ),
    )


def joint_state(bag: Bag, stamp_ns: int, names, position=(), velocity=(), effort=()):
    """``sensor_msgs/msg/JointState``: each array empty where the recording has none."""
    return bag.msg(
        "sensor_msgs/msg/JointState",
        header=bag.header(stamp_ns, ""),
        name=list(names),
        position=_array(position),
        velocity=_array(velocity),
        effort=_array(effort),
    )


def imu(bag: Bag, stamp_ns: int, frame_id: str, orientation, orientation_cov, gyro, accel):
    """``sensor_msgs/msg/Imu``: the orientation (x, y, z, w; None: no estimate, REP-145's
    -1), the angular rate (rad/s) and specific force (m/s^2) in the sensor's axes, their
    covariances unknown (zeros)."""
    return bag.msg(
        "sensor_msgs/msg/Imu",
        header=bag.header(stamp_ns, frame_id),
        orientation=bag.quaternion(orientation if orientation is not None else (0.0, 0.0, 0.0, 1.0)),
        orientation_covariance=np.asarray(NO_ESTIMATE if orientation is None else orientation_cov, dtype=np.float64),
        angular_velocity=bag.vector(*gyro),
        angular_velocity_covariance=np.asarray(UNKNOWN_COVARIANCE, dtype=np.float64),
        linear_acceleration=bag.vector(*accel),
        linear_acceleration_covariance=np.asarray(UNKNOWN_COVARIANCE, dtype=np.float64),
    )


# ------------------------------------------------------------------ events
ROSOUT, DIAGNOSTICS = "/rosout", "/diagnostics"


def event_level(kind: str) -> int:
    return LEVELS.get(kind, INFO)


def write_events(bag: Bag, stamps: Stamps, events: list[dict]) -> None:
    """Each event on /rosout (a Log) and the safety state after it on /diagnostics."""
    if not events:
        return
    bag.topic(ROSOUT, "rcl_interfaces/msg/Log")
    bag.topic(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray")
    logger = f"afc_rig.{bag.robot}"
    state, said = DIAG_OK, "ok"
    for e in events:
        ns = stamps(e["t"])
        sec, nanosec = divmod(ns, 1_000_000_000)
        stamp = bag.msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec)
        text = ": ".join(s for s in (e["kind"], e["reason"], e["detail"]) if s)
        bag.write(
            ROSOUT,
            ns,
            bag.msg(
                "rcl_interfaces/msg/Log",
                stamp=stamp,
                level=event_level(e["kind"]),
                name=logger,
                msg=text,
                file="",
                function="",
                line=0,
            ),
        )
        if e["kind"] == "fault":
            state, said = DIAG_ERROR, f"latched: {e['reason']}"
        elif e["kind"] == "disarmed":
            state, said = DIAG_WARN, "disarmed"
        elif e["kind"] in ("rearmed", "armed"):
            state, said = DIAG_OK, e["kind"]
        values = [
            bag.msg("diagnostic_msgs/msg/KeyValue", key=k, value=str(e[k])) for k in ("kind", "reason", "period", "t")
        ]
        status = bag.msg(
            "diagnostic_msgs/msg/DiagnosticStatus",
            level=state,
            name=f"{bag.robot}/safety",
            message=said,
            hardware_id=bag.robot,
            values=values,
        )
        array = bag.msg("diagnostic_msgs/msg/DiagnosticArray", header=bag.header(ns, ""), status=[status])
        bag.write(DIAGNOSTICS, ns, array)


# ------------------------------------------------------------------ a recording
class Streams:
    """One run's streams of a recording, read through the intake (``telemetry.replay``)
    one message at a time (memory flat whatever the recording's length):
    ``streams(name)`` iterates over a stream's decoded messages, ``counts`` what each
    stream gave and skipped once read through, ``document`` the run's scenario document
    (its config message; {} if none). ``resolve`` fixes the robot and the run first."""

    def __init__(self, path, robot: str | None = None, run: str | None = None) -> None:
        self.path, self.robot, self.run = path, robot, run
        self.counts: dict[str, dict] = {}

    def __call__(self, stream: str):
        counts = self.counts.setdefault(stream, {})
        yield from iter_stream(self.path, stream, self.robot, self.run, counts)

    def resolve(self, stream: str) -> None:
        """Read ``stream`` through (a recording with several robots or runs of it, and
        none named, is a ValueError here, before anything is written) and take its
        robot and run for the rest; ValueError if it has no message."""
        for _ in self(stream):
            pass
        counts = self.counts[stream]
        if not counts["messages"]:
            robot = f" for robot {self.robot!r}" if self.robot else ""
            raise ValueError(
                f"{self.path}: no {stream} messages{robot}" + (f" in run {self.run!r}" if self.run else "")
            )
        self.robot, self.run = counts["robot"], counts["run"]

    @property
    def config(self) -> dict:
        rows = list(self("config"))
        return rows[0] if rows else {}

    @property
    def document(self) -> dict:
        doc = self.config.get("document")
        return doc if isinstance(doc, dict) else {}


def export(path, out: Path, stream: str, convert, robot: str | None = None, run: str | None = None) -> dict:
    """Write the run of ``robot`` (and ``run``) in the recording ``path`` as a rosbag2
    bag in the directory ``out`` (which must not exist): the kind's pulse ``stream``
    first (it names the robot and the run), then ``convert(bag, stamps, streams)`` (the
    kind's topics), then the events (/rosout, /diagnostics). What it wrote and skipped."""
    streams = Streams(path, robot, run)
    streams.resolve(stream)
    start_ns, source = run_start_ns(list(streams("loop")), streams.run)
    stamps = Stamps(start_ns, source)
    cfg = streams.config
    with Bag(out, streams.robot or "robot") as bag:
        convert(bag, stamps, streams)
        write_events(bag, stamps, list(streams("events")))
        for k, v in (
            ("recording", str(path)),
            ("robot", streams.robot),
            ("run", streams.run),
            ("scenario", cfg.get("scenario")),
            ("controller", cfg.get("controller")),
            ("clock", cfg.get("clock")),
            ("t0_unix_ns", str(start_ns)),
            ("stamps_from", source),
        ):
            if v is not None:
                bag.set_custom_data(f"afc_rig.{k}", str(v))
    skipped: dict[str, int] = {}
    for c in streams.counts.values():
        for why, n in c["refused"].items():
            skipped[why] = skipped.get(why, 0) + n
    return {
        "bag": str(out),
        "storage": "mcap",
        "serialization": "cdr",
        "distro": DISTRO.split("_", 1)[1].lower(),
        "robot": streams.robot,
        "run": streams.run,
        "t0_unix_ns": start_ns,
        "stamps_from": source,
        "topics": {t: {"type": bag.types[t], "messages": n} for t, n in bag.counts.items()},
        "messages": sum(bag.counts.values()),
        "streams": {
            name: {k: c[k] for k in ("messages", "refused", "refused_keys", "sequence_gaps")}
            for name, c in streams.counts.items()
        },
        "skipped": {"messages": sum(skipped.values()), "by_why": skipped},
    }
