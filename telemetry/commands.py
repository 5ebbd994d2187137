"""The operator's commands to a robot over Zenoh: their keys and messages, defined once,
the queryable that serves them in the controller's process and the query that sends them.

The key space (beside ``telemetry.session``'s)::

    <ns>/<robot>/@cmd/<command>     a query to the robot's run; its reply says accepted or
                                    refused, and why

``@cmd`` is verbatim: no ``*`` of a run's key expression matches it, so the router's
access-control lists give commands their own rules (docs/deployment.md). The commands
(``COMMANDS``):

=============  ===================================================================
``estop``      latch the safe state at once (any authorised operator, whatever the state)
``rearm``      leave the safe state after a fault, through the pre-arm checks
``arm``        arm a run started disarmed (``rig control --wait-arm``)
``stop``       end the run: zero torque, its summary, exit
``heartbeat``  an operator is there (the dead man, ``[safety] operator_timeout_ms``);
               the reply carries the run's safety state
=============  ===================================================================

A request (``REQUEST``) says who sends it (``by``: the sender's Zenoh user where it has
one, ``identity()``), an optional reason and an id; a reply (``REPLY``) names the command,
whether it was accepted, why, and the run's safety state after it. The router
authenticates the sender and its access-control lists decide who may query these keys;
the ``by`` it carries is the sender's own word (Zenoh 1.10 does not tell a queryable the
authenticated user; docs/deployment.md).

``CommandServer`` is the robot's side: one queryable on ``<ns>/<robot>/@cmd/*``, never on
the loop's thread. ``estop``, ``stop`` and ``heartbeat`` are answered in Zenoh's callback, as they
come (they only set flags: an e-stop never waits behind another command); the others, which
wait for the loop to judge them at its next period, on the server's own thread (at most
``MAX_PENDING`` waiting; beyond, refused as busy). A malformed request (not JSON, too
large, a field missing) or an unknown command is counted and refused in its reply, never
raised. The server's thread also watches its session's
link (its routers and peers, every ``LINK_POLL_S``) and tells the handler when the robot
becomes unreachable by its operators and when it is back (``link(up)``; back at once
when a query comes): a router restarted under an armed run is said in the run's events,
before the first command that comes through it.
"""

from __future__ import annotations

import getpass
import os
import queue
import secrets
import socket
import threading
import time

from telemetry.schemas import Field, MalformedPayload, MessageType
from telemetry.session import COMMANDS, check_chunk, command_key

COMMAND_NAMES = ("estop", "rearm", "arm", "stop", "heartbeat")
#: answered in Zenoh's callback as they arrive (they only set flags: never wait for the loop)
IMMEDIATE = ("estop", "stop", "heartbeat")
MAX_PENDING = 16  #: re-arms and arms waiting for the loop's judgment; beyond, refused as busy
MAX_REQUEST_BYTES = 4096
LINK_POLL_S = 0.1  #: how often the server's thread looks at its session's link
USER_VARIABLE = "RIG_ZENOH_USER"  #: the Zenoh user a process authenticates as (telemetry.session)

REQUEST = MessageType(
    "afc_rig.CommandRequest",
    "command",
    "An operator's command to a robot: a query on <ns>/<robot>/@cmd/<command>.",
    (
        Field("by", "string", "who sends it: the sender's Zenoh user, else its login and host"),
        Field("reason", "string", "why, in the operator's words (may be empty)"),
        Field("id", "string", "the request's id (random), echoed in the reply and the run's event"),
        Field("sent_unix_ns", "integer", "when it was sent (the sender's clock, Unix ns)"),
    ),
)

REPLY = MessageType(
    "afc_rig.CommandReply",
    "command_reply",
    "The robot's answer to a command: accepted or refused, why, and its safety state after it.",
    (
        Field("command", "string", "the command (estop, rearm, arm, stop, heartbeat)"),
        Field("id", "string", "the request's id"),
        Field("accepted", "boolean", "the command was carried out (or will be, at the loop's next period)"),
        Field("detail", "string", "what was done, or why it was refused"),
        Field("by", "string", "who sent it, as the request said"),
        Field("robot", "string", "the robot that answered"),
        Field("run", "string", "its run id"),
        Field("state", "object", "the run's safety state: armed, latched, detail, period, operator"),
    ),
)


