"""``rig export ros2 RECORDING``: a recording's run as a ROS 2 bag (the rosbag2 profile
of MCAP, CDR, standard message types: ``telemetry.ros2``, the kind's
``rig/robots/<kind>/ros2.py``; docs/ros2.md).

The recording is read as ``rig report`` reads it (``telemetry.replay``: a damaged file as
far as it survives, every message through the intake, what is refused counted and
skipped, said by why). Exit 0 when every message was exported, 1 when anything was
skipped (refused messages, a damaged file), 2 when nothing can be exported (not a
recording, no robot the rig knows, an output that exists without ``--force``).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

from rig import jsonout
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from rig.robots.registry import KINDS


def _out(args) -> Path:
    """The bag's directory: ``-o``, else ``<recording without .mcap>-ros2`` beside it."""
    if args.out:
        return Path(args.out)
    rec = Path(args.file)
    return rec.with_name(f"{rec.stem if rec.suffix == '.mcap' else rec.name}-ros2")


def _in_the_way(out: Path, force: bool) -> str | None:
    """Why ``out`` cannot be written (None: it can, once a bag there is removed): it
    exists, and ``--force`` was not given or it is no bag (a directory with a
    metadata.yaml) ``--force`` may replace."""
    if not out.exists() and not out.is_symlink():
        return None
    if not force:
        return f"{out} exists (give --force to replace it)"
    if not out.is_dir() or out.is_symlink() or not (out / "metadata.yaml").is_file():
        return f"{out} exists and is not a rosbag2 bag (no metadata.yaml): not replaced, even with --force"
    return None


def ros2(args) -> int:
    from mcap.exceptions import McapError

    from rig.commands.report import PULSES, _kind
    from telemetry.recorder import RecorderError
    from telemetry.replay import readable
    from telemetry.ros2 import ExportError, export

    out = _out(args)
    why = _in_the_way(out, args.force)
    if why is not None:
        print(f"rig export ros2: {why}", file=sys.stderr)
        return EXIT_USAGE
    stream_of = {kind: stream for stream, kind in PULSES.items()}
    begun = False  #: the bag at out is this command's (removed if it fails)
    with tempfile.TemporaryDirectory(prefix="rig-export-") as tmp:
        try:
            path, damage = readable(args.file, Path(tmp))
            if damage is not None:
                print(f"rig export ros2: {args.file}: {damage.summary()}; exporting what survives", file=sys.stderr)
            kind = _kind(path, args.robot, args.run)
            convert = KINDS[kind].ros2
            if convert is None:
                raise ValueError(f"{args.file}: the {kind} has no ROS 2 export")
            if out.exists():  # --force, on a bag: replaced once the recording reads
                shutil.rmtree(out)
            begun = True
            summary = export(path, out, stream_of[kind], convert, args.robot, args.run)
        except OSError as exc:  # it cannot be opened, the bag cannot be written
            if begun:
                shutil.rmtree(out, ignore_errors=True)
            print(f"rig export ros2: {exc.filename or args.file}: {exc.strerror or exc}", file=sys.stderr)
            return EXIT_USAGE
        except (ValueError, McapError, RecorderError, ExportError) as exc:
            if begun:  # not left half written
                shutil.rmtree(out, ignore_errors=True)
            print(f"rig export ros2: {exc}", file=sys.stderr)
            return EXIT_USAGE
    summary = {"recording": str(args.file), "kind": kind, **summary, "damage": damage and damage.summary()}
    skipped = summary["skipped"]
    if args.json:
        print(jsonout.dumps("export-ros2", summary))
    else:
        print(
            f"wrote {out}: {summary['messages']} messages on {len(summary['topics'])} topics from {args.file} "
            f"(run {summary['run'] or '-'} of {summary['robot']}; stamps: Unix time, t = 0 from "
            f"{summary['stamps_from']})"
        )
        width = max(len(t) for t in summary["topics"])
        for topic, t in summary["topics"].items():
            print(f"  {topic:<{width}}  {t['type']:<36}  {t['messages']:>8}")
    if skipped["messages"]:
        listed = ", ".join(f"{w}: {n}" for w, n in sorted(skipped["by_why"].items()))
        print(f"rig export ros2: {args.file}: skipped {skipped['messages']} messages ({listed})", file=sys.stderr)
    return EXIT_FAILED if skipped["messages"] or damage is not None else EXIT_OK
