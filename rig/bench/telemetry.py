"""``rig bench --telemetry``: what publishing costs, measured against raw Zenoh in the
same run.

* raw ``put``: a zenoh-python publisher to a subscriber in a second session over
  loopback, payloads the size of a state message;
* the publisher: ``TelemetryPublisher`` fed as fast as Python can, to the same kind of
  subscriber (messages/s leaving its worker), as a ratio to raw ``put``;
* the recorder: state payloads through ``Recorder``'s decode-and-write path into an MCAP
  file (messages/s), as a ratio to raw ``put``;
* end-to-end latency on loopback: from a state sample's deadline (the run's clock,
  CLOCK_MONOTONIC) to its arrival at a subscriber in another session;
* the loop with and without telemetry, side by side: ``rig control --clock realtime``
  alternately without and with ``--telemetry`` and a recorder process subscribed, the
  loop pinned to CPU 0, the medians over the rounds.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace

from controller.contract import Sample
from controller.wmr.trajectories import Reference
from drivers.interface import Command, Measurement
from rig import jsonout
from rig.exits import EXIT_OK
from rig.robots.pendulum.telemetry import PendulumRows
from rig.robots.wmr.telemetry import STATE, WmrRows
from rig.tables import stats_table
from telemetry.publisher import TelemetryPublisher
from telemetry.schemas import LOOP
from telemetry.session import free_endpoint, key, new_run_id, open_session, resolve_namespace
from telemetry.stats import LatencyHistogram

N_MESSAGES = 100_000


def _state_payload(k: int) -> bytes:
    msg = STATE.blank(seq=k, t=k * 1e-3, enable=True)
    return STATE.encode({f: 0.123456789 if isinstance(v, float) and f != "t" else v for f, v in msg.items()})


def raw_put(n: int) -> dict:
    ep = free_endpoint()
    payload = _state_payload(1)
    got = [0]
    with open_session(listen=ep) as a, open_session(connect=ep) as b:
        b.subscriber("bench/raw", lambda s: got.__setitem__(0, got[0] + 1))
        pub = a.publisher("bench/raw")
        while not pub.matching_status.matching:
            time.sleep(0.01)
        t0 = time.perf_counter()
        for _ in range(n):
            pub.put(payload)
        sent = time.perf_counter() - t0
        deadline = time.monotonic() + 10
        while got[0] < n and time.monotonic() < deadline:
            time.sleep(0.01)
        total = time.perf_counter() - t0
    return {
        "messages": n,
        "bytes": len(payload),
        "put_per_s": n / sent,
        "received": got[0],
        "received_per_s": got[0] / total,
    }


def _wmr_sample():
    """A WMR period's sink arguments (constant numbers), its layout and its streams."""

    class Diag:
        pose = (0.1, 0.2, 0.3, 0.0, 0.0, 0.0)
        wheel_speed = wheel_accel = inertia = disturbance = (0.5, 0.5)

    class Ctrl:
        diag = Diag()

    ref = Reference(*([0.25] * len(Reference._fields)))
    return (Measurement(0.0, (0.0, 0.0), (1.0, 1.0)), ref, Command((0.1, 0.1)), Ctrl), WmrRows(1.0)


def _pendulum_sample():
    """A pendulum period's sink arguments, taken from a short lockstep run of
    pendulum-steps (a real reading with its IMU sample, the controller's diagnostics)."""
    from rig.robots.pendulum import robot as pendulum_control

    sc = pendulum_control.load(pendulum_control.find("pendulum-steps"))
    sc = replace(sc, run=replace(sc.run, calibration_s=0.1))
    hw, loop = pendulum_control.prepare(sc, "lockstep", duration_s=0.1)
    with hw:
        res = loop.run()
        meas = hw.read()
    return (meas, loop.traj.sample(0.1), res.last_command, loop.ctrl), PendulumRows()


