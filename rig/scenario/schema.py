"""The scenario files' schema: pydantic models of their sections, shared by every kind.

A scenario document is validated once, by one model per kind (the WMR's in
``rig.scenario.wmr``, the pendulum's and the arm's built by ``rig.robots.kind`` from
their ``Kind``), and converted to the runtime's frozen dataclasses. The models of a
dataclass's section are built from the dataclass (``section_model``): its fields, its
defaults and the bounds its fields declare (``rig.runtime.bounds``), so a default is
written once, where the dataclass defines it.

Errors are one line, ``ScenarioError``: the file, the dotted field
(``controller.inertia.kind``, ``fault[2].kind``), the value and why, e.g.
``x.toml: field 'run.rate_hz': bad value -5: must be > 0``; an unknown key (at any level,
sections too) says which known one it is close to (``did you mean 'rate_hz'?``).
``json_schema(model)`` is the JSON Schema editors read (``rig scenario schema``).
"""

from __future__ import annotations

import difflib
import inspect
import math
import re
from collections.abc import Callable, Iterable
from dataclasses import fields, is_dataclass, replace
from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, WithJsonSchema, create_model
from pydantic import model_validator as _model_validator
from pydantic_core import PydanticCustomError

from controller.wmr import trajectories
from drivers.can.cia402 import EMCY_CODES
from drivers.sim import disturbances
from drivers.sim import faults as fault_defs
from rig.analysis import criteria
from rig.analysis.metrics import METRIC_NAMES
from rig.runtime.safety import REASONS


class ScenarioError(ValueError):
    """A scenario file is malformed; the message names the file, field and value."""


def fail(source: str, path: str, value: Any, why: str) -> None:
    raise ScenarioError(f"{source}: field {path!r}: bad value {value!r}: {why}")


def _why(text: str, **context: Any) -> PydanticCustomError:
    """A validation error whose message is ``text``; ``key`` and ``value`` in the context
    name a key below the failing location (an unknown field, a bound between two)."""
    return PydanticCustomError("scenario", "{why}", {"why": text, **context})


