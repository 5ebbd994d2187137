"""The emulated robot on its buses: what ``rig emulate`` runs, in its own process.

Each wheel's drive is an ``EmulatedDrive`` (a CiA 402 slave served by canopen from its
EDS) on a CANopen network over any python-can bus; by default the bus is a
``SocketcandServer`` on 127.0.0.1, which the controller reaches with python-can's
``socketcand`` interface. The IMU sends MAVLink over UDP (or serial) from ``ImuModel``,
as the source ``imu_source`` describes (``drivers.imu_config.ImuConfig``: its message
type, system and component id, and its signing key if ``require_signing``).

The drives run in cyclic synchronous mode: the emulated world is stepped by the
master's SYNC, as such drives are. A SYNC's counter (1..240) tells which period
boundary it marks, so the emulator knows how many control periods have passed (more
than one when the master skipped periods, or a SYNC was lost). On each SYNC, in this
order:

1. the targets the drives hold (RPDO1 received since the last SYNC, zero unless
   OPERATION ENABLED) become the motors' torque commands;
2. the motors, plant, encoders and current sensors (``VirtualWMR``) advance by those
   periods, the true pose goes to ``on_period`` (``rig emulate`` compares it with the
   scenario's reference), and the IMU samples at its own rate on the way;
3. the sensor faults of the scenario apply to the readings, which the drives latch
   (position, velocity, torque and current actual) and send as TPDO1 and TPDO2, through
   the bus faults (lost, late, one byte short), a silent drive sending nothing;
4. a drive fault (EMCY) due by now is raised.

The command computed from the sample of period k thus acts over [kT, (k+1)T], as in
the in-process lockstep emulator; the wire sits between the two.

When the SYNCs stop (a controller killed, hung or closed), the world does not: once
no SYNC has come for more than ``free_run_after_periods`` periods of the wall clock,
a thread of the emulator advances it on its own, period by period, to where the wall
clock says it is, with the torques the drives hold (so a held torque keeps acting
until a drive's own reaction zeroes it), the IMU sampling on the way, the scheduled
drive faults raised. A SYNC that comes after such a stretch advances only the periods
its counter says that were not already run (a late SYNC thus leaves the plant on the
controller's period boundaries, not ahead of them). While frames wait to be received
(the bus's ``pending()``, the socketcand server's: this process was not scheduled,
the SYNC may be among them) it waits; and a SYNC that comes after the world ran past
its boundary gets the readings latched at that boundary, not later ones (a
controller's speed estimate from counts would see a jump). The start-up SYNC alone does not start
it: the world waits up to ``first_cycle_wait_s`` for the controller's first cycle
(the loop starts after the set-up), so while SYNCs come, the SYNC-stepped run is
unchanged, bit for bit. ``on_period`` (the tracking against the reference) sees the
periods run on the wall clock only while a drive is enabled.

The drives' time is the plant's time (``VirtualWMR.t``): it follows the SYNCs while
they come and the wall clock after; their heartbeat consumers and SYNC monitors judge
in it, every period the plant advances (``EmulatedDrive.tick``), so the bound of a
reaction (consumer time or SYNC loss periods, plus one period) holds in drive time
however the machine schedules the thread. ``summary()`` reports per drive the first
loss of the master and its reaction (drive and wall time, why, the state entered,
the EMCY), and the plant's wheel speeds, and when they came to rest after a loss.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import canopen

from drivers.can.eds import SHIPPED_EDS, load_drive_eds
from drivers.can.master import SYNC_COUNTER_MAX
from drivers.imu_config import ImuConfig
from drivers.interface import Command
from drivers.sim.bus.drive import SYNC_ID, EmulatedDrive
from drivers.sim.components.imu import ImuModel, ImuParams, planar_body_motion
from drivers.sim.faults import BUS_KINDS, PLANT_KINDS, SENSOR_KINDS, Fault, FaultInjector, MavlinkFaults
from drivers.sim.wmr.emulator import EmulatorConfig, VirtualWMR


@dataclass(frozen=True)
class BusEmulatorSettings:
    node_ids: tuple[int, int] = (1, 2)  #: (right, left) drives
    eds: str | Path = SHIPPED_EDS
    heartbeat_ms: int = 100  #: until the master writes 0x1017
    mavlink: str = "udpout:127.0.0.1:14550"  #: where the IMU sends ("" : no IMU)
    #: what the IMU sends as: message type, system and component id, signing key
    imu_source: ImuConfig = field(default_factory=ImuConfig)
    imu: ImuParams = field(default_factory=ImuParams)
    free_run_after_periods: float = 2.0  #: no SYNC for longer than this: the world runs on the wall clock
    first_cycle_wait_s: float = 5.0  #: after a lone start-up SYNC, how long the world waits for the first cycle
    rest_rad_s: float = 0.01  #: both wheels slower than this after a loss: the robot is at rest


class BusEmulator:
    def __init__(
        self,
        bus,
        config: EmulatorConfig,
        *,
        period: float,
        pose0=(0.0, 0.0, 0.0),
        disturbance=None,
        faults: tuple[Fault, ...] = (),
        on_period=None,
        settings: BusEmulatorSettings = BusEmulatorSettings(),
        calibration_samples: int = 0,
        wall=time.monotonic,
        free_run_thread: bool = True,
    ) -> None:
        """``wall``: the wall clock the SYNCs are timed on (a test's hand-advanced one,
        with ``free_run_thread=False`` and ``free_run(now)`` called by hand)."""
        self.period = period
        self.wall = wall
        self.settings = settings
        self.emu = VirtualWMR(config, pose0, disturbance, control_period=period)
        self.emu.calibrate_current_offset(calibration_samples)
        self.faults = FaultInjector([f for f in faults if f.kind in SENSOR_KINDS + PLANT_KINDS])
        self.bus_faults = [f for f in faults if f.kind in BUS_KINDS]
        self._frames_left = {id(f): f.count for f in self.bus_faults}
        self._raised: set[int] = set()
        mp = config.motor
        self.gear = mp.gear_ratio * mp.gear_efficiency  #: motor torque -> wheel torque
        self.counts_per_rad = 1.0 / self.emu.wheel_rad_per_count
        rated_ma = load_drive_eds(settings.eds, settings.node_ids[0])[0x6075].default
        rated_mnm = mp.kt_nm_per_a * rated_ma  # kt x rated current: the motor's rated torque
        self.bus = bus
        self.network = canopen.Network(bus)
        self.drives = [
            EmulatedDrive(
                self.network,
                nid,
                eds=settings.eds,
                heartbeat_ms=settings.heartbeat_ms,
                sync=False,
                rated_torque_mnm=round(rated_mnm),
                clock=self.drive_time,
            )
            for nid in settings.node_ids
        ]
        self.network.subscribe(SYNC_ID, self._on_sync)
        self.on_period = on_period  #: called with (t, x, y) of the true robot after every period
        self.lock = threading.Lock()
        self._last_counter: int | None = None
        self.periods = 0  #: control periods integrated
        self.counts = {
            "syncs": 0,
            "syncs_without_counter": 0,
            "periods_skipped": 0,
            "frames_lost": 0,
            "frames_late": 0,
            "frames_corrupted": 0,
            "imu_messages": 0,
            "free_periods": 0,
            "free_run_deferred": 0,
        }
        self.error: BaseException | None = None
        self.last_sync = 0.0  #: monotonic time of the last SYNC
        #: periods the plant is ahead of the last SYNC's boundary (run on the wall clock)
        self._ahead = 0
        self._latched: dict[int, list[dict]] = {}  #: periods past the last SYNC -> the drives' readings there
        self.rest: dict | None = None  #: when the robot came to rest after a drive's reaction
        self.first_cycle_s: float | None = None
        self.imu = ImuModel(settings.imu) if settings.mavlink else None
        self.mavlink_faults = MavlinkFaults(faults, seed=settings.imu.seed + 1)
        self.sender = None
        if self.imu is not None:
            from drivers.mavlink.link import ImuSender

            self.sender = ImuSender.like(settings.mavlink, settings.imu_source)
            self._imu_every = max(1, round(1.0 / (settings.imu.rate_hz * period)))
            self._v_prev = 0.0
        self.network.connect()
        self._stop = threading.Event()
        self._free_thread = None
        if free_run_thread:
            self._free_thread = threading.Thread(target=self._free_run, name="emulator-free-run", daemon=True)
            self._free_thread.start()

    def drive_time(self) -> float:
        """The drives' time: the plant's."""
        return self.emu.t

    # ------------------------------------------------------------------ the SYNC
    def _on_sync(self, can_id, data, timestamp) -> None:
        try:
            with self.lock:
                self._step(bytes(data))
        except BaseException as exc:  # surfaced by the command: a dead emulator must say so
            self.error = exc
            raise

    def _step(self, data: bytes) -> None:
        self.counts["syncs"] += 1
        now = self.wall()
        if self.counts["syncs"] == 2:
            self.first_cycle_s = now - self.last_sync  #: the controller's set-up: start-up SYNC -> first cycle
        self.last_sync = now
        first = self._last_counter is None
        if data:
            c = data[0]
            n = 0 if first else (c - self._last_counter) % SYNC_COUNTER_MAX
            self._last_counter = c
        else:
            self.counts["syncs_without_counter"] += 1
            n = 1
        if n > 1:
            self.counts["periods_skipped"] += n - 1
        # the periods the wall clock already ran count against the SYNC's: a SYNC that
        # came late (the world ran on meanwhile) does not put the plant ahead of the
        # controller's periods; beyond the counter's range, the SYNCs start again
        ahead = self._ahead
        if ahead >= SYNC_COUNTER_MAX:
            n, ahead = 0, 0
        boundary = n  # the SYNC's boundary, in periods past the last SYNC's
        n, self._ahead = max(0, n - ahead), max(0, ahead - n)
        latched = self._latched.get(boundary) if n == 0 else None  # the world already ran past it
        self._latched = {k - boundary: v for k, v in self._latched.items() if k > boundary} if n == 0 else {}
        emu, period = self.emu, self.period
        emu.write(self._command())
        on_period = self.on_period
        for _ in range(n):
            if self.faults.stalls:
                emu.jammed = self.faults.stalled(emu.t)
            emu.advance(period)
            self.periods += 1
            if on_period is not None:
                tr = emu.truth()
                on_period(emu.t, tr.x, tr.y)
            if self.sender is not None and self.periods % self._imu_every == 0:
                self._send_imu()
            if self._tick():
                emu.write(self._command())  # a drive reacted to a lost master
        for d in self.drives:
            d.sync_seen(emu.t)
        if first and self.sender is not None:
            self._send_imu()  # the IMU is up when the drives are
        for d, values in zip(self.drives, latched or self._latch()):
            d.measured(**values)
        t = emu.t
        self._raise_due_faults(t)
        counter = data[0] if data else 0
        for d in self.drives:
            for cob_id, frame in d.tpdo_frames(counter):
                self._send(d.node.id, cob_id, frame, t)

    def _latch(self) -> list[dict]:
        """What each drive measures now (its ``measured`` arguments), the sensor faults applied."""
        emu = self.emu
        m = emu.read()
        if self.faults:
            m = self.faults.on_read(m)
        p = emu.plant
        torque = emu.applied_torque()
        return [
            {
                "counts": _counts(m.encoder_counts[i]),
                "counts_per_s": w * self.counts_per_rad,
                "torque_nm": torque[i] / self.gear,
                "current_a": _amps(m.current[i]),
            }
            for i, w in enumerate((p.w_r, p.w_l))
        ]

    def _command(self) -> Command:
        r, l = self.drives
        g = self.gear
        return Command((r.torque_command_nm * g, l.torque_command_nm * g), True)

    def _tick(self) -> bool:
        """The drives judge their watch on the master at this period; True if one reacted."""
        reacted = False
        t = self.emu.t
        for d in self.drives:
            reacted |= d.tick(t)
        return reacted

    def _raise_due_faults(self, t: float) -> None:
        for f in self.bus_faults:
            if f.kind in ("drive_silent", "drive_emcy") and t >= f.t_start and id(f) not in self._raised:
                self._raised.add(id(f))
                for d in self.drives:
                    if f.hits(d.node.id):
                        d.go_silent() if f.kind == "drive_silent" else d.fault(f.emcy)

    # ------------------------------------------------------------------ no SYNC: the wall clock
    def _free_run(self) -> None:
        while not self._stop.wait(self.period):
            try:
                with self.lock:
                    self.free_run(self.wall())
            except BaseException as exc:  # surfaced by the command, as a SYNC's error is
                self.error = exc
                return

    def free_run(self, now: float, max_periods: int = 1000) -> int:
        """Advance the world to monotonic time ``now`` if the SYNCs stopped (see above);
        at most ``max_periods`` at once (a machine that paused catches up over several
        calls). Returns the periods run. The emulator's thread calls it every period."""
        if self._last_counter is None:
            return 0  # no controller yet: the world waits, motors off
        anchor, T = self.last_sync, self.period
        if self.counts["syncs"] < 2:  # only the start-up SYNC
            if now - anchor < self.settings.first_cycle_wait_s:
                return 0
            anchor += self.settings.first_cycle_wait_s
        if now - anchor <= self.settings.free_run_after_periods * T:
            return 0
        pending = getattr(self.bus, "pending", None)
        if pending is not None and pending():
            self.counts["free_run_deferred"] += 1
            return 0  # frames wait to be received (this process was not scheduled): the SYNC may be among them
        due = min(max_periods, int((now - anchor) / T + 1e-6) - self._ahead)
        for _ in range(due):
            self._free_period()
        return max(0, due)

    def _free_period(self) -> None:
        emu = self.emu
        emu.write(self._command())
        if self.faults.stalls:
            emu.jammed = self.faults.stalled(emu.t)
        emu.advance(self.period)
        self.periods += 1
        self._ahead += 1
        if self._ahead < SYNC_COUNTER_MAX:  # what the drives latch at this boundary, should its SYNC come late
            self._latched[self._ahead] = self._latch()
        self.counts["free_periods"] += 1
        if self.on_period is not None and any(d.sm.enabled for d in self.drives):
            tr = emu.truth()
            self.on_period(emu.t, tr.x, tr.y)
        if self.sender is not None and self.periods % self._imu_every == 0:
            self._send_imu()
        self._raise_due_faults(emu.t)
        self._tick()
        p = emu.plant
        if (
            self.rest is None
            and any(d.losses for d in self.drives)
            and max(abs(p.w_r), abs(p.w_l)) < self.settings.rest_rad_s
        ):
            self.rest = {"t": round(emu.t, 6), "wall": time.time()}

    def _send(self, node: int, cob_id: int, frame: bytes, t: float) -> None:
        for f in self.bus_faults:
            if (
                f.kind in ("can_lost", "can_late", "can_corrupt")
                and t >= f.t_start
                and f.hits(node)
                and self._frames_left[id(f)] > 0
            ):
                self._frames_left[id(f)] -= 1
                if f.kind == "can_lost":
                    self.counts["frames_lost"] += 1
                    return
                if f.kind == "can_late":
                    self.counts["frames_late"] += 1
                    timer = threading.Timer(f.delay_ms * 1e-3, self.network.send_message, (cob_id, frame))
                    timer.daemon = True
                    timer.start()
                    return
                self.counts["frames_corrupted"] += 1
                frame = frame[:-1]
                break
        self.network.send_message(cob_id, frame)

    # ------------------------------------------------------------------ the IMU
    def _send_imu(self) -> None:
        emu, p = self.emu, self.emu.plant
        rp = emu.config.robot
        v = 0.5 * rp.r * (p.w_r + p.w_l)
        yaw_rate = rp.r * (p.w_r - p.w_l) / (2.0 * rp.b)
        dt = self.imu.dt
        f, w = planar_body_motion(v, (v - self._v_prev) / dt, yaw_rate)
        self._v_prev = v
        accel, gyro = self.imu.sample(f, w)
        enc = self.sender.encoder
        msg = self.mavlink_faults.apply(enc.encode(self.sender.message, p.t, accel, gyro), p.t)
        self.sender.send(msg)
        self.counts["imu_messages"] += 1
        if self.periods % max(1, round(1.0 / self.period)) < self._imu_every:
            self.sender.send(enc.heartbeat())  # about once a second of plant time

    # ------------------------------------------------------------------ results
    def summary(self) -> dict:
        with self.lock:
            failure = self.failure
            p = self.emu.plant
            return {
                "periods": self.periods,
                "plant_t": self.emu.t,
                "counts": {**self.counts, **self.mavlink_faults.counts},
                "error": None if failure is None else repr(failure),
                "drives": {
                    d.node.id: {
                        "state": d.sm.state,
                        "torque_nm": d.torque_command_nm,
                        "loss": d.loss,
                        "losses": len(d.losses),
                        "emcy_sent": [f"0x{c:04X}" for c in d.emcy_sent],
                        **{k: v for k, v in d.counts.items() if k != "sync"},
                    }
                    for d in self.drives
                },  # the SYNCs are the emulator's (counts)
                "wheel_speeds_rad_s": [p.w_r, p.w_l],
                "rest": self.rest,
                "first_cycle_s": self.first_cycle_s,
                "bus": self.bus.stats() if hasattr(self.bus, "stats") else {},
            }

    @property
    def failure(self) -> BaseException | None:
        """What stopped the emulator: its own SYNC handling, or the bus's receive thread."""
        notifier = self.network.notifier
        return self.error or (notifier.exception if notifier is not None else None)

    def close(self) -> None:
        self._stop.set()
        if self._free_thread is not None:
            self._free_thread.join(1.0)
        try:
            for d in self.drives:
                d.node.nmt.stop_heartbeat()
            self.network.disconnect()
        except Exception as exc:  # a receive thread that died: reported, the rest still closed
            self.error = self.error or exc
        finally:
            if self.sender is not None:
                self.sender.close()
            self.bus.shutdown()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# A drive's objects are integers: a NaN sensor fault reaches the bus as the extreme value
# (the watchdog sees an encoder jump or an overcurrent), never as a number that looks sound.
def _counts(x: float) -> int:
    return int(x) if math.isfinite(x) else -(2**31)


def _amps(x: float) -> float:
    return x if math.isfinite(x) else 1e9
