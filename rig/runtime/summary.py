"""A run's summary, as ``rig control`` prints it or writes it as JSON (``--json``), and
its exit status: one for every robot kind."""

from __future__ import annotations

from rig.exits import EXIT_FAILED, EXIT_OK, SIGNAL_EXIT


def summary(result, scenario, controller: str) -> dict:
    """The ``--json`` document: loop statistics, faults, metrics, and what was in effect."""
    out = result.loop_stats()
    out.update(
        {
            "faults": result.faults,
            "metrics": result.metrics,
            "scenario": scenario.name,
            "controller": controller,
            "profile": scenario.run.profile,
            "clock": result.clock,
            "rate_hz": result.rate_hz,
            "hardware": scenario.backend,
            "safe_state": result.latched,
            "events": result.events,
            "metrics_from": result.metrics_source,
            "metrics_unit": result.extra.get("metrics_unit"),
            "metrics_axes": list(result.extra.get("metrics_axes", ())),
            "diverged": result.diverged,
            "t_diverged": result.t_diverged,
            "rejected": result.rejected,
            "clamped": result.clamped,
            "repeated_readings": result.repeated,
            "hardware_stats": result.hardware_stats,
            "stopped_by": result.stopped_by,
            "error": result.error,
            "last_command": {"torque": list(result.last_command.torque), "enable": result.last_command.enable},
            "hardware_torque_target": None if result.hardware_torque is None else list(result.hardware_torque),
            "rss_kb": result.rss_kb,
            "realtime": {"in_effect": result.in_effect, "notes": result.notes},
            "simulated_s": result.simulated_s,
            "wall_s": result.wall_s,
        }
    )
    return out


def print_summary(s: dict) -> None:
    m = s["metrics"]

    def f(key):
        v = m.get(key)
        return "n/a" if v is None else f"{v:.4g}"

    # no periods run (stopped during set-up): the statistics are None
    lat = {k: v or 0.0 for k, v in s["lateness_us"].items()}
    comp = {k: v or 0.0 for k, v in s["compute_us"].items()}
    print(
        f"{s['controller']} on {s['scenario']} ({s['profile']} profile, {s['clock']} clock, "
        f"{s['rate_hz']:g} Hz): {s['periods']} periods, {s['simulated_s']:.2f} s in {s['wall_s']:.2f} s wall"
    )
    u, (a, b) = s["metrics_unit"] or "mm", s["metrics_axes"] or ("x", "y")
    print(
        f"  tracking ({s['metrics_from']}; {u}): mean |e| {f(f'mean_abs_{u}')}, max {f(f'max_{u}')}, "
        f"rms {f(f'rms_{u}')}, mean {a} {f(f'mean_{a}_{u}')}, mean {b} {f(f'mean_{b}_{u}')}"
    )
    if "arm" in s:
        r = s["arm"]["rmse_rad"]
        print("  joints: RMSE " + ", ".join("n/a" if v is None else f"{v:.4g}" for v in r) + " rad")
    if "pendulum" in s:
        p, e = s["pendulum"], s["pendulum"]["tilt_rms_error_deg"]
        print(
            f"  tilt: Kalman {p['tilt_deg']:.2f} deg (truth {p['truth_tilt_deg']:.2f}), RMS error against the "
            f"truth {e['kalman']:.3f} deg, the accelerometer alone {e['accelerometer']:.3f} deg"
        )
    period_us = 1e6 / s["rate_hz"]
    print(
        f"  loop: lateness p50 {lat['p50']:.1f} us, p99 {lat['p99']:.1f} us, p99.9 {lat['p999']:.1f} us, "
        f"max {lat['max']:.1f} us; compute p50 {comp['p50']:.1f} us, p99 {comp['p99']:.1f} us "
        f"({100 * comp['p50'] / period_us:.1f} % of the period)"
    )
    if s["overruns"]:
        print(f"  OVERRUNS: {s['overruns']} periods ended after their next deadline ({s['missed']} deadlines missed)")
    for note in s["realtime"]["notes"]:
        print(f"  note: {note}")
    for fault in s["faults"]:
        print(f"  FAULT {fault['reason']} at t = {fault['t']:.4f} s (period {fault['period']}): {fault['detail']}")
    if s["safe_state"]:
        print(f"  ended in the safe state ({s['safe_state']}); zero torque, motors disabled")
    if s["clamped"]:
        print(f"  limits changed {s['clamped']} commands")
    late = s["hardware_stats"].get("commands_after_their_period_began", 0)
    if s["repeated_readings"] or late:
        print(
            f"  timing upsets: {s['repeated_readings']} readings seen twice (command held), "
            f"{late} commands reached the drives after their period began"
        )
    if s["diverged"]:
        print(f"  DIVERGED at t = {s['t_diverged']:.3f} s (state left the scenario's bounds)")
    if s["stopped_by"]:
        print(f"  stopped by {s['stopped_by']}")
    if s["error"]:
        print(f"  ERROR: {s['error']}")
    hw = s["hardware_stats"]
    if "bus_load" in hw:
        b, can = hw["bus_load"], hw["can"]
        print(
            f"  CAN: {100 * b['load']:.1f} % of {b['bitrate'] / 1e3:g} kbit/s ({b['frames_per_s']:.0f} frames/s); "
            f"{can['samples']} samples of {can['syncs']} SYNCs, {can['incomplete_windows']} incomplete, "
            f"{can['bad_length_frames']} wrong-length and {can['old_frames']} stale frames dropped"
        )
        if hw.get("invalid_reasons"):
            print(f"  readings flagged invalid: {hw['invalid_reasons']} (last: {hw['last_problem']})")
    if "imu" in hw:
        print(f"  IMU: {hw['imu']['messages']}, {hw['imu']['bad_data']} bad bytes/packets dropped")
    lost = (s.get("telemetry") or {}).get("lost_without_router")
    if lost and lost["disconnects"]:
        print(
            f"  telemetry: the router went {lost['disconnects']} time(s), {lost['seconds']:.2f} s in all: "
            f"{lost['messages']} messages published meanwhile reached nobody"
        )
    for line in recorder_lines(s.get("telemetry")):
        print(f"  {line}")
    lc = s["last_command"]
    print(f"  last command: torque {lc['torque']} N m, enable {lc['enable']}")


