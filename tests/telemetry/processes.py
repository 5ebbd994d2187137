"""``rig record`` and ``rig control --telemetry`` as two processes through a loopback
peer, for the tests that check what one records of the other."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

from telemetry.session import free_endpoint

ROOT = Path(__file__).resolve().parents[2]
RIG = [sys.executable, "-m", "rig"]


def record_rig_control(out: Path, *control: str, timeout_s: float = 60.0) -> dict:
    """``rig record`` into ``out`` (flushed every 50 ms, listening on a free loopback
    endpoint) while ``rig control CONTROL... --connect it --wait-subscribers 10 --json``
    runs (within ``timeout_s``); the recorder is then stopped with SIGTERM. The control's
    JSON summary (the control must exit 0, the recorder 143: SIGTERM)."""
    endpoint = free_endpoint()
    rec = subprocess.Popen(
        [*RIG, "record", "--out", str(out), "--flush-ms", "50", "--listen", endpoint],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert "recording" in rec.stderr.readline()
        ctl = subprocess.run(
            [*RIG, "control", *control, "--connect", endpoint, "--wait-subscribers", "10", "--json"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
        assert ctl.returncode == 0, ctl.stderr
        summary = json.loads(ctl.stdout)
        time.sleep(1.0)
    finally:
        rec.send_signal(signal.SIGTERM)
        _, err = rec.communicate(timeout=20)
    assert rec.returncode == 143, err  # stopped by SIGTERM, its files finished (the README's exit codes)
    return summary
