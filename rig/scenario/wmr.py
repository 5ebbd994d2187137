"""Scenario files (TOML): loaded and validated once, errors name file, field and value.

A scenario holds the robot's true parameters (what the emulator runs), the nominal
ones the controller designs with (default: the true ones), motors, sensors, the
controller's gains and estimator, the trajectory, the disturbances and the run's
settings. ``[profile_overrides.<profile>]`` is merged over the document when the run
uses that fidelity profile (e.g. encoder filters that only the realistic one needs).
The document is validated by one pydantic model, ``WmrScenario`` (its sections'
models: ``rig.scenario.schema``), then converted to the runtime's dataclasses.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib.resources import files
from pathlib import Path
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, WithJsonSchema, create_model, model_validator
from pydantic_core import PydanticCustomError

from controller.estimators.inertia import InertiaConfig, scale_variables
from controller.estimators.wheel import FilterSpec
from controller.models.wmr import WMRModel, WMRParams
from controller.wmr.schemes import ControllerConfig
from controller.wmr.trajectories import make_trajectory, waypoints_from_rows
from drivers import BACKENDS
from drivers.bus_hardware import BusSettings
from drivers.sim import MAX_SUBSTEPS, disturbances, faults, plant_cost_error
from drivers.sim.components.current_sensor import CurrentSensorParams
from drivers.sim.components.encoder import EncoderParams
from drivers.sim.components.motor import MotorParams
from drivers.sim.wmr.emulator import FIDELITY_PROFILES, EmulatorConfig
from rig.runtime.bounds import bound, check
from rig.runtime.clock import RealtimeSettings
from rig.runtime.plugins import SCHEME_NAMES, check_controller
from rig.runtime.recording import TelemetrySettings
from rig.runtime.safety import SafetyConfig
from rig.scenario.schema import (
    HERE,
    AcceptanceList,
    DisturbanceList,
    Document,
    Real,
    ScenarioError,
    Section,
    Text,
    Trajectory,
    build,
    choice,
    fail,
    fault_list,
    numbers,
    rehomed,
    section_model,
    tables,
    validate,
)

#: the bundled scenarios: package data of ``rig`` (rig/scenarios/), found from a checkout
#: and from an installed wheel alike
SCENARIO_DIR = Path(str(files("rig").joinpath("scenarios")))

#: Filters the realistic profile uses unless a scenario says otherwise (see docs).
REALISTIC_SPEED_FILTER = FilterSpec(order=2, cutoff_hz=30.0)
REALISTIC_ACCEL_FILTER = FilterSpec(order=4, cutoff_hz=15.0)

__all__ = ["SCENARIO_DIR", "RunSettings", "Scenario", "ScenarioError", "WmrScenario", "load_scenario", "parse_scenario"]


@dataclass(frozen=True)
class RunSettings:
    duration_s: float = bound(20.0, gt=0)
    rate_hz: float = bound(1000.0, gt=0)
    profile: str = bound("paper", choices=FIDELITY_PROFILES)
    controller: str = "PD-AFC-LS-QC"  #: one of the six schemes, or module:Class (rig.runtime.plugins)
    seed: int = bound(0, ge=0)
    #: plant steps a period (realistic profile); at most MAX_SUBSTEPS, beyond which a period
    #: takes seconds (a scenario's 1e8 once hung a run that no signal could stop)
    substeps: int = bound(10, gt=0, le=MAX_SUBSTEPS)
    afc_algebraic: bool = False
    max_position_error_m: float = bound(1.0e7, gt=0)  #: a run whose error exceeds this has diverged
    max_wheel_speed_rad_s: float = bound(1.0e9, gt=0)
    current_calibration_samples: int = bound(500, ge=0)  #: zero-current readings averaged before the run

    def __post_init__(self) -> None:
        check(self)


@dataclass
class Scenario:
    name: str
    source: str
    description: str
    run: RunSettings
    emulator: EmulatorConfig
    controller: ControllerConfig
    trajectory_spec: dict
    disturbance_specs: list
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    realtime: RealtimeSettings = field(default_factory=RealtimeSettings)
    telemetry: TelemetrySettings = field(default_factory=TelemetrySettings)
    backend: str = "emulator"
    hardware: dict = field(default_factory=dict)  #: the [hardware] table (backend settings)
    faults: tuple = ()
    acceptance: tuple = ()
    document: dict = field(repr=False, default_factory=dict)

    def trajectory(self):
        return make_trajectory(self.trajectory_spec, f"{self.source}: [trajectory]")

    def disturbance(self, enabled: bool = True):
        if not enabled or not self.disturbance_specs:
            return None
        specs = self.disturbance_specs
        return disturbances.from_mapping(specs[0] if len(specs) == 1 else specs, f"{self.source}: [[disturbance]]")

    def without_disturbance(self) -> Scenario:
        """The scenario with no disturbance (``--no-disturbance``), its document too: a
        recording of the run (its config message) says none acted, and ``rig report``
        shades none."""
        return replace(
            self, disturbance_specs=[], document={k: v for k, v in self.document.items() if k != "disturbance"}
        )

    def with_profile(self, profile: str) -> Scenario:
        """The same scenario file re-read for another fidelity profile."""
        return parse_scenario(self.document, self.source, profile=profile)

    def with_hardware(self, backend: str, **settings) -> Scenario:
        """The same scenario on another backend, ``[hardware]`` settings replaced (the
        command line's ``--hardware``, ``--can-...``, ``--mavlink``), validated again."""
        doc = dict(self.document)
        table = self.hardware if backend == self.backend else {}
        doc["hardware"] = {**table, **settings, "backend": backend}
        return parse_scenario(doc, self.source, profile=self.run.profile)

    def with_run(self, **overrides) -> Scenario:
        """The same scenario with ``[run]`` fields replaced (e.g. ``rate_hz``), validated
        again (filters are designed for the rate; cut-offs must stay below Nyquist)."""
        doc = dict(self.document)
        run = doc.get("run", {})
        doc["run"] = {**(run if isinstance(run, dict) else {}), **overrides}
        return parse_scenario(doc, self.source, profile=self.run.profile)


# ---------------------------------------------------------------- the schema
def _controller_name(v: Any) -> str:
    if not isinstance(v, str):
        raise PydanticCustomError("scenario", "{why}", {"why": "expected a string"})
    why = check_controller(v)
    if why is not None:
        raise PydanticCustomError("scenario", "{why}", {"why": why})
    return v


PLUGIN_PATTERN = "^.+:[A-Za-z_][A-Za-z0-9_]*$"  #: module:Class, or path/to/file.py:Class
#: ``run.controller``: a scheme, or a class of the user's as ``module:Class`` (checked at load)
ControllerName = Annotated[
    str,
    BeforeValidator(_controller_name),
    WithJsonSchema({"anyOf": [{"enum": list(SCHEME_NAMES)}, {"type": "string", "pattern": PLUGIN_PATTERN}]}),
]
Gains = numbers(3, ge=0, why="expected three finite gains >= 0 [x, y, phi]")
InertiaPair = numbers(2, gt=0, why="expected two positive numbers [IN_R, IN_L] in kg m^2")
_CONTROLLER = {f.name: f.default for f in fields(ControllerConfig)}
_INERTIA_KEYS = ("heading", "inr", "inl", "rules", "output_resolution")  #: InertiaConfig.from_mapping's

FilterTable = section_model(FilterSpec)


class InertiaSection(Section):
    """``[controller.inertia]``: the LS/fuzzy estimator's variables and rules
    (``InertiaConfig.from_mapping``, Tables 4-5 by default), or its ranges."""

    heading: Any = Field(None, description="{LV = [start, end] or [start, middle, end]}, deg")
    inr: Any = Field(None, description="the right wheel's inertia variables, kg m^2")
    inl: Any = Field(None, description="the left wheel's inertia variables, kg m^2")
    rules: Any = Field(None, description="[[heading LV, INR LV, INL LV], ...]")
    output_resolution: Any = Field(None, description="kg m^2 (default: InertiaConfig's)")
    range: numbers(2) | None = Field(None, description="[lo, hi] kg m^2: Table 5's layout scaled onto it")  # type: ignore[valid-type]
    derive: numbers(2) | None = Field(  # type: ignore[valid-type]
        None, description="[lo, hi] x this robot's reduced inertia (Eq. 48: 0.4 <= lo < hi <= 1.4)"
    )

    @model_validator(mode="after")
    def _ranges(self) -> InertiaSection:
        if self.range is not None:
            if self.derive is not None:
                raise _err("give either range or derive, not both", "range", list(self.range))
            if not 0 < self.range[0] < self.range[1]:
                raise _err("expected [lo, hi] in kg m^2 with 0 < lo < hi", "range", list(self.range))
        if self.derive is not None and not 0.4 <= self.derive[0] < self.derive[1] <= 1.4:
            raise _err("expected [lo, hi] with 0.4 <= lo < hi <= 1.4 (Eq. 48)", "derive", list(self.derive))
        return self


NominalRobot = section_model(WMRParams, name="NominalRobot")


class ControllerSection(Section):
    """``[controller]``: the gains, the QC gain, the filters, the inertia estimator and
    the nominal robot the controller designs with (default: ``[robot]``)."""

    kp: Gains = _CONTROLLER["kp"]  # type: ignore[valid-type]
    kd: Gains = _CONTROLLER["kd"]  # type: ignore[valid-type]
    torque_constant: Real | None = Field(None, gt=0, description="N m/A at the wheel (default: the motor's)")
    qc_gain: Real = Field(_CONTROLLER["qc_gain"], ge=0)
    constant_inertia: InertiaPair | None = None  # type: ignore[valid-type]
    speed_filter: FilterTable | None = Field(None, description="default: none (paper), 2nd order 30 Hz (realistic)")  # type: ignore[valid-type]
    accel_filter: FilterTable | None = Field(None, description="default: none (paper), 4th order 15 Hz (realistic)")  # type: ignore[valid-type]
    inertia: InertiaSection = Field(default_factory=InertiaSection)
    nominal_robot: NominalRobot = Field(default_factory=NominalRobot, description="default: [robot]")  # type: ignore[valid-type]


#: ``[hardware] backend``: in-process emulator (lockstep or threaded) or the bus
HARDWARE_BACKENDS = tuple(b for b in BACKENDS if b != "emulator-threaded")
_Bus = section_model(BusSettings, types={"node_ids": numbers(2)})


class HardwareSection(_Bus):  # type: ignore[misc,valid-type]
    """``[hardware]``: the backend, and the bus's settings for ``can+mavlink``."""

    backend: choice(HARDWARE_BACKENDS) = "emulator"  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _bus_only(self) -> HardwareSection:
        extra = [k for k in type(self).model_fields if k in self.model_fields_set and k != "backend"]
        if self.backend != "can+mavlink" and extra:
            raise _err("unknown field for backend 'emulator' (known: backend)", extra[0], getattr(self, extra[0]))
        return self


class ProfileOverrides(Section):
    """``[profile_overrides.<profile>]``: tables merged over the document for that profile."""

    paper: dict[str, Any] | None = None
    realistic: dict[str, Any] | None = None


assert set(ProfileOverrides.model_fields) == set(FIDELITY_PROFILES)


def _err(why: str, key: str, value: Any) -> PydanticCustomError:
    return PydanticCustomError("scenario", "{why}", {"why": why, "key": key, "value": value})


def _section(model: Any) -> Any:
    return (model, Field(default_factory=model, description=model.__doc__))


WmrScenario = create_model(
    "WmrScenario",
    __base__=Document,
    __doc__="A WMR scenario file (docs/scenarios.md).",
    name=(Text | None, Field(None, description="default: the file's name")),
    description=(Text, ""),
    run=_section(section_model(RunSettings, types={"controller": ControllerName})),
    robot=_section(section_model(WMRParams)),
    motor=_section(section_model(MotorParams)),
    encoder=_section(section_model(EncoderParams)),
    current_sensor=_section(section_model(CurrentSensorParams)),
    controller=_section(ControllerSection),
    trajectory=(Trajectory, ...),
    disturbance=(DisturbanceList, []),
    profile_overrides=_section(ProfileOverrides),
    safety=_section(section_model(SafetyConfig)),
    realtime=_section(section_model(RealtimeSettings)),
    telemetry=_section(section_model(TelemetrySettings)),
    hardware=_section(HardwareSection),
    fault=(fault_list(faults.KINDS), []),
    acceptance=(AcceptanceList, []),
)
ARRAYS = ("fault", "acceptance", "disturbance")  #: arrays of tables (one table is an array of one)


def _filter(spec: Any, table: Any, default: FilterSpec, source: str, path: str, rate_hz: float) -> FilterSpec:
    spec = default if spec is None else build(spec, source, path, table)
    if spec.order > 0 and spec.cutoff_hz >= 0.5 * rate_hz:
        fail(source, f"{path}.cutoff_hz", spec.cutoff_hz, f"must be below half the control rate ({0.5 * rate_hz} Hz)")
    return spec


def _deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _effective(doc: dict, profile: str | None) -> tuple[dict, str]:
    """The document a run of ``profile`` (default: its ``run.profile``) validates: its
    ``[profile_overrides.<profile>]`` merged over it, its arrays of tables as lists."""
    run = doc.get("run", {})
    chosen = profile or (run.get("profile", "paper") if isinstance(run, dict) else "paper")
    overrides = doc.get("profile_overrides", {})
    if isinstance(overrides, dict) and isinstance(overrides.get(chosen), dict):
        rest = {k: v for k, v in doc.items() if k != "profile_overrides"}
        doc = {**_deep_merge(rest, overrides[chosen]), "profile_overrides": overrides}
    doc = {k: tables(v) if k in ARRAYS else v for k, v in doc.items()}
    if isinstance(doc.get("run", {}), dict):
        doc["run"] = {**doc.get("run", {}), "profile": chosen}
    return doc, chosen


def parse_scenario(doc: dict, source: str, profile: str | None = None) -> Scenario:
    original = doc
    doc, _ = _effective(doc, profile)
    m = validate(WmrScenario, doc, source)
    sub = {k: v if isinstance(v, dict) else {} for k, v in doc.items()}
    run = build(m.run, source, "run", sub.get("run", {}))
    if run.duration_s * run.rate_hz < 2:
        fail(source, "run.duration_s", run.duration_s, f"shorter than two control periods at {run.rate_hz} Hz")
    if run.profile == "realistic" and (why := plant_cost_error(run.substeps, run.rate_hz)) is not None:
        fail(source, "run.substeps", run.substeps, why)
    robot = build(m.robot, source, "robot", sub.get("robot", {}))
    motor = build(m.motor, source, "motor", sub.get("motor", {}))
    encoder = build(m.encoder, source, "encoder", sub.get("encoder", {}))
    sensor = build(m.current_sensor, source, "current_sensor", sub.get("current_sensor", {}))
    try:
        emulator = EmulatorConfig(
            robot=robot,
            motor=motor,
            encoder=encoder,
            current_sensor=sensor,
            profile=run.profile,
            substeps=run.substeps,
            afc_algebraic=run.afc_algebraic,
            seed=run.seed,
        )
    except ValueError as exc:
        fail(source, "run", sub.get("run", {}), str(exc))

    ctl, ctl_table = m.controller, sub.get("controller", {})
    nested = {k: v if isinstance(v, dict) else {} for k, v in ctl_table.items()}
    nominal = build(ctl.nominal_robot, source, "controller.nominal_robot", nested.get("nominal_robot", {}), robot)
    inertia = _inertia(ctl.inertia, nested.get("inertia", {}), nominal, motor, emulator, source)
    realistic = run.profile == "realistic"
    speed = REALISTIC_SPEED_FILTER if realistic else FilterSpec()
    accel = REALISTIC_ACCEL_FILTER if realistic else FilterSpec()
    speed = _filter(ctl.speed_filter, nested.get("speed_filter"), speed, source, "controller.speed_filter", run.rate_hz)
    accel = _filter(ctl.accel_filter, nested.get("accel_filter"), accel, source, "controller.accel_filter", run.rate_hz)
    try:
        controller = ControllerConfig(
            rate_hz=run.rate_hz,
            robot=nominal,
            kp=ctl.kp,
            kd=ctl.kd,
            torque_constant=motor.wheel_torque_constant if ctl.torque_constant is None else ctl.torque_constant,
            rad_per_count=_rad_per_count(encoder),
            inertia=inertia,
            constant_inertia=ctl.constant_inertia,
            qc_gain=ctl.qc_gain,
            speed_filter=speed,
            accel_filter=accel,
            afc_mode="algebraic" if run.afc_algebraic else "sampled",
        )
    except (ValueError, TypeError) as exc:
        fail(source, "controller", ctl_table, str(exc))

    traj = _waypoint_file(dict(doc["trajectory"]), source)
    try:
        make_trajectory(traj, HERE)
    except ValueError as exc:
        raise rehomed(exc, source, "trajectory") from None
    dist = doc.get("disturbance", [])
    for i, table in enumerate(dist):
        try:
            disturbances.from_mapping(table, HERE)
        except ValueError as exc:
            raise rehomed(exc, source, f"disturbance[{i}]") from None
    hardware = sub.get("hardware", {})
    if m.hardware.backend == "can+mavlink":
        try:
            BusSettings.from_mapping(hardware, source)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    return Scenario(
        name=Path(source).stem if m.name is None else m.name,
        source=source,
        description=m.description,
        run=run,
        emulator=emulator,
        controller=controller,
        trajectory_spec=traj,
        disturbance_specs=dist,
        safety=_safety(m.safety, sub.get("safety", {}), run, motor, source),
        realtime=build(m.realtime, source, "realtime", sub.get("realtime", {})),
        telemetry=build(m.telemetry, source, "telemetry", sub.get("telemetry", {})),
        backend=m.hardware.backend,
        hardware=dict(hardware),
        faults=tuple(f.fault() for f in m.fault),
        acceptance=tuple(c.criterion() for c in m.acceptance),
        document=original,
    )


#: realistic-profile safety defaults, as fractions of the motor's ratings
FULL_SCALE_RAMP_S = 0.005  #: torque and current may sweep their full range in 5 ms
OVERCURRENT_FRACTION = 1.5  #: a measured current beyond 1.5 x the drive's limit is a fault
STALL_FRACTION = 0.8  #: a stall: above 0.8 x the current limit with the wheel at rest
OVERSPEED_FRACTION = 1.5  #: an encoder moving faster than 1.5 x no-load speed has jumped


def _safety(sec: Section, table: dict, run: RunSettings, motor: MotorParams, source: str) -> SafetyConfig:
    """``[safety]``: given values, else the motor's ratings (realistic) or off (paper).

    The paper profile's actuators are ideal (torque = command, no current limit), so its
    limits and motion checks are off unless given; the staleness, NaN, e-stop and
    deadline checks are on in both.
    """
    values = {k: getattr(sec, k) for k in sec.model_fields_set}
    if run.profile == "realistic":
        i_max, kt = motor.current_limit_a, motor.wheel_torque_constant
        derived = {
            "current_limit_a": i_max,
            "torque_limit_nm": i_max * kt,
            "current_rate_limit_a_per_s": i_max / FULL_SCALE_RAMP_S,
            "torque_rate_limit_nm_per_s": i_max * kt / FULL_SCALE_RAMP_S,
            "current_fault_a": OVERCURRENT_FRACTION * i_max,
            "stall_current_a": STALL_FRACTION * i_max,
            "max_wheel_speed_rad_s": OVERSPEED_FRACTION * motor.supply_voltage_v / motor.back_emf_constant_wheel,
        }
        values = {**derived, **values}
    try:
        return SafetyConfig(**values)
    except ValueError as exc:
        fail(source, "safety", table, str(exc))


def _waypoint_file(traj: dict, source: str) -> dict:
    """``kind = "waypoints"`` with ``file = "x.csv"``: read x, y rows (relative to the scenario)."""
    if traj.get("kind") != "waypoints" or "file" not in traj:
        return traj
    import csv

    name = traj["file"]
    if not isinstance(name, str):
        fail(source, "trajectory.file", name, "expected a path to a CSV file of x, y rows")
    path = Path(name) if Path(name).is_absolute() else Path(source).resolve().parent / name
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.reader(f) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        fail(source, "trajectory.file", name, f"cannot read it: {exc.strerror}")
    except UnicodeDecodeError:
        fail(source, "trajectory.file", name, "not a text (UTF-8) CSV file")
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]  # a header line
    try:
        points = waypoints_from_rows(rows)
    except ValueError as exc:
        fail(source, "trajectory.file", name, f"{path}: {exc}")
    out = {k: v for k, v in traj.items() if k != "file"}
    out["points"] = [list(p) for p in points]
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _rad_per_count(encoder: EncoderParams) -> float:
    per_rev = encoder.counts_per_rev * (encoder.gear_ratio if encoder.on_motor_shaft else 1.0)
    return 2.0 * math.pi / per_rev


