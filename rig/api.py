"""The rig from Python (a notebook, a pytest fixture, a user's CI), without the command
line: load a scenario, run it with one of the rig's schemes or a controller class of
your own, read the result. The same loop, watchdog, limits and emulator as
``rig run`` / ``rig control``.

    from rig.api import load_scenario, run

    result = run("robot-circle", controller=MyController, duration_s=5.0)
    result.metrics["mean_abs_mm"], result.faults, result.latched

``MyController(config, pose0)`` needs ``step(measurement, reference) -> Command``
(``controller.contract``); ``reset()`` and ``diag`` are used where it has them
(docs/python-api.md).
"""

from __future__ import annotations

from drivers.timebase import MONOTONIC, TimeSource
from rig.robots.wmr.robot import prepared
from rig.runtime.loop import LoopResult
from rig.scenario.wmr import Scenario, ScenarioError, load_scenario

__all__ = ["LoopResult", "Scenario", "ScenarioError", "load_scenario", "run"]


def run(
    scenario: str | Scenario,
    *,
    controller: str | type | None = None,
    clock: str = "lockstep",
    duration_s: float | None = None,
    disturbance: bool = True,
    sinks=(),
    time_source: TimeSource = MONOTONIC,
) -> LoopResult:
    """One run of a scenario (a name, a path or a loaded ``Scenario``) on its emulator:
    ``controller`` a scheme's name, ``module:Class`` or a class (default: the
    scenario's); ``clock`` "lockstep" (deterministic, as fast as the machine allows) or
    "realtime"; ``sinks`` called each period as ``sink(sample)``
    (``controller.contract.Sample``)."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    with prepared(
        sc,
        clock=clock,
        controller=controller,
        duration_s=duration_s,
        disturbance=disturbance,
        sinks=sinks,
        time_source=time_source,
    ) as loop:
        return loop.run()
