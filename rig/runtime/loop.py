"""The control loop: the one runner of every run (``rig run``, ``rig control``,
``rig check``, the reproductions, the demo), for every robot kind.

Each period is read -> check -> update -> write -> sinks, as ros2_control's controller
manager runs it over its hardware interfaces:

1. ``clock.wait(k)``: real time sleeps to the deadline; lockstep returns at once; the
   scenario's e-stops are pressed at their times (``rig.runtime.faults``);
2. ``hardware.read()``; the reference at t = k T;
3. the watchdog checks the reading (``safety.Watchdog``); a reading that is stale,
   non-finite, invalid or jumped never reaches the controller (under an e-stop,
   overcurrent, stall or deadline fault it does, so the estimate keeps up); a re-arm is
   judged there, after the hardware's pre-arm check (``ready()``: no drive in FAULT, no
   lost heartbeat, the IMU alive) and the watchdog's (``not_ready()``: a recorder alive
   where the run requires one); after one the controller starts afresh;
4. ``controller.step(measurement, reference)``; while the safe state is latched its
   command is replaced by zero torque with the motors disabled;
5. ``hardware.write(command)`` (the interface applies its limits); a scenario's
   overrun adds busy time before it;
6. the period's ``Sample`` (``controller.contract``) to the kind's monitor, its
   tracking, which may end a diverged run, then to each sink;
7. ``clock.finish(k)``: the next period, and overruns (never silent: counted, kept as
   events, fed to the watchdog's deadline streak).

The supervisor (``rig.runtime.supervisor``) watches each period from its own thread:
one that runs past its bound latches a ``hang`` fault and trips the hardware to zero
torque from outside; so does an e-stop pressed while a period hangs; a signal ends even
a hung period.

Whatever ends the run (its duration, ``stop()`` from a signal handler, a divergence,
an exception), the last command written is zero torque with the motors disabled. After
it, the monitor and every sink with a ``finish(result)`` complete the result (the
tracking metrics, memory).
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field

from controller.contract import ZERO_COMMAND, Controller, Sample
from rig.runtime.clock import rss_kb
from rig.runtime.faults import FaultSchedule
from rig.runtime.safety import Watchdog
from rig.runtime.supervisor import Interrupted, Supervisor
from telemetry.stats import LatencyHistogram

#: run times (s) at which resident memory is sampled
RSS_TIMES = (1.0, 10.0, 60.0, 600.0, 3600.0)


@dataclass
class LoopResult:
    clock: str
    rate_hz: float
    periods: int  #: periods run
    overruns: int  #: periods that ended after the next deadline
    missed: int  #: deadlines missed in all (skipped periods under the skip policy)
    lateness: LatencyHistogram
    compute: LatencyHistogram
    faults: list
    events: list
    latched: str | None
    diverged: bool = False
    t_diverged: float | None = None
    rejected: int = 0
    clamped: int = 0
    stopped_by: str | None = None  #: a signal, or None if the run ended by itself
    error: str | None = None
    last_command: tuple = ZERO_COMMAND
    hardware_torque: tuple | None = None
    hardware_stats: dict = field(default_factory=dict)
    repeated: int = 0  #: readings the controller saw twice (it held its command)
    rss_kb: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    in_effect: dict = field(default_factory=dict)
    wall_s: float = 0.0
    simulated_s: float = 0.0
    metrics: dict = field(default_factory=dict)  #: the kind's tracking metrics (its monitor's)
    metrics_source: str | None = None  #: "truth" (the emulator's) or "estimate" (the controller's)
    extra: dict = field(default_factory=dict)  #: what the kind's sinks add to its summary

    def loop_stats(self) -> dict:
        """The loop statistics of ``rig control --json``."""
        lat, comp = self.lateness.summary_us(), self.compute.summary_us()
        return {
            "periods": self.periods,
            "overruns": self.overruns,
            "missed": self.missed,
            "lateness_us": {k: lat[k] for k in ("p50", "p99", "p999", "max")},
            "compute_us": {k: comp[k] for k in ("p50", "p99", "p999", "max", "mean")},
        }


def _final_state(hw) -> tuple:
    """The drives' torque targets (where the backend reads them back) and the backend's
    counts after the run; None and the reason where a dead bus cannot give them."""
    try:
        torque = hw.hardware_torque_target() if hasattr(hw, "hardware_torque_target") else None
        return torque, hw.stats()
    except Exception as exc:
        return None, {"error": f"{type(exc).__name__}: {exc}"}


class MemorySampler:
    """A sink: resident memory at the run times of ``RSS_TIMES`` and at the end."""

    __slots__ = ("times", "rss")

    def __init__(self, times=RSS_TIMES) -> None:
        self.times = list(times)
        self.rss: dict[str, int] = {}

    def __call__(self, sample: Sample) -> None:
        if self.times and sample.t >= self.times[0]:
            self.rss[f"{self.times.pop(0):g}s"] = rss_kb()

    def finish(self, result: LoopResult) -> None:
        self.rss["end"] = rss_kb()
        result.rss_kb = self.rss


class ControlLoop:
    """Owns one run: the hardware, the controller, the clock, the watchdog; the kind's
    ``monitor`` (its tracking, ``rig.analysis.tracking``), the scenario's runtime
    ``faults`` (``FaultSchedule``) and the ``sinks``."""

    def __init__(
        self,
        hardware,
        controller: Controller,
        reference,
        *,
        clock,
        watchdog: Watchdog,
        n_periods: int,
        monitor=None,
        faults: FaultSchedule | None = None,
        sinks=(),
    ) -> None:
        self.hw, self.ctrl, self.traj = hardware, controller, reference
        self.clock, self.wd = clock, watchdog
        self.period = clock.period
        self.n_periods = n_periods
        self.monitor = monitor
        self.faults = faults or FaultSchedule()
        self.sinks = tuple(sinks)
        self._stop: str | None = None
        cfg = watchdog.config
        lockstep = clock.name == "lockstep"
        time_source = getattr(clock, "time", None)
        #: watches the periods from its own thread (a hang, an e-stop, a stop not obeyed)
        self.supervisor = Supervisor(
            hardware,
            watchdog,
            period=self.period,
            bound_s=cfg.hang_lockstep_s if lockstep else cfg.hang_periods * self.period,
            stop_timeout_s=cfg.stop_timeout_s,
            **({"time_source": time_source} if time_source is not None else {}),
        )

    def add_sink(self, sink) -> None:
        self.sinks += (sink,)

    def stop(self, why: str, signum: int = 0) -> None:
        """End the run at the next period (safe from a signal handler). A signal's
        handler passes ``signum``: while the period is hung it raises ``Interrupted``
        into it, and the supervisor ends the process if the loop still does not obey."""
        self._stop = why
        sup = self.supervisor
        if signum:
            sup.stop_asked(signum)
            if sup.must_interrupt:
                raise Interrupted(why)

    @property
    def stopping(self) -> bool:
        """A stop was asked: the run ends at its next period."""
        return self._stop is not None

    def run(self) -> LoopResult:
        hw, ctrl, traj, clock, wd = self.hw, self.ctrl, self.traj, self.clock, self.wd
        period, n = self.period, self.n_periods
        half = 0.5 * period
        lateness, compute = LatencyHistogram(), LatencyHistogram()
        monitor, sinks = self.monitor, self.sinks
        faults = self.faults if self.faults else None
        lockstep = clock.name == "lockstep"
        truth = hw.truth
        perf = clock.now_ns  #: the clock's time source: a period's compute time
        overruns = missed_total = 0
        diverged, t_div, error = False, None, None
        k = periods = 0
        t = 0.0
        wall0 = time.perf_counter()
        hw_errors = getattr(hw, "errors", (OSError,))  #: the backend's "the hardware failed"
        sup = self.supervisor
        sup.start()
        try:
            clock.start(hw)
            while k < n and self._stop is None:
                now, late_ns = clock.wait(k)
                w0 = sup.started_ns = perf()
                sup.k = k
                t = k * period
                if faults is not None:
                    faults.press_due(t, wd)
                meas = hw.read()
                ref = traj.sample(t)
                if wd.rearm_pending and (not_ready := hw.ready() or wd.not_ready()) is not None:  # pre-arm checks
                    wd.refuse_rearm(not_ready, now, k)
                wd.check(meas, now, k)
                if wd.rearmed:
                    ctrl.reset()  # afresh from its estimate: new encoder baseline, filters
                    hw.untrip()
                if wd.reading_ok:
                    cmd = ctrl.step(meas, ref)
                    if wd.latched is not None:
                        cmd = ZERO_COMMAND
                else:
                    cmd = ZERO_COMMAND
                delay = faults.delay_ns(t) if faults is not None else 0
                if delay:
                    clock.busy(delay)
                if faults is not None:
                    faults.hang_due(t)
                applied = hw.write(cmd)
                c_ns = perf() - w0 + (delay if lockstep else 0)
                compute.record(c_ns)
                lateness.record(late_ns)
                periods += 1
                tm, tr = t, truth()
                if tr is not None and abs(tr.t - t) > half:  # a real-time emulator off its period
                    tm = round(tr.t / period) * period
                    ref = traj.sample(tm)
                sample = Sample(k, tm, meas, ref, applied, ctrl, tr, late_ns, c_ns, overruns, missed_total)
                why = monitor(sample) if monitor is not None else None
                for sink in sinks:
                    sink(sample)
                if why is not None:
                    diverged, t_div = True, t
                    break
                k_done = k
                k, missed = clock.finish(k, delay)
                if k > n:  # a last overrun skipped past the run's end: those deadlines are not the run's
                    missed -= k - n
                    k = n
                wd.overrun(missed)
                if missed:
                    overruns += 1
                    missed_total += missed
                    wd.event({"event": "overrun", "t": t, "period": k_done, "missed": missed})
                sup.started_ns = 0
        except Interrupted as exc:  # a signal ended a hung period
            self._stop = exc.why
        except hw_errors as exc:  # the bus, the link or the device is gone: a fault the rig names
            error = f"the hardware failed: {type(exc).__name__}: {exc}"
            wd.fail("hardware", error, k, t)
        except Exception as exc:  # the run ends in the safe state and says why
            error = f"{type(exc).__name__}: {exc}"
            wd.fail("exception", traceback.format_exc(limit=3).strip(), k, t)
        finally:
            sup.started_ns = perf()  # the final write is watched too
            try:
                hw.write(ZERO_COMMAND)
            except (Exception, Interrupted) as exc:  # the hardware is gone: reported, never raised
                why = f"the final zero-torque write failed: {type(exc).__name__}: {exc}"
                error = error or why
                if wd.latched is None:
                    wd.fail("hardware", why, k, t)
                else:  # already in the safe state for its own reason: said as an event
                    wd.event({"event": "final write failed", "t": t, "period": k, "detail": why})
            finally:
                sup.started_ns = 0
                sup.close()
                clock.stop()
        hw_torque, hw_stats = _final_state(hw)
        result = LoopResult(
            clock=clock.name,
            rate_hz=1.0 / period,
            periods=periods,
            overruns=overruns,
            missed=missed_total,
            lateness=lateness,
            compute=compute,
            faults=wd.faults,
            events=wd.events,
            latched=wd.latched,
            diverged=diverged,
            t_diverged=t_div,
            rejected=ctrl.rejected,
            clamped=hw.limiter.clamped,
            stopped_by=self._stop,
            error=error,
            last_command=hw.last_command,
            hardware_torque=hw_torque,
            hardware_stats=hw_stats,
            repeated=ctrl.repeated,
            notes=list(clock.notes),
            in_effect=dict(getattr(clock, "in_effect", {})),
            wall_s=time.perf_counter() - wall0,
            simulated_s=t,
        )
        for s in (monitor, *sinks):
            finish = getattr(s, "finish", None)
            if finish is not None:
                finish(result)
        return result


def period_count(duration_s: float, period_s: float) -> int:
    """The periods a run of ``duration_s`` takes: at least two."""
    return max(2, int(round(duration_s / period_s)))


def make_loop(
    hardware, controller, reference, *, clock, watchdog, duration_s: float, faults=(), monitor=None, sinks=()
) -> ControlLoop:
    """The loop of a run of ``duration_s`` (at least two periods) over open hardware: the
    scenario's runtime faults (e-stops, overruns) as its schedule, the kind's ``monitor``
    first, resident memory sampled (``MemorySampler``), then ``sinks``."""
    return ControlLoop(
        hardware,
        controller,
        reference,
        clock=clock,
        watchdog=watchdog,
        n_periods=period_count(duration_s, clock.period),
        monitor=monitor,
        faults=FaultSchedule(faults),
        sinks=(MemorySampler(), *sinks),
    )
