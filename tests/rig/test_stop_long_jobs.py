"""A long job's stop (``rig.jobs``), as a user meets it: ``rig reproduce manipulator``
(the cheapest reproduction with a worker pool: two workers, 24 runs) with stderr not a
terminal, a stop signal once its first run has finished (its progress line read). It
must exit 130 (SIGINT) or 143 (SIGTERM) within a few seconds, leave none of its
workers alive (their pids, from /proc, no longer signalable), and keep the run that
finished: in ``results-partial.json``, which stderr names, with the figures its
progress line printed."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: the stop's bound: the workers are terminated, not waited for (a run here takes ~1 s)
STOP_S = 10.0


def _children(pid: int) -> dict[int, str]:
    """{pid: command line} of the processes whose parent is ``pid`` (from /proc)."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat[stat.rindex(")") + 2 :].split()[1])
            if ppid == pid:
                out[int(d.name)] = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, ValueError):
            continue
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie no one has reaped yet is not running
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat[stat.rindex(")") + 2] != "Z"
    except OSError:
        return False


@pytest.mark.subprocess
@pytest.mark.realtime
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"])
def test_a_stopped_reproduction_ends_its_workers_and_keeps_what_finished(tmp_path, sig, code):
    cmd = [sys.executable, "-m", "rig", "reproduce", "manipulator", "--seconds", "2", "--out", str(tmp_path)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = ""
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = p.stderr.readline()
            if not line or line.startswith("1/24 manipulator: "):
                first = line
                break
        assert first, "no run finished"
        workers = {pid: c for pid, c in _children(p.pid).items() if "spawn_main" in c}
        assert len(workers) == 2, _children(p.pid)
        t0 = time.monotonic()
        p.send_signal(sig)
        _, err = p.communicate(timeout=STOP_S + 20)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == code, err
    assert took < STOP_S, f"{took:.1f} s to stop"
    assert [pid for pid in workers if _alive(pid)] == []
    partial = tmp_path / "results-partial.json"
    assert f"stopped by {signal.Signals(sig).name}: kept the " in err and str(partial) in err, err
    assert not (tmp_path / "results.json").exists()
    kept = json.loads(partial.read_text())
    assert kept["stopped_by"] == signal.Signals(sig).name and kept["total"] == 24
    # the first line's run is kept with the figure it printed (the others that finished too)
    name, var, rmse = re.match(r"1/24 manipulator: (\S+) noise variance (\S+): RMSE (\S+) rad", first).groups()
    (row,) = [r for r in kept["finished"] if r["controller"] == name and f"{r['noise_variance']:g}" == var]
    assert f"{row['rmse_mean_rad']:.4g}" == rmse and row["seconds"] == 2.0
    assert 1 <= len(kept["finished"]) < 24
    assert "Traceback" not in err


@pytest.mark.subprocess
@pytest.mark.realtime
def test_a_stopped_campaign_prints_the_entries_that_ended_and_exits_130():
    """A serial long job: ``rig campaign --tier lockstep`` interrupted after its first
    entry's progress line prints the table of the entries that ended, and says how many."""
    p = subprocess.Popen(
        [sys.executable, "-m", "rig", "campaign", "--tier", "lockstep"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = p.stderr.readline()
        assert re.match(r"1/\d+ campaign: \S+: pass done in ", first), first
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=STOP_S + 20)
        took = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 130 and took < STOP_S, (p.returncode, took, err)
    ended = int(re.search(r"stopped by SIGINT after (\d+) of (\d+) entries", err).group(1))
    assert ended >= 1
    lines = out.splitlines()
    assert lines[0].split() == ["id", "layer", "fault", "expected", "outcome", "periods", "ms", "verdict"]
    assert len(lines) == 1 + ended + 1 and lines[-1] == f"{ended} of {ended} entries passed"
    assert lines[1].split()[0] == first.split()[2].rstrip(":")  # the first entry's row
    assert "Traceback" not in err
