"""The Foxglove layouts of the robot kinds, generated from their views:
``python -m rig.robots.layouts [--kind NAME] [--robot NAME] [--out FILE]`` writes each
kind's (``Kind.view``, through ``dashboards.foxglove.layout.build``) to its committed
file in ``dashboards/foxglove/`` (``Kind.foxglove_layout``), for the robot named as the
kind unless ``--robot`` says otherwise."""

from __future__ import annotations

import argparse
from pathlib import Path

from dashboards.foxglove.layout import HERE, render
from rig.robots.registry import KINDS


def layouts() -> dict[str, Path]:
    """kind -> its committed layout file (the kinds with a view)."""
    return {name: HERE / k.foxglove_layout for name, k in KINDS.items() if k.view is not None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    files = layouts()
    ap.add_argument("--kind", choices=sorted(files), help="one kind's layout (default: every kind's)")
    ap.add_argument("--robot", help="the robot's name in the key space (default: the kind's)")
    ap.add_argument("--out", help="where to write it (default: the committed file)")
    args = ap.parse_args(argv)
    if (args.robot or args.out) and not args.kind:
        ap.error("--robot and --out are for one kind's layout (--kind)")
    for name in [args.kind] if args.kind else sorted(files):
        out = Path(args.out) if args.out else files[name]
        view = KINDS[name].view
        assert view is not None
        out.write_text(render(view, args.robot or name))
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
