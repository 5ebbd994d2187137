"""Human output as tables, defined once: the benches', the fault campaign's (never a
Python repr). ``--json`` is the machine's output; this is the person's."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence


def cell_text(value, digits: int = 4) -> str:
    """A cell: a number to ``digits`` significant digits (thousands apart), a truth as
    yes/no, nothing as empty, anything else as its text."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        if abs(value) >= 10**digits:
            return f"{value:,.0f}"
        return f"{value:.{digits}g}"
    return str(value)


def _numeric(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def table(
    header: Sequence[str],
    rows: Sequence[Sequence],
    *,
    max_widths: Mapping[int, int] | None = None,
    indent: str = "",
    digits: int = 4,
) -> str:
    """``rows`` under ``header`` in aligned columns, two spaces apart: each column as wide
    as its widest cell (column i cut at ``max_widths[i]`` characters), a column of
    numbers (and empty cells) right-aligned with its heading, the others left-aligned,
    trailing spaces dropped."""
    for r in rows:
        if len(r) != len(header):
            raise ValueError(f"a row of {len(r)} cells under a header of {len(header)}: {list(r)}")
    caps = dict(max_widths or {})
    texts = [[str(h) for h in header]] + [[cell_text(c, digits) for c in r] for r in rows]
    right = [
        any(r[i] is not None for r in rows) and all(r[i] is None or _numeric(r[i]) for r in rows)
        for i in range(len(header))
    ]
    widths = [min(max(len(r[i]) for r in texts), caps.get(i, 10**6)) for i in range(len(header))]
    lines = []
    for r in texts:
        cells = [(c[:w].rjust(w) if ra else c[:w].ljust(w)) for c, w, ra in zip(r, widths, right)]
        lines.append((indent + "  ".join(cells)).rstrip())
    return "\n".join(lines)


def stats_table(
    first: str,
    runs: Mapping[str, Mapping],
    groups: Sequence[tuple[str, str]],
    extra: Sequence[tuple[str, str]] = (),
    indent: str = "  ",
) -> str:
    """One row per run of ``runs`` (name: its figures): its name under ``first``, then each
    group's statistics (``groups``: (key, label), the key's value a mapping such as
    ``{"p50": .., "p99": ..}``, one column "label stat" each, in the first run's order),
    then each of ``extra`` ((key, label): a single figure)."""
    if not runs:
        return ""
    head = next(iter(runs.values()))
    cols = [(key, stat) for key, _ in groups for stat in head[key]]
    labels = {key: label for key, label in groups}
    header = [first, *(f"{labels[key]} {stat}" for key, stat in cols), *(label for _, label in extra)]
    rows = [
        [name, *(r.get(key, {}).get(stat) for key, stat in cols), *(r.get(key) for key, _ in extra)]
        for name, r in runs.items()
    ]
    return table(header, rows, indent=indent)
