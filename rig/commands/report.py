"""``rig report FILE``: a run's metrics and plots, from a recording, for the robot it
holds (the WMR's ``state`` stream: ``rig run``'s; the pendulum's ``balance`` and ``imu``:
``rig reproduce pendulum``'s measures; the arm's ``joints``: ``rig control``'s tracking
metrics and joint RMSEs, ``rig reproduce manipulator``'s chattering); and ``rig replay
FILE``: the recording republished on its keys with its timing.

Both read what they can and say what they skipped (``telemetry.intake``'s refusals by
why and by key; a damaged file's lost chunks). ``rig report`` exits 2 when nothing can
be read, 1 when it skipped anything, the run latched a fault (its ``events`` stream's
faults are listed: ``faults`` in the JSON) or missed one of the recorded scenario's
``[[acceptance]]`` criteria (a WMR recording's, judged as ``rig check`` judges a run:
``criteria`` in the JSON), 0 when the recording is clean. Every figure
marks the faults (a line and a label each; on the WMR's path, where the robot was) and
shades the safe state and the recorded scenario's disturbance (``rig.analysis.marks``;
``intervals`` in the JSON).
"""

from __future__ import annotations

import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from drivers.sim import disturbances
from rig import jsonout
from rig.analysis import criteria
from rig.analysis.marks import marks
from rig.analysis.metrics import TrackingAccumulator
from rig.analysis.results import write_json
from rig.analysis.tracking import joint_metrics, joint_rmse_rad
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from rig.robots import registry  # noqa: F401  (importing the kinds registers their message types)
from rig.runtime.loop import period_count
from rig.signals import StopSignals


def _config(path, counts: dict) -> dict:
    """The config message of the run whose stream ``counts`` describe (the first that
    passes the intake's checks)."""
    from telemetry.intake import Intake
    from telemetry.replay import run_messages

    intake = Intake()
    for _, _, topic, _, _, payload in run_messages(path, ("config",), counts["robot"], counts["run"]):
        taken = intake.decode(topic, payload, "config")
        if taken is not None:
            if not isinstance(taken.msg["document"].get("run", {}), dict):
                taken.msg["document"] = {}  # its run table is not one: none (the report reads it)
            return taken.msg
    return {}


def _verdict(args, summary: dict, counts: list[dict]) -> tuple[int, list[str]]:
    """Add what the report skipped (``skipped``: the intake's refusals over ``counts``,
    by why and by key, and the damage) and the run's faults (``faults``, ``latched``)
    to ``summary``; the exit code (1: anything skipped or a fault latched) and the text
    lines that say so."""
    from telemetry.intake import OTHER_KEYS
    from telemetry.replay import faults

    c0 = counts[0]
    found, latched, ev = faults(args.file, c0["robot"], c0["run"])
    why: dict[str, int] = {}
    keys: dict[str, dict] = {}
    for c in (*counts, ev):
        for w, n in c["refused"].items():
            why[w] = why.get(w, 0) + n
        for k, ws in c["refused_keys"].items():
            if k in keys or len(keys) < 16 or k == OTHER_KEYS:  # the report names a few keys
                into = keys.setdefault(k, {})
            else:
                into = keys.setdefault(OTHER_KEYS, {})
            for w, n in ws.items():
                into[w] = into.get(w, 0) + n
    damage = getattr(args, "damage", None)
    summary["skipped"] = {
        "messages": sum(why.values()),
        "by_why": why,
        "by_key": keys,
        "damage": None if damage is None else damage.summary(),
    }
    summary["faults"], summary["latched"] = found, latched
    lines = []
    if why:
        listed = ", ".join(f"{w}: {n}" for w, n in sorted(why.items()))
        named = "; ".join(f"{k} ({', '.join(f'{w} {n}' for w, n in sorted(ws.items()))})" for k, ws in keys.items())
        lines.append(f"  skipped {sum(why.values())} messages ({listed}) on {named}")
    if found:
        first = found[0]
        lines.append(
            f"  {len(found)} fault{'s' if len(found) > 1 else ''} latched; first at t = {first['t']:.4g} s "
            f"(period {first['period']}): {first['reason']}: {first['detail']}"
            + ("; still latched at the end" if latched else "; re-armed after")
        )
    return (EXIT_FAILED if why or found or damage is not None else EXIT_OK), lines


