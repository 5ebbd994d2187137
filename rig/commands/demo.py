"""``rig demo``: the realistic profile's zigzag, PD-AFC-LS-QC against PD, in lockstep.

Runs on the embedded defaults (bundled scenario, in-process emulator): no router, no
hardware. Prints the comparison and writes results.json and plots into ``--out``, and
publishes both runs over Zenoh on ``<ns>/wmr/<run>/*`` (two run ids) from an embedded
loopback peer (a ``rig record`` or dashboard of the same namespace started before it sees
them, nothing of another namespace does; ``--namespace``, ``RIG_NAMESPACE``;
``--no-telemetry`` to skip). ``--duration S`` shortens both runs (a smoke test).
"""

from __future__ import annotations

import time
from pathlib import Path

from rig import jsonout
from rig.analysis.marks import marks
from rig.analysis.plots import plot_comparison, plot_run
from rig.analysis.results import write_json
from rig.commands.options import telemetry_options
from rig.robots.wmr.record import run_lockstep
from rig.scenario.wmr import load_scenario

DEMO_SCENARIO = "demo-zigzag"
DEMO_CONTROLLERS = ("PD", "PD-AFC-LS-QC")


def main(args) -> int:
    out = Path(args.out)
    sc = load_scenario(DEMO_SCENARIO)
    if getattr(args, "duration", None):  # a shorter smoke run (the wheel's test)
        sc = sc.with_run(duration_s=args.duration)
    t0 = time.perf_counter()

    telemetry = telemetry_options(args) if hasattr(args, "telemetry") else None
    results = [run_lockstep(sc, name, telemetry=telemetry) for name in DEMO_CONTROLLERS]
    figures = []
    for r in results:
        mk = marks(r.faults, r.events, r.data["t"], sc.disturbance(r.disturbance))
        figures += plot_run(r, out, prefix=f"{r.controller}-", marks=mk)
    figures += plot_comparison(results, out, "comparison", f"{sc.name}: realistic profile, payload step at 12 s")
    summary = {
        "scenario": sc.name,
        "profile": sc.run.profile,
        "controllers": {r.controller: r.summary() for r in results},
        "figures": [str(f) for f in figures],
        "wall_s": time.perf_counter() - t0,
    }
    write_json(out / "results.json", summary)
    if args.json:
        print(jsonout.dumps("demo", summary))
        return 1 if any(r.diverged or r.rejected for r in results) else 0
    print(
        f"rig demo: {sc.name} ({sc.run.profile} profile: DC motors with friction, quantised "
        f"encoders, noisy current sensors; a payload step at 12 s)"
    )
    print(
        f"{'controller':14s} {'mean x mm':>10s} {'mean y mm':>10s} {'mean |e| mm':>12s} {'max mm':>8s} {'rms mm':>8s}"
    )
    for r in results:
        m = r.metrics
        print(
            f"{r.controller:14s} {m['mean_x_mm']:10.3f} {m['mean_y_mm']:10.3f} {m['mean_abs_mm']:12.3f} "
            f"{m['max_mm']:8.2f} {m['rms_mm']:8.2f}"
        )
    pd, qc = results[0].metrics["mean_abs_mm"], results[1].metrics["mean_abs_mm"]
    if pd and qc:
        print(f"PD-AFC-LS-QC's mean position error is {pd / qc:.0f} times smaller than PD's.")
    for r in results:
        if r.diverged:
            print(f"{r.controller} DIVERGED at t = {r.t_diverged:.3f} s")
    print(f"wrote {out / 'results.json'} and {len(figures)} figures in {summary['wall_s']:.1f} s")
    return 1 if any(r.diverged or r.rejected for r in results) else 0
