"""The ``rig`` command line (exit codes: ``rig.exits``)."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from rig.exits import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE
from rig.signals import STOP_SIGNALS, install_early


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r}: the duration must be a positive, finite number of seconds")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be at least 1")
    return value


def _intake_args(p: argparse.ArgumentParser) -> None:
    """A live consumer's bounds (``telemetry.intake``): keys kept, and when a silent one
    gives its place."""
    p.add_argument(
        "--max-keys",
        type=_positive_int,
        help="keys kept a sequence state for; a new key beyond them is refused and counted "
        "(default: telemetry.intake.MAX_KEYS, 4096)",
    )
    p.add_argument(
        "--key-idle-s",
        type=_positive_seconds,
        help="once --max-keys are kept, a key silent this long gives its place to a new one "
        "(default: telemetry.intake.KEY_IDLE_S, 60 s)",
    )


def _lazy(target: str):
    """A subcommand's entry point ``module:function``, imported only when it runs (so
    ``rig --help`` and one command do not load every library)."""
    module, name = target.split(":")

    def run(args) -> int:
        import importlib

        return getattr(importlib.import_module(module), name)(args)

    return run


def _positive_hz(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a rate in Hz") from None
    if not (0 < value < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r}: the rate must be a positive, finite number of Hz")
    return value


def _foxglove_schema_args(p: argparse.ArgumentParser) -> None:
    """Foxglove's standard messages beside the rig's streams (``telemetry.standard``):
    whether, and how often and how much (``StandardConfig``'s fields; its defaults)."""
    p.add_argument(
        "--no-foxglove-schemas",
        dest="foxglove_schemas",
        action="store_false",
        help="the rig's own streams only (default: also Foxglove's standard FrameTransform, PoseInFrame, Log and "
        "SceneUpdate on <robot>/tf, pose, log, scene: telemetry.standard)",
    )
    p.add_argument(
        "--foxglove-pose-hz",
        dest="pose_rate_hz",
        type=_positive_hz,
        help="tf and pose messages per second of the run's time (default 20: telemetry.standard.StandardConfig)",
    )
    p.add_argument(
        "--foxglove-path-hz",
        dest="path_rate_hz",
        type=_positive_hz,
        help="path scenes per second of the run's time (default 2)",
    )
    p.add_argument(
        "--foxglove-path-points",
        dest="path_points",
        type=_positive_int,
        help="points per path line at most, then halved (default 500; at least 2)",
    )


def _telemetry_args(p: argparse.ArgumentParser, default: bool = False) -> None:
    if default:
        p.add_argument(
            "--no-telemetry",
            dest="telemetry",
            action="store_false",
            help="do not publish over Zenoh (published by default)",
        )
    else:
        p.add_argument(
            "--telemetry",
            action="store_true",
            help="publish state, loop, events and config over Zenoh on <namespace>/<robot>/<run>/<stream>",
        )
    p.add_argument("--robot", help="the robot's name in the key space (default: the kind's: wmr, pendulum or arm)")
    _namespace_arg(p, "publish in this namespace")
    p.add_argument(
        "--connect",
        metavar="ENDPOINT",
        help="a Zenoh router or peer, e.g. tcp/127.0.0.1:7447 (default: $RIG_CONNECT, else an embedded peer "
        "on loopback)",
    )
    p.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh JSON5 configuration (scouting is turned off)")
    p.add_argument("--listen", metavar="ENDPOINT", help="listen here for other peers (default: the embedded peer)")
    p.add_argument(
        "--telemetry-flush-ms",
        type=_positive_seconds,
        default=5.0,
        metavar="MS",
        help="the publishing process reads the loop's samples and puts them every MS ms (default 5)",
    )
    p.add_argument(
        "--wait-subscribers",
        type=float,
        default=0.0 if default else 1.0,
        metavar="S",
        help=f"wait up to S seconds for a subscriber before the run starts (default {0 if default else 1})",
    )


def _namespace(text: str) -> str:
    from telemetry.session import NamespaceError, check_chunk

    try:
        return check_chunk(text)
    except NamespaceError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _run_id(text: str) -> str:
    from telemetry.session import NamespaceError, check_chunk

    try:
        return check_chunk(text, "run id")
    except NamespaceError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _namespace_arg(p: argparse.ArgumentParser, what: str) -> None:
    default = "" if "default:" in what else " (default: $RIG_NAMESPACE, else rig-<your login name>)"
    p.add_argument("--namespace", type=_namespace, metavar="NS", help=what + default)


def _run_arg(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--run", type=_run_id, metavar="RUN", help=what)


def _session_args(p: argparse.ArgumentParser, namespace: str = "the namespace whose runs to take") -> None:
    _namespace_arg(p, namespace)
    p.add_argument(
        "--connect", metavar="ENDPOINT", help="a Zenoh router or peer (default: $RIG_CONNECT, else the embedded peer)"
    )
    p.add_argument("--listen", metavar="ENDPOINT", help="listen here for other peers")
    p.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh JSON5 configuration (scouting is turned off)")


LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")


def version() -> str:
    """The installed distribution's version (``afc-rig``), or "unknown" outside an install."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("afc-rig")
    except PackageNotFoundError:
        return "unknown"


def _logging_args(p: argparse.ArgumentParser, *, suppress: bool) -> None:
    """``-v``/``-q`` (each repeatable) and ``--log-level`` on ``p``: the diagnostics of
    Python's ``logging`` (the libraries' and the rig's), on stderr. On the subcommands their
    defaults are suppressed, so ``rig -v control ...`` and ``rig control -v ...`` both count."""
    default = {"default": argparse.SUPPRESS} if suppress else {}
    p.add_argument(
        "-v", "--verbose", action="count", help="more diagnostics (repeatable: -vv)", **(default or {"default": 0})
    )
    p.add_argument(
        "-q", "--quiet", action="count", help="fewer diagnostics (repeatable)", **(default or {"default": 0})
    )
    p.add_argument(
        "--log-level",
        type=str.upper,
        choices=LOG_LEVELS,
        help="the diagnostics' level, overriding -v/-q (default WARNING)",
        **(default or {"default": None}),
    )


def log_level(args) -> int:
    """The level ``args`` ask for: ``--log-level``, else WARNING, 10 lower per ``-v`` and
    10 higher per ``-q``, within DEBUG..CRITICAL."""
    if getattr(args, "log_level", None):
        return getattr(logging, args.log_level)
    step = getattr(args, "quiet", 0) - getattr(args, "verbose", 0)
    return min(logging.CRITICAL, max(logging.DEBUG, logging.WARNING + 10 * step))


def build_parser() -> argparse.ArgumentParser:
    controller_help = (
        "override the scenario's controller: one of its kind's (an unknown name is refused with the list), "
        "or for the WMR your own class as module:Class (an importable module or a .py file, then the class; "
        "docs/python-api.md)"
    )

    p = argparse.ArgumentParser(
        prog="rig",
        description="afc-rig: PD-AFC-LS-QC test rig for robot motion control (the WMR, the pendulum, the arm)",
    )
    p.add_argument("--version", action="version", version=f"rig (afc-rig) {version()}")
    _logging_args(p, suppress=False)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser("run", help="run a scenario in lockstep, write results.json and plots")
    r.add_argument("scenario", help="a scenario file, or the name of one in rig/scenarios/")
    r.add_argument("--controller", help=controller_help)
    r.add_argument("--profile", choices=("paper", "realistic"), help="override the fidelity profile")
    r.add_argument("--out", default="out/run", help="output folder (default: out/run)")
    r.add_argument("--duration", type=_positive_seconds, help="override the run's duration, s")
    r.add_argument("--no-disturbance", action="store_true", help="run without the scenario's disturbances")
    r.add_argument("--json", action="store_true", help="print the results as JSON on stdout")
    _telemetry_args(r)
    r.set_defaults(func=_lazy("rig.commands.run:main"))

    rp = sub.add_parser("reproduce", help="reproduce a paper's tables")
    rp.add_argument(
        "paper",
        choices=("wmr", "wmr-thesis", "pendulum", "manipulator"),
        help="wmr: paper 000 Tables 6-7; wmr-thesis: thesis Tables 5.5 and 5.10; pendulum: paper 004 "
        "Tables IV-V (LQG, the cascade fuzzy scheme and the rig's AFC scheme); manipulator: paper 002 Table 1 "
        "(type-1/2/3 fuzzy adaptive control and PD-AFC-LS under measurement noise)",
    )
    rp.add_argument(
        "--seconds",
        type=_positive_seconds,
        metavar="S",
        help="a shorter run (default: the paper's length). wmr: stop each path at S s (default its end, "
        "zigzag 56 s, circle 66 s; at least 14 s, past the zigzag's first corner); wmr-thesis: each run's "
        "length (default 360 s; the ATE windows end by 50 s); pendulum: only the first S / 5 of section "
        "VII's four 5 s steps (S = 5, 10, 15 or 20, the default); manipulator: the run's length (default 20 s)",
    )
    rp.add_argument("--out", default=None, help="output folder (default: out/reproduce-<paper>)")
    rp.add_argument("--json", action="store_true", help="print the results as JSON on stdout")
    rp.add_argument(
        "--no-algebraic",
        dest="algebraic",
        action="store_false",
        help="wmr: skip the idealised AFC solved as an algebraic loop (run by default "
        "beside the sampled AFC, labelled)",
    )
    rp.set_defaults(func=_lazy("rig.commands.reproduce:main"))

    c = sub.add_parser("control", help="run a scenario's controller at a fixed rate, in real time or lockstep")
    c.add_argument("scenario", help="a scenario file, or the name of one in rig/scenarios/")
    c.add_argument("--rate", type=_positive_hz, help="control rate, Hz (default: the scenario's)")
    c.add_argument("--duration", type=_positive_seconds, help="run length, s (default: the scenario's)")
    c.add_argument(
        "--clock",
        choices=("realtime", "lockstep"),
        default="realtime",
        help="realtime: deadlines on the monotonic clock, the emulator in its own thread; "
        "lockstep: the emulator advances one period per tick (default: realtime)",
    )
    c.add_argument(
        "--controller",
        "--scheme",
        dest="controller",
        help=controller_help + " (--scheme: the same)",
    )
    c.add_argument("--profile", choices=("paper", "realistic"), help="override the fidelity profile")
    c.add_argument("--no-disturbance", action="store_true", help="run without the scenario's disturbances")
    c.add_argument("--overrun", choices=("skip", "late"), help="overrun policy (default: the scenario's, skip)")
    c.add_argument("--cpu", type=int, help="pin the process to this CPU")
    c.add_argument("--fifo", type=int, metavar="PRIO", help="SCHED_FIFO priority 1-99, where the OS permits")
    c.add_argument("--mlock", action="store_true", help="lock the process's memory (mlockall)")
    c.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    c.add_argument(
        "--wait-arm",
        action="store_true",
        help="start disarmed (zero torque) until an operator arms the run: 'rig command arm' (with --telemetry), "
        "the web dashboard, or SIGUSR2",
    )
    c.add_argument(
        "--hardware",
        choices=("emulator", "can+mavlink", "emulator+mavlink"),
        help="the backend (default: the scenario's [hardware] backend); can+mavlink: CiA 402 drives "
        "over CAN and an IMU over MAVLink (rig emulate, or a real robot); emulator+mavlink (the "
        "pendulum, real time): the emulated robot with its IMU over MAVLink on 127.0.0.1",
    )
    c.add_argument("--can-interface", help="python-can interface: socketcand (default), socketcan, pcan, slcan, ...")
    c.add_argument("--can-channel", help="CAN channel (default can0)")
    c.add_argument("--can-host", help="socketcand host (default 127.0.0.1)")
    c.add_argument("--can-port", type=int, help="socketcand port (default 29536)")
    c.add_argument("--can-bitrate", type=int, help="bit rate, bit/s (default 1000000)")
    c.add_argument(
        "--mavlink",
        help="the IMU's MAVLink link, e.g. udpin:127.0.0.1:14550 or /dev/ttyUSB0 "
        "('' : no IMU); emulator+mavlink: udpin:127.0.0.1:PORT (default: a free port)",
    )
    _telemetry_args(c)
    c.set_defaults(func=_lazy("rig.commands.control:main"))

    em = sub.add_parser(
        "emulate",
        help="the scenario's robot as its own process: CiA 402 drives on CAN "
        "(socketcand on 127.0.0.1), an IMU on MAVLink",
    )
    em.add_argument("scenario", help="a scenario file, or the name of one in rig/scenarios/")
    em.add_argument(
        "--rate",
        type=_positive_hz,
        help="control rate, Hz (default: the scenario's); the controller's SYNC steps the emulated world at it",
    )
    em.add_argument("--profile", choices=("paper", "realistic"), help="override the fidelity profile")
    em.add_argument("--no-disturbance", action="store_true", help="run without the scenario's disturbances")
    em.add_argument(
        "--can-interface",
        default="socketcand-server",
        help="socketcand-server (default: serve the bus on --can-host:--can-port) or any python-can "
        "interface the drives join",
    )
    em.add_argument("--can-channel", default="can0")
    em.add_argument("--can-host", default="127.0.0.1")
    em.add_argument("--can-port", type=int, default=29536)
    em.add_argument("--can-bitrate", type=int, default=1_000_000)
    em.add_argument("--node-ids", type=int, nargs=2, default=(1, 2), metavar=("RIGHT", "LEFT"))
    em.add_argument("--mavlink", default="udpout:127.0.0.1:14550", help="where the IMU sends ('' : no IMU)")
    em.add_argument(
        "--imu-message",
        choices=("highres", "scaled", "scaled2", "scaled3", "raw"),
        default="highres",
        help="what the IMU sends: HIGHRES_IMU, SCALED_IMU (2, 3: a second, third IMU) or RAW_IMU "
        "(paper 004's digits: 18 mg, 8.75 mdps)",
    )
    em.add_argument("--imu-system-id", type=int, default=1, help="the IMU's MAVLink system id (default 1)")
    em.add_argument("--imu-component-id", type=int, default=200, help="its component id (default 200, MAV_COMP_ID_IMU)")
    em.add_argument("--imu-signing-key", default="", metavar="HEX", help="sign its packets (MAVLink 2) with this key")
    em.add_argument(
        "--imu-mount-rpy",
        type=float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("ROLL", "PITCH", "YAW"),
        help="the emulated IMU turned on the body (degrees, sensor -> body; a [hardware.imu] mount_rpy_deg undoes it)",
    )
    em.add_argument("--imu-rate", type=_positive_hz, default=100.0, help="IMU samples per second (default 100)")
    em.add_argument("--duration", type=_positive_seconds, help="stop after this much emulated time, s")
    em.add_argument(
        "--idle-exit",
        type=_positive_seconds,
        metavar="S",
        help="stop S seconds after the last SYNC, once a controller has run it",
    )
    em.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    em.set_defaults(func=_lazy("rig.commands.emulate:main"))

    cal = sub.add_parser(
        "calibrate",
        help="tilt: the pendulum's Kalman tilt covariances (Eq. 13) from a "
        "stationary capture, as a scenario's [tilt] section",
    )
    cal.add_argument("what", choices=("tilt",))
    cal.add_argument(
        "scenario",
        nargs="?",
        default="pendulum-steps",
        help="the pendulum scenario whose emulated robot is captured (default pendulum-steps)",
    )
    cal.add_argument(
        "--seconds", type=_positive_seconds, default=10.0, help="capture length, s (at least 3; default 10)"
    )
    cal.add_argument(
        "--mavlink",
        help="capture an IMU on MAVLink (udpin:127.0.0.1:14550, /dev/ttyUSB0) instead of the emulated pendulum",
    )
    cal.add_argument(
        "--accel-digit",
        type=float,
        default=0.0,
        help="--mavlink: the accelerometer's resolution, m/s^2 a digit (0: not quantised)",
    )
    cal.add_argument(
        "--gyro-digit",
        type=float,
        default=0.0,
        help="--mavlink: the gyro's resolution, rad/s a digit (0: not quantised)",
    )
    cal.add_argument("--seed", type=int, help="the emulated pendulum's noise seed (default: the scenario's)")
    cal.add_argument(
        "--rocked-seconds",
        type=float,
        default=0.0,
        help="a second capture this long with the robot rocked about its axle, forward first: the IMU's "
        "mounting, printed as [hardware.imu] (the emulated robot is rocked; --mavlink: a prompt on stderr)",
    )
    cal.add_argument("--rock-deg", type=float, default=15.0, help="the emulated rocking's amplitude, deg (default 15)")
    cal.add_argument("--rock-hz", type=float, default=0.5, help="the emulated rocking's frequency, Hz (default 0.5)")
    cal.add_argument("--json", action="store_true", help="print the estimate as JSON")
    cal.set_defaults(func=_lazy("rig.commands.calibrate:main"))

    rc = sub.add_parser(
        "record", help="record the rig's telemetry to MCAP (its own process); 'record recover FILE' repairs a cut file"
    )
    rc.add_argument("action", nargs="?", choices=("recover",), help="recover: repair a truncated recording")
    rc.add_argument("file", nargs="?", help="recover: the file")
    rc.add_argument(
        "--key", help="record this key expression instead (default: every run in the namespace, or --run's)"
    )
    _run_arg(rc, "record only this run (default: every run in the namespace)")
    rc.add_argument("--out", default="out/recordings", help="folder (default out/recordings)")
    rc.add_argument("--rotate-mb", type=float, default=0.0, help="start a new file after this many MB (0: never)")
    rc.add_argument("--rotate-s", type=float, default=0.0, help="start a new file after this many s (0: never)")
    rc.add_argument(
        "--flush-ms",
        type=float,
        default=100.0,
        help="close the chunk and fsync at least this often (the most a crash loses)",
    )
    rc.add_argument("--duration", type=_positive_seconds, help="stop after this long (default: until a signal)")
    _foxglove_schema_args(rc)
    _intake_args(rc)
    _session_args(rc)
    rc.set_defaults(func=_lazy("rig.commands.record:main"))

    cm = sub.add_parser(
        "command", help="an operator's command to a running robot over Zenoh: estop, rearm, arm, stop, heartbeat"
    )
    cm.add_argument("order", metavar="command", choices=("estop", "rearm", "arm", "stop", "heartbeat"))
    cm.add_argument("--robot", required=True, help="the robot's name in the key space (wmr, pendulum, arm or its own)")
    cm.add_argument("--reason", default="", help="why, said in the run's event (the e-stop, the stop)")
    cm.add_argument("--timeout", type=_positive_seconds, default=2.0, help="wait this long for the reply (default 2)")
    cm.add_argument(
        "--every", type=_positive_seconds, metavar="S", help="heartbeat: keep sending every S s (the dead man)"
    )
    cm.add_argument("--duration", type=_positive_seconds, help="heartbeat --every: stop after this long")
    cm.add_argument("--json", action="store_true", help="print the replies as JSON")
    _session_args(cm, "the robot's namespace")
    cm.set_defaults(func=_lazy("rig.commands.command:main"))

    ro = sub.add_parser("router", help="a Zenoh router on loopback for multi-process runs")
    ro.add_argument(
        "--listen", help="endpoint (default tcp/127.0.0.1:7447, or $RIG_ZENOH_ENDPOINT; replaces --config's)"
    )
    ro.add_argument(
        "--config",
        metavar="FILE",
        help="a Zenoh JSON5 router configuration, ${VAR} expanded from the environment, e.g. "
        "docker/zenoh/router.json5 (users and access control; docs/deployment.md)",
    )
    ro.set_defaults(func=_lazy("rig.commands.record:router"))

    hc = sub.add_parser("health", help="a service's healthcheck: a port, a URL, a Zenoh token or queryable answers")
    hc.add_argument("--tcp", action="append", metavar="HOST:PORT", help="something accepts a TCP connection there")
    hc.add_argument("--http", action="append", metavar="URL", help="the URL answers below status 400")
    hc.add_argument("--liveliness", action="append", metavar="KEYEXPR", help="a Zenoh liveliness token is alive on it")
    hc.add_argument("--query", action="append", metavar="SELECTOR", help="a Zenoh query on it is answered")
    hc.add_argument("--timeout", type=_positive_seconds, default=2.0, help="seconds per check (default 2)")
    _session_args(hc)
    hc.set_defaults(func=_lazy("rig.commands.health:main"))

    rr = sub.add_parser("report", help="a run's metrics and plots from a recording (the WMR, the pendulum, the arm)")
    rr.add_argument("file", help="an MCAP recording (rig record)")
    rr.add_argument("--robot", help="the robot, if several publish in the recording")
    _run_arg(rr, "the run, if the recording holds several (whatever their namespace)")
    rr.add_argument("--out", default="out/report", help="output folder (default out/report)")
    rr.add_argument("--json", action="store_true")
    rr.set_defaults(func=_lazy("rig.commands.report:report"))

    ex = sub.add_parser("export", help="a recording's run in another format: a ROS 2 bag")
    ex_sub = ex.add_subparsers(dest="export_format", required=True, metavar="FORMAT")
    e2 = ex_sub.add_parser(
        "ros2",
        help="a rosbag2 bag (MCAP storage, CDR, standard message types: nav_msgs/Odometry, sensor_msgs/JointState "
        "and Imu, rcl_interfaces/Log on /rosout, diagnostic_msgs/DiagnosticArray on /diagnostics; docs/ros2.md)",
    )
    e2.add_argument("file", help="an MCAP recording (rig record)")
    e2.add_argument(
        "-o", "--out", metavar="DIR", help="the bag's directory (default: the recording's name without .mcap, -ros2)"
    )
    e2.add_argument("--robot", help="the robot, if several publish in the recording")
    _run_arg(e2, "the run, if the recording holds several (whatever their namespace)")
    e2.add_argument("--force", action="store_true", help="replace the bag at --out if there is one")
    e2.add_argument("--json", action="store_true", help="print what was written as JSON on stdout")
    _logging_args(e2, suppress=True)
    e2.set_defaults(func=_lazy("rig.commands.export:ros2"))

    ry = sub.add_parser("replay", help="republish a recording on its keys with its original timing")
    ry.add_argument("file", help="an MCAP recording")
    ry.add_argument("--speed", type=float, default=1.0, help="time scale (default 1: the original timing)")
    ry.add_argument("--max", action="store_true", help="as fast as possible")
    ry.add_argument(
        "--max-gap-s",
        type=_positive_seconds,
        default=1.0,
        help="a silence longer than this (between runs recorded hours apart) is cut to it (default 1 s)",
    )
    ry.add_argument("--loop", action="store_true", help="start again at the end, until a signal")
    ry.add_argument("--key", help="only the keys matching this expression (the recorded keys)")
    _session_args(
        ry,
        "republish in this namespace (default: the recording's own; for a recording made before namespaces, "
        "$RIG_NAMESPACE or the default)",
    )
    ry.set_defaults(func=_lazy("rig.commands.report:replay"))

    db = sub.add_parser("dashboard", help="the live web dashboard (a Zenoh subscriber; open it in a browser)")
    _session_args(db)
    _run_arg(db, "show this run (default: follow the newest run of each robot in the namespace, and say so)")
    db.add_argument("--robot", help="the robot to show first (default: the first that publishes)")
    db.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to serve on (default 127.0.0.1); any other requires a login (--token-file or "
        "$RIG_DASHBOARD_TOKEN)",
    )
    db.add_argument("--port", type=int, default=8050, help="port (default 8050)")
    db.add_argument(
        "--token-file",
        metavar="FILE",
        help="the login's token (default $RIG_DASHBOARD_TOKEN; required beyond 127.0.0.1; given, always asked)",
    )
    db.add_argument(
        "--view-only",
        action="store_true",
        help="no operator panel: no e-stop, re-arm or arm buttons, and the pages send no heartbeat",
    )
    db.add_argument(
        "--heartbeat-ms",
        type=_positive_int,
        default=250,
        help="an open page's heartbeat interval, ms (the dead man, [safety] operator_timeout_ms; default 250)",
    )
    db.add_argument(
        "--command-timeout-s",
        type=_positive_seconds,
        default=2.0,
        help="how long a command waits for the robot's reply (default 2)",
    )
    db.add_argument("--refresh-ms", type=int, default=100, help="page refresh interval (default 100)")
    db.add_argument(
        "--display-hz",
        type=float,
        default=100.0,
        help="state samples kept per second for the plots, decimated on the server (default 100)",
    )
    db.add_argument("--window-s", type=float, default=30.0, help="seconds of history kept (default 30)")
    db.add_argument(
        "--stale-after-s",
        type=float,
        default=1.0,
        help="say the data stopped after this long without a message (default 1)",
    )
    db.add_argument(
        "--max-robots",
        type=_positive_int,
        help="robots followed at once; a new one beyond them is refused and counted, unless one has been "
        "silent --key-idle-s (default 16: dashboards.hub.MAX_ROBOTS)",
    )
    _intake_args(db)
    db.set_defaults(func=_lazy("rig.commands.dashboard:main"))

    fx = sub.add_parser("foxglove", help="bridge the rig's Zenoh streams to Foxglove's WebSocket protocol")
    _session_args(fx)
    _run_arg(fx, "bridge this run (default: follow the newest run of each robot in the namespace)")
    fx.add_argument("--key", help="subscribe to this key expression instead (default: the namespace's runs)")
    fx.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    fx.add_argument("--port", type=int, default=8765, help="port (default 8765, Foxglove's)")
    fx.add_argument(
        "--max-channels",
        type=_positive_int,
        help="Foxglove channels opened at most (a robot's run and one a stream); a key that would need one "
        "more is refused and counted (default 256: dashboards.foxglove.bridge.MAX_CHANNELS)",
    )
    fx.add_argument(
        "--operator",
        action="store_true",
        help="forward operator commands Foxglove clients publish on <robot>/command (estop, rearm, arm, stop, "
        "heartbeat) as this process's identity: the Zenoh user in $RIG_ZENOH_USER (with --zenoh-config), else "
        "login@host; replies on <robot>/command_reply (default: no client publish, commands refused)",
    )
    fx.add_argument(
        "--command-timeout",
        dest="command_timeout_s",
        type=_positive_seconds,
        metavar="S",
        help="--operator: how long a forwarded command waits for the robot's reply (default 2 s: "
        "dashboards.foxglove.operator.COMMAND_TIMEOUT_S)",
    )
    _foxglove_schema_args(fx)
    _intake_args(fx)
    fx.set_defaults(func=_lazy("rig.commands.foxglove:main"))

    k = sub.add_parser("check", help="run scenarios in lockstep and judge their [[acceptance]] criteria")
    k.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario files or names")
    k.add_argument("--junit", metavar="FILE", help="write the verdicts as JUnit XML")
    k.set_defaults(func=_lazy("rig.commands.check:main"))

    cp = sub.add_parser(
        "campaign", help="inject each fault of a campaign file once and judge its outcome (issue 18's fault campaign)"
    )
    cp.add_argument("file", nargs="?", help="the campaign file (default rig/campaign/campaign.toml)")
    cp.add_argument("--only", nargs="+", metavar="ID", help="run only these entries")
    cp.add_argument(
        "--tier",
        choices=("lockstep", "process", "all"),
        default="all",
        help="lockstep: the entries injected through a scenario's faults (in this process); process: the "
        "entries that act on processes (kill -9, signals, the router, the recorder); all (default)",
    )
    cp.add_argument("--table", metavar="FILE", help="write the markdown table there (docs/fault-campaign.md)")
    cp.add_argument("--json", action="store_true", help="print the outcomes as JSON")
    cp.set_defaults(func=_lazy("rig.commands.campaign:main"))

    scn = sub.add_parser("scenario", help="scenario files: their JSON Schema, for editors")
    scn_sub = scn.add_subparsers(dest="scenario_command", required=True, metavar="COMMAND")
    sch = scn_sub.add_parser("schema", help="print (or write) the JSON Schema of a kind's scenario files")
    sch.add_argument("--kind", choices=("wmr", "pendulum", "arm"), default="wmr", help="the robot (default: wmr)")
    sch.add_argument("-o", "--out", metavar="FILE", help="write it to FILE (default: standard output)")
    sch.set_defaults(func=_lazy("rig.commands.scenario:schema"))

    d = sub.add_parser("demo", help="short realistic zigzag: PD-AFC-LS-QC against PD")
    d.add_argument("--out", default="out/demo", help="output folder (default: out/demo)")
    d.add_argument("--json", action="store_true")
    d.add_argument(
        "--duration",
        type=_positive_seconds,
        metavar="S",
        help="simulated seconds of each run (default: the scenario's, 32 s; the payload step is at 12 s)",
    )
    _telemetry_args(d, default=True)
    d.set_defaults(func=_lazy("rig.commands.demo:main"))

    b = sub.add_parser("bench", help="controller step, inference and lockstep speed")
    b.add_argument("--json", action="store_true")
    b.add_argument("--quick", action="store_true", help="fewer repetitions (--realtime: 10 s runs)")
    b.add_argument(
        "--realtime",
        action="store_true",
        help="the real-time loop's lateness and compute against a bare loop (several minutes)",
    )
    b.add_argument("--duration", type=_positive_seconds, default=60.0, help="--realtime: seconds per run (default 60)")
    b.add_argument("--long", action="store_true", help="--realtime: add a 10 minute run for resident memory")
    b.add_argument(
        "--telemetry",
        action="store_true",
        help="publisher, recorder and raw Zenoh put rates, latency, the loop with and without telemetry",
    )
    b.add_argument(
        "--telemetry-security",
        action="store_true",
        help="telemetry through a router: plain, with users and access control, over TLS and mutual TLS "
        "(the shipped docker/zenoh configurations), puts/s as a ratio to plain",
    )
    b.add_argument(
        "--dashboard",
        action="store_true",
        help="the loop with and without the web dashboard and the Foxglove bridge watching; their CPU",
    )
    b.add_argument(
        "--estop-click",
        action="store_true",
        help="a click on the web dashboard's E-STOP (headless Chromium) to the zero-torque write: p50/p99 over "
        "--clicks on a real-time robot-circle run",
    )
    b.add_argument(
        "--clicks",
        type=_positive_int,
        default=20,
        help="--estop-click: clicks timed (default 20, at least 20: the p99 of fewer says little)",
    )
    b.add_argument(
        "--hil",
        action="store_true",
        help="the bench HIL (rig emulate + rig control over CAN and MAVLink) at 250 Hz-2 kHz beside "
        "the in-process run: highest rate sustained, round trip, bus load",
    )
    b.add_argument(
        "--failsafe",
        action="store_true",
        help="the bench HIL's controller killed with SIGKILL, --trials times: how long until both drives stop "
        "on their own (wall and drive time, p50 / max, against the bound)",
    )
    b.add_argument(
        "--estop",
        action="store_true",
        help="an operator's e-stop over Zenoh at 1 kHz, --trials times (at least 20): from the command's query "
        "to the zero-torque write, p50 / p99 in ms and periods, against a bare query of the same run",
    )
    b.add_argument("--trials", type=int, default=20, help="--failsafe, --estop: trials (default 20)")
    b.add_argument(
        "--heartbeat-only",
        action="store_true",
        help="--failsafe: the drives watch only the heartbeat (sync_loss_periods = 0)",
    )
    b.add_argument("--out", help="--realtime: JSON file, written after every step (default out/bench-realtime.json)")
    b.set_defaults(func=_lazy("rig.commands.bench:main"))
    for command in sub.choices.values():
        _logging_args(command, suppress=True)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=log_level(args), format="rig %(name)s: %(levelname)s: %(message)s", stream=sys.stderr)
    logging.getLogger().setLevel(log_level(args))  # a second main() in one process (tests) sets it too
    before = {s: signal.getsignal(s) for s in STOP_SIGNALS}  # given back at the end (main in-process)
    if args.command == "control":  # a stop while its modules load is the run's (rig.signals)
        install_early()
    from rig.scenario.wmr import ScenarioError
    from telemetry.session import NamespaceError, SessionError

    try:
        return args.func(args)
    except (ScenarioError, NamespaceError) as exc:  # NamespaceError: a bad $RIG_NAMESPACE
        print(f"rig: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SessionError as exc:  # no router where --connect points, an endpoint in use
        print(f"rig {args.command}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("rig: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if threading.current_thread() is threading.main_thread():  # only there can they be set
            for s, handler in before.items():
                if handler is not None and signal.getsignal(s) is not handler:  # None: not set from Python
                    signal.signal(s, handler)


if __name__ == "__main__":
    sys.exit(main())
