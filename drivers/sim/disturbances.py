"""Wheel-side disturbances for the virtual plant.

Convention: the plant integrates

    Mbar * ddtheta + V = tau_motor - friction + tau_d

so a disturbance torque ADDS to the wheel torques.  Every disturbance has

* ``torque(t) -> (tau_r, tau_l)``  wheel-side torques, N m (right, left);
* ``traction(t) -> (k_r, k_l)``    traction factors in [0, 1] that the plant
  uses to scale the wheel-to-ground force (1 = full grip; only
  :class:`WheelSlip` changes them).

Times are plant time in s.  Windows are half-open, ``t_start <= t < t_end``.
All classes are immutable, use ``__slots__`` and plain floats.

:func:`from_mapping` builds disturbances from TOML-like tables, e.g.::

    {"kind": "harmonic", "amplitude": 1e4}
    {"kind": "constant", "torque": [0.005, 0.005]}
    {"kind": "step", "t_start": 1.0, "torque": [0.1, 0.0], "t_end": 2.0}
    {"kind": "bump", "t_start": 1.0, "duration": 0.05, "peak": [0.5, 0.0]}
    {"kind": "slip", "wheel": "left", "t_start": 2.0, "t_end": 3.0, "traction": 0.3}
    {"kind": "sum", "terms": [ {...}, {...} ]}      # or just a list of tables
    {"kind": "none"}
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "Disturbance",
    "NoDisturbance",
    "Harmonic",
    "Constant",
    "Step",
    "Bump",
    "Sum",
    "WheelSlip",
    "from_mapping",
    "KINDS",
]

_FULL_TRACTION = (1.0, 1.0)
_ZERO = (0.0, 0.0)


class Disturbance:
    """Base interface: no torque, full traction."""

    __slots__ = ()

    def torque(self, t: float) -> tuple[float, float]:
        """Disturbance torques (right, left) at time ``t`` (s), N m."""
        return _ZERO

    def traction(self, t: float) -> tuple[float, float]:
        """Traction factors (right, left) in [0, 1] at time ``t`` (s)."""
        return _FULL_TRACTION


@dataclass(frozen=True, slots=True)
class NoDisturbance(Disturbance):
    """Zero torque, full traction."""


@dataclass(frozen=True, slots=True)
class Harmonic(Disturbance):
    """``tau = amplitude * (cos(omega t + phase_r), cos(omega t + phase_l))``.

    Defaults are the paper's tau_d = [1e4 cos t, 1e4 cos(t + pi/2)] (paper 000, sec. 7.2).
    """

    amplitude: float = 1e4
    """Torque amplitude, N m."""
    omega: float = 1.0
    """Angular frequency, rad/s."""
    phase_r: float = 0.0
    """Phase of the right-wheel torque, rad."""
    phase_l: float = math.pi / 2
    """Phase of the left-wheel torque, rad."""

    def torque(self, t: float) -> tuple[float, float]:
        wt = self.omega * t
        a = self.amplitude
        return (a * math.cos(wt + self.phase_r), a * math.cos(wt + self.phase_l))


@dataclass(frozen=True, slots=True)
class Constant(Disturbance):
    """Constant torque on each wheel (default: the thesis' [0.005, 0.005] N m)."""

    tau_r: float = 0.005
    """Right-wheel torque, N m."""
    tau_l: float = 0.005
    """Left-wheel torque, N m."""

    def torque(self, t: float) -> tuple[float, float]:
        return (self.tau_r, self.tau_l)


@dataclass(frozen=True, slots=True)
class Step(Disturbance):
    """Torque ``(tau_r, tau_l)`` for ``t_start <= t < t_end``, zero otherwise."""

    t_start: float = 0.0
    """Switch-on time, s."""
    tau_r: float = 0.0
    """Right-wheel torque while on, N m."""
    tau_l: float = 0.0
    """Left-wheel torque while on, N m."""
    t_end: float = math.inf
    """Switch-off time, s (inf = never)."""

    def __post_init__(self) -> None:
        if not self.t_end >= self.t_start:
            raise ValueError(f"Step: field 't_end': bad value {self.t_end!r}: must be >= t_start ({self.t_start!r})")

    def torque(self, t: float) -> tuple[float, float]:
        if self.t_start <= t < self.t_end:
            return (self.tau_r, self.tau_l)
        return _ZERO


@dataclass(frozen=True, slots=True)
class Bump(Disturbance):
    """Half-sine torque pulse (a wheel hitting a bump).

    ``tau = peak * sin(pi (t - t_start) / duration)`` for
    ``t_start <= t < t_start + duration``, zero otherwise.
    """

    t_start: float = 0.0
    """Pulse start, s."""
    duration: float = 0.1
    """Pulse length, s (> 0)."""
    peak_r: float = 0.0
    """Right-wheel peak torque, N m."""
    peak_l: float = 0.0
    """Left-wheel peak torque, N m."""

    def __post_init__(self) -> None:
        if not (self.duration > 0.0 and math.isfinite(self.duration)):
            raise ValueError(f"Bump: field 'duration': bad value {self.duration!r}: must be finite and > 0")

    def torque(self, t: float) -> tuple[float, float]:
        s = t - self.t_start
        if 0.0 <= s < self.duration:
            w = math.sin(math.pi * s / self.duration)
            return (self.peak_r * w, self.peak_l * w)
        return _ZERO


@dataclass(frozen=True, slots=True)
class Sum(Disturbance):
    """Sum of disturbances: torques add, traction factors multiply."""

    terms: tuple[Disturbance, ...] = field(default=())
    """The summed disturbances (any iterable; stored as a tuple)."""

    def __post_init__(self) -> None:
        terms = tuple(self.terms)
        for k, d in enumerate(terms):
            if not isinstance(d, Disturbance):
                raise ValueError(f"Sum: field 'terms[{k}]': bad value {d!r}: not a Disturbance")
        object.__setattr__(self, "terms", terms)

    def torque(self, t: float) -> tuple[float, float]:
        r = 0.0
        l = 0.0
        for d in self.terms:
            a, b = d.torque(t)
            r += a
            l += b
        return (r, l)

    def traction(self, t: float) -> tuple[float, float]:
        r = 1.0
        l = 1.0
        for d in self.terms:
            a, b = d.traction(t)
            r *= a
            l *= b
        return (r, l)


@dataclass(frozen=True, slots=True, init=False)
class WheelSlip(Disturbance):
    """Loss of traction on one wheel during ``t_start <= t < t_end``.

    Not a torque (``torque`` returns (0, 0)); ``traction(t)`` returns the
    factor for the slipping wheel inside the window and 1 elsewhere.  The
    constructor keyword is ``traction``; the value is stored as
    ``traction_factor`` because ``traction`` is the method.
    """

    wheel: str
    """'right' or 'left'."""
    t_start: float
    """Slip window start, s."""
    t_end: float
    """Slip window end, s (inf = never recovers)."""
    traction_factor: float
    """Traction factor of the slipping wheel inside the window, in [0, 1]."""

    def __init__(
        self, wheel: str = "right", t_start: float = 0.0, t_end: float = math.inf, traction: float = 0.3
    ) -> None:
        if wheel not in ("right", "left"):
            raise ValueError(f"WheelSlip: field 'wheel': bad value {wheel!r}: must be 'right' or 'left'")
        if not t_end >= t_start:
            raise ValueError(f"WheelSlip: field 't_end': bad value {t_end!r}: must be >= t_start ({t_start!r})")
        if not 0.0 <= traction <= 1.0:
            raise ValueError(f"WheelSlip: field 'traction': bad value {traction!r}: must be in [0, 1]")
        object.__setattr__(self, "wheel", wheel)
        object.__setattr__(self, "t_start", float(t_start))
        object.__setattr__(self, "t_end", float(t_end))
        object.__setattr__(self, "traction_factor", float(traction))

    def torque(self, t: float) -> tuple[float, float]:
        return _ZERO

    def traction(self, t: float) -> tuple[float, float]:
        if self.t_start <= t < self.t_end:
            if self.wheel == "right":
                return (self.traction_factor, 1.0)
            return (1.0, self.traction_factor)
        return _FULL_TRACTION


# --------------------------------------------------------------------------
# construction from configuration tables
# --------------------------------------------------------------------------

_MISSING: Any = object()


def _err(source: str, fld: str, value: Any, reason: str) -> ValueError:
    return ValueError(f"{source}: field {fld!r}: bad value {value!r}: {reason}")


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _num(
    d: Mapping[str, Any],
    source: str,
    fld: str,
    default: Any = _MISSING,
    *,
    allow_inf: bool = False,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
) -> float:
    if fld not in d:
        if default is _MISSING:
            raise _err(source, fld, None, "required field is missing")
        return default
    v = d[fld]
    if not _is_num(v):
        raise _err(source, fld, v, "expected a number")
    v = float(v)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise _err(source, fld, d[fld], "must be finite")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise _err(source, fld, d[fld], f"must be {'>' if lo_open else '>='} {lo}")
    if hi is not None and v > hi:
        raise _err(source, fld, d[fld], f"must be <= {hi}")
    return v


def _pair(
    d: Mapping[str, Any], source: str, fld: str, fld_r: str, fld_l: str, default: tuple[float, float] | None
) -> tuple[float, float]:
    """Read a (right, left) pair from ``fld`` ([r, l] or one number for both) or ``fld_r``/``fld_l``."""
    if fld in d:
        if fld_r in d or fld_l in d:
            bad = fld_r if fld_r in d else fld_l
            raise _err(source, bad, d[bad], f"give either {fld!r} or {fld_r!r}/{fld_l!r}, not both")
        v = d[fld]
        if _is_num(v):
            x = _num(d, source, fld)
            return (x, x)
        if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or len(v) != 2 or not all(_is_num(x) for x in v):
            raise _err(source, fld, v, "expected [right, left] (two numbers) or one number")
        r, l = float(v[0]), float(v[1])
        if not (math.isfinite(r) and math.isfinite(l)):
            raise _err(source, fld, v, "must be finite")
        return (r, l)
    if fld_r in d or fld_l in d:
        return (_num(d, source, fld_r, 0.0), _num(d, source, fld_l, 0.0))
    if default is None:
        raise _err(source, fld, None, f"required field is missing (or give {fld_r!r}/{fld_l!r})")
    return default


#: the fields each kind's table takes (beside ``kind``)
FIELDS: dict[str, tuple[str, ...]] = {
    "none": (),
    "harmonic": ("amplitude", "omega", "phase_r", "phase_l"),
    "constant": ("torque", "tau_r", "tau_l"),
    "step": ("t_start", "t_end", "torque", "tau_r", "tau_l"),
    "bump": ("t_start", "duration", "peak", "peak_r", "peak_l"),
    "slip": ("wheel", "t_start", "t_end", "traction"),
    "sum": ("terms",),
}


def _check_fields(d: Mapping[str, Any], source: str, kind: str, allowed: Iterable[str]) -> None:
    allowed = ("kind", *allowed)
    for k, v in d.items():
        if k not in allowed:
            raise _err(source, k, v, f"unknown field for kind {kind!r} (allowed: {', '.join(allowed)})")


def _window(d: Mapping[str, Any], source: str, start_required: bool) -> tuple[float, float]:
    t0 = _num(d, source, "t_start", _MISSING if start_required else 0.0)
    t1 = _num(d, source, "t_end", math.inf, allow_inf=True)
    if t1 < t0:
        raise _err(source, "t_end", d["t_end"], f"must be >= t_start ({t0!r})")
    return t0, t1


def _none(d: Mapping[str, Any], source: str) -> Disturbance:
    _check_fields(d, source, "none", FIELDS["none"])
    return NoDisturbance()


def _harmonic(d: Mapping[str, Any], source: str) -> Disturbance:
    _check_fields(d, source, "harmonic", FIELDS["harmonic"])
    return Harmonic(
        amplitude=_num(d, source, "amplitude", 1e4),
        omega=_num(d, source, "omega", 1.0),
        phase_r=_num(d, source, "phase_r", 0.0),
        phase_l=_num(d, source, "phase_l", math.pi / 2),
    )


def _constant(d: Mapping[str, Any], source: str) -> Disturbance:
    _check_fields(d, source, "constant", FIELDS["constant"])
    r, l = _pair(d, source, "torque", "tau_r", "tau_l", (0.005, 0.005))
    return Constant(r, l)


def _step(d: Mapping[str, Any], source: str) -> Disturbance:
    _check_fields(d, source, "step", FIELDS["step"])
    t0, t1 = _window(d, source, start_required=True)
    r, l = _pair(d, source, "torque", "tau_r", "tau_l", None)
    return Step(t0, r, l, t1)


def _bump(d: Mapping[str, Any], source: str) -> Disturbance:
    _check_fields(d, source, "bump", FIELDS["bump"])
    t0 = _num(d, source, "t_start")
    dur = _num(d, source, "duration", lo=0.0, lo_open=True)
    r, l = _pair(d, source, "peak", "peak_r", "peak_l", None)
    return Bump(t0, dur, r, l)


def _slip(d: Mapping[str, Any], source: str) -> Disturbance:
    _check_fields(d, source, "slip", FIELDS["slip"])
    if "wheel" not in d:
        raise _err(source, "wheel", None, "required field is missing ('right' or 'left')")
    wheel = d["wheel"]
    if wheel not in ("right", "left"):
        raise _err(source, "wheel", wheel, "must be 'right' or 'left'")
    t0, t1 = _window(d, source, start_required=True)
    k = _num(d, source, "traction", 0.3, lo=0.0, hi=1.0)
    return WheelSlip(wheel, t0, t1, traction=k)


def _sum(d: Mapping[str, Any], source: str) -> Disturbance:
    _check_fields(d, source, "sum", FIELDS["sum"])
    terms = d.get("terms", _MISSING)
    if terms is _MISSING:
        raise _err(source, "terms", None, "required field is missing (a list of tables)")
    if isinstance(terms, (str, bytes, Mapping)) or not isinstance(terms, Sequence):
        raise _err(source, "terms", terms, "expected a list of tables")
    return Sum(tuple(from_mapping(t, f"{source}.terms[{k}]") for k, t in enumerate(terms)))


KINDS = {
    "none": _none,
    "harmonic": _harmonic,
    "constant": _constant,
    "step": _step,
    "bump": _bump,
    "slip": _slip,
    "wheel_slip": _slip,
    "sum": _sum,
}
"""Accepted ``kind`` values of :func:`from_mapping`."""


def from_mapping(d: Mapping[str, Any] | Sequence[Mapping[str, Any]], source: str) -> Disturbance:
    """Build a disturbance from a TOML-like table, or a :class:`Sum` from a list of tables.

    ``source`` names where the table came from (e.g. ``"scenario.toml:disturbance"``)
    and prefixes every error: ``ValueError("{source}: field 'x': bad value ...: reason")``.
    List items are reported as ``{source}[i]``.
    """
    if isinstance(d, Mapping):
        if "kind" not in d:
            raise _err(source, "kind", None, f"required field is missing (one of: {', '.join(KINDS)})")
        kind = d["kind"]
        builder = KINDS.get(kind) if isinstance(kind, str) else None
        if builder is None:
            raise _err(source, "kind", kind, f"unknown disturbance kind (one of: {', '.join(KINDS)})")
        return builder(d, source)
    if isinstance(d, Sequence) and not isinstance(d, (str, bytes)):
        return Sum(tuple(from_mapping(t, f"{source}[{k}]") for k, t in enumerate(d)))
    raise _err(source, "disturbance", d, "expected a table (mapping) or a list of tables")
