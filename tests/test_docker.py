"""docker/: every ``rig`` command its compose file (commands and healthchecks) and its
Dockerfile's usage name is one the command line accepts, and every scenario it names
loads; the compose file's deployment is the secured one (the router on the shipped
configuration, an identity and a secret per Zenoh service, healthcheck, recordings on a
volume, no secret in the repository); every service is in a profile (bench, field, hil,
ci: ``docker compose up`` alone starts nothing), runs the one image built once, and calls
the image's ``rig`` (no uv, pip or apt at run time); the image runs as a non-root user.
Docker cannot run here; this keeps the image's commands those the tests run."""

import argparse
import glob
import re
import shlex
from pathlib import Path

import pytest
import yaml

from rig.cli import build_parser
from rig.robots.registry import find

ROOT = Path(__file__).resolve().parents[1]
PROFILES = {"bench", "field", "hil", "ci"}
IMAGE = "afc-rig:local"


def _compose() -> dict:
    return yaml.safe_load((ROOT / "docker" / "compose.yaml").read_text())


def _text(cmd: list[str]) -> str | list[str]:
    """A command as the shell's text (``sh -c``, a healthcheck's CMD-SHELL), or its words
    (the exec form)."""
    cmd = cmd[1:] if cmd[:1] in (["CMD"], ["CMD-SHELL"]) else cmd
    return cmd[-1] if cmd[:2] == ["sh", "-c"] or len(cmd) == 1 else cmd


def _rig_args(text: str | list[str]) -> list[list[str]]:
    """The ``rig ...`` invocations in a command, as their arguments after ``rig`` (a glob
    that names files expanded, as the shell would)."""
    out = []
    parts = [text] if isinstance(text, list) else [shlex.split(p) for p in re.split(r"&&|;|'", text.replace("\\", " "))]
    for words in parts:
        if "rig" in words and words[words.index("rig") - 1 : words.index("rig")] in (["run"], []):
            args = words[words.index("rig") + 1 :]
            args = [a for g in args for a in ((sorted(glob.glob(str(ROOT / g))) or [g]) if "*" in g else [g])]
            out.append(args)
    return out


def _parse(parser, args: list[str]):
    """A ``rig`` invocation parsed (SystemExit, a failed test, on an option it does not
    know); ``rig --version`` prints the version and exits 0."""
    if args == ["--version"]:
        with pytest.raises(SystemExit) as stop:  # argparse's version action
            parser.parse_args(args)
        assert stop.value.code == 0
        return argparse.Namespace(command="version")
    return parser.parse_args(args)


def _dockerfile() -> str:
    return (ROOT / "docker" / "Dockerfile").read_text()


def _rig_commands() -> list[list[str]]:
    """Each ``rig ...`` invocation of the compose file (commands and healthchecks) and the
    Dockerfile's usage lines."""
    texts = []
    for service in _compose()["services"].values():
        texts.append(_text(service["command"]))
        if "healthcheck" in service:
            texts.append(_text(service["healthcheck"]["test"]))
    usage = [line.lstrip("# ") for line in _dockerfile().splitlines() if line.startswith("#   ")]  # its usage block
    texts += [re.split(r"\s#", line, maxsplit=1)[0] for line in usage]  # a usage line's own comment cut
    return [args for text in texts for args in _rig_args(text)]


def test_every_rig_command_in_docker_parses_and_its_scenarios_load():
    commands = _rig_commands()
    names = {c[0] for c in commands if c}
    assert {"demo", "router", "record", "control", "dashboard", "foxglove", "emulate", "check", "reproduce"} <= names
    parser = build_parser()
    for args in commands:
        parsed = _parse(parser, args)
        for scenario in [parsed.scenario] if isinstance(getattr(parsed, "scenario", None), str) else []:
            kind, path = find(scenario)
            assert kind.load(path).name


#: rig commands that do their work and exit (no healthcheck: nothing to watch)
BATCH = {"demo", "check", "reproduce", "run", "report", "campaign", "bench", "scenario", "calibrate", "version"}
ZENOH_CLIENTS = {"record", "dashboard", "foxglove", "replay"}  #: and control/run/demo with telemetry


def _services() -> dict[str, tuple[dict, object | None]]:
    """Each service and its ``rig`` command parsed (None: not a rig command)."""
    parser = build_parser()
    out = {}
    for name, service in _compose()["services"].items():
        commands = _rig_args(_text(service["command"]))
        out[name] = (service, _parse(parser, commands[0]) if commands else None)
    return out


