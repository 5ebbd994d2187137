"""(x, y, z, w) quaternions for the standard messages a recording is written as, defined
once: Foxglove's (``telemetry.standard``) and ROS 2's (``telemetry.ros2``)."""

from __future__ import annotations

import math

Quaternion = tuple[float, float, float, float]


def about(axis: str, angle: float) -> Quaternion:
    """A turn by ``angle`` (rad) about ``axis``, "z" or "y"."""
    s, c = math.sin(angle / 2), math.cos(angle / 2)
    return (0.0, s, 0.0, c) if axis == "y" else (0.0, 0.0, s, c)


def product(p, q) -> Quaternion:
    """The Hamilton product p q (the rotation q, then p)."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return (
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
        pw * qw - px * qx - py * qy - pz * qz,
    )


def rotate(q, v) -> tuple[float, float, float]:
    """``v`` turned by the unit quaternion ``q``."""
    x, y, z, _ = product(product(q, (*v, 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return x, y, z
