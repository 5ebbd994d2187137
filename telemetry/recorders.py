"""Who records: the recorders' presence (Zenoh liveliness tokens) and their
acknowledgements of what they wrote, defined once for the recorder and the publisher.

The key space (beside ``telemetry.session``'s)::

    <ns>/@recorder/<id>             a recorder's liveliness token, declared while it records
    <ns>/@recorder/<id>/received    its queryable: ``?run=<run id>`` -> what it wrote of that run

``@recorder`` is a verbatim chunk, like ``@cmd``: no ``*`` or ``**`` of a run's key
expression matches it. A token goes when its recorder stops, and also when its process
dies (the session's transport closes; Zenoh's liveliness, not a heartbeat of the rig's
own), so a controller that subscribes to ``recorders_expr`` with history knows which
recorders are alive (``Presence``).

An acknowledgement (``encode_ack``) is a small JSON object: the recorder's id, the run
and, per stream, the messages of that run it has written and flushed to its MCAP file.
The recorder answers a query from its writing thread after writing everything that had
arrived before the query (``telemetry.recorder``), so the counts of a query sent after a
publisher's last message include that message.
"""

from __future__ import annotations

import os
import re
import secrets
import socket
import threading

import orjson

RECORDERS = "@recorder"  #: the recorders' chunk (verbatim: no wildcard of a run matches it)
RECEIVED = "received"  #: a recorder's queryable: what it wrote of a run
ACK_VERSION = 1


def recorder_key(ns: str, recorder: str) -> str:
    """``<ns>/@recorder/<id>``: a recorder's liveliness token."""
    return f"{ns}/{RECORDERS}/{recorder}"


def recorders_expr(ns: str) -> str:
    """Every recorder's token in a namespace."""
    return f"{ns}/{RECORDERS}/*"


def received_key(ns: str, recorder: str) -> str:
    """``<ns>/@recorder/<id>/received``: where a recorder answers what it wrote of a run."""
    return f"{recorder_key(ns, recorder)}/{RECEIVED}"


def received_selector(ns: str, run: str) -> str:
    """The query every recorder of ``ns`` answers with what it wrote of ``run``."""
    return f"{ns}/{RECORDERS}/*/{RECEIVED}?run={run}"


def recorder_of(key: str) -> str | None:
    """The recorder id of a token's (or its queryable's) key, None for another key."""
    parts = key.split("/")
    return parts[2] if len(parts) >= 3 and parts[1] == RECORDERS and parts[2] else None


def new_recorder_id() -> str:
    """``<host>-<pid>-<4 hex digits>``: a key chunk (characters that cannot be one become
    ``_``), unique among the recorders of a machine and readable in a summary."""
    host = re.sub(r"[^A-Za-z0-9_\-]", "_", socket.gethostname()).strip("_") or "host"
    return f"{host}-{os.getpid()}-{secrets.token_hex(2)}"


def encode_ack(recorder: str, run: str, streams: dict[str, int]) -> bytes:
    return orjson.dumps({"v": ACK_VERSION, "recorder": recorder, "run": run, "streams": streams})


def decode_ack(payload: bytes) -> dict | None:
    """An acknowledgement (recorder, run, streams: {stream: messages}), or None if the
    payload is not one (a stranger's reply on the key: ignored, never a traceback)."""
    try:
        m = orjson.loads(payload)
    except (orjson.JSONDecodeError, TypeError):
        return None
    if not isinstance(m, dict) or not isinstance(m.get("recorder"), str) or not isinstance(m.get("run"), str):
        return None
    streams = m.get("streams")
    if not isinstance(streams, dict) or not all(
        isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool) and v >= 0 for k, v in streams.items()
    ):
        return None
    return {"recorder": m["recorder"], "run": m["run"], "streams": dict(streams)}


class Presence:
    """The recorders alive, from liveliness samples (``on_sample``: Zenoh's thread; it only
    sets state). ``changes`` counts every arrival and departure, ``lost`` the departures,
    so a reader that polls can tell a recorder replaced by another from none changed. A
    lock held for a few set operations only: the callback never waits on the reader."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.alive: set[str] = set()
        self.seen: set[str] = set()
        self.lost = 0
        self.changes = 0

    def on_sample(self, sample) -> None:
        rid = recorder_of(str(sample.key_expr))
        if rid is None:
            return
        self.update(rid, str(sample.kind).rsplit(".", 1)[-1] == "PUT")

    def update(self, rid: str, alive: bool) -> None:
        with self._lock:
            if alive and rid not in self.alive:
                self.alive.add(rid)
                self.seen.add(rid)
                self.changes += 1
            elif not alive and rid in self.alive:
                self.alive.discard(rid)
                self.lost += 1
                self.changes += 1

    def counts(self) -> tuple[int, int, int]:
        """(alive, lost, changes), read together."""
        with self._lock:
            return len(self.alive), self.lost, self.changes

    def summary(self) -> dict:
        with self._lock:
            return {"alive": sorted(self.alive), "seen": sorted(self.seen), "lost": self.lost}
