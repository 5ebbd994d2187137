"""``rig foxglove``: the rig's Zenoh streams, live, on Foxglove's WebSocket protocol.

A Zenoh subscriber to every run in its namespace (``<ns>/*/*/*``), or to one run
(``--run``), in front of a ``foxglove-sdk`` WebSocket server. Per robot it follows one
run, the pinned one or else the newest it has seen (run ids sort by start time), and
republishes that run's streams on stable Foxglove topics ``<robot>/<stream>``
(``topic()``: ``wmr/state``...), so the layouts in ``dashboards/foxglove/`` name topics
that exist whichever run is live. Which run that is goes on ``<robot>/run`` (namespace,
robot, run, the run it switched from, pinned or not): sent at each switch and every
second for clients that connect later; a switch is printed too. Messages of a robot's
older runs are counted (``other_runs``) and dropped. Each topic has its stream's JSON
Schema (``telemetry.schemas``: the same schema the MCAP recorder writes). Payloads are
forwarded as they arrived (JSON, not decoded and re-encoded), after the checks of
``telemetry.intake`` (``FoxgloveBridge.intake``: a valid message of its stream, fields
in range, the sequence rising on its key): what fails them is counted by why and by key
and dropped. Beside them, unless ``foxglove_schemas=False`` (``rig foxglove
--no-foxglove-schemas``), each robot's run in Foxglove's standard schemas
(``telemetry.standard``, the recorder's same messages: FrameTransform on ``<robot>/tf``,
PoseInFrame on ``<robot>/pose``, Log on ``<robot>/log``, the path's SceneUpdate on
``<robot>/scene``; protobuf), stamped with the receive time. A channel lives as long as
the bridge, so there are at most ``max_channels``: a robot or stream that would need one
more is refused (``too many channels``). The log time is the receive time (Unix ns), as
Foxglove expects of a live source; the layout plots against each message's own ``t``.
The server binds to 127.0.0.1 unless told otherwise.

Started with an operator identity (``operator``; ``rig foxglove --operator``), the bridge
also forwards operator commands a Foxglove client publishes on ``<robot>/command`` and
publishes the robot's reply on ``<robot>/command_reply`` (``dashboards.foxglove.operator``);
without it, it advertises no client publish and forwards nothing.
"""

from __future__ import annotations

import signal
import sys
import threading
import time

import orjson

from dashboards.foxglove.operator import COMMAND_TIMEOUT_S, MAX_PENDING, CommandRelay
from telemetry.intake import KEY_IDLE_S, MAX_KEYS, Intake, bounds
from telemetry.session import resolve_namespace, run_expr, runs_expr
from telemetry.standard import Standard, StandardConfig, from_args
from telemetry.standard import schema as standard_schema
from telemetry.standard import topic as standard_topic

RUN = "run"  #: the topic ``<robot>/run``: the run the bridge shows for that robot
MAX_CHANNELS = 256  #: Foxglove channels a bridge opens at most (a robot takes its run's and one a stream)
RUN_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "afc_rig.BridgedRun",
    "description": "The run whose streams the bridge republishes on <robot>/<stream>.",
    "type": "object",
    "properties": {
        "namespace": {"type": "string", "description": "the namespace"},
        "robot": {"type": "string", "description": "the robot"},
        "run": {"type": "string", "description": "the run id shown"},
        "switched_from": {"type": ["string", "null"], "description": "the run shown before it, if any"},
        "pinned": {"type": "boolean", "description": "chosen with --run (else the newest run seen)"},
        "other_runs": {"type": "integer", "description": "messages of the robot's older runs dropped"},
    },
    "required": ["namespace", "robot", "run", "switched_from", "pinned", "other_runs"],
}


def topic(robot: str, stream: str) -> str:
    """The Foxglove topic of a robot's stream (``wmr/state``) or of its run (``wmr/run``)."""
    return f"{robot}/{stream}"


