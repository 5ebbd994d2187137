"""``rig campaign [FILE] [--only ID...] [--tier lockstep|process|all] [--table FILE]
[--json]``: inject each fault of the campaign file (``rig/campaign/campaign.toml``) once,
judge its outcome, print the table; exit 1 if an entry fails, 2 for a bad file.

``--table`` writes the markdown table (``docs/fault-campaign.md``), headed by the
command and the date it ran: its figures are this run's.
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
    results = []
    for e in entries:
        if not args.json:
            print(f"  {e.id} ...", file=sys.stderr, flush=True)
        results.append(run_one(e))
    rows = table_rows(results)
    if args.json:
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
    else:
        widths = [max(len(str(r[i])) for r in [HEADER, *rows]) for i in range(len(HEADER))]
        widths[2] = min(widths[2], 48)
        for r in [HEADER, *rows]:
            print("  ".join(str(c)[: widths[i]].ljust(widths[i]) for i, c in enumerate(r)).rstrip())
        n_ok = sum(v.passed for _, _, v in results)
        print(f"{n_ok} of {len(results)} entries passed")
    if args.table:
        command = "rig campaign " + " ".join(shlex.quote(a) for a in sys.argv[2:])
        if not sys.argv[1:2] == ["campaign"]:
            command = "rig campaign" + (f" --tier {args.tier}" if args.tier != "all" else "") + f" --table {args.table}"
        date = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        Path(args.table).parent.mkdir(parents=True, exist_ok=True)
        Path(args.table).write_text(markdown(results, command=command.strip(), date=date, note=NOTE))
        print(f"wrote {args.table}", file=sys.stderr)
    return EXIT_OK if all(v.passed for _, _, v in results) else EXIT_FAILED
