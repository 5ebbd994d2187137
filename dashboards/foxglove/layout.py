"""The Foxglove layout with the web dashboard's panels, built with ``foxglove.layouts``
(the SDK's own layout types) and written to ``afc-rig-layout.json`` beside this file.

``python -m dashboards.foxglove.layout [--robot NAME] [--out FILE]`` regenerates it; a
test checks the committed file is what this builds and that every message path names a
field of the rig's schemas. Time plots use each message's own ``t`` as the x axis, so the
layout reads the same on a live bridge (log time = receive time) and on an MCAP
recording (log time = ``t``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import foxglove.layouts as fl

HERE = Path(__file__).resolve().parent
LAYOUT_FILE = HERE / "afc-rig-layout.json"

#: (title, y label, [(state field, legend)]): the same plots as dashboards.web.app
TIME_PLOTS = (
    ("tracking errors", "m", (("e_x", "e_x"), ("e_y", "e_y"))),
    ("wheel torques: commanded and measured", "N m", (("tau_cmd_r", "cmd right"), ("tau_cmd_l", "cmd left"),
                                                      ("tau_meas_r", "meas right"), ("tau_meas_l", "meas left"))),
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


def build(robot: str = "wmr") -> fl.Layout:
    state, loop, events = f"rig/{robot}/state", f"rig/{robot}/loop", f"rig/{robot}/events"

    def xy(title, series, x_label, y_label):
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=f"{state}.{y}", x_value_path=f"{state}.{x}", label=label)
                   for x, y, label in series],
            x_axis_val="custom", x_axis_label=x_label, y_axis_label=y_label, show_legend=True))

    path = xy("path of C: reference, estimate, truth",
              (("x_ref", "y_ref", "reference"), ("x_est", "y_est", "estimate"), ("x_true", "y_true", "truth")),
              "x (m)", "y (m)")
    plots = [xy(title, [("t", f, label) for f, label in series], "t (s)", unit) for title, unit, series in TIME_PLOTS]
    status = fl.IndicatorPanel(title="motors", config=fl.IndicatorConfig(
        path=f"{state}.enable", style="background", fallback_color="#b00000", fallback_label="no data",
        rules=[fl.IndicatorRule(raw_value="true", operator="=", color="#008000", label="enabled"),
               fl.IndicatorRule(raw_value="false", operator="=", color="#b00000", label="disabled (safe state)")]))
    lat = fl.PlotPanel(title="lateness p99 of the run and deadlines missed", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{loop}.lateness_p99_us", x_value_path=f"{loop}.t", label="p99 (us)"),
               fl.PlotSeries(value=f"{loop}.missed", x_value_path=f"{loop}.t", label="missed")],
        x_axis_val="custom", x_axis_label="t (s)", show_legend=True))
    event_log = fl.TablePanel(title="faults and events", config=fl.TableConfig(topic_path=events))
    config = fl.RawMessagesPanel(title="run configuration", config=fl.RawMessagesConfig(topic_path=f"rig/{robot}/config"))

    def split(direction, *panels):
        return fl.SplitContainer(direction=direction, items=[fl.SplitItem(content=p) for p in panels])
    return fl.Layout(content=split(
        "column",
        split("row", status, config, event_log),
        split("row", path, plots[0], plots[1]),
        split("row", plots[2], plots[3], plots[4]),
        split("row", plots[5], lat)))


def render(robot: str = "wmr") -> str:
    return json.dumps(json.loads(build(robot).to_json()), indent=2) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="wmr")
    ap.add_argument("--out", default=str(LAYOUT_FILE))
    args = ap.parse_args(argv)
    Path(args.out).write_text(render(args.robot))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
