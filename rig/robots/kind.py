"""A robot kind beside the WMR, and its scenarios: what a kind is (``Kind``: its
``[run]``, schemes, sections, fault kinds, how a run is prepared, its telemetry layout,
what its summary adds), its scenario as loaded (``KindScenario``), and the loading and
validation every kind's scenario goes through (errors name the file, the field and the
value). The kinds themselves are defined in ``rig.robots.pendulum`` and
``rig.robots.arm`` and registered in ``rig.robots.registry``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from drivers.sim import faults
from rig.runtime.clock import RealtimeSettings
from rig.runtime.safety import SafetyConfig
from rig.scenario.wmr import SCENARIO_DIR, ScenarioError, _dataclass_from, _read_document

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
