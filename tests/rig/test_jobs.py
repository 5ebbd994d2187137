"""``rig.jobs``: a stop signal inside ``stopping()`` is a ``Stopped`` with the exit code
of ``rig.exits`` (once: a second one during the clean-up is noted, not raised), the
handlers are put back; a ``WorkerPool`` left by an exception has terminated its
workers (their pids no longer exist), and gives the jobs' results as they finish."""

import os
import signal
import subprocess
import sys
import time

import pytest

from rig.exits import EXIT_INTERRUPTED, EXIT_TERMINATED
from rig.jobs import Stopped, WorkerPool, stopping


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, EXIT_INTERRUPTED), (signal.SIGTERM, EXIT_TERMINATED)])
def test_a_stop_signal_is_stopped_with_its_exit_code_and_the_handlers_come_back(sig, code):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with pytest.raises(Stopped) as info, stopping() as received:
        os.kill(os.getpid(), sig)
        for _ in range(1000):  # the handler runs between bytecodes of the main thread
            pass
    assert info.value.exit == code and info.value.signal == signal.Signals(sig).name
    assert received == [signal.Signals(sig).name]
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_second_signal_during_the_clean_up_is_noted_not_raised():
    with pytest.raises(Stopped), stopping() as received:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):
                pass
        finally:  # the clean-up, interrupted again
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                pass
    assert received == ["SIGINT", "SIGTERM"]


def square(x: int) -> int:
    if x < 0:
        raise ValueError(f"negative {x}")
    return x * x


def test_one_worker_runs_the_jobs_here_in_order():
    with WorkerPool(1) as pool:
        got = [(job, r) for job, r, took in pool.completed(square, [3, 1, 2]) if took >= 0]
    assert got == [(3, 9), (1, 1), (2, 4)] and pool.pids == []


@pytest.mark.subprocess
def test_a_pool_left_by_an_exception_has_ended_its_workers():
    pool = WorkerPool(2)
    got = {}
    with pytest.raises(ValueError, match="negative -1"), pool:
        for job, r, _ in pool.completed(square, [2, 3, -1, 4, 5, 6]):
            got[job] = r
    assert all(got[j] == j * j for j in got)
    assert len(pool.pids) == 2
    for pid in pool.pids:  # joined, so gone (not even a zombie)
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


#: a job's process whose pool runs two minute-long jobs once a short one has finished
KILLED_PARENT = """
import time
from rig.jobs import WorkerPool
with WorkerPool(2) as pool:
    jobs = pool.completed(time.sleep, [0.1, 60, 60])
    next(jobs)
    print(*pool.pids, flush=True)
    next(jobs)
"""


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:  # a zombie not reaped yet runs nothing
        stat = open(f"/proc/{pid}/stat").read()
        return stat[stat.rindex(")") + 2] == "Z"
    except OSError:
        return True


@pytest.mark.subprocess
@pytest.mark.realtime
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl(PR_SET_PDEATHSIG) is Linux's")
def test_the_workers_end_with_their_parent_even_when_it_is_killed():
    p = subprocess.Popen([sys.executable, "-c", KILLED_PARENT], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(x) for x in p.stdout.readline().split()]
        assert len(pids) == 2 and not any(_gone(pid) for pid in pids)
        p.kill()  # SIGKILL: no handler of ours runs
        p.wait(10)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not all(_gone(pid) for pid in pids):
            time.sleep(0.05)
        assert [pid for pid in pids if not _gone(pid)] == []
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
