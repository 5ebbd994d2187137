"""The web dashboard's page: a Bokeh document per browser session, fed by the hub.

Every ``refresh_ms`` (100 by default: ten refreshes a second) the session takes what the
hub received since its last look and streams it into its data sources with a rollover
(the page keeps a bounded window, like the server). What it plots is the run's view
(``telemetry.view.View``: plots of stream fields, titles, axes), which the robot's kind
defines (``rig/robots/<kind>/view.py``) and the run publishes in its ``config``; the
page never names a kind's plots. A run whose config has no view (an older recording)
gets the view given for its pulse stream (``views``: ``rig dashboard`` passes the known
kinds'), or else its pulse stream raw (``raw_view``: every number, a plot each). The
models a test or a person can inspect by name: one source per stream the view draws,
named as the stream (``state``; ``balance`` and ``imu``; ``joints``), their published
values; the operator panel's (``dashboards.web.operator``: ``estop``, ``rearm``, ``arm``,
``safety``, ``reply``, ``beat``) unless the dashboard is view-only; ``events`` (faults,
re-arms and refusals; overruns are counted, not listed; a switch to a newer run is listed,
as a ``run`` event), ``lateness_hist``, ``status`` (the run's state as text: it starts
with the namespace, the robot and the run shown, says whether that run is pinned or the
newest followed, and names the run it switched from) and ``robot`` (the chooser).
"""

from __future__ import annotations

import html
import math

import numpy as np
from bokeh.layouts import column, gridplot, row
from bokeh.models import ColumnDataSource, DataTable, Div, Select, TableColumn
from bokeh.plotting import figure

from dashboards.hub import LATENESS_BINS_US
from dashboards.web.operator import OperatorPanel
from telemetry.schemas import MESSAGE_TYPES
from telemetry.view import Plot, Series, View

EVENT_COLUMNS = ("seq", "t", "kind", "reason", "detail")
PALETTE = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)
#: events the table leaves out: overruns come by the hundred on a busy machine and are
#: counted in the lateness plot's title (the loop stream's missed deadlines) instead
TABLE_SKIPS = ("overrun",)
KW = {"height": 260, "sizing_mode": "stretch_width", "tools": "pan,wheel_zoom,box_zoom,reset,save"}
DEG = 180.0 / math.pi


def _columns(states: list[dict], columns) -> dict:
    nan = math.nan
    return {c: np.array([nan if s[c] is None else s[c] for s in states], dtype=float) for c in columns}


def figures(view: View, sources: dict) -> list:
    """The view's plots, two to a row, drawn from ``sources`` (stream -> its source); the
    time plots share one time axis."""
    figs, like = [], None
    for p in view.plots:
        f = figure(title=p.title, x_axis_label=p.x_label, y_axis_label=p.web_unit, match_aspect=p.equal_axes, **KW)
        for i, s in enumerate(p.series):
            f.line(
                s.x,
                s.y,
                source=sources[p.stream],
                legend_label=s.label,
                color=PALETTE[i % len(PALETTE)],
                line_width=1.5,
            )
        f.legend.location = "top_left"
        f.legend.click_policy = "hide"
        if p.timed:
            if like is None:
                like = f
            else:
                f.x_range = like.x_range  # one time axis
        figs.append(f)
    return [figs[i : i + 2] for i in range(0, len(figs), 2)]


def raw_view(stream: str) -> View | None:
    """A stream's every number against time, a plot each: what the page shows of a run
    whose config has no view (an older recording) and whose kind it was not told of."""
    mt = MESSAGE_TYPES.get(stream)
    if mt is None:
        return None
    fields = [f for f in mt.fields if f.kind == "number" and f.name != "t"]
    return View(stream, tuple(Plot(f"{stream}.{f.name}", stream, "", (Series(f.name, f.name),)) for f in fields))


