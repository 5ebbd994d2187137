"""Zenoh sessions for the rig: the key space and a session that always closes.

Keys are ``rig/<robot>/<stream>`` (``key(robot, stream)``); a subscriber to every
robot's state uses ``rig/*/state``.

``open_session()`` is a context manager. Its default is embedded: a peer on loopback
that listens on the default endpoint if that port is free (so other local processes can
connect to it, nothing to install) and otherwise a client that connects to it; multicast
and gossip scouting are off in every configuration it builds, as this network is loopback only.
``connect=`` joins a router or another peer; ``config_file=`` takes a Zenoh JSON5
configuration as is (scouting is still switched off). Leaving the ``with`` block
undeclares what was declared through the session wrapper and closes the session, so no
process hangs at exit.

The default endpoint is ``DEFAULT_ENDPOINT`` (tcp/127.0.0.1:7447) unless the environment
sets ``RIG_ZENOH_ENDPOINT``: two rigs on one machine that must not meet (two benches, the
test suite's parallel workers) each take their own.
"""

from __future__ import annotations

import json
import os
import re
import socket
from contextlib import contextmanager
from pathlib import Path

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
ENDPOINT_VARIABLE = "RIG_ZENOH_ENDPOINT"
_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")


def key(robot: str, stream: str) -> str:
    """``rig/<robot>/<stream>``; robot and stream are plain names (no / * $ #)."""
    for what, v in (("robot", robot), ("stream", stream)):
        if not _NAME.match(v):
            raise ValueError(f"{what} name {v!r}: letters, digits, '-' and '_' only")
    return f"rig/{robot}/{stream}"


def default_endpoint() -> str:
    """The embedded default's endpoint: ``RIG_ZENOH_ENDPOINT``, else ``DEFAULT_ENDPOINT``."""
    return os.environ.get(ENDPOINT_VARIABLE) or DEFAULT_ENDPOINT


def _port_free(endpoint: str) -> bool:
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, int(port)))
        except OSError:
            return False
    return True


def free_endpoint() -> str:
    """A loopback TCP endpoint whose port is free now (for tests and benchmarks)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def make_config(
    connect: str | None = None, config_file: str | Path | None = None, listen: str | None = None, mode: str = "peer"
) -> zenoh.Config:
    """A Zenoh configuration with scouting off. Without ``connect``/``config_file`` it is
    the embedded default: listen on ``default_endpoint()`` if free, else connect to it."""
    if config_file is not None:
        try:
            cfg = zenoh.Config.from_file(str(config_file))
        except Exception as exc:  # zenoh raises its own error type for a bad file
            raise ValueError(f"{config_file}: not a usable Zenoh configuration ({exc})") from None
    else:
        cfg = zenoh.Config()
        if connect is None and listen is None:
            default = default_endpoint()
            if _port_free(default):
                listen = default
            else:
                connect = default
        if mode == "peer" and connect and not listen:
            mode = "client"  # joining someone (a router, or the peer that listens): a client of it
        cfg.insert_json5("mode", json.dumps(mode))
        cfg.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
        cfg.insert_json5("connect/endpoints", json.dumps([connect] if connect else []))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    return cfg


class Session:
    """A Zenoh session whose publishers, subscribers and queryables are undeclared, and
    the session closed, when it is closed (``with open_session() as s``)."""

    def __init__(self, z: zenoh.Session) -> None:
        self.z = z
        self._declared: list = []

    def publisher(self, key_expr: str):
        """Reliable, and blocking rather than dropping under congestion: only telemetry's
        publishing process ever puts, never the control loop, and a recording must hold
        every message (the loop's ring is where drops happen, counted)."""
        p = self.z.declare_publisher(
            key_expr, congestion_control=zenoh.CongestionControl.BLOCK, reliability=zenoh.Reliability.RELIABLE
        )
        self._declared.append(p)
        return p

    def subscriber(self, key_expr: str, handler):
        s = self.z.declare_subscriber(key_expr, handler)
        self._declared.append(s)
        return s

    def queryable(self, key_expr: str, handler):
        q = self.z.declare_queryable(key_expr, handler)
        self._declared.append(q)
        return q

    def get(self, selector: str, timeout_s: float = 2.0) -> list:
        """The replies' payloads (bytes) to a query."""
        out = []
        for reply in self.z.get(selector, timeout=timeout_s):
            if reply.ok is not None:
                out.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
        return out

    def close(self) -> None:
        while self._declared:
            try:
                self._declared.pop().undeclare()
            except Exception:  # already undeclared, or the session is going anyway
                pass
        self.z.close()


@contextmanager
def open_session(
    connect: str | None = None, config_file: str | Path | None = None, listen: str | None = None, mode: str = "peer"
):
    s = Session(zenoh.open(make_config(connect, config_file, listen, mode)))
    try:
        yield s
    finally:
        s.close()
