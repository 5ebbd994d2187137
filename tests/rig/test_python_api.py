"""The rig from Python and a controller from outside it (rig.api, rig.runtime.plugins): the
example of docs/python-api.md run as a user runs it, by class, by module:Class on the
command line and in a scenario; a bad name refused at load; the Guard in front."""

import math
from pathlib import Path

import pytest

from controller.contract import ZERO_COMMAND, Command
from rig.api import ScenarioError, load_scenario, run
from rig.cli import main
from rig.exits import EXIT_USAGE
from rig.runtime.plugins import controller_class

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = f"{ROOT / 'docs' / 'examples' / 'pd_controller.py'}:WheelPD"


def test_the_example_controller_tracks_the_circle_from_python():
    result = run("robot-circle", controller=controller_class(EXAMPLE), duration_s=3.0)
    assert result.faults == [] and result.error is None and result.rejected == 0
    assert result.metrics_source == "truth" and result.metrics["mean_abs_mm"] < 20.0
    assert result.last_command == ZERO_COMMAND  # the loop's last write, whoever the controller


def test_module_class_on_the_command_line_and_in_a_scenario(tmp_path, capsys):
    assert main(["control", "robot-circle", "--clock", "lockstep", "--duration", "1", "--controller", EXAMPLE]) == 0
    assert f"running {EXAMPLE} on robot-circle" in capsys.readouterr().err
    sc = tmp_path / "mine.toml"
    sc.write_text(f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n[run]\ncontroller = "{EXAMPLE}"\n')
    by_file = run(str(sc), duration_s=1.0)
    by_flag = run("robot-circle", controller=EXAMPLE, duration_s=1.0)
    assert by_file.metrics == by_flag.metrics  # the same controller, the same run


@pytest.mark.parametrize(
    "spec, why",
    [
        ("no_such_module_here:Ctl", "cannot import no_such_module_here"),
        (f"{ROOT / 'docs' / 'examples' / 'pd_controller.py'}:Missing", "has no class Missing"),
        ("nowhere/at/all.py:Ctl", "no file nowhere/at/all.py"),
        ("BROKEN:Ctl", "cannot import BROKEN: ZeroDivisionError: division by zero"),
        ("PD-AFC-XX", "expected one of PD,"),
    ],
)
def test_a_controller_that_is_not_there_is_refused_when_the_scenario_loads(tmp_path, capsys, spec, why):
    broken = tmp_path / "broken.py"
    broken.write_text("1 / 0\n")  # a user's module that fails as it imports
    spec, why = spec.replace("BROKEN", str(broken)), why.replace("BROKEN", str(broken))
    sc = tmp_path / "bad.toml"
    sc.write_text(f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n[run]\ncontroller = "{spec}"\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(sc))
    assert str(sc) in str(exc.value) and "run.controller" in str(exc.value) and spec in str(exc.value)
    assert why in str(exc.value)
    assert main(["control", "robot-circle", "--controller", spec]) == EXIT_USAGE
    assert why in capsys.readouterr().err


class _Diverging:
    """Torques that turn into NaN after 0.5 s."""

    def __init__(self, config, pose0):
        pass

    def step(self, m, ref):
        return Command((math.nan, 0.0) if m.t >= 0.5 else (0.1, 0.1))


def test_a_users_nan_command_never_reaches_the_motors():
    seen = []
    result = run("robot-circle", controller=_Diverging, duration_s=1.0, sinks=(lambda s: seen.append(s.command),))
    assert result.rejected == 500  # every period from 0.5 s, counted by the Guard
    assert all(c == ZERO_COMMAND for c in seen[500:]) and seen[499] == Command((0.1, 0.1))