def commands_expr(ns: str, robot: str) -> str:
    """Every command to one robot: ``<ns>/<robot>/@cmd/*``."""
    return f"{check_chunk(ns)}/{robot}/{COMMANDS}/*"


def identity() -> str:
    """Who this process is in a command: its Zenoh user (``RIG_ZENOH_USER``), else
    ``<login>@<host>`` (a session without authentication)."""
    user = os.environ.get(USER_VARIABLE)
    if user:
        return user
    try:
        login = getpass.getuser()
    except Exception:  # no login name in a bare container
        login = f"uid{os.getuid()}"
    return f"{login}@{socket.gethostname()}"


def request(by: str, reason: str = "") -> dict:
    return {"by": by, "reason": reason, "id": secrets.token_hex(6), "sent_unix_ns": time.time_ns()}


def decode_request(payload: bytes) -> dict:
    """The request in ``payload``; ``MalformedPayload`` (saying why) for anything else."""
    if len(payload) > MAX_REQUEST_BYTES:
        raise MalformedPayload(f"request of {len(payload)} bytes (at most {MAX_REQUEST_BYTES})")
    msg = REQUEST.decode(payload)
    if not msg["by"] or len(msg["by"]) > 128 or len(msg["reason"]) > 512:
        raise MalformedPayload("'by' must be 1 to 128 characters and 'reason' at most 512")
    return msg


def reply(command: str, req: dict, accepted: bool, detail: str, robot: str, run: str, state: dict) -> dict:
    return {
        "command": command,
        "id": req.get("id", ""),
        "accepted": bool(accepted),
        "detail": detail,
        "by": req.get("by", ""),
        "robot": robot,
        "run": run,
        "state": state,
    }


