"""The ``--json`` outputs' JSON Schemas (``docs/schemas``, ``rig.jsonout``) for tests: a
registry of every schema file, so their relative ``$ref``s resolve offline, and
``validate(doc)`` against the schema its own ``schema`` key names."""

import json
from functools import cache
from pathlib import Path

from jsonschema import Draft202012Validator
from referencing import Registry, Resource

from rig.jsonout import PREFIX, VERSIONS

SCHEMAS = Path(__file__).resolve().parents[1] / "docs" / "schemas"


@cache
def registry() -> tuple[dict, Registry]:
    files = {p.name.removesuffix(".schema.json"): json.loads(p.read_text()) for p in SCHEMAS.glob("*.schema.json")}
    reg = Registry().with_resources((s["$id"], Resource.from_contents(s)) for s in files.values())
    return files, reg


def validate(doc: dict, kind: str | None = None) -> dict:
    """Validate ``doc`` (an output's parsed JSON) against the schema of its ``schema``
    key (which must be ``kind``'s, when given), at the version ``rig.jsonout`` says."""
    assert isinstance(doc, dict) and list(doc)[:2] == ["schema", "schema_version"], list(doc)[:2]
    name = doc["schema"].removeprefix(PREFIX)
    assert kind is None or name == kind, (doc["schema"], kind)
    assert doc["schema_version"] == VERSIONS[name]
    files, reg = registry()
    Draft202012Validator(files[name], registry=reg).validate(doc)
    return doc


def main_json(argv: list[str], kind: str, code: int = 0) -> dict:
    """``rig ARGV`` in this process (``rig.cli.main``), its exit ``code``, its stdout parsed
    and validated as ``kind`` (for tests whose runs print other lines too, use capsys)."""
    import contextlib
    import io

    from rig.cli import main

    with contextlib.redirect_stdout(io.StringIO()) as out:
        assert main(argv) == code
    return validate(json.loads(out.getvalue()), kind)
