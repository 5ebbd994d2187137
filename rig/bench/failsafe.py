"""``rig bench --failsafe``: a controller killed with SIGKILL, and how long its drives take
to stop on their own (issue 18).

Each trial starts the bench HIL pair (``rig emulate`` and ``rig control --hardware
can+mavlink``, on free loopback ports, as ``rig bench --hil``), lets the controller run
``RUN_S`` (about a second) after its loop started, kills it with SIGKILL, waits for
the robot to come to rest, stops the emulator and reads its report: per drive, when
it lost its master and reacted (drive time and wall time), why (SYNC or heartbeat),
the state it entered. Measured from the kill to zero torque in both drives:

* wall time: the drive's reaction (``time.time()`` in the emulator) minus the kill's
  (this process, the same machine clock);
* drive time: the reaction minus the last SYNC the drive heard (the kill comes after
  it, within a period), and minus the last heartbeat.

The bounds: the heartbeat consumer time + one SYNC period (the drives' heartbeat
watch), and with the SYNC monitor on (the default), ``sync_loss_periods`` + 1 periods,
which comes first. ``--heartbeat-only`` turns the SYNC monitor off
(``sync_loss_periods = 0``) to time the heartbeat path alone. A trial whose drives were
no longer enabled when the controller was killed (the machine paused the controller
long enough for the watchdog or the drives to stop it earlier) is counted, not timed.
"""

from __future__ import annotations

import selectors
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from drivers.bus_hardware import BusSettings
from rig import jsonout
from rig.bench.hil import ROOT, control_args, emulate_args, free_port
from rig.exits import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK
from rig.progress import Progress
from rig.scenario.wmr import SCENARIO_DIR

SCENARIO = "robot-circle"
RATE_HZ = 500.0
RUN_S = 1.0  #: how long the controller runs before the kill
SETTLE_S = 2.0  #: after the kill, before the emulator is stopped: the reaction and the robot at rest
START_TIMEOUT_S = 30.0  #: each process's start, and the emulator's report once stopped


def scenario_file(folder: Path, *, heartbeat_only: bool = False) -> Path:
    """robot-circle on the buses, with the controller's own timing checks widened (as
    tests/rig/test_hil.py does: a shared machine pauses processes for 50-90 ms) so that
    it is still driving when it is killed; the drives' watch keeps its defaults."""
    p = folder / "failsafe.toml"
    extra = "sync_loss_periods = 0\n" if heartbeat_only else ""
    p.write_text(
        f'extends = "{SCENARIO_DIR / f"{SCENARIO}.toml"}"\n'
        f'[hardware]\nbackend = "can+mavlink"\nimu_timeout_ms = 250\n{extra}'
        "[safety]\ndeadline_streak = 1000\nstale_periods = 100\n"
    )
    return p


def _line(stream, needle: str, timeout_s: float) -> str:
    """Read ``stream`` until a line holding ``needle`` (bounded); all read so far."""
    sel = selectors.DefaultSelector()
    sel.register(stream, selectors.EVENT_READ)
    seen, end = "", time.monotonic() + timeout_s
    try:
        while time.monotonic() < end:
            if sel.select(max(0.0, end - time.monotonic())):
                line = stream.readline()
                if not line:
                    break
                seen += line
                if needle in line:
                    return seen
    finally:
        sel.close()
    raise RuntimeError(f"no {needle!r} within {timeout_s:g} s: {seen[-2000:]}")


