"""The runtime contract, naming no robot: what a controller reads (``Measurement``) and
returns (``Command``), the ``Guard`` in front of every controller, and what the loop hands
each sink once a period (``Sample``, ``Sink``; ``Monitor``, the sink that may end a run).
The hardware interface (``drivers/interface.py``) speaks these types; they live here,
below it, so that nothing in ``controller`` imports from ``drivers``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

_isfinite = math.isfinite


@dataclass(frozen=True)
class Interfaces:
    """A robot's state and command interfaces by name, as ros2_control's
    ``joint1/position``: its ``joints`` (the WMR's and the pendulum's wheels, the arm's
    joints), in the order of every pair a ``Measurement`` and a ``Command`` carry; the
    state each joint reports (``position``, in encoder counts; ``current``, A) and what
    it is commanded in (``effort``: torque, N m; ``voltage``, V); ``extra``: the robot's
    other state interfaces (the pendulum's ``imu``)."""

    joints: tuple[str, str]
    command: str = "effort"
    state: tuple[str, ...] = ("position", "current")
    extra: tuple[str, ...] = ()

    def state_names(self) -> tuple[str, ...]:
        """Every state interface, ``<joint>/<state>`` then the extra ones."""
        return tuple(f"{j}/{s}" for j in self.joints for s in self.state) + self.extra

    def command_names(self) -> tuple[str, ...]:
        return tuple(f"{j}/{self.command}" for j in self.joints)

    def read(self, m: Measurement) -> dict[str, Any]:
        """A reading by interface name (``wheel_right/position``: counts, ...)."""
        out: dict[str, Any] = {}
        for i, j in enumerate(self.joints):
            out[f"{j}/position"], out[f"{j}/current"] = m.encoder_counts[i], m.current[i]
        if "imu" in self.extra:
            out["imu"] = m.imu
        return out

    def commanded(self, cmd: Command) -> dict[str, float]:
        """A command by interface name (``joint1/effort``: N m, or ``<wheel>/voltage``: V)."""
        values = cmd.voltage if self.command == "voltage" else cmd.torque
        return {f"{j}/{self.command}": (values or (0.0, 0.0))[i] for i, j in enumerate(self.joints)}


class Measurement(NamedTuple):
    """One period's sensor readings, stamped with the time they were taken. The pairs are
    per joint, in the order of the robot's ``Interfaces.joints``."""

    t: float  #: time of the reading on the run's clock, s (the hardware stamps it)
    encoder_counts: tuple[float, float]  #: each joint's encoder, counts since start
    current: tuple[float, float]  #: each joint's measured motor current, A
    valid: bool = True  #: False when the driver knows a reading is bad
    #: Idealised only (the 'paper' profile's algebraic-loop option): ((A), (b)) with
    #: ddtheta = A tau + b over the coming period. None for every real sensor set.
    accel_response: tuple | None = None
    #: The IMU's newest sample (``ImuSample``) where the robot has one
    imu: Any = None

    def finite(self) -> bool:
        """Every number of the encoder and current readings is finite (no NaN, no Inf;
        the IMU's sample carries its own ``valid``)."""
        c, i = self.encoder_counts, self.current
        return _isfinite(self.t) and _isfinite(c[0]) and _isfinite(c[1]) and _isfinite(i[0]) and _isfinite(i[1])


@dataclass(frozen=True)
class ImuSample:
    """One IMU sample: accelerometer and gyro in the IMU's body frame."""

    source: str  #: where it came from (a MAVLink message type, "emulator")
    t: float  #: the sender's own time stamp, s
    rx: float  #: when it was received, on the run's clock, s
    accel: tuple[float, float, float]  #: m/s^2
    gyro: tuple[float, float, float]  #: rad/s
    valid: bool  #: every value finite (and, where the driver knows, within the sensor's range)


class Command(NamedTuple):
    """What to apply, per joint in the order of the robot's ``Interfaces.joints``: the
    torques, N m at the joint (``effort``); for a robot whose drives are voltage-driven
    (the pendulum's, ``voltage``), the motor voltages instead, V."""

    torque: tuple[float, float]
    enable: bool = True
    voltage: tuple[float, float] | None = None

    @classmethod
    def zero(cls) -> Command:
        return ZERO_COMMAND

    def finite(self) -> bool:
        """Every number it holds is finite (the torques, and the voltages where given)."""
        r, l = self.torque
        v = self.voltage
        return _isfinite(r) and _isfinite(l) and (v is None or (_isfinite(v[0]) and _isfinite(v[1])))


ZERO_COMMAND = Command((0.0, 0.0), False)  #: the safe state: zero torque, motors disabled


class Guard:
    """The one guard in front of every controller (``step`` begins with ``admit`` and ends
    with ``command``):

    * a reading flagged invalid, holding NaN/Inf, or without a sensor the controller
      needs (``needs_imu``) never reaches it: zero torque, motors disabled, counted in
      ``rejected`` (the runtime's watchdog decides what happens next);
    * a reading whose time has not advanced (a driver with nothing new) carries no
      information: the last command holds, counted in ``repeated``, and no estimator
      differentiates over zero time;
    * a command that is not finite becomes zero torque, motors disabled, counted in
      ``rejected``.
    """

    def __init__(self, needs_imu: bool = False) -> None:
        self.needs_imu = needs_imu
        self.rejected = 0  #: readings or commands refused as invalid or non-finite
        self.repeated = 0  #: readings whose timestamp had not advanced (the command held)
        self.last_t = -math.inf  #: the time of the last reading the controller stepped on
        self.last = ZERO_COMMAND  #: the last command it gave

    def admit(self, m: Measurement) -> Command | None:
        """None if the controller may step on ``m``; else the command to return instead."""
        if not (m.valid and m.finite()) or (self.needs_imu and m.imu is None):
            self.rejected += 1
            return ZERO_COMMAND
        if m.t <= self.last_t:
            self.repeated += 1
            return self.last
        self.last_t = m.t
        return None

    def command(self, cmd: Command) -> Command:
        """The controller's command, or zero torque if it is not finite; kept as ``last``."""
        if not cmd.finite():
            self.rejected += 1
            cmd = ZERO_COMMAND
        self.last = cmd
        return cmd

    def restart(self) -> None:
        """After a re-arm: the next reading is stepped on whatever its time."""
        self.last_t, self.last = -math.inf, ZERO_COMMAND


class Controller(Protocol):
    """What the loop steps, for every robot: ``step`` once a period behind the ``Guard``
    (a ``Guards`` gives its counts), ``reset`` after a re-arm, ``diag`` what it
    estimated this period (sinks read it)."""

    @property
    def rejected(self) -> int: ...  # readings or commands the guard refused

    @property
    def repeated(self) -> int: ...  # readings whose time had not advanced (the command held)

    @property
    def diag(self) -> Any: ...

    def step(self, m: Measurement, reference: Any, /) -> Command: ...

    def reset(self) -> None: ...


class Guards:
    """A controller behind a ``Guard`` (its ``guard``): ``rejected`` and ``repeated`` are
    the guard's counts, as the runtime reads them."""

    guard: Guard

    @property
    def rejected(self) -> int:
        """Readings or commands refused as invalid or non-finite."""
        return self.guard.rejected

    @property
    def repeated(self) -> int:
        """Readings whose timestamp had not advanced: the command held."""
        return self.guard.repeated


class Guarded(Guards):
    """A controller from outside the rig behind the ``Guard``. It needs only
    ``step(measurement, reference) -> Command``; its ``reset()`` (after a re-arm) and its
    ``diag`` (what the rig records and, without an emulator's truth, tracks) are used
    where it has them, ``no_diag`` otherwise."""

    def __init__(self, inner, name: str, no_diag=None, needs_imu: bool = False) -> None:
        if not callable(getattr(inner, "step", None)):
            raise TypeError(f"controller {name}: {type(inner).__name__} has no step(measurement, reference) method")
        self.inner, self.name, self._no_diag = inner, name, no_diag
        self.guard = Guard(needs_imu)

    @property
    def diag(self):
        return getattr(self.inner, "diag", self._no_diag)

    def reset(self) -> None:
        self.guard.restart()
        reset = getattr(self.inner, "reset", None)
        if reset is not None:
            reset()

    def step(self, m: Measurement, ref) -> Command:
        held = self.guard.admit(m)
        if held is not None:
            return held
        return self.guard.command(self.inner.step(m, ref))


class Sample(NamedTuple):
    """One period as every sink receives it. ``t`` is k T, except for a real-time
    emulator whose truth came from off the period: then its own time, rounded to the
    period, and ``reference`` is sampled there (truth and reference compared at like
    times)."""

    k: int  #: the period's index
    t: float  #: s
    reading: Measurement
    reference: Any  #: the kind's reference at ``t``
    command: Command  #: as written, after the hardware's limits
    controller: Any  #: the controller (its ``diag``: what it estimated this period)
    truth: Any  #: the emulator's truth (a NamedTuple with ``t``), None on real hardware
    late_ns: int  #: this period's wake-up lateness
    compute_ns: int  #: read to write
    overruns: int  #: the run's overruns and missed deadlines so far
    missed: int


class Sink(Protocol):
    """Called once a period with that period's ``Sample``; it must not block (telemetry
    packs into a ring, a recorder appends). A sink with a ``finish(result)`` method is
    called once after the run with the loop's result."""

    def __call__(self, sample: Sample, /) -> None: ...


class Monitor(Protocol):
    """A kind's tracking: called before the sinks, it returns why the run diverged (it
    then ends) or None; its ``finish(result)`` writes the metrics into the result."""

    def __call__(self, sample: Sample, /) -> str | None: ...

    def finish(self, result: Any, /) -> None: ...
