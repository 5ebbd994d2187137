"""Reference trajectories for the tracked point C of the WMR and its heading.

Every trajectory has ``sample(t) -> Reference`` and ``duration`` (s).  ``Reference`` holds
the position of point C (m), the heading ``phi`` (rad, continuous/unwrapped) and their
first and second time derivatives, as plain floats.  Everything here is pure math on
``math`` floats so it can be called at 1 kHz.

Paths (papers 000 section 7, Fig. 13 missing; thesis 001 chapter 5):

* :class:`Circle` -- a constant-speed circle after a smooth speed ramp (the rig's circle).
* :class:`ThesisCircle` -- the thesis's circle exactly as its Tables 5.1-5.4 show it.
* :class:`Leaf` -- the thesis's "leaf", identified from Tables 5.6-5.9 (see its docstring).
* :class:`Waypoints` / :class:`Zigzag` -- polylines with sharp corners, driven
  stop-turn-go (paper 000's zigzag).

A start from rest matters (docs/papers.md): if the reference starts at full speed while
the robot stands still, the start transient dominates every mean error.  The rig's paths
therefore use :class:`ArcLengthProfile`, a C2 arc-length profile s(t) whose speed ramps
up (and down) along a raised cosine, so velocity and acceleration start at zero and the
acceleration is continuous.
"""

from __future__ import annotations

import bisect
import inspect
import math
from collections.abc import Sequence
from typing import Any, NamedTuple

__all__ = [
    "Reference",
    "ArcLengthProfile",
    "Circle",
    "ThesisCircle",
    "Leaf",
    "Waypoints",
    "Zigzag",
    "waypoints_from_rows",
    "make_trajectory",
    "kind_fields",
    "KINDS",
    "ALIASES",
]

_TWO_PI = 2.0 * math.pi


class Reference(NamedTuple):
    """Reference of point C at one instant (SI units; phi in rad, unwrapped)."""

    x: float
    y: float
    phi: float
    dx: float
    dy: float
    dphi: float
    ddx: float
    ddy: float
    ddphi: float


class _FieldError(ValueError):
    """A ValueError that knows which constructor field was bad (for make_trajectory)."""

    def __init__(self, field: str, value: Any, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"field {field!r}: bad value {value!r}: {reason}")


