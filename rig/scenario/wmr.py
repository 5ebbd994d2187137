"""Scenario files (TOML): loaded and validated once, errors name file, field and value.

A scenario holds the robot's true parameters (what the emulator runs), the nominal
ones the controller designs with (default: the true ones), motors, sensors, the
controller's gains and estimator, the trajectory, the disturbances and the run's
settings. ``[profile_overrides.<profile>]`` is merged over the document when the run
uses that fidelity profile (e.g. encoder filters that only the realistic one needs).
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from controller.estimators.inertia import InertiaConfig, scale_variables
from controller.estimators.wheel import FilterSpec
from controller.models.wmr import WMRModel, WMRParams
from controller.schemes import ControllerConfig
from controller.trajectories import make_trajectory
from drivers import BACKENDS
from drivers.sim import disturbances, faults
from drivers.sim.components.current_sensor import CurrentSensorParams
from drivers.sim.components.encoder import EncoderParams
from drivers.sim.components.motor import MotorParams
from drivers.sim.wmr.emulator import FIDELITY_PROFILES, EmulatorConfig
from rig.analysis import criteria
from rig.runtime.clock import RealtimeSettings
from rig.runtime.plugins import check_controller
from rig.runtime.safety import SafetyConfig

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"

#: Filters the realistic profile uses unless a scenario says otherwise (see docs).
REALISTIC_SPEED_FILTER = FilterSpec(order=2, cutoff_hz=30.0)
REALISTIC_ACCEL_FILTER = FilterSpec(order=4, cutoff_hz=15.0)


class ScenarioError(ValueError):
    """A scenario file is malformed; the message names the file, field and value."""


@dataclass(frozen=True)
class RunSettings:
    duration_s: float = 20.0
    rate_hz: float = 1000.0
    profile: str = "paper"
    controller: str = "PD-AFC-LS-QC"
    seed: int = 0
    substeps: int = 10
    afc_algebraic: bool = False
    max_position_error_m: float = 1.0e7  #: a run whose error exceeds this has diverged
    max_wheel_speed_rad_s: float = 1.0e9
    current_calibration_samples: int = 500  #: zero-current readings averaged before the run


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

    def with_profile(self, profile: str) -> Scenario:
        """The same scenario file re-read for another fidelity profile."""
        return parse_scenario(self.document, self.source, profile=profile)

    def with_hardware(self, backend: str, **settings) -> Scenario:
        """The same scenario on another backend, ``[hardware]`` settings replaced (the
        command line's ``--hardware``, ``--can-...``, ``--mavlink``), validated again."""
        doc = dict(self.document)
        table = _table(doc, "hardware", self.source) if backend == self.backend else {}
        doc["hardware"] = {**table, **settings, "backend": backend}
        return parse_scenario(doc, self.source, profile=self.run.profile)

    def with_run(self, **overrides) -> Scenario:
        """The same scenario with ``[run]`` fields replaced (e.g. ``rate_hz``), validated
        again (filters are designed for the rate; cut-offs must stay below Nyquist)."""
        doc = dict(self.document)
        doc["run"] = {**_table(doc, "run", self.source), **overrides}
        return parse_scenario(doc, self.source, profile=self.run.profile)


# ---------------------------------------------------------------- validation
def _fail(source: str, path: str, value: Any, why: str) -> None:
    raise ScenarioError(f"{source}: field {path!r}: bad value {value!r}: {why}")


def _table(doc: dict, key: str, source: str, prefix: str = "") -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        _fail(source, prefix + key, value, "expected a table")
    return value


def _dataclass_from(cls, table: dict, source: str, path: str, skip=(), base=None):
    """Build a frozen dataclass from a table: unknown keys and wrong types are errors.
    ``base``: the instance whose values the table replaces (a nested table starts from
    its parent's default, which may differ from its class's)."""
    kwargs = {}
    known = {f.name: f for f in fields(cls)}
    defaults = cls() if base is None else base
    for key, value in table.items():
        if key in skip:
            continue
        if key not in known:
            _fail(source, f"{path}.{key}", value, f"unknown field (known: {', '.join(sorted(known))})")
        default = getattr(defaults, key)
        if isinstance(default, bool):
            if not isinstance(value, bool):
                _fail(source, f"{path}.{key}", value, "expected true or false")
        elif isinstance(default, (int, float)) and not isinstance(default, bool):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                _fail(source, f"{path}.{key}", value, "expected a number")
            if not math.isfinite(value):
                _fail(source, f"{path}.{key}", value, "must be finite")
            if isinstance(default, int) and not isinstance(value, int):
                _fail(source, f"{path}.{key}", value, "expected an integer")
            value = type(default)(value)
        elif isinstance(default, str) and not isinstance(value, str):
            _fail(source, f"{path}.{key}", value, "expected a string")
        elif isinstance(default, tuple) and default and all(isinstance(v, (int, float)) for v in default):
            if (
                not isinstance(value, list)
                or len(value) != len(default)
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
            ):
                _fail(source, f"{path}.{key}", value, f"expected {len(default)} finite numbers")
            value = tuple(float(v) for v in value)
        elif is_dataclass(default):
            if not isinstance(value, dict):
                _fail(source, f"{path}.{key}", value, "expected a table")
            value = _dataclass_from(type(default), value, source, f"{path}.{key}", base=default)
        kwargs[key] = value
    try:
        return cls(**kwargs) if base is None else replace(base, **kwargs)
    except (ValueError, TypeError) as exc:
        _fail(source, path, table, str(exc))


def _is_real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _reals(v, n: int) -> bool:
    """``v`` is a list of ``n`` finite numbers."""
    return isinstance(v, (list, tuple)) and len(v) == n and all(_is_real(x) for x in v)


def _number(table: dict, key: str, default: float, source: str, path: str, *, positive: bool = False) -> float:
    """A finite number >= 0 (> 0 if ``positive``), or the default when absent."""
    value = table.get(key, default)
    if not _is_real(value) or value < 0 or (positive and value == 0):
        _fail(source, f"{path}.{key}", value, f"expected a finite number {'> 0' if positive else '>= 0'}")
    return float(value)


def _triple(table: dict, key: str, default, source: str, path: str):
    value = table.get(key, default)
    if not _reals(value, 3) or min(value) < 0:
        _fail(source, f"{path}.{key}", value, "expected three finite gains >= 0 [x, y, phi]")
    return tuple(float(v) for v in value)


def _filter(table: dict, key: str, default: FilterSpec, source: str, path: str, rate_hz: float) -> FilterSpec:
    value = table.get(key)
    if value is None:
        spec = default
    elif not isinstance(value, dict):
        _fail(source, f"{path}.{key}", value, "expected a table {order = N, cutoff_hz = F}")
    else:
        spec = _dataclass_from(FilterSpec, value, source, f"{path}.{key}")
    if spec.order > 0 and spec.cutoff_hz >= 0.5 * rate_hz:
        _fail(
            source,
            f"{path}.{key}.cutoff_hz",
            spec.cutoff_hz,
            f"must be below half the control rate ({0.5 * rate_hz} Hz)",
        )
    return spec


def _deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


TOP_LEVEL = {
    "name",
    "description",
    "extends",
    "run",
    "robot",
    "motor",
    "encoder",
    "current_sensor",
    "controller",
    "trajectory",
    "disturbance",
    "profile_overrides",
    "safety",
    "realtime",
    "hardware",
    "fault",
    "acceptance",
}
CONTROLLER_KEYS = {
    "kp",
    "kd",
    "torque_constant",
    "qc_gain",
    "constant_inertia",
    "speed_filter",
    "accel_filter",
    "inertia",
    "nominal_robot",
}


def parse_scenario(doc: dict, source: str, profile: str | None = None) -> Scenario:
    for key in doc:
        if key not in TOP_LEVEL:
            _fail(source, key, doc[key], f"unknown section (known: {', '.join(sorted(TOP_LEVEL))})")
    original = doc
    run_table = _table(doc, "run", source)
    chosen = profile or run_table.get("profile", "paper")
    if chosen not in FIDELITY_PROFILES:
        _fail(source, "run.profile", chosen, f"expected one of {FIDELITY_PROFILES}")
    overrides = _table(doc, "profile_overrides", source)
    for key in overrides:
        if key not in FIDELITY_PROFILES:
            _fail(source, f"profile_overrides.{key}", overrides[key], f"expected one of {FIDELITY_PROFILES}")
        if not isinstance(overrides[key], dict):
            _fail(source, f"profile_overrides.{key}", overrides[key], "expected a table of overrides")
    if chosen in overrides:
        doc = _deep_merge({k: v for k, v in doc.items() if k != "profile_overrides"}, overrides[chosen])
    run = _dataclass_from(RunSettings, {**_table(doc, "run", source), "profile": chosen}, source, "run")
    why = check_controller(run.controller)
    if why is not None:
        _fail(source, "run.controller", run.controller, why)
    for key in ("duration_s", "rate_hz", "max_position_error_m", "max_wheel_speed_rad_s", "substeps"):
        if getattr(run, key) <= 0:
            _fail(source, f"run.{key}", getattr(run, key), "must be > 0")
    if run.duration_s * run.rate_hz < 2:
        _fail(source, "run.duration_s", run.duration_s, f"shorter than two control periods at {run.rate_hz} Hz")
    for key in ("current_calibration_samples", "seed"):
        if getattr(run, key) < 0:
            _fail(source, f"run.{key}", getattr(run, key), "must be >= 0")

    robot = _dataclass_from(WMRParams, _table(doc, "robot", source), source, "robot")
    motor = _dataclass_from(MotorParams, _table(doc, "motor", source), source, "motor")
    encoder = _dataclass_from(EncoderParams, _table(doc, "encoder", source), source, "encoder")
    sensor = _dataclass_from(CurrentSensorParams, _table(doc, "current_sensor", source), source, "current_sensor")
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
        _fail(source, "run", _table(doc, "run", source), str(exc))

    ctl = _table(doc, "controller", source)
    for key in ctl:
        if key not in CONTROLLER_KEYS:
            _fail(source, f"controller.{key}", ctl[key], f"unknown field (known: {', '.join(sorted(CONTROLLER_KEYS))})")
    nominal = _dataclass_from(
        WMRParams,
        {**robot.__dict__, **_table(ctl, "nominal_robot", source, "controller.")},
        source,
        "controller.nominal_robot",
    )
    inertia = _inertia(ctl, nominal, motor, emulator, source)
    realistic = run.profile == "realistic"
    try:
        controller = ControllerConfig(
            rate_hz=run.rate_hz,
            robot=nominal,
            kp=_triple(ctl, "kp", (1.0, 2.0, 1.0), source, "controller"),
            kd=_triple(ctl, "kd", (1.0, 2.0, 1.0), source, "controller"),
            torque_constant=_number(
                ctl, "torque_constant", motor.wheel_torque_constant, source, "controller", positive=True
            ),
            rad_per_count=_rad_per_count(encoder),
            inertia=inertia,
            constant_inertia=_pair(ctl, "constant_inertia", source),
            qc_gain=_number(ctl, "qc_gain", 0.5, source, "controller"),
            speed_filter=_filter(
                ctl,
                "speed_filter",
                REALISTIC_SPEED_FILTER if realistic else FilterSpec(),
                source,
                "controller",
                run.rate_hz,
            ),
            accel_filter=_filter(
                ctl,
                "accel_filter",
                REALISTIC_ACCEL_FILTER if realistic else FilterSpec(),
                source,
                "controller",
                run.rate_hz,
            ),
            afc_mode="algebraic" if run.afc_algebraic else "sampled",
        )
    except (ValueError, TypeError) as exc:
        _fail(source, "controller", ctl, str(exc))

    traj = _waypoint_file(_table(doc, "trajectory", source), source)
    if "kind" not in traj:
        _fail(source, "trajectory.kind", None, "a scenario needs a [trajectory] with a kind")
    try:
        make_trajectory(traj, f"{source}: [trajectory]")
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    dist = doc.get("disturbance", [])
    if isinstance(dist, dict):
        dist = [dist]
    if not isinstance(dist, list):
        _fail(source, "disturbance", dist, "expected [[disturbance]] tables")
    if dist:
        try:
            disturbances.from_mapping(dist, f"{source}: [[disturbance]]")
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    name = doc.get("name", Path(source).stem)
    if not isinstance(name, str):
        _fail(source, "name", name, "expected a string")
    realtime = _dataclass_from(RealtimeSettings, _table(doc, "realtime", source), source, "realtime")
    hardware = _table(doc, "hardware", source)
    backend = hardware.get("backend", "emulator")
    if backend not in BACKENDS or backend == "emulator-threaded":
        _fail(
            source,
            "hardware.backend",
            backend,
            "expected 'emulator' (stepped in lockstep, or threaded on the real-time clock) or "
            "'can+mavlink' (CiA 402 drives over CAN, an IMU over MAVLink)",
        )
    if backend == "can+mavlink":
        from drivers.bus_hardware import BusSettings

        try:
            BusSettings.from_mapping(hardware, source)
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    else:
        for key in hardware:
            if key != "backend":
                _fail(source, f"hardware.{key}", hardware[key], "unknown field (known: backend)")
    try:
        fault_list = faults.from_mappings(doc.get("fault", []), f"{source}: fault")
        accept = criteria.parse(doc.get("acceptance", []), source)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return Scenario(
        name=name,
        source=source,
        description=str(doc.get("description", "")),
        run=run,
        emulator=emulator,
        controller=controller,
        trajectory_spec=traj,
        disturbance_specs=dist,
        safety=_safety(doc, run, motor, source),
        realtime=realtime,
        backend=backend,
        hardware=dict(hardware),
        faults=fault_list,
        acceptance=accept,
        document=original,
    )


#: realistic-profile safety defaults, as fractions of the motor's ratings
FULL_SCALE_RAMP_S = 0.005  #: torque and current may sweep their full range in 5 ms
OVERCURRENT_FRACTION = 1.5  #: a measured current beyond 1.5 x the drive's limit is a fault
STALL_FRACTION = 0.8  #: a stall: above 0.8 x the current limit with the wheel at rest
OVERSPEED_FRACTION = 1.5  #: an encoder moving faster than 1.5 x no-load speed has jumped


def _safety(doc: dict, run: RunSettings, motor: MotorParams, source: str) -> SafetyConfig:
    """``[safety]``: given values, else the motor's ratings (realistic) or off (paper).

    The paper profile's actuators are ideal (torque = command, no current limit), so its
    limits and motion checks are off unless given; the staleness, NaN, e-stop and
    deadline checks are on in both.
    """
    table = _table(doc, "safety", source)
    known = {f.name: f for f in fields(SafetyConfig)}
    values: dict = {}
    for key, value in table.items():
        if key not in known:
            _fail(source, f"safety.{key}", value, f"unknown field (known: {', '.join(sorted(known))})")
        if key in ("stale_periods", "deadline_streak"):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                _fail(source, f"safety.{key}", value, "expected an integer >= 1")
        elif (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or math.isnan(value)
            or value < 0
            or (value == 0 and key != "stall_speed_rad_s")
        ):
            _fail(source, f"safety.{key}", value, "expected a number > 0 (inf: off)")
        values[key] = value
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
        _fail(source, "safety", table, str(exc))


def _waypoint_file(traj: dict, source: str) -> dict:
    """``kind = "waypoints"`` with ``file = "x.csv"``: read x, y rows (relative to the scenario)."""
    if traj.get("kind") != "waypoints" or "file" not in traj:
        return traj
    import csv

    from controller.trajectories import waypoints_from_rows

    name = traj["file"]
    if not isinstance(name, str):
        _fail(source, "trajectory.file", name, "expected a path to a CSV file of x, y rows")
    path = Path(name) if Path(name).is_absolute() else Path(source).resolve().parent / name
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.reader(f) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        _fail(source, "trajectory.file", name, f"cannot read it: {exc.strerror}")
    except UnicodeDecodeError:
        _fail(source, "trajectory.file", name, "not a text (UTF-8) CSV file")
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]  # a header line
    try:
        points = waypoints_from_rows(rows)
    except ValueError as exc:
        _fail(source, "trajectory.file", name, f"{path}: {exc}")
    out = {k: v for k, v in traj.items() if k != "file"}
    out["points"] = [list(p) for p in points]
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _pair(table: dict, key: str, source: str):
    if key not in table:
        return None
    v = table[key]
    if not _reals(v, 2) or min(v) <= 0:
        _fail(source, f"controller.{key}", v, "expected two positive numbers [IN_R, IN_L] in kg m^2")
    return (float(v[0]), float(v[1]))


