"""``rig dashboard``: the web dashboard's server, a Zenoh subscriber and a Bokeh server in
one process.

One Zenoh session and one ``TelemetryHub`` serve every browser tab; each tab is a Bokeh
document (``dashboards.web.app.DashboardSession``) refreshed from the hub on the
server's event loop. The server binds to 127.0.0.1 unless told otherwise, and accepts
WebSocket connections only from the address it serves.
"""

from __future__ import annotations

import signal
import sys
from contextlib import contextmanager

from dashboards.hub import TelemetryHub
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
):
    """A started Bokeh server for ``hub`` (not yet looping: run ``server.io_loop.start()``,
    or let a test drive it from another thread); stopped on leaving the block. ``views``:
    pulse stream -> the view of a run whose config has none (``DashboardSession``)."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from dashboards.web.app import DashboardSession

    window_points = int(hub.window_s * hub.display_hz)

    def make_doc(doc):
        DashboardSession(doc, hub, robot=robot, refresh_ms=refresh_ms, window_points=window_points, views=views)

    origins = [f"{host}:{port}"] + ([f"localhost:{port}"] if host in ("127.0.0.1", "localhost") else [])
    server = Server(
        {"/": Application(FunctionHandler(make_doc))},
        address=host,
        port=port,
        allow_websocket_origin=origins,
        num_procs=1,
    )
    server.start()
    try:
        yield server
    finally:
        server.stop()


def main(args, views: dict | None = None) -> int:
    """``rig dashboard`` (``rig.commands.dashboard`` passes the known kinds' ``views``)."""
    from telemetry.session import open_session, resolve_connect, resolve_namespace

    if args.refresh_ms > 100:
        print("rig dashboard: --refresh-ms above 100 refreshes less than ten times a second", file=sys.stderr)
    ns = resolve_namespace(args.namespace)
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
        try:
            with dashboard_server(
                hub, host=args.host, port=args.port, robot=args.robot, refresh_ms=args.refresh_ms, views=views
            ) as server:
                loop = server.io_loop

                def stop(*_):
                    loop.add_callback_from_signal(loop.stop)

                for s in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(s, stop)
                which = f"run {args.run}" if args.run else "the newest run of each robot"
                print(
                    f"rig dashboard: serving http://{args.host}:{args.port}/ (Ctrl-C stops); namespace {ns}, {which}",
                    file=sys.stderr,
                    flush=True,
                )
                loop.start()
        finally:
            hub.close()
    return 0
