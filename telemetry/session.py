"""Zenoh sessions for the rig: the key space, defined once, and a session that always closes.

The key space (``key``, ``RunKey``)::

    <ns>/<robot>/<run>/<stream>     a run's telemetry (state, balance, imu, joints, loop, events, config)
    <ns>/<robot>/@cmd/<name>        commands to a robot, per robot and not per run (``command_key``)
    <ns>/@recorder/<id>[/received]  a recorder's liveliness token and its acknowledgements
                                    (``telemetry.recorders``)

``ns`` is the namespace: ``--namespace``, else ``RIG_NAMESPACE``, else
``default_namespace()`` (``rig-<login name>``, so two users' runs on one machine do not
meet; docs/decisions.md). ``run`` is made when a run starts (``new_run_id``: its UTC start
time to the millisecond and four random hex digits, so run ids sort by start time and
two processes never make the same one); it is in the run's ``config`` message too.
``@cmd`` is a Zenoh verbatim chunk: no ``*`` or ``**`` matches it, so a subscriber to
every run (``runs_expr``) never receives a command and a command key never looks like a
run. Key expressions: ``runs_expr(ns)`` every run in a namespace, ``robot_runs_expr(ns,
robot)`` one robot's runs, ``run_expr(ns, robot, run)`` one run. ``parse_key`` reads a
key back, including the single-run keys ``rig/<robot>/<stream>`` of older recordings
(run ``LEGACY_RUN``).

``open_session()`` is a context manager. Its default is embedded: a peer on loopback
that listens on the default endpoint if that port is free (so other local processes can
connect to it, nothing to install) and otherwise a client that connects to it; multicast
and gossip scouting are off in every configuration it builds, as this network is loopback only.
A client retries its endpoint at most every second once its router is gone
(``RECONNECT``), and so reconnects by itself within a second of the router's return.
``connect=`` joins a router or another peer (the command line's ``--connect``, else
``RIG_CONNECT``: ``resolve_connect``); ``config_file=`` takes a Zenoh JSON5
configuration as is (scouting is still switched off). Leaving the ``with`` block
undeclares what was declared through the session wrapper and closes the session, so no
process hangs at exit.

The default endpoint is ``DEFAULT_ENDPOINT`` (tcp/127.0.0.1:7447) unless the environment
sets ``RIG_ZENOH_ENDPOINT``: two rigs on one machine that must not meet at all (two
benches, the test suite's parallel workers) each take their own.
"""

from __future__ import annotations

import getpass
import json
import os
import re
import secrets
import socket
import time
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import zenoh

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: how a client retries its endpoint once its router is gone: every 100 ms at first, then
#: at most every second (zenoh 1.10's default backs off to 4 s, so a router restarted
#: after a few seconds was found again up to 4 s after it was back)
RECONNECT = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}
ENDPOINT_VARIABLE = "RIG_ZENOH_ENDPOINT"
NAMESPACE_VARIABLE = "RIG_NAMESPACE"
CONNECT_VARIABLE = "RIG_CONNECT"
COMMANDS = "@cmd"  #: the per-robot command chunk (verbatim: no wildcard matches it)
LEGACY_RUN = ""  #: the run of a ``rig/<robot>/<stream>`` key (recordings made before run ids)
_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")
_RUN_ID = re.compile(r"^(\d{8}T\d{6})\.(\d{3})Z-[0-9a-f]+$")
_FORBIDDEN = "/*$?#"


class SessionError(RuntimeError):
    """A Zenoh session could not be opened (no router at the endpoint, an endpoint in use,
    a bad configuration file): the message says which, in one line."""


class NamespaceError(ValueError):
    """A namespace or run id that is not one Zenoh key chunk (the message names the value)."""


def check_chunk(value: str, what: str = "namespace") -> str:
    """``value`` if it is one plain Zenoh key chunk: not empty, none of ``/ * $ ? #``, no
    space, not starting with ``@`` (verbatim chunks are the rig's own: ``@cmd``)."""
    bad = sorted({c for c in value if c in _FORBIDDEN or c.isspace()})
    if not value or bad or value.startswith("@"):
        why = (
            "it is empty"
            if not value
            else f"it contains {' '.join(repr(c) for c in bad)}"
            if bad
            else "it starts with '@' (reserved)"
        )
        raise NamespaceError(f"{what} {value!r}: not one Zenoh key chunk ({why}; no / * $ ? # or spaces)")
    return value


