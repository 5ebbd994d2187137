"""The suite's tiers, its guards and its load-skip count.

* Tiers (markers declared in pyproject.toml): a test marked ``realtime``,
  ``subprocess``, ``browser``, ``reproduction``, ``slow`` or ``exclusive`` is of those
  tiers; every other test is marked ``fast`` here, and ``pytest -m fast`` is the inner
  loop. ``exclusive`` tests judge real-time timing: tests/run runs them after the
  others, one at a time, with no parallel worker beside them.
* The fast tier keeps its promise: a fast test that starts a process or sleeps fails,
  naming the mark it needs.
* Zenoh: each pytest process (each xdist worker) gets an embedded default endpoint of
  its own (``RIG_ZENOH_ENDPOINT``, inherited by the rig processes a test starts), so
  parallel workers never meet on tcp/127.0.0.1:7447; a namespace of its own
  (``RIG_NAMESPACE``, unless set), and no ``RIG_CONNECT`` from the shell that started it.
* Load-skips: a real-time test that cannot judge a comparison because the machine
  paused the run calls ``load_skip(reason)`` after asserting its safety invariants; it
  still passes or fails on those. Every run ends with the count of load-skips and their
  reasons, so CI shows how much it did not judge (tests/run adds up its two runs').
"""

from __future__ import annotations

import os
import subprocess
import time

import pytest

NEEDS = ("realtime", "subprocess", "browser", "reproduction", "slow", "exclusive")
_LOAD_SKIP = "load_skip"


def pytest_configure(config):
    if "RIG_ZENOH_ENDPOINT" not in os.environ:
        from telemetry.session import free_endpoint

        os.environ["RIG_ZENOH_ENDPOINT"] = free_endpoint()
    os.environ.setdefault("RIG_NAMESPACE", f"rig-test-{os.getpid()}")
    os.environ.pop("RIG_CONNECT", None)  # a developer's endpoint is not the suite's
    config.pluginmanager.register(LoadSkips(), "afc-rig-load-skips")


#: the order tests are handed to xdist's workers: the longest tiers first, so that the
#: two workers end together (the fast tests fill in at the end)
_FIRST = ("reproduction", "browser", "subprocess", "slow", "realtime")


def _rank(item) -> int:
    return next((i for i, m in enumerate(_FIRST) if item.get_closest_marker(m)), len(_FIRST))


def pytest_collection_modifyitems(config, items):
    for item in items:
        if not any(item.get_closest_marker(m) for m in NEEDS):
            item.add_marker(pytest.mark.fast)
        # a module whose tests share a module-scoped fixture (a reproduction, a recorded
        # run) stays on one worker (--dist loadgroup), so the fixture runs once
        defs = item._fixtureinfo.name2fixturedefs.values()
        if any(d[-1].scope == "module" for d in defs):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    items.sort(key=_rank)


@pytest.fixture(autouse=True)
def fast_tier_guard(request, monkeypatch):
    """A fast test neither starts a process nor sleeps on the wall clock."""
    if request.node.get_closest_marker("fast") is None:
        yield
        return
    slept = []
    real_sleep = time.sleep

    def no_process(*args, **kwargs):
        raise AssertionError("a fast test started a process: mark it @pytest.mark.subprocess")

    def counted_sleep(seconds):
        slept.append(seconds)
        real_sleep(seconds)

    monkeypatch.setattr(subprocess.Popen, "__init__", no_process)
    monkeypatch.setattr(time, "sleep", counted_sleep)
    yield
    if slept:
        pytest.fail(
            f"a fast test slept {len(slept)} times ({sum(slept):.3f} s on the wall clock): "
            "mark it @pytest.mark.realtime or give it virtual time (drivers.timebase.ManualTime)",
            pytrace=False,
        )


@pytest.fixture
def load_skip(request):
    """``load_skip(reason)``: this run's comparison was not judged because the machine
    paused it (the test has asserted its invariants, and goes on to pass)."""

    def record(reason: str) -> None:
        request.node.user_properties.append((_LOAD_SKIP, reason))
        print(f"\nload-skip: {reason}")

    return record


class LoadSkips:
    """Counts the load-skips where the reports arrive (the xdist controller, or the
    only process) and reports them at the end of the run."""

    def __init__(self) -> None:
        self.found: list[tuple[str, str]] = []

    def pytest_runtest_logreport(self, report):
        if report.when == "call":
            self.found += [(report.nodeid, reason) for key, reason in report.user_properties if key == _LOAD_SKIP]

    def pytest_terminal_summary(self, terminalreporter, exitstatus, config):
        if hasattr(config, "workerinput"):  # an xdist worker: its controller reports
            return
        tr = terminalreporter
        tr.section("load-skips", sep="=")
        for nodeid, reason in self.found:
            tr.write_line(f"{nodeid}: {reason}")
        tr.write_line(
            f"load-skips: {len(self.found)} comparison(s) not judged because the machine paused the run"
            " (their safety invariants were asserted)"
        )
        if os.environ.get("RIG_LOAD_SKIPS"):  # tests/run adds up its pytest runs' load-skips
            with open(os.environ["RIG_LOAD_SKIPS"], "a") as f:
                f.writelines(f"{nodeid}\t{reason}\n" for nodeid, reason in self.found)
