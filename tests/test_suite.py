"""The suite itself: the README's test command is CI's, the tiers are declared where
pytest reads them, a fast test that sleeps or starts a process fails naming its mark,
and load-skips are counted at the end of a run."""

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TIERS = ("fast", "realtime", "subprocess", "browser", "reproduction", "slow", "exclusive")


def _readme_commands() -> list[str]:
    block = re.search(r"```sh\n(.*?)\n```", (ROOT / "README.md").read_text(), re.S)
    assert block, "README.md starts with a sh block of its two commands"
    return block.group(1).splitlines()


def test_the_readmes_test_command_is_what_ci_runs():
    demo, tests = _readme_commands()
    assert demo.endswith("uv run rig demo")
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1] == tests
    assert tests.endswith("uv run sh tests/run")


def test_every_tier_is_declared_and_named_in_the_readme():
    markers = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["markers"]
    declared = {m.split(":")[0] for m in markers}
    assert declared == set(TIERS)
    readme = (ROOT / "README.md").read_text()
    for tier in TIERS:
        assert f"-m {tier}" in readme, tier


def test_tests_run_has_the_static_checks_before_the_tests():
    script = (ROOT / "tests" / "run").read_text()
    steps = ("step ruff check", "step ruff format --check", "step mypy", 'step pytest -q -n 3 --dist loadgroup -m "not')
    order = [script.index(step) for step in steps]
    assert order == sorted(order)
    assert '-m "not exclusive"' in script and "-m exclusive" in script


INNER = """
import subprocess, time
import pytest

def test_pure():
    assert 1 + 1 == 2

def test_sleeps():
    time.sleep(0.001)

def test_starts_a_process():
    subprocess.run(["true"])

@pytest.mark.realtime
def test_may_sleep():
    time.sleep(0.001)

@pytest.mark.realtime
def test_paused(load_skip):
    assert True  # its invariants
    load_skip("the machine paused the run at period 7")
"""


@pytest.mark.realtime  # its inner session sleeps: the guard under test is this test's own too
def test_the_fast_tier_guards_itself_and_load_skips_are_counted(pytester, monkeypatch):
    monkeypatch.delenv("RIG_LOAD_SKIPS", raising=False)  # the inner run's are not this run's
    pytester.makeconftest("from tests.conftest import *  # noqa: F403\n")
    pytester.makepyfile(test_inner=INNER)
    pytester.syspathinsert(ROOT)
    res = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    res.assert_outcomes(passed=4, failed=1, errors=1)
    out = res.stdout.str()
    assert "a fast test slept 1 times" in out and "mark it @pytest.mark.realtime" in out
    assert "a fast test started a process: mark it @pytest.mark.subprocess" in out
    assert "test_inner.py::test_paused: the machine paused the run at period 7" in out
    assert "load-skips: 1 comparison(s) not judged" in out
    fast = pytester.runpytest_inprocess("-p", "no:cacheprovider", "-m", "fast")
    fast.assert_outcomes(passed=2, failed=1, errors=1, deselected=2)  # the sleeper errs at teardown
