"""What the rig's AFC scheme for the pendulum adds, on the section VII steps: the same LQ
outer loop in wheel accelerations with and without the AFC loop proper (the disturbance
estimate Q_i of Eq. 46 fed back; ``AfcConfig.disturbance_feedback``), and without the
quick compensation of Eq. 47, on the nominal robot and on one off its model
(``rig.reproduce.pendulum.MISMATCH``: heavier, on a rougher floor). ``rig reproduce
pendulum`` reports the same comparison ("What the AFC loop adds")."""

import numpy as np
import pytest

from controller.pendulum.afc import AfcConfig
from controller.pendulum.controllers import PendulumControllerConfig
from rig.reproduce.pendulum import mismatched_robot, simulate, steady_errors, table_v

pytestmark = pytest.mark.slow  # six 21 s runs of the steps in lockstep


def _run(robot, **afc):
    log = simulate(
        "AFC",
        controller=PendulumControllerConfig(afc=AfcConfig(**afc)),
        emulator=mismatched_robot() if robot == "mismatched" else None,
    )
    sae = table_v(log)["SAE"]
    return {
        "e_v": sae[0],
        "e_sigma": sae[1],
        "steady": steady_errors(log),
        "tilt_deg": float(np.degrees(np.abs(log["theta3"]).max())),
    }


@pytest.fixture(scope="module", params=["nominal", "mismatched"])
def runs(request):
    robot = request.param
    return robot, _run(robot), _run(robot, disturbance_feedback=False)


def test_the_afc_loop_tracks_speed_and_yaw_rate_better_than_the_outer_loop_alone(runs):
    robot, afc, outer = runs
    # the friction, the body's pull and the model's errors, estimated and fed back:
    # a quarter or more off the speed and yaw-rate error integrals (measured: e_v 55 / 83
    # nominal, 120 / 166 mismatched; e_sigma 11 / 20, 12 / 61)
    assert afc["e_v"] < 0.75 * outer["e_v"], (afc, outer)
    assert afc["e_sigma"] < 0.75 * outer["e_sigma"], (afc, outer)
    # the 0.4 m/s step's steady error: the outer loop alone leaves the friction's share
    assert afc["steady"][0] < 0.7 * outer["steady"][0], (afc["steady"], outer["steady"])
    if robot == "nominal":
        assert afc["steady"][0] < 0.1 * outer["steady"][0]
    # both keep the body's sway bounded (the paper's LQG swings to 29.9 deg on these steps)
    assert max(afc["tilt_deg"], outer["tilt_deg"]) < 35.0


def test_the_quick_compensation_lowers_the_speed_error():
    with_qc, without = _run("nominal"), _run("nominal", qc_gain=0.0)
    assert with_qc["e_v"] < without["e_v"] and with_qc["e_sigma"] < without["e_sigma"]