def _real(
    field: str,
    value: Any,
    *,
    low: float | None = None,
    low_open: bool = False,
    high: float | None = None,
    high_open: bool = False,
    allow_inf: bool = False,
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _FieldError(field, value, "must be a number")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise _FieldError(field, value, "must be finite")
    if low is not None and (v <= low if low_open else v < low):
        raise _FieldError(field, value, f"must be {'>' if low_open else '>='} {low:g}")
    if high is not None and (v >= high if high_open else v > high):
        raise _FieldError(field, value, f"must be {'<' if high_open else '<='} {high:g}")
    return v


def _point(field: str, value: Any) -> tuple[float, float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise _FieldError(field, value, "must be a pair [x, y]")
    try:
        return (_real(field, value[0]), _real(field, value[1]))
    except _FieldError as exc:
        raise _FieldError(field, value, exc.reason) from None


# --------------------------------------------------------------------------- profiles


class ArcLengthProfile:
    """C2 arc-length profile s(t): ramp up, cruise, optional ramp down to rest.

    Starting at rest at ``t0``, the speed rises along a raised cosine
    v = V (1 - cos(pi tau / T)) / 2 over ``ramp_s`` = T seconds (so the acceleration is 0
    at both ends of the ramp and continuous everywhere; the jerk is not), cruises at V,
    and, if ``ramp_down``, falls along the mirrored raised cosine to stop exactly at
    ``length``.  Each ramp covers V T / 2.  If ``length`` is too short to reach V
    (length < V T with ramp down, V T / 2 without) the peak speed is lowered to fit
    (``peak_speed``): the profile keeps its ramp durations, it does not shorten them.
    ``length=math.inf`` cruises for ever (``ramp_down`` is then ignored).
    ``ramp_s=0`` gives a speed step (infinite acceleration at t0: only for
    reproducing papers that do so).  Before t0: s = 0; after ``t_end``: s = length.
    """

    __slots__ = ("length", "speed", "ramp_s", "ramp_down", "t0", "peak_speed", "t_cruise_end", "t_end", "_ramp_len")

    def __init__(self, length: float, speed: float, ramp_s: float = 2.0, ramp_down: bool = True, t0: float = 0.0):
        self.length = _real("length", length, low=0.0, low_open=True, allow_inf=True)
        self.speed = _real("speed", speed, low=0.0, low_open=True)
        self.ramp_s = _real("ramp_s", ramp_s, low=0.0)
        self.t0 = _real("t0", t0)
        self.ramp_down = bool(ramp_down) and not math.isinf(self.length)
        T = self.ramp_s
        v = self.speed
        if not math.isinf(self.length) and T > 0.0:
            need = v * T if self.ramp_down else v * T / 2.0
            if need > self.length:
                v = self.length / T if self.ramp_down else 2.0 * self.length / T
        self.peak_speed = v
        self._ramp_len = v * T / 2.0
        if math.isinf(self.length):
            self.t_cruise_end = math.inf
            self.t_end = math.inf
        else:
            cruise_len = self.length - self._ramp_len * (2.0 if self.ramp_down else 1.0)
            cruise_len = max(cruise_len, 0.0)
            self.t_cruise_end = self.t0 + T + cruise_len / v
            self.t_end = self.t_cruise_end + (T if self.ramp_down else 0.0)

    @property
    def duration(self) -> float:
        """Time from t0 to rest at the end (inf for an endless profile)."""
        return self.t_end - self.t0

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(s, ds/dt, d2s/dt2) at time t."""
        tau = t - self.t0
        if tau <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= self.t_end:
            return self.length, 0.0, 0.0
        T = self.ramp_s
        V = self.peak_speed
        if tau < T:  # ramp up
            w = math.pi / T
            return (
                0.5 * V * (tau - math.sin(w * tau) / w),
                0.5 * V * (1.0 - math.cos(w * tau)),
                0.5 * V * w * math.sin(w * tau),
            )
        if t < self.t_cruise_end:  # cruise
            return self._ramp_len + V * (tau - T), V, 0.0
        # ramp down: mirror image of the ramp up, measured back from the end
        r = self.t_end - t
        if T <= 0.0:
            return self.length, 0.0, 0.0
        w = math.pi / T
        return (
            self.length - 0.5 * V * (r - math.sin(w * r) / w),
            0.5 * V * (1.0 - math.cos(w * r)),
            -0.5 * V * w * math.sin(w * r),
        )


def _phase(t: float, rate: float, t_offset: float, profile: ArcLengthProfile | None):
    """Parameter theta(t) with its derivatives: linear in t (thesis) or ramped."""
    if profile is None:
        return rate * (t - t_offset), rate, 0.0
    return profile(t)


# --------------------------------------------------------------------------- circles


class Circle:
    """The rig's circle: radius R about ``center``, constant ``speed`` after a ramp.

    Arc length follows :class:`ArcLengthProfile` (``ramp_s`` up; if ``ramp_down``, down to
    rest after ``laps`` laps), starting at ``t0`` from angle ``start_angle`` (rad),
    counter-clockwise if ``ccw``.  Heading = tangent = angle +- pi/2 (also at rest).
    """

    def __init__(
        self,
        radius: float,
        speed: float,
        center: tuple[float, float] = (0.0, 0.0),
        start_angle: float = 0.0,
        ccw: bool = True,
        ramp_s: float = 2.0,
        laps: float = 1.0,
        t0: float = 0.0,
        ramp_down: bool = True,
    ):
        self.radius = _real("radius", radius, low=0.0, low_open=True)
        self.center = _point("center", center)
        self.start_angle = _real("start_angle", start_angle)
        if not isinstance(ccw, bool):
            raise _FieldError("ccw", ccw, "must be true or false")
        self.ccw = ccw
        self.laps = _real("laps", laps, low=0.0, low_open=True)
        self.profile = ArcLengthProfile(_TWO_PI * self.radius * self.laps, speed, ramp_s, ramp_down, t0)
        self.speed = self.profile.speed
        self.ramp_s = self.profile.ramp_s
        self.t0 = self.profile.t0

    @property
    def duration(self) -> float:
        return self.profile.t_end

    def sample(self, t: float) -> Reference:
        s, v, a = self.profile(t)
        R = self.radius
        sg = 1.0 if self.ccw else -1.0
        ang = self.start_angle + sg * s / R
        w = sg * v / R
        al = sg * a / R
        c = math.cos(ang)
        sn = math.sin(ang)
        return Reference(
            self.center[0] + R * c,
            self.center[1] + R * sn,
            ang + sg * 0.5 * math.pi,
            -R * sn * w,
            R * c * w,
            w,
            -R * c * w * w - R * sn * al,
            -R * sn * w * w + R * c * al,
            al,
        )


class ThesisCircle:
    """The thesis's circle (001, Tables 5.1-5.4), as its reference columns show it.

    x = R cos(theta), y = R sin(theta), theta = rate (t - t_offset) (rate in deg/s,
    converted to rad), with R = 4 m, 1 deg/s and t_offset = 1 s: e.g. x(7 s) = 4 cos 6 deg =
    3.978088, y(46 s) = 4 sin 45 deg = 2.828427.  The formula is applied for all t,
    so at t = 0 the reference is already moving, at angle -1 deg: the thesis does not
    ramp.  ``ramp_s > 0`` (not the thesis) instead holds the reference at angle 0 until
    t_offset and ramps the angular rate up over ramp_s seconds (raised cosine), which
    shifts the tables' values.  Counter-clockwise; heading = theta + pi/2.
    ``duration`` defaults to the thesis's 360 s run (001 section 4.7).
    """

    def __init__(
        self,
        radius: float = 4.0,
        rate_deg_s: float = 1.0,
        t_offset: float = 1.0,
        ramp_s: float = 0.0,
        duration: float = 360.0,
        center: tuple[float, float] = (0.0, 0.0),
    ):
        self.radius = _real("radius", radius, low=0.0, low_open=True)
        self.rate_deg_s = _real("rate_deg_s", rate_deg_s, low=0.0, low_open=True)
        self.t_offset = _real("t_offset", t_offset)
        self.ramp_s = _real("ramp_s", ramp_s, low=0.0)
        self.duration = _real("duration", duration, low=0.0, low_open=True)
        self.center = _point("center", center)
        self._rate = math.radians(self.rate_deg_s)
        self._profile = (
            ArcLengthProfile(math.inf, self._rate, self.ramp_s, False, self.t_offset) if self.ramp_s > 0.0 else None
        )

    def sample(self, t: float) -> Reference:
        th, w, al = _phase(t, self._rate, self.t_offset, self._profile)
        R = self.radius
        c = math.cos(th)
        sn = math.sin(th)
        return Reference(
            self.center[0] + R * c,
            self.center[1] + R * sn,
            th + 0.5 * math.pi,
            -R * sn * w,
            R * c * w,
            w,
            -R * c * w * w - R * sn * al,
            -R * sn * w * w + R * c * al,
            al,
        )


# --------------------------------------------------------------------------- leaf


class Leaf:
    """The thesis's "leaf" (001 section 5.3; its Figure 5.8 is missing).

    Identified from the reference columns of Tables 5.6-5.9:

        x = a (cos theta + cos^3 theta),  y = a (cos theta + sin^3 theta),
        theta = rate (t - t_offset),  a = 4 m, rate = 1 deg/s, t_offset = 1 s

    (the same time base as the thesis circle).  It reproduces all 16 tabulated reference
    values; the tables truncate (not round) the digits: 0 <= formula - table < 1e-5 for
    the 5-decimal columns (x(4..7 s) = 7.97809 ... 7.91270, x(14..17 s) = 7.59773 ...
    7.39796, y(21..24 s) = 3.91880 ... 3.92063) and < 1e-3 for the 3-decimal column
    y(4..7 s) = 3.995 ... 3.982.  Table 5.10's PD x entry follows from Table 5.6 the
    same way as the circle's.

    The curve is closed (period 360 deg) with two sharp tips, cusps at (8, 4)
    (theta = 0) and (-8, -4) (theta = 180 deg): dP/dtheta = a sin(theta) u(theta) with
    u = (-(1 + 3 cos^2), 3 sin cos - 1), which never vanishes.  So the speed is zero at
    the tips and the direction of travel reverses there.  With t_offset = 1 s (the
    thesis) the reference approaches the tip for t < 1 s and leaves it after; a rig run
    should use ``t_offset=0`` to start at rest at the tip (speed grows linearly from 0;
    the acceleration steps from 0 to a sqrt(17) rate^2, 5 mm/s^2 at 1 deg/s).

    heading:
      * ``"travel"`` (default): phi = direction of travel = atan2(dy, dx) wherever the
        speed is > 0; it jumps by pi at each tip (where the speed is 0), so phi is only
        piecewise smooth: a controller that tracks phi must turn on the spot there.
      * ``"tangent"``: phi = the direction of u, continuous and smooth everywhere; the
        robot then drives forward for sin(theta) > 0 and backward for sin(theta) < 0.
    At a tip itself, "travel" uses the direction the reference leaves in.

    ``ramp_s > 0`` (not the thesis) holds theta = 0 until t_offset and ramps the rate up.
    ``duration`` defaults to the thesis's 360 s.
    """

    def __init__(
        self,
        scale: float = 4.0,
        rate_deg_s: float = 1.0,
        t_offset: float = 1.0,
        ramp_s: float = 0.0,
        duration: float = 360.0,
        center: tuple[float, float] = (0.0, 0.0),
        heading: str = "travel",
    ):
        self.scale = _real("scale", scale, low=0.0, low_open=True)
        self.rate_deg_s = _real("rate_deg_s", rate_deg_s, low=0.0, low_open=True)
        self.t_offset = _real("t_offset", t_offset)
        self.ramp_s = _real("ramp_s", ramp_s, low=0.0)
        self.duration = _real("duration", duration, low=0.0, low_open=True)
        self.center = _point("center", center)
        if heading not in ("travel", "tangent"):
            raise _FieldError("heading", heading, "must be 'travel' or 'tangent'")
        self.heading = heading
        self._rate = math.radians(self.rate_deg_s)
        self._profile = (
            ArcLengthProfile(math.inf, self._rate, self.ramp_s, False, self.t_offset) if self.ramp_s > 0.0 else None
        )

    @property
    def tips(self) -> list[tuple[float, float]]:
        """The two sharp tips (cusps) of the leaf."""
        a = self.scale
        cx, cy = self.center
        return [(cx + 2.0 * a, cy + a), (cx - 2.0 * a, cy - a)]

    def point(self, theta: float) -> tuple[float, float]:
        """Position on the leaf at parameter theta (rad), for plotting."""
        a = self.scale
        c = math.cos(theta)
        s = math.sin(theta)
        return (self.center[0] + a * (c + c**3), self.center[1] + a * (c + s**3))

    def sample(self, t: float) -> Reference:
        th, w, al = _phase(t, self._rate, self.t_offset, self._profile)
        a = self.scale
        c = math.cos(th)
        s = math.sin(th)
        # derivatives with respect to theta
        px1 = -a * s * (1.0 + 3.0 * c * c)
        py1 = a * s * (3.0 * s * c - 1.0)
        px2 = -a * c - 3.0 * a * c * (c * c - 2.0 * s * s)  # d/dth of -a(s + 3 s c^2)
        py2 = -a * c + 3.0 * a * s * (2.0 * c * c - s * s)  # d/dth of a(-c + 3 s^2 c)
        # tangent direction u and its angle (u_x <= -1 < 0: atan is continuous)
        ux = -(1.0 + 3.0 * c * c)
        uy = 3.0 * s * c - 1.0
        ux1 = 6.0 * c * s
        uy1 = 3.0 * math.cos(2.0 * th)
        ux2 = 6.0 * math.cos(2.0 * th)
        uy2 = -6.0 * math.sin(2.0 * th)
        phi_u = math.pi + math.atan(uy / ux)
        num = ux * uy1 - uy * ux1
        den = ux * ux + uy * uy
        dnum = ux * uy2 - uy * ux2
        dden = 2.0 * (ux * ux1 + uy * uy1)
        phi1 = num / den
        phi2 = (dnum * den - num * dden) / (den * den)
        phi = phi_u
        if self.heading == "travel":
            # travel along +u where sin(theta) > 0 (rate > 0), along -u where < 0;
            # at a tip, the side the reference moves into
            sth = s
            if abs(sth) < 1e-15:
                sth = 1.0 if math.cos(th) > 0.0 else -1.0
            if w < 0.0:
                sth = -sth
            if sth < 0.0:
                phi = phi_u - math.pi
        return Reference(
            self.center[0] + a * (c + c**3),
            self.center[1] + a * (c + s**3),
            phi,
            px1 * w,
            py1 * w,
            phi1 * w,
            px2 * w * w + px1 * al,
            py2 * w * w + py1 * al,
            phi2 * w * w + phi1 * al,
        )


# --------------------------------------------------------------------------- polylines


def waypoints_from_rows(rows: Any) -> list[tuple[float, float]]:
    """Validate rows of [x, y] (e.g. parsed from CSV or TOML) into a waypoint list.

    Raises ValueError naming the row index and value for a row that is not a pair of
    finite numbers or repeats the previous point, and for fewer than 2 points.
    Numeric strings (as read from CSV) are accepted.
    """
    if isinstance(rows, (str, bytes)) or not isinstance(rows, Sequence):
        raise ValueError(f"waypoints: bad value {rows!r}: must be a list of [x, y] rows")
    pts: list[tuple[float, float]] = []
    for i, row in enumerate(rows):
        if isinstance(row, (str, bytes)) or not isinstance(row, Sequence) or len(row) != 2:
            raise ValueError(f"waypoint row {i}: bad value {row!r}: must be a pair [x, y]")
        xy = []
        for v in row:
            if isinstance(v, bool):
                raise ValueError(f"waypoint row {i}: bad value {row!r}: not a number")
            try:
                f = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"waypoint row {i}: bad value {row!r}: not a number") from None
            if not math.isfinite(f):
                raise ValueError(f"waypoint row {i}: bad value {row!r}: not finite")
            xy.append(f)
        p = (xy[0], xy[1])
        if pts and p == pts[-1]:
            raise ValueError(f"waypoint row {i}: bad value {row!r}: repeats the previous point")
        pts.append(p)
    if len(pts) < 2:
        raise ValueError(f"waypoints: bad value {rows!r}: need at least 2 points, got {len(pts)}")
    return pts


def _wrap_pi(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    a = math.fmod(a + math.pi, _TWO_PI)
    if a <= 0.0:
        a += _TWO_PI
    return a - math.pi


class Waypoints:
    """A polyline through ``points``, driven stop-turn-go.

    Along each segment the arc length follows a rest-to-rest :class:`ArcLengthProfile`
    (ramps of ``ramp_s``, cruise ``speed``; short segments get a lower peak speed), so
    the reference stops at every corner: a sharp corner cannot be taken at speed.  At
    each corner the position holds while the heading turns to the next segment's
    direction over ``turn_s`` seconds along the shortest way (a rest-to-rest raised-cosine
    rate profile, two ramps of turn_s / 2: phi, dphi and ddphi continuous).  A corner
    without a change of direction gets no turn.  ``turn_s = 0`` makes the heading jump.
    The robot starts aligned with the first segment, unless ``initial_heading`` (rad)
    is given, which adds a turn before the first segment.  ``t0`` delays the start.
    """

    def __init__(
        self,
        points: Sequence[Sequence[float]],
        speed: float,
        ramp_s: float = 2.0,
        turn_s: float = 2.0,
        initial_heading: float | None = None,
        t0: float = 0.0,
    ):
        try:
            self.waypoints = waypoints_from_rows(points)
        except ValueError as exc:
            raise _FieldError("points", points, str(exc)) from None
        self.speed = _real("speed", speed, low=0.0, low_open=True)
        self.ramp_s = _real("ramp_s", ramp_s, low=0.0)
        self.turn_s = _real("turn_s", turn_s, low=0.0)
        self.t0 = _real("t0", t0)
        if initial_heading is not None:
            initial_heading = _real("initial_heading", initial_heading)
        # phases: (t_start, kind, data)
        self._starts: list[float] = []
        self._phases: list[tuple] = []
        t = self.t0
        p0 = self.waypoints[0]
        first_dir = math.atan2(self.waypoints[1][1] - p0[1], self.waypoints[1][0] - p0[0])
        phi = first_dir if initial_heading is None else initial_heading
        self.initial_heading = phi
        for k in range(len(self.waypoints) - 1):
            a = self.waypoints[k]
            b = self.waypoints[k + 1]
            dx = b[0] - a[0]
            dy = b[1] - a[1]
            length = math.hypot(dx, dy)
            direction = phi + _wrap_pi(math.atan2(dy, dx) - phi)  # unwrapped
            delta = direction - phi
            if delta != 0.0:
                if self.turn_s > 0.0:
                    prof = ArcLengthProfile(abs(delta), 2.0 * abs(delta) / self.turn_s, self.turn_s / 2.0, True, t)
                    self._starts.append(t)
                    self._phases.append(("turn", a, phi, math.copysign(1.0, delta), prof))
                    t = prof.t_end
                phi = direction
            prof = ArcLengthProfile(length, self.speed, self.ramp_s, True, t)
            self._starts.append(t)
            self._phases.append(("drive", a, phi, (dx / length, dy / length), prof))
            t = prof.t_end
        self._t_end = t
        self._final = Reference(self.waypoints[-1][0], self.waypoints[-1][1], phi, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def duration(self) -> float:
        return self._t_end

    @property
    def corner_times(self) -> list[float]:
        """Times at which the reference reaches each waypoint (the first: t0)."""
        out = [self.t0]
        for kind, _a, _phi, _d, prof in self._phases:
            if kind == "drive":
                out.append(prof.t_end)
        return out

    def sample(self, t: float) -> Reference:
        if t >= self._t_end:
            return self._final
        i = bisect.bisect_right(self._starts, t) - 1
        if i < 0:
            i = 0
        kind, a, phi, d, prof = self._phases[i]
        s, v, acc = prof(t)
        if kind == "turn":
            sg = d
            return Reference(a[0], a[1], phi + sg * s, 0.0, 0.0, sg * v, 0.0, 0.0, sg * acc)
        ux, uy = d
        return Reference(a[0] + ux * s, a[1] + uy * s, phi, ux * v, uy * v, 0.0, ux * acc, uy * acc, 0.0)


class Zigzag(Waypoints):
    """Paper 000's zigzag (Fig. 13 missing): ``n_segments`` straight segments of
    ``segment_length`` whose directions alternate heading0 + angle, heading0 - angle
    (angle in degrees, 0 < angle < 90), from ``start``; driven stop-turn-go as
    :class:`Waypoints` (each corner turns the heading by 2 angle).  ``waypoints`` holds
    the corners for plotting.
    """

    def __init__(
        self,
        segment_length: float,
        angle_deg: float,
        n_segments: int,
        speed: float,
        ramp_s: float = 2.0,
        turn_s: float = 2.0,
        start: tuple[float, float] = (0.0, 0.0),
        heading0: float = 0.0,
        t0: float = 0.0,
    ):
        self.segment_length = _real("segment_length", segment_length, low=0.0, low_open=True)
        self.angle_deg = _real("angle_deg", angle_deg, low=0.0, low_open=True, high=90.0, high_open=True)
        if isinstance(n_segments, bool) or not isinstance(n_segments, int) or n_segments < 1:
            raise _FieldError("n_segments", n_segments, "must be an integer >= 1")
        self.n_segments = n_segments
        self.heading0 = _real("heading0", heading0)
        x, y = _point("start", start)
        pts = [(x, y)]
        ang = math.radians(self.angle_deg)
        for k in range(n_segments):
            h = self.heading0 + (ang if k % 2 == 0 else -ang)
            x += self.segment_length * math.cos(h)
            y += self.segment_length * math.sin(h)
            pts.append((x, y))
        super().__init__(pts, speed, ramp_s, turn_s, None, t0)


# --------------------------------------------------------------------------- factory

_KINDS: dict[str, tuple[type, set[str]]] = {
    "circle": (Circle, {"radius", "speed", "center", "start_angle", "ccw", "ramp_s", "laps", "t0", "ramp_down"}),
    "thesis_circle": (ThesisCircle, {"radius", "rate_deg_s", "t_offset", "ramp_s", "duration", "center"}),
    "leaf": (Leaf, {"scale", "rate_deg_s", "t_offset", "ramp_s", "duration", "center", "heading"}),
    "zigzag": (
        Zigzag,
        {"segment_length", "angle_deg", "n_segments", "speed", "ramp_s", "turn_s", "start", "heading0", "t0"},
    ),
    "waypoints": (Waypoints, {"points", "speed", "ramp_s", "turn_s", "initial_heading", "t0"}),
}


#: other spellings of a kind (docs/scenarios.md names the thesis circle ``thesis-circle``)
ALIASES = {"thesis-circle": "thesis_circle"}
#: every ``kind`` a ``[trajectory]`` may name
KINDS = (*_KINDS, *ALIASES)


def kind_fields(kind: str) -> dict[str, Any]:
    """The fields a trajectory ``kind`` takes, each with its constructor's default
    (``inspect.Parameter.empty``: required)."""
    cls, allowed = _KINDS[ALIASES.get(kind, kind)]
    params = inspect.signature(cls).parameters
    return {name: params[name].default for name in params if name in allowed}


def make_trajectory(spec: dict, source: str):
    """Build a trajectory from a TOML-like dict {"kind": ..., <constructor fields>}.

    Field names and units are those of the constructors (angles in rad except the
    ``*_deg*`` fields).  ``source`` (e.g. "scenarios/x.toml [trajectory]") prefixes every
    error: ValueError(f"{source}: field {field!r}: bad value {value!r}: reason") for an
    unknown kind or field, a missing required field or a bad value.
    """
    if not isinstance(spec, dict):
        raise ValueError(f"{source}: field 'trajectory': bad value {spec!r}: must be a table")
    kind = spec.get("kind")
    if kind not in KINDS:
        raise ValueError(f"{source}: field 'kind': bad value {kind!r}: must be one of {sorted(KINDS)}")
    cls, allowed = _KINDS[ALIASES.get(kind, kind)]
    kwargs = {}
    for key, value in spec.items():
        if key == "kind":
            continue
        if key not in allowed:
            raise ValueError(
                f"{source}: field {key!r}: bad value {value!r}: "
                f"unknown field for kind {kind!r} (allowed: {sorted(allowed)})"
            )
        if key in ("center", "start") and isinstance(value, list):
            value = tuple(value)
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except _FieldError as exc:
        raise ValueError(f"{source}: field {exc.field!r}: bad value {exc.value!r}: {exc.reason}") from None
    except TypeError as exc:  # missing required argument
        msg = str(exc)
        missing = msg.split("'")[1] if "'" in msg else "?"
        raise ValueError(f"{source}: field {missing!r}: bad value None: required for kind {kind!r}") from None
