"""What a run asks of its recorders (``[telemetry]``), and the check that holds it to it.

A recorder announces itself with a Zenoh liveliness token (``telemetry.recorders``); the
run's publisher follows the tokens and keeps how many are alive in shared words the loop
reads without waiting (``telemetry.publisher``). ``RecorderCheck`` is, over those words,

* a pre-arm check of the watchdog (``Watchdog.arming_checks``): with ``require_recorder``
  a run does not arm, nor re-arm, while no recorder is alive: ``arm`` latches the
  ``recorder`` fault before the first period when none came within ``recorder_wait_s``,
  and a re-arm is refused (said as an event) until one is alive;
* a loop sink, one shared word read a period: a recorder that goes is a ``recorder lost``
  event (one that comes, ``recorder joined``); with ``recorder_lost = "fault"`` losing the
  last one latches the ``recorder`` fault: the safe state, zero torque from the next
  period, the reason said.

``watch_recorders(loop, publisher, settings)`` sets both up for a run (``rig control``).
"""

from __future__ import annotations

from dataclasses import dataclass

from rig.runtime.bounds import bound, check
from telemetry.recorders import recorders_expr

RECORDER_LOST = ("event", "fault")


@dataclass(frozen=True)
class TelemetrySettings:
    """Scenario ``[telemetry]``: what the run asks of the recorders of its namespace."""

    #: the run arms (and re-arms) only while a recorder is alive
    require_recorder: bool = False
    #: a recorder that goes mid-run: an event, or (with require_recorder) the last one a fault
    recorder_lost: str = bound("event", choices=RECORDER_LOST)
    #: how long a run that requires a recorder waits for one before its first period, s
    recorder_wait_s: float = bound(3.0, ge=0)
    #: how long the publisher waits at the end for the recorders' acknowledgements, s
    ack_wait_s: float = bound(0.5, gt=0, le=10)

    def __post_init__(self) -> None:
        check(self)
        if self.recorder_lost == "fault" and not self.require_recorder:
            raise ValueError("field 'recorder_lost': bad value 'fault': needs require_recorder = true")


class RecorderCheck:
    """The run's recorders as the watchdog and the loop see them. ``source`` gives the
    publisher's shared words (``TelemetryPublisher``: ``recorders_alive()``,
    ``recorders_lost()``, ``recorder_changes()``); ``wd`` is the run's watchdog, ``where``
    the recorders' key expression (in messages)."""

    __slots__ = ("source", "changes", "wd", "settings", "where", "_seen")

    def __init__(self, source, wd, settings: TelemetrySettings, where: str) -> None:
        self.source, self.wd, self.settings, self.where = source, wd, settings, where
        self.changes = source.recorder_changes  #: the one word read each period
        self._seen = self._look()

    def _look(self) -> tuple[int, int, int]:
        s = self.source
        return s.recorder_changes(), s.recorders_alive(), s.recorders_lost()

    def not_ready(self) -> str | None:
        """Why the run may not arm now (None: it may)."""
        if self.settings.require_recorder and self.source.recorders_alive() == 0:
            return f"no recorder alive on {self.where} ([telemetry] require_recorder)"
        return None

    def arm(self, waited_s: float) -> str | None:
        """Before the first period: latch the ``recorder`` fault if the run requires a
        recorder and none is alive (after waiting ``waited_s``); why, or None."""
        why = self.not_ready()
        if why is not None:
            self.wd.fail("recorder", f"{why} after {waited_s:g} s: the run does not arm", 0, 0.0)
        self._seen = self._look()
        return why

    def __call__(self, sample) -> None:
        if self.changes() == self._seen[0]:
            return
        (_, was, lost_before), now = self._seen, self._look()
        self._seen = now
        _, alive, lost = now
        detail = f"{alive} recorder(s) alive on {self.where} (were {was})"
        if lost > lost_before:
            self.wd.event(
                {"event": "recorder lost", "t": sample.t, "period": sample.k, "reason": "recorder", "detail": detail}
            )
            if alive == 0 and self.settings.recorder_lost == "fault":
                self.wd.fail("recorder", f"the recorder was lost mid-run: {detail}", sample.k, sample.t)
        if alive > was - (lost - lost_before):
            self.wd.event(
                {"event": "recorder joined", "t": sample.t, "period": sample.k, "reason": "recorder", "detail": detail}
            )


def watch_recorders(loop, publisher, settings: TelemetrySettings) -> tuple[RecorderCheck, str | None]:
    """Hold ``loop``'s run to ``settings`` over ``publisher``'s view of the recorders:
    wait up to ``recorder_wait_s`` for one where the run requires it, latch the
    ``recorder`` fault if none came, make the check a pre-arm check of the watchdog and a
    sink of the loop. The check, and why the run does not arm (None: it may)."""
    check = RecorderCheck(publisher, loop.wd, settings, recorders_expr(publisher.run_key.namespace))
    waited = 0.0
    if settings.require_recorder and not publisher.recorders_alive():
        waited = settings.recorder_wait_s
        publisher.wait_for_recorder(waited)
    why = check.arm(waited)
    loop.wd.arming_checks.append(check.not_ready)
    loop.add_sink(check)
    return check, why
