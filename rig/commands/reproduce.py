"""``rig reproduce PAPER``: the paper's module (``rig.reproduce``), its ``--seconds``
checked before anything runs."""

from __future__ import annotations

import importlib
import sys

from rig.exits import EXIT_USAGE
from rig.reproduce import SecondsError

MODULES = {"pendulum": "rig.reproduce.pendulum", "manipulator": "rig.reproduce.manipulator"}


def main(args) -> int:
    try:
        return importlib.import_module(MODULES.get(args.paper, "rig.reproduce.wmr")).main(args)
    except SecondsError as exc:  # raised before anything runs
        print(f"rig reproduce {args.paper}: {exc}", file=sys.stderr)
        return EXIT_USAGE
