"""Every ``--json`` output carries its schema's name and version first (``rig.jsonout``)
and matches its JSON Schema (``docs/schemas``, docs/json.md): the schema files are valid
draft 2020-12 schemas, every subcommand the parser gives a ``--json`` has its kinds and
every bench flag its own, and each command's output, run here cheaply in-process
(lockstep, short), validates. The reproductions, the demo, the bench suite and rig
emulate are validated where their own tests already run them (tests/rig/test_reproduce*,
tests/rig/test_cli.py, tests/rig/test_exit_codes.py)."""

import argparse
import json

import pytest
from jsonschema import Draft202012Validator, ValidationError

from rig import jsonout
from rig.cli import build_parser, main
from rig.commands.bench import BENCHES
from telemetry.recorder import McapSink
from tests.rig.test_report import RA, _write
from tests.schemas import SCHEMAS, registry, validate


def _json_commands() -> set[str]:
    """The subcommands (at any depth) whose parser has a ``--json`` option."""
    found = set()

    def walk(parser: argparse.ArgumentParser, prefix: str) -> None:
        for action in parser._actions:
            if "--json" in action.option_strings and prefix:
                found.add(prefix)
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{prefix} {name}".strip())

    walk(build_parser(), "")
    return found


def test_every_schema_file_is_a_valid_draft_2020_12_schema_with_its_kinds_name():
    files, _ = registry()
    assert set(files) == {"common", *jsonout.VERSIONS}  # a file for each kind, none left over
    for name, schema in files.items():
        Draft202012Validator.check_schema(schema)
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        assert schema["$id"].endswith(f"/{name}.schema.json")
        if name != "common":
            assert schema["properties"]["schema"] == {"const": jsonout.PREFIX + name}
            assert schema["properties"]["schema_version"] == {"const": jsonout.VERSIONS[name]}
            assert {"schema", "schema_version"} <= set(schema["required"])


def test_every_command_with_json_has_a_schema_and_every_bench_flag_its_own():
    commands = _json_commands()
    assert commands == set(jsonout.COMMANDS), "a command with --json needs its kinds in rig.jsonout.COMMANDS"
    for kinds in jsonout.COMMANDS.values():
        for kind in kinds:
            assert (SCHEMAS / f"{kind}.schema.json").is_file(), kind
    benches = {"bench-" + flag.replace("_", "-") for flag, _ in BENCHES} | {"bench-suite"}
    assert benches == set(jsonout.COMMANDS["bench"])
    assert (SCHEMAS.parent / "json.md").read_text().count("schemas/") >= len(jsonout.VERSIONS)


def test_the_header_comes_first_and_a_kind_without_a_schema_is_refused():
    doc = json.loads(jsonout.dumps("run", {"scenario": "s", "x": float("nan")}))
    assert list(doc) == ["schema", "schema_version", "scenario", "x"] and doc["x"] is None
    assert doc["schema"] == "afc-rig/run" and doc["schema_version"] == jsonout.VERSIONS["run"]
    with pytest.raises(KeyError):
        jsonout.document("made-up", {})


def test_a_document_missing_a_required_key_or_of_another_type_fails_its_schema(capsys):
    assert main(["control", "arm-sine", "--clock", "lockstep", "--duration", "0.05", "--json"]) == 0
    good = json.loads(capsys.readouterr().out)
    validate(good, "control")
    for bad in ({k: v for k, v in good.items() if k != "faults"}, {**good, "periods": "many"}):
        with pytest.raises(ValidationError):
            validate(bad, "control")
    with pytest.raises(ValidationError):  # a nested fault without its reason
        validate({**good, "faults": [{"t": 0.1, "detail": "x"}]}, "control")


def _out(capsys, *argv, code: int = 0) -> dict:
    assert main(list(argv)) == code
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("scenario", ["robot-circle", "pendulum-steps", "arm-sine"])
def test_rig_control_json_of_each_kind_matches_its_schema(scenario, capsys):
    doc = validate(_out(capsys, "control", scenario, "--clock", "lockstep", "--duration", "0.1", "--json"), "control")
    assert doc["scenario"] == scenario and doc["clock"] == "lockstep"


def test_rig_run_json_matches_its_schema(capsys, tmp_path):
    doc = _out(capsys, "run", "robot-circle", "--duration", "0.1", "--json", "--out", str(tmp_path))
    validate(doc, "run")
    saved = json.loads((tmp_path / "results.json").read_text())
    assert {k: v for k, v in doc.items() if not k.startswith("schema")}.keys() == saved.keys()


def test_rig_calibrate_tilt_json_matches_its_schema(capsys):
    validate(_out(capsys, "calibrate", "tilt", "--seconds", "3", "--json"), "calibrate-tilt")


def test_rig_report_json_matches_its_schema(capsys, tmp_path):
    path = tmp_path / "arm.mcap"
    sink = McapSink(path, {})
    _write(sink, "arm-bot", RA, periods=50)
    sink.close()
    doc = _out(capsys, "report", str(path), "--out", str(tmp_path / "out"), "--json")
    assert validate(doc, "report")["counts"]["joints"]["messages"] == 50


@pytest.mark.slow  # 3 s: one lockstep campaign entry, its run and its judgement
def test_rig_campaign_json_matches_its_schema(capsys):
    doc = validate(_out(capsys, "campaign", "--only", "sensor-stale", "--tier", "lockstep", "--json"), "campaign")
    assert doc["passed"] is True and [e["id"] for e in doc["entries"]] == ["sensor-stale"]


@pytest.mark.realtime  # a Zenoh session on loopback
def test_rig_command_json_matches_its_schema_when_no_robot_replies(capsys):
    doc = _out(capsys, "command", "arm", "--robot", "nobody", "--timeout", "0.2", "--json", code=1)
    assert validate(doc, "command")["accepted"] is False
