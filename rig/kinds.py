"""``rig control`` for the robots beside the WMR: scenario files with a ``kind`` (the
pendulum's ``kind = "pendulum"``, bundled in ``scenarios/pendulum/``; the arm's
``kind = "arm"``, in ``scenarios/arm/``), each run by the same runtime as the WMR's,
its clocks, watchdog and limits (``rig.runtime.loop.ControlLoop``).

A kind (``Kind``) says what its scenario holds (its ``[run]`` dataclass, its schemes,
the extra sections it accepts, the fault kinds its emulator injects), how a run is
prepared, which telemetry layout it publishes and what its summary adds. Loading,
validation (errors name the file, the field and the value) and ``rig control``'s
flow are here, once: ``rig.pendulum_control`` and ``rig.arm_control`` define their
kinds.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from rig.exits import EXIT_USAGE
from rig.scenario import SCENARIO_DIR, ScenarioError, _dataclass_from, _read_document

COMMON_SECTIONS = ("kind", "name", "description", "run", "safety", "realtime", "fault")


@dataclass(frozen=True)
class Kind:
    name: str  #: the scenario's ``kind``
    run_cls: type  #: its ``[run]`` table (a frozen dataclass with a ``controller`` field)
    schemes: tuple  #: the controllers ``run.controller`` names
    prepare: Callable  #: (scenario, clock, controller=, duration_s=, realtime=) -> (hardware, loop)
    layout: Callable  #: (scenario) -> the telemetry row layout (telemetry.rows)
    report: Callable  #: (loop, hardware, result) -> what the kind adds to the summary
    sections: dict = field(default_factory=dict)  #: extra section -> its dataclass
    fault_kinds: tuple | None = None  #: the fault kinds its emulator injects (None: any)
    #: the backends ``prepare`` opens (``KindScenario.backend``): "emulator" (lockstep or
    #: threaded), and the pendulum's "emulator+mavlink" (real time, its IMU over MAVLink)
    backends: tuple = ("emulator",)

    @property
    def directory(self) -> Path:
        return SCENARIO_DIR / self.name


@dataclass(frozen=True)
class KindScenario:
    kind: Kind
    name: str
    source: str
    run: object
    safety: object
    realtime: object
    faults: tuple = ()
    sections: dict = field(default_factory=dict)  #: the extra sections, as their dataclasses
    backend: str = "emulator"
    hardware: dict = field(default_factory=dict)
    document: dict = field(default_factory=dict)  #: the file as loaded (published in the run's config)


def kinds() -> dict[str, Kind]:
    from rig.arm_control import ARM
    from rig.pendulum_control import PENDULUM

    return {k.name: k for k in (PENDULUM, ARM)}


def find(path: str) -> tuple[Kind, Path] | None:
    """The kind and file a scenario argument names (a path, or a bundled scenario's
    name), or None if it is not a kind's scenario (a WMR scenario has no ``kind``)."""
    known = kinds()
    p = Path(path)
    if not p.exists() and not p.suffix:
        p = next((k.directory / f"{path}.toml" for k in known.values() if (k.directory / f"{path}.toml").exists()), p)
    if not p.exists():
        return None
    try:
        kind = _read_document(p).get("kind")
    except ScenarioError:
        return None
    return (known[kind], p) if kind in known else None


