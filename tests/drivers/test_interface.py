"""The hardware interface's base class: limits in front of every write, validity of
readings, zero torque on close by any path."""

import math

import pytest

from drivers import BACKENDS, backend_class
from drivers.interface import ZERO_COMMAND, Command, CommandLimiter, HardwareInterface, Limits, Measurement


class Loopback(HardwareInterface):
    """A backend of two small methods: what it was last given, and a scripted reading."""

    name = "loopback"

    def __init__(self, reading, **kw):
        super().__init__(**kw)
        self.reading = reading
        self.sent = []
        self.closed_backend = False

    def _read(self):
        return self.reading

    def _write(self, cmd):
        self.sent.append(cmd)

    def _close(self):
        self.closed_backend = True


GOOD = Measurement(0.0, (0.0, 0.0), (0.0, 0.0))


def test_magnitude_limit_is_the_smaller_of_torque_and_current_times_kt():
    lim = Limits(torque_nm=5.0, current_a=2.0, torque_constant=1.5)  # 3 N m through the drive
    c = CommandLimiter(lim, 1e-3)
    assert c.apply(Command((10.0, -10.0))).torque == (3.0, -3.0)
    assert c.apply(Command((1.0, -2.0))).torque == (1.0, -2.0)
    assert c.clamped == 1


def test_rate_limit_per_period():
    lim = Limits(torque_rate_nm_per_s=100.0, current_rate_a_per_s=1000.0, torque_constant=1.0)
    c = CommandLimiter(lim, 1e-3)  # 0.1 N m per write
    out = [c.apply(Command((1.0, -1.0))).torque for _ in range(12)]
    assert out[0] == pytest.approx((0.1, -0.1))
    assert out[4] == pytest.approx((0.5, -0.5))
    assert out[9] == pytest.approx((1.0, -1.0))
    assert out[11] == (1.0, -1.0)
    down = c.apply(Command((0.0, 0.0))).torque  # an enabled zero is ramped
    assert down == pytest.approx((0.9, -0.9))


def test_disable_is_immediate_and_resets_the_ramp():
    c = CommandLimiter(Limits(torque_rate_nm_per_s=100.0), 1e-3)
    for _ in range(5):
        c.apply(Command((1.0, 1.0)))
    assert c.apply(Command((1.0, 1.0), False)) == ZERO_COMMAND
    assert c.apply(Command((1.0, 1.0))).torque == pytest.approx((0.1, 0.1))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_becomes_the_safe_state(bad):
    c = CommandLimiter(Limits(), 1e-3)
    assert c.apply(Command((bad, 0.0))) == ZERO_COMMAND
    assert c.refused == 1


def test_limits_refuse_nonsense():
    with pytest.raises(ValueError, match="torque_nm"):
        Limits(torque_nm=0.0)
    with pytest.raises(ValueError, match="torque_constant"):
        Limits(torque_constant=math.inf)


def test_read_flags_non_finite_readings_invalid_and_counts_them():
    hw = Loopback(Measurement(0.0, (math.nan, 0.0), (0.0, 0.0)))
    m = hw.read()
    assert not m.valid and hw.invalid == 1
    hw.reading = GOOD
    assert hw.read().valid and hw.invalid == 1


def test_write_returns_what_was_sent_after_limits():
    hw = Loopback(GOOD, limits=Limits(torque_nm=1.0))
    sent = hw.write(Command((4.0, -0.5)))
    assert sent.torque == (1.0, -0.5)
    assert hw.sent[-1] == sent == hw.last_command


def test_leaving_a_with_block_by_an_exception_writes_zero_torque_once():
    hw = Loopback(GOOD)
    with pytest.raises(RuntimeError):
        with hw:
            hw.write(Command((2.0, 2.0)))
            raise RuntimeError("boom")
    assert hw.sent[-1] == ZERO_COMMAND and hw.last_command == ZERO_COMMAND
    assert hw.closed_backend
    n = len(hw.sent)
    hw.close()  # idempotent
    assert len(hw.sent) == n


def test_backends_are_chosen_by_name():
    assert set(BACKENDS) >= {"emulator", "emulator-threaded"}
    assert backend_class("emulator").lockstep
    assert not backend_class("emulator-threaded").lockstep
    with pytest.raises(ValueError, match="expected one of"):
        backend_class("carrier-pigeon")
