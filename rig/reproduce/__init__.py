"""Reproductions of the papers' tables, one module per paper. Every simulation of every
reproduction is a run of the runtime's loop (``rig.runtime.loop.ControlLoop``) in
lockstep, as its kind's ``prepare`` builds it for ``rig control``: the watchdog, the
hardware interface's limits, the kind's tracking monitor; each reproduction gathers its
per-period log with a sink (``run_loop``, ``loop_record``)."""

from __future__ import annotations

import sys
from pathlib import Path

from rig import jsonout
from rig.analysis.results import write_json
from rig.exits import EXIT_OK

#: a stopped reproduction's runs that finished, beside (never over) a whole run's results.json
PARTIAL = "results-partial.json"


class SecondsError(ValueError):
    """A ``--seconds`` a reproduction cannot use: ``rig reproduce`` prints it on one line
    (``rig reproduce <paper>: --seconds S: why``) and exits 2, before anything runs."""

    def __init__(self, seconds: float, why: str):
        super().__init__(f"--seconds {seconds:g}: {why}")


def need_seconds(seconds: float | None, need: float, why: str) -> None:
    """Refuse (:class:`SecondsError`) a run of ``seconds`` shorter than ``need``, the time by
    which what the tables are computed over has ended (``why`` says what); None: the
    reproduction's own length, always enough."""
    if seconds is not None and seconds < need:
        raise SecondsError(seconds, why)


def finish(out: Path, res: dict, report: str, as_json: bool, paper: str, shown: str | None = None) -> int:
    """Write ``results.json`` and ``report.md`` into ``out`` and print the results (JSON of
    the kind ``reproduce-<paper>``, or ``shown``, by default the report, and where they
    went); ``res["wall_s"]`` is set."""

    write_json(out / "results.json", res)
    (out / "report.md").write_text(report + "\n")
    if as_json:
        print(jsonout.dumps(f"reproduce-{paper}", res))
    else:
        print(report if shown is None else shown)
        print(f"\nwrote {out / 'results.json'}, {out / 'report.md'} and the figures in {res['wall_s']:.0f} s")
    return EXIT_OK


def keep_finished(out: Path, stop, finished: list[dict], total: int, what: str) -> Path:
    """A reproduction stopped by a signal (``stop``, a ``rig.jobs.Stopped``): write the
    runs that ``finished`` (of ``total``) into ``out/results-partial.json`` and say so on
    stderr, naming the file."""
    path = write_json(
        out / PARTIAL,
        {"reproduction": what, "stopped_by": stop.signal, "finished": finished, "total": total},
    )
    print(
        f"rig reproduce {what}: stopped by {stop.signal}: kept the {len(finished)} of {total} runs that finished "
        f"in {path}",
        file=sys.stderr,
        flush=True,
    )
    stop.kept = path
    return path


def run_loop(hardware, loop, what: str):
    """Run ``loop`` over its open ``hardware`` (closed on any exit, zero torque) and
    return the loop's result; a run that raised is an error (``RuntimeError``, naming
    ``what``), never a number in a table."""
    with hardware:
        res = loop.run()
    if res.error is not None:
        raise RuntimeError(f"{what}: the run failed: {res.error}")
    return res


def loop_record(res, diverged_at_s: float | None = None) -> dict:
    """What a reproduction's results keep of one run's loop: its periods, the watchdog's
    faults (the first latched the safe state), the writes a limit changed, the readings
    or commands the controller's guard refused, where the kind's monitor (or the
    reproduction, ``diverged_at_s``) ended it."""
    if diverged_at_s is None and res.diverged:
        diverged_at_s = res.t_diverged
    return {
        "clock": res.clock,
        "periods": res.periods,
        "latched": res.latched,
        "faults": [{k: f[k] for k in ("reason", "t", "detail")} for f in res.faults],
        "clamped": res.clamped,
        "rejected": res.rejected,
        "diverged_at_s": diverged_at_s,
    }


def loop_summary(records: list[dict]) -> str:
    """One line for a report: how its runs went through the loop."""
    latched = [r for r in records if r["latched"] is not None]
    reasons = sorted({r["latched"] for r in latched})
    return (
        f"Every simulation ran through the runtime's loop in lockstep (watchdog, the hardware "
        f"interface's limits, the kind's tracking): {len(records)} runs, "
        f"{sum(r['periods'] for r in records)} periods; the watchdog latched the safe state in "
        f"{len(latched)}" + (f" ({', '.join(reasons)})" if reasons else "") + "; a limit changed "
        f"{sum(r['clamped'] for r in records)} writes; the controllers' guard refused "
        f"{sum(r['rejected'] for r in records)} readings or commands; "
        f"{sum(r['diverged_at_s'] is not None for r in records)} runs diverged."
    )
