"""``rig dashboard``: the web dashboard's server, a Zenoh subscriber and a Bokeh server in
one process.

One Zenoh session and one ``TelemetryHub`` serve every browser tab; each tab is a Bokeh
document (``dashboards.web.app.DashboardSession``) refreshed from the hub on the
server's event loop. The server binds to 127.0.0.1 unless told otherwise, and accepts
WebSocket connections only from the address it serves; bound anywhere else it requires a
login (``dashboards.web.login``: a token, checked on the server for the page and its
WebSocket). Unless ``--view-only``, each page has the operator panel
(``dashboards.web.operator``): e-stop, re-arm and arm, sent over the same Zenoh session as
the dashboard's identity, and the heartbeat of its open page. The router's access-control
lists decide whether the robot hears them (a refused query gets no reply, and the page
says so).
"""

from __future__ import annotations

import asyncio
import signal
import sys
import threading
from contextlib import contextmanager

from dashboards.hub import TelemetryHub
from dashboards.web.login import LOCAL_HOSTS, resolve_token, token_auth
from telemetry.intake import bounds


@contextmanager
def dashboard_server(
    hub,
    *,
    host: str = "127.0.0.1",
    port: int = 8050,
    robot: str | None = None,
    refresh_ms: int = 100,
    views: dict | None = None,
    operator=None,
    beat_ms: int = 250,
    token: str | None = None,
):
    """A started Bokeh server for ``hub`` (not yet looping: run ``server.io_loop.start()``,
    or let a test drive it from another thread); stopped on leaving the block. ``views``:
    pulse stream -> the view of a run whose config has none (``DashboardSession``);
    ``operator``: the ``OperatorLink`` the pages' panels send over (None: no panel);
    ``beat_ms``: the pages' heartbeat interval; ``token``: the login required (None: none)."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from dashboards.web.app import DashboardSession

    window_points = int(hub.window_s * hub.display_hz)

    def make_doc(doc):
        DashboardSession(
            doc,
            hub,
            robot=robot,
            refresh_ms=refresh_ms,
            window_points=window_points,
            views=views,
            operator=operator,
            beat_ms=beat_ms,
        )

    origins = [f"{host}:{port}"] + ([f"localhost:{port}"] if host in LOCAL_HOSTS else [])
    auth = {}
    if token is not None:
        provider = token_auth(token)
        auth = {"auth_provider": provider, "cookie_secret": provider.cookie_secret}
    server = Server(
        {"/": Application(FunctionHandler(make_doc))},
        address=host,
        port=port,
        allow_websocket_origin=origins,
        num_procs=1,
        **auth,
    )
    server.start()
    try:
        yield server
    finally:
        server.stop()


@contextmanager
def dashboard_thread(hub, **options):
    """``dashboard_server(hub, **options)`` looping on a thread of its own, with an event
    loop of its own (a test's or a bench's dashboard, beside a run in the same process):
    yields the started server; stopped, and the thread joined, on leaving the block."""
    ready, box = threading.Event(), {}

    def serve() -> None:
        asyncio.set_event_loop(asyncio.new_event_loop())
        try:
            with dashboard_server(hub, **options) as server:
                box["server"] = server
                ready.set()
                server.io_loop.start()
        except BaseException as exc:  # said to the caller, in its thread
            box["error"] = exc
            ready.set()

    th = threading.Thread(target=serve, name="dashboard", daemon=True)
    th.start()
    ready.wait(60.0)
    if "server" not in box:
        raise RuntimeError(f"the dashboard did not start: {box.get('error', 'no answer in 60 s')!r}")
    server = box["server"]
    try:
        yield server
    finally:
        server.io_loop.add_callback(server.io_loop.stop)
        th.join(30.0)


def main(args, views: dict | None = None) -> str | None:
    """``rig dashboard`` (``rig.commands.dashboard`` passes the known kinds' ``views``),
    until SIGINT or SIGTERM: the name of the signal that stopped it (the command makes it
    the exit code, 130 / 143)."""
    from dashboards.web.operator import OperatorLink
    from telemetry.session import open_session, resolve_connect, resolve_namespace

    if args.refresh_ms > 100:
        print("rig dashboard: --refresh-ms above 100 refreshes less than ten times a second", file=sys.stderr)
    token = resolve_token(args.host, args.token_file)  # LoginError: rig.commands.dashboard says it
    ns = resolve_namespace(args.namespace)
    by: list[str] = []
    with open_session(resolve_connect(args.connect), args.zenoh_config, args.listen) as session:
        hub = TelemetryHub(
            session,
            namespace=ns,
            run=args.run,
            display_hz=args.display_hz,
            window_s=args.window_s,
            stale_after_s=args.stale_after_s,
            **bounds(args, "max_robots"),
        )
        link = None if args.view_only else OperatorLink(session, ns, timeout_s=args.command_timeout_s)
        try:
            with dashboard_server(
                hub,
                host=args.host,
                port=args.port,
                robot=args.robot,
                refresh_ms=args.refresh_ms,
                views=views,
                operator=link,
                beat_ms=args.heartbeat_ms,
                token=token,
            ) as server:
                loop = server.io_loop

                def stop(signum, _frame):
                    by.append(signal.Signals(signum).name)
                    loop.add_callback_from_signal(loop.stop)

                for s in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(s, stop)
                which = f"run {args.run}" if args.run else "the newest run of each robot"
                role = "view only" if link is None else f"commands as {link.by}"
                login = "login required" if token is not None else "no login"
                print(
                    f"rig dashboard: serving http://{args.host}:{args.port}/ (Ctrl-C stops); namespace {ns}, {which}; "
                    f"{role}; {login}",
                    file=sys.stderr,
                    flush=True,
                )
                loop.start()
        finally:
            if link is not None:
                link.close()
            hub.close()
    return by[0] if by else None