def trial(
    scenario: Path, rate_hz: float = RATE_HZ, run_s: float = RUN_S, settle_s: float = SETTLE_S, then_s: float = 0.0
) -> dict:
    """One kill: the emulator's report with the kill's wall time (``killed_wall``);
    ``then_s`` > 0: a second controller then runs that long against the same emulator
    (its summary in ``then``), before the emulator is stopped."""
    import json

    can_port, udp_port = free_port(), free_port(socket.SOCK_DGRAM)
    rig = [sys.executable, "-m", "rig"]
    emu = subprocess.Popen(
        [*rig, *emulate_args(scenario, rate_hz, can_port, udp_port, "--json")],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    ctl = None
    try:
        _line(emu.stderr, "ready", START_TIMEOUT_S)
        ctl = subprocess.Popen(
            [*rig, *control_args(scenario, rate_hz, 600, can_port, udp_port)],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        _line(ctl.stderr, "rig control: running", START_TIMEOUT_S)
        time.sleep(run_s)
        killed = time.time()
        ctl.send_signal(signal.SIGKILL)
        ctl.wait(START_TIMEOUT_S)
        time.sleep(settle_s)
        then = None
        if then_s > 0:
            second = subprocess.run(
                [*rig, *control_args(scenario, rate_hz, then_s, can_port, udp_port, "--json")],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=then_s + START_TIMEOUT_S,
            )
            if not second.stdout:
                raise RuntimeError(f"the second rig control failed ({second.returncode}): {second.stderr[-2000:]}")
            then = json.loads(second.stdout)
            time.sleep(settle_s)  # it ended too: its drives stop, the robot comes to rest again
        emu.send_signal(signal.SIGINT)
        out, err = emu.communicate(timeout=START_TIMEOUT_S)
        if emu.returncode != EXIT_INTERRUPTED:  # stopped by the SIGINT above, cleanly
            raise RuntimeError(f"rig emulate failed ({emu.returncode}): {err[-2000:]}")
        report = json.loads(out)
        report["killed_wall"] = killed
        report["then"] = then
        return report
    finally:
        for p in (ctl, emu):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate()


def reaction(report: dict) -> dict | None:
    """From the kill to zero torque in both drives (the later of the two): wall and
    drive time, why, the states entered; None if a drive was not enabled at the kill."""
    losses = [d["loss"] for d in report["drives"].values()]
    if any(
        loss is None or loss["from"] != "OPERATION ENABLED" or loss["wall"] < report["killed_wall"] for loss in losses
    ):
        return None
    last = max(losses, key=lambda loss: loss["t"])
    return {
        "wall_ms": 1e3 * (max(loss["wall"] for loss in losses) - report["killed_wall"]),
        "drive_ms": 1e3 * max(loss["t"] - loss["last_sync"] for loss in losses),
        "since_last_heartbeat_ms": (
            1e3 * max(loss["t"] - loss["last"] for loss in losses) if last["why"] == "heartbeat" else None
        ),
        "why": sorted({loss["why"] for loss in losses}),
        "states": sorted({loss["state"] for loss in losses}),
        "torque_nm": [d["torque_nm"] for d in report["drives"].values()],
        "wheel_speeds_rad_s": report["wheel_speeds_rad_s"],
        "rest_after_ms": None if report["rest"] is None else 1e3 * (report["rest"]["t"] - last["t"]),
    }


def _stats(xs: list[float]) -> dict:
    return {"p50": statistics.median(xs), "max": max(xs), "n": len(xs)} if xs else {"p50": None, "max": None, "n": 0}


def run(trials: int, *, heartbeat_only: bool = False, rate_hz: float = RATE_HZ) -> dict:
    s = BusSettings()
    T = 1.0 / rate_hz
    bounds = {"heartbeat_ms": s.heartbeat_consumer_ms + 1e3 * T}
    if not heartbeat_only:
        bounds["sync_ms"] = 1e3 * (s.sync_loss_periods + 1) * T
    with tempfile.TemporaryDirectory(prefix="afc-rig-failsafe-") as tmp:
        sc = scenario_file(Path(tmp), heartbeat_only=heartbeat_only)
        with Progress(trials, "bench --failsafe", unit="trial") as progress:
            results = []
            for k in range(trials):
                with progress.item(f"trial {k + 1}"):
                    results.append(reaction(trial(sc, rate_hz)))
    timed = [r for r in results if r is not None]
    return {
        "scenario": SCENARIO,
        "rate_hz": rate_hz,
        "trials": trials,
        "watch": "heartbeat" if heartbeat_only else "heartbeat + SYNC",
        "bounds_ms": bounds,
        "not_timed": trials - len(timed),
        "wall_ms": _stats([r["wall_ms"] for r in timed]),
        "drive_ms": _stats([r["drive_ms"] for r in timed]),
        "since_last_heartbeat_ms": _stats(
            [r["since_last_heartbeat_ms"] for r in timed if r["since_last_heartbeat_ms"] is not None]
        ),
        "rest_after_ms": _stats([r["rest_after_ms"] for r in timed if r["rest_after_ms"] is not None]),
        "max_wheel_speed_at_end_rad_s": max((max(map(abs, r["wheel_speeds_rad_s"])) for r in timed), default=None),
        "why": sorted({w for r in timed for w in r["why"]}),
        "states": sorted({st for r in timed for st in r["states"]}),
        "within_bound": all(
            r["drive_ms"] <= min(bounds.values()) + 1e-6
            and (r["since_last_heartbeat_ms"] is None or r["since_last_heartbeat_ms"] <= bounds["heartbeat_ms"] + 1e-6)
            for r in timed
        ),
        "results": results,
    }


def main(args) -> int:
    res = run(args.trials, heartbeat_only=args.heartbeat_only)
    if args.json:
        print(jsonout.dumps("bench-failsafe", res))
        return EXIT_OK if res["within_bound"] else EXIT_FAILED
    b = res["bounds_ms"]
    print(
        f"bench failsafe ({res['scenario']}, {res['rate_hz']:g} Hz, {res['trials']} trials, the drives watching "
        f"{res['watch']}; {res['not_timed']} not timed): SIGKILL of the controller -> zero torque in both drives"
    )
    print(f"  {'':28s} {'p50':>9s} {'max':>9s}")
    for key, label in (
        ("wall_ms", "wall time from the kill, ms"),
        ("drive_ms", "drive time from last SYNC, ms"),
        ("since_last_heartbeat_ms", "from last heartbeat, ms"),
        ("rest_after_ms", "robot at rest after, ms"),
    ):
        st = res[key]
        if st["n"]:
            print(f"  {label:28s} {st['p50']:9.1f} {st['max']:9.1f}")
    print(
        f"  bound: heartbeat consumer + one SYNC period = {b['heartbeat_ms']:.1f} ms"
        + (f"; SYNC loss periods + one = {b['sync_ms']:.1f} ms (comes first)" if "sync_ms" in b else "")
    )
    w = res["max_wheel_speed_at_end_rad_s"]
    print(
        f"  reactions: {', '.join(res['why']) or 'none'} -> {', '.join(res['states']) or 'none'}; wheel speeds "
        f"at the end <= {'n/a' if w is None else f'{w:.2g}'} rad/s; within the bound: {res['within_bound']}"
    )
    return EXIT_OK if res["within_bound"] else EXIT_FAILED
