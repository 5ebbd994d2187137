"""The emulator behind the hardware interface, in two flavours.

* ``EmulatorHardware``: stepped by the run's clock (lockstep): ``advance(period)``
  moves the emulated world exactly one period; deterministic.
* ``ThreadedEmulatorHardware``: the emulated world advances with the wall clock in its
  own thread, as a robot does beside the controller. Its tick for period k runs at
  (k + ``phase``) T, after the controller's write at k T (so the two rarely want the
  interpreter at once): it integrates the plant over [k T, (k + 1) T] with the command
  the drives hold and latches the readings at (k + 1) T, as drives latch encoders and
  currents on a SYNC. ``read()`` returns the newest sample whose time has come, stamped
  with its sample time. A command thus acts from the sample it answers, as in
  lockstep; a late controller leaves the drives holding its last command, a late tick
  makes the next reading stale. (Sampling at whatever instant a tick happens to run
  would add its wake-up jitter to the sample times, which the acceleration estimate of
  Eq. 52 turns into noise: 20 x the error on this machine kind.)

Both apply the scenario's injected faults (``faults.FaultInjector``). The threaded one
keeps the time it is given (``drivers.timebase``): on virtual time (``ManualTime``) it
starts no thread and catches its ticks up in the caller's thread before each read and
write, the schedule the thread keeps when nothing is late, deterministically.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence

from drivers.interface import Command, HardwareContext, HardwareInterface, Limits, Measurement, Truth
from drivers.sim.faults import RUNTIME_KINDS, Fault, FaultInjector
from drivers.sim.wmr.emulator import VirtualWMR
from drivers.timebase import MONOTONIC, TimeSource


class EmulatorHardware(HardwareInterface):
    """The in-process emulator, stepped in lockstep with the control loop."""

    lockstep = True
    name = "emulator"

    def __init__(
        self, emulator: VirtualWMR, limits: Limits | None = None, period: float = 1e-3, faults: Sequence[Fault] = ()
    ) -> None:
        super().__init__(limits, period)
        self.emulator = emulator
        self.faults = FaultInjector(faults)

    @classmethod
    def open(cls, ctx: HardwareContext) -> EmulatorHardware:
        """The emulator a run describes: the true robot, motors and sensors, the
        disturbance and the sensor/plant faults, current sensors calibrated at zero
        current before the run."""
        emu = VirtualWMR(ctx.emulator, ctx.pose0, ctx.disturbance, control_period=ctx.period)
        emu.calibrate_current_offset(ctx.calibration_samples)
        faults = tuple(f for f in ctx.faults if f.kind not in RUNTIME_KINDS)
        return cls(emu, ctx.limits, ctx.period, faults, **cls.timing(ctx))

    @classmethod
    def timing(cls, ctx: HardwareContext) -> dict:
        """The keyword arguments of this flavour's timing (none in lockstep)."""
        return {}

    def _read(self) -> Measurement:
        m = self.emulator.read()
        return self.faults.on_read(m) if self.faults else m

    def _write(self, cmd: Command) -> None:
        self.emulator.write(cmd)

    def _jam(self) -> None:
        if self.faults.stalls:
            self.emulator.jammed = self.faults.stalled(self.emulator.t)

    def advance(self, period: float) -> None:
        self._jam()
        self.emulator.advance(period)

    def truth(self) -> Truth:
        p = self.emulator.plant
        return Truth(p.t, *p.point_pose, p.w_r, p.w_l)

    def hardware_torque_target(self) -> tuple[float, float]:
        """The torques the emulated drives are holding (what the last write left there)."""
        a = self.emulator.actuators
        kt = self.emulator.config.motor.wheel_torque_constant
        return a[0].current_target * kt, a[1].current_target * kt


