"""``rig bench --dashboard``: what watching a run costs the loop, and what the watchers
cost the machine.

Alternating rounds of three ``rig control robot-circle --clock realtime --cpu 0`` runs:
telemetry off; telemetry on with ``rig dashboard`` and ``rig foxglove`` (a Foxglove
WebSocket client subscribed to every channel) both subscribed; and the same with a
headless Chromium page open on the dashboard, on this machine (a bench engineer's
browser would be on another). The watchers are pinned to the other CPU; the medians over the rounds are
reported side by side with the dashboard's and the bridge's CPU use.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

from rig import jsonout
from rig.bench.telemetry import _control, _cpu_s, _elsewhere
from rig.exits import EXIT_OK, EXIT_USAGE
from rig.progress import Progress
from rig.tables import stats_table
from telemetry.session import free_endpoint

#: the watchers' client side: a Chromium page on the dashboard and a Foxglove client on
#: the bridge, until stdin closes (run pinned, so Chromium's processes inherit it)
_CLIENTS = r"""
import json, sys, threading
from playwright.sync_api import sync_playwright
from rig.bench.browser import launch
from websockets.sync.client import connect
dash, fox, browser = sys.argv[1], sys.argv[2], sys.argv[3] == "browser"
def foxglove():
    with connect(fox, subprotocols=["foxglove.sdk.v1"]) as ws:
        subscribed = set()
        try:
            while True:
                m = ws.recv()
                if isinstance(m, str) and json.loads(m).get("op") == "advertise":
                    subs = [{"id": c["id"], "channelId": c["id"]} for c in json.loads(m)["channels"]
                            if c["id"] not in subscribed]
                    subscribed.update(s["id"] for s in subs)
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        except Exception:
            pass
threading.Thread(target=foxglove, daemon=True).start()
if not browser:
    print("open", flush=True)
    sys.stdin.read()
    sys.exit(0)
with sync_playwright() as p:
    b = launch(p)
    page = b.new_page()
    page.goto(dash)
    print("open", flush=True)
    sys.stdin.read()
    b.close()
"""


def _ready(proc, prefix: str) -> None:
    """Wait for a rig process's "serving" line (Zenoh may log before it)."""
    seen = []
    while True:
        line = proc.stderr.readline()
        seen.append(line)
        if not line:
            raise RuntimeError(f"{prefix} ended before serving: {''.join(seen)[-2000:]}")
        if line.startswith(prefix):
            return


def _watched(duration_s: float, browser: bool) -> dict:
    ep = free_endpoint()
    dport, fport = (int(free_endpoint().rsplit(":", 1)[1]) for _ in range(2))
    pin = _elsewhere(True)
    rig = [sys.executable, "-m", "rig"]
    dash = subprocess.Popen(
        rig + ["dashboard", "--listen", ep, "--port", str(dport)], stderr=subprocess.PIPE, text=True, preexec_fn=pin
    )
    fox = clients = None
    try:
        _ready(dash, "rig dashboard:")  # listening: the bridge can join it
        fox = subprocess.Popen(
            rig + ["foxglove", "--connect", ep, "--port", str(fport)], stderr=subprocess.PIPE, text=True, preexec_fn=pin
        )
        _ready(fox, "rig foxglove:")
        clients = subprocess.Popen(
            [
                sys.executable,
                "-c",
                _CLIENTS,
                f"http://127.0.0.1:{dport}/",
                f"ws://127.0.0.1:{fport}",
                "browser" if browser else "-",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            preexec_fn=pin,
        )
        clients.stdout.readline()
        cpu0 = {p.pid: _cpu_s(p.pid) for p in (dash, fox)}
        t0 = time.monotonic()
        out = _control(duration_s, True, ["--telemetry", "--connect", ep, "--wait-subscribers", "10"])
        wall = time.monotonic() - t0
        out["dashboard_cpu_pct"] = 100 * (_cpu_s(dash.pid) - cpu0[dash.pid]) / wall
        out["bridge_cpu_pct"] = 100 * (_cpu_s(fox.pid) - cpu0[fox.pid]) / wall
        return out
    finally:
        if clients is not None:
            clients.communicate(input="", timeout=30)
        for p in (dash, fox):
            if p is not None:
                p.terminate()
                p.communicate(timeout=30)


def _clients_missing() -> list[str]:
    """The bench's client packages (the ``bench`` extra) that this environment lacks."""
    import importlib.util

    return [m for m in ("playwright", "websockets") if importlib.util.find_spec(m) is None]


def main(args) -> int:

    missing = _clients_missing()
    if missing:
        print(
            f"rig bench --dashboard: {' and '.join(missing)} not installed (the bench's clients); "
            "install the 'bench' extra: python3 -m uv sync --extra bench (or pip install 'afc-rig[bench]')",
            file=sys.stderr,
        )
        return EXIT_USAGE
    d, rounds = (5.0, 1) if args.quick else (10.0, 5)
    runs = {"off": [], "watched": [], "watched_browser": []}
    with Progress(rounds * len(runs), "bench --dashboard") as progress:
        for k in range(rounds):
            for side, run in (
                ("off", lambda: _control(d, True)),
                ("watched", lambda: _watched(d, browser=False)),
                ("watched_browser", lambda: _watched(d, browser=True)),
            ):
                with progress.item(f"round {k + 1} {side}"):
                    runs[side].append(run())
    res = {"rounds": rounds, "seconds_per_run": d, "runs": runs}
    for side, rs in runs.items():
        res[side] = {
            g: {k: statistics.median(r[g][k] for r in rs) for k in rs[0][g]} for g in ("lateness_us", "compute_us")
        }
        res[side]["missed"] = statistics.median(r["missed"] for r in rs)
    for side in ("watched", "watched_browser"):
        for k in ("dashboard_cpu_pct", "bridge_cpu_pct", "publisher_cpu_pct"):
            res[side][k] = statistics.median(r[k] for r in runs[side])
        off99, on99 = res["off"]["lateness_us"]["p99"], res[side]["lateness_us"]["p99"]
        res[side]["lateness_p99_within"] = on99 - off99 <= max(10.0, 0.1 * off99)
    if args.json:
        print(jsonout.dumps("bench-dashboard", res))
        return EXIT_OK
    print(f"loop, medians of {rounds} alternating rounds of {d:g} s (loop on CPU 0, watchers on the other):")
    groups = (("lateness_us", "lateness us"), ("compute_us", "compute us"))
    print(stats_table("watchers", {side: res[side] for side in runs}, groups, (("missed", "missed"),)))
    for side in ("watched", "watched_browser"):
        w = res[side]
        print(
            f"  {side}: dashboard {w['dashboard_cpu_pct']:.1f} % of a core, bridge {w['bridge_cpu_pct']:.1f} %, "
            f"publishing {w['publisher_cpu_pct']:.1f} %; lateness p99 within 10 % or 10 us: "
            f"{w['lateness_p99_within']}"
        )
    return EXIT_OK
