"""The pendulum's recording in a ROS 2 bag (``telemetry.ros2``; docs/ros2.md): its
``balance`` and ``imu`` streams as

- ``/<robot>/odom`` (``nav_msgs/msg/Odometry``, ``odom`` -> ``base_link`` at the axle
  midpoint, x forward): the dead-reckoned pose (x_est, y_est, psi_est) and the estimated
  speed and yaw rate (v_est, sigma_est) as its twist;
- ``/<robot>/ground_truth/odom``: the emulator's truth (x, y, psi, v, sigma), where
  recorded;
- ``/<robot>/reference/odom``: the references' floor path and v_d, sigma_d;
- ``/<robot>/joint_states`` (``sensor_msgs/msg/JointState``): the wheels' rates
  (velocity); no position or effort (the drives are voltage-commanded; the balance
  stream carries neither);
- ``/<robot>/imu`` (``sensor_msgs/msg/Imu``, frame ``imu_link``: the sensor's own axes,
  x along the body toward the axle, y forward, z to the left, as
  ``drivers/sim/pendulum/plant.py`` says): angular velocity and linear acceleration the
  sample as the controller saw it (covariances unknown: zeros), the header stamped at
  the sample's own time (imu_t), the bag's time the period's; orientation the Kalman
  tilt theta3 (Eq. 13) as the sensor's attitude in a gravity-aligned frame that turns
  with the robot (x forward, y left, z up; ``imu_orientation``), its variance
  tilt_sd^2 on the pitch (roll and yaw 0 by construction: the model is planar); no tilt:
  no estimate (-1, REP-145).
"""

from __future__ import annotations

import math

from controller.pendulum.runtime import INTERFACES
from telemetry.quaternion import about, product
from telemetry.ros2 import Bag, Stamps, Streams, imu, joint_state, num, odometry

ODOMETRY, JOINT_STATE, IMU = "nav_msgs/msg/Odometry", "sensor_msgs/msg/JointState", "sensor_msgs/msg/Imu"
#: the IMU's axes at zero tilt in the heading frame: x (up) -> z, y (forward) -> x, z (left) -> y;
#: a turn of -120 deg about (1, 1, 1) / sqrt 3, as (x, y, z, w)
MOUNT = (-0.5, -0.5, -0.5, 0.5)


def imu_orientation(tilt: float) -> tuple[float, float, float, float]:
    """The IMU's attitude at body tilt theta3: the mount, then -theta3 about the sensor's z
    (the axle; its gyro reads -theta3'), so that the rest reading (g cos theta3, g sin
    theta3, 0) turns to (0, 0, g)."""
    return product(MOUNT, about("z", -tilt))


def convert(bag: Bag, stamps: Stamps, streams: Streams) -> None:
    balance, samples = streams("balance"), streams("imu")
    r = f"/{bag.robot}"
    odom, truth, ref, js, imu_topic = (
        f"{r}/odom",
        f"{r}/ground_truth/odom",
        f"{r}/reference/odom",
        f"{r}/joint_states",
        f"{r}/imu",
    )
    for name, msgtype in ((odom, ODOMETRY), (ref, ODOMETRY), (js, JOINT_STATE)):
        bag.topic(name, msgtype)
    wheels = INTERFACES.joints
    for m in balance:
        ns = stamps(m["t"])
        bag.write(odom, ns, odometry(bag, ns, m["x_est"], m["y_est"], m["psi_est"], (m["v_est"], 0.0, m["sigma_est"])))
        if m["x_true"] is not None:
            bag.topic(truth, ODOMETRY)
            twist = (num(m["v_true"]), 0.0, num(m["sigma_true"]))
            bag.write(truth, ns, odometry(bag, ns, m["x_true"], m["y_true"], m["psi_true"], twist))
        bag.write(ref, ns, odometry(bag, ns, m["x_ref"], m["y_ref"], m["psi_ref"], (m["v_ref"], 0.0, m["sigma_ref"])))
        bag.write(js, ns, joint_state(bag, ns, wheels, velocity=(m["w_r"], m["w_l"])))
    for m in samples:
        bag.topic(imu_topic, IMU)
        ns = stamps(m["t"])  # the bag's time: the period that saw the sample
        taken = m["imu_t"]
        at = stamps(taken) if taken is not None and math.isfinite(taken) and taken >= 0 else ns  # its header's
        tilt, sd = m["tilt_est"], m["tilt_sd"]
        known = tilt is not None and math.isfinite(tilt)
        var = num(sd) ** 2
        cov = (0.0, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 0.0)
        gyro = (num(m["gyro_x"]), num(m["gyro_y"]), num(m["gyro_z"]))
        accel = (num(m["accel_x"]), num(m["accel_y"]), num(m["accel_z"]))
        bag.write(imu_topic, ns, imu(bag, at, "imu_link", imu_orientation(tilt) if known else None, cov, gyro, accel))
