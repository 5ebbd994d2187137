"""The operator's channel into a run: remote commands and the dead man.

``OperatorChannel`` is what a run does with an operator's commands
(``telemetry.commands``: ``estop``, ``rearm``, ``arm``, ``stop``, ``heartbeat``). Its
``handle`` is called from the command server's threads, never the loop's; it only sets
what the loop and the supervisor read:

* ``estop`` presses the watchdog's e-stop: latched at the loop's next period, or by the
  supervisor from its own thread if the period in progress hangs (``rig.runtime.supervisor``);
* ``rearm`` and ``arm`` ask for a re-arm and wait (at most ``judge_wait_s``) for the loop to
  judge it at its next period, through the pre-arm checks; the reply says armed, or why
  not. ``arm`` is for a run started disarmed (``Watchdog.disarm``, ``rig control
  --wait-arm``), ``rearm`` for a run in the safe state after a fault;
* ``stop`` ends the run at its next period (zero torque, the summary);
* ``heartbeat``, and any command, says an operator is there.

Every command but the heartbeat is an event of the run (``command``: who sent it, whether
it was accepted, why), so it is in the telemetry and the recording; so is an operator
heard for the first time, or again after being lost, and the command session losing
its router and finding it again (``link``).

The dead man: with ``[safety] operator_timeout_ms`` set, the channel is a sink of the
loop that latches ``operator`` when no operator has been heard for that long (the run's
start counts as heard: the grace before the first heartbeat), and a pre-arm check that
refuses to arm without an operator heard within it; as a flight controller does on
losing its ground station. Its time is the wall clock's (``MONOTONIC``; the operator is
a person), whatever the loop's clock.
"""

from __future__ import annotations

import math
import threading

from drivers.timebase import MONOTONIC, TimeSource
from rig.runtime.safety import DISARMED

JUDGE_WAIT_S = 1.0  #: how long a re-arm or an arm waits for the loop's judgment


