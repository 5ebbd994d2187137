"""Reproductions of the papers' tables, one module per paper."""

from __future__ import annotations

from pathlib import Path


def finish(out: Path, res: dict, report: str, as_json: bool, shown: str | None = None) -> int:
    """Write ``results.json`` and ``report.md`` into ``out`` and print the results (JSON,
    or ``shown``, by default the report, and where they went); ``res["wall_s"]`` is set."""
    from rig.results import dumps, write_json

    write_json(out / "results.json", res)
    (out / "report.md").write_text(report + "\n")
    if as_json:
        print(dumps(res))
    else:
        print(report if shown is None else shown)
        print(f"\nwrote {out / 'results.json'}, {out / 'report.md'} and the figures in {res['wall_s']:.0f} s")
    return 0
