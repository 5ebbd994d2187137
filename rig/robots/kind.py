"""What a robot kind is (``Kind``: its ``[run]``, controllers, sections, fault kinds,
backends, how its scenario loads and its run is prepared, its telemetry layout, what its
summary adds, its dashboards' view), a kind's scenario as loaded (``KindScenario``), and the loading and
validation the scenarios with a ``kind`` go through (errors name the file, the field and
the value). The kinds are defined in ``rig/robots/<kind>/robot.py`` and registered in
``rig.robots.registry``.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from pydantic import Field, create_model

from controller.contract import Interfaces
from drivers.sim import faults, plant_cost_error
from rig.runtime.clock import RealtimeSettings
from rig.runtime.recording import TelemetrySettings
from rig.runtime.safety import SafetyConfig
from rig.scenario.schema import Document, Text, build, choice, fail, fault_list, section_model, tables, validate
from rig.scenario.wmr import SCENARIO_DIR, ScenarioError, _read_document
from telemetry.view import View


@contextmanager
def closed_on_error(hardware):
    """Inside it a kind's ``prepare`` builds the rest of the run over open ``hardware``;
    if that fails, the hardware is closed (zero torque, its threads and sockets gone)
    before the error goes on."""
    try:
        yield hardware
    except BaseException:
        hardware.close()
        raise


class UsageError(ValueError):
    """A command-line option the kind cannot honour (``rig control`` exits 2 with it)."""


@dataclass(frozen=True)
class Kind:
    name: str  #: the scenario's ``kind``
    run_cls: type  #: its ``[run]`` table (a frozen dataclass with a ``controller`` field)
    schemes: tuple  #: the controllers ``run.controller`` names
    prepare: Callable  #: (scenario, clock, controller=, duration_s=, realtime=) -> (hardware, loop)
    layout: Callable  #: (scenario) -> the telemetry row layout (rig/robots/<kind>/telemetry.py; telemetry.rows)
    report: Callable  #: (loop, hardware, result) -> what the kind adds to the summary
    sections: dict = field(default_factory=dict)  #: extra section -> its dataclass
    fault_kinds: tuple | None = None  #: the fault kinds its emulator injects (None: any)
    #: the backends ``prepare`` opens (``KindScenario.backend``): "emulator" (lockstep or
    #: threaded), and the pendulum's "emulator+mavlink" (real time, its IMU over MAVLink)
    backends: tuple = ("emulator",)
    #: (path) -> its scenario; None: ``load`` (the scenario files with a ``kind``)
    loader: Callable | None = None
    #: (scenario, args) -> the scenario with ``rig control``'s kind-specific options
    #: applied (``UsageError`` for one it cannot honour); None: ``configure``
    configure: Callable | None = None
    scenario_dir: Path | None = None  #: where its bundled scenarios are (default rig/scenarios/<name>)
    #: (name) -> why it names none of the kind's controllers, or None; None: ``schemes``
    controller_check: Callable | None = None
    #: the pydantic model of its scenario files; None: ``model(kind)`` builds it from the
    #: sections (the WMR's has its own, ``rig.scenario.wmr.WmrScenario``)
    document_model: type | None = None
    #: its state and command interfaces by name (``controller.contract.Interfaces``; in
    #: ``rig control --json`` as ``interfaces``)
    interfaces: Interfaces | None = None
    #: what the dashboards plot of its telemetry (``rig/robots/<kind>/view.py``; its row
    #: layout carries the same, published in the run's config)
    view: View | None = None
    #: its Foxglove layout's file in dashboards/foxglove/ (default afc-rig-<name>-layout.json)
    foxglove_file: str = ""
    #: (bag, stamps, streams) -> None: its recorded streams as ROS 2 messages for ``rig export
    #: ros2`` (``rig/robots/<kind>/ros2.py`` on ``telemetry.ros2``); None: not exported
    ros2: Callable | None = None

    @property
    def foxglove_layout(self) -> str:
        return self.foxglove_file or f"afc-rig-{self.name}-layout.json"

    @property
    def directory(self) -> Path:
        return self.scenario_dir or SCENARIO_DIR / self.name

    def load(self, path: Path):
        return self.loader(path) if self.loader is not None else load(self, path)

    def check_controller(self, name) -> str | None:
        """Why ``name`` names none of the kind's controllers (None: it does)."""
        if self.controller_check is not None:
            return self.controller_check(name)
        return None if name in self.schemes else f"the {self.name}'s controllers are {', '.join(self.schemes)}"

    def apply_options(self, sc, args):
        return (self.configure or configure)(self, sc, args)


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
    telemetry: TelemetrySettings = field(default_factory=TelemetrySettings)  #: its ``[telemetry]``


