"""Long jobs (reproductions, benches, the fault campaign) stopped by SIGINT or SIGTERM:
within a few seconds, their worker processes ended, what finished kept.

Inside ``stopping()`` a stop signal raises :class:`Stopped` in the main thread (once: a
second signal during the clean-up is noted, not raised again); the command keeps what
finished and exits ``128 + the signal`` (``rig.exits``: 130, 143). ``WorkerPool`` runs
jobs on processes of its own multiprocessing context (spawn: fresh interpreters, no
inherited threads or handlers) whose initializer ignores SIGINT, so only the parent
decides (a terminal's Ctrl-C reaches the whole process group), and (Linux) asks for a
SIGTERM when the parent ends, even by SIGKILL; leaving its block by an
exception cancels what has not started and terminates its workers (SIGTERM, then
SIGKILL after ``grace_s``), joined, instead of waiting for the running jobs to end.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from pathlib import Path

from rig.exits import SIGNAL_EXIT
from rig.signals import STOP_SIGNALS

#: a terminated worker that has not ended after this long is killed (SIGKILL)
GRACE_S = 2.0


class Stopped(BaseException):
    """A stop signal ended a long job (a ``BaseException``, so code that catches
    ``Exception`` cannot swallow it): ``signal`` its name, ``exit`` the command's code,
    ``kept`` where what finished was written (None: not yet, or nothing to keep)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.signal = name
        self.exit = SIGNAL_EXIT[name]
        self.kept: Path | None = None


@contextmanager
def stopping() -> Iterator[list[str]]:
    """SIGINT and SIGTERM raise :class:`Stopped` in the main thread while inside (the
    names of the signals received, in order, are yielded); the previous handlers are
    put back on the way out. Outside the main thread it does nothing (no handler can be
    installed there)."""
    received: list[str] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum, _frame) -> None:
        received.append(signal.Signals(signum).name)
        if len(received) == 1:
            raise Stopped(received[0])

    old = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield received
    finally:
        for s, h in old.items():
            signal.signal(s, h)


#: Linux's prctl(2) option: the signal a process gets when its parent ends
PR_SET_PDEATHSIG = 1


def _worker_init(parent: int) -> None:
    """A worker's first act: SIGINT is the parent's to act on; SIGTERM ends it, and on
    Linux it comes when the parent ends however it ends (even SIGKILL: prctl(2)
    PR_SET_PDEATHSIG), so no worker outlives its job's process. (Linux sends it when the
    thread that started the worker ends: the one in the pool's ``with`` block.)"""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:  # the parent ended before the request was made
            os._exit(1)


def _timed(fn: Callable, job) -> tuple:
    t0 = time.perf_counter()
    result = fn(job)
    return result, time.perf_counter() - t0


class WorkerPool:
    """``workers`` processes for ``completed``'s jobs; a ``with`` block. One worker: the
    jobs run in this process, one after the other (the same results)."""

    def __init__(self, workers: int, *, context: str = "spawn", grace_s: float = GRACE_S) -> None:
        if workers < 1:
            raise ValueError(f"workers {workers!r}: must be at least 1")
        self.workers, self.grace_s = workers, grace_s
        self.context = multiprocessing.get_context(context)
        self.pool: ProcessPoolExecutor | None = None
        self._before: set = set()
        self.pids: list[int] = []  # the workers that were started (for the record and the tests)

    def __enter__(self) -> WorkerPool:
        if self.workers > 1:
            self._before = set(multiprocessing.active_children())
            self.pool = ProcessPoolExecutor(
                self.workers, mp_context=self.context, initializer=_worker_init, initargs=(os.getpid(),)
            )
        return self

    def completed(self, fn: Callable, jobs: Iterable) -> Iterator[tuple]:
        """(job, result, seconds the job took) of each job as it finishes (not in the
        jobs' order); a job that raised raises here. ``fn`` must be a module's function
        (the workers import it)."""
        jobs = list(jobs)
        if self.pool is None:
            for job in jobs:
                result, took = _timed(fn, job)
                yield job, result, took
            return
        pending = {self.pool.submit(_timed, fn, job): job for job in jobs}
        self._note_workers()
        while pending:
            # a short timeout keeps the main thread where a signal's handler can run
            done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            self._note_workers()
            for f in done:
                job = pending.pop(f)
                result, took = f.result()
                yield job, result, took

    def _note_workers(self) -> None:
        for p in multiprocessing.active_children():
            if p not in self._before and p.pid is not None and p.pid not in self.pids:
                self.pids.append(p.pid)

    def terminate(self) -> None:
        """Cancel the jobs not started and end the workers now (no waiting for the
        running ones): SIGTERM, SIGKILL to one still alive after ``grace_s``, all joined."""
        if self.pool is None:
            return
        self.pool.shutdown(wait=False, cancel_futures=True)
        workers = [p for p in multiprocessing.active_children() if p not in self._before]
        for p in workers:
            p.terminate()
        end = time.monotonic() + self.grace_s
        for p in workers:
            p.join(max(0.0, end - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join()
        # its manager thread sees the workers gone and ends: joined here, or it closes its
        # wake-up pipe while the interpreter's exit writes to it (a traceback at exit,
        # "Bad file descriptor", seen once in CI)
        self.pool.shutdown(wait=True)
        self.pool = None

    def __exit__(self, exc_type, _exc, _tb) -> None:
        if self.pool is None:
            return
        if exc_type is None:
            self.pool.shutdown(wait=True)
            self.pool = None
        else:
            self.terminate()
