"""The key space (telemetry.session): keys, run ids, key expressions, the namespace and
the endpoint from flags and the environment, with their precedence and validation."""

import re

import pytest
import zenoh

from rig.cli import build_parser, main
from rig.commands.options import telemetry_options
from telemetry.session import (
    LEGACY_RUN,
    NamespaceError,
    RunKey,
    command_key,
    default_namespace,
    free_endpoint,
    key,
    new_run_id,
    parse_key,
    resolve_connect,
    resolve_namespace,
    robot_runs_expr,
    run_expr,
    runs_expr,
)


def _matches(expr: str, k: str) -> bool:
    return zenoh.KeyExpr(expr).intersects(zenoh.KeyExpr(k))


def test_keys_expressions_and_commands():
    run = "20260101T000000.000Z-abcd"
    k = key("lab", "wmr", run, "state")
    assert k == f"lab/wmr/{run}/state" == RunKey("lab", "wmr", run).key("state")
    assert parse_key(k) == (RunKey("lab", "wmr", run), "state")
    assert parse_key("rig/wmr/state") == (RunKey("rig", "wmr", LEGACY_RUN), "state")  # an older recording's
    assert parse_key("lab/wmr/@cmd/heartbeat") is None and parse_key("elsewhere/x") is None
    assert all(_matches(e, k) for e in (runs_expr("lab"), robot_runs_expr("lab", "wmr"), run_expr("lab", "*", run)))
    assert not _matches(runs_expr("lab2"), k) and not _matches(robot_runs_expr("lab", "arm"), k)
    assert not _matches(run_expr("lab", "wmr", "20260101T000000.000Z-abce"), k)
    cmd = command_key("lab", "wmr", "heartbeat")
    assert cmd == "lab/wmr/@cmd/heartbeat"
    # a command is per robot, never a run's: no telemetry subscription receives it
    assert not any(_matches(e, cmd) for e in (runs_expr("lab"), robot_runs_expr("lab", "wmr"), "lab/**"))
    assert _matches("lab/wmr/@cmd/*", cmd)
    with pytest.raises(ValueError, match="robot name 'a/b'"):
        key("lab", "a/b", run, "state")


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "$x", "a?", "a#b", "@cmd", "two words"])
def test_a_namespace_that_is_not_one_key_chunk_is_refused_by_name(bad):
    with pytest.raises(NamespaceError, match=re.escape(f"namespace {bad!r}: not one Zenoh key chunk")):
        resolve_namespace(bad)


def test_run_ids_sort_by_start_time_and_differ():
    t = 1_800_000_000_000_000_000  # 2027-01-15T08:00:00Z, ns
    earlier, later = new_run_id(t), new_run_id(t + 1_000_000)  # 1 ms apart
    assert earlier.startswith("20270115T080000.000Z-") and later.startswith("20270115T080000.001Z-")
    assert earlier < later and sorted([new_run_id(t + 10**9), earlier, later])[0] == earlier
    ids = {new_run_id(t) for _ in range(200)}  # the same millisecond: the random digits tell them apart
    assert len(ids) > 190
    assert RunKey("ns", "wmr", earlier).run == earlier  # a valid key chunk


def test_namespace_precedence_flag_then_environment_then_default(monkeypatch):
    import getpass

    monkeypatch.delenv("RIG_NAMESPACE", raising=False)
    monkeypatch.setattr(getpass, "getuser", lambda: "alice")
    assert default_namespace() == "rig-alice" == resolve_namespace()
    monkeypatch.setattr(getpass, "getuser", lambda: "bob smith/2")
    assert resolve_namespace() == "rig-bob_smith_2"  # two users on one machine: two namespaces
    monkeypatch.setenv("RIG_NAMESPACE", "field")
    assert resolve_namespace() == "field" and resolve_namespace("bench") == "bench"
    monkeypatch.setenv("RIG_NAMESPACE", "a/b")
    with pytest.raises(NamespaceError, match=r"RIG_NAMESPACE: namespace 'a/b'"):
        resolve_namespace()
    assert resolve_namespace("ok") == "ok"  # the flag wins over a bad variable


def test_connect_precedence_flag_then_environment(monkeypatch):
    monkeypatch.delenv("RIG_CONNECT", raising=False)
    assert resolve_connect() is None  # the embedded default
    monkeypatch.setenv("RIG_CONNECT", "tcp/127.0.0.1:1")
    assert resolve_connect() == "tcp/127.0.0.1:1" and resolve_connect("tcp/127.0.0.1:2") == "tcp/127.0.0.1:2"


def test_the_command_line_takes_namespace_and_endpoint_from_flags_or_the_environment(monkeypatch, capsys):
    monkeypatch.setenv("RIG_NAMESPACE", "from-env")
    monkeypatch.setenv("RIG_CONNECT", "tcp/127.0.0.1:9")
    p = build_parser()
    opts = telemetry_options(p.parse_args(["demo"]))
    assert (opts["namespace"], opts["connect"]) == ("from-env", "tcp/127.0.0.1:9")
    args = p.parse_args(["control", "robot-circle", "--telemetry", "--namespace", "flag", "--connect", "tcp/x:1"])
    assert (telemetry_options(args)["namespace"], telemetry_options(args)["connect"]) == ("flag", "tcp/x:1")
    for argv in (["record"], ["replay", "f.mcap"], ["dashboard"], ["foxglove"]):
        assert p.parse_args([*argv, "--namespace", "n1"]).namespace == "n1"
    assert p.parse_args(["dashboard", "--run", "20260101T000000.000Z-abcd"]).run == "20260101T000000.000Z-abcd"
    with pytest.raises(SystemExit) as exc:  # a bad flag: argparse's usage error, naming the value
        p.parse_args(["record", "--namespace", "a/b"])
    assert exc.value.code == 2 and "namespace 'a/b'" in capsys.readouterr().err
    monkeypatch.setenv("RIG_NAMESPACE", "bad*ns")  # a bad variable: exit 2 before anything opens
    assert main(["record", "--out", "unused"]) == 2
    assert "RIG_NAMESPACE: namespace 'bad*ns'" in capsys.readouterr().err


