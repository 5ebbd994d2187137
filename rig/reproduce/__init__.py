"""Reproductions of the papers' tables, one module per paper."""

from __future__ import annotations

from pathlib import Path

from rig.analysis.results import dumps, write_json
from rig.exits import EXIT_OK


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


def finish(out: Path, res: dict, report: str, as_json: bool, shown: str | None = None) -> int:
    """Write ``results.json`` and ``report.md`` into ``out`` and print the results (JSON,
    or ``shown``, by default the report, and where they went); ``res["wall_s"]`` is set."""

    write_json(out / "results.json", res)
    (out / "report.md").write_text(report + "\n")
    if as_json:
        print(dumps(res))
    else:
        print(report if shown is None else shown)
        print(f"\nwrote {out / 'results.json'}, {out / 'report.md'} and the figures in {res['wall_s']:.0f} s")
    return EXIT_OK
