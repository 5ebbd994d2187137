"""The web dashboard's page: a Bokeh document per browser session, fed by the hub.

Every ``refresh_ms`` (100 by default: ten refreshes a second) the session takes what the
hub received since its last look and streams it into its data sources with a rollover
(the page keeps a bounded window, like the server). The models a test or a person can
inspect by name: ``state`` (the decimated state messages, their published values),
``events`` (faults, re-arms and refusals; overruns are counted, not listed), ``lateness_hist``, ``status`` (the run's state as text) and ``robot`` (the
chooser).
"""

from __future__ import annotations

import html
import math

import numpy as np
from bokeh.layouts import column, gridplot, row
from bokeh.models import ColumnDataSource, DataTable, Div, Select, TableColumn
from bokeh.plotting import figure

from dashboards.hub import LATENESS_BINS_US

#: the state fields a plot draws, in the ``state`` source (null -> NaN)
STATE_COLUMNS = ("seq", "t", "x_ref", "y_ref", "x_est", "y_est", "x_true", "y_true", "e_x", "e_y",
                 "tau_cmd_r", "tau_cmd_l", "tau_meas_r", "tau_meas_l", "i_r", "i_l", "in_r", "in_l",
                 "td_r", "td_l", "lateness_us")
EVENT_COLUMNS = ("seq", "t", "kind", "reason", "detail")
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e")
#: events the table leaves out: overruns come by the hundred on a busy machine and are
#: counted in the lateness plot's title (the loop stream's missed deadlines) instead
TABLE_SKIPS = ("overrun",)


def _columns(states: list[dict]) -> dict:
    nan = math.nan
    return {c: np.array([nan if s[c] is None else s[c] for s in states], dtype=float) for c in STATE_COLUMNS}


def _lines(fig, source, series) -> None:
    for (field, label), color in zip(series, PALETTE):
        fig.line("t", field, source=source, legend_label=label, color=color, line_width=1.5)
    fig.legend.location = "top_left"
    fig.legend.click_policy = "hide"


