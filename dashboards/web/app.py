"""The web dashboard's page: a Bokeh document per browser session, fed by the hub.

Every ``refresh_ms`` (100 by default: ten refreshes a second) the session takes what the
hub received since its last look and streams it into its data sources with a rollover
(the page keeps a bounded window, like the server). What it plots follows the robot
(``VIEWS``, chosen by the hub's ``kind``, the robot's pulse stream): the WMR's path,
errors, torques, currents and AFC estimators from ``state``; the pendulum's speed, yaw
rate, tilt (accelerometer-only, Kalman, truth), gyro rate and bias, voltages and AFC
estimates from ``balance`` and ``imu``; the arm's joint angles (reference, measured,
estimate, truth), errors, torques, fuzzy estimates and learned norms, currents and AFC
estimates from ``joints``. The models a test or a person can inspect by
name: one source per stream, named as the stream (``state``; ``balance`` and ``imu``; ``joints``),
their published values; ``events`` (faults, re-arms and refusals; overruns are counted,
not listed; a switch to a newer run is listed, as a ``run`` event), ``lateness_hist``,
``status`` (the run's state as text: it starts with the namespace, the robot and the run
shown, says whether that run is pinned or the newest followed, and names the run it
switched from) and ``robot`` (the chooser).
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from bokeh.layouts import column, gridplot, row
from bokeh.models import ColumnDataSource, DataTable, Div, Select, TableColumn
from bokeh.plotting import figure

from dashboards.hub import LATENESS_BINS_US

#: the state fields the WMR's plots draw, in the ``state`` source (null -> NaN)
STATE_COLUMNS = (
    "seq",
    "t",
    "x_ref",
    "y_ref",
    "x_est",
    "y_est",
    "x_true",
    "y_true",
    "e_x",
    "e_y",
    "tau_cmd_r",
    "tau_cmd_l",
    "tau_meas_r",
    "tau_meas_l",
    "i_r",
    "i_l",
    "in_r",
    "in_l",
    "td_r",
    "td_l",
    "lateness_us",
)
BALANCE_COLUMNS = (
    "seq",
    "t",
    "v_ref",
    "v_est",
    "v_true",
    "sigma_ref",
    "sigma_est",
    "sigma_true",
    "x_ref",
    "y_ref",
    "x_est",
    "y_est",
    "x_true",
    "y_true",
    "u_cmd_r",
    "u_cmd_l",
    "i_r",
    "i_l",
    "td_r",
    "td_l",
    "in_est",
    "lateness_us",
)
IMU_COLUMNS = (
    "seq",
    "t",
    "accel_tilt",
    "tilt_est",
    "tilt_true",
    "tilt_sd",
    "gyro_rate",
    "tilt_rate_true",
    "bias_est",
    "bias_true",
)
JOINT_COLUMNS = (
    "seq",
    "t",
    "q1_ref",
    "q2_ref",
    "q1_meas",
    "q2_meas",
    "q1_est",
    "q2_est",
    "q1_true",
    "q2_true",
    "e1",
    "e2",
    "u1",
    "u2",
    "i1",
    "i2",
    "f1_est",
    "f2_est",
    "g1_est",
    "g2_est",
    "theta_f1_norm",
    "theta_g1_norm",
    "theta_f2_norm",
    "theta_g2_norm",
    "in1_est",
    "in2_est",
    "td1_est",
    "td2_est",
    "lateness_us",
)
EVENT_COLUMNS = ("seq", "t", "kind", "reason", "detail")
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e")
#: events the table leaves out: overruns come by the hundred on a busy machine and are
#: counted in the lateness plot's title (the loop stream's missed deadlines) instead
TABLE_SKIPS = ("overrun",)
KW = {"height": 260, "sizing_mode": "stretch_width", "tools": "pan,wheel_zoom,box_zoom,reset,save"}
DEG = 180.0 / math.pi


def _columns(states: list[dict], columns) -> dict:
    nan = math.nan
    return {c: np.array([nan if s[c] is None else s[c] for s in states], dtype=float) for c in columns}


def _lines(fig, source, series) -> None:
    for (field, label), color in zip(series, PALETTE):
        fig.line("t", field, source=source, legend_label=label, color=color, line_width=1.5)
    fig.legend.location = "top_left"
    fig.legend.click_policy = "hide"


def _path(source):
    path = figure(
        title="path on the floor: reference, estimate, truth",
        x_axis_label="x (m)",
        y_axis_label="y (m)",
        match_aspect=True,
        **KW,
    )
    for (x, y, label), color in zip(
        (("x_ref", "y_ref", "reference"), ("x_est", "y_est", "estimate"), ("x_true", "y_true", "truth")), PALETTE
    ):
        path.line(x, y, source=source, legend_label=label, color=color, line_width=1.5)
    path.legend.location = "top_left"
    return path


def _timed(title: str, unit: str, source, series, like=None):
    f = figure(title=title, x_axis_label="t (s)", y_axis_label=unit, **KW)
    _lines(f, source, series)
    if like is not None:
        f.x_range = like.x_range  # one time axis
    return f


def _wmr_figures(src: dict) -> list:
    s = src["state"]
    errors = _timed("tracking errors", "m", s, (("e_x", "e_x"), ("e_y", "e_y")))
    return [
        [_path(s), errors],
        [
            _timed(
                "wheel torques: commanded and measured (Kt i)",
                "N m",
                s,
                (
                    ("tau_cmd_r", "cmd right"),
                    ("tau_cmd_l", "cmd left"),
                    ("tau_meas_r", "meas right"),
                    ("tau_meas_l", "meas left"),
                ),
                errors,
            ),
            _timed("motor currents", "A", s, (("i_r", "right"), ("i_l", "left")), errors),
        ],
        [
            _timed("inertia estimates IN (Eq. 50)", "kg m^2", s, (("in_r", "right"), ("in_l", "left")), errors),
            _timed("estimated disturbance torque (Eq. 46)", "N m", s, (("td_r", "right"), ("td_l", "left")), errors),
        ],
    ]


def _pendulum_figures(src: dict) -> list:
    b, i = src["balance"], src["imu"]
    speed = _timed("forward speed", "m/s", b, (("v_ref", "reference"), ("v_est", "estimate"), ("v_true", "truth")))
    return [
        [
            speed,
            _timed(
                "yaw rate",
                "rad/s",
                b,
                (("sigma_ref", "reference"), ("sigma_est", "estimate"), ("sigma_true", "truth")),
                speed,
            ),
        ],
        [
            _timed(
                "body tilt theta3: accelerometer only, Kalman (Eq. 13), truth",
                "deg",
                i,
                (("accel_tilt", "accelerometer"), ("tilt_est", "Kalman"), ("tilt_true", "truth")),
                speed,
            ),
            _timed(
                "gyro pitch rate and bias",
                "deg/s",
                i,
                (
                    ("gyro_rate", "gyro (raw)"),
                    ("tilt_rate_true", "true rate"),
                    ("bias_est", "bias estimate"),
                    ("bias_true", "true bias"),
                ),
                speed,
            ),
        ],
        [
            _timed("motor voltages applied", "V", b, (("u_cmd_r", "right"), ("u_cmd_l", "left")), speed),
            _timed("motor currents", "A", b, (("i_r", "right"), ("i_l", "left")), speed),
        ],
        [
            _path(b),
            _timed(
                "AFC's estimated disturbance torque (AFC scheme only)",
                "N m",
                b,
                (("td_r", "right"), ("td_l", "left")),
                speed,
            ),
        ],
    ]


def _arm_figures(src: dict) -> list:
    j = src["joints"]
    q1 = _timed(
        "joint 1: reference, measured, estimate, truth",
        "rad",
        j,
        (("q1_ref", "reference"), ("q1_meas", "measured"), ("q1_est", "estimate"), ("q1_true", "truth")),
    )
    return [
        [
            q1,
            _timed(
                "joint 2: reference, measured, estimate, truth",
                "rad",
                j,
                (("q2_ref", "reference"), ("q2_meas", "measured"), ("q2_est", "estimate"), ("q2_true", "truth")),
                q1,
            ),
        ],
        [
            _timed("tracking errors", "rad", j, (("e1", "joint 1"), ("e2", "joint 2")), q1),
            _timed("joint torques applied", "N m", j, (("u1", "joint 1"), ("u2", "joint 2")), q1),
        ],
        [
            _timed("fuzzy estimates of f (q'' = f + g u)", "rad/s^2", j, (("f1_est", "f1"), ("f2_est", "f2")), q1),
            _timed(
                "learned parameters' norms |theta|",
                "",
                j,
                (
                    ("theta_f1_norm", "theta_f joint 1"),
                    ("theta_g1_norm", "theta_g joint 1"),
                    ("theta_f2_norm", "theta_f joint 2"),
                    ("theta_g2_norm", "theta_g joint 2"),
                ),
                q1,
            ),
        ],
        [
            _timed("motor currents", "A", j, (("i1", "joint 1"), ("i2", "joint 2")), q1),
            _timed(
                "AFC: LS inertias and estimated disturbance (AFC only)",
                "kg m^2, N m",
                j,
                (("in1_est", "IN1"), ("in2_est", "IN2"), ("td1_est", "disturbance 1"), ("td2_est", "disturbance 2")),
                q1,
            ),
        ],
    ]


@dataclass(frozen=True)
class View:
    """What the page shows of one kind of robot: its sources (a stream each) and plots."""

    columns: dict  #: stream -> the fields its source holds
    figures: Callable  #: sources -> rows of figures
    degrees: tuple = ()  #: fields shown in degrees (published in radians)


VIEWS = {
    "state": View({"state": STATE_COLUMNS}, _wmr_figures),
    "balance": View(
        {"balance": BALANCE_COLUMNS, "imu": IMU_COLUMNS},
        _pendulum_figures,
        ("accel_tilt", "tilt_est", "tilt_true", "tilt_sd", "gyro_rate", "tilt_rate_true", "bias_est", "bias_true"),
    ),
    "joints": View({"joints": JOINT_COLUMNS}, _arm_figures),
}


class DashboardSession:
    """One browser tab's document."""

    def __init__(self, doc, hub, *, robot: str | None, refresh_ms: int, window_points: int) -> None:
        self.doc, self.hub = doc, hub
        self.robot = robot
        self.generation, self.kept, self.events_seen = -1, {}, 0
        self.window_points = window_points
        self.kind: str | None = None  #: the robot's kind, once its pulse stream has been seen
        self.view = View({}, lambda sources: [])
        self.sources: dict = {}
        self.events = ColumnDataSource({c: [] for c in EVENT_COLUMNS}, name="events")
        self.hist = ColumnDataSource(
            {
                "left": LATENESS_BINS_US[:-1],
                "right": LATENESS_BINS_US[1:],
                "count": np.zeros(len(LATENESS_BINS_US) - 1),
            },
            name="lateness_hist",
        )
        self.status = Div(
            name="status",
            text=f"waiting for telemetry in namespace {html.escape(hub.namespace)} ...",
            sizing_mode="stretch_width",
        )
        self.chooser = Select(name="robot", title="robot", value=robot or "", options=[robot] if robot else [])
        self.chooser.on_change("value", self._choose)
        self.lat_fig = figure(
            title="wake-up lateness (window)", x_axis_type="log", x_axis_label="us", y_axis_label="periods", **KW
        )
        self.lat_fig.quad(left="left", right="right", top="count", bottom=0, source=self.hist, color=PALETTE[0])
        self.table = DataTable(
            source=self.events,
            height=260,
            sizing_mode="stretch_width",
            index_position=None,
            columns=[
                TableColumn(field="t", title="t (s)", width=70),
                TableColumn(field="kind", title="kind", width=90),
                TableColumn(field="reason", title="reason", width=110),
                TableColumn(field="detail", title="detail", width=500),
            ],
        )
        header = row(self.chooser, self.status, sizing_mode="stretch_width")
        self.root = column(
            Div(text="<h2 style='margin:4px 0'>afc-rig</h2>"), header, Div(), sizing_mode="stretch_width"
        )  # the plots come with the robot's kind
        doc.title = "afc-rig dashboard"
        doc.add_root(self.root)
        doc.add_periodic_callback(self.refresh, refresh_ms)

    def _grid(self, kind: str):
        """The plots of a kind of robot, with fresh sources (the page's models by name)."""
        self.kind, self.view = kind, VIEWS[kind]
        self.sources = {
            stream: ColumnDataSource({c: [] for c in cols}, name=stream) for stream, cols in self.view.columns.items()
        }
        rows = self.view.figures(self.sources) + [[self.lat_fig, self.table]]
        return gridplot(rows, sizing_mode="stretch_width", merge_tools=False)

    def _choose(self, attr, old, new) -> None:
        self.robot = new or None
        self.generation = -1  # start over for the new robot

    def _clear(self, kind: str | None) -> None:
        if kind is not None and kind != self.kind and kind in VIEWS:
            self.root.children = [*self.root.children[:2], self._grid(kind)]
        else:
            for stream, src in self.sources.items():
                src.data = {c: [] for c in self.view.columns[stream]}
        self.events.data = {c: [] for c in EVENT_COLUMNS}

    def refresh(self) -> None:
        names = self.hub.names()
        if names != list(self.chooser.options):
            self.chooser.options = names
        if self.robot is None and names:
            self.robot = names[0]
            self.chooser.value = self.robot
        if self.robot is None:
            return
        snap = self.hub.snapshot(self.robot, self.generation, self.kept, self.events_seen)
        if snap is None:
            self.status.text = (
                f"waiting for telemetry of {html.escape(self.robot)} in namespace {html.escape(self.hub.namespace)} ..."
            )
            return
        if snap["generation"] != self.generation or (snap["kind"] is not None and snap["kind"] != self.kind):
            self._clear(snap["kind"])
            if snap["generation"] == self.generation:  # the kind is known only now: take it all again
                snap = self.hub.snapshot(self.robot, -1, {}, 0)
        self.generation, self.kept, self.events_seen = snap["generation"], snap["kept"], snap["events_seen"]
        deg = self.view.degrees
        for stream, msgs in snap["series"].items():
            src = self.sources.get(stream)
            if src is None or not msgs:
                continue
            cols = _columns(msgs, self.view.columns[stream])
            for c in deg:
                if c in cols:
                    cols[c] = cols[c] * DEG
            src.stream(cols, rollover=self.window_points)
        shown = [e for e in snap["events"] if e["kind"] not in TABLE_SKIPS]
        if shown:
            self.events.stream({c: [e[c] for e in shown] for c in EVENT_COLUMNS}, rollover=self.hub.events_kept)
        lat = snap["lateness_us"]
        counts, _ = np.histogram(np.clip(lat, LATENESS_BINS_US[0], LATENESS_BINS_US[-1]), bins=LATENESS_BINS_US)
        self.hist.data = {**self.hist.data, "count": counts.astype(float)}
        p99 = float(np.percentile(lat, 99)) if len(lat) else math.nan
        loop = snap["loop"] or {}
        self.lat_fig.title.text = (
            f"wake-up lateness: window p99 {p99:.1f} us; run p99 "
            f"{loop.get('lateness_p99_us') or math.nan:.1f} us, missed {loop.get('missed', 0)}"
        )
        self.status.text = _status_html(snap)


