"""Operator commands from Foxglove: a client's publish on ``<robot>/command``, forwarded
to the robot over Zenoh (``telemetry.commands.send_command``), its reply published back on
``<robot>/command_reply``.

Only a bridge started with an operator identity (``rig foxglove --operator``: the
process's Zenoh user, ``telemetry.commands.identity()``, from ``RIG_ZENOH_USER`` beside
the ``--zenoh-config`` that authenticates it) forwards commands: it advertises Foxglove's
``clientPublish`` capability with the ``json`` encoding, and per robot the topics
``<robot>/command`` (``COMMAND_SCHEMA``: ``{"command": "estop", "reason": "..."}``; what it
forwarded is echoed there, with who and the request's id) and ``<robot>/command_reply``
(``telemetry.commands.REPLY``: accepted or refused, why, the run's safety state). Every
command goes to the robot as the bridge's identity (``by``); the reason says which
Foxglove client sent it. The router's access-control lists decide whether that identity
may command the robot (docs/deployment.md).

Without the identity the capability is not advertised, so the SDK itself refuses a
client's advertise and publish (its status message to the client says so); anything
that still reaches the ``CommandRelay`` is refused, counted (``no operator identity``)
and logged, never forwarded.

The SDK's callbacks only decode and check (``take``): a message not JSON, of an unknown
command or field, on a topic other than ``<robot>/command``, or not in ``json`` is counted
by why and dropped, with a reply saying why on the robot's reply topic where the robot is
known (else a status message to the clients). What passes is queued for one of two
threads: the e-stop's own (an e-stop never waits behind another command's round trip,
as the robot's ``CommandServer`` answers it at once) and the others'. At most
``max_pending`` wait in each; more are refused (``busy``). Each kind of refusal is logged
once (one line), its count in the summary at exit.
"""

from __future__ import annotations

import queue
import sys
import threading

import orjson

from telemetry.commands import COMMAND_NAMES, MAX_REQUEST_BYTES, REPLY, reply, send_command
from telemetry.schemas import Field, MalformedPayload, MessageType
from telemetry.session import command_key

COMMAND_TOPIC, REPLY_TOPIC = "command", "command_reply"  #: ``<robot>/command``, ``<robot>/command_reply``
COMMAND_TIMEOUT_S = 2.0  #: how long a forwarded command waits for the robot's reply
MAX_PENDING = 16  #: commands queued at most per thread (the e-stop's, the others')
MAX_REASON = 400  #: characters of a client's reason (the request allows 512 with the bridge's prefix)

#: what a Foxglove client publishes on ``<robot>/command``, and what the bridge echoes there
COMMAND = MessageType(
    "afc_rig.OperatorCommand",
    "command",
    "A command to the robot from a Foxglove client (rig foxglove --operator forwards it over Zenoh).",
    (
        Field("command", "string", "estop, rearm, arm, stop or heartbeat"),
        Field("reason", "string", "why, in the operator's words", optional=True),
        Field("by", "string", "set by the bridge: the identity it forwarded the command as", optional=True),
        Field("id", "string", "set by the bridge: the request's id (the reply's and the run's event)", optional=True),
    ),
)
CLIENT_FIELDS = ("command", "reason")  #: what a client's message may hold


def command_schema() -> dict:
    """``COMMAND``'s JSON Schema, its ``command`` one of ``COMMAND_NAMES``."""
    schema = COMMAND.json_schema()
    schema["properties"]["command"]["enum"] = list(COMMAND_NAMES)
    schema["properties"]["reason"]["maxLength"] = MAX_REASON
    return schema


def robot_of(topic: str) -> str | None:
    """The robot of a command topic (``wmr/command`` or ``/wmr/command``), or None."""
    parts = topic.removeprefix("/").split("/")
    if len(parts) != 2 or parts[1] != COMMAND_TOPIC:
        return None
    try:
        command_key("ns", parts[0], "estop")  # the robot's name is one a key may hold
    except ValueError:
        return None
    return parts[0]


