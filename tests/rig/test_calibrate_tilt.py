"""``rig calibrate tilt``: the Kalman tilt's covariances from a stationary capture of the
emulated pendulum and of an IMU on MAVLink, against the sensors' own noise model (closed
forms), and the printed ``[tilt]`` section read back by a pendulum scenario."""

import json
import math
import threading

import numpy as np
import pytest

from drivers.mavlink.link import ImuSender
from drivers.sim.components.imu import ImuModel, ImuParams
from drivers.sim.pendulum.plant import PendulumEmulatorConfig
from rig.cli import main
from rig.robots.pendulum.robot import PENDULUM_DIR, load

G = 9.80665


def test_the_emulated_capture_gives_the_sensors_noise_and_the_gyros_bias(capsys):
    assert main(["calibrate", "tilt", "--seconds", "10", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    imu = PendulumEmulatorConfig().imu
    assert r["samples"] == 1000 and r["rate_hz"] == imu.rate_hz
    # the gyro's white noise (0.03 dps/sqrt(Hz) at 100 Hz: 0.0052 rad/s) over one step, squared;
    # its 17.5 mdps digit is far below it. 1000 samples (seed 0): the variance within 10 %.
    sd = imu.gyro_noise_density * math.sqrt(imu.rate_hz)
    assert r["tilt"]["q_angle"] == pytest.approx((sd / imu.rate_hz) ** 2, rel=0.1)
    # the accelerometer's noise at rest (2.2 mg) is below its 18 mg digit: every sample reads
    # the same code, so R is the digit's uniform quantisation, (digit / g)^2 / 12
    assert r["tilt"]["r_angle"] == pytest.approx((imu.accel_resolution / G) ** 2 / 12, rel=1e-9)
    # the initial state: level, and the gyro's bias (its z axis, the pitch rate's opposite)
    assert abs(r["initial"]["theta3_rad"]) < 1e-3
    assert r["initial"]["gyro_bias_rad_s"] == pytest.approx(-imu.gyro_bias[2], abs=1e-3)


def test_the_printed_section_is_what_a_pendulum_scenario_reads(capsys, tmp_path):
    assert main(["calibrate", "tilt", "--seconds", "5"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(
        "# rig calibrate tilt: 5.0 s at rest from the emulated pendulum of pendulum-steps (500 samples"
    )
    p = tmp_path / "p.toml"
    p.write_text(f'extends = "{PENDULUM_DIR / "pendulum-steps.toml"}"\n{text}')
    tilt = load(p).sections["tilt"]
    assert main(["calibrate", "tilt", "--seconds", "5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)["tilt"]
    assert (tilt.q_angle, tilt.q_bias, tilt.r_angle, tilt.rate_hz) == (r["q_angle"], r["q_bias"], r["r_angle"], 100.0)


def test_the_tilt_section_reaches_the_controller(tmp_path):
    from rig.robots.pendulum.robot import prepare

    p = tmp_path / "p.toml"
    p.write_text(f'extends = "{PENDULUM_DIR / "pendulum-steps.toml"}"\n[tilt]\nr_angle = 1e-4\nq_bias = 1e-10\n')
    hw, loop = prepare(load(p), "lockstep", duration_s=0.1)
    with hw:
        kf = loop.ctrl.inner.estimator.tilt.kf
        assert kf.R[0, 0] == 1e-4 and kf.Q[1, 1] == 1e-10
    p.write_text(f'extends = "{PENDULUM_DIR / "pendulum-steps.toml"}"\n[tilt]\nr_angle = -1.0\n')
    with pytest.raises(ValueError, match=r"p.toml.*r_angle.*-1"):
        load(p)


@pytest.mark.realtime
def test_an_imu_on_mavlink_is_captured_by_its_own_time_stamps(capsys):
    """A still IMU (its noise model, a bias) sending HIGHRES_IMU over UDP on loopback at
    100 Hz of its own time, faster than real time: the rate comes from the stamps."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    params = ImuParams(gyro_bias=(0.0, 0.0, 0.02), seed=3)
    model = ImuModel(params)
    # level, x along the body (up): the accelerometer reads +g on x at rest (the pendulum's axes)
    samples = [model.sample(np.array([G, 0.0, 0.0]), np.zeros(3)) for _ in range(600)]

    def send():
        threading.Event().wait(0.5)  # the capture binds its port first (UDP sent before is lost)
        with ImuSender(f"udpout:127.0.0.1:{port}") as tx:
            for k, (acc, gyr) in enumerate(samples):
                tx.send(tx.encoder.highres_imu(1.0 + k / 100.0, acc, gyr))
                if k % 50 == 0:
                    threading.Event().wait(0.01)

    th = threading.Thread(target=send)
    th.start()
    try:
        code = main(["calibrate", "tilt", "--mavlink", f"udpin:127.0.0.1:{port}", "--seconds", "4", "--json"])
    finally:
        th.join()
    out = capsys.readouterr()
    assert code == 0, out.err
    r = json.loads(out.out)
    assert r["rate_hz"] == pytest.approx(100.0, rel=1e-6) and r["samples"] == 400
    sd = params.gyro_noise_density * math.sqrt(100.0)
    assert r["tilt"]["q_angle"] == pytest.approx((sd / 100.0) ** 2, rel=0.25)
    sd_a = params.accel_noise_density * math.sqrt(100.0) / G  # the angle's noise at rest, rad
    assert r["tilt"]["r_angle"] == pytest.approx(sd_a**2, rel=0.25)
    assert r["initial"]["gyro_bias_rad_s"] == pytest.approx(-0.02, abs=2e-3)


@pytest.mark.realtime
def test_a_capture_too_short_or_an_imu_not_there_is_one_clear_line(capsys):
    assert main(["calibrate", "tilt", "--seconds", "2"]) == 1
    assert "at least 3 s" in capsys.readouterr().err
    assert main(["calibrate", "tilt", "--mavlink", "udpin:127.0.0.1:9", "--seconds", "3"]) == 1
    err = capsys.readouterr().err
    assert "rig calibrate tilt: IMU on udpin:127.0.0.1:9: no valid sample" in err and "Traceback" not in err


def test_the_capture_is_of_the_scenarios_emulated_robot(capsys, tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(
        f'extends = "{PENDULUM_DIR / "pendulum-steps.toml"}"\n'
        "[emulator.imu]\ngyro_bias = [0.0, 0.0, 0.05]\ngyro_noise_density = 0.001\n"
    )
    assert main(["calibrate", "tilt", str(p), "--seconds", "5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["initial"]["gyro_bias_rad_s"] == pytest.approx(-0.05, abs=1e-3)
    assert r["tilt"]["q_angle"] == pytest.approx((0.001 * 10.0 / 100.0) ** 2, rel=0.15)
    assert main(["calibrate", "tilt", "robot-circle"]) == 2  # bad usage: not a pendulum's scenario
    assert "robot-circle: not a pendulum scenario" in capsys.readouterr().err
    p.write_text(f'extends = "{PENDULUM_DIR / "pendulum-steps.toml"}"\n[emulator.imu]\ngyro_range = -1\n')
    assert main(["calibrate", "tilt", str(p)]) == 2  # a malformed scenario file
    assert "'emulator.imu'" in capsys.readouterr().err


def _capture(seconds=4.0, rate=100.0, sway_deg=0.0, gyro_bias=0.0, stuck_z=False, seed=1):
    """IMU samples of a robot at tilt 0.02 rad (plus a sway), the gyro's noise 0.003 rad/s."""
    from collections import namedtuple

    import numpy as np

    S = namedtuple("S", "t accel gyro")
    rng = np.random.default_rng(seed)
    out = []
    for k in range(int(seconds * rate)):
        t = k / rate
        th = 0.02 + math.radians(sway_deg) * math.sin(2 * math.pi * 0.5 * t)
        rate_th = math.radians(sway_deg) * 2 * math.pi * 0.5 * math.cos(2 * math.pi * 0.5 * t)
        acc = (9.81 * math.cos(th) + rng.normal(0, 0.01), 9.81 * math.sin(th) + rng.normal(0, 0.01), 0.0)
        gz = 0.0 if stuck_z else -(rate_th + gyro_bias) + rng.normal(0, 0.003)
        out.append(S(t, acc, (rng.normal(0, 0.003), rng.normal(0, 0.003), gz)))
    return out


@pytest.mark.parametrize(
    "kw, said",
    [
        ({}, None),
        ({"sway_deg": 17.0}, "the accelerometer's tilt moved"),
        ({"gyro_bias": 0.2}, "the gyro's pitch rate averages 0.200 rad/s"),
        ({"stuck_z": True}, "constant (0 rad/s) while its x and y axes move"),
    ],
)
def test_a_capture_that_is_not_stationary_or_reads_a_stuck_axis_is_refused(kw, said):
    from controller.pendulum.tilt import stationary_problem
    from rig.commands.calibrate import estimate

    samples = _capture(**kw)
    why = stationary_problem(samples, 100.0)
    if said is None:
        assert why is None and estimate(samples, 100.0)["samples"] == 400
    else:
        assert why is not None and said in why, why
        with pytest.raises(ValueError, match="refused: "):
            estimate(samples, 100.0)


def test_the_rocked_emulated_capture_prints_the_mounting(capsys):
    """The emulated IMU is mounted in the filter's frame: the mounting printed is the
    identity, within the accelerometer's 18 mg digit (0.1 deg)."""
    import tomllib

    assert main(["calibrate", "tilt", "--seconds", "4", "--rocked-seconds", "4"]) == 0
    text = capsys.readouterr().out
    assert "[tilt]" in text and "\n[hardware.imu]\nmount_rpy_deg = [" in text
    mount = tomllib.loads(text)["hardware"]["imu"]["mount_rpy_deg"]
    assert len(mount) == 3 and max(abs(v) for v in mount) < 0.1, mount
    assert main(["calibrate", "tilt", "--seconds", "4", "--rocked-seconds", "4", "--json"]) == 0
    m = json.loads(capsys.readouterr().out)["mount"]
    assert (
        m["determined"]
        and m["follow"] > 0.99
        and m["rocking_rad_s"] == pytest.approx(math.radians(15.0) * math.pi / math.sqrt(2), rel=0.02)
    )  # the RMS of A w cos(w t), w = pi at 0.5 Hz
    # no rocking: refused, one line, saying so
    assert main(["calibrate", "tilt", "--seconds", "4", "--rocked-seconds", "4", "--rock-deg", "0.5"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("rig calibrate tilt: no rocking: the gyro's largest rate is") and "Traceback" not in err


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_mounted_emulated_imu_is_recovered(seed):
    """The emulated robot's captures (its IMU model's noise, bias and digits) as an IMU
    mounted by a random rotation reads them: the estimate within 0.1 deg of it (20 seeds
    measured: at most 0.004 deg; the rotated gravity's noise dithers the 18 mg digit)."""
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    from rig.commands.calibrate import capture_emulated, estimate

    mount = Rotation.random(random_state=seed)
    inv = mount.inv()
    still, rate, digits, rocked = capture_emulated(4.0, PendulumEmulatorConfig(), 6.0)

    def turned(samples):
        return [replace(s, accel=tuple(inv.apply(s.accel)), gyro=tuple(inv.apply(s.gyro))) for s in samples]

    r = estimate(turned(still), rate, turned(rocked), **digits)["mount"]
    got = Rotation.from_euler("xyz", r["mount_rpy_deg"], degrees=True)
    assert r["determined"] and math.degrees((got * mount.inv()).magnitude()) < 0.1, (r, mount.as_euler("xyz", True))


@pytest.mark.realtime
def test_an_imu_on_mavlink_rocked_after_the_prompt_gives_its_mounting(capsys, monkeypatch):
    """An IMU mounted by a known rotation (its noise model, a bias) sending HIGHRES_IMU at
    twice real time: held still, then, after the prompt, rocked about the axle forward
    first. The two timed captures give the mounting within 0.5 deg."""
    import socket

    from scipy.spatial.transform import Rotation

    import rig.commands.calibrate as calibrate

    monkeypatch.setattr(calibrate, "ROCK_PROMPT_S", 0.1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    mount = Rotation.from_euler("xyz", [25.0, -10.0, 40.0], degrees=True)
    inv = mount.inv()
    model = ImuModel(ImuParams(gyro_bias=(0.01, -0.02, 0.02), seed=5))
    done = threading.Event()
    rock_from, amp, w = 6.0, math.radians(15.0), math.pi  # the IMU's own time, s; 0.5 Hz

    def send():
        threading.Event().wait(0.5)  # the capture binds its port first
        with ImuSender(f"udpout:127.0.0.1:{port}") as tx:
            k = 0
            while not done.is_set() and k < 4000:
                for _ in range(20):  # 0.2 s of samples each 0.1 s
                    t = k / 100.0
                    th = amp * math.sin(w * (t - rock_from)) if t > rock_from else 0.0
                    dth = amp * w * math.cos(w * (t - rock_from)) if t > rock_from else 0.0
                    f = inv.apply([G * math.cos(th), G * math.sin(th), 0.0])
                    acc, gyr = model.sample(f, inv.apply([0.0, 0.0, -dth]))
                    tx.send(tx.encoder.highres_imu(t, acc, gyr))
                    k += 1
                threading.Event().wait(0.1)

    th = threading.Thread(target=send)
    th.start()
    try:
        args = ["calibrate", "tilt", "--mavlink", f"udpin:127.0.0.1:{port}", "--seconds", "3", "--json"]
        code = main([*args, "--rocked-seconds", "5"])
    finally:
        done.set()
        th.join()
    out = capsys.readouterr()
    assert code == 0, out.err
    assert "now rock the robot about its axle, forward first" in out.err
    m = json.loads(out.out)["mount"]
    got = Rotation.from_euler("xyz", m["mount_rpy_deg"], degrees=True)
    assert m["determined"] and math.degrees((got * mount.inv()).magnitude()) < 0.5, m


def test_the_tilt_is_estimated_in_the_robots_frame_by_the_scenarios_mount(capsys, tmp_path):
    """An emulated IMU mounted turned ([emulator.imu] mount_rpy_deg): read by a scenario
    whose [hardware.imu] names that mount, the capture's tilt and gyro bias are the
    straight IMU's (the same seed: the same sensor noise, turned and back, quantised along
    the turned axes); without it,
    the tilt at rest is off by the turn. With a rocked capture the measured mount is the
    one applied, whatever [hardware.imu] says."""
    base = f'extends = "{PENDULUM_DIR / "pendulum-steps.toml"}"\n'
    turn = "mount_rpy_deg = [0.0, 0.0, 20.0]\n"  # 20 deg about the axle: a tilt offset, still stationary
    cases = {
        "straight": "",
        "turned": f"[emulator.imu]\n{turn}",
        "mounted": f"[emulator.imu]\n{turn}[hardware.imu]\n{turn}",
    }
    got = {}
    for name, text in cases.items():
        p = tmp_path / f"{name}.toml"
        p.write_text(base + text)
        assert main(["calibrate", "tilt", str(p), "--seconds", "4", "--json"]) == 0
        got[name] = json.loads(capsys.readouterr().out)
    s, t, m = (got[k]["initial"] for k in ("straight", "turned", "mounted"))
    assert math.degrees(abs(t["theta3_rad"] - s["theta3_rad"])) == pytest.approx(20.0, abs=0.5)
    # within one 18 mg digit (0.105 deg): the turned sensor quantises along its own axes
    assert m["theta3_rad"] == pytest.approx(s["theta3_rad"], abs=math.radians(0.105))
    assert m["gyro_bias_rad_s"] == pytest.approx(s["gyro_bias_rad_s"], abs=1e-9)
    assert got["mounted"]["applied_mount_rpy_deg"] == [0.0, 0.0, 20.0]
    assert (
        main(["calibrate", "tilt", str(tmp_path / "turned.toml"), "--seconds", "4", "--rocked-seconds", "4", "--json"])
        == 0
    )
    r = json.loads(capsys.readouterr().out)
    assert r["applied_mount_rpy_deg"] == r["mount"]["mount_rpy_deg"] and r["mount"]["determined"]
