"""What each robot's loop hands the telemetry publisher every period, and the messages
the publishing process builds from it.

A layout (``WmrRows``, ``PendulumRows``, ``ArmRows``) has two halves, one per process of
``telemetry.publisher``:

* ``pack(buf, off, sample)`` (a ``controller.contract.Sample``), in the loop's
  process: the period's numbers packed as float64 into the ring slot at ``off``, no
  encoding, no allocation beyond the call;
* ``messages(seq, row)``, in the publishing process: ``(stream, payload)`` for each
  per-period stream the layout publishes (``streams``), encoded with
  ``telemetry.schemas``.

Every row starts with ``k, t`` and ends with ``TIMING`` (the period's lateness and
compute time, the run's overrun and missed counts), from which the publishing process
builds the ``loop`` stream whatever the robot. A layout is a small frozen dataclass, so
it crosses to the publishing process (started with ``spawn``) as it is.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from telemetry.schemas import BALANCE, IMU, JOINTS, STATE

TIMING = ("late_ns", "compute_ns", "overruns", "missed")
NAN = math.nan


def _struct(fields) -> struct.Struct:
    return struct.Struct(f"<{len(fields)}d")


@dataclass(frozen=True)
class WmrRows:
    """The WMR's ``state`` stream (PD-AFC-LS-QC on the two-wheeled robot)."""

    torque_constant: float  #: Kt, N m/A at the wheel: the measured torques are Kt i
    robot = "wmr"  #: the default robot name in the key space
    streams = ("state",)
    #: STATE's fields but those the publishing process derives (e_x, e_y, measured torques)
    FIELDS = (
        "k",
        "t",
        "x_ref",
        "y_ref",
        "phi_ref",
        "x_est",
        "y_est",
        "phi_est",
        "x",
        "y",
        "phi_true",
        "has_truth",
        "w_r",
        "w_l",
        "a_r",
        "a_l",
        "i_r",
        "i_l",
        "tau_cmd_r",
        "tau_cmd_l",
        "in_r",
        "in_l",
        "td_r",
        "td_l",
        "enable",
        *TIMING,
    )
    ROW = _struct(FIELDS)

    def pack(self, buf, off, s) -> None:
        k, t, meas, ref, cmd, ctrl, tr = s.k, s.t, s.reading, s.reference, s.command, s.controller, s.truth
        x, y = (NAN, NAN) if tr is None else (tr.x, tr.y)
        d = ctrl.diag
        pose, ws, wa, cur, tq, inn, td = (
            d.pose,
            d.wheel_speed,
            d.wheel_accel,
            meas.current,
            cmd.torque,
            d.inertia,
            d.disturbance,
        )
        self.ROW.pack_into(
            buf,
            off,
            k,
            t,
            ref.x,
            ref.y,
            ref.phi,
            pose[0],
            pose[1],
            pose[2],
            x,
            y,
            NAN if tr is None else tr.phi,
            tr is not None,
            ws[0],
            ws[1],
            wa[0],
            wa[1],
            cur[0],
            cur[1],
            tq[0],
            tq[1],
            inn[0],
            inn[1],
            td[0],
            td[1],
            cmd.enable,
            s.late_ns,
            s.compute_ns,
            s.overruns,
            s.missed,
        )

    def messages(self, seq: int, row: tuple):
        (
            k,
            t,
            xr,
            yr,
            pr,
            xe,
            ye,
            pe,
            x,
            y,
            phi_true,
            truth,
            w_r,
            w_l,
            a_r,
            a_l,
            i_r,
            i_l,
            tq_r,
            tq_l,
            in_r,
            in_l,
            td_r,
            td_l,
            enable,
            late,
            comp,
            _,
            _,
        ) = row
        truth, kt = truth == 1.0, self.torque_constant
        yield (
            "state",
            STATE.encode(
                (
                    seq,
                    t,
                    xr,
                    yr,
                    pr,
                    xe,
                    ye,
                    pe,
                    x if truth else None,
                    y if truth else None,
                    phi_true if truth else None,
                    xr - x,
                    yr - y,
                    w_r,
                    w_l,
                    a_r,
                    a_l,
                    i_r,
                    i_l,
                    tq_r,
                    tq_l,
                    kt * i_r,
                    kt * i_l,
                    in_r,
                    in_l,
                    td_r,
                    td_l,
                    enable == 1.0,
                    late * 1e-3,
                    comp * 1e-3,
                )
            ),
        )