class FoxgloveBridge:
    def __init__(
        self,
        session,
        *,
        namespace: str | None = None,
        run: str | None = None,
        key_expr: str | None = None,
        host: str = "127.0.0.1",
        port: int = 8765,
        max_channels: int = MAX_CHANNELS,
        max_keys: int = MAX_KEYS,
        key_idle_s: float | None = KEY_IDLE_S,
        operator: str | None = None,
        command_timeout_s: float = COMMAND_TIMEOUT_S,
        max_pending: int = MAX_PENDING,
        foxglove_schemas: bool = True,
        standard: StandardConfig | None = None,
    ) -> None:
        import foxglove
        from foxglove.websocket import Capability

        if max_channels < 2:
            raise ValueError(f"max_channels {max_channels!r}: must be >= 2 (a robot's run and one stream)")
        self.standard = (StandardConfig() if standard is None else standard) if foxglove_schemas else None
        if self.standard is not None:
            self.standard.check("rig foxglove")
        self._standard: dict[str, Standard] = {}  #: robot -> its run's standard messages (``telemetry.standard``)
        self.intake = Intake(max_keys=max_keys, key_idle_s=key_idle_s)
        self.refused = self.intake.refused  #: by why (``telemetry.intake``; and ``too many channels``)
        self.max_channels = max_channels
        self._keys: dict[str, set] = {}  #: robot -> the keys of the run shown (their sequence state)
        self._refused_topics: set[str] = set()  #: standard topics refused past max_channels (said once)
        self.standard_failed = 0  #: messages no standard message could be made of (counted, forwarded all the same)
        self._foxglove = foxglove
        self.namespace = resolve_namespace(namespace)
        self.pinned_run = run
        self.key_expr = key_expr or (run_expr(self.namespace, "*", run) if run else runs_expr(self.namespace))
        self.context = foxglove.Context()  # its own: several bridges (tests) never share channels
        self.channels: dict[str, object] = {}
        self.operator = operator
        self.commands = CommandRelay(
            session,
            self.namespace,
            operator,
            self._command_channel,
            self._status,
            timeout_s=command_timeout_s,
            max_pending=max_pending,
        )
        self.server = foxglove.start_server(
            name="afc-rig",
            host=host,
            port=port,
            context=self.context,
            capabilities=[Capability.ClientPublish] if operator is not None else [],
            supported_encodings=["json"],
            server_listener=self.commands,
        )
        self.port = self.server.port
        self.runs: dict[str, dict] = {}  #: robot -> what its <robot>/run topic says
        self.forwarded = self.other_runs = 0
        self.lock = threading.Lock()
        session.subscriber(self.key_expr, self._on_sample)

    def _channel(self, name: str, mt=None):
        """The channel of topic ``name``: its schema ``mt``'s (a ``MessageType``), a
        JSON Schema dict (None: ``RUN_SCHEMA``), or a standard topic's name
        (``telemetry.standard``: protobuf). Under the lock."""
        ch = self.channels.get(name)
        if ch is None:
            if isinstance(mt, str):
                sname, encoding, data = standard_schema(mt)
                ch = self.channels[name] = self._foxglove.Channel(
                    name,
                    schema=self._foxglove.Schema(name=sname, encoding=encoding, data=data),
                    message_encoding=encoding,
                    context=self.context,
                )
                return ch
            if mt is None or isinstance(mt, dict):
                js = mt or RUN_SCHEMA
                schema = self._foxglove.Schema(name=js["title"], encoding="jsonschema", data=orjson.dumps(js))
            else:
                schema = self._foxglove.Schema(name=mt.name, encoding="jsonschema", data=mt.schema_bytes())
            ch = self.channels[name] = self._foxglove.Channel(
                name, schema=schema, message_encoding="json", context=self.context
            )
        return ch

    def _command_channel(self, name: str, schema: dict):
        """A command topic's channel (``CommandRelay``), or None past ``max_channels``."""
        with self.lock:
            if name not in self.channels and len(self.channels) >= self.max_channels:
                return None
            return self._channel(name, schema)

    def _status(self, message: str) -> None:
        self.server.publish_status(message, self._foxglove.StatusLevel.Warning)

    def _on_sample(self, sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        with self.lock:
            got = self._admit(key, payload)
        if got is None:
            return
        ch, announce, standard = got
        if announce is not None:
            self._log_run(announce)
            if self.operator is not None and announce["switched_from"] is None:
                self.commands.open(announce["robot"])  # its command topics, advertised
            was = f" (was {announce['switched_from']})" if announce["switched_from"] else ""
            print(
                f"rig foxglove: {announce['robot']}/* shows run {announce['run']} of namespace "
                f"{announce['namespace']}{was}",
                file=sys.stderr,
                flush=True,
            )
        now = time.time_ns()
        ch.log(payload, log_time=now)
        for sch, data in standard:
            sch.log(data, log_time=now)

    def _admit(self, key: str, payload: bytes):
        """(the channel to forward on, the run to announce or None, the standard messages
        to log with their channels), or None: the message is refused (counted) or of an
        older run (``other_runs``). Under the lock."""
        taken = self.intake.decode(key, payload)
        if taken is None:
            return None
        rk = taken.run
        if rk is None:
            self.intake.refuse(key, "not a run key")
            return None
        name = topic(rk.robot, taken.stream)
        shown = self.runs.get(rk.robot)
        announce = None
        if shown is None or shown["run"] != rk.run:
            pinned_out = self.pinned_run is not None and rk.run != self.pinned_run
            if pinned_out or (shown is not None and rk.run < shown["run"]):
                self.other_runs += 1
                if shown:
                    shown["other_runs"] += 1
                return None
            if shown is None and len(self.channels) + 2 > self.max_channels:
                self.intake.refuse(key, "too many channels")
                return None
            announce = self.runs[rk.robot] = {
                "namespace": rk.namespace,
                "robot": rk.robot,
                "run": rk.run,
                "switched_from": shown["run"] if shown else None,
                "pinned": self.pinned_run is not None,
                "other_runs": shown["other_runs"] if shown else 0,
            }
            self.intake.forget(self._keys.pop(rk.robot, ()))
        elif name not in self.channels and len(self.channels) >= self.max_channels:
            self.intake.refuse(key, "too many channels")
            return None
        if not self.intake.sequence(taken):
            return None
        self._keys.setdefault(rk.robot, set()).add(key)
        ch = self._channel(name, taken.mt)
        self.forwarded += 1
        return ch, announce, self._standard_messages(rk.robot, taken, announce is not None)

    def _standard_messages(self, robot: str, taken, new_run: bool) -> list:
        """The run's Foxglove standard messages of this one, stamped with the receive time
        (as the rig's on a live bridge), with their channels (``<robot>/tf``...); none
        past ``max_channels`` (counted once per topic). Under the lock."""
        if self.standard is None:
            return []
        conv = self._standard.get(robot)
        if conv is None or new_run:  # a new run: its path starts again
            conv = self._standard[robot] = Standard(robot, self.standard)
        out = []
        try:
            made = conv.convert(taken.stream, taken.msg, time.time_ns())
        except (ValueError, TypeError, OverflowError, KeyError):  # the rig's message still goes out
            self.standard_failed += 1
            return out
        for name, data in made:
            t = standard_topic(robot, name)
            if t not in self.channels and len(self.channels) >= self.max_channels:
                if t not in self._refused_topics:
                    self._refused_topics.add(t)
                    self.intake.refuse(t, "too many channels")
                continue
            out.append((self._channel(t, name), data))
        return out

    def _log_run(self, info: dict) -> None:
        with self.lock:
            ch = self._channel(topic(info["robot"], RUN))
        ch.log(orjson.dumps(info), log_time=time.time_ns())

    def announce(self) -> None:
        """Say again which run each robot's topics show (for clients that came later)."""
        with self.lock:
            shown = [dict(v) for v in self.runs.values()]
        for info in shown:
            self._log_run(info)

    def close(self) -> None:
        self.commands.close()
        for ch in self.channels.values():
            ch.close()
        self.server.stop()


def main(args) -> str | int | None:
    """``rig foxglove``: bridge until SIGINT or SIGTERM; the name of the signal that stopped
    it (``rig.commands.foxglove`` makes it the exit code, 130 / 143), or 2 for a bad option."""
    from telemetry.commands import USER_VARIABLE, identity
    from telemetry.session import open_session, resolve_connect

    try:
        standard = from_args(args)
    except ValueError as exc:
        print(f"rig foxglove: {exc}", file=sys.stderr)
        return 2  # a usage error (rig.exits.EXIT_USAGE)
    operator = identity() if args.operator else None
    if operator is not None:
        import os

        how = (
            f"the Zenoh user {operator!r} ({USER_VARIABLE})"
            if os.environ.get(USER_VARIABLE)
            else f"{operator!r}, unauthenticated (no {USER_VARIABLE}: the router cannot tell who it is)"
        )
        print(
            f"rig foxglove: operator commands on <robot>/command forwarded as {how}; replies on <robot>/command_reply",
            file=sys.stderr,
            flush=True,
        )
        if args.host not in ("127.0.0.1", "localhost", "::1"):
            print(
                f"rig foxglove: warning: --host {args.host} with --operator: whoever reaches ws://{args.host}:"
                f"{args.port}/ commands the robots as {operator!r} (the WebSocket has no login of its own)",
                file=sys.stderr,
                flush=True,
            )

    stopped = threading.Event()
    by: list[str] = []

    def stop(signum, _frame) -> None:
        by.append(signal.Signals(signum).name)
        stopped.set()

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, stop)
    with open_session(resolve_connect(args.connect), args.zenoh_config, args.listen) as session:
        bridge = FoxgloveBridge(
            session,
            namespace=args.namespace,
            run=args.run,
            key_expr=args.key,
            host=args.host,
            port=args.port,
            operator=operator,
            foxglove_schemas=standard is not None,
            standard=standard,
            **bounds(args, "max_channels", "command_timeout_s"),
        )
        try:
            which = f"run {args.run}" if args.run else "the newest run of each robot"
            print(
                f"rig foxglove: ws://{args.host}:{bridge.port}/ (open it in Foxglove: Open connection -> "
                f"Foxglove WebSocket; layout dashboards/foxglove/afc-rig-layout.json); {bridge.key_expr}, {which} "
                "on <robot>/<stream>, which run on <robot>/run",
                file=sys.stderr,
                flush=True,
            )
            while not stopped.wait(1.0):
                bridge.announce()
        finally:
            bridge.close()
    print(
        f"rig foxglove: forwarded {bridge.forwarded} messages; {bridge.intake.summary()} and "
        f"{bridge.other_runs} of older runs dropped; {bridge.commands.summary()}",
        file=sys.stderr,
    )
    return by[0] if by else None
