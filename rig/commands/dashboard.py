"""``rig dashboard``: the web dashboard (``dashboards.web.server``), told the known
kinds' views (``rig.robots.registry``) for runs whose config carries none (recordings
older than the view in the config); a run's own view always wins."""

from __future__ import annotations


def main(args) -> int:
    from dashboards.web.server import main as serve
    from rig.robots.registry import KINDS

    return serve(args, views={k.view.pulse: k.view for k in KINDS.values() if k.view is not None})