def publisher_rate(n: int, robot: str = "wmr") -> dict:
    """``TelemetryPublisher`` fed as fast as Python can with one robot's period (``wmr``
    or ``pendulum``): the loop side's cost per sample, and messages/s from the first
    hand-over to the last arrival at a subscriber."""

    (meas, ref, cmd, ctrl), layout = (_wmr_sample if robot == "wmr" else _pendulum_sample)()
    ep = free_endpoint()
    got = [0]
    want = n * len(layout.streams)
    with open_session(listen=ep) as b:
        for stream in layout.streams:
            b.subscriber(f"{resolve_namespace()}/bench/*/{stream}", lambda s: got.__setitem__(0, got[0] + 1))
        with TelemetryPublisher("bench", layout, connect=ep, queue_size=n + 1, flush_s=0.001) as pub:
            pub.wait_for_subscribers(5.0)
            samples = [Sample(k, k * 1e-3, meas, ref, cmd, ctrl, None, 0, 0, 0, 0) for k in range(n)]
            t0 = time.perf_counter()
            for s in samples:
                pub(s)
            handed = time.perf_counter() - t0
            while got[0] < want and time.perf_counter() - t0 < 60:
                time.sleep(0.001)
            total = time.perf_counter() - t0
    return {
        "messages": want,
        "sink_call_us": handed / n * 1e6,
        "published_per_s": got[0] / total,
        "dropped": pub.dropped,
        "received": got[0],
    }


def recorder_rate(n: int, foxglove_schemas: bool = True) -> dict:
    """The recorder's writing thread fed ``n`` state messages of one real-time run (its
    loop message first: the run's t0), with or without Foxglove's standard messages."""
    from telemetry.recorder import Recorder

    with tempfile.TemporaryDirectory() as tmp, open_session(listen=free_endpoint()) as s:
        rec = Recorder(s, tmp, "bench/none", foxglove_schemas=foxglove_schemas)
        now = time.time_ns()
        run = (resolve_namespace(), "bench", new_run_id())
        rec.inbox.append((key(*run, "loop"), LOOP.encode(LOOP.blank(t0_unix_ns=now)), now))
        state = key(*run, "state")
        for k in range(n):
            rec.inbox.append((state, _state_payload(k), now))
        t0 = time.perf_counter()
        rec._write_pending()
        rec.sink.flush()
        dt = time.perf_counter() - t0
        rec.sink.close()
        rec.sink = None
    return {"messages": n, "recorded": rec.recorded, "recorded_per_s": n / dt, "standard": rec.standard_written}


def latency(duration_s: float) -> dict:
    """A real-time run publishing; a second session in this process timestamps arrivals."""
    from rig.robots.wmr.robot import prepared
    from rig.scenario.wmr import load_scenario

    sc = load_scenario(SCENARIO)
    ep = free_endpoint()
    arrivals: list = []
    with open_session(listen=ep) as b:
        b.subscriber(
            f"{resolve_namespace()}/lat/*/state",
            lambda s: arrivals.append((time.perf_counter_ns(), s.payload.to_bytes())),
        )
        with prepared(sc, clock="realtime", duration_s=duration_s) as loop:
            with TelemetryPublisher("lat", WmrRows(sc.controller.torque_constant), connect=ep) as pub:
                pub.wait_for_subscribers(5.0)
                pub.attach(loop, sc, sc.run.controller, "realtime")
                loop.add_sink(pub)
                loop.run()
                t0 = loop.clock.t0
        time.sleep(0.5)
    hist = LatencyHistogram()
    for rx, payload in arrivals:
        hist.record(rx - (t0 + int(round(STATE.decode(payload)["t"] * 1e9))))
    s = hist.summary_us()
    return {"messages": hist.count, "p50_us": s["p50"], "p99_us": s["p99"], "max_us": s["max"]}


SCENARIO = "robot-circle"


