"""The WMR's telemetry row layout (``WmrRows``: the ``state`` stream) and its view
(``rig.robots.wmr.view``). ``telemetry.rows`` says what a layout is; the publishing
process re-imports this module by name (``spawn``) to unpickle the layout.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rig.analysis.tracking import tracked_point
from rig.robots.wmr.view import VIEW
from telemetry.replay import column, stream_messages
from telemetry.rows import NAN, TIMING, row_struct
from telemetry.schemas import PULSE_FIELDS, Field, MessageType, numbers, register
from telemetry.standard import Frames
from telemetry.standard import register as register_frames

STATE = MessageType(
    "afc_rig.State",
    "state",
    "One control period: reference, estimate, truth, wheels, torques, estimators.",
    (
        Field("seq", "integer", "per-stream counter from 0"),
        Field("t", "number", "the period's time on the run's clock, s"),
        *numbers(
            ("x_ref", "reference x of C, m"),
            ("y_ref", "reference y of C, m"),
            ("phi_ref", "reference heading, rad"),
            ("x_est", "controller's estimate of x (odometry), m"),
            ("y_est", "estimated y, m"),
            ("phi_est", "estimated heading, rad"),
        ),
        Field("x_true", "number", "the emulator's true x of C, m (null on a real robot)", nullable=True),
        Field("y_true", "number", "true y, m", nullable=True),
        Field("phi_true", "number", "true heading, rad", nullable=True),
        *numbers(
            ("e_x", "x_ref - x (truth where known, else estimate), m"),
            ("e_y", "y_ref - y, m"),
            ("w_r", "right wheel speed (Eq. 51, filtered), rad/s"),
            ("w_l", "left wheel speed, rad/s"),
            ("a_r", "right wheel acceleration (Eq. 52, filtered), rad/s^2"),
            ("a_l", "left wheel acceleration, rad/s^2"),
            ("i_r", "measured right motor current, A"),
            ("i_l", "measured left motor current, A"),
            ("tau_cmd_r", "commanded right wheel torque (after limits), N m"),
            ("tau_cmd_l", "commanded left wheel torque, N m"),
            ("tau_meas_r", "measured right torque Kt I, N m"),
            ("tau_meas_l", "measured left torque, N m"),
            ("in_r", "right inertia estimate IN (Eq. 50), kg m^2"),
            ("in_l", "left inertia estimate, kg m^2"),
            ("td_r", "AFC's estimated disturbance torque (Eq. 46), right, N m"),
            ("td_l", "estimated disturbance torque, left, N m"),
        ),
        *PULSE_FIELDS,
    ),
    periodic="pulse",
)

register(STATE)
#: where Foxglove's 3D panel puts the robot (``telemetry.standard``): C's pose on the floor
register_frames(
    Frames("state", ("x_true", "x_est"), ("y_true", "y_est"), ("phi_true", "phi_est"), x_ref="x_ref", y_ref="y_ref")
)


@dataclass(frozen=True)
class WmrRows:
    """The WMR's ``state`` stream (PD-AFC-LS-QC on the two-wheeled robot)."""

    torque_constant: float  #: Kt, N m/A at the wheel: the measured torques are Kt i
    robot = "wmr"  #: the default robot name in the key space
    streams = ("state",)
    view = VIEW  #: what the dashboards plot of these streams (published in the run's config)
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
    ROW = row_struct(FIELDS)

    def pack(self, buf, off, s) -> None:
        k, t, meas, ref, cmd, ctrl, tr = s.k, s.t, s.reading, s.reference, s.command, s.controller, s.truth
        x, y = tracked_point(s)  # the point the run's tracking uses: the truth, else the estimate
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


#: how ``rig run``'s channels (rig.robots.wmr.record.CHANNELS) come from a recorded state message
_FROM_STATE = {
    "t": "t",
    "x_ref": "x_ref",
    "y_ref": "y_ref",
    "phi_ref": "phi_ref",
    "x_est": "x_est",
    "y_est": "y_est",
    "phi_est": "phi_est",
    "tau_cmd_r": "tau_cmd_r",
    "tau_cmd_l": "tau_cmd_l",
    "tau_r": "tau_meas_r",
    "tau_l": "tau_meas_l",
    "i_r": "i_r",
    "i_l": "i_l",
    "in_r": "in_r",
    "in_l": "in_l",
    "td_est_r": "td_r",
    "td_est_l": "td_l",
    "w_r": "w_r",
    "w_l": "w_l",
    "a_r": "a_r",
    "a_l": "a_l",
}


def recorded(path: str | Path, robot: str | None = None, run: str | None = None) -> tuple[dict, dict]:
    """The WMR's state stream as arrays named like ``rig run``'s channels, and the
    counts of ``stream_messages``.

    x, y, phi are the truth where the recording has it, else the controller's estimate:
    what the run's own metrics used. ``td_r``/``td_l`` (the emulator's true disturbance)
    are not published and come back as NaN. ``k`` (the message's seq: the period) and
    ``enable`` (1.0 where the command enabled the motors) are what the acceptance
    criteria read besides (``rig.analysis.criteria.from_recording``)."""
    rows, counts = stream_messages(path, "state", robot, run)
    data = {c: column(rows, f) for c, f in _FROM_STATE.items()}
    data["k"], data["enable"] = column(rows, "seq"), column(rows, "enable")
    truth = rows[0]["x_true"] is not None
    for ax in ("x", "y", "phi"):
        data[ax] = column(rows, f"{ax}_true") if truth else data[f"{ax}_est"]
    data["td_r"] = data["td_l"] = np.full(len(rows), float("nan"))
    return data, {**counts, "truth": truth}