def _name(what: str, v: str) -> str:
    if not _NAME.match(v):
        raise ValueError(f"{what} name {v!r}: letters, digits, '-' and '_' only")
    return v


def default_namespace() -> str:
    """``rig-<login name>`` (characters a key chunk cannot hold become ``_``; ``rig-uid<N>``
    where the login name is unknown): one user's processes on one machine meet, another
    user's do not."""
    try:
        user = getpass.getuser()
    except Exception:  # no USER/LOGNAME and no passwd entry (a bare container)
        user = ""
    user = re.sub(r"[^A-Za-z0-9_.\-]", "_", user).strip("_") or f"uid{os.getuid()}"
    return f"rig-{user}"


def resolve_namespace(flag: str | None = None) -> str:
    """The namespace: ``flag`` (``--namespace``), else ``RIG_NAMESPACE``, else
    ``default_namespace()``; ``NamespaceError`` naming the value and where it came from."""
    if flag is not None:
        return check_chunk(flag)
    env = os.environ.get(NAMESPACE_VARIABLE)
    if env is not None:
        try:
            return check_chunk(env)
        except NamespaceError as exc:
            raise NamespaceError(f"{NAMESPACE_VARIABLE}: {exc}") from None
    return default_namespace()


def resolve_connect(flag: str | None = None) -> str | None:
    """The endpoint to connect to: ``flag`` (``--connect``), else ``RIG_CONNECT``, else
    None (the embedded default)."""
    return flag or os.environ.get(CONNECT_VARIABLE) or None


def new_run_id(unix_ns: int | None = None) -> str:
    """A run id: ``YYYYmmddTHHMMSS.mmmZ-xxxx``, the UTC start time to the millisecond and
    four random hex digits. Sorted as strings, run ids are in start order (to the ms)."""
    ns = time.time_ns() if unix_ns is None else unix_ns
    s, ms = divmod(ns // 1_000_000, 1000)
    return f"{time.strftime('%Y%m%dT%H%M%S', time.gmtime(s))}.{ms:03d}Z-{secrets.token_hex(2)}"


def run_start_ns(run: str) -> int | None:
    """The UTC start time (Unix ns, to the ms) a run id made by ``new_run_id`` says; None
    for any other id (a run of an older recording, one given by hand)."""
    import calendar

    m = _RUN_ID.match(run)
    if m is None:
        return None
    try:
        s = calendar.timegm(time.strptime(m.group(1), "%Y%m%dT%H%M%S"))
    except ValueError:
        return None
    return (s * 1000 + int(m.group(2))) * 1_000_000


@dataclass(frozen=True, order=True)
class RunKey:
    """One run in the key space: ``<namespace>/<robot>/<run>/<stream>``."""

    namespace: str
    robot: str
    run: str

    def __post_init__(self) -> None:
        check_chunk(self.namespace)
        _name("robot", self.robot)
        if self.run != LEGACY_RUN:
            check_chunk(self.run, "run id")

    def key(self, stream: str) -> str:
        return key(self.namespace, self.robot, self.run, stream)

    @property
    def expr(self) -> str:
        """Every stream of this run."""
        return run_expr(self.namespace, self.robot, self.run)


def key(ns: str, robot: str, run: str, stream: str) -> str:
    """``<ns>/<robot>/<run>/<stream>``; robot and stream are plain names (no / * $ #)."""
    check_chunk(ns)
    _name("robot", robot)
    check_chunk(run, "run id")
    _name("stream", stream)
    return f"{ns}/{robot}/{run}/{stream}"


def command_key(ns: str, robot: str, name: str) -> str:
    """``<ns>/<robot>/@cmd/<name>``: a command to a robot, whichever run it is in."""
    check_chunk(ns)
    return f"{ns}/{_name('robot', robot)}/{COMMANDS}/{_name('command', name)}"


def runs_expr(ns: str) -> str:
    """Every stream of every run in a namespace (commands excluded: ``@cmd`` is verbatim)."""
    return f"{check_chunk(ns)}/*/*/*"


def robot_runs_expr(ns: str, robot: str) -> str:
    """Every stream of one robot's runs in a namespace."""
    return f"{check_chunk(ns)}/{_name('robot', robot)}/*/*"


def run_expr(ns: str, robot: str, run: str) -> str:
    """Every stream of one run (``robot`` may be ``*``: a run id is unique on its own)."""
    return f"{check_chunk(ns)}/{robot if robot == '*' else _name('robot', robot)}/{check_chunk(run, 'run id')}/*"


@lru_cache(maxsize=4096)  # a subscriber parses the same few keys at every sample
def parse_key(k: str) -> tuple[RunKey, str] | None:
    """(the run, the stream) of a telemetry key; ``rig/<robot>/<stream>`` (older
    recordings) is run ``LEGACY_RUN`` of namespace ``rig``; None for anything else (a
    command, a foreign key)."""
    parts = k.split("/")
    try:
        if len(parts) == 4 and parts[2] != COMMANDS:
            return RunKey(parts[0], parts[1], parts[2]), parts[3]
        if len(parts) == 3 and parts[0] == "rig":
            return RunKey("rig", parts[1], LEGACY_RUN), parts[2]
    except ValueError:
        return None
    return None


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


_VARIABLE = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)(?::-([^}]*))?\}")
USER_VARIABLE = "RIG_ZENOH_USER"
PASSWORD_VARIABLE = "RIG_ZENOH_PASSWORD"
PASSWORD_FILE_VARIABLE = "RIG_ZENOH_PASSWORD_FILE"