def _control(duration_s: float, pinned: bool, extra=()) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "rig",
        "control",
        SCENARIO,
        "--clock",
        "realtime",
        "--duration",
        f"{duration_s:g}",
        "--json",
        *(["--cpu", "0"] if pinned else []),
        *extra,
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=duration_s * 3 + 60)
    if r.returncode not in (0, 1):  # 1: the run latched a fault (a stale reading on a busy machine)
        raise RuntimeError(f"{' '.join(cmd)} failed: {r.stderr[-2000:]}")
    s = json.loads(r.stdout)
    out = {
        "lateness_us": {k: s["lateness_us"][k] for k in ("p50", "p99", "p999", "max")},
        "compute_us": {k: s["compute_us"][k] for k in ("p50", "p99")},
        "missed": s["missed"],
        "safe_state": s["safe_state"],
    }
    if "telemetry" in s:
        out["publisher_cpu_pct"] = 100 * s["telemetry"]["publisher_cpu_s"] / s["wall_s"]
    return out


def _elsewhere(pinned: bool):
    """Keep a child process off CPU 0 (the loop's) when pinned."""
    import os

    other = sorted(os.sched_getaffinity(0) - {0})
    return (lambda: os.sched_setaffinity(0, other)) if pinned and other else None


def _cpu_s(pid: int) -> float:
    import os

    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime


def _with_recorder(duration_s: float, pinned: bool, extra=()) -> dict:
    """One ``rig control --telemetry`` run with ``rig record`` subscribed in its own process
    (on the other CPU when pinned); the recorder's CPU use over the run."""
    ep = free_endpoint()
    with tempfile.TemporaryDirectory() as tmp:
        rec = subprocess.Popen(
            [sys.executable, "-m", "rig", "record", "--out", tmp, "--listen", ep],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=_elsewhere(pinned),
        )
        try:
            rec.stderr.readline()
            cpu0, t0 = _cpu_s(rec.pid), time.monotonic()
            out = _control(duration_s, pinned, ["--telemetry", "--connect", ep, "--wait-subscribers", "10", *extra])
            out["recorder_cpu_pct"] = 100 * (_cpu_s(rec.pid) - cpu0) / (time.monotonic() - t0)
            return out
        finally:
            rec.terminate()
            rec.communicate(timeout=30)


def _beside_hog(duration_s: float, pinned: bool) -> dict:
    """The reference for "something else runs on the other CPU": no telemetry, and a
    Python busy loop in another process (on the other CPU when pinned)."""
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"], preexec_fn=_elsewhere(pinned))
    try:
        return _control(duration_s, pinned)
    finally:
        hog.kill()
        hog.wait()


def loop_side_by_side(duration_s: float, rounds: int, pinned: bool = True) -> dict:
    """``rounds`` rounds of three runs, alternating so that the machine's drifting load
    falls on all alike: telemetry off; on (the publishing process and a recorder
    process subscribed); and off beside a CPU hog, the reference for what any work on the
    other CPU costs the loop on this machine. The medians of each figure over the rounds,
    and every round. Pinned: the loop on CPU 0 (``--cpu 0``, which also moves the
    publishing process off it), the recorder and the hog on the others."""
    import statistics

    sides = {
        "off": lambda: _control(duration_s, pinned),
        "on": lambda: _with_recorder(duration_s, pinned),
        "off_beside_hog": lambda: _beside_hog(duration_s, pinned),
    }
    runs = {k: [] for k in sides}
    for _ in range(rounds):
        for k, run in sides.items():
            runs[k].append(run())

    def median(side, group, k):
        return statistics.median(r[group][k] for r in runs[side])

    out = {"pinned": pinned, "rounds": rounds, "seconds_per_run": duration_s, "runs": runs}
    for side in sides:
        out[side] = {g: {k: median(side, g, k) for k in runs[side][0][g]} for g in ("lateness_us", "compute_us")}
        out[side]["missed"] = statistics.median(r["missed"] for r in runs[side])
    for k in ("publisher_cpu_pct", "recorder_cpu_pct"):
        out["on"][k] = statistics.median(r[k] for r in runs["on"])
    out["added_compute_p50_us"] = out["on"]["compute_us"]["p50"] - out["off"]["compute_us"]["p50"]
    d99 = out["on"]["lateness_us"]["p99"] - out["off"]["lateness_us"]["p99"]
    out["lateness_p99_within"] = d99 <= max(10.0, 0.1 * out["off"]["lateness_us"]["p99"])
    return out