def _rad_per_count(encoder: EncoderParams) -> float:
    per_rev = encoder.counts_per_rev * (encoder.gear_ratio if encoder.on_motor_shaft else 1.0)
    return 2.0 * math.pi / per_rev


def _inertia(ctl: dict, nominal: WMRParams, motor: MotorParams, emulator: EmulatorConfig, source: str) -> InertiaConfig:
    """The estimator's ranges: Tables 4-5 by default, or derived for this robot.

    ``range = [lo, hi]`` (kg m^2) scales Table 5's layout onto that interval;
    ``derive = [lo, hi]`` scales Table 5's layout onto [lo, hi] times this robot's
    reduced inertia diagonal (Eq. 48 bounds it to 0.4 M <= IN <= 1.4 M).
    """
    table = dict(_table(ctl, "inertia", source, "controller."))
    derive = table.pop("derive", None)
    absolute = table.pop("range", None)
    try:
        cfg = InertiaConfig.from_mapping(table, f"{source}: controller.inertia")
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if absolute is not None:
        if derive is not None:
            _fail(source, "controller.inertia.range", absolute, "give either range or derive, not both")
        if not _reals(absolute, 2) or not 0 < absolute[0] < absolute[1]:
            _fail(source, "controller.inertia.range", absolute, "expected [lo, hi] in kg m^2 with 0 < lo < hi")
        lo, hi = float(absolute[0]), float(absolute[1])
    elif derive is not None:
        if not _reals(derive, 2) or not 0.4 <= derive[0] < derive[1] <= 1.4:
            _fail(source, "controller.inertia.derive", derive, "expected [lo, hi] with 0.4 <= lo < hi <= 1.4 (Eq. 48)")
        extra = motor.reflected_inertia if emulator.profile == "realistic" else 0.0
        m_diag = WMRModel(nominal, extra).m11
        lo, hi = derive[0] * m_diag, derive[1] * m_diag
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
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read it: {exc.strerror}") from None
    base = doc.pop("extends", None)
    if base is None:
        return doc
    if not isinstance(base, str):
        _fail(str(p), "extends", base, "expected the path of a scenario file")
    try:
        base_path = _resolve(base, p.resolve().parent)
    except ScenarioError as exc:
        _fail(str(p), "extends", base, str(exc))
    if base_path.resolve() in chain:
        _fail(str(p), "extends", base, "a scenario cannot extend itself (a cycle of extends)")
    parent = _read_document(base_path, chain + (p.resolve(),))
    traj = parent.get("trajectory")
    if "trajectory" in doc:
        parent.pop("trajectory", None)  # a path is replaced whole, never mixed
    elif isinstance(traj, dict) and isinstance(traj.get("file"), str) and not Path(traj["file"]).is_absolute():
        traj["file"] = str(base_path.resolve().parent / traj["file"])
    return _deep_merge(parent, doc)


def load_scenario(path: str | Path, profile: str | None = None) -> Scenario:
    """Load a scenario by path, or by name from the repository's ``scenarios/``."""
    p = _resolve(path)
    return parse_scenario(_read_document(p), str(p), profile=profile)
