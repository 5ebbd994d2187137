"""What the commands share of the command line's options: ``publish_run``'s keyword
arguments from the telemetry options."""

from __future__ import annotations

from telemetry.session import resolve_connect, resolve_namespace


def telemetry_options(args) -> dict | None:
    """``publish_run``'s keyword arguments from the command line, or None (no telemetry):
    the namespace is ``--namespace``, else ``RIG_NAMESPACE``, else the default; the
    endpoint ``--connect``, else ``RIG_CONNECT`` (``telemetry.session``)."""
    if not args.telemetry:
        return None
    return {
        "robot": args.robot,
        "namespace": resolve_namespace(args.namespace),
        "connect": resolve_connect(args.connect),
        "config_file": args.zenoh_config,
        "listen": args.listen,
        "wait_subscribers_s": args.wait_subscribers,
        "flush_s": args.telemetry_flush_ms * 1e-3,
    }