def parse(data: bytes) -> dict:
    """A client's command message: ``MalformedPayload`` saying why for anything else."""
    if len(data) > MAX_REQUEST_BYTES:
        raise MalformedPayload(f"a message of {len(data)} bytes (at most {MAX_REQUEST_BYTES})")
    msg = COMMAND.decode(data)
    extra = sorted(set(msg) - set(CLIENT_FIELDS))
    if extra:
        raise MalformedPayload(f"unknown field(s) {extra}: a command holds only {list(CLIENT_FIELDS)}")
    if msg["command"] not in COMMAND_NAMES:
        raise MalformedPayload(f"unknown command {msg['command']!r:.40} ({', '.join(COMMAND_NAMES)})")
    if len(msg.get("reason", "")) > MAX_REASON:
        raise MalformedPayload(f"a reason of {len(msg['reason'])} characters (at most {MAX_REASON})")
    return msg


class CommandRelay:
    """The bridge's Foxglove ``ServerListener`` for client publishes. ``operator``: the
    identity commands are sent as (None: refuse them all); ``session``: the bridge's
    Zenoh session, ``namespace`` its namespace; ``channel(topic, schema)``: the bridge's
    channel for a topic (None if it may open no more); ``status(message)``: a warning to
    the clients."""

    def __init__(
        self,
        session,
        namespace: str,
        operator: str | None,
        channel,
        status,
        *,
        timeout_s: float = COMMAND_TIMEOUT_S,
        max_pending: int = MAX_PENDING,
    ) -> None:
        if not timeout_s > 0:
            raise ValueError(f"command timeout {timeout_s!r} s: must be > 0")
        if max_pending < 1:
            raise ValueError(f"max_pending {max_pending!r}: must be >= 1")
        self.session, self.namespace, self.operator = session, namespace, operator
        self.channel, self.status = channel, status
        self.timeout_s = timeout_s
        self.refused: dict[str, int] = {}  #: by why
        self.forwarded: dict[str, int] = {}  #: by command
        self.replies: dict[str, int] = {"accepted": 0, "refused": 0}  #: the robots' answers
        self._clients: dict[tuple[int, int], tuple[str, str]] = {}  #: (client, channel) -> (topic, encoding)
        self._lock = threading.Lock()
        self._queues = {name: queue.Queue(max_pending) for name in ("estop", "commands")}
        self._threads = [
            threading.Thread(target=self._serve, args=(q,), name=f"foxglove-{name}", daemon=True)
            for name, q in self._queues.items()
        ]
        for th in self._threads:
            th.start()

    # ------------------------------------------------------------ the SDK's callbacks
    def on_client_advertise(self, client, channel) -> None:
        if self.operator is None:
            self._refuse(None, "no operator identity", f"client {client.id} advertised {channel.topic!r}")
            return
        with self._lock:
            self._clients[(client.id, channel.id)] = (channel.topic, channel.encoding)
        robot = robot_of(channel.topic)
        if robot is not None:
            self.open(robot)  # its reply topic exists before the first command: the client subscribes

    def on_subscribe(self, client, channel) -> None:  # the SDK calls every callback it knows
        pass

    def on_unsubscribe(self, client, channel) -> None:
        pass

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        with self._lock:
            self._clients.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self.take(client.id, client_channel_id, bytes(data))

    # ------------------------------------------------------------ checks and queueing
    def take(self, client: int, channel_id: int, data: bytes) -> None:
        """A client's message: checked, then queued for its thread, or refused."""
        if self.operator is None:
            self._refuse(None, "no operator identity", f"a message from client {client}: not forwarded")
            return
        with self._lock:
            topic, encoding = self._clients.get((client, channel_id), ("", ""))
        if not topic:
            self._refuse(None, "unadvertised channel", f"client {client} published on channel {channel_id}")
            return
        robot = robot_of(topic)
        if robot is None:
            self._refuse(None, "wrong topic", f"{topic!r}: commands go on <robot>/{COMMAND_TOPIC}")
            return
        if encoding != "json":
            self._refuse(robot, "encoding", f"{topic!r} in {encoding!r}: commands are json")
            return
        try:
            msg = parse(data)
        except MalformedPayload as exc:
            self._refuse(robot, "malformed", f"on {topic!r}: {exc}")
            return
        q = self._queues["estop" if msg["command"] == "estop" else "commands"]
        try:
            q.put_nowait((client, robot, msg))
        except queue.Full:
            self._refuse(robot, "busy", f"{topic!r}: {q.maxsize} commands pending already", msg["command"])

    def _serve(self, q: queue.Queue) -> None:
        while (item := q.get()) is not None:
            self._forward(*item)

    def _forward(self, client: int, robot: str, msg: dict) -> None:
        command, said = msg["command"], msg.get("reason", "")
        reason = f"via Foxglove client {client}" + (f": {said}" if said else "")
        try:
            got = send_command(
                self.session, self.namespace, robot, command, by=self.operator, reason=reason, timeout_s=self.timeout_s
            )
        except Exception as exc:  # the session closing under it: said, never raised into a thread
            req = {"by": self.operator or "", "id": ""}
            got = reply(command, req, False, f"not sent: {type(exc).__name__}: {exc}", robot, "", {})
        with self._lock:
            self.forwarded[command] = self.forwarded.get(command, 0) + 1
            self.replies["accepted" if got["accepted"] else "refused"] += 1
        self._log(robot, COMMAND_TOPIC, {**msg, "by": self.operator, "id": got["id"]})
        self._log(robot, REPLY_TOPIC, got)
        verdict = "accepted" if got["accepted"] else "refused"
        print(
            f"rig foxglove: {command} to {robot} from Foxglove client {client} as {self.operator}: "
            f"{verdict} ({got['detail']})",
            file=sys.stderr,
            flush=True,
        )

    # ------------------------------------------------------------ what goes back
    def open(self, robot: str) -> bool:
        """The robot's command and reply topics (advertised to the clients): opened?"""
        return all(self._topic(robot, name) is not None for name in (COMMAND_TOPIC, REPLY_TOPIC))

    def _topic(self, robot: str, name: str):
        schema = command_schema() if name == COMMAND_TOPIC else REPLY.json_schema()
        return self.channel(f"{robot}/{name}", schema)

    def _log(self, robot: str, name: str, msg: dict) -> None:
        ch = self._topic(robot, name)
        if ch is not None:
            ch.log(orjson.dumps(msg))

    def _refuse(self, robot: str | None, why: str, detail: str, command: str = "") -> None:
        with self._lock:
            n = self.refused[why] = self.refused.get(why, 0) + 1
        text = f"refused ({why}): {detail}"
        if robot is not None and self.operator is not None:
            self._log(robot, REPLY_TOPIC, reply(command, {"by": self.operator}, False, text, robot, "", {}))
        else:
            self.status(f"rig foxglove: command {text}")
        if n == 1:  # each kind of refusal once; the counts are in the summary
            print(f"rig foxglove: a command {text} (counted; further ones only counted)", file=sys.stderr, flush=True)

    def summary(self) -> str:
        with self._lock:
            sent = ", ".join(f"{k} {v}" for k, v in sorted(self.forwarded.items())) or "none"
            refused = ", ".join(f"{v} {k}" for k, v in sorted(self.refused.items())) or "none"
            return (
                f"commands forwarded: {sent} (the robots accepted {self.replies['accepted']}, "
                f"refused {self.replies['refused']}); refused at the bridge: {refused}"
            )

    def close(self) -> None:
        for q in self._queues.values():
            try:
                q.put(None, timeout=self.timeout_s)  # after what is queued: the last replies go out
            except queue.Full:
                pass
        for th in self._threads:
            th.join(timeout=self.timeout_s * 2)
