"""The two runners over the plant protocol (drivers.sim.backend): a scripted plant in
lockstep and on virtual time, the threaded runner's hooks, the MAVLink IMU's hooks, and
every robot's backends leaving zero torque with the motors disabled when closed."""

import math

import pytest

from drivers.interface import ZERO_COMMAND, Command, HardwareContext, HardwareInterface, ImuSample, Measurement, Truth
from drivers.sim.arm.backend import ArmHardware, ThreadedArmHardware
from drivers.sim.backend import EmulatorHardware, ThreadedEmulatorHardware
from drivers.sim.faults import from_mapping
from drivers.sim.pendulum.backend import (
    MavlinkImu,
    MavlinkPendulumHardware,
    PendulumHardware,
    ThreadedPendulumHardware,
)
from drivers.sim.pendulum.plant import PendulumEmulatorConfig, VirtualPendulum
from drivers.timebase import ManualTime

T = 1e-3
NS = 1_000_000


class Scripted:
    """A SimPlant whose wheels turn one count a period per N m held; it keeps what the
    runner did to it."""

    def __init__(self) -> None:
        self.t = 0.0
        self.counts = 0.0
        self.held = (0.0, 0.0)
        self.enabled = False
        self.jams: list = []
        self.commands: list = []

    def read(self) -> Measurement:
        return Measurement(self.t, (self.counts, -self.counts), (self.held[0], self.held[1]))

    def write(self, command: Command) -> None:
        self.commands.append(command)
        self.held, self.enabled = (command.torque if command.enable else (0.0, 0.0)), command.enable

    def advance(self, period: float) -> None:
        self.counts += self.held[0]
        self.t = round(self.t / period + 1) * period

    def truth(self) -> Truth:
        return Truth(self.t, self.counts, 0.0, 0.0, self.held[0], self.held[1])

    def jam(self, wheels) -> None:
        self.jams.append((self.t, wheels))

    def drive_targets(self) -> tuple[float, float]:
        return self.held


def test_lockstep_steps_the_plant_through_its_faults_and_closes_it_at_zero():
    plant = Scripted()
    stall = from_mapping({"kind": "motor_stall", "t_start": 2 * T, "duration_s": 2 * T, "wheel": "left"}, "x")
    stale = from_mapping({"kind": "stale", "t_start": 3 * T, "duration_s": T}, "x")
    hw = EmulatorHardware(plant, period=T, faults=(stall, stale))
    seen = []
    for _ in range(6):
        seen.append(hw.read().encoder_counts[0])
        hw.write(Command((2.0, 1.0)))
        hw.advance(T)
    assert seen == [0.0, 2.0, 4.0, 4.0, 8.0, 10.0]  # 3 T's reading held (stale) at 3 T
    assert [w for _, w in plant.jams[2:4]] == [(False, True), (False, True)]
    assert plant.jams[0][1] == plant.jams[4][1] == (False, False)  # before and after the window
    assert hw.hardware_torque_target() == (2.0, 1.0) and hw.truth() == plant.truth()
    hw.close()
    assert plant.commands[-1] == ZERO_COMMAND and not plant.enabled and hw.hardware_torque_target() == (0.0, 0.0)


class Hooks:
    def __init__(self) -> None:
        self.due: list = []
        self.closed = 0

    def ticked(self, due):
        self.due.append(due.t)

    def received(self, m, run_time):
        return m._replace(encoder_counts=(run_time(), m.encoder_counts[1]), current=(5.0, m.current[1]))

    def stats(self):
        return {"link": len(self.due)}

    def close(self):
        self.closed += 1


def test_the_threaded_runner_calls_its_hooks_on_its_schedule_and_closes_them_after_the_last_write():
    plant, hooks, now = Scripted(), Hooks(), ManualTime(start_ns=10 * NS)
    nan = from_mapping({"kind": "nan", "t_start": 0.0, "sensor": "current", "wheel": "right"}, "x")
    hw = ThreadedEmulatorHardware(plant, period=T, faults=(nan,), phase=0.5, time_source=now, hooks=hooks)
    t0 = now.ns + NS
    hw.start(t0)
    assert not hw.threaded
    now.ns = t0 + 3 * NS
    m = hw.read()
    assert hooks.due == [0.0, T, 2 * T]  # ticks 0-2 ran (due at 0.5, 1.5, 2.5 T): the samples whose time came
    assert m.t == pytest.approx(3 * T)
    assert 3 * T < m.encoder_counts[0] < 3.1 * T  # the hook's reading: stamped with the run's time when read
    assert math.isnan(m.current[0])  # the faults act on what the hook returned
    assert hw.stats()["link"] == 3
    hw.write(Command((1.0, 1.0)))
    hw.close()
    assert hooks.closed == 1 and plant.commands[-1] == ZERO_COMMAND and not plant.enabled


