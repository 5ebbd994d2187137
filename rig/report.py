"""``rig report FILE``: ``rig run``'s metrics and plots, from a recording; and
``rig replay FILE``: the recording republished on its keys with its timing."""

from __future__ import annotations

import signal
import sys
from pathlib import Path


def _config(path) -> dict:
    from telemetry.replay import messages
    from telemetry.schemas import CONFIG, MalformedPayload

    for _, _, _, payload in messages(path, "rig/*/config"):
        try:
            return CONFIG.decode(payload)
        except MalformedPayload:
            continue
    return {}


def report(args) -> int:
    from rig.cli import EXIT_FAILED, EXIT_OK
    from rig.lockstep import RunResult
    from rig.metrics import TrackingAccumulator
    from rig.plots import plot_run
    from rig.results import dumps, write_json
    from telemetry.replay import delivery_latency, state_arrays

    try:
        data, counts = state_arrays(args.file, args.robot)
    except (OSError, ValueError) as exc:
        print(f"rig report: {exc}", file=sys.stderr)
        return EXIT_FAILED
    acc = TrackingAccumulator()  # the same accumulation as the run's own loop
    for row in zip(data["t"].tolist(), data["x_ref"].tolist(), data["y_ref"].tolist(),
                   data["x"].tolist(), data["y"].tolist()):
        acc.add(*row)
    cfg = _config(args.file)
    result = RunResult(cfg.get("scenario", Path(args.file).stem), cfg.get("controller", "?"),
                       cfg.get("profile", "?"), False, data, acc.result())
    out = Path(args.out)
    summary = {**result.summary(), "recording": str(args.file), "counts": counts,
               "metrics_from": "truth" if counts["truth"] else "estimate",
               "delivery_latency": delivery_latency(args.file, args.robot),
               "figures": [str(p) for p in plot_run(result, out)]}
    write_json(out / "results.json", summary)
    if args.json:
        print(dumps(summary))
    else:
        m = result.metrics
        print(f"{result.controller} on {result.scenario} from {args.file}: {counts['messages']} state messages "
              f"({counts['malformed']} malformed skipped, {counts['sequence_gaps']} gaps in the sequence)")
        print(f"  mean x {m['mean_x_mm']:.4g} mm, mean y {m['mean_y_mm']:.4g} mm, mean |e| {m['mean_abs_mm']:.4g} mm, "
              f"max {m['max_mm']:.4g} mm, rms {m['rms_mm']:.4g} mm ({summary['metrics_from']})")
        lat = summary["delivery_latency"]
        if lat:
            print(f"  delivery latency, sample time -> recorder: p50 {lat['p50_us']:.0f} us, "
                  f"p99 {lat['p99_us']:.0f} us, max {lat['max_us']:.0f} us")
        print(f"  wrote {out / 'results.json'} and {len(summary['figures'])} figures")
    return EXIT_OK


def replay(args) -> int:
    from rig.cli import EXIT_FAILED, EXIT_OK
    from telemetry.replay import replay as run_replay
    from telemetry.session import open_session

    stopped = []
    old = {s: signal.signal(s, lambda *_: stopped.append(1)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with open_session(args.connect, args.zenoh_config, args.listen) as session:
            n = run_replay(session, args.file, speed=None if args.max else args.speed, loop=args.loop,
                           key_expr=args.key, stop=lambda: bool(stopped))
    except (OSError, ValueError) as exc:
        print(f"rig replay: {exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print(f"replayed {n} messages from {args.file}")
    return EXIT_OK