class DashboardSession:
    """One browser tab's document."""

    def __init__(self, doc, hub, *, robot: str | None, refresh_ms: int, window_points: int) -> None:
        self.doc, self.hub = doc, hub
        self.robot = robot
        self.generation, self.kept, self.events_seen = -1, 0, 0
        self.window_points = window_points
        self.state = ColumnDataSource({c: [] for c in STATE_COLUMNS}, name="state")
        self.events = ColumnDataSource({c: [] for c in EVENT_COLUMNS}, name="events")
        self.hist = ColumnDataSource({"left": LATENESS_BINS_US[:-1], "right": LATENESS_BINS_US[1:],
                                      "count": np.zeros(len(LATENESS_BINS_US) - 1)}, name="lateness_hist")
        self.status = Div(name="status", text="waiting for telemetry on rig/*/state ...",
                          sizing_mode="stretch_width")
        self.chooser = Select(name="robot", title="robot", value=robot or "", options=[robot] if robot else [])
        self.chooser.on_change("value", self._choose)
        doc.title = "afc-rig dashboard"
        doc.add_root(self._layout())
        doc.add_periodic_callback(self.refresh, refresh_ms)

    def _layout(self):
        kw = {"height": 260, "sizing_mode": "stretch_width", "tools": "pan,wheel_zoom,box_zoom,reset,save"}
        path = figure(title="path of C: reference, estimate, truth", x_axis_label="x (m)", y_axis_label="y (m)",
                      match_aspect=True, **kw)
        for (x, y, label), color in zip((("x_ref", "y_ref", "reference"), ("x_est", "y_est", "estimate"),
                                         ("x_true", "y_true", "truth")), PALETTE):
            path.line(x, y, source=self.state, legend_label=label, color=color, line_width=1.5)
        path.legend.location = "top_left"
        errors = figure(title="tracking errors", x_axis_label="t (s)", y_axis_label="m", **kw)
        _lines(errors, self.state, (("e_x", "e_x"), ("e_y", "e_y")))
        torques = figure(title="wheel torques: commanded and measured (Kt i)", x_axis_label="t (s)",
                         y_axis_label="N m", **kw)
        _lines(torques, self.state, (("tau_cmd_r", "cmd right"), ("tau_cmd_l", "cmd left"),
                                     ("tau_meas_r", "meas right"), ("tau_meas_l", "meas left")))
        currents = figure(title="motor currents", x_axis_label="t (s)", y_axis_label="A", **kw)
        _lines(currents, self.state, (("i_r", "right"), ("i_l", "left")))
        inertia = figure(title="inertia estimates IN (Eq. 50)", x_axis_label="t (s)", y_axis_label="kg m^2", **kw)
        _lines(inertia, self.state, (("in_r", "right"), ("in_l", "left")))
        dist = figure(title="estimated disturbance torque (Eq. 46)", x_axis_label="t (s)", y_axis_label="N m", **kw)
        _lines(dist, self.state, (("td_r", "right"), ("td_l", "left")))
        for f in (torques, currents, inertia, dist):
            f.x_range = errors.x_range  # one time axis
        self.lat_fig = figure(title="wake-up lateness (window)", x_axis_type="log", x_axis_label="us",
                              y_axis_label="periods", **kw)
        self.lat_fig.quad(left="left", right="right", top="count", bottom=0, source=self.hist, color=PALETTE[0])
        table = DataTable(source=self.events, height=260, sizing_mode="stretch_width", index_position=None,
                          columns=[TableColumn(field="t", title="t (s)", width=70),
                                   TableColumn(field="kind", title="kind", width=90),
                                   TableColumn(field="reason", title="reason", width=110),
                                   TableColumn(field="detail", title="detail", width=500)])
        grid = gridplot([[path, errors], [torques, currents], [inertia, dist], [self.lat_fig, table]],
                        sizing_mode="stretch_width", merge_tools=False)
        header = row(self.chooser, self.status, sizing_mode="stretch_width")
        return column(Div(text="<h2 style='margin:4px 0'>afc-rig</h2>"), header, grid, sizing_mode="stretch_width")

    def _choose(self, attr, old, new) -> None:
        self.robot = new or None
        self.generation = -1  # start over for the new robot

    def _clear(self) -> None:
        self.state.data = {c: [] for c in STATE_COLUMNS}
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
            self.status.text = f"waiting for telemetry on rig/{html.escape(self.robot)}/state ..."
            return
        if snap["generation"] != self.generation:
            self._clear()
        self.generation, self.kept, self.events_seen = snap["generation"], snap["kept"], snap["events_seen"]
        if snap["states"]:
            self.state.stream(_columns(snap["states"]), rollover=self.window_points)
        shown = [e for e in snap["events"] if e["kind"] not in TABLE_SKIPS]
        if shown:
            self.events.stream({c: [e[c] for e in shown] for c in EVENT_COLUMNS}, rollover=self.hub.events_kept)
        lat = snap["lateness_us"]
        counts, _ = np.histogram(np.clip(lat, LATENESS_BINS_US[0], LATENESS_BINS_US[-1]), bins=LATENESS_BINS_US)
        self.hist.data = {**self.hist.data, "count": counts.astype(float)}
        p99 = float(np.percentile(lat, 99)) if len(lat) else math.nan
        loop = snap["loop"] or {}
        self.lat_fig.title.text = (f"wake-up lateness: window p99 {p99:.1f} us; run p99 "
                                   f"{loop.get('lateness_p99_us') or math.nan:.1f} us, missed {loop.get('missed', 0)}")
        self.status.text = _status_html(snap)


def _status_html(snap: dict) -> str:
    cfg, last, loop = snap["config"] or {}, snap["last"] or {}, snap["loop"] or {}
    if snap["stale"]:
        data = (f"<b style='color:#b00'>NO DATA for {snap['age_s']:.1f} s</b>" if snap["age_s"] is not None
                else "<b style='color:#b00'>NO DATA</b>")
    else:
        data = "<b style='color:#080'>live</b>"
    if snap["safe_state"]:
        arm = (f"<b style='color:#b00'>SAFE STATE: {html.escape(snap['safe_state'])}</b> "
               f"({html.escape(snap['safe_detail'][:120])})")
    else:
        arm = "<b style='color:#080'>armed</b>" if last.get("enable") else "<b>disarmed</b>"
    fields = [data, arm,
              f"scheme <b>{html.escape(str(cfg.get('controller', '?')))}</b>",
              f"profile <b>{html.escape(str(cfg.get('profile', '?')))}</b>",
              f"scenario {html.escape(str(cfg.get('scenario', '?')))}",
              f"{cfg.get('clock', '?')} clock, {cfg.get('rate_hz') or '?'} Hz",
              f"t = {last.get('t', math.nan):.2f} s",
              f"shown: 1 in {snap['every']}", f"dropped {loop.get('dropped', 0)}"]
    return " &nbsp;|&nbsp; ".join(fields)
