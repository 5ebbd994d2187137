"""``rig control`` for the pendulum robot (scenario files with ``kind = "pendulum"``,
bundled in ``scenarios/pendulum/``): the same runtime as the WMR's, its clocks, watchdog
and limits (``rig.runtime.loop.ControlLoop``), over the emulated pendulum
(``drivers.virtual.pendulum_backend``) and the pendulum's controllers
(``controller.pendulum.runtime``).

A scenario: ``[run]`` rate_hz, duration_s, controller (LQG, FUZZY, AFC), step_s,
calibration_s (the stationary capture before the run), max_position_error_m;
``[safety]`` any ``SafetyConfig`` field (the IMU checks: imu_stale_s, imu_accel_range,
imu_gyro_range); ``[realtime]``; ``[[fault]]`` (the IMU faults imu_nan, imu_frozen,
imu_saturation, the encoder/current faults, overrun, estop). Errors name the file, the
field and the value.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

from rig.scenario import SCENARIO_DIR, ScenarioError, _dataclass_from, _read_document

PENDULUM_DIR = SCENARIO_DIR / "pendulum"


@dataclass(frozen=True)
class PendulumRun:
    rate_hz: float = 100.0
    duration_s: float = 21.0
    controller: str = "LQG"
    step_s: float = 5.0
    calibration_s: float = 3.0
    max_position_error_m: float = 5.0
    profile: str = "realistic"  #: the emulated pendulum has one fidelity (reported as such)

    def __post_init__(self) -> None:
        from controller.pendulum.schemes import SCHEMES

        if self.controller not in SCHEMES:
            raise ValueError(f"controller {self.controller!r}: expected one of {', '.join(SCHEMES)}")
        for name in ("rate_hz", "duration_s", "step_s", "max_position_error_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} {v!r}: must be a finite number > 0")
        if not (self.calibration_s >= 0):
            raise ValueError(f"calibration_s {self.calibration_s!r}: must be >= 0")


@dataclass(frozen=True)
class PendulumScenario:
    name: str
    source: str
    run: PendulumRun
    safety: object
    realtime: object
    faults: tuple = ()
    backend: str = "pendulum-emulator"
    hardware: dict = field(default_factory=dict)
    document: dict = field(default_factory=dict)  #: the file as loaded (published in the run's config)


def find(path: str) -> Path | None:
    """The pendulum scenario ``path`` names, or None if it is not one."""
    p = Path(path)
    if not p.exists() and not p.suffix and (PENDULUM_DIR / f"{path}.toml").exists():
        p = PENDULUM_DIR / f"{path}.toml"
    if not p.exists():
        return None
    try:
        return p if _read_document(p).get("kind") == "pendulum" else None
    except ScenarioError:
        return None


def load(path: Path) -> PendulumScenario:
    from drivers.virtual import faults
    from rig.runtime.clock import RealtimeSettings
    from rig.runtime.safety import SafetyConfig

    source = str(path)
    doc = _read_document(path)
    for key in doc:
        if key not in ("kind", "name", "description", "run", "safety", "realtime", "fault"):
            raise ScenarioError(f"{source}: field {key!r}: bad value {doc[key]!r}: unknown section for a pendulum "
                                "scenario (known: kind, name, description, run, safety, realtime, fault)")
    from controller.pendulum.schemes import SCHEMES

    run_table = doc.get("run", {})
    scheme = run_table.get("controller", PendulumRun.controller) if isinstance(run_table, dict) else "LQG"
    if scheme not in SCHEMES:
        raise ScenarioError(f"{source}: field 'run.controller': bad value {scheme!r}: expected one of "
                            f"{', '.join(SCHEMES)}")
    try:
        run = _dataclass_from(PendulumRun, doc.get("run", {}), source, "run")
        safety = _dataclass_from(SafetyConfig, doc.get("safety", {}), source, "safety")
        realtime = _dataclass_from(RealtimeSettings, doc.get("realtime", {}), source, "realtime")
        fault_list = faults.from_mappings(doc.get("fault", []), f"{source}: fault")
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return PendulumScenario(str(doc.get("name", path.stem)), source, run, safety, realtime, fault_list,
                            document=doc)


def prepare(sc: PendulumScenario, clock: str, *, controller: str | None = None, duration_s: float | None = None,
            realtime=None):
    """(hardware, ControlLoop) for the scenario; the hardware is open: close it (``with hw``)."""
    from controller.pendulum.runtime import PendulumSteps, RuntimePendulumController
    from controller.pendulum.schemes import PendulumControllerConfig
    from drivers.interface import HardwareContext
    from drivers.virtual.faults import RUNTIME_KINDS
    from drivers.virtual.pendulum import PendulumEmulatorConfig
    from drivers.virtual.pendulum_backend import PendulumHardware, ThreadedPendulumHardware
    from rig.runtime.clock import LockstepClock, RealtimeClock
    from rig.runtime.loop import ControlLoop
    from rig.runtime.safety import Watchdog

    run = sc.run
    period = 1.0 / run.rate_hz
    cfg = PendulumControllerConfig(rate_hz=run.rate_hz)
    ctx = HardwareContext(period=period, emulator=PendulumEmulatorConfig(), faults=sc.faults,
                          calibration_samples=int(round(run.calibration_s * run.rate_hz)),
                          phase=(realtime or sc.realtime).emulator_phase)
    cls = PendulumHardware if clock == "lockstep" else ThreadedPendulumHardware
    hw = cls.open(ctx)
    ctrl = RuntimePendulumController(controller or run.controller, cfg)
    ctrl.calibrate(hw.capture)
    rad_per_count = 2 * math.pi / (cfg.counts_per_motor_rev * cfg.robot.k)
    ticker = LockstepClock(period) if clock == "lockstep" else RealtimeClock(period, realtime or sc.realtime)
    duration = duration_s if duration_s is not None else run.duration_s
    loop = ControlLoop(hw, ctrl, PendulumSteps(run.step_s), clock=ticker,
                       watchdog=Watchdog(sc.safety, period, rad_per_count), n_periods=max(2, int(round(duration / period))),
                       runtime_faults=tuple(f for f in sc.faults if f.kind in RUNTIME_KINDS),
                       max_position_error_m=run.max_position_error_m)
    return hw, loop


def main(args, router, path: Path) -> int:
    from contextlib import ExitStack

    from rig.cli import EXIT_FAILED, EXIT_OK, EXIT_USAGE, telemetry_options
    from rig.control import SIGNAL_EXIT, print_summary, summary, telemetry_summary
    from rig.results import dumps

    sc = load(path)
    if args.hardware not in (None, "emulator") or any(getattr(args, a) is not None for a in (
            "can_interface", "can_channel", "can_host", "can_port", "can_bitrate", "mavlink")):
        print("rig control: the pendulum runs on its emulator only (no bus backend for it yet)", file=sys.stderr)
        return EXIT_USAGE
    if args.rate is not None:
        sc = replace(sc, run=replace(sc.run, rate_hz=args.rate))
    rt = sc.realtime
    overrides = {k: v for k, v in (("cpu", args.cpu), ("fifo_priority", args.fifo),
                                   ("overrun_policy", args.overrun)) if v is not None}
    rt = replace(rt, **overrides)
    name = args.controller_pendulum or sc.run.controller
    pub = None
    with ExitStack() as stack:
        hw, loop = prepare(sc, args.clock, controller=name, duration_s=args.duration, realtime=rt)
        stack.enter_context(hw)
        if args.telemetry:
            from telemetry.publisher import publish_run
            from telemetry.rows import PendulumRows

            pub = publish_run(stack, loop, sc, name, args.clock, layout=PendulumRows(), **telemetry_options(args))
        router.attach(loop)
        print(f"rig control: running {name} on {sc.name} ({args.clock} clock, {sc.run.rate_hz:g} Hz); "
              f"SIGINT/SIGTERM stop, SIGUSR1 e-stop, SIGUSR2 re-arm (pid {os.getpid()})", file=sys.stderr, flush=True)
        result = loop.run()
    s = summary(result, sc, name)
    if pub is not None:
        s["telemetry"] = telemetry_summary(pub)
    d = loop.ctrl.diag
    s["pendulum"] = {"tilt_deg": math.degrees(d.theta3), "accel_tilt_deg": math.degrees(d.accel_tilt),
                     "bias_rad_s": d.bias, "truth_tilt_deg": math.degrees(hw.emulator.truth().theta3)}
    if args.json:
        print(dumps(s))
    else:
        print_summary(s)
    if result.stopped_by in SIGNAL_EXIT:
        return SIGNAL_EXIT[result.stopped_by]
    return EXIT_FAILED if result.error or result.faults or result.diverged or result.rejected else EXIT_OK