class ZenohConfigError(SessionError, ValueError):
    """A Zenoh configuration file, or the credentials of the environment, that cannot be
    used: the message names the file (or variable) and what is wrong, in one line."""


def expand_variables(text: str, source: str = "<config>") -> str:
    """``text`` with ``${VAR}`` and ``${VAR:-default}`` replaced by the environment's
    values (a shell's syntax; ``default`` when VAR is unset or empty). Lines that are
    ``//`` comments are left as they are, so a comment may show the syntax. An unset
    variable without a default: ``ZenohConfigError`` naming ``source`` and the variable."""

    def one(m: re.Match) -> str:
        name, default = m.group(1), m.group(2)
        value = os.environ.get(name)
        if value:
            return value
        if default is not None:
            return default
        raise ZenohConfigError(f"{source}: ${{{name}}} is not set in the environment (and has no :-default)")

    return "".join(
        line if line.lstrip().startswith("//") else _VARIABLE.sub(one, line) for line in text.splitlines(keepends=True)
    )


def credentials() -> tuple[str, str] | None:
    """(user, password) from the environment: ``RIG_ZENOH_USER`` with ``RIG_ZENOH_PASSWORD``
    or ``RIG_ZENOH_PASSWORD_FILE`` (that file's content, stripped: a compose secret), or
    None when no user is set. Never read from a file in the repository."""
    user = os.environ.get(USER_VARIABLE)
    if not user:
        return None
    password = os.environ.get(PASSWORD_VARIABLE)
    path = os.environ.get(PASSWORD_FILE_VARIABLE)
    if not password and path:
        try:
            password = Path(path).read_text().strip()
        except OSError as exc:
            raise ZenohConfigError(f"{PASSWORD_FILE_VARIABLE}={path}: cannot read it ({exc.strerror})") from None
    if not password:
        raise ZenohConfigError(
            f"{USER_VARIABLE}={user} is set but {PASSWORD_VARIABLE} and {PASSWORD_FILE_VARIABLE} are not (or are empty)"
        )
    return user, password


def _from_file(config_file: str | Path) -> zenoh.Config:
    try:
        text = Path(config_file).read_text()
    except OSError as exc:
        raise ZenohConfigError(f"{config_file}: cannot read it ({exc.strerror})") from None
    text = expand_variables(text, str(config_file))
    try:
        return zenoh.Config.from_json5(text)
    except Exception as exc:  # zenoh raises its own error type for a bad file
        why = " ".join(str(exc).split())
        raise ZenohConfigError(f"{config_file}: not a usable Zenoh configuration ({why})") from None