@dataclass(frozen=True)
class PendulumRows:
    """The pendulum's ``balance`` stream (speed and yaw-rate tracking, tilt, drives) and
    its ``imu`` stream (the raw sample, the accelerometer-only tilt, the gyro rate, the
    Kalman tilt and bias, and the emulator's truth where there is one)."""

    robot = "pendulum"
    streams = ("balance", "imu")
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
    ROW = _struct(FIELDS)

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


@dataclass(frozen=True)
class ArmRows:
    """The arm's ``joints`` stream (``controller.arm.runtime.ArmDiagnostics`` and the
    emulator's ``ArmTruth``)."""

    robot = "arm"
    streams = ("joints",)
    FIELDS = (
        "k",
        "t",
        "q1_ref",
        "q2_ref",
        "dq_ref",
        "q1_meas",
        "q2_meas",
        "q1_est",
        "q2_est",
        "dq1_est",
        "dq2_est",
        "has_truth",
        "q1",
        "q2",
        "dq1",
        "dq2",
        "u1",
        "u2",
        "i1",
        "i2",
        "f1",
        "f2",
        "g1",
        "g2",
        "s1",
        "s2",
        "tf1",
        "tg1",
        "tf2",
        "tg2",
        "ef1",
        "ef2",
        "eg1",
        "eg2",
        "d1",
        "d2",
        "in1",
        "in2",
        "td1",
        "td2",
        "enable",
        *TIMING,
    )
    ROW = _struct(FIELDS)

    def pack(self, buf, off, s) -> None:
        k, t, meas, ref, cmd, ctrl, tr = s.k, s.t, s.reading, s.reference, s.command, s.controller, s.truth
        q1, q2, dq1, dq2 = (NAN, NAN, NAN, NAN) if tr is None else (tr.q1, tr.q2, tr.dq1, tr.dq2)
        d = ctrl.diag
        (qm1, qm2), (qe1, qe2), (w1, w2), cur, tq = d.angles, d.estimate, d.rates, meas.current, cmd.torque
        self.ROW.pack_into(
            buf,
            off,
            k,
            t,
            ref.q1,
            ref.q2,
            ref.rate,
            qm1,
            qm2,
            qe1,
            qe2,
            w1,
            w2,
            tr is not None,
            q1,
            q2,
            dq1,
            dq2,
            tq[0],
            tq[1],
            cur[0],
            cur[1],
            *d.fh,
            *d.gh,
            *d.s,
            *ctrl.learned(),
            *d.inertia,
            *d.disturbance,
            cmd.enable,
            s.late_ns,
            s.compute_ns,
            s.overruns,
            s.missed,
        )

    def messages(self, seq: int, row: tuple):
        (k, t, r1, r2, dr, qm1, qm2, qe1, qe2, w1, w2, truth, q1, q2, dq1, dq2, *rest) = row
        truth = truth == 1.0
        learned, (enable, late, comp, _, _) = rest[:-5], rest[-5:]
        e1, e2 = (r1 - q1, r2 - q2) if truth else (r1 - qm1, r2 - qm2)
        yield (
            "joints",
            JOINTS.encode(
                (
                    seq,
                    t,
                    r1,
                    r2,
                    dr,
                    qm1,
                    qm2,
                    qe1,
                    qe2,
                    w1,
                    w2,
                    q1 if truth else None,
                    q2 if truth else None,
                    dq1 if truth else None,
                    dq2 if truth else None,
                    e1,
                    e2,
                    *learned,
                    enable == 1.0,
                    late * 1e-3,
                    comp * 1e-3,
                )
            ),
        )
