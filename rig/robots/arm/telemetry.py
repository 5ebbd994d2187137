"""The arm's telemetry row layout (``ArmRows``: the ``joints`` stream) and its view
(``rig.robots.arm.view``). ``telemetry.rows`` says what a layout is; the publishing
process re-imports this module by name (``spawn``) to unpickle it.
"""

from __future__ import annotations

from dataclasses import dataclass

from rig.robots.arm.view import VIEW
from telemetry.rows import NAN, TIMING, row_struct
from telemetry.schemas import JOINTS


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
