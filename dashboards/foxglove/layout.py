"""The Foxglove layouts with the web dashboard's panels, built with ``foxglove.layouts``
(the SDK's own layout types) and written beside this file: ``afc-rig-layout.json`` (the
WMR), ``afc-rig-pendulum-layout.json`` (the pendulum: speed, yaw rate, tilt, gyro,
voltages) and ``afc-rig-arm-layout.json`` (the arm: joints, errors, torques, what the
controller learned).

``python -m dashboards.foxglove.layout [--kind wmr|pendulum|arm] [--robot NAME] [--out FILE]``
regenerates them; a test checks the committed files are what this builds, that every message path names a
field of the rig's schemas and every topic one the bridge serves. The topics are the
bridge's stable ``<robot>/<stream>`` (``dashboards.foxglove.bridge.topic``: the run it
follows, whichever that is) and ``<robot>/run`` (which run that is, in a panel). Time
plots use each message's own ``t`` as the x axis (log time is the receive time on a live
bridge). An MCAP recording keeps the Zenoh keys, ``<ns>/<robot>/<run>/<stream>``: for
these layouts, ``rig replay`` it with ``rig foxglove`` running.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import foxglove.layouts as fl

from dashboards.foxglove.bridge import RUN, topic

HERE = Path(__file__).resolve().parent
LAYOUT_FILE = HERE / "afc-rig-layout.json"

#: (title, y label, [(state field, legend)]): the same plots as dashboards.web.app
TIME_PLOTS = (
    ("tracking errors", "m", (("e_x", "e_x"), ("e_y", "e_y"))),
    (
        "wheel torques: commanded and measured",
        "N m",
        (
            ("tau_cmd_r", "cmd right"),
            ("tau_cmd_l", "cmd left"),
            ("tau_meas_r", "meas right"),
            ("tau_meas_l", "meas left"),
        ),
    ),
    ("motor currents", "A", (("i_r", "right"), ("i_l", "left"))),
    ("inertia estimates IN (Eq. 50)", "kg m^2", (("in_r", "right"), ("in_l", "left"))),
    ("estimated disturbance torque (Eq. 46)", "N m", (("td_r", "right"), ("td_l", "left"))),
    ("wake-up lateness per period", "us", (("lateness_us", "lateness"),)),
)


def paths(layout_json: str) -> list[tuple[str, str]]:
    """Every (topic, field) a layout's message paths name."""
    out = []

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in ("value", "xValuePath", "topicPath", "path") and isinstance(v, str) and "." in v:
                    topic, field = v.rsplit(".", 1)
                    out.append((topic, field))
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(json.loads(layout_json))
    return out


def _xy(topic: str, title: str, series, x_label: str, y_label: str) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f"{topic}.{y}", x_value_path=f"{topic}.{x}", label=label) for x, y, label in series
            ],
            x_axis_val="custom",
            x_axis_label=x_label,
            y_axis_label=y_label,
            show_legend=True,
        ),
    )


def _timed(topic: str, plots) -> list:
    return [_xy(topic, title, [("t", f, label) for f, label in series], "t (s)", unit) for title, unit, series in plots]


def _split(direction, *panels):
    return fl.SplitContainer(direction=direction, items=[fl.SplitItem(content=p) for p in panels])


def _run_panels(robot: str, pulse: str) -> tuple:
    """The panels every robot's layout has: motors enabled (from its pulse stream), the
    run shown and its configuration, the event log, the loop's lateness."""
    loop = topic(robot, "loop")
    status = fl.IndicatorPanel(
        title="motors",
        config=fl.IndicatorConfig(
            path=f"{topic(robot, pulse)}.enable",
            style="background",
            fallback_color="#b00000",
            fallback_label="no data",
            rules=[
                fl.IndicatorRule(raw_value="true", operator="=", color="#008000", label="enabled"),
                fl.IndicatorRule(raw_value="false", operator="=", color="#b00000", label="disabled (safe state)"),
            ],
        ),
    )
    lat = fl.PlotPanel(
        title="lateness p99 of the run and deadlines missed",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f"{loop}.lateness_p99_us", x_value_path=f"{loop}.t", label="p99 (us)"),
                fl.PlotSeries(value=f"{loop}.missed", x_value_path=f"{loop}.t", label="missed"),
            ],
            x_axis_val="custom",
            x_axis_label="t (s)",
            show_legend=True,
        ),
    )
    event_log = fl.TablePanel(title="faults and events", config=fl.TableConfig(topic_path=topic(robot, "events")))
    config = fl.RawMessagesPanel(
        title="run configuration", config=fl.RawMessagesConfig(topic_path=topic(robot, "config"))
    )
    run = fl.RawMessagesPanel(
        title="run shown (namespace, run id, the run it switched from)",
        config=fl.RawMessagesConfig(topic_path=topic(robot, RUN)),
    )
    return status, _split("column", run, config), event_log, lat


