"""What a robot kind is (``Kind``: its ``[run]``, controllers, sections, fault kinds,
backends, how its scenario loads and its run is prepared, its telemetry layout, what its
summary adds), a kind's scenario as loaded (``KindScenario``), and the loading and
validation the scenarios with a ``kind`` go through (errors name the file, the field and
the value). The kinds are defined in ``rig/robots/<kind>/robot.py`` and registered in
``rig.robots.registry``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from drivers.sim import faults
from rig.runtime.clock import RealtimeSettings
from rig.runtime.safety import SafetyConfig
from rig.scenario.wmr import SCENARIO_DIR, ScenarioError, _dataclass_from, _read_document


class UsageError(ValueError):
    """A command-line option the kind cannot honour (``rig control`` exits 2 with it)."""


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
    #: (path) -> its scenario; None: ``load`` (the scenario files with a ``kind``)
    loader: Callable | None = None
    #: (scenario, args) -> the scenario with ``rig control``'s kind-specific options
    #: applied (``UsageError`` for one it cannot honour); None: ``configure``
    configure: Callable | None = None
    scenario_dir: Path | None = None  #: where its bundled scenarios are (default scenarios/<name>)
    #: (name) -> why it names none of the kind's controllers, or None; None: ``schemes``
    controller_check: Callable | None = None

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


_BUS_OPTIONS = ("can_interface", "can_channel", "can_host", "can_port", "can_bitrate")


def configure(kind: Kind, sc: KindScenario, args) -> KindScenario:
    """``rig control``'s options for a kind on the emulator: ``--hardware`` among its
    backends, ``--mavlink`` for ``emulator+mavlink`` (real time only); no CAN bus, no
    fidelity profile, no ``--no-disturbance`` (its scenario's sections say that)."""
    backend = args.hardware or sc.backend
    if backend not in kind.backends or any(getattr(args, a, None) is not None for a in _BUS_OPTIONS):
        raise UsageError(f"the {kind.name}'s backends are {', '.join(kind.backends)} (no CAN bus for it yet)")
    if args.mavlink is not None and backend != "emulator+mavlink":
        raise UsageError(f"--mavlink is for --hardware emulator+mavlink (the {kind.name}'s IMU over MAVLink)")
    if backend == "emulator+mavlink" and args.clock != "realtime":
        raise UsageError("--hardware emulator+mavlink runs in real time (--clock realtime)")
    for flag, given in (("--profile", args.profile), ("--no-disturbance", args.no_disturbance)):
        if given:
            raise UsageError(f"{flag} is for the WMR's scenarios; the {kind.name}'s [run] and sections say it")
    sc = replace(sc, backend=backend, hardware={"mavlink": args.mavlink} if args.mavlink else {})
    if args.rate is not None:
        sc = replace(sc, run=replace(sc.run, rate_hz=args.rate))
    return sc


def load(kind: Kind, path: Path) -> KindScenario:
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
