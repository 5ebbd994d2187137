"""``rig emulate SCENARIO``: the scenario's robot as its own process, answering on the
protocols a real robot speaks: CiA 402 wheel drives on CAN, an IMU on MAVLink
(``drivers.sim.bus.emulator``). ``rig control SCENARIO --hardware can+mavlink`` drives it.

By default the CAN bus is served in socketcand's protocol on 127.0.0.1:29536 (channel
can0), which python-can's ``socketcand`` interface reaches; ``--can-interface`` puts the
drives on any python-can bus instead (a real adapter, for a HIL bench with two
machines). The IMU sends to ``--mavlink`` (default udpout:127.0.0.1:14550).

The emulated world is stepped by the controller's SYNC (cyclic synchronous mode), so it
waits, motors off, until a controller starts it; when the SYNCs stop it runs on the
wall clock, and the drives, which watch their master (heartbeat, SYNC), stop on their
own. It keeps running after a controller dies: a new one can connect, and its set-up
resets the drives' faults. SIGINT or SIGTERM end it; so do ``--idle-exit S`` seconds
without a SYNC once it has run, or ``--duration`` seconds of emulated time. It then
prints what it saw: periods, the tracking metrics of the true robot against the
scenario's reference (what ``rig run`` reports in-process), bus and drive counters,
per drive the loss of its master and its reaction (drive and wall time, why, the state
entered, the EMCY), the wheel speeds at the end, and exits 1 if its own code failed,
130 / 143 when a signal stopped it, else 0.
"""

from __future__ import annotations

import signal
import sys
import threading
import time

from drivers.imu_config import RAW_SCALE_PAPER_004, ImuConfig
from drivers.sim.components.imu import ImuParams
from rig import jsonout
from rig.analysis.metrics import TrackingAccumulator
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE, SIGNAL_EXIT

#: ``--imu-message`` -> the MAVLink message
IMU_MESSAGES = {
    "highres": "HIGHRES_IMU",
    "scaled": "SCALED_IMU",
    "scaled2": "SCALED_IMU2",
    "scaled3": "SCALED_IMU3",
    "raw": "RAW_IMU",
}


def imu_source(args) -> ImuConfig:
    """What the emulated IMU sends as, from ``rig emulate``'s options (``ValueError``
    naming the option's field for a bad one)."""
    message = IMU_MESSAGES[args.imu_message]
    raw = RAW_SCALE_PAPER_004 if message == "RAW_IMU" else None
    key = args.imu_signing_key
    return ImuConfig(
        message=message,
        system_id=args.imu_system_id,
        component_id=args.imu_component_id,
        raw_accel_m_s2_per_lsb=raw.accel_m_s2_per_lsb if raw else 0.0,
        raw_gyro_rad_s_per_lsb=raw.gyro_rad_s_per_lsb if raw else 0.0,
        require_signing=bool(key),
        signing_key_hex=key,
    )


def main(args) -> int:
    from drivers.sim.bus.emulator import BusEmulator, BusEmulatorSettings
    from rig.scenario.wmr import load_scenario

    sc = load_scenario(args.scenario, profile=args.profile)
    try:
        source = imu_source(args)
        imu = ImuParams(rate_hz=args.imu_rate, seed=sc.emulator.seed, mount_rpy_deg=tuple(args.imu_mount_rpy))
    except ValueError as exc:
        print(f"rig emulate: the IMU's options: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.rate is not None:
        sc = sc.with_run(rate_hz=args.rate)
    period = 1.0 / sc.run.rate_hz
    if args.can_interface == "socketcand-server":
        from drivers.sim.bus.socketcand import SocketcandServer

        bus = SocketcandServer(args.can_channel, args.can_host, args.can_port)
        where = f"socketcand on {bus.address[0]}:{bus.address[1]} (channel {args.can_channel})"
    else:
        from drivers.can.master import open_bus

        bus = open_bus(
            args.can_interface, args.can_channel, bitrate=args.can_bitrate, host=args.can_host, port=args.can_port
        )
        where = f"{args.can_interface} {args.can_channel}"
    traj = sc.trajectory()
    ref0 = traj.sample(0.0)
    settings = BusEmulatorSettings(
        node_ids=tuple(args.node_ids),
        mavlink=args.mavlink,
        imu_source=source,
        imu=imu,
    )
    metrics = TrackingAccumulator()

    def on_period(t, x, y):  # the true robot against the reference, as rig run does in-process
        ref = traj.sample(t)
        metrics.add(t, ref.x, ref.y, x, y)

    stop = threading.Event()
    why = []

    def on_signal(signum, _frame):
        why.append(signal.Signals(signum).name)
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with BusEmulator(
            bus,
            sc.emulator,
            period=period,
            pose0=(ref0.x, ref0.y, ref0.phi),
            disturbance=sc.disturbance(not args.no_disturbance),
            faults=sc.faults,
            on_period=on_period,
            settings=settings,
            calibration_samples=sc.run.current_calibration_samples,
        ) as emu:
            print(
                f"rig emulate: {sc.name} ({sc.run.profile} profile, {sc.run.rate_hz:g} Hz) ready: drives "
                f"{', '.join(map(str, settings.node_ids))} on {where}; IMU -> {args.mavlink or 'none'}",
                file=sys.stderr,
                flush=True,
            )
            while not stop.wait(0.05):
                if emu.failure is not None:
                    why.append("error")
                    break
                if args.duration and emu.emu.t >= args.duration:
                    why.append("duration")
                    break
                if args.idle_exit and emu.periods and time.monotonic() - emu.last_sync > args.idle_exit:
                    why.append("idle")
                    break
            s = emu.summary()
            with emu.lock:
                s["metrics"] = metrics.result()
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    s.update(
        {
            "scenario": sc.name,
            "profile": sc.run.profile,
            "rate_hz": sc.run.rate_hz,
            "stopped_by": why[0] if why else None,
            "faults": [f.describe() for f in sc.faults],
        }
    )
    if args.json:
        print(jsonout.dumps("emulate", s))
    else:
        m = s["metrics"]
        fmt = {k: "n/a" if m.get(k) is None else f"{m[k]:.4g}" for k in ("mean_abs_mm", "max_mm", "rms_mm")}
        print(f"rig emulate: {s['periods']} periods, {s['plant_t']:.2f} s emulated (stopped by {s['stopped_by']})")
        print(f"  true tracking: mean |e| {fmt['mean_abs_mm']} mm, max {fmt['max_mm']} mm, rms {fmt['rms_mm']} mm")
        print(f"  counts: {s['counts']}")
        for nid, d in s["drives"].items():
            loss = d.pop("loss")
            print(f"  drive {nid}: {d}")
            if loss is not None:
                print(
                    f"    lost its master ({loss['why']}) at {loss['t']:.4f} s drive time, "
                    f"{1e3 * (loss['t'] - loss['last']):.1f} ms after the last; {loss['from']} -> {loss['state']} "
                    f"({loss['reaction']}), EMCY {loss['emcy']}"
                )
        w = s["wheel_speeds_rad_s"]
        print(f"  wheel speeds at the end: {w[0]:.4f}, {w[1]:.4f} rad/s; at rest after a loss: {s['rest']}")
        if s["error"]:
            print(f"  ERROR: {s['error']}")
    if s["error"]:
        return EXIT_FAILED
    return SIGNAL_EXIT.get(s["stopped_by"] or "", EXIT_OK)  # stopped by a signal: 130 / 143
