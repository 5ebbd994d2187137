"""The fault campaign's process entries (``rig/campaign/campaign.toml``, ``inject =
"process"``), one test each: real ``rig`` processes on free loopback ports, each entry
bounded in time (its processes killed by the action at the end, whatever happens)."""

import time

import pytest

from rig.campaign.outcome import judge
from rig.campaign.process import run_entry
from rig.campaign.schema import load_campaign

pytestmark = [pytest.mark.subprocess, pytest.mark.realtime]

LIMIT_S = 60.0  #: no entry may take longer
#: a killed controller's drives are timed only if they were still enabled when it died:
#: a controller the loaded machine paused for the drives' 20 ms SYNC-loss limit first was
#: stopped by them before the kill, so these run alone, in the suite's exclusive phase
ALONE = ("controller_killed",)
#: and the bench HIL's hung period, whose supervisor's reaction (within 40 periods at
#: 250 Hz) a loaded CI machine once delayed to 56 periods beside the parallel phase, the
#: killed emulator, whose reaction (within 10 periods) it once delayed to 13, the
#: drive's EMCY (within 3 periods), once 20, and the real-time hung period, where a
#: reading once went stale 27 periods in, before the supervisor's hang
ALONE_IDS = (
    "bus-hung-period",
    "emulator-kill-9",
    "bus-server-gone-and-back",
    "bus-drive-emcy",
    "runtime-hang-realtime",
)
PROCESS = [
    pytest.param(e, id=e.id, marks=[pytest.mark.exclusive] if e.action in ALONE or e.id in ALONE_IDS else [])
    for e in load_campaign().entry
    if e.inject == "process"
]


@pytest.mark.parametrize("entry", PROCESS)
def test_a_process_entry_gives_its_expected_outcome(entry):
    t0 = time.monotonic()
    out = run_entry(entry)
    took = time.monotonic() - t0
    verdict = judge(entry, out)
    print(f"\n{entry.id}: {out}")
    assert verdict.passed, (verdict.failures, out)
    assert took < LIMIT_S, f"{entry.id} took {took:.1f} s"