def recorder_lines(t: dict | None) -> list[str]:
    """What the recorders acknowledged of a run's telemetry (``telemetry_summary``): a
    line per recorder that answered, or one saying none did."""
    if not t or t.get("error") or not t.get("sent"):
        return []
    sent = sum(t["sent"].values())
    acks = t.get("acknowledged") or []
    lines = [f"recorder {a['recorder']} acknowledged {a['messages']} of {sent} messages" for a in acks]
    if not acks:
        alive = (t.get("recorders") or {}).get("alive") or []
        silent = f"; alive but silent: {', '.join(alive)}" if alive else ""
        lines.append(f"no recorder acknowledged ({sent} messages sent{silent})")
    return lines


def exit_code(result) -> int:
    """``rig control``'s exit status for a run: the signal's, or failed on an error, a
    fault, a divergence or a rejected reading."""

    if result.stopped_by in SIGNAL_EXIT:
        return SIGNAL_EXIT[result.stopped_by]
    return EXIT_FAILED if result.error or result.faults or result.diverged or result.rejected else EXIT_OK


def telemetry_summary(pub) -> dict:
    """A closed publisher's final counts, for the run's summary."""
    return {
        "published": pub.published,
        "dropped": pub.dropped,
        "error": pub.error,
        "publisher_cpu_s": pub.cpu_s,
        #: published while its router was gone (a Zenoh client reconnects by itself)
        "lost_without_router": getattr(pub, "lost_without_router", None),
        "keys": pub.run_key.expr,  #: <ns>/<robot>/<run>/*: where the run published
        "sent": pub.sent,  #: messages published per stream
        #: the recorders alive at the end, all those seen during the run, how many went
        "recorders": pub.recorders,
        #: each recorder that answered at the end: the run's messages it wrote, in all and per stream
        "acknowledged": [
            {"recorder": a["recorder"], "messages": sum(a["streams"].values()), "streams": a["streams"]}
            for a in pub.acks
        ],
    }