def _status_html(snap: dict) -> str:
    cfg, last, loop = snap["config"] or {}, snap["last"] or {}, snap["loop"] or {}
    if snap["stale"]:
        data = (
            f"<b style='color:#b00'>NO DATA for {snap['age_s']:.1f} s</b>"
            if snap["age_s"] is not None
            else "<b style='color:#b00'>NO DATA</b>"
        )
    else:
        data = "<b style='color:#080'>live</b>"
    if snap["safe_state"]:
        arm = (
            f"<b style='color:#b00'>SAFE STATE: {html.escape(snap['safe_state'])}</b> "
            f"({html.escape(snap['safe_detail'][:120])})"
        )
    else:
        arm = "<b style='color:#080'>armed</b>" if last.get("enable") else "<b>disarmed</b>"
    run = html.escape(str(snap["run"]))
    if snap["pinned"]:
        which = f"run <b>{run}</b> (pinned)"
    elif snap["switched_from"]:
        which = (
            f"run <b>{run}</b> <b style='color:#b60'>(switched to the newest run from "
            f"{html.escape(snap['switched_from'])})</b>"
        )
    else:
        which = f"run <b>{run}</b> (the newest)"
    fields = [
        f"namespace <b>{html.escape(snap['namespace'])}</b>",
        f"robot <b>{html.escape(snap['robot'])}</b>",
        which,
        data,
        arm,
        f"scheme <b>{html.escape(str(cfg.get('controller', '?')))}</b>",
        f"profile <b>{html.escape(str(cfg.get('profile', '?')))}</b>",
        f"scenario {html.escape(str(cfg.get('scenario', '?')))}",
        f"{cfg.get('clock', '?')} clock, {cfg.get('rate_hz') or '?'} Hz",
        f"t = {last.get('t', math.nan):.2f} s",
        f"shown: 1 in {snap['every']}",
        f"dropped {loop.get('dropped', 0)}",
    ]
    return " &nbsp;|&nbsp; ".join(fields)
