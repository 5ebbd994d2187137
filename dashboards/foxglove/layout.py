"""The Foxglove layouts with the web dashboard's panels, built with ``foxglove.layouts``
(the SDK's own layout types) from a robot kind's view (``telemetry.view.View``: the same
plots the web dashboard draws, angles in radians here): ``build(view, robot)``.

The committed files beside this module (``afc-rig-layout.json``, the WMR's;
``afc-rig-pendulum-layout.json``; ``afc-rig-arm-layout.json``) are generated from each
kind's view by ``python -m rig.robots.layouts`` (the kinds are the rig's; this module
knows none); ``python -m dashboards.foxglove.layout VIEW.json --robot NAME --out FILE``
builds one from a view in a file (a run's config carries its view). A test checks the
committed files are what this builds, that every message path names a field of the
rig's schemas and every topic one the bridge serves. The topics are the bridge's stable
``<robot>/<stream>`` (``dashboards.foxglove.bridge.topic``: the run it follows,
whichever that is), ``<robot>/run`` (which run that is, in a panel), the operator's
``<robot>/command`` and ``<robot>/command_reply`` (``dashboards.foxglove.operator``),
and the standard ``<robot>/tf``, ``pose``, ``log`` and ``scene`` (``telemetry.standard``:
the 3D panel, following base_link in world, and the Log panel). Time plots use
each message's own ``t`` as the x axis (log time is the receive time on a live bridge).
An MCAP recording keeps the Zenoh keys, ``<ns>/<robot>/<run>/<stream>``, for the rig's
streams: for the plots, ``rig replay`` it with ``rig foxglove`` running; its standard
topics are the bridge's, so the 3D and Log panels show a recording opened as it is.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import foxglove.layouts as fl

from dashboards.foxglove.bridge import RUN, topic
from dashboards.foxglove.operator import COMMAND, COMMAND_TOPIC, REPLY_TOPIC
from telemetry.standard import BASE, FRAMES, WORLD
from telemetry.standard import topic as standard_topic
from telemetry.view import View

HERE = Path(__file__).resolve().parent  #: where the committed layouts are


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


def _operator_panels(robot: str):
    """The operator's buttons (Publish panels on ``<robot>/command``: they work with a
    bridge started ``--operator``) and the robot's replies (``<robot>/command_reply``)."""

    def button(command: str, text: str, color: str, why: str) -> fl.PublishPanel:
        return fl.PublishPanel(
            title=text,
            config=fl.PublishConfig(
                topic_name=topic(robot, COMMAND_TOPIC),
                datatype=COMMAND.name,
                button_text=text,
                button_tooltip=f"{command} (rig foxglove --operator forwards it; the reply is below)",
                button_color=color,
                advanced_view=False,
                value=json.dumps({"command": command, "reason": why}),
            ),
        )

    replies = fl.RawMessagesPanel(
        title="the robot's replies (accepted or refused, why)",
        config=fl.RawMessagesConfig(topic_path=topic(robot, REPLY_TOPIC)),
    )
    estop = button("estop", "E-STOP", "#b00000", "the Foxglove e-stop button")
    rearm = button("rearm", "re-arm", "#406080", "the Foxglove re-arm button")
    return _split("column", _split("row", estop, rearm), replies)


def _standard_panels(robot: str, pulse: str) -> tuple:
    """The robot in Foxglove's standard schemas (``telemetry.standard``): a 3D panel
    following base_link in world, its frames (``<robot>/tf``), pose and path scene, where
    the kind places its robot (its ``Frames``); and the Log panel of its events."""
    log = fl.LogPanel(
        title="faults and events (foxglove.Log: errors are faults)",
        config=fl.LogConfig(topic_to_render=standard_topic(robot, "log"), show_name=True),
    )
    if pulse not in FRAMES:
        return (log,)
    three_d = fl.ThreeDeePanel(
        title="the robot: its frames, pose and path (grey: reference)",
        config=fl.ThreeDeeConfig(
            fixed_frame=WORLD,
            follow_tf=BASE,
            follow_mode="follow-position",
            topics={
                standard_topic(robot, "scene"): fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                standard_topic(robot, "pose"): fl.BaseRendererPoseTopicSettings(visible=True, type="axis"),
            },
        ),
    )
    return three_d, log


def build(view: View, robot: str) -> fl.Layout:
    """A kind's layout from its view (``telemetry.view``): the panels every robot has
    (motors, the run shown and its configuration, the event log, the operator's e-stop and
    re-arm buttons with the replies), the 3D and Log panels, then the view's plots
    three to a row, then the lateness of each period (from the pulse stream) and the
    run's."""
    plots = [
        _xy(topic(robot, p.stream), p.title, [(s.x, s.y, s.label) for s in p.series], p.x_label, p.unit)
        for p in view.plots
    ]
    per_period = _xy(
        topic(robot, view.pulse), "wake-up lateness per period", [("t", "lateness_us", "lateness")], "t (s)", "us"
    )
    status, config, event_log, lat = _run_panels(robot, view.pulse)
    panels = [*plots, per_period, lat]
    rows = [_split("row", *panels[i : i + 3]) for i in range(0, len(panels), 3)]
    top = _split("row", status, config, event_log, _operator_panels(robot))
    return fl.Layout(content=_split("column", top, _split("row", *_standard_panels(robot, view.pulse)), *rows))


def render(view: View, robot: str) -> str:
    """The layout's JSON, as the committed files hold it."""
    return json.dumps(json.loads(build(view, robot).to_json()), indent=2) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("view", help="a view as JSON (telemetry.view.View.to_dict(); a run's config has one)")
    ap.add_argument("--robot", required=True, help="the robot's name in the key space")
    ap.add_argument("--out", required=True, help="where to write the layout")
    args = ap.parse_args(argv)
    view = View.from_dict(json.loads(Path(args.view).read_text()))
    Path(args.out).write_text(render(view, args.robot))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
