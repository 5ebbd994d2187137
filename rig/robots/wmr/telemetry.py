"""The WMR's telemetry row layout (``WmrRows``: the ``state`` stream) and its view
(``rig.robots.wmr.view``). ``telemetry.rows`` says what a layout is; the publishing
process re-imports this module by name (``spawn``) to unpickle the layout.
"""

from __future__ import annotations

from dataclasses import dataclass

from rig.robots.wmr.view import VIEW
from telemetry.rows import NAN, TIMING, row_struct
from telemetry.schemas import STATE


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