# ---------------------------------------------------------------- value types
def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _real(allow_inf: bool) -> Callable[[Any], float]:
    def check(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise _why("expected a number")
        if math.isnan(v) or (math.isinf(v) and not allow_inf):
            raise _why("must be finite" if not allow_inf else "expected a number (inf: off)")
        return float(v)

    return check


def _integer(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _why("expected an integer")
    return v


def _flag(v: Any) -> bool:
    if not isinstance(v, bool):
        raise _why("expected true or false")
    return v


def _text(v: Any) -> str:
    if not isinstance(v, str):
        raise _why("expected a string")
    return v


Real = Annotated[float, BeforeValidator(_real(False))]  #: a finite number (an integer too)
RealOrInf = Annotated[float, BeforeValidator(_real(True))]  #: a number, inf allowed (a limit that is off)
Integer = Annotated[int, BeforeValidator(_integer)]
Flag = Annotated[bool, BeforeValidator(_flag)]
Text = Annotated[str, BeforeValidator(_text)]


def numbers(n: int, *, ge: float | None = None, gt: float | None = None, why: str = "") -> Any:
    """``n`` finite numbers (a TOML array), as a tuple of floats; ``ge``/``gt`` bound each."""
    text = why or f"expected {n} finite numbers"

    def check(v: Any) -> tuple[float, ...]:
        if not isinstance(v, (list, tuple)) or len(v) != n or not all(_is_real(x) for x in v):
            raise _why(text)
        if (ge is not None and min(v) < ge) or (gt is not None and min(v) <= gt):
            raise _why(text)
        return tuple(float(x) for x in v)

    item: dict[str, Any] = {"type": "number"}
    if ge is not None:
        item["minimum"] = ge
    if gt is not None:
        item["exclusiveMinimum"] = gt
    schema = {"type": "array", "items": item, "minItems": n, "maxItems": n}
    return Annotated[tuple[float, ...], BeforeValidator(check), WithJsonSchema(schema)]


def choice(values: Iterable[str]) -> Any:
    """One of ``values`` (a ``Literal``: an enum in the JSON Schema)."""
    return Literal[tuple(values)]


# ---------------------------------------------------------------- sections
def _unknown(key: str, known: list[str], what: str) -> str:
    close = difflib.get_close_matches(key, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"unknown {what}{hint} (known: {', '.join(known)})"


class Section(BaseModel):
    """A TOML table: its keys are its fields; an unknown key is refused with the known
    ones it is close to."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "field"  #: what its keys are, in messages

    @_model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            raise _why("expected a table")
        known = list(cls.model_fields)
        for key, value in data.items():
            if key not in known:
                raise PydanticCustomError(
                    "unknown", "{why}", {"why": _unknown(key, known, cls.what), "key": key, "value": value}
                )
        return data


class Document(Section):
    """A scenario file's top level: its keys are sections."""

    what: ClassVar[str] = "section"
    robot_kind: ClassVar[str] = "wmr"  #: the kind whose emulator the document's faults are for


FIELD_PREFIX = "field '"  #: how a dataclass's own check names its field (rig.runtime.bounds.check)
#: section model -> (its dataclass, the instance its defaults are from)
_ORIGIN: dict[type, tuple[type, Any]] = {}


def _value_type(default: Any, meta: dict) -> Any:
    """A field's type from its default (as the dataclass holds it) and its bounds."""
    if "choices" in meta:
        return choice(meta["choices"])
    if isinstance(default, bool):
        return Flag
    if isinstance(default, int):
        return Integer
    if isinstance(default, float):
        return RealOrInf if math.isinf(default) else Real
    if isinstance(default, str):
        return Text
    if isinstance(default, tuple) and default and all(_is_real(v) for v in default):
        return numbers(len(default))
    return Any


def section_model(cls: type, base: Any = None, *, name: str = "", types: dict | None = None) -> type[Section]:
    """The model of a dataclass's table: a field per dataclass field, its default the
    dataclass's (``base``'s, for a table nested in another: the parent's default), its
    type the default's (a nested dataclass a nested table), its bounds the field's
    metadata (``rig.runtime.bounds``). ``types`` overrides a field's type."""
    base = cls() if base is None else base
    defs: dict[str, Any] = {}
    for f in fields(cls):
        if not f.init:
            continue
        default = getattr(base, f.name)
        meta = dict(f.metadata)
        extra = {k: meta[k] for k in ("gt", "ge", "lt", "le") if k in meta}
        doc = meta.get("doc") or None
        if (types or {}).get(f.name) is not None:
            defs[f.name] = ((types or {})[f.name], Field(default=default, description=doc, **extra))
        elif is_dataclass(default) and not isinstance(default, type):
            sub = section_model(type(default), default, name=f"{name or cls.__name__}_{f.name}")
            defs[f.name] = (sub, Field(default_factory=sub, description=doc))
        else:
            defs[f.name] = (_value_type(default, meta), Field(default=default, description=doc, **extra))
    model = create_model(name or cls.__name__, __base__=Section, __doc__=cls.__doc__, **defs)
    _ORIGIN[model] = (cls, base)
    return model


def build(model: Section, source: str, path: str, table: Any, base: Any = None) -> Any:
    """The dataclass of a section model (``section_model``): the fields the file gave
    replace the defaults; the dataclass's own checks (``__post_init__``) name the section."""
    cls, default = _ORIGIN[type(model)]
    base = default if base is None else base
    raw = table if isinstance(table, dict) else {}
    kw = {}
    for key in model.model_fields_set:
        value = getattr(model, key)
        if isinstance(value, Section) and type(value) in _ORIGIN:
            value = build(value, source, f"{path}.{key}", raw.get(key, {}), getattr(base, key))
        kw[key] = value
    try:
        return replace(base, **kw)
    except (ValueError, TypeError) as exc:
        text = str(exc)
        if text.startswith(FIELD_PREFIX):  # the dataclass named its field (rig.runtime.bounds.check's form)
            raise ScenarioError(f"{source}: field '{path}.{text.removeprefix(FIELD_PREFIX)}") from None
        fail(source, path, table, text)


# ---------------------------------------------------------------- [[fault]]
_FAULT_DEFAULTS = {f.name: f.default for f in fields(fault_defs.Fault)}
_FAULT_TYPES: dict[str, tuple[Any, dict]] = {
    "t_start": (Real, {"ge": 0}),
    "duration_s": (RealOrInf, {"gt": 0}),
    "wheel": (choice(fault_defs.WHEELS), {}),
    "sensor": (choice(("encoder", "current")), {}),
    "counts": (Real, {}),
    "current_a": (Real, {}),
    "delay_ms": (Real, {"gt": 0}),
    "node": (Integer, {"ge": 0, "le": 127}),
    "count": (Integer, {"ge": 1, "le": 10**6}),
    "emcy": (choice(EMCY_CODES), {}),
    "garbage_bytes": (Integer, {"ge": 1, "le": 4096}),
    "accel_ms2": (Real, {"gt": 0}),
    "gyro_rad_s": (Real, {}),
}
#: fields a kind needs (every kind: t_start)
_FAULT_REQUIRED = {
    "encoder_jump": ("counts",),
    "current_spike": ("current_a",),
    "can_late": ("delay_ms",),
    "overrun": ("delay_ms", "duration_s"),
    "mavlink_garbage": ("garbage_bytes",),
    "imu_saturation": ("accel_ms2",),
    "imu_gyro_bias": ("gyro_rad_s",),
}


class FaultTable(Section):
    def fault(self) -> fault_defs.Fault:
        return fault_defs.Fault(**{k: getattr(self, k) for k in self.model_fields_set | {"kind"}})

    @_model_validator(mode="after")
    def _nonzero_jump(self) -> FaultTable:
        if getattr(self, "kind", None) == "encoder_jump" and getattr(self, "counts", 0.0) == 0:
            raise _why("expected a non-zero finite number of counts", key="counts", value=0)
        if getattr(self, "kind", None) == "imu_gyro_bias" and getattr(self, "gyro_rad_s", 0.0) == 0:
            raise _why("expected a non-zero finite rate, rad/s", key="gyro_rad_s", value=0)
        return self


def _fault_model(kind: str) -> type[Section]:
    required = ("t_start", *_FAULT_REQUIRED.get(kind, ()))
    defs: dict[str, Any] = {"kind": (Literal[kind], ...)}  # type: ignore[valid-type]
    for key in fault_defs.FIELDS[kind]:
        typ, bounds = _FAULT_TYPES[key]
        defs[key] = (typ, Field(..., **bounds) if key in required else Field(_FAULT_DEFAULTS[key], **bounds))
    return create_model(f"Fault_{kind}", __base__=FaultTable, **defs)


_FAULT_MODELS = {kind: _fault_model(kind) for kind in fault_defs.KINDS}


def fault_list(kinds: Iterable[str]) -> Any:
    """``[[fault]]`` of a robot whose emulator injects ``kinds`` (a table per fault, by ``kind``)."""
    union = Union[tuple(_FAULT_MODELS[k] for k in kinds)]  # noqa: UP007 (a union built at run time)
    return list[Annotated[union, Field(discriminator="kind")]]


# ---------------------------------------------------------------- [[acceptance]]
class _Criterion(Section):
    name: Text = ""  #: shown in rig check's report

    def criterion(self) -> criteria.Criterion:
        params = {k: getattr(self, k) for k in type(self).model_fields if k not in ("kind", "name")}
        return criteria.Criterion(self.kind, {k: v for k, v in params.items() if v is not None})  # type: ignore[attr-defined]


class _Bounded(_Criterion):
    min: Real | None = None
    max: Real | None = None

    @_model_validator(mode="after")
    def _a_bound(self) -> _Bounded:
        if self.min is None and self.max is None:
            raise _why("give a min, a max or both", key="max", value=None)
        return self


class MetricCriterion(_Bounded):
    """A tracking metric within [min, max]."""

    kind: Literal["metric"]
    metric: choice(METRIC_NAMES)  # type: ignore[valid-type]


class LoopCriterion(_Bounded):
    """A loop statistic within [min, max]."""

    kind: Literal["loop"]
    stat: choice(criteria.LOOP_STATS)  # type: ignore[valid-type]


class SettlingCriterion(_Criterion):
    """After after_s, the error stays within band_mm from max_s seconds on."""

    kind: Literal["settling"]
    band_mm: Real = Field(gt=0)
    max_s: Real
    after_s: Real = 0.0


class NoFaultCriterion(_Criterion):
    """The watchdog recorded no fault."""

    kind: Literal["no_fault"]


class FaultCriterion(_Criterion):
    """That fault was recorded within the time after after_s, and the safe state held."""

    kind: Literal["fault"]
    reason: choice(REASONS)  # type: ignore[valid-type]
    after_s: Real = 0.0
    within_s: Real | None = Field(None, gt=0)
    within_periods: Integer | None = Field(None, ge=0)

    @_model_validator(mode="after")
    def _one_window(self) -> FaultCriterion:
        if (self.within_s is None) == (self.within_periods is None):
            raise _why("give exactly one of within_s, within_periods", key="within_s", value=self.within_s)
        return self


_CRITERIA = (MetricCriterion, SettlingCriterion, NoFaultCriterion, FaultCriterion, LoopCriterion)
AcceptanceList = list[Annotated[Union[_CRITERIA], Field(discriminator="kind")]]  # noqa: UP007


# ---------------------------------------------------------------- [trajectory], [[disturbance]]
def _trajectory_model(kinds: tuple[str, ...]) -> type[Section]:
    defs: dict[str, Any] = {"kind": (Literal[kinds], ...)}  # type: ignore[valid-type]
    for key, default in trajectories.kind_fields(kinds[0]).items():
        # the values are the constructors' to check (controller.wmr.trajectories), at load
        required = default is inspect.Parameter.empty and not (kinds[0] == "waypoints" and key == "points")
        defs[key] = (Any, Field(...) if required else Field(None if default is inspect.Parameter.empty else default))
    if kinds[0] == "waypoints":
        defs["file"] = (Text | None, Field(None, description="a CSV file of x, y rows, relative to the scenario"))
    return create_model(f"Trajectory_{kinds[0]}", __base__=Section, **defs)


def _trajectory_union() -> Any:
    groups: dict[str, list[str]] = {}
    for kind in trajectories.KINDS:
        groups.setdefault(trajectories.ALIASES.get(kind, kind), []).append(kind)
    models = tuple(_trajectory_model(tuple(names)) for names in groups.values())
    return Annotated[Union[models], Field(discriminator="kind")]  # noqa: UP007


Trajectory = _trajectory_union()


def _disturbance_model(kind: str) -> type[Section]:
    defs: dict[str, Any] = {"kind": (Literal[kind], ...)}  # type: ignore[valid-type]
    for key in disturbances.FIELDS["slip" if kind == "wheel_slip" else kind]:
        defs[key] = (Any, None)  # its values are drivers.sim.disturbances' to check, at load
    return create_model(f"Disturbance_{kind}", __base__=Section, **defs)


DisturbanceList = list[
    Annotated[Union[tuple(_disturbance_model(k) for k in disturbances.KINDS)], Field(discriminator="kind")]  # noqa: UP007
]


def tables(value: Any) -> Any:
    """An array of tables given as one table (``[fault]`` for ``[[fault]]``): a list of it."""
    return [value] if isinstance(value, dict) else value


# ---------------------------------------------------------------- errors
_BOUND_WORDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}


def _path(loc: tuple, doc: Any, keep_last: bool) -> tuple[str, Any]:
    """The dotted field of a pydantic location in the document (a union's tag, which is
    not a key of the document, left out) and the value there."""
    out, node, tagged = "", doc, None
    for i, part in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(node, dict) and node is not tagged and part == node.get("kind"):
            tagged = node  # the union's tag: the table's kind, not one of its keys
        elif isinstance(part, int) and isinstance(node, list) and part < len(node):
            out, node = f"{out}[{part}]", node[part]
        elif isinstance(part, str) and isinstance(node, dict) and part in node:
            out, node = f"{out}.{part}" if out else part, node[part]
        elif last and keep_last:
            out, node = f"{out}.{part}" if out else str(part), None
    return out, node


def scenario_error(exc: ValidationError, source: str, doc: dict, model: type[Document]) -> ScenarioError:
    """The first of a document's validation errors, in one line."""
    err = exc.errors()[0]
    kind, ctx, loc = err["type"], err.get("ctx") or {}, tuple(err["loc"])
    field, value = _path(loc, doc, keep_last=kind == "missing")
    if "key" in ctx:
        field, value = (f"{field}.{ctx['key']}" if field else ctx["key"]), ctx["value"]
    if kind in ("scenario", "unknown"):
        why = ctx["why"]
    elif kind in _BOUND_WORDS:
        bound = next(iter(ctx.values()))
        why = f"must be {_BOUND_WORDS[kind]} {bound:g}"
    elif kind == "missing":
        why = "required section is missing" if "." not in field and "[" not in field else "required field is missing"
    elif kind in ("model_type", "dict_type", "model_attributes_type"):
        why = "expected a table"
    elif kind == "list_type":
        why = f"expected [[{field}]] tables"
    elif kind == "literal_error":
        why = f"expected one of {ctx['expected']}" + _did_you_mean(value, ctx["expected"])
    elif kind in ("union_tag_invalid", "union_tag_not_found"):
        key = ctx.get("discriminator", "'kind'").strip("'")
        field = f"{field}.{key}"
        value = ctx.get("tag")
        expected = ctx.get("expected_tags", "")
        if value is None:
            why = "required field is missing"
        elif field.startswith("fault") and value in fault_defs.KINDS:
            does = expected.replace("'", "")
            why = f"the {model.robot_kind} emulator does not inject it (it does: {does})"
        else:
            why = f"expected one of {expected}" + _did_you_mean(value, expected)
    else:
        why = err["msg"]
    return ScenarioError(f"{source}: field {field!r}: bad value {value!r}: {why}")


def _did_you_mean(value: Any, expected: str) -> str:
    if not isinstance(value, str):
        return ""
    names = [p.strip().strip("'") for p in expected.replace(" or ", ", ").split(",")]
    close = difflib.get_close_matches(value, names, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def rehomed(exc: ValueError, source: str, path: str) -> ScenarioError:
    """A lower layer's error about a table it was given as source ``HERE`` (its
    message ``HERE<sub>: field 'x': ...``) as the scenario's: ``source: field 'path<sub>.x'``."""
    text = re.sub(r"^HERE([^:]*): field '([^']*)'", lambda m: f"{source}: field '{path}{m[1]}.{m[2]}'", str(exc))
    return ScenarioError(text)


HERE = "HERE"  #: the source a lower layer's loader is given, for ``rehomed``


def validate(model: type[Document], doc: dict, source: str) -> Any:
    """The document as ``model`` (a ``ScenarioError`` naming the first bad field)."""
    try:
        return model.model_validate(doc)
    except ValidationError as exc:
        raise scenario_error(exc, source, doc, model) from None


# ---------------------------------------------------------------- JSON Schema
def json_schema(model: type[BaseModel], title: str) -> dict:
    """``model``'s JSON Schema for editors: with ``extends`` (a file that extends another
    needs none of the sections its base has), infinite defaults (a limit that is off)
    left out, since JSON has no infinity (the description says so)."""
    schema = model.model_json_schema()
    schema["title"] = title
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    # a file as edited may extend another (rig.scenario.wmr._read_document), which may
    # hold its required sections
    schema["properties"]["extends"] = {
        "type": "string",
        "description": "start from another scenario (relative to this file, or a bundled name)",
    }
    required = schema.pop("required", [])
    if required:
        schema["if"] = {"not": {"required": ["extends"]}}
        schema["then"] = {"required": required}

    def clean(node: Any) -> None:
        if isinstance(node, dict):
            d = node.get("default")
            if isinstance(d, float) and not math.isfinite(d):
                del node["default"]
                node["description"] = (node.get("description", "") + " Default: inf (off).").strip()
            for v in node.values():
                clean(v)
        elif isinstance(node, list):
            for v in node:
                clean(v)

    clean(schema)
    return schema
