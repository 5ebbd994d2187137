"""``rig campaign [FILE] [--only ID...] [--tier lockstep|process|all] [--table FILE]
[--json]``: inject each fault of the campaign file (``rig/campaign/campaign.toml``) once,
judge its outcome, print the table; exit 1 if an entry fails, 2 for a bad file.

``--table`` writes the markdown table (``docs/fault-campaign.md``), headed by the
command and the date it ran: its figures are this run's.

Each entry's verdict is a progress line on stderr as it ends (``rig.progress``). SIGINT or
SIGTERM stops the campaign at once (``rig.jobs``; the processes an entry started are
killed): the entries that ended are printed (their table, or JSON), no ``--table`` is
written from a cut run, exit 130 or 143.
"""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path

from rig import jsonout
from rig.campaign import lockstep, process
from rig.campaign.outcome import HEADER, judge, markdown, table_rows
from rig.campaign.schema import CampaignError, load_campaign
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from rig.jobs import Stopped, stopping
from rig.progress import Progress
from rig.tables import table

NOTE = (
    'The lockstep entries (`inject = "lockstep"`, the fast test tier) run the entry\'s scenario with its '
    "`[[fault]]` tables in this process; their reaction counts periods of the lockstep clock. The process entries "
    "(the subprocess tier) start real `rig` processes on free loopback ports: a signal's or a kill's time is placed "
    "on the run's clock by the run's `t0_unix_ns` (`rig control --json`), so their reaction is wall time on the "
    "same machine; the bench HIL entries run at 250 Hz and the telemetry ones at 250 Hz with the timing checks "
    "widened (a reading stale after 100 periods, 1000 deadlines in a row) beyond a shared machine's pauses, "
    "because they are about the buses and the telemetry. Two kinds of entry measure their reaction elsewhere: a "
    "hung period's is the supervisor's (how long the period had run when it was called a hang; in lockstep, wall "
    "time, counted in periods of the nominal rate), and a killed controller's is its drives' own, in the drives' "
    "time (from the last SYNC, or the last heartbeat with the SYNC monitor off, to zero torque), since no "
    "controller is left to latch anything."
)


def run_one(entry):
    """(entry, outcome, verdict) of one entry, however it is injected."""
    out = lockstep.run_entry(entry) if entry.inject == "lockstep" else process.run_entry(entry)
    return entry, out, judge(entry, out)


def _show(results: list, as_json: bool) -> None:
    """The outcomes on stdout: JSON, or the table and the count passed."""
    rows = table_rows(results)
    if as_json:
        print(
            jsonout.dumps(
                "campaign",
                {
                    "passed": all(v.passed for _, _, v in results),
                    "entries": [
                        {
                            **dict(zip(HEADER, row)),
                            "passed": v.passed,
                            "failures": list(v.failures),
                            "tier": e.inject,
                            "exit": out.exit,
                            "reason": out.reason,
                            "reaction_periods": out.reaction_periods,
                            "reaction_ms": out.reaction_ms,
                            "checks": [list(c) for c in out.checks],
                            "wall_s": out.wall_s,
                        }
                        for row, (e, out, v) in zip(rows, results)
                    ],
                },
            )
        )
        return
    print(table(HEADER, rows, max_widths={2: 48}))
    print(f"{sum(v.passed for _, _, v in results)} of {len(results)} entries passed")


def main(args) -> int:
    try:
        campaign = load_campaign(args.file)
    except CampaignError as exc:
        print(f"rig campaign: {exc}", file=sys.stderr)
        return EXIT_USAGE
    entries = [e for e in campaign.entry if args.tier in ("all", e.inject)]
    if args.only:
        unknown = sorted(set(args.only) - {e.id for e in campaign.entry})
        if unknown:
            ids = ", ".join(e.id for e in campaign.entry)
            print(f"rig campaign: --only {' '.join(unknown)}: no such entry (the entries: {ids})", file=sys.stderr)
            return EXIT_USAGE
        entries = [e for e in entries if e.id in args.only]
    results: list = []
    try:
        with stopping(), Progress(len(entries), "campaign", unit="entry") as progress:
            for e in entries:
                t0 = time.perf_counter()
                results.append(run_one(e))
                v = results[-1][2]
                progress.done(f"{e.id}: {'pass' if v.passed else 'FAIL'}", time.perf_counter() - t0)
    except Stopped as stop:
        _show(results, args.json)
        print(
            f"rig campaign: stopped by {stop.signal} after {len(results)} of {len(entries)} entries "
            f"(their outcomes printed above{'; no --table written' if args.table else ''})",
            file=sys.stderr,
        )
        return stop.exit
    _show(results, args.json)
    if args.table:
        command = "rig campaign " + " ".join(shlex.quote(a) for a in sys.argv[2:])
        if not sys.argv[1:2] == ["campaign"]:
            command = "rig campaign" + (f" --tier {args.tier}" if args.tier != "all" else "") + f" --table {args.table}"
        date = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        Path(args.table).parent.mkdir(parents=True, exist_ok=True)
        Path(args.table).write_text(markdown(results, command=command.strip(), date=date, note=NOTE))
        print(f"wrote {args.table}", file=sys.stderr)
    return EXIT_OK if all(v.passed for _, _, v in results) else EXIT_FAILED
