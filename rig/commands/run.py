"""``rig run``: a WMR scenario in lockstep, its results.json and plots."""

from __future__ import annotations

import sys
from pathlib import Path

from rig import jsonout
from rig.analysis.marks import marks
from rig.analysis.plots import plot_run
from rig.analysis.results import write_json
from rig.commands.options import telemetry_options
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from rig.robots.wmr.record import run_lockstep
from rig.robots.wmr.robot import WMR
from rig.scenario.wmr import load_scenario


def main(args) -> int:
    if args.controller is not None and (why := WMR.check_controller(args.controller)) is not None:
        print(f"rig run: --controller {args.controller}: {why}", file=sys.stderr)
        return EXIT_USAGE
    sc = load_scenario(args.scenario, profile=args.profile)
    result = run_lockstep(
        sc,
        args.controller,
        disturbance=not args.no_disturbance,
        duration_s=args.duration,
        progress=not args.json,
        telemetry=telemetry_options(args),
    )
    out = Path(args.out)
    summary = result.summary()
    mk = marks(result.faults, result.events, result.data["t"], sc.disturbance(result.disturbance))
    summary["intervals"] = mk.intervals()
    summary["figures"] = [str(p) for p in plot_run(result, out, marks=mk)]
    write_json(out / "results.json", summary)
    if args.json:
        print(jsonout.dumps("run", summary))
    else:
        m = {k: ("n/a" if v is None else f"{v:.4g}") for k, v in result.metrics.items() if not isinstance(v, dict)}
        print(
            f"{result.controller} on {sc.name} ({result.profile} profile, "
            f"{'with' if result.disturbance else 'no'} disturbance): "
            f"{summary['simulated_s']:.1f} s simulated in {result.wall_s:.1f} s wall"
        )
        print(
            f"  mean x {m['mean_x_mm']} mm, mean y {m['mean_y_mm']} mm, "
            f"mean |e| {m['mean_abs_mm']} mm, max {m['max_mm']} mm, rms {m['rms_mm']} mm"
        )
        if result.diverged:
            print(f"  DIVERGED at t = {result.t_diverged:.3f} s (state left the scenario's bounds)")
        if result.rejected:
            print(f"  the controller refused {result.rejected} readings or commands (invalid or non-finite)")
        for f in result.faults:
            print(f"  FAULT {f['reason']} at t = {f['t']:.4f} s: {f['detail']}")
        print(f"  wrote {out / 'results.json'} and {len(summary['figures'])} figures")
    return EXIT_FAILED if result.diverged or result.rejected or result.faults else EXIT_OK
