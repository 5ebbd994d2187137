"""The pendulum's telemetry row layout (``PendulumRows``: the ``balance`` and ``imu``
streams) and its view (``rig.robots.pendulum.view``). ``telemetry.rows`` says what a layout
is; the publishing process re-imports this module by name (``spawn``) to unpickle it.
"""

from __future__ import annotations

from dataclasses import dataclass

from rig.robots.pendulum.view import VIEW
from telemetry.rows import NAN, TIMING, row_struct
from telemetry.schemas import BALANCE, IMU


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
        x, y = (NAN, NAN) if tr is None else (tr.x, tr.y)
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
