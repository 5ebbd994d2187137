"""The differential-drive robot (WMR) as a kind (``WMR``): from its scenario to a ready
control loop (hardware, controller, clock, watchdog, its tracking), and ``rig
control``'s options for it.

``prepared(scenario, clock=...)`` is a context manager: inside it the hardware is open
and the loop ready to ``run()``; leaving it, by any path, closes the hardware, which
writes zero torque with the motors disabled.
"""

from __future__ import annotations

from contextlib import contextmanager

from controller.wmr.schemes import INTERFACES, SCHEME_NAMES
from drivers import backend_class
from drivers.interface import HardwareContext, Limits
from drivers.timebase import MONOTONIC, TimeSource
from rig.analysis.tracking import PlanarTracking
from rig.robots.kind import BUS_OPTIONS, Kind, UsageError
from rig.robots.wmr import ros2
from rig.robots.wmr.telemetry import WmrRows
from rig.robots.wmr.view import VIEW
from rig.runtime.clock import RealtimeSettings, make_clock
from rig.runtime.loop import make_loop
from rig.runtime.plugins import check_controller, make_controller
from rig.runtime.safety import EStop, Watchdog
from rig.scenario.wmr import SCENARIO_DIR, RunSettings, Scenario, WmrScenario, load_scenario


def limits_of(scenario: Scenario) -> Limits:
    s = scenario.safety
    return Limits(
        torque_nm=s.torque_limit_nm,
        torque_rate_nm_per_s=s.torque_rate_limit_nm_per_s,
        current_a=s.current_limit_a,
        current_rate_a_per_s=s.current_rate_limit_a_per_s,
        torque_constant=scenario.controller.torque_constant,
    )


def open_hardware(
    scenario: Scenario,
    clock: str,
    pose0,
    *,
    disturbance: bool = True,
    realtime: RealtimeSettings | None = None,
    time_source: TimeSource = MONOTONIC,
):
    """The scenario's backend for this clock: the emulator is stepped by the lockstep
    clock and runs in its own thread on the real-time one."""
    name = scenario.backend
    if name == "emulator" and clock == "realtime":
        name = "emulator-threaded"
    cls = backend_class(name)
    if clock == "lockstep" and not cls.lockstep:
        raise ValueError(f"hardware backend {name!r} runs on its own time: use the real-time clock")
    ctx = HardwareContext(
        period=1.0 / scenario.run.rate_hz,
        limits=limits_of(scenario),
        settings=scenario.hardware,
        emulator=scenario.emulator,
        pose0=pose0,
        disturbance=scenario.disturbance(disturbance),
        faults=scenario.faults,
        calibration_samples=scenario.run.current_calibration_samples,
        phase=(realtime or scenario.realtime).emulator_phase,
        time_source=time_source,
    )
    return cls.open(ctx)


def prepare(
    scenario: Scenario,
    clock: str = "lockstep",
    *,
    controller: str | type | None = None,
    disturbance: bool = True,
    duration_s: float | None = None,
    realtime: RealtimeSettings | None = None,
    sinks=(),
    estop: EStop | None = None,
    ate_window=None,
    time_source: TimeSource = MONOTONIC,
):
    """(hardware, ControlLoop) for the scenario, the hardware open: close it (``with
    hw``). ``controller``: a scheme's name, ``module:Class`` or a class of your own
    (``rig.runtime.plugins``; default: the scenario's). ``time_source``: the real-time
    clock's and the threaded emulator's time (virtual time,
    ``drivers.timebase.ManualTime``, runs the real-time path deterministically)."""
    run = scenario.run
    period = 1.0 / run.rate_hz
    traj = scenario.trajectory()
    ref0 = traj.sample(0.0)
    pose0 = (ref0.x, ref0.y, ref0.phi)
    rt = realtime or scenario.realtime
    ticker = make_clock(clock, period, rt, time_source)
    ctrl = make_controller(controller or run.controller, scenario.controller, pose0)
    watchdog = Watchdog(scenario.safety, period, scenario.controller.rad_per_count, estop)
    duration = duration_s if duration_s is not None else run.duration_s
    tracking = PlanarTracking(run.max_position_error_m, run.max_wheel_speed_rad_s, window=ate_window)
    hw = open_hardware(scenario, clock, pose0, disturbance=disturbance, realtime=rt, time_source=time_source)
    loop = make_loop(
        hw,
        ctrl,
        traj,
        clock=ticker,
        watchdog=watchdog,
        duration_s=duration,
        faults=scenario.faults,
        monitor=tracking,
        sinks=sinks,
    )
    return hw, loop


@contextmanager
def prepared(scenario: Scenario, *, clock: str = "lockstep", **options):
    """Yield a ``ControlLoop`` over the scenario's hardware (``prepare``'s options);
    close the hardware after, by any path: zero torque, motors disabled."""
    hw, loop = prepare(scenario, clock, **options)
    with hw:
        yield loop


def configure(kind: Kind, sc: Scenario, args) -> Scenario:
    """``rig control``'s options for a WMR scenario: ``--profile``, ``--rate``,
    ``--hardware`` and the bus's (``--can-...``, ``--mavlink``), ``--no-disturbance``."""
    if args.profile:
        sc = sc.with_profile(args.profile)
    if args.rate is not None:
        sc = sc.with_run(rate_hz=args.rate)
    bus = {key: getattr(args, key) for key in (*BUS_OPTIONS, "mavlink") if getattr(args, key, None) is not None}
    if args.hardware or bus:
        if (args.hardware or sc.backend) not in kind.backends:
            raise UsageError(f"the WMR's backends are {', '.join(kind.backends)}")
        sc = sc.with_hardware(args.hardware or sc.backend, **bus)
    if args.no_disturbance:
        sc = sc.without_disturbance()
    return sc


def _layout(sc: Scenario):

    return WmrRows(sc.controller.torque_constant)


WMR = Kind(
    "wmr",
    RunSettings,
    SCHEME_NAMES,
    prepare,
    _layout,
    lambda loop, hw, result: {},
    backends=("emulator", "can+mavlink"),
    loader=load_scenario,
    configure=configure,
    scenario_dir=SCENARIO_DIR,
    controller_check=check_controller,  # a scheme, or a class of your own (module:Class)
    interfaces=INTERFACES,
    document_model=WmrScenario,
    view=VIEW,
    ros2=ros2.convert,
    foxglove_file="afc-rig-layout.json",
)