def load(kind: Kind, path: Path) -> KindScenario:
    from drivers.virtual import faults
    from rig.runtime.clock import RealtimeSettings
    from rig.runtime.safety import SafetyConfig

    source = str(path)
    doc = _read_document(path)
    allowed = COMMON_SECTIONS + tuple(kind.sections)
    for key in doc:
        if key not in allowed:
            raise ScenarioError(
                f"{source}: field {key!r}: bad value {doc[key]!r}: unknown section for a "
                f"{kind.name} scenario (known: {', '.join(allowed)})"
            )
    run_table = doc.get("run", {})
    scheme = run_table.get("controller", kind.run_cls.controller) if isinstance(run_table, dict) else None
    if scheme not in kind.schemes:
        raise ScenarioError(
            f"{source}: field 'run.controller': bad value {scheme!r}: expected one of {', '.join(kind.schemes)}"
        )
    try:
        run = _dataclass_from(kind.run_cls, run_table, source, "run")
        safety = _dataclass_from(SafetyConfig, doc.get("safety", {}), source, "safety")
        realtime = _dataclass_from(RealtimeSettings, doc.get("realtime", {}), source, "realtime")
        sections = {name: _dataclass_from(cls, doc.get(name, {}), source, name) for name, cls in kind.sections.items()}
        fault_list = faults.from_mappings(doc.get("fault", []), f"{source}: fault")
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if kind.fault_kinds is not None:
        for i, f in enumerate(fault_list):
            if f.kind not in kind.fault_kinds:
                raise ScenarioError(
                    f"{source}: fault[{i}]: field 'kind': bad value {f.kind!r}: the {kind.name} "
                    f"emulator does not inject it (it does: {', '.join(kind.fault_kinds)})"
                )
    return KindScenario(
        kind, str(doc.get("name", path.stem)), source, run, safety, realtime, fault_list, sections, document=doc
    )


def main(args, router, kind: Kind, path: Path) -> int:
    from contextlib import ExitStack

    from rig.cli import telemetry_options
    from rig.control import exit_code, print_summary, summary, telemetry_summary
    from rig.results import dumps

    sc = load(kind, path)
    backend = args.hardware or sc.backend
    if backend not in kind.backends or any(
        getattr(args, a) is not None for a in ("can_interface", "can_channel", "can_host", "can_port", "can_bitrate")
    ):
        print(
            f"rig control: the {kind.name}'s backends are {', '.join(kind.backends)} (no CAN bus for it yet)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if args.mavlink is not None and backend != "emulator+mavlink":
        print(
            f"rig control: --mavlink is for --hardware emulator+mavlink (the {kind.name}'s IMU over MAVLink)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if backend == "emulator+mavlink" and args.clock != "realtime":
        print("rig control: --hardware emulator+mavlink runs in real time (--clock realtime)", file=sys.stderr)
        return EXIT_USAGE
    sc = replace(sc, backend=backend, hardware={"mavlink": args.mavlink} if args.mavlink else {})
    name = args.scheme or sc.run.controller
    if name not in kind.schemes:
        print(f"rig control: --scheme {name}: the {kind.name} has {', '.join(kind.schemes)}", file=sys.stderr)
        return EXIT_USAGE
    if args.rate is not None:
        sc = replace(sc, run=replace(sc.run, rate_hz=args.rate))
    overrides = {
        k: v
        for k, v in (("cpu", args.cpu), ("fifo_priority", args.fifo), ("overrun_policy", args.overrun))
        if v is not None
    }
    rt = replace(sc.realtime, **overrides)
    pub = None
    with ExitStack() as stack:
        hw, loop = kind.prepare(sc, args.clock, controller=name, duration_s=args.duration, realtime=rt)
        stack.enter_context(hw)
        if args.telemetry:
            from telemetry.publisher import publish_run

            pub = publish_run(stack, loop, sc, name, args.clock, layout=kind.layout(sc), **telemetry_options(args))
        router.attach(loop)
        print(
            f"rig control: running {name} on {sc.name} ({args.clock} clock, {sc.run.rate_hz:g} Hz); "
            f"SIGINT/SIGTERM stop, SIGUSR1 e-stop, SIGUSR2 re-arm (pid {os.getpid()})",
            file=sys.stderr,
            flush=True,
        )
        result = loop.run()
    s = summary(result, sc, name)
    if pub is not None:
        s["telemetry"] = telemetry_summary(pub)
    s.update(kind.report(loop, hw, result))
    if args.json:
        print(dumps(s))
    else:
        print_summary(s)
    return exit_code(result)
