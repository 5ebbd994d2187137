"""``rig report FILE``: ``rig run``'s metrics and plots, from a recording; and
``rig replay FILE``: the recording republished on its keys with its timing."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import numpy as np

from rig.analysis.metrics import TrackingAccumulator
from rig.analysis.results import dumps, write_json
from rig.exits import EXIT_FAILED, EXIT_OK
from telemetry.schemas import CONFIG, MalformedPayload


def _config(path, counts: dict) -> dict:
    """The config message of the run whose stream ``counts`` describe."""
    from telemetry.replay import run_messages

    for *_, payload in run_messages(path, ("config",), counts["robot"], counts["run"]):
        try:
            return CONFIG.decode(payload)
        except MalformedPayload:
            continue
    return {}


def report(args) -> int:
    from rig.analysis.plots import plot_run
    from rig.robots.wmr.record import RunResult
    from telemetry.replay import delivery_latency, state_arrays

    try:
        if _has(args.file, "balance", args.robot, args.run):
            return _pendulum_report(args)
        data, counts = state_arrays(args.file, args.robot, args.run)
    except (OSError, ValueError) as exc:
        print(f"rig report: {exc}", file=sys.stderr)
        return EXIT_FAILED
    acc = TrackingAccumulator()  # the same accumulation as the run's own loop
    for row in zip(
        data["t"].tolist(), data["x_ref"].tolist(), data["y_ref"].tolist(), data["x"].tolist(), data["y"].tolist()
    ):
        acc.add(*row)
    cfg = _config(args.file, counts)
    result = RunResult(
        cfg.get("scenario", Path(args.file).stem),
        cfg.get("controller", "?"),
        cfg.get("profile", "?"),
        False,
        data,
        acc.result(),
    )
    out = Path(args.out)
    summary = {
        **result.summary(),
        "recording": str(args.file),
        "counts": counts,
        "metrics_from": "truth" if counts["truth"] else "estimate",
        "delivery_latency": delivery_latency(args.file, counts["robot"], counts["run"]),
        "figures": [str(p) for p in plot_run(result, out)],
    }
    write_json(out / "results.json", summary)
    if args.json:
        print(dumps(summary))
    else:
        m = result.metrics
        print(
            f"{result.controller} on {result.scenario} from {args.file} (run {counts['run'] or '-'} of "
            f"{counts['robot']}): {counts['messages']} state messages "
            f"({counts['malformed']} malformed skipped, {counts['sequence_gaps']} gaps in the sequence)"
        )
        print(
            f"  mean x {m['mean_x_mm']:.4g} mm, mean y {m['mean_y_mm']:.4g} mm, mean |e| {m['mean_abs_mm']:.4g} mm, "
            f"max {m['max_mm']:.4g} mm, rms {m['rms_mm']:.4g} mm ({summary['metrics_from']})"
        )
        lat = summary["delivery_latency"]
        if lat:
            print(
                f"  delivery latency, sample time -> recorder: p50 {lat['p50_us']:.0f} us, "
                f"p99 {lat['p99_us']:.0f} us, max {lat['max_us']:.0f} us"
            )
        print(f"  wrote {out / 'results.json'} and {len(summary['figures'])} figures")
    return EXIT_OK


def _has(path, stream: str, robot: str | None, run: str | None) -> bool:
    from telemetry.replay import run_messages

    return next(iter(run_messages(path, (stream,), robot, run)), None) is not None


def _pendulum_report(args) -> int:
    """A pendulum recording: the measures ``rig reproduce pendulum`` gives a run (Table
    IV's step response, Table V's sums, the Kalman tilt against the accelerometer's and
    the truth, a Fig. 5 plot), from the recorded balance and imu streams."""
    from rig.reproduce import pendulum as rp
    from telemetry.replay import delivery_latency, pendulum_log

    log, counts = pendulum_log(args.file, args.robot, args.run)
    cfg = _config(args.file, counts["balance"])
    run = (cfg.get("document") or {}).get("run", {})
    log["step_s"] = float(run.get("step_s", 5.0))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = cfg.get("controller", "?")
    summary = {
        "scenario": cfg.get("scenario", Path(args.file).stem),
        "controller": name,
        "recording": str(args.file),
        "counts": counts,
        "measures_from": "truth" if counts["truth"] else "estimate",
        "table_iv": rp.table_iv(log),
        "table_v": rp.table_v(log),
        "tilt": rp.tilt_quality(log) if counts["truth"] else None,
        "max_abs_tilt_deg": float(np.degrees(np.nanmax(np.abs(log["theta3"])))),
        "delivery_latency": delivery_latency(args.file, counts["balance"]["robot"], counts["balance"]["run"]),
        "figures": [str(rp.plot({name: log}, out))],
    }
    write_json(out / "results.json", summary)
    if args.json:
        print(dumps(summary))
        return EXIT_OK
    iv, v = summary["table_iv"], summary["table_v"]
    print(
        f"{name} on {summary['scenario']} (pendulum) from {args.file}: {counts['periods']} periods "
        f"(balance {counts['balance']['malformed']} malformed, {counts['balance']['sequence_gaps']} gaps; "
        f"imu {counts['imu']['malformed']} malformed, {counts['imu']['sequence_gaps']} gaps)"
    )
    print(
        f"  first speed step ({summary['measures_from']}): rise {rp.fmt(iv['rise_s'])} s, 5 % settling "
        f"{rp.fmt(iv['settling_s'])} s, overshoot {rp.fmt(iv['overshoot_m_s'])} m/s, tilt peak "
        f"{rp.fmt(iv['tilt_overshoot_deg'])} deg"
    )
    print(
        "  " + ", ".join(f"{m} {rp.fmt(v[m][3])}" for m in rp.MEASURES) + " (log10 of the product over "
        "e_v, e_sigma, e_omega3)"
    )
    if summary["tilt"]:
        st = summary["tilt"]["steps"]
        print(
            f"  tilt RMS in the 2 s after each step: Kalman {st['kalman_rms_deg']:.3g} deg, accelerometer "
            f"{st['accel_rms_deg']:.3g} deg ({st['ratio']:.2f} x)"
        )
    print(f"  wrote {out / 'results.json'} and {summary['figures'][0]}")
    return EXIT_OK


def replay(args) -> int:
    from telemetry.replay import replay as run_replay
    from telemetry.session import open_session, resolve_connect

    stopped = []
    old = {s: signal.signal(s, lambda *_: stopped.append(1)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with open_session(resolve_connect(args.connect), args.zenoh_config, args.listen) as session:
            n = run_replay(
                session,
                args.file,
                speed=None if args.max else args.speed,
                loop=args.loop,
                key_expr=args.key,
                namespace=args.namespace,
                stop=lambda: bool(stopped),
            )
    except (OSError, ValueError) as exc:
        print(f"rig replay: {exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print(f"replayed {n} messages from {args.file}")
    return EXIT_OK