class CommandServer:
    """The robot's queryable on ``<ns>/<robot>/@cmd/*`` over ``session`` (a
    ``telemetry.session.Session``), serving ``handler``: an object with
    ``handle(command, request) -> (accepted, detail)`` and ``state() -> dict``, called
    from Zenoh's callback (``IMMEDIATE``) or the server's thread, never the loop's.
    ``robot``, ``run``: what the replies say. Close it (or leave its ``with``) before the
    session."""

    def __init__(self, session, ns: str, robot: str, run: str, handler) -> None:
        self.handler, self.robot, self.run = handler, robot, run
        self.info = session.z.info
        self.key = commands_expr(ns, robot)
        self.refused: dict[str, int] = {}  #: malformed or unknown requests, by why
        self.served: dict[str, int] = {}  #: requests answered, by command
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._link_lock = threading.Lock()
        self._up = self._linked()  #: the session reaches a router or a peer, as last seen
        self._lost = False  #: the link was lost and is not back yet (said to the handler)
        self._thread = threading.Thread(target=self._serve, name="commands", daemon=True)
        self._thread.start()
        self._queryable = session.queryable(self.key, self._on_query)

    def __enter__(self) -> CommandServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        try:
            self._queryable.undeclare()
        except Exception:  # the session closed first
            pass
        self._queue.put(None)
        self._thread.join(timeout=5.0)

    def _on_query(self, query) -> None:
        """Zenoh's callback: decode, answer the immediate ones, queue the rest."""
        if self._lost:  # a query came: the robot is reachable again (before the next poll)
            self._link(True)
        command = str(query.key_expr).rsplit("/", 1)[-1]
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            req = decode_request(payload)
        except MalformedPayload as exc:
            self._refuse(query, command, {}, "malformed", f"malformed request: {exc}")
            return
        if command not in COMMAND_NAMES:
            self._refuse(query, command, req, "unknown", f"unknown command {command!r} ({', '.join(COMMAND_NAMES)})")
            return
        if command in IMMEDIATE:
            self._answer(query, command, req)
        elif self._queue.qsize() >= MAX_PENDING:
            self._refuse(query, command, req, "busy", f"{MAX_PENDING} commands already wait for the loop's judgment")
        else:
            self._queue.put((query, command, req))

    def _serve(self) -> None:
        due = time.monotonic() + LINK_POLL_S
        while True:
            try:
                item = self._queue.get(timeout=max(0.0, due - time.monotonic()))
            except queue.Empty:
                item = ()
            if item is None:
                return
            if item:
                self._answer(*item)
            if time.monotonic() >= due:
                due = time.monotonic() + LINK_POLL_S
                self._link(self._linked())

    def _link(self, up: bool) -> None:
        """The link is ``up`` (a poll's finding, or a query that came): tell the handler
        when a link it had is lost, and when it is back (once each, from whichever thread
        sees it first; a lone peer that nobody has joined yet has lost nothing)."""
        with self._link_lock:
            was, self._up = self._up, up
            if up == was or (up and not self._lost) or (not up and not was):
                return
            self._lost = not up
        link = getattr(self.handler, "link", None)
        if link is not None:
            link(up)

    def _linked(self) -> bool:
        """The session reaches a router or a peer (a lone peer that listens: nobody yet)."""
        return bool(list(self.info.routers_zid())) or bool(list(self.info.peers_zid()))

    def _answer(self, query, command: str, req: dict) -> None:
        try:
            accepted, detail = self.handler.handle(command, req)
        except Exception as exc:  # the handler's own fault: refused, said, never raised into Zenoh
            accepted, detail = False, f"the robot could not carry it out: {type(exc).__name__}: {exc}"
        self.served[command] = self.served.get(command, 0) + 1
        self._send(query, reply(command, req, accepted, detail, self.robot, self.run, self.handler.state()))

    def _refuse(self, query, command: str, req: dict, why: str, detail: str) -> None:
        self.refused[why] = self.refused.get(why, 0) + 1
        self._send(query, reply(command, req, False, detail, self.robot, self.run, self.handler.state()))

    @staticmethod
    def _send(query, msg: dict) -> None:
        try:
            query.reply(query.key_expr, REPLY.encode(msg))
        except Exception:  # the querier gave up (its timeout) or the session is closing
            pass
        finally:
            query.drop()  # the final answer: the querier stops waiting


def send_command(
    session, ns: str, robot: str, command: str, *, by: str | None = None, reason: str = "", timeout_s: float = 2.0
) -> dict:
    """Send ``command`` to ``robot`` over ``session`` and wait for its reply (at most
    ``timeout_s``): the reply (``REPLY``'s fields), or one with ``accepted`` false and
    ``detail`` saying that none came (no such robot running, the router refused the
    query, the network). The query goes to every queryable of the robot (target all, no
    consolidation: two runs under one name both get the e-stop); where several answer, the
    first reply says so and names the others' runs (``also``)."""
    import zenoh

    key = command_key(ns, robot, command)
    req = request(by or identity(), reason)
    got: list[dict] = []
    for r in session.z.get(
        key,
        payload=REQUEST.encode(req),
        timeout=timeout_s,
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
    ):
        if r.ok is None:
            continue
        try:
            got.append(REPLY.decode(r.ok.payload.to_bytes()))
        except MalformedPayload as exc:
            got.append(reply(command, req, False, f"a malformed reply from {key}: {exc}", robot, "", {}))
    if not got:
        return reply(
            command,
            req,
            False,
            f"no reply from {key} within {timeout_s:g} s (no run of {robot!r} in namespace {ns!r}, "
            "the router refused the query, or the network)",
            robot,
            "",
            {},
        )
    first = got[0]
    if len(got) > 1:
        first["also"] = [{"run": g["run"], "accepted": g["accepted"], "detail": g["detail"]} for g in got[1:]]
        first["detail"] += f" (and {len(got) - 1} more run(s) of {robot!r} answered)"
    return first