def _opens_a_session(parsed) -> bool:
    return parsed.command in ZENOH_CLIENTS or bool(getattr(parsed, "telemetry", False))


def _env(service: dict) -> dict[str, str]:
    return dict(e.split("=", 1) for e in service.get("environment", []))


def test_the_router_runs_the_shipped_configuration_with_its_users_file_a_secret():
    service, parsed = _services()["router"]
    assert parsed.command == "router" and parsed.config == "docker/zenoh/router.json5"
    assert (ROOT / parsed.config).is_file() and parsed.listen is None
    env = _env(service)
    assert env["RIG_ZENOH_USERS_FILE"] == "/run/secrets/zenoh-users" and service["secrets"] == ["zenoh-users"]
    assert env["RIG_ZENOH_LISTEN"].startswith("tcp/127.0.0.1:")


def test_every_zenoh_service_has_the_client_config_its_own_identity_and_secret():
    compose, users, by_profile = _compose(), [], {}
    for name, (service, parsed) in _services().items():
        if parsed is None or parsed.command == "router" or not _opens_a_session(parsed):
            continue
        assert parsed.zenoh_config == "docker/zenoh/client.json5" and parsed.connect is None, name
        env = _env(service)
        assert "RIG_ZENOH_PASSWORD" not in env, f"{name}: a password in the compose file"
        user, secret = env["RIG_ZENOH_USER"], service["secrets"]
        assert secret == [user] and env["RIG_ZENOH_PASSWORD_FILE"] == f"/run/secrets/{user}", name
        assert user in compose["secrets"], name
        users.append(user)
        for profile in service["profiles"]:
            by_profile.setdefault(profile, []).append(user)
    assert sorted(set(users)) == ["dashboard", "foxglove", "recorder", "robot"]
    for profile, names in by_profile.items():  # one service each in a deployment (bench, field)
        assert sorted(names) == sorted(set(names)) == sorted(set(users)), profile
    router = (ROOT / "docker" / "zenoh" / "router.json5").read_text()
    assert all(f'"{u}"' in router for u in users)  # each a user the router's access control names


def test_every_long_running_service_has_a_healthcheck_that_runs_rig_health():
    long_running = [n for n, (_, p) in _services().items() if p is not None and p.command not in BATCH]
    assert {"router", "record", "control", "control-field", "dashboard", "foxglove", "emulate", "control-hil"} <= set(
        long_running
    )
    parser = build_parser()
    for name in long_running:
        test = _compose()["services"][name]["healthcheck"]["test"]
        (args,) = _rig_args(_text(test))
        health = _parse(parser, args)
        assert health.command == "health" and (health.tcp or health.http or health.liveliness or health.query), name
        if health.liveliness or health.query:  # through Zenoh: with the service's own identity and config
            assert health.zenoh_config == "docker/zenoh/client.json5", name


def test_recordings_are_on_a_named_volume():
    compose = _compose()
    service, parsed = _services()["record"]
    targets = {v.split(":")[1]: v.split(":")[0] for v in service["volumes"]}
    where = "/rig/" + parsed.out
    (volume,) = [src for target, src in targets.items() if where == target or where.startswith(target + "/")]
    assert volume in compose["volumes"]


def test_no_secret_is_in_the_repository():
    """The secrets are files outside the checkout (the lab makes them), none is tracked,
    and no tracked file is a users file (``user:password`` lines for the shipped users)."""
    import os

    compose = _compose()
    for name, secret in compose["secrets"].items():
        path = re.sub(r"\$\{RIG_SECRETS_DIR:-([^}]*)\}", r"\1", secret["file"])
        resolved = Path(os.path.normpath(ROOT / "docker" / path))
        assert not resolved.is_relative_to(ROOT), f"secret {name}: {resolved} is inside the repository"
    user_line = re.compile(r"^(robot|operator|dashboard|viewer|foxglove|recorder):\S+$", re.MULTILINE)
    skip = {".git", ".venv", "out", "node_modules", "__pycache__", ".mypy_cache", ".ruff_cache", ".pytest_cache"}
    for top, dirs, files in os.walk(ROOT):
        dirs[:] = [d for d in dirs if d not in skip and not d.endswith(".egg-info")]
        for f in files:
            p = Path(top) / f
            if p.suffix in ("", ".txt", ".users", ".json5", ".yaml", ".env") and p.stat().st_size < 65536:
                assert not user_line.search(p.read_text(errors="replace")), f"{p}: looks like a users file"


