"""``rig record``: the MCAP recorder as its own process; ``rig record recover FILE``.

SIGINT and SIGTERM end the recording cleanly (the file is finished), then exit 130 / 143
(``rig.signals.StopSignals``); a SIGKILL leaves a file whose closed chunks ``rig record
recover`` keeps.
"""

from __future__ import annotations

import sys

from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from rig.robots import registry  # noqa: F401  (importing the kinds registers their message types)
from rig.signals import StopSignals
from telemetry.standard import from_args


def main(args) -> int:
    from telemetry.recorder import Recorder, RecorderError, recover

    if args.action == "recover":
        if not args.file:
            print("rig record recover: give the FILE to recover", file=sys.stderr)
            return EXIT_USAGE
        try:
            r = recover(args.file)
        except (OSError, RecorderError) as exc:
            print(f"rig record recover: {exc}", file=sys.stderr)
            return EXIT_USAGE  # nothing could be read
        print(f"wrote {r.path}: {r.summary().split(' (first: ')[0]}")
        for what in r.damage:
            print(f"rig record recover: {args.file}: {what}", file=sys.stderr)
        return EXIT_FAILED if r.lost else EXIT_OK
    from telemetry.intake import bounds
    from telemetry.session import open_session, resolve_connect, resolve_namespace, run_expr, runs_expr

    try:
        standard = from_args(args)
    except ValueError as exc:
        print(f"rig record: {exc}", file=sys.stderr)
        return EXIT_USAGE
    ns = resolve_namespace(args.namespace)
    key = args.key or (run_expr(ns, "*", args.run) if args.run else runs_expr(ns))
    stopped = StopSignals()
    try:
        with open_session(resolve_connect(args.connect), args.zenoh_config, args.listen) as session:
            rec = Recorder(
                session,
                args.out,
                key,
                flush_ms=args.flush_ms,
                rotate_mb=args.rotate_mb,
                rotate_s=args.rotate_s,
                metadata={"namespace": ns},
                namespace=None if args.key else ns,  # a key of its own: announced in its namespace
                foxglove_schemas=standard is not None,
                standard=standard,
                **bounds(args),
            )
            stopped.on_stop = rec.stop
            with stopped:
                print(
                    f"rig record: recording {key} to {args.out} (chunks closed every {args.flush_ms:g} ms) "
                    f"as recorder {rec.id}; SIGINT/SIGTERM to stop",
                    file=sys.stderr,
                    flush=True,
                )
                rec.run(args.duration)
    except RecorderError as exc:
        print(f"rig record: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(
        f"recorded {rec.recorded} messages of {rec.received} received ({rec.intake.summary()} and skipped) "
        f"to {', '.join(str(p) for p in rec.files) or 'no file (nothing arrived)'}"
    )
    return stopped.exit_code(EXIT_OK)  # the files finished: 130 / 143 after a signal, as the README says


def router(args) -> int:
    """``rig router``: a Zenoh router on loopback (zenoh-python in router mode), for runs
    whose controller, recorders and dashboards are separate processes; ``--config`` a
    router configuration of its own (docker/zenoh/router.json5: users and access control),
    whose endpoints ``--listen`` replaces. A file that cannot be used: one line, exit 2."""
    import json
    import time

    from telemetry.session import ZenohConfigError, default_endpoint, make_config, open_session

    config = getattr(args, "config", None)
    if config is not None:
        try:
            cfg = make_config(config_file=config, listen=args.listen)
            mode, where = (json.loads(cfg.get_json(k)) for k in ("mode", "listen/endpoints"))
        except ZenohConfigError as exc:
            print(f"rig router: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if mode != "router":
            print(f"rig router: {config}: mode is {mode!r}, not 'router'", file=sys.stderr)
            return EXIT_USAGE
        listen = ", ".join(where.get("router", []) if isinstance(where, dict) else where)
    else:
        listen = args.listen or default_endpoint()
    with StopSignals() as stop:
        opened = (
            open_session(config_file=config, listen=args.listen, mode="router")
            if config is not None
            else open_session(listen=listen, mode="router")
        )
        with opened:
            print(f"rig router: listening on {listen}; SIGINT/SIGTERM to stop", file=sys.stderr, flush=True)
            while not stop:
                time.sleep(0.1)
    return stop.exit_code(EXIT_OK)