def _inertia(
    sec: InertiaSection, table: dict, nominal: WMRParams, motor: MotorParams, emulator: EmulatorConfig, source: str
) -> InertiaConfig:
    """The estimator's ranges: Tables 4-5 by default, or derived for this robot.

    ``range = [lo, hi]`` (kg m^2) scales Table 5's layout onto that interval;
    ``derive = [lo, hi]`` scales Table 5's layout onto [lo, hi] times this robot's
    reduced inertia diagonal (Eq. 48 bounds it to 0.4 M <= IN <= 1.4 M).
    """
    try:
        cfg = InertiaConfig.from_mapping({k: v for k, v in table.items() if k not in ("range", "derive")}, HERE)
    except ValueError as exc:
        raise rehomed(exc, source, "controller.inertia") from None
    if sec.range is not None:
        lo, hi = sec.range
    elif sec.derive is not None:
        extra = motor.reflected_inertia if emulator.profile == "realistic" else 0.0
        m_diag = WMRModel(nominal, extra).m11
        lo, hi = sec.derive[0] * m_diag, sec.derive[1] * m_diag
    else:
        return cfg
    return replace(
        cfg,
        inr_variables=scale_variables(cfg.inr_variables, lo, hi),
        inl_variables=scale_variables(cfg.inl_variables, lo, hi),
    )


