"""``rig dashboard``: the web dashboard (``dashboards.web.server``), told the known
kinds' views (``rig.robots.registry``) for runs whose config carries none (recordings
older than the view in the config); a run's own view always wins. Bound beyond
127.0.0.1 without a token (``dashboards.web.login``) it refuses to start, in one line."""

from __future__ import annotations

import sys

from dashboards.web.login import LoginError
from rig.exits import EXIT_OK, EXIT_USAGE, SIGNAL_EXIT


def main(args) -> int:
    from dashboards.web.server import main as serve
    from rig.robots.registry import KINDS

    try:
        by = serve(args, views={k.view.pulse: k.view for k in KINDS.values() if k.view is not None})
    except LoginError as exc:
        print(f"rig dashboard: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return SIGNAL_EXIT.get(by or "", EXIT_OK)  # stopped cleanly by a signal: 130 / 143