class DashboardSession:
    """One browser tab's document."""

    def __init__(
        self,
        doc,
        hub,
        *,
        robot: str | None,
        refresh_ms: int,
        window_points: int,
        views: dict | None = None,
        operator=None,
        beat_ms: int = 250,
    ) -> None:
        self.doc, self.hub = doc, hub
        #: pulse stream -> the view shown when a run's config has none (older recordings)
        self.fallback: dict[str, View] = dict(views or {})
        self.robot = robot
        self.generation, self.kept, self.events_seen = -1, {}, 0
        self.window_points = window_points
        self.view: View | None = None  #: what the page shows (``_pick``), None before it knows
        self.sources: dict = {}
        self.columns: dict = {}
        self.degrees: dict = {}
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
        #: the e-stop, re-arm and arm buttons and the safety state (``operator``: the server's
        #: ``OperatorLink``; None: a view-only dashboard)
        self.panel = None if operator is None else OperatorPanel(doc, operator, lambda: self.robot, beat_ms=beat_ms)
        top = [Div(text="<h2 style='margin:4px 0'>afc-rig</h2>"), header]
        if self.panel is not None:
            top.append(self.panel.root)
        self.fixed = len(top)  #: the children above the plots
        self.root = column(*top, Div(), sizing_mode="stretch_width")  # the plots come with the robot's kind
        doc.title = "afc-rig dashboard"
        doc.add_root(self.root)
        doc.add_periodic_callback(self.refresh, refresh_ms)

    def _pick(self, snap: dict) -> View | None:
        """The run's view (from its config), else the one given for its pulse stream, else
        its pulse stream raw; None before either is known."""
        if snap["view"] is not None:
            return snap["view"]
        kind = snap["kind"]
        return None if kind is None else self.fallback.get(kind) or raw_view(kind)

    def _grid(self, view: View):
        """The view's plots, with fresh sources (the page's models by name)."""
        self.view, self.columns, self.degrees = view, view.columns(), view.degrees()
        self.sources = {
            stream: ColumnDataSource({c: [] for c in cols}, name=stream) for stream, cols in self.columns.items()
        }
        rows = figures(view, self.sources) + [[self.lat_fig, self.table]]
        return gridplot(rows, sizing_mode="stretch_width", merge_tools=False)

    def _choose(self, attr, old, new) -> None:
        self.robot = new or None
        self.generation = -1  # start over for the new robot

    def _clear(self, view: View | None) -> None:
        if view != self.view:
            self.root.children = [*self.root.children[: self.fixed], self._grid(view) if view is not None else Div()]
            if view is None:
                self.view, self.sources, self.columns, self.degrees = None, {}, {}, {}
        else:
            for stream, src in self.sources.items():
                src.data = {c: [] for c in self.columns[stream]}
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
        view = self._pick(snap)
        if snap["generation"] != self.generation or view != self.view:
            self._clear(view)
            if snap["generation"] == self.generation:  # the view is known only now: take it all again
                snap = self.hub.snapshot(self.robot, -1, {}, 0)
        self.generation, self.kept, self.events_seen = snap["generation"], snap["kept"], snap["events_seen"]
        for stream, msgs in snap["series"].items():
            src = self.sources.get(stream)
            if src is None or not msgs:
                continue
            cols = _columns(msgs, self.columns[stream])
            for c in self.degrees[stream]:
                cols[c] = cols[c] * DEG
            src.stream(cols, rollover=self.window_points)
        shown = [e for e in snap["events"] if e["kind"] not in TABLE_SKIPS]
        if shown:
            self.events.stream({c: [e[c] for e in shown] for c in EVENT_COLUMNS}, rollover=self.hub.events_kept)
        lat = snap["lateness_us"]
        counts, _ = np.histogram(np.clip(lat, LATENESS_BINS_US[0], LATENESS_BINS_US[-1]), bins=LATENESS_BINS_US)
        self.hist.data = {**self.hist.data, "count": counts.astype(float)}
        self.lat_fig.title.text = lateness_title(snap, lat)
        self.status.text = _status_html(snap)


def lateness_title(snap: dict, lat) -> str:
    """The lateness histogram's title: the window's and the run's p99 wake-up lateness and
    the deadlines missed; a lockstep run has no wake-ups (its lateness is 0 by
    definition), so it says so instead of a figure; a figure not known yet is "n/a"."""
    cfg, loop = snap["config"] or {}, snap["loop"] or {}
    if cfg.get("clock") == "lockstep":
        return "wake-up lateness: lockstep clock (no wake-ups)"
    window = f"{float(np.percentile(lat, 99)):.1f} us" if len(lat) else "n/a"
    run = loop.get("lateness_p99_us")
    run_text = f"{run:.1f} us" if isinstance(run, (int, float)) and math.isfinite(run) else "n/a"
    return f"wake-up lateness: window p99 {window}; run p99 {run_text}, missed {loop.get('missed', 0)}"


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
