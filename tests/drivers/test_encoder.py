"""Hand-computed checks of the quadrature encoder."""

import math
import random

import pytest

from drivers.sim.components.encoder import EncoderParams, QuadratureEncoder

# default: 2000 counts/motor rev * 10 = 20000 counts per wheel rev
RPC = 2 * math.pi / 20000.0


def test_resolution():
    enc = QuadratureEncoder()
    assert enc.wheel_rad_per_count == pytest.approx(RPC)  # 3.14159e-4 rad
    assert enc.params.counts_per_wheel_rev == 20000.0


@pytest.mark.parametrize(
    "theta,counts",
    [
        (0.0, 0),
        (1.0, 3183),  # 1 * 20000 / 2pi = 3183.0988
        (-1.0, -3184),  # floor(-3183.0988)
        (2 * math.pi, 20000),
        (-2 * math.pi, -20000),
        (math.pi / 2, 5000),
        (0.5 * RPC, 0),
        (-0.5 * RPC, -1),
        (-1e-12, -1),
        (0.999 * RPC, 0),
        (1.001 * RPC, 1),
    ],
)
def test_hand_counts(theta, counts):
    c = QuadratureEncoder().read(theta)
    assert c == counts
    assert isinstance(c, int)


@pytest.mark.parametrize("k", [1, 7, 12345, -1, -7, -12345, 10**6, -(10**6)])
def test_exact_count_boundaries(k):
    enc = QuadratureEncoder()
    assert enc.read(k * RPC) == k
    assert enc.read((k - 1e-3) * RPC) == k - 1
    assert enc.read((k + 1e-3) * RPC) == k


def test_wheel_mounted_ignores_gear_ratio():
    enc = QuadratureEncoder(EncoderParams(on_motor_shaft=False, gear_ratio=10.0))
    assert enc.wheel_rad_per_count == pytest.approx(2 * math.pi / 2000)
    assert enc.read(1.0) == 318  # 2000/2pi = 318.31
    assert enc.read(-1.0) == -319


def test_motor_shaft_gearing():
    enc = QuadratureEncoder(EncoderParams(counts_per_rev=4096, gear_ratio=6.5))
    # one wheel rev = 6.5 motor revs = 26624 counts
    assert enc.read(2 * math.pi) == 26624
    assert enc.read(math.pi / 4) == 3328  # 26624 / 8
    assert enc.counts_to_wheel_rad(26624) == pytest.approx(2 * math.pi)


def test_reference_angle_and_reset():
    enc = QuadratureEncoder(theta0_wheel_rad=1.0)
    assert enc.read(1.0) == 0
    assert enc.read(1.0 + 10.5 * RPC) == 10
    assert enc.read(1.0 - 10.5 * RPC) == -11
    enc.reset(-3.0)
    assert enc.read(-3.0) == 0
    assert enc.read(-3.0 + 2 * math.pi) == 20000


def test_round_trip_within_one_count():
    enc = QuadratureEncoder()
    rng = random.Random(1)
    for _ in range(5000):
        theta = rng.uniform(-200.0, 200.0)
        err = theta - enc.counts_to_wheel_rad(enc.read(theta))
        assert -1e-9 <= err < RPC * (1 + 1e-9)  # floor: angle is at or above the count


def test_ideal_mode_exact():
    enc = QuadratureEncoder(EncoderParams(ideal=True))
    c = enc.read(1.0)
    assert isinstance(c, float)
    assert c == pytest.approx(20000 / (2 * math.pi), rel=1e-15)  # 3183.0988...
    assert enc.counts_to_wheel_rad(enc.read(-0.123456)) == pytest.approx(-0.123456, rel=1e-14)


def test_params_validation():
    with pytest.raises(ValueError, match="counts_per_rev"):
        EncoderParams(counts_per_rev=0)
    with pytest.raises(ValueError, match="gear_ratio"):
        EncoderParams(gear_ratio=-1.0)