def build(robot: str = "wmr") -> fl.Layout:
    state = topic(robot, "state")
    path = _xy(
        state,
        "path of C: reference, estimate, truth",
        (("x_ref", "y_ref", "reference"), ("x_est", "y_est", "estimate"), ("x_true", "y_true", "truth")),
        "x (m)",
        "y (m)",
    )
    plots = _timed(state, TIME_PLOTS)
    status, config, event_log, lat = _run_panels(robot, "state")
    return fl.Layout(
        content=_split(
            "column",
            _split("row", status, config, event_log),
            _split("row", path, plots[0], plots[1]),
            _split("row", plots[2], plots[3], plots[4]),
            _split("row", plots[5], lat),
        )
    )


#: the pendulum's plots, as dashboards.web.app's pendulum view (angles in rad here)
PENDULUM_BALANCE_PLOTS = (
    ("forward speed", "m/s", (("v_ref", "reference"), ("v_est", "estimate"), ("v_true", "truth"))),
    ("yaw rate", "rad/s", (("sigma_ref", "reference"), ("sigma_est", "estimate"), ("sigma_true", "truth"))),
    ("motor voltages applied", "V", (("u_cmd_r", "right"), ("u_cmd_l", "left"))),
    ("motor currents", "A", (("i_r", "right"), ("i_l", "left"))),
)
PENDULUM_IMU_PLOTS = (
    (
        "body tilt theta3: accelerometer only, Kalman (Eq. 13), truth",
        "rad",
        (("accel_tilt", "accelerometer"), ("tilt_est", "Kalman"), ("tilt_true", "truth")),
    ),
    (
        "gyro pitch rate and bias",
        "rad/s",
        (
            ("gyro_rate", "gyro (raw)"),
            ("tilt_rate_true", "true rate"),
            ("bias_est", "bias estimate"),
            ("bias_true", "true bias"),
        ),
    ),
)


def build_pendulum(robot: str = "pendulum") -> fl.Layout:
    balance, imu = topic(robot, "balance"), topic(robot, "imu")
    speed, yaw, volts, amps = _timed(balance, PENDULUM_BALANCE_PLOTS)
    tilt, gyro = _timed(imu, PENDULUM_IMU_PLOTS)
    status, config, event_log, lat = _run_panels(robot, "balance")
    return fl.Layout(
        content=_split(
            "column",
            _split("row", status, config, event_log),
            _split("row", speed, yaw, tilt),
            _split("row", gyro, volts, amps),
            _split("row", lat),
        )
    )


#: the arm's plots, as dashboards.web.app's arm view
ARM_PLOTS = (
    (
        "joint 1: reference, measured, estimate, truth",
        "rad",
        (("q1_ref", "reference"), ("q1_meas", "measured"), ("q1_est", "estimate"), ("q1_true", "truth")),
    ),
    (
        "joint 2: reference, measured, estimate, truth",
        "rad",
        (("q2_ref", "reference"), ("q2_meas", "measured"), ("q2_est", "estimate"), ("q2_true", "truth")),
    ),
    ("tracking errors", "rad", (("e1", "joint 1"), ("e2", "joint 2"))),
    ("joint torques applied", "N m", (("u1", "joint 1"), ("u2", "joint 2"))),
    ("fuzzy estimates of f (q'' = f + g u)", "rad/s^2", (("f1_est", "f1"), ("f2_est", "f2"))),
    (
        "learned parameters' norms |theta|",
        "",
        (
            ("theta_f1_norm", "theta_f joint 1"),
            ("theta_g1_norm", "theta_g joint 1"),
            ("theta_f2_norm", "theta_f joint 2"),
            ("theta_g2_norm", "theta_g joint 2"),
        ),
    ),
    ("motor currents", "A", (("i1", "joint 1"), ("i2", "joint 2"))),
    (
        "AFC: LS inertias and estimated disturbance",
        "kg m^2, N m",
        (("in1_est", "IN1"), ("in2_est", "IN2"), ("td1_est", "disturbance 1"), ("td2_est", "disturbance 2")),
    ),
)


def build_arm(robot: str = "arm") -> fl.Layout:
    q1, q2, err, tq, f, norms, amps, afc = _timed(topic(robot, "joints"), ARM_PLOTS)
    status, config, event_log, lat = _run_panels(robot, "joints")
    return fl.Layout(
        content=_split(
            "column",
            _split("row", status, config, event_log),
            _split("row", q1, q2, err),
            _split("row", tq, f, norms),
            _split("row", amps, afc, lat),
        )
    )


#: robot kind -> (builder, the committed file)
LAYOUTS = {
    "wmr": (build, LAYOUT_FILE),
    "pendulum": (build_pendulum, HERE / "afc-rig-pendulum-layout.json"),
    "arm": (build_arm, HERE / "afc-rig-arm-layout.json"),
}


def render(kind: str = "wmr", robot: str | None = None) -> str:
    builder = LAYOUTS[kind][0]
    return json.dumps(json.loads((builder(robot) if robot else builder()).to_json()), indent=2) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", choices=sorted(LAYOUTS), help="one robot kind's layout (default: every kind's)")
    ap.add_argument("--robot", help="the robot's name in the key space (default: the kind's: wmr, pendulum, arm)")
    ap.add_argument("--out", help="where to write it (default: the committed file beside this module)")
    args = ap.parse_args(argv)
    for kind in [args.kind] if args.kind else sorted(LAYOUTS):
        out = Path(args.out) if args.out else LAYOUTS[kind][1]
        out.write_text(render(kind, args.robot))
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
