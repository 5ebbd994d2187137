"""``rig bench --estop``: an operator's e-stop, from the command's query to the
zero-torque write at the hardware (issue 20), against the bare transport of the same run.

In one process, all on ``time.time_ns``: robot-circle at 1 kHz on the real-time
clock with its emulator in its own thread (``clock = "realtime"``), the run's commands
served by ``telemetry.commands.CommandServer`` and ``rig.runtime.operator.OperatorChannel``
on a Zenoh peer listening on loopback, as ``rig control --telemetry`` serves them; the
operator is a second session connected to it, as ``rig command`` is. Each of ``trials``
trials (after a random wait of ``WAIT_S``, so the e-stop falls anywhere in a period):

* ``ping``: the bare transport, a query to a trivial queryable on the robot's session
  (``<ns>/bench/ping``): one way (the query sent to its callback) and the round trip;
* ``estop``: ``send_command(..., "estop")`` called, to the first zero-torque write the
  hardware's backend gets (``ServedRun.writes``); split into the transport (the query
  sent to ``OperatorChannel.handle``) and the rig (``handle`` to the write: the e-stop
  waits for the loop's next period, or the supervisor's trip);
  its reply's round trip too; then a re-arm (accepted before the next trial).

A trial in which the run was latched before its e-stop (a fault of a loaded machine) is
re-armed and counted by why, not timed; trials go on until ``trials`` are timed (at most
``MAX_ATTEMPTS`` times as many tried). A bare 1 kHz loop (``rig.bench.realtime``) runs
just before, for what the machine gives any loop now. The target (the issue): p99 within two periods plus
the transport's p99 (one way). Figures are wall-clock measurements on a shared machine:
compare the e-stop with the ping of the same run.

The module also holds what both e-stop benches (this one and ``rig bench
--estop-click``, ``rig.bench.estop_click``) and their tests run: ``served_run``, a
real-time run in a thread of this process serving its commands with every write of its
hardware timed, and ``operator_dashboard``, the web dashboard with its operator panel.
"""

from __future__ import annotations

import random
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controller.contract import ZERO_COMMAND
from dashboards.hub import TelemetryHub
from rig import jsonout
from rig.bench.realtime import bare_loop
from rig.exits import EXIT_FAILED, EXIT_OK
from rig.robots.wmr.robot import prepare
from rig.runtime.operator import OperatorChannel
from rig.scenario.wmr import SCENARIO_DIR, Scenario, load_scenario
from telemetry.commands import CommandServer
from telemetry.session import free_endpoint, open_session

ROBOT = "wmr"
NS = "bench-estop"
RATE_HZ = 1000.0
#: robot-circle's timing checks widened (a browser, a dashboard and the run share the
#: machine's cores: a missed deadline would latch the run before the e-stop, and that
#: round would not be timed); the e-stop path is the one of every run
TIMING = """[safety]
deadline_streak = 50
stale_periods = 20
hang_periods = 50
"""
WAIT_S = (0.05, 0.1)  #: before each trial, uniform: the robot driving again, the e-stop at any phase
WARMUP_S = 0.5  #: the run's first periods (its start), before the first trial
TIMEOUT_S = 2.0  #: each query's
TARGET_PERIODS = 2.0  #: the issue's target: within two periods, plus the transport
MAX_ATTEMPTS = 2  #: trials tried at most, per trial asked for (some are not timed: skipped)