def _resolve(path: str | Path, relative_to: Path | None = None) -> Path:
    p = Path(path)
    if relative_to is not None and not p.is_absolute():
        p = relative_to / p
    if not p.exists() and not p.suffix:
        candidate = SCENARIO_DIR / f"{path}.toml"
        if candidate.exists():
            p = candidate
    if not p.exists():
        known = ", ".join(sorted(q.stem for q in SCENARIO_DIR.glob("*.toml")))
        raise ScenarioError(f"{path}: no such scenario file (bundled: {known})")
    return p


def _read_document(p: Path, chain: tuple = ()) -> dict:
    """A scenario's TOML document, with ``extends = "base.toml"`` merged under it (the
    base's tables are overridden key by key; arrays of tables such as [[fault]] are
    replaced). Relative paths are relative to the extending file."""
    try:
        with open(p, "rb") as f:
            doc = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from None
    except RecursionError:  # arrays or tables nested thousands deep: no scenario is
        raise ScenarioError(f"{p}: not a scenario: its values are nested too deep to read") from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read it: {exc.strerror}") from None
    base = doc.pop("extends", None)
    if base is None:
        return doc
    if not isinstance(base, str):
        fail(str(p), "extends", base, "expected the path of a scenario file")
    try:
        base_path = _resolve(base, p.resolve().parent)
    except ScenarioError as exc:
        fail(str(p), "extends", base, str(exc))
    if base_path.resolve() in chain:
        fail(str(p), "extends", base, "a scenario cannot extend itself (a cycle of extends)")
    parent = _read_document(base_path, chain + (p.resolve(),))
    traj = parent.get("trajectory")
    if "trajectory" in doc:
        parent.pop("trajectory", None)  # a path is replaced whole, never mixed
    elif isinstance(traj, dict) and isinstance(traj.get("file"), str) and not Path(traj["file"]).is_absolute():
        traj["file"] = str(base_path.resolve().parent / traj["file"])
    return _deep_merge(parent, doc)


def load_scenario(path: str | Path, profile: str | None = None) -> Scenario:
    """Load a scenario by path, or by name from the bundled ones (``SCENARIO_DIR``:
    ``robot-circle``, ``checks/stale``)."""
    p = _resolve(path)
    return parse_scenario(_read_document(p), str(p), profile=profile)
