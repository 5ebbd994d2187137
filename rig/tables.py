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
    as its widest cell (column i cut at ``max_widths[i]`` characters), numbers
    right-aligned and the rest left-aligned, trailing spaces dropped."""
    widths_cap = dict(max_widths or {})
    texts = [[str(h) for h in header]] + [[cell_text(c, digits) for c in r] for r in rows]
    right = [[False] * len(header)] + [[_numeric(c) for c in r] for r in rows]
    for r in texts:
        if len(r) != len(header):
            raise ValueError(f"a row of {len(r)} cells under a header of {len(header)}: {r}")
    widths = [max(len(r[i]) for r in texts) for i in range(len(header))]
    widths = [min(w, widths_cap.get(i, w)) for i, w in enumerate(widths)]
    lines = []
    for r, rr in zip(texts, right):
        cells = [(c[:w].rjust(w) if ra else c[:w].ljust(w)) for c, w, ra in zip(r, widths, rr)]
        lines.append((indent + "  ".join(cells)).rstrip())
    return "\n".join(lines)


def mapping_rows(values: Mapping[str, Mapping], columns: Sequence[str]) -> list[list]:
    """One row per key of ``values`` (a mapping of mappings): the key, then each of
    ``columns`` from its mapping (missing: empty)."""
    return [[name, *(v.get(c) for c in columns)] for name, v in values.items()]