def find_in(known: dict[str, Kind], path: str) -> tuple[Kind, Path] | None:
    """The kind (of ``known``, by name) and file a scenario argument names (a path, or a
    bundled scenario's name), or None if it is not one of theirs (a WMR scenario has no
    ``kind``)."""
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


#: the command line's CAN bus options (``rig control --can-...``)
BUS_OPTIONS = ("can_interface", "can_channel", "can_host", "can_port", "can_bitrate")


def configure(kind: Kind, sc: KindScenario, args) -> KindScenario:
    """``rig control``'s options for a kind on the emulator: ``--hardware`` among its
    backends, ``--mavlink`` for ``emulator+mavlink`` (real time only); no CAN bus, no
    fidelity profile, no ``--no-disturbance`` (its scenario's sections say that)."""
    backend = args.hardware or sc.backend
    if backend not in kind.backends or any(getattr(args, a, None) is not None for a in BUS_OPTIONS):
        raise UsageError(f"the {kind.name}'s backends are {', '.join(kind.backends)} (no CAN bus for it yet)")
    if args.mavlink is not None and backend != "emulator+mavlink":
        raise UsageError(f"--mavlink is for --hardware emulator+mavlink (the {kind.name}'s IMU over MAVLink)")
    if backend == "emulator+mavlink" and args.clock != "realtime":
        raise UsageError("--hardware emulator+mavlink runs in real time (--clock realtime)")
    for flag, given in (("--profile", args.profile), ("--no-disturbance", args.no_disturbance)):
        if given:
            raise UsageError(f"{flag} is for the WMR's scenarios; the {kind.name}'s [run] and sections say it")
    sc = replace(sc, backend=backend, hardware={"mavlink": args.mavlink} if args.mavlink is not None else {})
    if args.rate is not None:
        sc = replace(sc, run=replace(sc.run, rate_hz=args.rate))
    return sc


_MODELS: dict[str, type[Document]] = {}


def model(kind: Kind) -> type[Document]:
    """The pydantic model of a kind's scenario files: ``kind``, ``name``, ``description``,
    ``[run]`` (its ``run_cls``, ``controller`` one of its schemes), ``[safety]``,
    ``[realtime]``, ``[telemetry]``, ``[[fault]]`` (the kinds its emulator injects) and its own sections,
    each from its dataclass (``rig.scenario.schema.section_model``)."""
    if kind.document_model is not None:
        return kind.document_model
    if kind.name not in _MODELS:
        prefix = kind.name.title()

        def section(cls: type, name: str, **kw) -> tuple:
            sub = section_model(cls, name=f"{prefix}_{name}", **kw)
            return (sub, Field(default_factory=sub, description=sub.__doc__))

        defs: dict = {
            "kind": (Literal[kind.name], ...),
            "name": (Text | None, Field(None, description="default: the file's name")),
            "description": (Text, ""),
            "run": section(kind.run_cls, "run", types={"controller": choice(kind.schemes)}),
            "safety": section(SafetyConfig, "safety"),
            "realtime": section(RealtimeSettings, "realtime"),
            "telemetry": section(TelemetrySettings, "telemetry"),
            "fault": (fault_list(kind.fault_kinds if kind.fault_kinds is not None else faults.KINDS), []),
        }
        defs.update({name: section(cls, name) for name, cls in kind.sections.items()})
        base = type(f"{prefix}Document", (Document,), {"robot_kind": kind.name, "__module__": __name__})
        _MODELS[kind.name] = create_model(
            f"{prefix}Scenario", __base__=base, __doc__=f"A {kind.name} scenario file (docs/scenarios.md).", **defs
        )
    return _MODELS[kind.name]


def load(kind: Kind, path: Path) -> KindScenario:
    source = str(path)
    doc = _read_document(path)
    checked = {k: tables(v) if k == "fault" else v for k, v in doc.items()}
    m = validate(model(kind), checked, source)
    sub = {k: v if isinstance(v, dict) else {} for k, v in doc.items()}
    sections = {name: build(getattr(m, name), source, name, sub.get(name, {})) for name in kind.sections}
    run = build(m.run, source, "run", sub.get("run", {}))
    emulator = sections.get("emulator")
    if emulator is not None and (why := plant_cost_error(emulator.substeps, run.rate_hz)) is not None:
        fail(source, "emulator.substeps", emulator.substeps, why)
    return KindScenario(
        kind,
        Path(source).stem if m.name is None else m.name,
        source,
        run,
        build(m.safety, source, "safety", sub.get("safety", {})),
        build(m.realtime, source, "realtime", sub.get("realtime", {})),
        tuple(f.fault() for f in m.fault),
        sections,
        document=doc,
        telemetry=build(m.telemetry, source, "telemetry", sub.get("telemetry", {})),
    )
