"""The arm's telemetry row layout (``ArmRows``: the ``joints`` stream) and its view
(``rig.robots.arm.view``). ``telemetry.rows`` says what a layout is; the publishing
process re-imports this module by name (``spawn``) to unpickle it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from controller.models.arm import ArmParams
from rig.robots.arm.view import VIEW
from telemetry.replay import column, stream_messages
from telemetry.rows import NAN, TIMING, row_struct
from telemetry.schemas import PULSE_FIELDS, Field, MessageType, numbers, register
from telemetry.standard import BASE, Frames, Link
from telemetry.standard import register as register_frames

JOINTS = MessageType(
    "afc_rig.Joints",
    "joints",
    "One control period of the 2-DOF arm (paper 002): the joints' references, "
    "measured angles, the controller's estimates and truth, the torques, the drives' currents and what the "
    "controller learned (the fuzzy controllers' f and g estimates and parameter norms; AFC's LS inertias and "
    "disturbance estimates).",
    (
        Field("seq", "integer", "per-stream counter from 0 (the period's index)"),
        Field("t", "number", "the period's time on the run's clock, s"),
        *numbers(
            ("q1_ref", "joint 1's reference y_r, rad"),
            ("q2_ref", "joint 2's reference, rad"),
            ("dq_ref", "the references' rate y_r' (both joints), rad/s"),
            ("q1_meas", "joint 1's measured angle (encoder, noise included), rad"),
            ("q2_meas", "joint 2's measured angle, rad"),
            (
                "q1_est",
                "joint 1's angle as the controller estimates it (the fuzzy controllers' observer; "
                "AFC: the encoder), rad",
            ),
            ("q2_est", "joint 2's estimated angle, rad"),
            ("dq1_est", "joint 1's estimated rate, rad/s"),
            ("dq2_est", "joint 2's estimated rate, rad/s"),
        ),
        Field("q1_true", "number", "the emulator's true joint 1 angle, rad (null on a real arm)", nullable=True),
        Field("q2_true", "number", "true joint 2 angle, rad", nullable=True),
        Field("dq1_true", "number", "true joint 1 rate, rad/s", nullable=True),
        Field("dq2_true", "number", "true joint 2 rate, rad/s", nullable=True),
        *numbers(
            ("e1", "q1_ref - q1 (truth where known, else the estimate), rad"),
            ("e2", "q2_ref - q2, rad"),
            ("u1", "joint 1 torque applied (after limits), N m"),
            ("u2", "joint 2 torque applied, N m"),
            ("i1", "joint 1 motor current measured, A"),
            ("i2", "joint 2 motor current measured, A"),
            ("f1_est", "fuzzy estimate of f_1 (q1'' = f_1 + g_1 u_1), rad/s^2 (null for AFC)"),
            ("f2_est", "fuzzy estimate of f_2, rad/s^2"),
            ("g1_est", "fuzzy estimate of g_1, 1/(kg m^2) (null for AFC)"),
            ("g2_est", "fuzzy estimate of g_2"),
            ("s1", "joint 1's learning signal s = et^T Po B (null for AFC)"),
            ("s2", "joint 2's learning signal"),
            ("theta_f1_norm", "|theta_f| of joint 1's f estimator (null for AFC)"),
            ("theta_g1_norm", "|theta_g| of joint 1's g estimator"),
            ("theta_f2_norm", "|theta_f| of joint 2"),
            ("theta_g2_norm", "|theta_g| of joint 2"),
            ("ef1", "bound estimate Ef, joint 1 (null for AFC)"),
            ("ef2", "Ef, joint 2"),
            ("eg1", "bound estimate Eg, joint 1"),
            ("eg2", "Eg, joint 2"),
            ("d1", "bound estimate of the disturbance, joint 1"),
            ("d2", "joint 2"),
            ("in1_est", "AFC's LS inertia of joint 1, 1/(H^-1)_11, kg m^2 (null for the fuzzy controllers)"),
            ("in2_est", "AFC's LS inertia of joint 2, kg m^2"),
            ("td1_est", "AFC's estimated disturbance torque, joint 1, N m (null for the fuzzy controllers)"),
            ("td2_est", "joint 2, N m"),
        ),
        *PULSE_FIELDS,
    ),
    periodic="pulse",
)

register(JOINTS)
#: where Foxglove's 3D panel puts the arm (``telemetry.standard``): its base at world's
#: origin, link 1 turned by q1 about z, link 2 by q2 at link 1's end (l1 of the emulated
#: arm, ``ArmParams``); the pose and the path are link 2's origin (the elbow)
register_frames(
    Frames(
        "joints",
        links=(
            Link(BASE, "link1", ("q1_true", "q1_est"), angle_ref="q1_ref"),
            Link("link1", "link2", ("q2_true", "q2_est"), offset=ArmParams().l1, angle_ref="q2_ref"),
        ),
        pose_frame="link2",
    )
)


@dataclass(frozen=True)
class ArmRows:
    """The arm's ``joints`` stream (``controller.arm.runtime.ArmDiagnostics`` and the
    emulator's ``ArmTruth``)."""

    robot = "arm"
    streams = ("joints",)
    view = VIEW  #: what the dashboards plot of these streams (published in the run's config)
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
    ROW = row_struct(FIELDS)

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
        e1, e2 = (r1 - q1, r2 - q2) if truth else (r1 - qe1, r2 - qe2)  # as JointTracking: the estimate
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


def recorded(path: str | Path, robot: str | None = None, run: str | None = None) -> tuple[dict, dict]:
    """The arm's joints stream as arrays, one a field (as float: a null, the truth on a
    real arm or a NaN, is NaN; ``enable`` 1.0 or 0.0), and the counts of
    ``stream_messages``. ``q1`` and ``q2`` are the angles the run's metrics tracked: the
    truth where the recording has it, else the controller's estimate (``truth`` in the
    counts says which)."""
    rows, counts = stream_messages(path, "joints", robot, run)
    data = {f: column(rows, f) for f in JOINTS.field_names}
    truth = rows[0]["q1_true"] is not None
    for j in ("q1", "q2"):
        data[j] = data[f"{j}_true"] if truth else data[f"{j}_est"]
    return data, {**counts, "truth": truth}