def main(args) -> int:

    n = 20_000 if args.quick else N_MESSAGES
    d = 10.0 if args.quick else min(args.duration, 60.0)
    rounds = 1 if args.quick else 6
    res = {"raw_put": raw_put(n)}
    res["publisher"] = publisher_rate(n)
    res["publisher_pendulum"] = publisher_rate(n, "pendulum")
    res["publisher_pendulum"]["sink_call_ratio_to_wmr"] = (
        res["publisher_pendulum"]["sink_call_us"] / res["publisher"]["sink_call_us"]
    )
    res["recorder"] = recorder_rate(n)
    res["recorder"]["ratio_to_no_foxglove_schemas"] = (
        res["recorder"]["recorded_per_s"] / recorder_rate(n, foxglove_schemas=False)["recorded_per_s"]
    )
    raw = res["raw_put"]["put_per_s"]
    res["publisher"]["ratio_to_raw_put"] = res["publisher"]["published_per_s"] / raw
    res["recorder"]["ratio_to_raw_put"] = res["recorder"]["recorded_per_s"] / raw
    res["latency"] = latency(min(d, 10.0))
    res["loop"] = loop_side_by_side(min(d, 10.0), rounds)
    if args.json:
        print(jsonout.dumps("bench-telemetry", res))
        return EXIT_OK
    print(f"raw put ({res['raw_put']['bytes']} B): {raw:,.0f}/s")
    p, r = res["publisher"], res["recorder"]
    print(
        f"publisher: {p['published_per_s']:,.0f}/s ({p['ratio_to_raw_put']:.2f} x raw), "
        f"sink call {p['sink_call_us']:.2f} us, dropped {p['dropped']}"
    )
    pp = res["publisher_pendulum"]
    print(
        f"publisher, the pendulum (balance + imu a period): {pp['published_per_s']:,.0f} messages/s, sink call "
        f"{pp['sink_call_us']:.2f} us ({pp['sink_call_ratio_to_wmr']:.2f} x the WMR's), dropped {pp['dropped']}"
    )
    print(
        f"recorder: {r['recorded_per_s']:,.0f}/s ({r['ratio_to_raw_put']:.2f} x raw; "
        f"{r['ratio_to_no_foxglove_schemas']:.2f} x without Foxglove's standard schemas)"
    )
    lat = res["latency"]
    print(f"latency deadline -> subscriber: p50 {lat['p50_us']:.0f} us, p99 {lat['p99_us']:.0f} us")
    lo = res["loop"]
    print(
        f"loop, medians of {lo['rounds']} alternating rounds of {lo['seconds_per_run']:g} s"
        f"{' (loop pinned to CPU 0)' if lo['pinned'] else ''}:"
    )
    groups = (("lateness_us", "lateness us"), ("compute_us", "compute us"))
    sides = {k: lo[k] for k in ("off", "on", "off_beside_hog")}
    print(stats_table("telemetry", sides, groups, (("missed", "missed"),)))
    print(
        f"  publishing process {lo['on']['publisher_cpu_pct']:.1f} % of a core, recorder "
        f"{lo['on']['recorder_cpu_pct']:.1f} %"
    )
    print(
        f"  added compute p50: {lo['added_compute_p50_us']:.1f} us; lateness p99 within 10 % or 10 us: "
        f"{lo['lateness_p99_within']}"
    )
    return EXIT_OK