class Relay:
    def __init__(self, drain_fails=False) -> None:
        self.sent, self.polled, self.calls = [], [], []
        self.drain_fails = drain_fails

    def send(self, s):
        self.sent.append(s)

    def poll(self, now):
        self.polled.append(now)
        return "decoded"

    def stats(self):
        return {"sent": len(self.sent)}

    def drain(self):
        self.calls.append("drain")
        if self.drain_fails:
            raise OSError("gone")

    def close(self):
        self.calls.append("close")


def _imu(t):
    return ImuSample("emulator", t, t, (9.8, 0.0, 0.0), (0.0, 0.0, 0.0), True)


def test_the_mavlink_hooks_send_each_imu_sample_once_and_read_the_links_end():
    last = _imu(0.0)
    relay = Relay()
    hooks = MavlinkImu(relay, last)
    m = Measurement(0.0, (0.0, 0.0), (0.0, 0.0), True, None, last)
    hooks.ticked(m)  # the capture's last went with the capture
    hooks.ticked(m._replace(imu=None))
    new = _imu(0.01)
    hooks.ticked(m._replace(imu=new))
    hooks.ticked(m._replace(imu=new))
    assert relay.sent == [new]
    assert hooks.received(m, lambda: 0.25).imu == "decoded" and relay.polled == [0.25]
    assert hooks.stats() == {"imu": {"sent": 1}}
    hooks.close()
    assert relay.calls == ["drain", "close"]
    failing = Relay(drain_fails=True)
    with pytest.raises(OSError):
        MavlinkImu(failing, None).close()
    assert failing.calls == ["drain", "close"]


def test_the_pendulums_run_clock_starts_after_its_capture():
    emu = VirtualPendulum(PendulumEmulatorConfig())
    capture = emu.capture_at_rest(30, 0.01)
    newest = capture[-1]
    emu.start_run(newest)
    assert emu.t == 0.0 and emu.read().imu is newest
    while emu.imu_sample is newest:
        emu.advance(0.01)
    assert emu.imu_sample.t == pytest.approx(emu.imu.dt) and emu.t == pytest.approx(emu.imu.dt)


def _wmr(lockstep, now):
    from rig.robots.wmr.robot import open_hardware
    from rig.scenario.wmr import load_scenario

    sc = load_scenario("robot-circle")
    return open_hardware(sc, "lockstep" if lockstep else "realtime", (0.0, 0.0, 0.0), time_source=now)


def _pendulum(cls, now):
    return cls.open(
        HardwareContext(period=0.01, emulator=PendulumEmulatorConfig(), calibration_samples=20, time_source=now)
    )


def _arm(cls, now):
    return cls.open(HardwareContext(period=T, calibration_samples=50, time_source=now))


BACKENDS = {
    "emulator": (lambda now: _wmr(True, now), Command((0.5, -0.5))),
    "emulator-threaded": (lambda now: _wmr(False, now), Command((0.5, -0.5))),
    "pendulum": (lambda now: _pendulum(PendulumHardware, now), Command((0.0, 0.0), True, (1.0, -1.0))),
    "pendulum-threaded": (lambda now: _pendulum(ThreadedPendulumHardware, now), Command((0.0, 0.0), True, (1.0, -1.0))),
    "arm": (lambda now: _arm(ArmHardware, now), Command((3.0, -2.0))),
    "arm-threaded": (lambda now: _arm(ThreadedArmHardware, now), Command((3.0, -2.0))),
}


@pytest.mark.parametrize("name", BACKENDS)
def test_every_emulated_backend_closes_at_zero_with_the_motors_disabled(name):
    opener, cmd = BACKENDS[name]
    now = ManualTime(start_ns=10 * NS)
    hw = opener(now)
    assert hw.name == name
    step = hw.period
    if hw.lockstep:
        hw.read()
        hw.write(cmd)
        hw.advance(step)
    else:
        t0 = now.ns + NS
        hw.start(t0)
        for k in range(1, 4):
            now.ns = t0 + int(k * step * 1e9)
            hw.read()
            hw.write(cmd)
    assert hw.hardware_torque_target() != (0.0, 0.0)
    assert hw.truth()[0] == pytest.approx(hw.emulator.t)
    with hw:
        pass
    assert hw.closed and hw.last_command == ZERO_COMMAND
    assert hw.hardware_torque_target() == (0.0, 0.0) == hw.emulator.drive_targets()


@pytest.mark.parametrize(
    "cls",
    [
        EmulatorHardware,
        ThreadedEmulatorHardware,
        PendulumHardware,
        ThreadedPendulumHardware,
        MavlinkPendulumHardware,
        ArmHardware,
        ThreadedArmHardware,
    ],
)
def test_each_backend_is_one_chain_of_single_inheritance_down_from_the_interface(cls):
    chain = cls.__mro__
    assert all(len(c.__bases__) == 1 for c in chain[:-1]), chain  # no mixins
    assert HardwareInterface in chain
