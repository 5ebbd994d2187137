"""The pendulum's telemetry row layout (``PendulumRows``: the ``balance`` and ``imu``
streams) and its view (``rig.robots.pendulum.view``). ``telemetry.rows`` says what a layout
is; the publishing process re-imports this module by name (``spawn``) to unpickle it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rig.analysis.tracking import tracked_point
from rig.robots.pendulum.view import VIEW
from telemetry.replay import column, stream_messages
from telemetry.rows import NAN, TIMING, row_struct
from telemetry.schemas import PULSE_FIELDS, Field, MessageType, numbers, register
from telemetry.standard import BASE, Frames, Link
from telemetry.standard import register as register_frames

BALANCE = MessageType(
    "afc_rig.Balance",
    "balance",
    "One control period of the two-wheeled pendulum: the speed and yaw-rate "
    "references, estimates and truth, the tilt, the wheels and the drives' voltages.",
    (
        Field("seq", "integer", "per-stream counter from 0 (the period's index)"),
        Field("t", "number", "the period's time on the run's clock, s"),
        *numbers(
            ("v_ref", "reference forward speed v_d, m/s"),
            ("sigma_ref", "reference yaw rate sigma_d, rad/s"),
            ("x_ref", "floor path of the references from (0, 0): x, m"),
            ("y_ref", "y, m"),
            ("psi_ref", "heading, rad"),
            ("v_est", "estimated speed (wheel encoders with the Kalman tilt added back), m/s"),
            ("sigma_est", "estimated yaw rate, rad/s"),
            ("x_est", "dead-reckoned x of the axle midpoint, m"),
            ("y_est", "dead-reckoned y, m"),
            ("psi_est", "dead-reckoned heading, rad"),
        ),
        Field("v_true", "number", "the emulator's true speed, m/s (null on a real robot)", nullable=True),
        Field("sigma_true", "number", "true yaw rate, rad/s", nullable=True),
        Field("x_true", "number", "true x of the axle midpoint, m", nullable=True),
        Field("y_true", "number", "true y, m", nullable=True),
        Field("psi_true", "number", "true heading, rad", nullable=True),
        *numbers(
            ("e_v", "v_ref - v (truth where known, else estimate), m/s"),
            ("e_sigma", "sigma_ref - sigma, rad/s"),
            ("theta3_est", "Kalman tilt of the body theta3 (Eq. 13), rad"),
            ("theta3_rate_est", "tilt rate: gyro minus estimated bias, rad/s"),
        ),
        Field("theta3_true", "number", "the emulator's true tilt, rad", nullable=True),
        *numbers(
            ("w_r", "wheel rate theta1' (right), absolute, rad/s"),
            ("w_l", "wheel rate theta2' (left), rad/s"),
            ("i_r", "measured right motor current, A"),
            ("i_l", "measured left motor current, A"),
            ("u_cmd_r", "right motor voltage applied (after limits), V"),
            ("u_cmd_l", "left motor voltage, V"),
            ("td_r", "AFC's estimated disturbance torque, right wheel, N m (null for LQG and FUZZY)"),
            ("td_l", "AFC's estimated disturbance torque, left, N m"),
            ("in_est", "AFC's LS estimate of the wheel inertia M11 over the tilt, kg m^2 (null for LQG and FUZZY)"),
        ),
        *PULSE_FIELDS,
    ),
    periodic="pulse",
)


IMU = MessageType(
    "afc_rig.Imu",
    "imu",
    "One control period's IMU sample as the controller saw it, and the tilt estimated from "
    "it: the accelerometer-only angle, the gyro rate, the Kalman tilt and bias (Eq. 13), the truth.",
    (
        Field("seq", "integer", "per-stream counter from 0 (the period's index)"),
        Field("t", "number", "the period's time on the run's clock, s"),
        *numbers(("imu_t", "the sample's own time stamp, s (equal on consecutive messages: no new sample)")),
        Field("valid", "boolean", "every value finite and within the sensor's range, as the driver reports it"),
        *numbers(
            ("accel_x", "specific force, IMU x axis, m/s^2"),
            ("accel_y", "IMU y axis, m/s^2"),
            ("accel_z", "IMU z axis, m/s^2"),
            ("gyro_x", "angular rate, IMU x axis, rad/s"),
            ("gyro_y", "IMU y axis, rad/s"),
            ("gyro_z", "IMU z axis, rad/s"),
            ("accel_tilt", "tilt from the accelerometer alone, rad"),
            ("gyro_rate", "the gyro's raw pitch rate (-gyro_z), rad/s"),
            ("tilt_est", "the Kalman tilt, rad"),
            ("tilt_sd", "its standard deviation sqrt(P[0,0]), rad"),
            ("bias_est", "the Kalman filter's gyro bias estimate, rad/s"),
        ),
        Field("tilt_true", "number", "the emulator's true tilt, rad (null on a real robot)", nullable=True),
        Field("tilt_rate_true", "number", "true tilt rate, rad/s", nullable=True),
        Field("bias_true", "number", "the emulated gyro's true pitch-rate bias, rad/s", nullable=True),
    ),
    periodic="sample",
)

register(BALANCE, IMU)
#: where Foxglove's 3D panel puts the robot (``telemetry.standard``): the axle midpoint's
#: pose on the floor, and the body tilted by theta3 about the axle (base_link's y)
register_frames(
    Frames(
        "balance",
        ("x_true", "x_est"),
        ("y_true", "y_est"),
        ("psi_true", "psi_est"),
        x_ref="x_ref",
        y_ref="y_ref",
        links=(Link(BASE, "body", ("theta3_true", "theta3_est"), axis="y"),),
    )
)


@dataclass(frozen=True)
class PendulumRows:
    """The pendulum's ``balance`` stream (speed and yaw-rate tracking, tilt, drives) and
    its ``imu`` stream (the raw sample, the accelerometer-only tilt, the gyro rate, the
    Kalman tilt and bias, and the emulator's truth where there is one)."""

    robot = "pendulum"
    streams = ("balance", "imu")
    view = VIEW  #: what the dashboards plot of these streams (published in the run's config)
    FIELDS = (
        "k",
        "t",
        "v_ref",
        "sigma_ref",
        "x_ref",
        "y_ref",
        "psi_ref",
        "v_est",
        "sigma_est",
        "x_est",
        "y_est",
        "psi_est",
        "theta3_est",
        "theta3_rate_est",
        "has_truth",
        "x",
        "y",
        "psi_true",
        "v_true",
        "sigma_true",
        "theta3_true",
        "theta3_rate_true",
        "bias_true",
        "w_r",
        "w_l",
        "i_r",
        "i_l",
        "u_r",
        "u_l",
        "td_r",
        "td_l",
        "in_est",
        "enable",
        "imu_t",
        "imu_valid",
        "ax",
        "ay",
        "az",
        "gx",
        "gy",
        "gz",
        "accel_tilt",
        "gyro_rate",
        "tilt_sd",
        "bias_est",
        *TIMING,
    )
    ROW = row_struct(FIELDS)

    def pack(self, buf, off, s) -> None:
        k, t, meas, ref, cmd, ctrl, tr = s.k, s.t, s.reading, s.reference, s.command, s.controller, s.truth
        x, y = tracked_point(s)  # the point the run's tracking uses: the truth, else the estimate
        d = ctrl.diag
        pose, wr, td, u = d.pose, d.wheel_rates, d.disturbance, cmd.voltage or (0.0, 0.0)
        imu, cur = meas.imu, meas.current
        if imu is None:
            imu_t = ok = ax = ay = az = gx = gy = gz = NAN
        else:
            imu_t, ok, (ax, ay, az), (gx, gy, gz) = imu.t, imu.valid, imu.accel, imu.gyro
        if tr is None:
            psi_t = v_t = s_t = th_t = thr_t = b_t = NAN
        else:
            psi_t, v_t, s_t, th_t, thr_t, b_t = tr.phi, tr.speed, tr.yaw_rate, tr.theta3, tr.theta3_rate, tr.gyro_bias
        self.ROW.pack_into(
            buf,
            off,
            k,
            t,
            ref.v,
            ref.sigma,
            ref.x,
            ref.y,
            ref.phi,
            pose[3],
            pose[4],
            pose[0],
            pose[1],
            pose[2],
            d.theta3,
            pose[5],
            tr is not None,
            x,
            y,
            psi_t,
            v_t,
            s_t,
            th_t,
            thr_t,
            b_t,
            wr[0],
            wr[1],
            cur[0],
            cur[1],
            u[0],
            u[1],
            td[0],
            td[1],
            d.inertia,
            cmd.enable,
            imu_t,
            ok,
            ax,
            ay,
            az,
            gx,
            gy,
            gz,
            d.accel_tilt,
            d.gyro_rate,
            d.tilt_sd,
            d.bias,
            s.late_ns,
            s.compute_ns,
            s.overruns,
            s.missed,
        )

    def messages(self, seq: int, row: tuple):
        (
            k,
            t,
            v_ref,
            s_ref,
            x_ref,
            y_ref,
            psi_ref,
            v_est,
            s_est,
            x_est,
            y_est,
            psi_est,
            th_est,
            thr_est,
            truth,
            x,
            y,
            psi_t,
            v_t,
            s_t,
            th_t,
            thr_t,
            b_t,
            w_r,
            w_l,
            i_r,
            i_l,
            u_r,
            u_l,
            td_r,
            td_l,
            in_est,
            enable,
            imu_t,
            imu_ok,
            ax,
            ay,
            az,
            gx,
            gy,
            gz,
            acc_tilt,
            gyro_rate,
            tilt_sd,
            bias_est,
            late,
            comp,
            _,
            _,
        ) = row
        truth = truth == 1.0
        v, s = (v_t, s_t) if truth else (v_est, s_est)
        yield (
            "balance",
            BALANCE.encode(
                (
                    seq,
                    t,
                    v_ref,
                    s_ref,
                    x_ref,
                    y_ref,
                    psi_ref,
                    v_est,
                    s_est,
                    x_est,
                    y_est,
                    psi_est,
                    v_t if truth else None,
                    s_t if truth else None,
                    x if truth else None,
                    y if truth else None,
                    psi_t if truth else None,
                    v_ref - v,
                    s_ref - s,
                    th_est,
                    thr_est,
                    th_t if truth else None,
                    w_r,
                    w_l,
                    i_r,
                    i_l,
                    u_r,
                    u_l,
                    td_r,
                    td_l,
                    in_est,
                    enable == 1.0,
                    late * 1e-3,
                    comp * 1e-3,
                )
            ),
        )
        yield (
            "imu",
            IMU.encode(
                (
                    seq,
                    t,
                    imu_t,
                    imu_ok == 1.0,
                    ax,
                    ay,
                    az,
                    gx,
                    gy,
                    gz,
                    acc_tilt,
                    gyro_rate,
                    th_est,
                    tilt_sd,
                    bias_est,
                    th_t if truth else None,
                    thr_t if truth else None,
                    b_t if truth else None,
                )
            ),
        )


#: the pendulum's log (``rig.reproduce.pendulum.COLUMNS``) from its recorded streams:
#: (stream, field where the truth is recorded, field otherwise)
_PENDULUM_LOG = {
    "t": ("balance", "t", "t"),
    "v_d": ("balance", "v_ref", "v_ref"),
    "v": ("balance", "v_true", "v_est"),
    "sigma_d": ("balance", "sigma_ref", "sigma_ref"),
    "sigma": ("balance", "sigma_true", "sigma_est"),
    "theta3": ("imu", "tilt_true", "tilt_est"),
    "theta3_kalman": ("imu", "tilt_est", "tilt_est"),
    "theta3_acc": ("imu", "accel_tilt", "accel_tilt"),
    "theta3_rate": ("imu", "tilt_rate_true", "gyro_rate"),
    "u1": ("balance", "u_cmd_r", "u_cmd_r"),
    "u2": ("balance", "u_cmd_l", "u_cmd_l"),
    "bias": ("imu", "bias_true", "bias_est"),
    "bias_kalman": ("imu", "bias_est", "bias_est"),
}


def recorded(path: str | Path, robot: str | None = None, run: str | None = None) -> tuple[dict, dict]:
    """The pendulum's balance and imu streams as the log ``rig reproduce pendulum``
    analyses (the periods both streams hold), and the counts of each. Where the
    recording has no truth (a real robot) the truth columns are the estimates."""
    bal, bal_counts = stream_messages(path, "balance", robot, run)
    imu, imu_counts = stream_messages(path, "imu", bal_counts["robot"], bal_counts["run"])
    by_seq = {m["seq"]: m for m in imu}
    pairs = [(b, by_seq[b["seq"]]) for b in bal if b["seq"] in by_seq]
    rows = {"balance": [b for b, _ in pairs], "imu": [i for _, i in pairs]}
    truth = bool(pairs) and pairs[0][0]["v_true"] is not None
    log = {c: column(rows[stream], f_true if truth else f_est) for c, (stream, f_true, f_est) in _PENDULUM_LOG.items()}
    return log, {"balance": bal_counts, "imu": imu_counts, "periods": len(pairs), "truth": truth}
