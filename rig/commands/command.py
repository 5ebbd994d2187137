"""``rig command``: an operator's command to a running robot over Zenoh (the laptop's side).

``rig command estop|rearm|arm|stop|heartbeat --robot NAME`` sends one query on
``<ns>/<robot>/@cmd/<command>`` (``telemetry.commands``) and prints the robot's reply:
accepted or refused, why, and its safety state. ``heartbeat --every S`` keeps sending
(the dead man's heartbeat, ``[safety] operator_timeout_ms``) until SIGINT/SIGTERM or
``--duration``, saying each change of the state (on stderr; ``--json``: each reply that
changed, on stdout). Exit 0 accepted, 1 refused or no reply; 130 / 143 when a signal
stopped it (the heartbeat's Ctrl-C).
"""

from __future__ import annotations

import sys
import time

from rig import jsonout
from rig.exits import EXIT_FAILED, EXIT_OK
from rig.signals import StopSignals


def _line(r: dict) -> str:
    st = r.get("state") or {}
    state = "armed" if st.get("armed") else f"safe state ({st.get('latched')})" if st else "state unknown"
    word = "accepted" if r["accepted"] else "refused"
    where = f"{r['robot']} (run {r['run']})" if r.get("run") else r["robot"]
    return f"{r['command']} {word} by {where}: {r['detail']}; {state}"


def main(args) -> int:
    from telemetry.commands import identity, send_command
    from telemetry.session import open_session, resolve_connect, resolve_namespace

    ns = resolve_namespace(args.namespace)
    by = identity()
    with StopSignals() as stop, open_session(resolve_connect(args.connect), args.zenoh_config, args.listen) as session:
        if not (args.order == "heartbeat" and args.every):
            r = send_command(session, ns, args.robot, args.order, by=by, reason=args.reason, timeout_s=args.timeout)
            print(jsonout.dumps("command", r) if args.json else f"rig command: {_line(r)}")
            return stop.exit_code(EXIT_OK if r["accepted"] else EXIT_FAILED)
        return stop.exit_code(_heartbeats(session, ns, args, by, stop))


def _heartbeats(session, ns: str, args, by: str, stop: StopSignals) -> int:
    """Send a heartbeat every ``--every`` s; print each change of the robot's answer."""
    from telemetry.commands import send_command

    end = time.monotonic() + args.duration if args.duration else float("inf")
    last = None
    print(f"rig command: heartbeat to {ns}/{args.robot} every {args.every:g} s as {by}", file=sys.stderr, flush=True)
    while not stop and time.monotonic() < end:
        t = time.monotonic()
        r = send_command(session, ns, args.robot, "heartbeat", by=by, timeout_s=min(args.timeout, args.every * 5))
        st = r.get("state") or {}
        now = (r["accepted"], st.get("armed"), st.get("latched"), r.get("run"))
        if now != last:  # each change: JSON on stdout with --json, else a line on stderr
            print(
                jsonout.dumps("command", r) if args.json else f"rig command: {_line(r)}",
                file=None if args.json else sys.stderr,
                flush=True,
            )
            last = now
        time.sleep(max(0.0, args.every - (time.monotonic() - t)))
    return EXIT_OK if last is not None and last[0] else EXIT_FAILED
