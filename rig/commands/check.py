"""``rig check SCENARIO... [--junit FILE]``: run each scenario in lockstep and judge its
``[[acceptance]]`` criteria (``rig.analysis.criteria``); exit 1 if one fails.

The JUnit XML has one ``<testsuite>`` per scenario and one ``<testcase>`` per
criterion, a ``<failure>`` with the readable reason where it failed, and a
``<skipped>`` case for a scenario that declares no criteria.
"""

from __future__ import annotations

import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from rig.analysis import criteria
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from rig.robots.wmr.robot import prepared
from rig.scenario.wmr import ScenarioError, load_scenario


def check_scenario(path: str):
    """(scenario name, verdicts, wall seconds); verdicts is empty if none are declared."""
    sc = load_scenario(path)
    if not sc.acceptance:
        return sc, [], 0.0
    t0 = time.perf_counter()
    sinks = criteria.monitors(sc.acceptance)
    with prepared(sc, clock="lockstep", sinks=tuple(sinks.values())) as loop:
        result = loop.run()
    return sc, criteria.evaluate(sc.acceptance, result, sinks), time.perf_counter() - t0


def junit(suites: list, path: Path) -> None:
    root = ET.Element("testsuites", name="rig check")
    total = failed = 0
    for sc_name, source, verdicts, wall in suites:
        suite = ET.SubElement(
            root,
            "testsuite",
            name=sc_name,
            tests=str(max(1, len(verdicts))),
            failures=str(sum(not v.passed for v in verdicts)),
            skipped="0" if verdicts else "1",
            time=f"{wall:.3f}",
            file=source,
        )
        if not verdicts:
            case = ET.SubElement(suite, "testcase", classname=f"rig.commands.check.{sc_name}", name="acceptance")
            ET.SubElement(case, "skipped", message="the scenario declares no [[acceptance]] criteria")
        for v in verdicts:
            case = ET.SubElement(
                suite,
                "testcase",
                classname=f"rig.commands.check.{sc_name}",
                name=v.criterion,
                time=f"{wall / len(verdicts):.3f}",
            )
            total += 1
            if v.passed:
                ET.SubElement(case, "system-out").text = v.detail
            else:
                failed += 1
                ET.SubElement(case, "failure", message=v.detail, type="criterion").text = v.detail
    root.set("tests", str(total))
    root.set("failures", str(failed))
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)


def main(args) -> int:

    suites, any_failed, bad_input = [], False, False
    for path in args.scenarios:
        try:
            sc, verdicts, wall = check_scenario(path)
        except ScenarioError as exc:
            print(f"rig check: {exc}", file=sys.stderr)
            bad_input = True
            continue
        if not verdicts:
            print(f"SKIP  {sc.name} ({sc.source}): no [[acceptance]] criteria")
        else:
            ok = all(v.passed for v in verdicts)
            any_failed |= not ok
            print(f"{'PASS' if ok else 'FAIL'}  {sc.name} ({sc.source}, {wall:.1f} s)")
            for v in verdicts:
                print(f"    {criteria.line(v)}")
        suites.append((sc.name, sc.source, verdicts, wall))
    if args.junit:
        junit(suites, Path(args.junit))
        print(f"wrote {args.junit}")
    if bad_input:
        return EXIT_USAGE
    return EXIT_FAILED if any_failed else EXIT_OK
