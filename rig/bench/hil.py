"""``rig bench --hil``: the bench HIL (``rig emulate`` + ``rig control --hardware
can+mavlink``, two processes over socketcand on 127.0.0.1 and MAVLink over UDP) at rising
rates, each beside the same scenario run in-process on the real-time clock (the threaded
emulator) in the same benchmark: what the protocol stack adds, as ratios.

A rate is *sustained* when the run ends without a watchdog fault (the scenario's own
safety settings: a reading older than 3 periods is stale) and at least 99.5 % of its
periods read a complete answer to their SYNC. The TCP transport has no bit rate; a rate
whose frames would need more than the configured CAN bit rate (1 Mbit/s) is flagged: a
real bus could not carry it. Figures per rate: SYNC -> last TPDO round
trip, loop lateness and compute (p50, p99), the CAN bus load, and the true robot's
tracking against the in-process run's.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

from rig import jsonout
from rig.bench.realtime import control as in_process
from rig.exits import EXIT_OK
from rig.progress import Progress

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = "robot-circle"
RATES = (250.0, 500.0, 1000.0, 2000.0)


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def emulate_args(scenario, rate_hz: float, can_port: int, udp_port: int, *extra: str) -> list[str]:
    """``rig emulate``'s arguments for the bench HIL on these loopback ports."""
    return [
        "emulate",
        str(scenario),
        "--rate",
        f"{rate_hz:g}",
        "--can-port",
        str(can_port),
        "--mavlink",
        f"udpout:127.0.0.1:{udp_port}",
        *extra,
    ]


def control_args(scenario, rate_hz: float, duration_s: float, can_port: int, udp_port: int, *extra: str) -> list[str]:
    """``rig control --hardware can+mavlink``'s arguments against ``emulate_args``' emulator."""
    return [
        "control",
        str(scenario),
        "--rate",
        f"{rate_hz:g}",
        "--duration",
        f"{duration_s:g}",
        "--hardware",
        "can+mavlink",
        "--can-port",
        str(can_port),
        "--mavlink",
        f"udpin:127.0.0.1:{udp_port}",
        *extra,
    ]


def hil_pair(scenario: str, rate_hz: float, duration_s: float, *, emulate=(), control=()):
    """Run ``rig emulate`` and ``rig control --hardware can+mavlink`` against each other
    on free loopback ports. Returns (controller summary, emulator summary), or
    (exit code, stderr) of the controller if it did not run."""
    can_port, udp_port = free_port(), free_port(socket.SOCK_DGRAM)
    rig = [sys.executable, "-m", "rig"]
    emu = subprocess.Popen(
        [*rig, *emulate_args(scenario, rate_hz, can_port, udp_port, "--idle-exit", "0.5", "--json", *emulate)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = emu.stderr.readline()
        if "ready" not in line:
            raise RuntimeError(f"rig emulate did not start: {line}{emu.stderr.read()}")
        ctl = subprocess.run(
            [*rig, *control_args(scenario, rate_hz, duration_s, can_port, udp_port, "--json", *control)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=duration_s + 60,
        )
        if not ctl.stdout:
            emu.terminate()
            emu.communicate(timeout=30)
            return ctl.returncode, ctl.stderr
        out, err = emu.communicate(timeout=30)
        if emu.returncode != 0:
            raise RuntimeError(f"rig emulate failed: {err[-2000:]}")
        return json.loads(ctl.stdout), json.loads(out)
    finally:
        if emu.poll() is None:
            emu.kill()
            emu.communicate()


def measure(rate_hz: float, duration_s: float) -> dict:

    c, e = hil_pair(SCENARIO, rate_hz, duration_s)
    if isinstance(c, int):
        raise RuntimeError(f"rig control failed at {rate_hz:g} Hz: {e[-2000:]}")
    base = in_process(rate_hz, duration_s)
    can = c["hardware_stats"]["can"]
    complete = can["samples"] / max(1, c["periods"])
    faults = [f["reason"] for f in c["faults"]]
    return {
        "rate_hz": rate_hz,
        "sustained": not faults and complete >= 0.995,
        "faults": faults,
        "periods": c["periods"],
        "complete_samples": complete,
        "overruns": c["overruns"],
        "round_trip_us": can["round_trip_us"],
        "lateness_us": c["lateness_us"],
        "compute_us": c["compute_us"],
        "bus_load": c["hardware_stats"]["bus_load"]["load"],
        "fits_the_bus": c["hardware_stats"]["bus_load"]["load"] <= 1.0,
        "max_mm_true": e["metrics"]["max_mm"],
        "in_process": {
            "lateness_us": base["lateness_us"],
            "compute_us": base["compute_us"],
            "faults": base["faults"],
            "max_mm": base["max_mm"],
        },
        "compute_p50_ratio": c["compute_us"]["p50"] / base["compute_us"]["p50"],
    }


def main(args) -> int:

    d = 5.0 if args.quick else 15.0
    with Progress(len(RATES), "bench --hil", unit="rate") as progress:
        res: dict = {"duration_s": d, "rates": []}
        for r in RATES:
            with progress.item(f"{r:g} Hz"):
                res["rates"].append(measure(r, d))
    ok = [r["rate_hz"] for r in res["rates"] if r["sustained"] and r["fits_the_bus"]]
    res["highest_sustained_hz"] = max(ok) if ok else None
    if args.json:
        print(jsonout.dumps("bench-hil", res))
        return EXIT_OK
    print(f"bench HIL ({SCENARIO}, {d:g} s per rate; in-process = the same run with the threaded emulator):")
    for r in res["rates"]:
        rt, lat, cmp_, base = r["round_trip_us"], r["lateness_us"], r["compute_us"], r["in_process"]
        print(
            f"  {r['rate_hz']:6g} Hz  {'sustained' if r['sustained'] else 'NOT sustained':13s} "
            f"complete {100 * r['complete_samples']:.2f} %  overruns {r['overruns']}  "
            f"faults {', '.join(r['faults']) or 'none'}"
        )
        print(
            f"           round trip p50 {rt['p50']:.0f} us p99 {rt['p99']:.0f} us max {rt['max']:.0f} us; "
            f"bus load {100 * r['bus_load']:.1f} %{'' if r['fits_the_bus'] else ' (MORE THAN A REAL BUS CARRIES)'}"
        )
        print(
            f"           compute p50 {cmp_['p50']:.0f} us ({r['compute_p50_ratio']:.2f} x in-process "
            f"{base['compute_us']['p50']:.0f}), p99 {cmp_['p99']:.0f} us; lateness p99 {lat['p99']:.1f} us "
            f"(in-process {base['lateness_us']['p99']:.1f}); true max error {r['max_mm_true']:.2f} mm "
            f"(in-process {base['max_mm']:.2f})"
        )
    print(f"highest rate sustained: {res['highest_sustained_hz']} Hz")
    return EXIT_OK
