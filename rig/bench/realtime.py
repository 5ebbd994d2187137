"""``rig bench --realtime``: the real-time loop's timing against a bare loop, measured
in the same run.

* ``bare``: the runtime's own ``RealtimeClock`` (sleep, then spin the last
  ``spin_us``) with no work at all: what this machine gives any Python loop now;
* ``rig control robot-circle --clock realtime`` (PD-AFC-LS-QC, realistic profile, the
  emulator in its own thread), each in a fresh process: 1 kHz idle, 1 kHz beside a CPU
  hog (a busy Python process), 200 Hz and 2 kHz; compute time per scheme at 1 kHz;
* resident memory of the controller process at 60 s and at the end of the run (10 min
  with ``--long``).

Figures are wall-clock measurements on a shared machine: compare each with the bare
loop of the same run, never across runs.
"""

from __future__ import annotations

import json
import subprocess
import sys
from contextlib import contextmanager

from controller.wmr.schemes import SCHEME_NAMES
from rig import jsonout
from rig.analysis.results import dumps
from rig.exits import EXIT_OK
from rig.jobs import Stopped
from rig.progress import Progress
from rig.runtime.clock import RealtimeClock, RealtimeSettings
from rig.tables import cell_text
from telemetry.stats import LatencyHistogram

SCENARIO = "robot-circle"


class _NoHardware:
    lockstep = False

    def start(self, t0_ns: int) -> None:
        pass


def bare_loop(rate_hz: float, duration_s: float) -> dict:
    """Lateness of a loop that does nothing but wait for its deadlines."""
    clock = RealtimeClock(1.0 / rate_hz, RealtimeSettings())
    hist = LatencyHistogram()
    n = int(round(duration_s * rate_hz))
    missed = overruns = 0
    clock.start(_NoHardware())
    try:
        k = 0
        while k < n:
            _, late = clock.wait(k)
            hist.record(late)
            k, m = clock.finish(k)
            missed += m
            overruns += bool(m)
    finally:
        clock.stop()
    s = hist.summary_us()
    return {
        "periods": hist.count,
        "overruns": overruns,
        "missed": missed,
        "lateness_us": {k: s[k] for k in ("p50", "p99", "p999", "max")},
    }


@contextmanager
def cpu_hog(enabled: bool):
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if enabled else None
    try:
        yield
    finally:
        if proc is not None:
            proc.kill()
            proc.wait()


def control(rate_hz: float, duration_s: float, controller: str = "PD-AFC-LS-QC", hog: bool = False) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "rig",
        "control",
        SCENARIO,
        "--clock",
        "realtime",
        "--rate",
        f"{rate_hz:g}",
        "--duration",
        f"{duration_s:g}",
        "--controller",
        controller,
        "--json",
    ]
    with cpu_hog(hog):
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=duration_s * 3 + 120)
    if not out.stdout.strip():
        raise RuntimeError(f"rig control failed: {out.stderr[-2000:]}")
    s = json.loads(out.stdout)
    return {
        "rate_hz": rate_hz,
        "controller": controller,
        "hog": hog,
        "periods": s["periods"],
        "overruns": s["overruns"],
        "missed": s["missed"],
        "lateness_us": s["lateness_us"],
        "compute_us": s["compute_us"],
        "compute_share_p50": s["compute_us"]["p50"] * rate_hz * 1e-6,
        "faults": [f["reason"] for f in s["faults"]],
        "max_mm": s["metrics"]["max_mm"],
        "rss_kb": s["rss_kb"],
    }


def main(args) -> int:
    from pathlib import Path

    d = 10.0 if args.quick else args.duration
    out = Path(args.out or "out/bench-realtime.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    res: dict = {"duration_s": d}

    controls = ((1000.0, False), (1000.0, True), (200.0, False), (2000.0, False))
    progress = Progress(2 + len(controls) + len(SCHEME_NAMES) + bool(args.long), "bench --realtime")

    def step(label: str, key: str, fn, *a, append: bool = False, **kw) -> None:
        """One step, its figures written to ``out`` as it ends (a benchmark cut short keeps them)."""
        with progress.item(label):
            value = fn(*a, **kw)
            res[key] = [*res.get(key, []), value] if append else value
            out.write_text(dumps(res))

    try:
        with progress:
            step("bare loop 1 kHz", "bare_1khz_before", bare_loop, 1000.0, d)
            for r, h in controls:
                step(f"control {r:g} Hz" + " + CPU hog" * h, "control", control, r, d, hog=h, append=True)
            step("bare loop 1 kHz", "bare_1khz_after", bare_loop, 1000.0, d)
            for name in SCHEME_NAMES:
                step(name, "by_scheme", control, 1000.0, min(d, 10.0), name, append=True)
            if args.long:
                step("10 min run", "long", control, 1000.0, 600.0)
    except Stopped as stop:
        print(f"rig bench --realtime: stopped by {stop.signal}; the steps that ended are in {out}", file=sys.stderr)
        return stop.exit
    if args.json:
        print(jsonout.dumps("bench-realtime", res))
        return EXIT_OK

    def row(label, s):
        lat = s["lateness_us"]
        extra = (
            f"  compute p50 {s['compute_us']['p50']:.1f} us ({100 * s['compute_share_p50']:.1f} %)"
            f"  faults {', '.join(s['faults']) or 'none'}"
            if "compute_us" in s
            else ""
        )
        print(
            f"{label:28s} p50 {lat['p50']:8.1f}  p99 {lat['p99']:8.1f}  p99.9 {lat['p999']:8.1f}  "
            f"max {lat['max']:9.1f} us  missed {s['missed']}/{s['periods'] + s['missed']}{extra}"
        )

    print(f"wake-up lateness, {d:g} s each:")
    row("bare loop 1 kHz (before)", res["bare_1khz_before"])
    for s in res["control"]:
        row(f"control {s['rate_hz']:g} Hz{' + CPU hog' if s['hog'] else ''}", s)
    row("bare loop 1 kHz (after)", res["bare_1khz_after"])
    print("compute per period by scheme at 1 kHz (share of the period):")
    for s in res["by_scheme"]:
        c = s["compute_us"]
        print(
            f"  {s['controller']:14s} p50 {c['p50']:7.1f} us  p99 {c['p99']:7.1f} us"
            f"  ({100 * s['compute_share_p50']:.1f} %)"
        )
    rss = res["long"]["rss_kb"] if "long" in res else res["control"][0]["rss_kb"]
    what = "of a 10 min run" if "long" in res else "(1 kHz run)"
    print(f"resident memory {what}: " + ", ".join(f"{k} {cell_text(v)} kB" for k, v in rss.items()))
    return EXIT_OK
