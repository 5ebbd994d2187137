"""The control loop: the one runner of every run (``rig run``, ``rig control``,
``rig check``, the reproductions, the demo).

Each period is read -> check -> update -> write, as ros2_control's controller manager
runs it over its hardware interfaces:

1. ``clock.wait(k)``: real time sleeps to the deadline; lockstep returns at once;
2. ``hardware.read()``; the reference at t = k T;
3. the watchdog checks the reading (``safety.Watchdog``); a reading that is stale,
   non-finite, invalid or jumped never reaches the controller (under an e-stop,
   overcurrent, stall or deadline fault it does, so the odometry keeps up; after a
   re-arm the controller starts afresh from its pose estimate);
4. ``controller.step(measurement, reference)``; while the safe state is latched its
   command is replaced by zero torque with the motors disabled;
5. ``hardware.write(command)`` (the interface applies its limits);
6. statistics (wake-up lateness, compute time), tracking metrics against the
   emulator's truth where there is one (else the controller's estimate), then each
   sink as ``sink(k, t, measurement, reference, command, controller, x, y)`` with
   the time, reference and (x, y) the metrics used (t = k T but for a real-time
   emulator sample off its period, whose own time it is);
7. ``clock.finish(k)``: the next period, and overruns (never silent: counted, kept as
   events, fed to the watchdog's deadline streak).

Whatever ends the run (its duration, ``stop()`` from a signal handler, a divergence,
an exception), the last command written is zero torque with the motors disabled.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field

from drivers.interface import ZERO_COMMAND
from rig.analysis.metrics import TrackingAccumulator
from rig.runtime.clock import rss_kb
from rig.runtime.safety import Watchdog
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
    metrics: dict
    metrics_source: str  #: "truth" (the emulator's) or "estimate" (the controller's)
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


@dataclass
class LiveStats:
    """What the loop knows of its timing while it runs (read by telemetry's thread)."""

    lateness: LatencyHistogram
    compute: LatencyHistogram
    overruns: int = 0
    missed: int = 0
    late_ns: int = 0  #: this period's lateness and compute time (for sinks: telemetry)
    compute_ns: int = 0


class ControlLoop:
    """Owns one run: the hardware, the controller, the clock, the watchdog."""

    def __init__(
        self,
        hardware,
        controller,
        trajectory,
        *,
        clock,
        watchdog: Watchdog,
        n_periods: int,
        runtime_faults=(),
        sinks=(),
        max_position_error_m: float = math.inf,
        max_wheel_speed_rad_s: float = math.inf,
        ate_window=None,
    ) -> None:
        self.hw, self.ctrl, self.traj = hardware, controller, trajectory
        self.clock, self.wd = clock, watchdog
        self.period = clock.period
        self.n_periods = n_periods
        self.delays = tuple(
            (f.t_start, f.t_end, int(round(f.delay_ms * 1e6))) for f in runtime_faults if f.kind == "overrun"
        )
        self.estops = sorted(f.t_start for f in runtime_faults if f.kind == "estop")
        self.sinks = tuple(sinks)
        self.max_err, self.max_w = max_position_error_m, max_wheel_speed_rad_s
        self.metrics = TrackingAccumulator(window=ate_window)
        self._stop: str | None = None
        self.stats: LiveStats | None = None  #: set when the run starts
        self.truth_sample = None  #: this period's emulator truth, for sinks (None without one)

    def add_sink(self, sink) -> None:
        self.sinks += (sink,)

    def stop(self, why: str) -> None:
        """End the run at the next period (safe from a signal handler)."""
        self._stop = why

    def _delay_ns(self, t: float) -> int:
        return sum(d for t0, t1, d in self.delays if t0 <= t < t1)

    def run(self) -> LoopResult:
        hw, ctrl, traj, clock, wd = self.hw, self.ctrl, self.traj, self.clock, self.wd
        period, n = self.period, self.n_periods
        half = 0.5 * period
        lateness, compute = LatencyHistogram(), LatencyHistogram()
        self.stats = live = LiveStats(lateness, compute)
        add_metric = self.metrics.add
        sinks = self.sinks
        delays = self.delays
        estops = list(self.estops)
        max_err, max_w = self.max_err, self.max_w
        has_truth = hw.truth() is not None
        perf = clock.now_ns  #: the clock's time source: a period's compute time
        rss, rss_times = {}, list(RSS_TIMES)
        overruns = missed_total = 0
        diverged, t_div, error = False, None, None
        k = periods = 0
        t = 0.0
        wall0 = time.perf_counter()
        try:
            clock.start(hw)
            while k < n and self._stop is None:
                now, late_ns = clock.wait(k)
                w0 = perf()
                t = k * period
                if estops and t >= estops[0]:
                    estops.pop(0)
                    wd.estop.trigger(f"scenario fault at {t:g} s")
                meas = hw.read()
                ref = traj.sample(t)
                wd.check(meas, now, k)
                if wd.rearmed:
                    ctrl.reset()  # afresh from its pose estimate: new encoder baseline, filters
                if wd.reading_ok:
                    cmd = ctrl.step(meas, ref)
                    if wd.latched is not None:
                        cmd = ZERO_COMMAND
                else:
                    cmd = ZERO_COMMAND
                delay = self._delay_ns(t) if delays else 0
                if delay:
                    clock.busy(delay)
                applied = hw.write(cmd)
                live.compute_ns = c_ns = perf() - w0 + (delay if clock.name == "lockstep" else 0)
                compute.record(c_ns)
                lateness.record(late_ns)
                live.late_ns = late_ns
                periods += 1
                tm = t
                if has_truth:
                    self.truth_sample = tr = hw.truth()
                    x, y = tr.x, tr.y
                    if abs(tr.t - t) > half:  # a real-time emulator off its period: compare like times
                        tm = round(tr.t / period) * period
                        ref = traj.sample(tm)
                else:
                    x, y = ctrl.diag.pose[0], ctrl.diag.pose[1]
                add_metric(tm, ref.x, ref.y, x, y)
                for sink in sinks:
                    sink(k, tm, meas, ref, applied, ctrl, x, y)
                if has_truth and not (
                    math.hypot(ref.x - x, ref.y - y) <= max_err and abs(tr.w_r) <= max_w and abs(tr.w_l) <= max_w
                ):
                    diverged, t_div = True, t
                    break
                if rss_times and now >= rss_times[0]:
                    rss[f"{rss_times.pop(0):g}s"] = rss_kb()
                k_done = k
                k, missed = clock.finish(k, delay)
                if k > n:  # a last overrun skipped past the run's end: those deadlines are not the run's
                    missed -= k - n
                    k = n
                wd.overrun(missed)
                if missed:
                    overruns += 1
                    missed_total += missed
                    live.overruns, live.missed = overruns, missed_total
                    wd.event({"event": "overrun", "t": t, "period": k_done, "missed": missed})
        except Exception as exc:  # the run ends in the safe state and says why
            error = f"{type(exc).__name__}: {exc}"
            wd.fail("exception", traceback.format_exc(limit=3).strip(), k, t)
        finally:
            try:
                hw.write(ZERO_COMMAND)
            finally:
                clock.stop()
        rss["end"] = rss_kb()
        hw_torque = hw.hardware_torque_target() if hasattr(hw, "hardware_torque_target") else None
        return LoopResult(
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
            metrics=self.metrics.result(),
            metrics_source="truth" if has_truth else "estimate",
            diverged=diverged,
            t_diverged=t_div,
            rejected=ctrl.rejected,
            clamped=hw.limiter.clamped,
            stopped_by=self._stop,
            error=error,
            last_command=hw.last_command,
            hardware_torque=hw_torque,
            hardware_stats=hw.stats(),
            repeated=ctrl.repeated,
            rss_kb=rss,
            notes=list(clock.notes),
            in_effect=dict(getattr(clock, "in_effect", {})),
            wall_s=time.perf_counter() - wall0,
            simulated_s=t,
        )
