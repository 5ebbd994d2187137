"""``rig health``: is a long-running service alive and doing its job (a container's
healthcheck; docker/compose.yaml). Each check given must pass; exit 0 if they all do,
1 with one line naming the first that did not.

* ``--tcp HOST:PORT`` (or ``tcp/HOST:PORT``): something accepts a connection there (the
  router, the Foxglove bridge, the emulator's CAN server).
* ``--http URL``: the URL answers with a status below 400 (the web dashboard).
* ``--liveliness KEYEXPR``: a Zenoh liveliness token is alive on it (a recorder's,
  ``<ns>/@recorder/*``), asked through the session ``--zenoh-config`` and the
  environment's identity open, as the service itself would.
* ``--query SELECTOR``: a Zenoh query on it is answered (a run's config queryable,
  ``<ns>/*/*/config``, lives while a controller publishes).
"""

from __future__ import annotations

import socket
import sys

from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE


def _tcp(endpoint: str, timeout_s: float) -> str | None:
    host, _, port = endpoint.split("/", 1)[-1].rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout_s):
            return None
    except (OSError, ValueError) as exc:
        return f"nothing accepts a connection on {endpoint} ({exc})"


def _http(url: str, timeout_s: float) -> str | None:
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as r:
            return None if r.status < 400 else f"{url} answered {r.status}"
    except urllib.error.HTTPError as exc:  # a status of 400 or more
        return f"{url} answered {exc.code}"
    except (OSError, ValueError) as exc:  # URLError is an OSError
        return f"{url} did not answer ({exc})"


def main(args) -> int:
    if not (args.tcp or args.http or args.liveliness or args.query):  # nothing to check is not healthy
        print("rig health: give what to check: --tcp, --http, --liveliness or --query", file=sys.stderr)
        return EXIT_USAGE
    failed = [why for why in (_tcp(e, args.timeout) for e in args.tcp or []) if why]
    failed += [why for why in (_http(u, args.timeout) for u in args.http or []) if why]
    if not failed and (args.liveliness or args.query):
        from telemetry.session import open_session, resolve_connect

        with open_session(resolve_connect(args.connect), args.zenoh_config, args.listen) as session:
            for expr in args.liveliness or []:
                if not session.liveliness_get(expr, timeout_s=args.timeout):
                    failed.append(f"no liveliness token on {expr}")
            for selector in args.query or []:
                if not session.get(selector, timeout_s=args.timeout):
                    failed.append(f"no reply to a query on {selector}")
    if failed:
        print(f"rig health: {failed[0]}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