class ThreadedEmulatorHardware(EmulatorHardware):
    """The emulator advancing with the wall clock in its own thread."""

    lockstep = False
    name = "emulator-threaded"

    def __init__(
        self,
        emulator: VirtualWMR,
        limits: Limits | None = None,
        period: float = 1e-3,
        faults: Sequence[Fault] = (),
        phase: float = 0.25,
        time_source: TimeSource = MONOTONIC,
    ) -> None:
        super().__init__(emulator, limits, period, faults)
        if not 0.0 < phase < 1.0:
            raise ValueError(f"phase {phase!r}: expected 0 < phase < 1 (a fraction of a period)")
        self.phase = phase
        self.time = time_source
        emulator._period = period
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0_ns = 0
        self._period_ns = int(round(period * 1e9))
        first = emulator.read()
        self._samples = (first, first)  #: the samples latched at the last two boundaries
        self.ticks = 0  #: periods integrated (the plant is integrated up to ticks T)
        self.late_ticks = 0  #: ticks that had to catch up more than one period
        self.late_commands = 0  #: commands written after their period was integrated
        self.error: BaseException | None = None

    @classmethod
    def timing(cls, ctx: HardwareContext) -> dict:
        return {"phase": ctx.phase, "time_source": ctx.time_source}

    def start(self, t0_ns: int) -> None:
        self._t0_ns = t0_ns
        if self.time.virtual:
            return  # ticks are caught up by read() and write()
        self._thread = threading.Thread(target=self._run, name="emulator", daemon=True)
        self._thread.start()

    def _next_tick_ns(self) -> int:
        return self._t0_ns + int((self.ticks + self.phase) * self._period_ns)

    def _tick_through(self, j: int) -> None:
        """Integrate the periods up to period j's end (more than one at once: a late tick)."""
        if j + 1 - self.ticks > 1:
            self.late_ticks += 1
        emu, period = self.emulator, self.period
        while self.ticks <= j:
            with self._lock:
                self._jam()
                emu.advance(period)
                self._samples = (self._samples[1], emu.read())
                self.ticks += 1
                self._ticked()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                delay = (self._next_tick_ns() - self.time.now_ns()) * 1e-9
                if delay > 0 and self.time.wait(self._stop, delay):
                    break
                # the period now under way is [j T, (j+1) T]: integrate up to its end
                self._tick_through((self.time.now_ns() - self._t0_ns) // self._period_ns)
        except BaseException as exc:  # surfaced by read(): a dead emulator must not look alive
            self.error = exc

    def _catch_up(self) -> None:
        """On virtual time (no thread), the ticks whose time has come: period i's at
        (i + phase) T, as the thread runs them when it is on time."""
        if self._thread is None and self._t0_ns:
            due = (self.time.now_ns() - self._t0_ns) / self._period_ns - self.phase
            if due >= self.ticks:
                self._tick_through(int(due))

    def _read(self) -> Measurement:
        if self.error is not None:
            raise RuntimeError(f"the emulator thread failed: {self.error!r}") from self.error
        self._catch_up()
        now = (self.time.now_ns() - self._t0_ns) * 1e-9
        with self._lock:
            older, newest = self._samples
            m = newest if newest.t <= now + 1e-6 else older  # sample times are exact multiples of T
        m = self._received(m, now)
        return self.faults.on_read(m) if self.faults else m

    def _ticked(self) -> None:
        """After each tick, in the emulator's thread under the lock: ``_samples[0]`` is
        the sample whose time has just come (a backend sending it somewhere does it here)."""

    def _received(self, m: Measurement, now: float) -> Measurement:
        """The reading as the controller receives it (a backend whose sensors come over
        a link replaces them here)."""
        return m

    def _write(self, cmd: Command) -> None:
        self._catch_up()
        j = (self.time.now_ns() - self._t0_ns) // self._period_ns  # the period under way
        with self._lock:
            if self.ticks > j:  # its tick already ran with the previous command
                self.late_commands += 1
            self.emulator.write(cmd)

    def stats(self) -> dict:
        return {
            **super().stats(),
            "emulator_late_ticks": self.late_ticks,
            "commands_after_their_period_began": self.late_commands,
        }

    def advance(self, period: float) -> None:
        raise NotImplementedError("emulator-threaded runs on the wall clock; use the lockstep clock's emulator")

    def truth(self) -> Truth:
        """The plant's state at the sample the controller last could read."""
        with self._lock:
            return super().truth()

    def _close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)


class OwnTruth:
    """For emulators that report the run's truth themselves (the pendulum's, the arm's:
    ``emulator.truth()``) and have no jammed wheel: read under the threaded backend's
    lock where there is one. Mixed in before the backend class."""

    def _jam(self) -> None:
        pass

    def truth(self):
        lock = getattr(self, "_lock", None)  # the threaded backend's
        if lock is None:
            return self.emulator.truth()
        with lock:
            return self.emulator.truth()