def bench_scenario(rate_hz: float | None = None) -> Scenario:
    """robot-circle on the real-time clock, its timing checks widened (``TIMING``)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "estop.toml"
        path.write_text(f'extends = "{SCENARIO_DIR / "robot-circle.toml"}"\n{TIMING}')
        sc = load_scenario(path)
    return sc.with_run(rate_hz=rate_hz) if rate_hz is not None else sc


class _Timed:
    """The run's ``OperatorChannel`` as the command server's handler, noting when each
    command reached it (the transport's part of a command's latency)."""

    def __init__(self, channel: OperatorChannel, handled: dict) -> None:
        self.channel, self.handled = channel, handled

    def handle(self, command: str, req: dict):
        self.handled[command] = time.time_ns()
        return self.channel.handle(command, req)

    def state(self) -> dict:
        return self.channel.state()


@dataclass
class ServedRun:
    """A run in a thread of this process serving its commands (``served_run``)."""

    loop: object
    channel: OperatorChannel
    server: CommandServer
    session: object  #: the robot's Zenoh session (a bench's own queryables beside the run's)
    #: every backend write: (time.time_ns() as it returned, the command written)
    writes: list = field(default_factory=list)
    #: per command, when it last reached OperatorChannel.handle (time.time_ns())
    handled: dict = field(default_factory=dict)
    out: dict = field(default_factory=dict)  #: "result": the run's, once it ended

    def zero_after(self, t_ns: int, start: int = 0) -> int | None:
        """When the first zero-torque write at or after ``t_ns`` returned (Unix ns), or None."""
        for t, cmd in self.writes[start:]:
            if t >= t_ns and cmd == ZERO_COMMAND:
                return t
        return None


@contextmanager
def served_run(
    sc: Scenario, ns: str, *, connect: str, clock: str = "realtime", wait_arm: bool = False, duration_s=3600.0
):
    """The scenario's WMR run on a thread of its own, serving its operator commands as
    robot ``ROBOT`` of namespace ``ns`` on a Zenoh peer joining ``connect``, every write
    of its hardware recorded; stopped (zero torque, the hardware closed) after the block."""
    with open_session(connect=connect) as robot_side:
        hw, loop = prepare(sc, clock, duration_s=duration_s)
        with hw:
            writes: list = []
            inner = hw._write

            def recorded(cmd) -> None:
                inner(cmd)
                writes.append((time.time_ns(), cmd))

            hw._write = recorded  # type: ignore[method-assign]  # the loop's writes and the supervisor's trips
            channel = OperatorChannel(loop, timeout_ms=sc.safety.operator_timeout_ms)
            if wait_arm:
                loop.wd.disarm("started disarmed: zero torque until an operator arms the run")
            handled: dict = {}
            timed = _Timed(channel, handled)
            with CommandServer(robot_side, ns, ROBOT, "bench", timed) as server:
                run = ServedRun(loop, channel, server, robot_side, writes, handled)
                th = threading.Thread(target=lambda: run.out.setdefault("result", loop.run()), daemon=True)
                th.start()
                try:
                    yield run
                finally:
                    loop.stop("served run over")
                    th.join(10.0)


@contextmanager
def operator_dashboard(ns: str, *, listen: str, robot: str = ROBOT, host: str = "127.0.0.1", **options):
    """The web dashboard with its operator panel for ``robot`` on a thread of this
    process, its Zenoh session listening on ``listen``: yields (its URL, the link)."""
    from dashboards.web.operator import OperatorLink
    from dashboards.web.server import dashboard_thread

    port = int(free_endpoint().rsplit(":", 1)[1])
    with open_session(listen=listen) as session:
        hub = TelemetryHub(session, namespace=ns)
        link = OperatorLink(session, ns, by=options.pop("by", None))
        try:
            with dashboard_thread(hub, host=host, port=port, robot=robot, operator=link, **options):
                yield f"http://{host}:{port}/", link
        finally:
            link.close()
            hub.close()


def wait_until(cond, timeout_s: float, poll_s: float = 0.002) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(poll_s)
    return False


def driving(run: ServedRun) -> bool:
    """Armed, and the last write carries torque."""
    return run.loop.wd.latched is None and len(run.writes) > 5 and run.writes[-1][1] != ZERO_COMMAND


def estopped(run: ServedRun, after_ns: int, mark: int, faults: int) -> bool:
    """The e-stop latched (a fault since the ``faults``-th) and zero torque was written."""
    latched = any(f["reason"] == "estop" for f in run.loop.wd.faults[faults:])
    return latched and run.zero_after(after_ns, mark) is not None


def _pct(values: list[float], period_ms: float) -> dict:
    if not values:
        return {"n": 0}
    p50, p99 = (float(np.percentile(values, q)) for q in (50, 99))
    return {
        "n": len(values),
        "p50_ms": p50,
        "p99_ms": p99,
        "max_ms": max(values),
        "p50_periods": p50 / period_ms,
        "p99_periods": p99 / period_ms,
    }


def measure(trials: int) -> dict:
    """The bench: ``trials`` e-stops timed (module doc)."""
    from telemetry.commands import send_command

    rng = random.Random(20)
    period_ms = 1e3 / RATE_HZ
    got: dict[str, list[float]] = {k: [] for k in ("ping_one_way", "ping_round_trip", "estop", "transport", "rig")}
    got["estop_reply"] = []
    skipped: dict[str, int] = {}  #: trials not timed, by why
    refused_rearms = 0
    pinged: list[int] = []
    ep = free_endpoint()
    sc = bench_scenario(RATE_HZ)
    with open_session(listen=ep) as operator, served_run(sc, NS, connect=ep) as run:
        loop, channel = run.loop, run.channel
        run.session.queryable(f"{NS}/bench/ping", lambda q: _pong(q, pinged))
        time.sleep(WARMUP_S)
        for _ in range(trials * MAX_ATTEMPTS):
            if len(got["estop"]) >= trials:
                break
            time.sleep(rng.uniform(*WAIT_S))
            if loop.wd.latched is not None:  # latched by something else: not timed
                why = f"latched before ({loop.wd.latched})"
                skipped[why] = skipped.get(why, 0) + 1
                send_command(operator, NS, ROBOT, "rearm", by="bench", timeout_s=TIMEOUT_S)
                continue
            t0 = time.time_ns()
            list(operator.z.get(f"{NS}/bench/ping", timeout=TIMEOUT_S))
            t1 = time.time_ns()
            if pinged:
                got["ping_one_way"].append((pinged.pop() - t0) * 1e-6)
            got["ping_round_trip"].append((t1 - t0) * 1e-6)
            time.sleep(rng.uniform(0, period_ms * 1e-3))
            mark = len(run.writes)
            t0 = time.time_ns()
            r = send_command(operator, NS, ROBOT, "estop", by="bench", timeout_s=TIMEOUT_S)
            t1 = time.time_ns()
            done = wait_until(lambda m=mark, t=t0: run.zero_after(t, m) is not None, TIMEOUT_S)
            if not r["accepted"] or not done:
                why = "no zero-torque write" if r["accepted"] else f"refused: {r['detail']}"
                skipped[why] = skipped.get(why, 0) + 1
                continue
            zero = run.zero_after(t0, mark)
            handled = run.handled["estop"]
            got["estop"].append((zero - t0) * 1e-6)
            got["transport"].append((handled - t0) * 1e-6)
            got["rig"].append((zero - handled) * 1e-6)
            got["estop_reply"].append((t1 - t0) * 1e-6)
            wait_until(lambda: loop.wd.latched == "estop", TIMEOUT_S)
            r = send_command(operator, NS, ROBOT, "rearm", by="bench", timeout_s=TIMEOUT_S)
            refused_rearms += not r["accepted"]
    out = run.out
    res = out.get("result")
    figures = {k: _pct(v, period_ms) for k, v in got.items()}
    ping_p99 = figures["ping_one_way"].get("p99_ms", 0.0)
    bound_ms = TARGET_PERIODS * period_ms + ping_p99
    return {
        "scenario": "robot-circle",
        "rate_hz": RATE_HZ,
        "trials": trials,
        "timed": len(got["estop"]),
        "skipped": skipped,
        "refused_rearms": refused_rearms,
        **figures,
        "target_ms": bound_ms,
        "within_target": bool(got["estop"]) and figures["estop"]["p99_ms"] <= bound_ms,
        "loop": res.loop_stats() if res is not None else None,
        "commands": channel.summary()["commands"],  #: the run's own count: accepted, refused
    }


def _pong(query, pinged: list[int]) -> None:
    pinged.append(time.time_ns())
    query.reply(query.key_expr, b"")
    query.drop()


LINES = (
    ("ping_one_way", "transport alone, one way (a query to a trivial queryable)"),
    ("ping_round_trip", "transport alone, round trip"),
    ("estop", "e-stop: send_command called -> zero-torque write"),
    ("transport", "  of which the query -> OperatorChannel.handle"),
    ("rig", "  of which handle -> the zero-torque write (the rig)"),
    ("estop_reply", "e-stop's reply, round trip"),
)


def report(r: dict) -> str:
    skipped = ", ".join(f"{n} {why}" for why, n in r["skipped"].items()) or "none"
    out = [
        f"rig bench --estop: {r['scenario']} at {r['rate_hz']:g} Hz, real-time clock, threaded emulator; "
        f"{r['timed']} e-stops timed (skipped: {skipped}; {r['refused_rearms']} re-arms refused)"
    ]
    for k, what in LINES:
        f = r[k]
        if f.get("n"):
            out.append(
                f"  {what:55s} p50 {f['p50_ms']:7.3f} ms ({f['p50_periods']:4.2f} periods)  "
                f"p99 {f['p99_ms']:7.3f} ms ({f['p99_periods']:4.2f})  max {f['max_ms']:.3f} ms"
            )
    verdict = "within" if r["within_target"] else "NOT within"
    out.append(
        f"  target: p99 within {TARGET_PERIODS:g} periods + the transport's p99 = {r['target_ms']:.3f} ms: {verdict}"
    )
    if r.get("bare"):
        b = r["bare"]["lateness_us"]
        out.append(f"  a bare 1 kHz loop's lateness just before: p50 {b['p50']:.1f} us, p99 {b['p99']:.1f} us")
    if r.get("loop"):
        lat = r["loop"]["lateness_us"]
        out.append(f"  the run's lateness: p50 {lat['p50']:.1f} us, p99 {lat['p99']:.1f} us, max {lat['max']:.0f} us")
    return "\n".join(out)


def main(args) -> int:
    trials = max(int(args.trials), 20)
    bare = bare_loop(RATE_HZ, 1.0 if args.quick else 3.0)
    r = measure(trials)
    r["bare"] = bare
    if args.json:
        print(jsonout.dumps("bench-estop", r))
    else:
        print(report(r))
    if not r["timed"]:
        print("rig bench --estop: no e-stop could be timed", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
