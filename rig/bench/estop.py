"""``rig bench --estop``: an operator's e-stop, from the command's query to the
zero-torque write at the hardware (issue 20), against the bare transport of the same run.

In one process, all on ``time.perf_counter_ns``: robot-circle at 1 kHz on the real-time
clock with its emulator in its own thread (``clock = "realtime"``), the run's commands
served by ``telemetry.commands.CommandServer`` and ``rig.runtime.operator.OperatorChannel``
on a Zenoh peer listening on loopback, as ``rig control --telemetry`` serves them; the
operator is a second session connected to it, as ``rig command`` is. Each of ``trials``
trials (after a random wait of ``WAIT_S``, so the e-stop falls anywhere in a period):

* ``ping``: the bare transport, a query to a trivial queryable on the robot's session
  (``<ns>/bench/ping``): one way (the query sent to its callback) and the round trip;
* ``estop``: ``send_command(..., "estop")`` called, to the first zero-torque write the
  hardware gets (the emulator's ``write``, observed: ``ZeroWriteProbe``); split into the
  transport (the query sent to ``OperatorChannel.handle``) and the rig (``handle`` to the
  write: the e-stop waits for the loop's next period, or the supervisor's trip);
  its reply's round trip too; then a re-arm (accepted before the next trial).

A trial in which the run was latched before its e-stop (a fault of a loaded machine) is
re-armed and counted by why, not timed; trials go on until ``trials`` are timed (at most
``MAX_ATTEMPTS`` times as many tried). A bare 1 kHz loop (``rig.bench.realtime``) runs
just before, for what the machine gives any loop now. The target (the issue): p99 within two periods plus
the transport's p99 (one way). Figures are wall-clock measurements on a shared machine:
compare the e-stop with the ping of the same run.
"""

from __future__ import annotations

import random
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from controller.contract import ZERO_COMMAND
from rig.analysis.results import dumps
from rig.bench.realtime import bare_loop
from rig.exits import EXIT_FAILED, EXIT_OK
from rig.runtime.operator import OperatorChannel

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = "robot-circle"
RATE_HZ = 1000.0
NS, ROBOT, RUN = "bench-estop", "wmr", "bench"
WAIT_S = (0.05, 0.1)  #: before each trial, uniform: the robot driving again, the e-stop at any phase
WARMUP_S = 0.5  #: the run's first periods (its start), before the first trial
TIMEOUT_S = 2.0  #: each query's
TARGET_PERIODS = 2.0  #: the issue's target: within two periods, plus the transport
MAX_ATTEMPTS = 2  #: trials tried at most, per trial asked for (some are not timed: skipped)


class ZeroWriteProbe:
    """Observes what reaches the hardware: the emulator's ``write`` where there is one (the
    threaded emulator's: the loop's writes and the supervisor's trip both end there), else
    the backend's ``_write``. ``first_zero`` waits for the first zero-torque write since
    ``reset`` and returns its time (``perf_counter_ns``)."""

    def __init__(self, hw) -> None:
        target, name = (hw.emulator, "write") if hasattr(hw, "emulator") else (hw, "_write")
        self._inner = getattr(target, name)
        self._cond = threading.Condition()
        self._last_zero_ns = 0
        setattr(target, name, self._write)

    def _write(self, cmd) -> None:
        self._inner(cmd)
        if cmd == ZERO_COMMAND:
            now = time.perf_counter_ns()
            with self._cond:
                if not self._last_zero_ns:
                    self._last_zero_ns = now
                    self._cond.notify_all()
        elif self._last_zero_ns:
            self._last_zero_ns = 0  # driving again

    def reset(self) -> None:
        with self._cond:
            self._last_zero_ns = 0

    def first_zero(self, timeout_s: float) -> int | None:
        with self._cond:
            self._cond.wait_for(lambda: self._last_zero_ns, timeout=timeout_s)
            return self._last_zero_ns or None


class TimedHandler:
    """An ``OperatorChannel`` whose ``handle`` notes when each e-stop reached it."""

    def __init__(self, channel) -> None:
        self.channel = channel
        self.estop_ns = 0

    def handle(self, command: str, req: dict):
        if command == "estop":
            self.estop_ns = time.perf_counter_ns()
        return self.channel.handle(command, req)

    def state(self) -> dict:
        return self.channel.state()


