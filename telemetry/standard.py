"""Foxglove's standard messages from the rig's, defined once: the recorder
(``telemetry.recorder``) and the live bridge (``dashboards.foxglove.bridge``) write the
same ones, beside the rig's own streams (which stay as they are).

Per run of a robot (``Standard``), on the topics ``<robot>/<name>`` (``TOPICS``):

* ``tf``: ``foxglove.FrameTransform``, world -> base_link from the robot's planar pose
  (x, y, heading), and the kind's further frames (the pendulum's body tilted about
  base_link's y axis; the arm's links, each turned by its joint angle about z);
* ``pose``: ``foxglove.PoseInFrame``, the pose of the kind's ``pose_frame`` in world;
* ``log``: ``foxglove.Log``, each event (``events``): ERROR for a fault, WARNING for an
  overrun, a refused re-arm or lost telemetry, INFO for the rest (``LEVELS``); the
  message is ``kind: reason: detail``, the name the robot;
* ``scene``: ``foxglove.SceneUpdate``, one entity ``path`` in world with two line strips,
  the reference path and the actual one, at ``path_rate_hz`` of the run's time and at
  most ``path_points`` points each (a point a pose; past that, every other point is
  dropped and a point kept every second pose from then on: the whole path, evenly
  coarser).

The tf and pose messages follow the pulse stream at ``pose_rate_hz`` of the run's time,
the first period at or after each point of the grid k / ``pose_rate_hz`` (not every
period: the 3D panel draws at the screen's rate, and the rig's own streams keep every
period). Where a field has a truth and an estimate, the truth is used when the message
has it (the emulator's), else the estimate, as the run's own tracking does.

A kind says what of its pulse stream places it (``Frames``, registered beside its
message types: ``register``); nothing here names a kind. The messages are encoded with
the foxglove-sdk's own schema classes (protobuf; ``schema()`` gives the MCAP schema
record's name, encoding and data, a FileDescriptorSet).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from telemetry.quaternion import about, product, rotate

#: the standard topics a robot's run gets (``<robot>/<name>``) and their classes in
#: ``foxglove.messages`` (imported where a message is made: the kinds register their
#: frames without loading the SDK)
TOPICS: dict[str, str] = {
    "tf": "FrameTransform",
    "pose": "PoseInFrame",
    "log": "Log",
    "scene": "SceneUpdate",
}
WORLD, BASE = "world", "base_link"
#: an event's kind -> its Log level (``foxglove.messages.LogLevel``; the rest Info)
LEVELS = {
    "fault": "Error",
    "overrun": "Warning",
    "rearm refused": "Warning",
    "telemetry reconnected": "Warning",
}
_SLACK = 1e-6  #: of a grid step: a period's t that is a grid point in decimal is one in binary too
_RGBA = {"reference": (0.6, 0.6, 0.6, 1.0), "actual": (0.1, 0.5, 1.0, 1.0)}


@dataclass(frozen=True)
class Link:
    """A frame turned from its parent by one angle (a revolute joint, the body's tilt):
    its origin ``offset`` m along the parent's x axis, turned ``angle`` about ``axis``."""

    parent: str
    child: str
    angle: tuple[str, ...]  #: the angle's fields, rad, in preference order (the first not null)
    axis: str = "z"  #: "z" or "y"
    offset: float = 0.0  #: m along the parent's x axis
    angle_ref: str = ""  #: the reference angle's field (the reference path of a chain), if any


@dataclass(frozen=True)
class Frames:
    """What of a kind's pulse stream places the robot: its planar pose (fields in
    preference order: truth, then estimate) and reference, and its further frames."""

    stream: str  #: the pulse stream (``state``, ``balance``, ``joints``)
    x: tuple[str, ...] = ()  #: base_link's x in world, m (empty: base_link is world's origin)
    y: tuple[str, ...] = ()
    heading: tuple[str, ...] = ()  #: rad about z
    x_ref: str = ""  #: the reference path's point, m
    y_ref: str = ""
    links: tuple[Link, ...] = ()  #: parents before children, from base_link
    pose_frame: str = BASE  #: the frame whose pose ``pose`` gives and whose origin draws the path


#: pulse stream -> its kind's frames (``register``)
FRAMES: dict[str, Frames] = {}


def register(frames: Frames) -> None:
    """Add a kind's frames (as ``telemetry.schemas.register`` adds its message types)."""
    have = FRAMES.get(frames.stream)
    if have is not None and have != frames:
        raise ValueError(f"stream {frames.stream!r} already has its frames")
    FRAMES[frames.stream] = frames


def schema(name: str) -> tuple[str, str, bytes]:
    """The MCAP schema of standard topic ``name``: (schema name, encoding, data)."""
    import foxglove.messages as fm

    s = getattr(fm, TOPICS[name]).get_schema()
    return s.name, s.encoding, bytes(s.data)


@dataclass(frozen=True)
class StandardConfig:
    """How often and how much of the standard messages (the recorder's and the bridge's
    defaults; ``check`` says what is wrong)."""

    pose_rate_hz: float = 20.0  #: tf and pose messages per second of the run's time
    path_rate_hz: float = 2.0  #: path scenes per second of the run's time
    path_points: int = 500  #: points per line at most (then halved)

    def check(self, where: str = "foxglove schemas") -> None:
        for name in ("pose_rate_hz", "path_rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{where}: {name} {v!r}: must be a number > 0")
        if not (isinstance(self.path_points, int) and self.path_points >= 2):
            raise ValueError(f"{where}: path_points {self.path_points!r}: must be an integer >= 2")


def from_args(args) -> StandardConfig | None:
    """The configuration a command line asks for (``--no-foxglove-schemas``: None; the
    ``--foxglove-*`` options given, the rest the defaults); ``ValueError`` naming the
    option's field and value if it is not one."""
    if not getattr(args, "foxglove_schemas", True):
        return None
    given = {k: getattr(args, k, None) for k in ("pose_rate_hz", "path_rate_hz", "path_points")}
    cfg = StandardConfig(**{k: v for k, v in given.items() if v is not None})
    cfg.check("--foxglove-* options")
    return cfg


def _first(msg: dict, names: tuple[str, ...]) -> float:
    """The first of ``names`` the message has a number for (0 where none: a frame the
    kind does not place)."""
    for n in names:
        v = msg.get(n)
        if v is not None:
            return float(v)
    return 0.0


@dataclass
class Standard:
    """One run's standard messages: ``convert`` a message of the run (its stream and
    decoded fields) stamped ``stamp_ns`` into ``(topic name, encoded message)`` pairs."""

    robot: str
    config: StandardConfig = field(default_factory=StandardConfig)
    next_pose: float = -math.inf  #: the next pose's index on the grid k / pose_rate_hz of the run's time
    next_path: float = -math.inf  #: the next scene's, on k / path_rate_hz
    due_t: float = -math.inf  #: the run's time before which neither is due
    path: dict = field(default_factory=lambda: {"reference": [], "actual": []})  #: foxglove Point3s per line
    stride: dict = field(default_factory=lambda: {"reference": 1, "actual": 1})
    poses_seen: dict = field(default_factory=lambda: {"reference": 0, "actual": 0})

    def __post_init__(self) -> None:
        import foxglove.messages as fm

        self.config.check()
        self.fm = fm

    def _stamp(self, ns: int):
        return self.fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    def _vec(self, v):
        return self.fm.Vector3(x=v[0], y=v[1], z=v[2])

    def _rot(self, q):
        return self.fm.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])

    def convert(self, stream: str, msg: dict, stamp_ns: int) -> list[tuple[str, bytes]]:
        if stream == "events":
            return [("log", self.log(msg, stamp_ns))]
        t = msg["t"]
        if t < self.due_t:  # most periods: nothing due (one comparison)
            return []
        frames = FRAMES.get(stream)
        if frames is None:
            return []
        cfg = self.config
        pose_k = math.floor(t * cfg.pose_rate_hz + _SLACK)  # the grid's last point at or before t
        path_k = math.floor(t * cfg.path_rate_hz + _SLACK)
        out = []
        if pose_k >= self.next_pose:
            self.next_pose = pose_k + 1
            transforms = self.transforms(frames, msg)
            for parent, child, origin, q in transforms:
                out.append(("tf", self.frame_transform(parent, child, origin, q, stamp_ns)))
            origin, q = self.chain(transforms)[frames.pose_frame]
            out.append(
                (
                    "pose",
                    self.fm.PoseInFrame(
                        timestamp=self._stamp(stamp_ns),
                        frame_id=WORLD,
                        pose=self.fm.Pose(position=self._vec(origin), orientation=self._rot(q)),
                    ).encode(),
                )
            )
            self._grow("actual", origin)
            ref = self.reference(frames, msg)
            if ref is not None:
                self._grow("reference", ref)
        if path_k >= self.next_path:
            self.next_path = path_k + 1
            out.append(("scene", self.scene(stamp_ns)))
        self.due_t = min((self.next_pose - _SLACK) / cfg.pose_rate_hz, (self.next_path - _SLACK) / cfg.path_rate_hz)
        return out

    # -------------------------------------------------------------- the pieces
    @staticmethod
    def transforms(frames: Frames, msg: dict) -> list[tuple[str, str, tuple, tuple]]:
        """(parent, child, the child's origin in the parent, its rotation) of every frame."""
        origin = (_first(msg, frames.x), _first(msg, frames.y), 0.0)  # a fixed base: world's origin
        out = [(WORLD, BASE, origin, about("z", _first(msg, frames.heading)))]
        for link in frames.links:
            out.append((link.parent, link.child, (link.offset, 0.0, 0.0), about(link.axis, _first(msg, link.angle))))
        return out

    @classmethod
    def poses(cls, frames: Frames, msg: dict) -> dict[str, tuple[tuple, tuple]]:
        """frame -> (its origin in world, its rotation in world)."""
        return cls.chain(cls.transforms(frames, msg))

    @staticmethod
    def chain(transforms) -> dict[str, tuple[tuple, tuple]]:
        """The frames' poses in world from their transforms (parents first)."""
        poses: dict[str, tuple[tuple, tuple]] = {}
        for parent, child, origin, q in transforms:
            if parent == WORLD:
                poses[child] = (origin, q)
                continue
            p_origin, p_q = poses[parent]
            moved = rotate(p_q, origin)
            poses[child] = ((p_origin[0] + moved[0], p_origin[1] + moved[1], p_origin[2] + moved[2]), product(p_q, q))
        return poses

    @classmethod
    def reference(cls, frames: Frames, msg: dict) -> tuple | None:
        """The reference's point of ``pose_frame`` in world: the planar reference, or the
        links turned by their reference angles; None where the kind has none or the
        message has no number for it (a NaN is published as null)."""
        names = (frames.x_ref, frames.y_ref) if frames.x_ref else tuple(k.angle_ref for k in frames.links)
        if not any(names) or any(msg.get(n) is None for n in names if n):
            return None
        if frames.x_ref:
            return (float(msg[frames.x_ref]), float(msg[frames.y_ref]), 0.0)
        refd = Frames(
            frames.stream,
            links=tuple(Link(k.parent, k.child, (k.angle_ref,), k.axis, k.offset) for k in frames.links),
            pose_frame=frames.pose_frame,
        )
        return cls.poses(refd, msg)[frames.pose_frame][0]

    def frame_transform(self, parent: str, child: str, origin, q, stamp_ns: int) -> bytes:
        return self.fm.FrameTransform(
            timestamp=self._stamp(stamp_ns),
            parent_frame_id=parent,
            child_frame_id=child,
            translation=self._vec(origin),
            rotation=self._rot(q),
        ).encode()

    def log(self, msg: dict, stamp_ns: int) -> bytes:
        text = ": ".join(s for s in (msg["kind"], msg["reason"], msg["detail"]) if s)
        fm = self.fm
        return fm.Log(
            timestamp=self._stamp(stamp_ns),
            level=getattr(fm.LogLevel, LEVELS.get(msg["kind"], "Info")),
            message=text,
            name=self.robot,
            file="",
            line=0,
        ).encode()

    def _grow(self, which: str, point: tuple) -> None:
        """Add a pose's point to a line, every ``stride``-th pose: past ``path_points``
        every other point goes and the stride doubles (the whole path, evenly coarser)."""
        if self.poses_seen[which] % self.stride[which] == 0:
            pts = self.path[which]
            pts.append(self.fm.Point3(x=point[0], y=point[1], z=point[2]))  # made once, drawn at every scene
            if len(pts) > self.config.path_points:
                del pts[1::2]  # the first point stays
                self.stride[which] *= 2
        self.poses_seen[which] += 1

    def scene(self, stamp_ns: int) -> bytes:
        fm = self.fm
        lines = [
            fm.LinePrimitive(
                type=fm.LinePrimitiveLineType.LineStrip,
                thickness=2.0,
                scale_invariant=True,
                points=pts,
                color=fm.Color(r=_RGBA[which][0], g=_RGBA[which][1], b=_RGBA[which][2], a=_RGBA[which][3]),
            )
            for which, pts in self.path.items()
            if pts
        ]
        entity = fm.SceneEntity(
            timestamp=self._stamp(stamp_ns), frame_id=WORLD, id="path", frame_locked=False, lines=lines
        )
        return fm.SceneUpdate(entities=[entity]).encode()


def topic(robot: str, name: str) -> str:
    """A robot's standard topic (``wmr/tf``): the same on the bridge and in a recording."""
    return f"{robot}/{name}"
