"""The arm's recording in a ROS 2 bag (``telemetry.ros2``; docs/ros2.md): its ``joints``
stream as ``sensor_msgs/msg/JointState`` on

- ``/<robot>/joint_states``: position the measured angles (q_meas: the encoders, noise
  included), velocity the controller's estimated rates, effort the torques applied (u,
  after the limits: the arm's drives apply the command);
- ``/<robot>/ground_truth/joint_states``: the emulator's true angles and rates, where
  recorded;
- ``/<robot>/reference/joint_states``: the references y_r (both joints) and their rate.

The joints by their interface names (``joint1``, ``joint2``).
"""

from __future__ import annotations

from controller.arm.runtime import INTERFACES
from telemetry.ros2 import Bag, Stamps, Streams, joint_state

JOINT_STATE = "sensor_msgs/msg/JointState"


def convert(bag: Bag, stamps: Stamps, streams: Streams) -> None:
    rows = streams("joints")
    r = f"/{bag.robot}"
    js, truth, ref = f"{r}/joint_states", f"{r}/ground_truth/joint_states", f"{r}/reference/joint_states"
    bag.topic(js, JOINT_STATE)
    bag.topic(ref, JOINT_STATE)
    joints = INTERFACES.joints
    for m in rows:
        ns = stamps(m["t"])
        bag.write(
            js,
            ns,
            joint_state(
                bag,
                ns,
                joints,
                position=(m["q1_meas"], m["q2_meas"]),
                velocity=(m["dq1_est"], m["dq2_est"]),
                effort=(m["u1"], m["u2"]),
            ),
        )
        if m["q1_true"] is not None:
            bag.topic(truth, JOINT_STATE)
            bag.write(
                truth,
                ns,
                joint_state(
                    bag, ns, joints, position=(m["q1_true"], m["q2_true"]), velocity=(m["dq1_true"], m["dq2_true"])
                ),
            )
        bag.write(
            ref,
            ns,
            joint_state(bag, ns, joints, position=(m["q1_ref"], m["q2_ref"]), velocity=(m["dq_ref"], m["dq_ref"])),
        )