def test_one_image_is_built_once_by_a_service_of_every_profile_and_never_pulled():
    services = _compose()["services"]
    builders = [n for n, s in services.items() if "build" in s]
    assert builders == ["image"]  # the one build; the others run its image
    assert services["image"]["build"] == {"context": "..", "dockerfile": "docker/Dockerfile"}
    assert set(services["image"]["profiles"]) == PROFILES  # so every profile's `up` builds it
    for name, service in services.items():
        assert service["image"] == IMAGE, name
        if name != "image":
            assert service["pull_policy"] == "never", name  # a registry is never asked for it


def test_every_service_is_in_a_profile_with_its_dependencies():
    """``docker compose up`` alone starts nothing; a profile starts its services, and each
    one's dependencies are in every profile it is in (compose refuses a dependency that is
    not enabled); the real-time controllers are in separate profiles, none in ci."""
    services = _compose()["services"]
    for name, service in services.items():
        assert service.get("profiles") and set(service["profiles"]) <= PROFILES, name
        for dep in service.get("depends_on", {}):
            assert set(service["profiles"]) <= set(services[dep]["profiles"]), f"{name} -> {dep}"
    assert PROFILES == {p for s in services.values() for p in s["profiles"]}
    realtime = {"control": "bench", "control-field": "field", "control-hil": "hil"}
    for name, profile in realtime.items():
        assert services[name]["profiles"] == [profile], name
    parsed = _services()
    ci = [n for n, s in services.items() if "ci" in s["profiles"] and n != "image"]
    assert {"demo", "check", "reproduce-wmr", "tests"} <= set(ci)
    assert all(parsed[n][1] is None or parsed[n][1].command in BATCH for n in ci)


def test_every_command_calls_the_images_rig_and_installs_nothing():
    """Each service's command and healthcheck is the image's ``rig`` (on PATH), never
    through uv (which may sync at start), pip or apt; the tests service runs tests/run."""
    installers = re.compile(r"(^|[\s/'\"])(uv|pip3?|apt|apt-get|install-chromium\.sh)(\s|$)")
    for name, service in _compose()["services"].items():
        texts = [service["command"]] + ([service["healthcheck"]["test"]] if "healthcheck" in service else [])
        for cmd in texts:
            text = _text(cmd)
            assert not installers.search(text if isinstance(text, str) else " ".join(text)), f"{name}: {cmd}"
        if name == "tests":
            assert service["command"] == ["sh", "tests/run"] and (ROOT / "tests" / "run").is_file()
        else:
            assert _rig_args(_text(service["command"])), f"{name}: not a rig command"


def _instructions(text: str) -> list[tuple[str, str]]:
    """A Dockerfile's (INSTRUCTION, arguments), continuation lines joined, comments dropped."""
    lines = [line for line in text.replace("\\\n", " ").splitlines() if line.strip() and not line.startswith("#")]
    return [(line.split(None, 1)[0].upper(), line.split(None, 1)[1]) for line in lines]


def test_the_image_runs_as_a_non_root_user_with_everything_installed_at_build_time():
    steps = _instructions(_dockerfile())
    kinds = [k for k, _ in steps]
    users = [arg.strip() for k, arg in steps if k == "USER"]
    assert users and users[-1] not in ("root", "0") and not users[-1].startswith("0:")
    last_user = len(kinds) - 1 - kinds[::-1].index("USER")
    assert kinds.index("CMD") > last_user and all(k != "ENTRYPOINT" for k in kinds)
    runs_as_root = " ".join(arg for k, arg in steps[:last_user] if k == "RUN")
    assert f"--uid 1000 --user-group {users[-1]}" in runs_as_root and f"chown {users[-1]}:" in runs_as_root
    later = [arg for k, arg in steps[last_user:] if k == "RUN"]
    assert any("uv sync --frozen" in r for r in later) and not any("apt" in r for r in later)  # root's only
    (cmd,) = [arg for k, arg in steps if k == "CMD"]
    assert not re.search(r"\b(uv|pip|apt|apt-get)\b", cmd)
    env = " ".join(arg for k, arg in steps if k == "ENV")
    assert "PATH=/rig/.venv/bin:$PATH" in env.split()  # `rig` is the environment's
    # the named volume of the recordings starts as this folder, owned by the user
    assert any("mkdir -p out/recordings" in r for r in later)
    assert "/rig/out/recordings" in [v.split(":")[1] for v in _compose()["services"]["record"]["volumes"]]
