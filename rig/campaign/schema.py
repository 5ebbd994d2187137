"""The campaign file: ``[[entry]]`` tables, validated once at load (pydantic); a
malformed entry is refused with the file, the field and the value.

An entry is one fault, injected one way:

* ``inject = "lockstep"``: ``scenario`` (a name or a path; any kind) with ``faults``,
  its ``[[fault]]`` tables (``drivers.sim.faults``; the kind must inject them), run in
  lockstep for ``duration_s``;
* ``inject = "process"``: ``action``, one of ``rig.campaign.process.ACTIONS`` (kill -9
  of a process, SIGTERM during start-up, ...), with its ``params``.

``expect`` says the outcome: the reason latched (``"none"``: no fault at all), within
how many periods of the injection the safe state is reached (the first zero-torque
period with the fault latched), the exit code, and for the recorder's entries how much
of the recording may be lost (``lost_ms``: the flush window).

Adding a fault is a few lines of the file; a new process action is a function in
``rig.campaign.process`` and its name in ``ACTIONS``.
"""

from __future__ import annotations

import re
import tomllib
from importlib.resources import files
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from drivers.sim import faults as fault_defs
from rig.campaign.process import ACTIONS
from rig.robots import registry
from rig.runtime.safety import REASONS

LAYERS = ("sensor", "plant", "runtime", "bus", "imu", "process", "telemetry", "recorder", "scenario")
TIERS = ("lockstep", "process")
DEFAULT_FILE = Path(str(files("rig.campaign").joinpath("campaign.toml")))  #: package data of rig.campaign


class CampaignError(ValueError):
    """The campaign file is malformed; the message names the file, the field and the value."""


class Expect(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    @property
    def reasons(self) -> tuple:
        """The reasons any of which may latch first (empty: none may)."""
        r = self.reason
        return () if r == "none" else (r,) if isinstance(r, str) else tuple(r)

    #: the reason latched first ("none": no fault), or the reasons any of which may be
    #: (two symptoms of one cause racing: a dead bus server's receive thread or write)
    reason: Literal[REASONS + ("none",)] | list[Literal[REASONS]]  # type: ignore[valid-type]
    within_periods: int | None = Field(default=None, ge=0)
    exit: int = Field(ge=0, le=255)
    lost_ms: float | None = Field(default=None, gt=0)  #: recorder entries: the most of the recording lost
    also: list[Literal[REASONS]] = Field(default_factory=list)  # type: ignore[valid-type]  #: recorded after it


class Entry(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9-]*$")
    layer: Literal[LAYERS]  # type: ignore[valid-type]
    fault: str = Field(min_length=1)  #: what is injected, in words
    inject: Literal[TIERS]  # type: ignore[valid-type]
    scenario: str = "robot-circle"
    duration_s: float | None = Field(default=None, gt=0, le=600)
    faults: list[dict[str, Any]] = Field(default_factory=list)
    action: str | None = None
    params: dict[str, Any] = Field(default_factory=dict)
    expect: Expect

    @model_validator(mode="after")
    def _one_way(self) -> Entry:
        if self.inject == "lockstep":
            if not self.faults:
                raise ValueError("faults: a lockstep entry needs its [[fault]] tables")
            if self.action is not None:
                raise ValueError("action: a lockstep entry injects through its faults, not an action")
        else:
            if self.action not in ACTIONS:
                raise ValueError(f"action: {self.action!r}: expected one of {', '.join(ACTIONS)}")
        return self

    @property
    def tier(self) -> str:
        return self.inject


class Campaign(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    description: str = ""
    entry: list[Entry] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique(self) -> Campaign:
        seen: set[str] = set()
        for e in self.entry:
            if e.id in seen:
                raise ValueError(f"id: {e.id!r} is used twice")
            seen.add(e.id)
        return self


def _where(loc: tuple, doc: Any) -> tuple[str, Any]:
    out, node = "", doc
    for part in loc:
        if isinstance(part, int) and isinstance(node, list) and part < len(node):
            out, node = f"{out}[{part}]", node[part]
        elif isinstance(part, str) and isinstance(node, dict):
            out, node = (f"{out}.{part}" if out else part), node.get(part)
    return out, node


def load_campaign(path: str | Path | None = None) -> Campaign:
    """The campaign file (default ``rig/campaign/campaign.toml``), validated."""
    p = Path(path) if path is not None else DEFAULT_FILE
    try:
        with open(p, "rb") as f:
            doc = tomllib.load(f)
    except OSError as exc:
        raise CampaignError(f"{p}: cannot read it: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{p}: not valid TOML: {exc}") from None
    try:
        campaign = Campaign.model_validate(doc)
    except ValidationError as exc:
        err = exc.errors()[0]
        field, value = _where(tuple(err["loc"]), doc)
        msg = err["msg"].removeprefix("Value error, ")
        if ": " in msg and err["type"] == "value_error":  # "sub.field: why" from a validator
            sub, msg = msg.split(": ", 1)
            if sub.isidentifier():
                node: Any = doc
                for part in err["loc"]:
                    node = node[part] if isinstance(node, (dict, list)) else None  # type: ignore[index]
                field = f"{field}.{sub}" if field else sub
                value = node.get(sub) if isinstance(node, dict) else value
        elif err["type"] == "missing":
            field = ".".join(str(x) if not isinstance(x, int) else f"[{x}]" for x in err["loc"]).replace(".[", "[")
            msg = "required field is missing"
        raise CampaignError(f"{p}: field {field!r}: bad value {value!r}: {msg}") from None
    for i, e in enumerate(campaign.entry):
        if e.inject == "lockstep":
            check_faults(e, str(p), f"entry[{i}].faults")
    return campaign


def check_faults(e: Entry, source: str, where: str) -> tuple:
    """The entry's faults (at ``where`` in the file ``source``), validated, and injected
    by its scenario's kind."""
    try:
        found = fault_defs.from_mappings(e.faults, "HERE")
    except ValueError as exc:  # "HERE[k]: field 'x': ..." -> "source: field 'where[k].x': ..."
        text = re.sub(r"^HERE(\[\d+\]): field '([^']*)'", lambda m: f"{source}: field '{where}{m[1]}.{m[2]}'", str(exc))
        raise CampaignError(text) from None
    kind, _ = registry.find(e.scenario)
    for k, f in enumerate(found):
        if kind.fault_kinds is not None and f.kind not in kind.fault_kinds:
            raise CampaignError(
                f"{source}: field '{where}[{k}].kind': bad value {f.kind!r}: the {kind.name} emulator does not "
                f"inject it (it does: {', '.join(kind.fault_kinds)})"
            )
    return found
