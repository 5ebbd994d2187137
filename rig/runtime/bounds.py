"""Bounds on a configuration dataclass's fields, declared once beside their defaults.

``bound(default, gt=0)`` is a ``dataclasses.field`` whose metadata carries the bounds
(``gt``, ``ge``, ``lt``, ``le``) or the allowed values (``choices``); ``check(obj)``
enforces them in the dataclass's ``__post_init__`` (a run-time invariant), and the
scenario schema (``rig.scenario.schema``) turns the same metadata into its pydantic
constraints and JSON Schema. No imports beyond the standard library: the runtime's
modules use it.
"""

from __future__ import annotations

import math
from dataclasses import field, fields
from typing import Any

BOUNDS = ("gt", "ge", "lt", "le")
_OPS = {"gt": (">", float.__gt__), "ge": (">=", float.__ge__), "lt": ("<", float.__lt__), "le": ("<=", float.__le__)}


def bound(default: Any, *, choices: tuple | None = None, doc: str = "", **limits: float) -> Any:
    """A dataclass field with its default and its bounds (``gt``, ``ge``, ``lt``, ``le``)
    or allowed values (``choices``)."""
    unknown = set(limits) - set(BOUNDS)
    if unknown:
        raise TypeError(f"bound(): unknown limits {sorted(unknown)}")
    meta: dict[str, Any] = dict(limits)
    if choices is not None:
        meta["choices"] = tuple(choices)
    if doc:
        meta["doc"] = doc
    return field(default=default, metadata=meta)


def violation(value: Any, meta: dict) -> str | None:
    """Why ``value`` breaks the bounds in ``meta`` (None: it keeps them)."""
    if "choices" in meta:
        return None if value in meta["choices"] else f"expected one of {', '.join(map(repr, meta['choices']))}"
    for key in BOUNDS:
        if key in meta:
            sign, op = _OPS[key]
            if not (isinstance(value, (int, float)) and not math.isnan(value) and op(float(value), float(meta[key]))):
                return f"must be {sign} {meta[key]:g}"
    return None


def check(obj: Any) -> None:
    """Raise ValueError naming the first field of ``obj`` whose value breaks its bounds,
    or is not of its default's type (a number for a float, an integer for an int)."""
    for f in fields(obj):
        v = getattr(obj, f.name)
        kind = type(f.default)
        if kind is float and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise ValueError(f"field {f.name!r}: bad value {v!r}: expected a number")
        if kind is int and (isinstance(v, bool) or not isinstance(v, int)):
            raise ValueError(f"field {f.name!r}: bad value {v!r}: expected an integer")
        why = violation(v, dict(f.metadata))
        if why is not None:
            raise ValueError(f"field {f.name!r}: bad value {v!r}: {why}")
