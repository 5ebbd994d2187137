"""The WMR's recording in a ROS 2 bag (``telemetry.ros2``; docs/ros2.md): its ``state``
stream as

- ``/<robot>/odom`` (``nav_msgs/msg/Odometry``, ``odom`` -> ``base_link``): the
  controller's estimate (x_est, y_est, phi_est) of the tracked point C (``base_link`` is
  at C, d ahead of the axle midpoint, x forward), its twist in C's axes from the wheel
  speeds (Eq. 26-27: v = r (w_r + w_l) / 2, omega = r (w_r - w_l) / (2 b); C moves at
  (v, d omega)) with the scenario's [robot] r, b, d (the run's config message; no config:
  the twist unknown);
- ``/<robot>/ground_truth/odom``: the emulator's truth (x_true, y_true, phi_true), where
  recorded; its twist unknown (not recorded);
- ``/<robot>/reference/odom``: the reference (x_ref, y_ref, phi_ref), twist unknown;
- ``/<robot>/joint_states`` (``sensor_msgs/msg/JointState``, the wheels by their
  interface names): velocity the wheel speeds (Eq. 51), effort the measured torque
  Kt i (what the motors applied); no position (the state stream carries none);
- ``/<robot>/joint_commands`` (``JointState``, effort only): the commanded torques
  after the limits.

A wheel torque is a joint's effort, not a wrench: no ``WrenchStamped``.
"""

from __future__ import annotations

from dataclasses import fields

from controller.models.wmr import WMRModel, WMRParams
from controller.wmr.schemes import INTERFACES
from telemetry.ros2 import Bag, Stamps, Streams, joint_state, odometry

ODOMETRY, JOINT_STATE = "nav_msgs/msg/Odometry", "sensor_msgs/msg/JointState"


def twist_of(document: dict):
    """(w_r, w_l) -> C's twist (vx, vy, wz) in its own axes, for the robot the scenario
    document describes; None without a document (unknown geometry)."""
    if not document:
        return None
    given = document.get("robot")
    if not isinstance(given, dict):
        given = {}
    names = {f.name for f in fields(WMRParams)}
    try:
        model = WMRModel(WMRParams(**{k: float(v) for k, v in given.items() if k in names}))
    except (TypeError, ValueError):
        return None

    def twist(w_r: float | None, w_l: float | None):
        if w_r is None or w_l is None:
            return None
        v, om = model.body_velocity(w_r, w_l)
        return v, model.d * om, om

    return twist


def convert(bag: Bag, stamps: Stamps, streams: Streams) -> None:
    rows = streams("state")
    twist = twist_of(streams.document) or (lambda w_r, w_l: None)
    r = f"/{bag.robot}"
    odom, truth, ref, js, cmd = (
        f"{r}/odom",
        f"{r}/ground_truth/odom",
        f"{r}/reference/odom",
        f"{r}/joint_states",
        f"{r}/joint_commands",
    )
    for name, msgtype in ((odom, ODOMETRY), (ref, ODOMETRY), (js, JOINT_STATE), (cmd, JOINT_STATE)):
        bag.topic(name, msgtype)
    wheels = INTERFACES.joints
    for m in rows:
        ns = stamps(m["t"])
        bag.write(odom, ns, odometry(bag, ns, m["x_est"], m["y_est"], m["phi_est"], twist(m["w_r"], m["w_l"])))
        if m["x_true"] is not None:
            bag.topic(truth, ODOMETRY)
            bag.write(truth, ns, odometry(bag, ns, m["x_true"], m["y_true"], m["phi_true"], None))
        bag.write(ref, ns, odometry(bag, ns, m["x_ref"], m["y_ref"], m["phi_ref"], None))
        bag.write(
            js,
            ns,
            joint_state(bag, ns, wheels, velocity=(m["w_r"], m["w_l"]), effort=(m["tau_meas_r"], m["tau_meas_l"])),
        )
        bag.write(cmd, ns, joint_state(bag, ns, wheels, effort=(m["tau_cmd_r"], m["tau_cmd_l"])))