def _marks(args, counts: dict, t, disturbance):
    """What the report's plots mark (``rig.analysis.marks``): the run's faults and safe
    state from its events stream, where ``disturbance`` acted over the recorded times ``t``."""
    from telemetry.replay import events

    rows, _ = events(args.file, counts["robot"], counts["run"])
    return marks([e for e in rows if e["kind"] == "fault"], rows, t, disturbance)


def _disturbance(args, build, table):
    """The recorded scenario's disturbance (``build(table)``: its config document's
    table), None where it has none; one that does not build is said, and not shaded."""
    if table is None:
        return None
    try:
        return build(table)
    except (TypeError, ValueError) as exc:
        print(f"rig report: {args.recording}: the recorded disturbance is not shaded: {exc}", file=sys.stderr)
        return None


def _intervals(summary: dict, mk) -> list[str]:
    """Put the plots' shaded intervals in ``summary`` (``intervals``); the text lines
    that say them."""
    summary["intervals"] = mk.intervals()

    def spans(name):
        return ", ".join(f"{a:.4g}-{b:.4g} s" for a, b in getattr(mk, name))

    return [
        f"  {what}: {spans(name)}"
        for name, what in (("safe_state", "safe state"), ("disturbance", "disturbance active"))
        if getattr(mk, name)
    ]


#: the per-period stream that says which robot a recording holds
PULSES = {"state": "wmr", "balance": "pendulum", "joints": "arm"}


def _kind(path, robot: str | None, run: str | None) -> str:
    """The kind of the robot the recording holds (of ``robot``, in ``run``, where given),
    from the per-period streams it publishes; ValueError if there is none, or several
    robots or runs of different kinds to choose from."""
    from telemetry.intake import Intake
    from telemetry.replay import run_messages

    intake = Intake()
    sound: dict[str, set] = {}  #: robots with a sound message at least (a flood's junk keys have none)
    found: dict[str, set] = {}
    for rk, stream, topic, _, _, payload in run_messages(path, tuple(PULSES), robot, run):
        if stream not in sound.get(rk.robot, ()) and intake.decode(topic, payload, stream) is not None:
            sound.setdefault(rk.robot, set()).add(stream)
        if len(found) < 16 or rk.robot in found:
            found.setdefault(rk.robot, set()).add(stream)
    found = sound or found  # none sound: the stream's reader says what is wrong with them
    if not found:
        where = (f" for robot {robot!r}" if robot else "") + (f" in run {run!r}" if run else "")
        raise ValueError(
            f"{path}: no robot rig report knows{where}: none of the streams {', '.join(PULSES)} "
            f"(the WMR's, the pendulum's, the arm's)"
        )
    if len(found) > 1:
        listed = ", ".join(f"{r} ({', '.join(sorted(s))})" for r, s in sorted(found.items()))
        raise ValueError(f"{path}: several robots publish here ({listed}): name one (--robot)")
    ((name, streams),) = found.items()
    if len(streams) > 1:
        raise ValueError(f"{path}: runs of {name} of different kinds ({', '.join(sorted(streams))}): name one (--run)")
    return PULSES[streams.pop()]