@pytest.mark.realtime
def test_no_router_at_the_endpoint_is_one_line_not_a_traceback(tmp_path, capsys):
    """`rig record --connect` where nothing listens: the session's failure named in one
    line with the endpoint, exit 1, nothing written."""
    endpoint = free_endpoint()  # a free port: nobody listens there
    assert main(["record", "--connect", endpoint, "--out", str(tmp_path / "rec")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"rig record: cannot open a Zenoh client session connecting to {endpoint}: "), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not list(tmp_path.glob("rec/*.mcap"))


def test_a_config_files_variables_are_the_environments_and_an_unset_one_is_named(tmp_path, monkeypatch):
    from telemetry.session import ZenohConfigError, expand_variables, make_config

    monkeypatch.setenv("RIG_T_PORT", "7999")
    monkeypatch.delenv("RIG_T_UNSET", raising=False)
    monkeypatch.setenv("RIG_T_EMPTY", "")
    text = '// ${RIG_T_UNSET} in a comment stays\n{ a: "${RIG_T_PORT}", b: "${RIG_T_UNSET:-x/y}", '
    text += 'c: "${RIG_T_EMPTY:-d}" }\n'
    out = expand_variables(text, "f.json5")
    assert out.splitlines() == ["// ${RIG_T_UNSET} in a comment stays", '{ a: "7999", b: "x/y", c: "d" }']
    f = tmp_path / "c.json5"
    f.write_text('{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:${RIG_T_UNSET}"] } }')
    with pytest.raises(ZenohConfigError) as exc:
        make_config(config_file=f)
    assert str(exc.value) == f"{f}: ${{RIG_T_UNSET}} is not set in the environment (and has no :-default)"
    assert isinstance(exc.value, ValueError)  # a bad file, as before
    f.write_text("{ mode: ")
    with pytest.raises(ZenohConfigError, match=re.escape(f"{f}: not a usable Zenoh configuration")) as exc:
        make_config(config_file=f)
    assert "\n" not in str(exc.value)


def test_a_config_files_endpoints_give_way_to_the_command_line_and_scouting_stays_off(tmp_path, monkeypatch):
    import json

    from telemetry.session import make_config

    for v in ("RIG_ZENOH_USER", "RIG_ZENOH_PASSWORD", "RIG_ZENOH_PASSWORD_FILE"):
        monkeypatch.delenv(v, raising=False)
    f = tmp_path / "c.json5"
    f.write_text(
        '{ mode: "client", connect: { endpoints: ["tcp/127.0.0.1:1"] }, listen: { endpoints: ["tcp/127.0.0.1:2"] },'
        " scouting: { multicast: { enabled: true }, gossip: { enabled: true } } }"
    )

    def get(cfg, path):
        return json.loads(cfg.get_json(path))

    cfg = make_config(config_file=f)
    assert get(cfg, "connect/endpoints") == ["tcp/127.0.0.1:1"] and get(cfg, "listen/endpoints") == ["tcp/127.0.0.1:2"]
    assert get(cfg, "scouting/multicast/enabled") is False and get(cfg, "scouting/gossip/enabled") is False
    assert get(cfg, "transport/auth/usrpwd/user") is None  # no identity in the environment: none
    cfg = make_config("tcp/127.0.0.1:3", f, "tcp/127.0.0.1:4")
    assert get(cfg, "connect/endpoints") == ["tcp/127.0.0.1:3"] and get(cfg, "listen/endpoints") == ["tcp/127.0.0.1:4"]


def test_credentials_come_from_the_environment_or_a_password_file(tmp_path, monkeypatch):
    import json

    from telemetry.session import ZenohConfigError, credentials, make_config

    for v in ("RIG_ZENOH_USER", "RIG_ZENOH_PASSWORD", "RIG_ZENOH_PASSWORD_FILE"):
        monkeypatch.delenv(v, raising=False)
    assert credentials() is None
    monkeypatch.setenv("RIG_ZENOH_USER", "viewer")
    with pytest.raises(ZenohConfigError, match="RIG_ZENOH_USER=viewer is set but RIG_ZENOH_PASSWORD and"):
        credentials()
    secret = tmp_path / "viewer"
    secret.write_text("s3cret-from-file\n")  # a compose secret ends in a newline
    monkeypatch.setenv("RIG_ZENOH_PASSWORD_FILE", str(secret))
    assert credentials() == ("viewer", "s3cret-from-file")
    cfg = make_config(connect="tcp/127.0.0.1:5")  # the embedded default's configuration too
    assert json.loads(cfg.get_json("transport/auth/usrpwd/user")) == "viewer"
    assert json.loads(cfg.get_json("transport/auth/usrpwd/password")) == "s3cret-from-file"
    monkeypatch.setenv("RIG_ZENOH_PASSWORD", "from-env")  # the variable before the file
    assert credentials() == ("viewer", "from-env")
    monkeypatch.delenv("RIG_ZENOH_PASSWORD")
    monkeypatch.setenv("RIG_ZENOH_PASSWORD_FILE", str(tmp_path / "missing"))
    with pytest.raises(ZenohConfigError, match=r"RIG_ZENOH_PASSWORD_FILE=.*missing: cannot read it"):
        credentials()
