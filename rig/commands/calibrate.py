"""``rig calibrate tilt``: the Kalman tilt's covariances (paper 004, Eq. 13) and initial
state from a stationary capture, printed as the ``[tilt]`` section of a pendulum
scenario (``controller.pendulum.tilt.TiltConfig``).

Hold the robot still, motors off, and capture its IMU for ``--seconds`` (at least 3); a
capture that is not stationary (the accelerometer's tilt moves, the gyro does not
average near zero) or whose pitch-rate axis is constant while the others move is
refused, saying which (``tilt.stationary_problem``):
from a pendulum scenario's emulated robot (its ``[emulator]``; the bundled pendulum-steps
by default), or from an IMU on MAVLink
(``--mavlink udpin:127.0.0.1:14550``, ``/dev/ttyUSB0``: a real robot's, or
``rig emulate``'s). ``tilt.estimate_covariances`` does the estimate: R is the
accelerometer angle's variance at rest, Q the gyro's white noise integrated over a
step and its drift (the one-second means' random walk).

R from a capture is the sensor's noise at rest. In motion the accelerometer angle's
error is the robot's own acceleration, far larger, so a filter with the capture's R
follows the accelerometer through every speed step; the bundled default R, (5 deg)^2,
is that judgement (docs/reproduction-pendulum.md). The command prints both.

The IMU's mounting (``controller.pendulum.mounting``): gravity in the stationary capture
gives it but for a turn about the body's axis (printed as a comment); ``--rocked-seconds
N`` takes a second capture with the robot rocked about its axle, forward first (the
emulated robot: ``--rock-deg`` at ``--rock-hz``, a sinusoid; an IMU on MAVLink: a prompt
on stderr, then N s of its samples), whose gyro axis gives the rest, printed as the
``[hardware.imu]`` section (``mount_rpy_deg``: R = Rz(yaw) Ry(pitch) Rx(roll), sensor to
the filter's frame). A capture that does not rock, rocks about two axes, or whose
accelerometer does not follow its gyro is refused, saying which.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from drivers.imu_mount import NO_MOUNT, ImuMount
from drivers.sim.components.imu import G
from drivers.sim.pendulum.plant import VirtualPendulum
from rig import jsonout
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from rig.jobs import Stopped, stopping
from rig.progress import Progress
from rig.scenario.schema import ScenarioError


def capture_emulated(
    seconds: float, cfg, rocked_seconds: float = 0.0, rock_deg: float = 15.0, rock_hz: float = 0.5
) -> tuple[list, float, dict, list | None]:
    """(samples, rate, the digits, the rocked samples or None) of the emulated pendulum
    (``PendulumEmulatorConfig``) held at rest, then (``rocked_seconds``) rocked about its
    axle by ``rock_deg`` at ``rock_hz``."""

    emu = VirtualPendulum(cfg)
    rate = cfg.imu.rate_hz
    samples = emu.capture_at_rest(int(round(seconds * rate)), 1.0 / rate)
    rocked = None
    if rocked_seconds > 0:
        rocked = emu.capture_rocked(int(round(rocked_seconds * rate)), 1.0 / rate, math.radians(rock_deg), rock_hz)
    digits = {"accel_digit_rad": cfg.imu.accel_resolution / G, "gyro_digit": cfg.imu.gyro_resolution}
    return samples, rate, digits, rocked


def capture_mavlink(
    device: str, seconds: float, *, start_timeout_s: float = 5.0, source=None, what: str = "capture"
) -> tuple[list, float]:
    """(samples, rate) of an IMU on MAVLink over ``seconds`` of its own time stamps; the
    rate from those stamps. ``source``: the ``ImuConfig`` whose one source is read (the
    scenario's ``[hardware.imu]``; None: the default, HIGHRES_IMU from system 1). The
    seconds captured are a progress on stderr (``rig.progress``, ``what`` naming it)."""
    from drivers.mavlink.link import ImuLink

    samples: list = []
    with ImuLink(device, source=source) as link:
        first = link.wait_first(start_timeout_s)
        samples.append(first)
        end = time.monotonic() + seconds + start_timeout_s
        with Progress(seconds, f"rig calibrate tilt: {what}", unit="s") as progress:
            while samples[-1].t - first.t < seconds and time.monotonic() < end:
                link.poll(time.monotonic(), samples)
                progress.advance_to(samples[-1].t - first.t)
                time.sleep(0.002)
    samples = [s for s in samples if s.t - first.t < seconds]
    span = samples[-1].t - samples[0].t
    if len(samples) < 2 or span <= 0:
        raise ValueError(f"IMU on {device}: {len(samples)} samples, no time span to measure a rate from")
    return samples, (len(samples) - 1) / span


def mounting(samples, rocked=None) -> dict:
    """The IMU's mounting from the stationary capture and, if given, the rocked one."""
    from controller.pendulum.mounting import estimate_mount, vectors

    _, gyro, accel = vectors(samples)
    est = estimate_mount(accel, vectors(rocked) if rocked else None, gyro_bias=gyro.mean(axis=0))
    return {
        "mount_rpy_deg": est.rpy_deg,
        "determined": est.determined,
        "gravity_sensor": list(est.gravity_sensor),
        "axle_sensor": list(est.axle_sensor) if est.axle_sensor else None,
        "follow": est.follow,
        "rocking_rad_s": est.rocking_rad_s,
        "rocked_seconds": (rocked[-1].t - rocked[0].t) if rocked else 0.0,
    }


def estimate(samples, rate_hz: float, rocked=None, mount=NO_MOUNT, **digits) -> dict:
    """The tilt's covariances and initial state, and the IMU's mounting. The samples are
    the sensor's own; the tilt is estimated on them turned into the robot's frame, by the
    mounting measured here where the rocked capture determines it, else by ``mount`` (the
    scenario's ``[hardware.imu]``, as the driver will turn them)."""
    from controller.pendulum.tilt import (
        TiltConfig,
        capture_signals,
        estimate_covariances,
        initial_state,
        stationary_problem,
    )

    measured = mounting(samples, rocked)
    if measured["determined"]:
        mount = ImuMount(tuple(measured["mount_rpy_deg"]))
    samples = [mount.apply(s) for s in samples]
    if (why := stationary_problem(samples, rate_hz)) is not None:
        raise ValueError(f"refused: {why}")
    gyro, acc = capture_signals(samples)
    cfg = estimate_covariances(gyro, acc, rate_hz, **digits)
    theta0, bias0 = initial_state(gyro, acc)
    default = TiltConfig()
    return {
        "samples": len(samples),
        "rate_hz": rate_hz,
        "seconds": len(samples) / rate_hz,
        "tilt": {"rate_hz": cfg.rate_hz, "q_angle": cfg.q_angle, "q_bias": cfg.q_bias, "r_angle": cfg.r_angle},
        "initial": {"theta3_rad": theta0, "gyro_bias_rad_s": bias0},
        "noise": {
            "accel_angle_sd_deg": math.degrees(math.sqrt(cfg.r_angle)),
            "gyro_sd_rad_s": math.sqrt(cfg.q_angle) * rate_hz,
        },
        "default": {"q_angle": default.q_angle, "q_bias": default.q_bias, "r_angle": default.r_angle},
        "mount": measured,
        "applied_mount_rpy_deg": list(mount.rpy_deg) if not mount.axes else None,
        "applied_mount_axes": list(mount.axes) or None,
    }


def section(result: dict, source: str) -> str:
    """The ``[tilt]`` section of a scenario, with what it came from as comments."""
    t, i, n = result["tilt"], result["initial"], result["noise"]
    return "\n".join(
        [
            f"# rig calibrate tilt: {result['seconds']:.1f} s at rest from {source} "
            f"({result['samples']} samples at {result['rate_hz']:.2f} Hz)",
            f"# at rest: tilt {math.degrees(i['theta3_rad']):.3f} deg, gyro bias {i['gyro_bias_rad_s']:.5f} rad/s; "
            f"accelerometer angle noise {n['accel_angle_sd_deg']:.3f} deg, gyro noise {n['gyro_sd_rad_s']:.5f} rad/s",
            f"# the bundled default r_angle is {result['default']['r_angle']:.4g} ((5 deg)^2): in motion the "
            "accelerometer's error is the robot's acceleration, not this noise",
            "[tilt]",
            f"rate_hz = {t['rate_hz']!r}",
            f"q_angle = {t['q_angle']!r}",
            f"q_bias = {t['q_bias']!r}",
            f"r_angle = {t['r_angle']!r}",
            *_mount_lines(result["mount"]),
            "",
        ]
    )


def _mount_lines(m: dict) -> list:
    rpy = "[" + ", ".join(f"{v:.3f}" for v in m["mount_rpy_deg"]) + "]"
    if not m["determined"]:
        return [
            f"# the IMU's mounting from gravity alone: mount_rpy_deg = {rpy} (its turn about the body's "
            "x axis not measured: --rocked-seconds rocks the robot about its axle for it)"
        ]
    return [
        "",
        f"# the IMU's mounting: gravity at rest, the axle from {m['rocked_seconds']:.1f} s rocked (its rate "
        f"{m['rocking_rad_s']:.2f} rad/s RMS, the accelerometer's tilt following the gyro's by {m['follow']:.3f})",
        "[hardware.imu]",
        f"mount_rpy_deg = {rpy}",
    ]


ROCK_PROMPT_S = 3.0  #: --mavlink --rocked-seconds: the time between the prompt and the second capture


def stationary(samples, rate_hz: float) -> str | None:
    from controller.pendulum.tilt import stationary_problem

    return stationary_problem(samples, rate_hz)


def main(args) -> int:
    """SIGINT or SIGTERM during a capture stops it at once (``rig.jobs``): nothing is
    printed but the stop, exit 130 or 143."""
    try:
        with stopping():
            return _calibrate(args)
    except Stopped as stop:
        print(f"rig calibrate tilt: stopped by {stop.signal}; nothing estimated", file=sys.stderr)
        return stop.exit


def _calibrate(args) -> int:
    try:
        from dataclasses import replace

        from rig.robots.pendulum.robot import find, load

        rocked_s = args.rocked_seconds
        path = find(args.scenario) or (Path(args.scenario) if Path(args.scenario).is_file() else None)
        if path is None:  # a file that is there is loaded, so its own error names the field
            raise ScenarioError(f'{args.scenario}: not a pendulum scenario (kind = "pendulum")')
        sc = load(path)
        imu = sc.sections["hardware"].imu  # [hardware.imu]: the source read, the mount applied
        if args.mavlink:
            samples, rate = capture_mavlink(args.mavlink, args.seconds, source=imu)
            digits = {"accel_digit_rad": args.accel_digit / G, "gyro_digit": args.gyro_digit}
            source = f"the IMU on {args.mavlink}"
            rocked = None
            if rocked_s > 0:
                if (why := stationary([imu.mount.apply(x) for x in samples], rate)) is not None:  # before the rocking
                    raise ValueError(f"refused: {why}")
                print(
                    f"rig calibrate tilt: now rock the robot about its axle, forward first, wheels still, "
                    f"for {rocked_s:g} s (starting in {ROCK_PROMPT_S:g} s)",
                    file=sys.stderr,
                    flush=True,
                )
                time.sleep(ROCK_PROMPT_S)
                rocked, _ = capture_mavlink(args.mavlink, rocked_s, source=imu, what="rocked capture")
        else:
            cfg = sc.sections["emulator"]
            cfg = cfg if args.seed is None else replace(cfg, seed=args.seed)
            samples, rate, digits, rocked = capture_emulated(args.seconds, cfg, rocked_s, args.rock_deg, args.rock_hz)
            source = f"the emulated pendulum of {sc.name}"
        result = estimate(samples, rate, rocked, imu.mount, **digits)
    except ScenarioError as exc:  # a scenario that is not there, not a pendulum's or malformed: bad usage
        print(f"rig calibrate tilt: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (TimeoutError, ValueError, OSError) as exc:
        print(f"rig calibrate tilt: {exc}", file=sys.stderr)
        return EXIT_FAILED
    if args.json:
        print(jsonout.dumps("calibrate-tilt", {**result, "source": source}))
    else:
        print(section(result, source), end="")
    return EXIT_OK