def _scenario(folder: Path):
    """robot-circle on the real-time clock with the timing checks widened (as
    ``rig bench --failsafe`` does: a shared machine pauses the process for tens of ms),
    so that what latches the run is the e-stop."""
    from rig.scenario.wmr import load_scenario

    p = folder / "estop.toml"
    p.write_text(
        f'extends = "{ROOT / "scenarios" / f"{SCENARIO}.toml"}"\n'
        f"[run]\nrate_hz = {RATE_HZ}\n"
        "[safety]\ndeadline_streak = 1000\nstale_periods = 100\n"
    )
    return load_scenario(p)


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


def measure(trials: int, duration_s: float | None = None) -> dict:
    from rig.robots.wmr.robot import prepared
    from telemetry.commands import CommandServer, send_command
    from telemetry.session import free_endpoint, open_session

    rng = random.Random(20)
    period_ms = 1e3 / RATE_HZ
    got: dict[str, list[float]] = {k: [] for k in ("ping_one_way", "ping_round_trip", "estop", "transport", "rig")}
    got["estop_reply"] = []
    skipped: dict[str, int] = {}  #: trials not timed, by why
    refused_rearms = 0
    pinged: list[int] = []
    ep = free_endpoint()
    with tempfile.TemporaryDirectory() as tmp:
        sc = _scenario(Path(tmp))
        run_s = duration_s or 3600.0
        with open_session(listen=ep) as robot_side, open_session(connect=ep) as operator:
            ping = robot_side.queryable(f"{NS}/bench/ping", lambda q: _pong(q, pinged))
            try:
                with prepared(sc, clock="realtime", duration_s=run_s) as loop:
                    probe = ZeroWriteProbe(loop.hw)
                    channel = OperatorChannel(loop)
                    handler = TimedHandler(channel)
                    with CommandServer(robot_side, NS, ROBOT, RUN, handler):
                        out: dict = {}
                        th = threading.Thread(target=lambda: out.setdefault("result", loop.run()), daemon=True)
                        th.start()
                        try:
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
                                t0 = time.perf_counter_ns()
                                list(operator.z.get(f"{NS}/bench/ping", timeout=TIMEOUT_S))
                                t1 = time.perf_counter_ns()
                                if pinged:
                                    got["ping_one_way"].append((pinged.pop() - t0) * 1e-6)
                                got["ping_round_trip"].append((t1 - t0) * 1e-6)
                                time.sleep(rng.uniform(0, period_ms * 1e-3))
                                probe.reset()
                                t0 = time.perf_counter_ns()
                                r = send_command(operator, NS, ROBOT, "estop", by="bench", timeout_s=TIMEOUT_S)
                                t1 = time.perf_counter_ns()
                                zero = probe.first_zero(TIMEOUT_S)
                                if not r["accepted"] or zero is None:
                                    why = "no zero-torque write" if r["accepted"] else f"refused: {r['detail']}"
                                    skipped[why] = skipped.get(why, 0) + 1
                                    continue
                                got["estop"].append((zero - t0) * 1e-6)
                                got["transport"].append((handler.estop_ns - t0) * 1e-6)
                                got["rig"].append((zero - handler.estop_ns) * 1e-6)
                                got["estop_reply"].append((t1 - t0) * 1e-6)
                                end = time.monotonic() + TIMEOUT_S
                                while loop.wd.latched != "estop" and time.monotonic() < end:
                                    time.sleep(0.001)
                                r = send_command(operator, NS, ROBOT, "rearm", by="bench", timeout_s=TIMEOUT_S)
                                refused_rearms += not r["accepted"]
                        finally:
                            loop.stop("bench over")
                            th.join(10.0)
            finally:
                ping.undeclare()
    res = out.get("result")
    figures = {k: _pct(v, period_ms) for k, v in got.items()}
    ping_p99 = figures["ping_one_way"].get("p99_ms", 0.0)
    bound_ms = TARGET_PERIODS * period_ms + ping_p99
    return {
        "scenario": SCENARIO,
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
    pinged.append(time.perf_counter_ns())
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
    out = [
        f"rig bench --estop: {r['scenario']} at {r['rate_hz']:g} Hz, real-time clock, threaded emulator; "
        f"{r['timed']} e-stops timed (skipped: {r['skipped'] or 'none'}; {r['refused_rearms']} re-arms refused)"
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
        print(dumps(r))
    else:
        print(report(r))
    if not r["timed"]:
        print("rig bench --estop: no e-stop could be timed", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
