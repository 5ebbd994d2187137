"""``rig reproduce PAPER``: the paper's module (``rig.reproduce``), its ``--seconds``
checked before anything runs. SIGINT or SIGTERM stops it within a few seconds
(``rig.jobs``): the workers ended, the runs that finished kept (``results-partial.json``),
exit 130 or 143."""

from __future__ import annotations

import importlib
import sys

from rig.exits import EXIT_USAGE
from rig.jobs import Stopped, stopping
from rig.reproduce import SecondsError

MODULES = {"pendulum": "rig.reproduce.pendulum", "manipulator": "rig.reproduce.manipulator"}


def main(args) -> int:
    try:
        with stopping():
            return importlib.import_module(MODULES.get(args.paper, "rig.reproduce.wmr")).main(args)
    except SecondsError as exc:  # raised before anything runs
        print(f"rig reproduce {args.paper}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except Stopped as stop:  # what finished is kept, and said, where it was running (keep_finished)
        if stop.kept is None:
            print(f"rig reproduce {args.paper}: stopped by {stop.signal}, no results written", file=sys.stderr)
        return stop.exit
