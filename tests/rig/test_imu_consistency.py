"""The watchdog's IMU consistency check on the emulated pendulum (lockstep, in-process):
a wrongly mounted IMU, a stuck pitch-rate axis and a gyro bias step each latch an
``imu`` fault naming both tilt changes, within 2 W of the fault's start (W =
``imu_consistency_s``, 2 s: the two windows the test compares) plus a margin; a healthy
IMU on the bundled steps latches nothing, its disagreement far inside the bound."""

import dataclasses
import re

import pytest
from scipy.spatial.transform import Rotation

from rig.robots.pendulum.robot import PENDULUM_DIR, load, prepare
from rig.runtime.safety import SafetyConfig

STEPS = PENDULUM_DIR / "pendulum-steps.toml"
W = SafetyConfig().imu_consistency_s
BOUND = SafetyConfig().imu_consistency_deg
FIGURES = re.compile(
    r"over 2 s windows the gyro-propagated tilt changed ([-+][\d.]+) deg and the accelerometer's ([-+][\d.]+) deg"
)


def _scenario(tmp_path, text=""):
    p = tmp_path / "p.toml"
    p.write_text(f'extends = "{STEPS}"\n{text}')
    return load(p)


def _latched(result):
    first = [f for f in result.faults if f["latched"]]
    assert first and first[0]["reason"] == "imu", result.faults
    m = FIGURES.search(first[0]["detail"])
    assert m, first[0]["detail"]
    gyro, accel = float(m.group(1)), float(m.group(2))
    assert abs(gyro - accel) > BOUND - 0.1  # both figures, rounded to 0.1 deg
    return first[0]["t"]


@pytest.mark.parametrize(
    "fault, t_start",
    [
        ('kind = "imu_gyro_stuck"\nt_start = 0.5', 0.5),  # the z axis holds its value while the robot drives
        ('kind = "imu_gyro_bias"\nt_start = 0.5\ngyro_rad_s = 0.2', 0.5),  # 11 deg/s: 8x the gyro's own bias
    ],
)
def test_a_stuck_or_biased_gyro_latches_imu_within_two_windows(tmp_path, fault, t_start):
    sc = _scenario(tmp_path, f"[[fault]]\n{fault}\n")
    hw, loop = prepare(sc, "lockstep", duration_s=t_start + 2 * W + 0.5)
    _stop_at_latch(loop)
    with hw:
        result = loop.run()
    t = _latched(result)
    assert t_start < t <= t_start + 2 * W + 0.5
    assert result.last_command.enable is False


def _stop_at_latch(loop):
    loop.add_sink(lambda s: loop.stop("latched") if loop.wd.latched else None)


def _rotated(s, inv):
    return dataclasses.replace(
        s, accel=tuple(map(float, inv.apply(s.accel))), gyro=tuple(map(float, inv.apply(s.gyro)))
    )


def test_a_wrongly_mounted_imu_latches_imu(tmp_path):
    """The IMU turned 30 deg about the robot's forward axis (y): the accelerometer's tilt
    reads 1 / cos 30 of the tilt and the gyro's z axis cos 30 of its rate plus a part of
    the turn rate. The controller and the check start from the capture as it reads."""
    inv = Rotation.from_euler("y", 30.0, degrees=True).inv()
    hw, loop = prepare(_scenario(tmp_path), "lockstep", duration_s=W + 0.5)
    capture = [_rotated(s, inv) for s in hw.capture]
    loop.ctrl.calibrate(capture)
    check = loop.wd.imu_consistency
    check.reset()
    check.prime(capture)
    read = hw.read
    hw.read = lambda: (lambda m: m._replace(imu=_rotated(m.imu, inv)))(read())
    _stop_at_latch(loop)
    with hw:
        result = loop.run()
    assert _latched(result) <= W + 0.5


def test_consistency_off_and_bad_values(tmp_path):
    sc = _scenario(tmp_path, "[safety]\nimu_consistency = false\n")
    hw, loop = prepare(sc, "lockstep", duration_s=0.1)
    with hw:
        assert loop.wd.imu_consistency is None
    from rig.scenario.wmr import ScenarioError

    with pytest.raises(ScenarioError, match=r"p.toml: field 'safety.imu_consistency_s': bad value 0.0: must be > 0"):
        _scenario(tmp_path, "[safety]\nimu_consistency_s = 0.0\n")
    with pytest.raises(ScenarioError, match=r"p.toml\[0\]|gyro_rad_s"):
        _scenario(tmp_path, '[[fault]]\nkind = "imu_gyro_bias"\nt_start = 1.0\n')


@pytest.mark.slow
def test_a_healthy_imu_on_the_bundled_steps_latches_nothing(capsys):
    """21 s, every step of section VII: the run summary's peak disagreement (measured: 1.5
    deg) below a quarter of the bound."""
    import json

    from rig.cli import main

    assert main(["control", "pendulum-steps", "--clock", "lockstep", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    c = s["pendulum"]["imu_consistency"]
    assert s["faults"] == [] and s["periods"] == 2100 and (c["bound_deg"], c["window_s"]) == (BOUND, W)
    assert 0.0 < c["peak_deg"] < BOUND / 4, c