def make_config(
    connect: str | None = None, config_file: str | Path | None = None, listen: str | None = None, mode: str = "peer"
) -> zenoh.Config:
    """A Zenoh configuration with scouting off. Without ``connect``/``config_file`` it is
    the embedded default: listen on ``default_endpoint()`` if free, else connect to it.
    A ``config_file`` is read with ``${VAR}`` expanded (``expand_variables``); ``connect``
    and ``listen`` (the command line's) replace its endpoints. The environment's
    ``credentials()``, if any, become ``transport/auth/usrpwd`` (user/password
    authentication; docs/deployment.md)."""
    if config_file is not None:
        cfg = _from_file(config_file)
        if connect:
            cfg.insert_json5("connect/endpoints", json.dumps([connect]))
        if listen:
            cfg.insert_json5("listen/endpoints", json.dumps([listen]))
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
        if connect:  # a router gone and back: found again within a second (RECONNECT)
            cfg.insert_json5("connect/retry", json.dumps(RECONNECT))
    creds = credentials()
    if creds is not None:
        cfg.insert_json5("transport/auth/usrpwd/user", json.dumps(creds[0]))
        cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(creds[1]))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    return cfg


def _endpoints(cfg: zenoh.Config, what: str) -> list[str]:
    """A configuration's ``connect``/``listen`` endpoints (a list, or one per mode)."""
    try:
        e = json.loads(cfg.get_json(f"{what}/endpoints"))
        mode = json.loads(cfg.get_json("mode"))
    except Exception:
        return []
    e = e.get(mode, []) if isinstance(e, dict) else e
    return [str(x) for x in e] if isinstance(e, list) else []


def _open_error(cfg: zenoh.Config, mode: str | None, exc: Exception) -> SessionError:
    """One line for a session zenoh would not open: where, and why in zenoh's words; a
    client that reached no router may have been refused for its credentials or
    certificate (zenoh says only "Unable to connect"). ``mode`` None: the file's."""
    try:  # the mode in effect (a peer joining someone is made a client: make_config)
        mode = str(json.loads(cfg.get_json("mode")))
    except Exception:
        mode = mode or "peer"
    connect, listen = _endpoints(cfg, "connect"), _endpoints(cfg, "listen")
    where = ", ".join(f"{w} {' '.join(e)}" for w, e in (("connecting to", connect), ("listening on", listen)) if e)
    why = " ".join(str(exc).split("  at ", 1)[0].split())  # zenoh's own words, without its source location
    if connect and "unable to connect" in why.lower():
        user = credentials()
        tls = any(e.startswith(("tls/", "quic/")) for e in connect)
        who = f"user {user[0]!r}" if user else f"none: {USER_VARIABLE} unset"
        why += f": no router answered there, or it refused this session's credentials ({who})"
        if tls:
            why += " or its certificate (or the router's was not trusted)"
    return SessionError(f"cannot open a Zenoh {mode} session{' ' + where if where else ''}: {why}")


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

    def liveliness_token(self, key_expr: str):
        """A liveliness token on ``key_expr``: alive while declared and while this
        session's process lives (``telemetry.recorders``)."""
        t = self.z.liveliness().declare_token(key_expr)
        self._declared.append(t)
        return t

    def liveliness_subscriber(self, key_expr: str, handler, history: bool = True):
        """``handler(sample)`` for each token on ``key_expr`` that appears (kind PUT) or
        goes (DELETE); with ``history`` the ones already alive come first."""
        s = self.z.liveliness().declare_subscriber(key_expr, handler, history=history)
        self._declared.append(s)
        return s

    def liveliness_get(self, key_expr: str, timeout_s: float = 1.0) -> list[str]:
        """The keys of the tokens alive on ``key_expr`` now (a query: it waits for the
        answers, at most ``timeout_s``)."""
        return [str(r.ok.key_expr) for r in self.z.liveliness().get(key_expr, timeout=timeout_s) if r.ok is not None]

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
    cfg = make_config(connect, config_file, listen, mode)
    try:
        s = Session(zenoh.open(cfg))
    except zenoh.ZError as exc:
        raise _open_error(cfg, None if config_file else mode, exc) from None
    try:
        yield s
    finally:
        s.close()