def report(args) -> int:
    """A damaged recording is read as far as it survives (``telemetry.replay.readable``):
    what was skipped is said, and the exit is 1; nothing readable is exit 2."""
    from mcap.exceptions import McapError

    from telemetry.recorder import RecorderError
    from telemetry.replay import readable

    args.recording = args.file
    with tempfile.TemporaryDirectory(prefix="rig-report-") as tmp:
        try:
            path, damage = readable(args.file, Path(tmp))
            args.damage = damage
            if damage is not None:
                print(f"rig report: {args.file}: {damage.summary()}; reporting what survives", file=sys.stderr)
                args.file = str(path)
            kind = _kind(args.file, args.robot, args.run)
            code = {"wmr": _wmr_report, "pendulum": _pendulum_report, "arm": _arm_report}[kind](args)
        except (OSError, ValueError, McapError, RecorderError) as exc:
            print(f"rig report: {exc}", file=sys.stderr)
            return EXIT_USAGE
    return code


def _wmr_report(args) -> int:
    from rig.analysis.plots import plot_run
    from rig.robots.wmr.record import RunResult
    from rig.robots.wmr.telemetry import recorded
    from telemetry.replay import delivery_latency

    data, counts = recorded(args.file, args.robot, args.run)
    acc = TrackingAccumulator()  # the same accumulation as the run's own loop
    for row in zip(
        data["t"].tolist(), data["x_ref"].tolist(), data["y_ref"].tolist(), data["x"].tolist(), data["y"].tolist()
    ):
        acc.add(*row)
    cfg = _config(args.file, counts)
    table = (cfg.get("document") or {}).get("disturbance")
    dist = _disturbance(args, lambda d: disturbances.from_mapping(d, "config [[disturbance]]"), table or None)
    mk = _marks(args, counts, data["t"], dist)
    result = RunResult(
        cfg.get("scenario", Path(args.file).stem),
        cfg.get("controller", "?"),
        cfg.get("profile", "?"),
        bool(mk.disturbance),
        data,
        acc.result(),
    )
    out = Path(args.out)
    summary = {
        **result.summary(),
        "recording": str(args.recording),
        "counts": counts,
        "metrics_from": "truth" if counts["truth"] else "estimate",
        "delivery_latency": delivery_latency(args.file, counts["robot"], counts["run"]),
        "figures": [str(p) for p in plot_run(result, out, marks=mk, applied="measured (Kt i)", truth=counts["truth"])],
    }
    code, said = _verdict(args, summary, [counts])
    said += _intervals(summary, mk)
    judged, failed = _acceptance(args, cfg, data, counts, summary)
    said += judged
    code = EXIT_FAILED if failed else code
    write_json(out / "results.json", summary)
    if args.json:
        print(jsonout.dumps("report", summary))
    else:
        m = result.metrics
        print(
            f"{result.controller} on {result.scenario} from {args.recording} (run {counts['run'] or '-'} of "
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
        for line in said:
            print(line)
        print(f"  wrote {out / 'results.json'} and {len(summary['figures'])} figures")
    return code


def _acceptance(args, cfg: dict, data: dict, counts: dict, summary: dict) -> tuple[list[str], bool]:
    """Judge the recorded scenario's ``[[acceptance]]`` criteria on the recording
    (``rig.analysis.criteria.from_recording``: the verdicts ``rig check`` gives a run) and
    put them in ``summary`` (``criteria``: criterion, passed, detail each); the text lines
    and whether one failed. A recorded scenario that no longer loads is a failed verdict
    that says why."""
    from rig.scenario.wmr import ScenarioError, parse_scenario
    from telemetry.replay import last_message

    summary["criteria"] = []
    document = cfg.get("document") or {}
    overrides = document.get("profile_overrides")
    tables = [document, *(overrides.values() if isinstance(overrides, dict) else ())]
    if not any(isinstance(d, dict) and d.get("acceptance") for d in tables):
        return ["  no [[acceptance]] criteria"], False
    try:
        sc = parse_scenario(document, str(cfg.get("source") or args.recording), profile=cfg.get("profile") or None)
    except ScenarioError as exc:
        verdicts = [criteria.Verdict("the recorded scenario loads", False, str(exc))]
    else:
        if not sc.acceptance:  # its profile's overrides declare none
            return ["  no [[acceptance]] criteria"], False
        loop, _ = last_message(args.file, "loop", counts["robot"], counts["run"])
        cols = ("k", "t", "x_ref", "y_ref", "x", "y", "enable", "tau_cmd_r", "tau_cmd_l")
        periods = zip(*(data[c].tolist() for c in cols))
        ev = criteria.from_recording(
            sc.acceptance,
            ((int(k), *rest) for k, *rest in periods),
            metrics=summary["metrics"],
            faults=summary["faults"],
            rate_hz=sc.run.rate_hz,
            # the periods in effect (older recordings: the scenario's duration's, as the loop counts them)
            n_periods=int(cfg.get("periods") or period_count(sc.run.duration_s, 1.0 / sc.run.rate_hz)),
            loop=loop,
        )
        verdicts = criteria.judge(sc.acceptance, ev)
    summary["criteria"] = [{"criterion": v.criterion, "passed": v.passed, "detail": v.detail} for v in verdicts]
    ok = all(v.passed for v in verdicts)
    head = f"  {'PASS' if ok else 'FAIL'}  the recorded scenario's [[acceptance]] criteria ({len(verdicts)})"
    return [head, *(f"    {criteria.line(v)}" for v in verdicts)], not ok


def _pendulum_report(args) -> int:
    """A pendulum recording: the measures ``rig reproduce pendulum`` gives a run (Table
    IV's step response, Table V's sums, the Kalman tilt against the accelerometer's and
    the truth, a Fig. 5 plot), from the recorded balance and imu streams."""
    from rig.reproduce import pendulum as rp
    from rig.robots.pendulum.telemetry import recorded
    from telemetry.replay import delivery_latency

    log, counts = recorded(args.file, args.robot, args.run)
    cfg = _config(args.file, counts["balance"])
    run = (cfg.get("document") or {}).get("run", {})
    log["step_s"] = float(run.get("step_s", 5.0))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = cfg.get("controller", "?")
    summary = {
        "scenario": cfg.get("scenario", Path(args.file).stem),
        "controller": name,
        "recording": str(args.recording),
        "counts": counts,
        "measures_from": "truth" if counts["truth"] else "estimate",
        "table_iv": rp.table_iv(log),
        "table_v": rp.table_v(log),
        "tilt": rp.tilt_quality(log) if counts["truth"] else None,
        "max_abs_tilt_deg": float(np.degrees(np.nanmax(np.abs(log["theta3"])))),
        "delivery_latency": delivery_latency(args.file, counts["balance"]["robot"], counts["balance"]["run"]),
        "figures": [],
    }
    mk = _marks(args, counts["balance"], log["t"], None)  # the pendulum's emulator has no disturbance
    summary["figures"].append(str(rp.plot({name: log}, out, mk)))
    code, said = _verdict(args, summary, [counts["balance"], counts["imu"]])
    said += _intervals(summary, mk)
    write_json(out / "results.json", summary)
    if args.json:
        print(jsonout.dumps("report", summary))
        return code
    iv, v = summary["table_iv"], summary["table_v"]
    print(
        f"{name} on {summary['scenario']} (pendulum) from {args.recording}: {counts['periods']} periods "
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
    for line in said:
        print(line)
    print(f"  wrote {out / 'results.json'} and {summary['figures'][0]}")
    return code


#: the learned parameters' norms of the joints stream, as ``Scheme.norms()`` names them
_NORMS = {"theta_f": "theta_f{}_norm", "theta_g": "theta_g{}_norm", "ef": "ef{}", "eg": "eg{}", "d": "d{}"}


def _value(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _arm_report(args) -> int:
    """An arm recording: the tracking metrics ``rig control`` gives the run
    (``JointTracking``'s, mrad, over the recorded periods: the truth where the recording
    has it, else the estimate), each joint's RMSE (rad) as its summary gives it, the
    torques' chattering as ``rig reproduce manipulator`` measures it, the last learned
    norms (the fuzzy controllers'), the run's config, the loop stream's final statistics
    and a plot like that reproduction's, from the recorded joints stream."""
    from rig.reproduce import manipulator as rm
    from rig.robots.arm.robot import DisturbanceSection
    from rig.robots.arm.telemetry import recorded
    from telemetry.replay import delivery_latency, last_message

    data, counts = recorded(args.file, args.robot, args.run)
    robot, run = counts["robot"], counts["run"]
    cfg = _config(args.file, counts)
    loop, loop_counts = last_message(args.file, "loop", robot, run)
    t = data["t"]
    metrics = joint_metrics(t, data["q1_ref"], data["q2_ref"], data["q1"], data["q2"])
    norms = {f"j{j}": {k: _value(data[f.format(j)][-1]) for k, f in _NORMS.items()} for j in (1, 2)}
    fuzzy = any(v is not None for n in norms.values() for v in n.values())
    name = cfg.get("controller", "?")
    document = cfg.get("document") or {}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    nan = np.full(len(t), np.nan)
    log = {
        "t": t,
        "yr": data["q1_ref"],
        "q1": data["q1"],
        "q2": data["q2"],
        "y1": data["q1_meas"],
        "y2": data["q2_meas"],
        "u1": data["u1"],
        "u2": data["u2"],
        "est1": data["q1_est"] if fuzzy else nan,
        "est2": data["q2_est"] if fuzzy else nan,
    }
    summary = {
        "kind": "arm",
        "scenario": cfg.get("scenario", Path(args.file).stem),
        "controller": name,
        "profile": cfg.get("profile", "?"),
        "clock": cfg.get("clock", "?"),
        "rate_hz": cfg.get("rate_hz"),
        "recording": str(args.recording),
        "counts": {"joints": counts, "loop": {k: loop_counts[k] for k in ("messages", "malformed", "sequence_gaps")}},
        "periods": counts["messages"],
        "simulated_s": float(t[-1] - t[0]),
        "metrics": metrics,
        "metrics_from": "truth" if counts["truth"] else "estimate",
        "metrics_unit": "mrad",
        "metrics_axes": ["q1", "q2"],
        "arm": {
            "rmse_rad": joint_rmse_rad(metrics, float(t[-1] - t[0])),
            "norms": norms if fuzzy else None,
            "chattering_tv_per_s": rm.chattering_tv_per_s(t, np.stack((data["u1"], data["u2"]))),
        },
        "loop": loop,
        "delivery_latency": delivery_latency(args.file, robot, run),
        "figures": [],
    }
    # the [disturbance] table's defaults where it has none (the sinusoid acts), none without a document
    table = document.get("disturbance", {}) if document else None
    dist = _disturbance(args, lambda d: DisturbanceSection(**d).disturbance(), table)
    mk = _marks(args, counts, t, dist)
    with warnings.catch_warnings():  # AFC: no observer to plot, an empty legend
        warnings.filterwarnings("ignore", "No artists with labels", UserWarning)
        noise = float(document.get("run", {}).get("noise_variance", 0.0))
        summary["figures"].append(str(rm.plot({name: log}, noise, out, mk)))
    code, said = _verdict(args, summary, [counts, loop_counts])
    said += _intervals(summary, mk)
    write_json(out / "results.json", summary)
    if args.json:
        print(jsonout.dumps("report", summary))
        return code
    m, arm = metrics, summary["arm"]

    def f(v, spec=".4g"):
        return "n/a" if v is None else format(v, spec)

    rate = summary["rate_hz"]
    print(
        f"{name} on {summary['scenario']} (arm, {summary['profile']} profile, {summary['clock']} clock, "
        f"{f(rate, 'g')} Hz) from {args.recording} (run {run or '-'} of {robot}): {counts['messages']} joints "
        f"messages ({counts['malformed']} malformed skipped, {counts['sequence_gaps']} gaps in the sequence)"
    )
    print(
        f"  tracking ({summary['metrics_from']}; mrad): mean |e| {f(m['mean_abs_mrad'])}, max {f(m['max_mrad'])}, "
        f"rms {f(m['rms_mrad'])}, mean q1 {f(m['mean_q1_mrad'])}, mean q2 {f(m['mean_q2_mrad'])}"
    )
    print(
        "  joints: RMSE " + ", ".join(f(v) for v in arm["rmse_rad"]) + " rad; chattering (torque total variation "
        "per second) " + ", ".join(f(v) for v in arm["chattering_tv_per_s"]) + " N m/s"
    )
    if arm["norms"]:
        print(
            "  learned (last): "
            + "; ".join(
                f"{j} |theta_f| {f(n['theta_f'])}, |theta_g| {f(n['theta_g'])}, Ef {f(n['ef'])}, Eg {f(n['eg'])}, "
                f"d {f(n['d'])}"
                for j, n in arm["norms"].items()
            )
        )
    if loop:
        print(
            f"  loop: {loop['periods']} periods, {loop['overruns']} overruns, {loop['missed']} missed; lateness "
            f"p50 {f(loop['lateness_p50_us'], '.1f')} us, p99 {f(loop['lateness_p99_us'], '.1f')} us, max "
            f"{f(loop['lateness_max_us'], '.1f')} us; compute p50 {f(loop['compute_p50_us'], '.1f')} us, p99 "
            f"{f(loop['compute_p99_us'], '.1f')} us; telemetry {loop['published']} published, {loop['dropped']} "
            f"dropped"
        )
    else:
        print(f"  loop: no loop statistics in the recording ({loop_counts['malformed']} malformed)")
    lat = summary["delivery_latency"]
    if lat:
        print(
            f"  delivery latency, sample time -> recorder: p50 {lat['p50_us']:.0f} us, "
            f"p99 {lat['p99_us']:.0f} us, max {lat['max_us']:.0f} us"
        )
    for line in said:
        print(line)
    print(f"  wrote {out / 'results.json'} and {summary['figures'][0]}")
    return code


def replay(args) -> int:
    """Exit 2 when nothing can be read, 1 when something was skipped (damage, refused
    messages: said in a line), 0 when everything was replayed; stopped by SIGINT or
    SIGTERM (``--loop`` runs until one), 130 / 143."""
    from telemetry.intake import Intake
    from telemetry.recorder import RecorderError
    from telemetry.replay import readable
    from telemetry.replay import replay as run_replay
    from telemetry.session import open_session, resolve_connect

    tmp = tempfile.TemporaryDirectory(prefix="rig-replay-")
    try:
        path, damage = readable(args.file, Path(tmp.name))
    except (OSError, RecorderError) as exc:
        print(f"rig replay: {exc}", file=sys.stderr)
        tmp.cleanup()
        return EXIT_USAGE
    if damage is not None:
        print(f"rig replay: {args.file}: {damage.summary()}; replaying what survives", file=sys.stderr)
    intake = Intake()
    try:
        with (
            StopSignals() as stopped,
            open_session(resolve_connect(args.connect), args.zenoh_config, args.listen) as session,
        ):
            n = run_replay(
                session,
                path,
                speed=None if args.max else args.speed,
                loop=args.loop,
                key_expr=args.key,
                namespace=args.namespace,
                stop=lambda: bool(stopped),
                intake=intake,
                max_gap_s=args.max_gap_s,
            )
    except (OSError, ValueError) as exc:
        print(f"rig replay: {exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        tmp.cleanup()
    print(f"replayed {n} messages from {args.file}")
    if intake.refused:
        keys = ", ".join(sorted(intake.by_key)[:8]) + (", ..." if len(intake.by_key) > 8 else "")
        print(f"rig replay: {args.file}: {intake.summary()}, skipped (on {keys})", file=sys.stderr)
    return stopped.exit_code(EXIT_FAILED if damage is not None or intake.refused else EXIT_OK)
