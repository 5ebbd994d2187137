"""``rig scenario schema [--kind wmr|pendulum|arm] [-o FILE]``: the JSON Schema of a
kind's scenario files (the pydantic models that validate them, ``rig.scenario.schema``),
for editors: taplo / Even Better TOML read it from a ``#:schema`` line or an association
(docs/scenarios.md)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rig.exits import EXIT_OK
from rig.robots.kind import model
from rig.robots.registry import KINDS
from rig.scenario.schema import Document, json_schema


def document_model(kind: str) -> type[Document]:
    """The model of ``kind``'s scenario files (a registered kind's name)."""
    return model(KINDS[kind])


def schema_text(kind: str) -> str:
    """The JSON Schema of ``kind``'s scenario files, as JSON text (strict: no NaN or inf)."""
    title = f"afc-rig {kind} scenario"
    return json.dumps(json_schema(document_model(kind), title), indent=2, allow_nan=False) + "\n"


def schema(args) -> int:
    text = schema_text(args.kind)
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote the {args.kind} scenarios' JSON Schema to {args.out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return EXIT_OK
