"""docker/: every ``rig`` command its compose file and its Dockerfile's usage name is one the
command line accepts, and every scenario it names loads (Docker cannot run here; this
keeps the image's commands those the tests run)."""

import glob
import re
import shlex
from pathlib import Path

import yaml

from rig.cli import build_parser
from rig.robots.registry import find

ROOT = Path(__file__).resolve().parents[1]


def _rig_commands() -> list[list[str]]:
    """Each ``rig ...`` invocation, as its arguments after ``rig`` (globs expanded)."""
    texts = []
    for service in yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())["services"].values():
        cmd = service["command"]
        texts.append(cmd[-1] if cmd[:2] == ["sh", "-c"] else shlex.join(cmd))
    usage = [line.lstrip("# ") for line in (ROOT / "docker" / "Dockerfile").read_text().splitlines() if line[:1] == "#"]
    texts += [re.split(r"\s#", line, maxsplit=1)[0] for line in usage]  # a usage line's own comment cut
    out = []
    for text in texts:
        for part in re.split(r"&&|;|'", text.replace("\\", " ")):
            words = shlex.split(part)
            if "rig" in words and words[words.index("rig") - 1 : words.index("rig")] in (["run"], []):
                args = words[words.index("rig") + 1 :]
                args = [a for g in args for a in (sorted(glob.glob(str(ROOT / g))) if "*" in g else [g])]
                out.append(args)
    return out


def test_every_rig_command_in_docker_parses_and_its_scenarios_load():
    commands = _rig_commands()
    names = {c[0] for c in commands if c}
    assert {"demo", "router", "record", "control", "dashboard", "foxglove", "emulate", "check", "reproduce"} <= names
    parser = build_parser()
    for args in commands:
        parsed = parser.parse_args(args)  # SystemExit (a failed test) on an option it does not know
        for scenario in [parsed.scenario] if isinstance(getattr(parsed, "scenario", None), str) else []:
            kind, path = find(scenario)
            assert kind.load(path).name