class OperatorChannel:
    """One run's operator commands and dead man over ``loop`` (a ``ControlLoop``);
    ``timeout_ms``: the dead man (inf: off)."""

    def __init__(
        self,
        loop,
        *,
        timeout_ms: float = math.inf,
        judge_wait_s: float = JUDGE_WAIT_S,
        time_source: TimeSource = MONOTONIC,
    ) -> None:
        self.loop, self.wd = loop, loop.wd
        self.time = time_source
        self.judge_wait_s = judge_wait_s
        self.timeout_ms = timeout_ms
        self.timeout_ns = int(timeout_ms * 1e6) if math.isfinite(timeout_ms) else 0
        self.heard_ns = time_source.now_ns()  #: the last time an operator was heard (the start: the grace)
        self.heard_by = ""  #: who, last
        self.operators: set[str] = set()  #: every operator heard in the run
        self.commands: dict[str, dict[str, int]] = {}  #: per command: accepted, refused
        self.lost = False  #: the dead man has fired and no operator was heard since
        self._judged = threading.Condition()
        self._outcome: tuple[bool, str] | None = None
        self.wd.listeners.append(self._on_record)
        if self.timeout_ns:
            self.wd.arming_checks.append(self.not_ready)
            loop.add_sink(self)

    # ------------------------------------------------------------ the loop's side
    def __call__(self, sample) -> None:
        """Each period (a sink): the dead man."""
        if self.time.now_ns() - self.heard_ns > self.timeout_ns and not self.lost:
            self.lost = True
            self.wd.fail("operator", self._silence(), sample.k, sample.t)

    def not_ready(self) -> str | None:
        """Why the run may not arm now: no operator heard within the timeout."""
        if self.timeout_ns and self.time.now_ns() - self.heard_ns > self.timeout_ns:
            return self._silence()
        return None

    def _silence(self) -> str:
        ago = (self.time.now_ns() - self.heard_ns) * 1e-6
        last = f"the last, {self.heard_by}, {ago:.0f} ms ago" if self.heard_by else "none since the run started"
        return f"no operator heard for {self.timeout_ms:g} ms ([safety] operator_timeout_ms; {last})"

    def _on_record(self, kind: str, r: dict) -> None:
        """A watchdog listener: the loop's judgment of a re-arm (on the loop's thread)."""
        if kind != "event" or r.get("event") not in ("armed", "rearmed", "rearm refused"):
            return
        if r["event"] == "rearm refused":
            why = r.get("detail") or r.get("reason", "")
            outcome = (False, f"refused at period {r['period']}: {r.get('reason')}: {why}".rstrip(": "))
        else:
            outcome = (True, f"{r['event']} at period {r['period']} (cleared {r.get('cleared')})")
        with self._judged:
            self._outcome = outcome
            self._judged.notify_all()

    # ------------------------------------------------------------ the server's side
    def handle(self, command: str, req: dict) -> tuple[bool, str]:
        """Carry out ``command`` (a ``telemetry.commands.REQUEST``'s fields in ``req``):
        (accepted, what was done or why not)."""
        by = req["by"]
        self._heard(by)
        if command == "heartbeat":
            return True, "heard"
        if command == "estop":
            self.wd.estop.trigger(f"operator {by}")
            out = (True, "the safe state is latched at the loop's next period (by the supervisor if it hangs)")
        elif command == "stop":
            self.loop.stop(f"operator stop ({by})")
            out = (True, "the run ends at its next period, with zero torque")
        elif command in ("rearm", "arm"):
            out = self._arm(command)
        else:
            out = (False, f"unknown command {command!r}")
        counts = self.commands.setdefault(command, {"accepted": 0, "refused": 0})
        counts["accepted" if out[0] else "refused"] += 1
        self.wd.event(
            {
                "event": "command",
                **self._now(),
                "reason": command,
                "by": by,
                "id": req.get("id", ""),
                "accepted": out[0],
                "detail": out[1],
                **({"why": req["reason"]} if req.get("reason") else {}),
            }
        )
        return out

    def _arm(self, command: str) -> tuple[bool, str]:
        wd = self.wd
        latched = wd.latched
        if latched is None:
            return False, "the run is armed already"
        if command == "rearm" and latched == DISARMED:
            return False, "the run has not been armed yet (started with --wait-arm): send arm"
        if command == "arm" and latched != DISARMED:
            return False, f"the run is in the safe state after a fault ({latched}): send rearm"
        with self._judged:
            self._outcome = None
            wd.rearm()
            self._judged.wait_for(lambda: self._outcome is not None, timeout=self.judge_wait_s)
            if self._outcome is None:
                wd.withdraw_rearm()
                return False, (
                    f"not judged within {self.judge_wait_s:g} s (the loop runs no periods: hung or ended); withdrawn"
                )
            return self._outcome

    def _heard(self, by: str) -> None:
        self.heard_ns, self.heard_by = self.time.now_ns(), by
        if by not in self.operators or self.lost:
            self.operators.add(by)
            self.lost = False
            self.wd.event({"event": "operator heard", **self._now(), "reason": by})

    def link(self, up: bool) -> None:
        """The command server's session lost its router (no operator can reach the run) or
        found it again: an event (the dead man, where set, acts on the silence)."""
        what = "commands reachable" if up else "commands unreachable"
        detail = "the command session's router is back" if up else "the command session lost its router"
        self.wd.event({"event": what, **self._now(), "reason": "router", "detail": detail})

    def _now(self) -> dict:
        """Where the run is: the period in progress (the supervisor's view) and its time."""
        k = self.loop.supervisor.k
        return {"t": k * self.loop.period, "period": k}

    def state(self) -> dict:
        """The run's safety state, as a command's reply carries it."""
        wd = self.wd
        return {
            "armed": wd.latched is None,
            "latched": wd.latched,
            "detail": wd.latched_detail if wd.latched is not None else "",
            **self._now(),
            "stopping": self.loop.stopping,
            "operator": {
                "timeout_ms": self.timeout_ms if self.timeout_ns else None,
                "heard_ms_ago": (self.time.now_ns() - self.heard_ns) * 1e-6 if self.heard_by else None,
                "by": self.heard_by,
            },
        }

    def summary(self) -> dict:
        return {
            "commands": self.commands,
            "operators": sorted(self.operators),
            "timeout_ms": self.timeout_ms if self.timeout_ns else None,
        }
