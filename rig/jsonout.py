"""What every ``--json`` prints, in one place: the document with its schema's name and
version first (``"schema": "afc-rig/<kind>"``, ``"schema_version": N``), strict JSON
(non-finite numbers as null, ``rig.analysis.results.finite``).

Each kind's shape is a JSON Schema (draft 2020-12) in ``docs/schemas/<kind>.schema.json``
(docs/json.md); ``tests/rig/test_json_schemas.py`` validates each command's output
against it. A change that removes or retypes a key bumps the kind's version here and in
its schema file; a key added is not a change of version (the top levels allow more keys).
"""

from __future__ import annotations

from rig.analysis.results import dumps as strict

#: each kind's schema version (bumped when a key is removed, renamed or retyped)
VERSIONS = {
    "run": 1,
    "control": 1,
    "emulate": 1,
    "calibrate-tilt": 1,
    "command": 1,
    "report": 1,
    "campaign": 1,
    "demo": 1,
    "reproduce-wmr": 1,
    "reproduce-wmr-thesis": 1,
    "reproduce-pendulum": 1,
    "reproduce-manipulator": 1,
    "bench-suite": 1,
    "bench-realtime": 1,
    "bench-telemetry": 1,
    "bench-telemetry-security": 1,
    "bench-dashboard": 1,
    "bench-estop-click": 1,
    "bench-hil": 1,
    "bench-failsafe": 1,
    "bench-estop": 1,
    "export-ros2": 1,
}

#: the kinds each command with ``--json`` may print (which one: its arguments say)
COMMANDS = {
    "run": ("run",),
    "control": ("control",),
    "emulate": ("emulate",),
    "calibrate": ("calibrate-tilt",),
    "command": ("command",),
    "report": ("report",),
    "campaign": ("campaign",),
    "demo": ("demo",),
    "reproduce": ("reproduce-wmr", "reproduce-wmr-thesis", "reproduce-pendulum", "reproduce-manipulator"),
    "bench": tuple(k for k in VERSIONS if k.startswith("bench-")),
    "export ros2": ("export-ros2",),
}

PREFIX = "afc-rig/"


def document(kind: str, doc: dict) -> dict:
    """``doc`` with ``schema`` and ``schema_version`` as its first keys (a KeyError for
    a kind without a schema: each output is documented)."""
    return {"schema": PREFIX + kind, "schema_version": VERSIONS[kind], **doc}


def dumps(kind: str, doc: dict) -> str:
    """The strict JSON text of ``document(kind, doc)``, indented."""
    return strict(document(kind, doc))
