"""The shipped Zenoh configurations (docker/zenoh/): user/password authentication, the
roles' access control and TLS, on loopback. The router is a Python session opened from
the shipped router.json5 (its users file and port from the environment, as in the
compose file); each client is ``open_session`` on the shipped client.json5 with its
identity in the environment, as a rig process is. Zenoh drops what a role may not do
silently (the sender is told nothing), so every test asserts on what arrives: a message
refused is looked for only after a later message on the same path has arrived."""

from __future__ import annotations

import datetime as dt
import json
import secrets
import time
from pathlib import Path

import pytest
import zenoh

from telemetry.session import SessionError, expand_variables, free_endpoint, open_session

ZENOH = Path(__file__).resolve().parents[2] / "docker" / "zenoh"
USERS = ("robot", "operator", "dashboard", "viewer", "foxglove", "recorder")
NS = "sec"
STATE = f"{NS}/r1/20260101T000000.000Z-abcd/state"
CONFIG = f"{NS}/r1/20260101T000000.000Z-abcd/config"
CMD = f"{NS}/r1/@cmd"
WAIT_S = 2.0  #: the most a message that is allowed may take to arrive
QUERY_S = 0.3  #: how long a query refused is waited for (it ends at its timeout)


def _until(pred, timeout_s: float = WAIT_S) -> bool:
    end = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > end:
            return False
        time.sleep(0.005)
    return True


def _clear_identity(mp: pytest.MonkeyPatch) -> None:
    for v in ("RIG_ZENOH_USER", "RIG_ZENOH_PASSWORD", "RIG_ZENOH_PASSWORD_FILE", "RIG_ZENOH_MTLS"):
        mp.delenv(v, raising=False)
    for v in ("RIG_ZENOH_TLS_CERT", "RIG_ZENOH_TLS_KEY"):
        mp.delenv(v, raising=False)


class Lab:
    """A router from a shipped configuration, and clients of it by user."""

    def __init__(self, mp: pytest.MonkeyPatch, folder: Path, client_file: str) -> None:
        self.mp, self.client_file = mp, client_file
        self.passwords = {u: secrets.token_hex(8) for u in USERS}
        users = folder / "users"
        users.write_text("".join(f"{u}:{p}\n" for u, p in self.passwords.items()))
        mp.setenv("RIG_ZENOH_USERS_FILE", str(users))

    def client(self, user: str | None, password: str | None = None, cert=None):
        self.identity(user, password, cert)
        return open_session(config_file=ZENOH / self.client_file)

    def identity(self, user: str | None, password: str | None = None, cert=None) -> None:
        """The environment of a process that runs as ``user`` (None: no credentials)."""
        _clear_identity(self.mp)
        if user is not None:
            self.mp.setenv("RIG_ZENOH_USER", user)
            self.mp.setenv("RIG_ZENOH_PASSWORD", password or self.passwords[user])
        if cert is not None:
            self.mp.setenv("RIG_ZENOH_MTLS", "true")
            self.mp.setenv("RIG_ZENOH_TLS_CERT", str(cert.cert))
            self.mp.setenv("RIG_ZENOH_TLS_KEY", str(cert.key))


@pytest.fixture(scope="module")
def acl_lab(tmp_path_factory):
    """The shipped router.json5 on a free port, for the module's tests."""
    with pytest.MonkeyPatch.context() as mp:
        endpoint = free_endpoint()
        mp.setenv("RIG_ZENOH_LISTEN", endpoint)
        mp.setenv("RIG_ZENOH_CONNECT", endpoint)
        lab = Lab(mp, tmp_path_factory.mktemp("acl"), "client.json5")
        _clear_identity(mp)
        with open_session(config_file=ZENOH / "router.json5"):
            lab.endpoint = endpoint  # type: ignore[attr-defined]
            yield lab


def _log(session, expr: str) -> list[tuple[str, bytes]]:
    got: list[tuple[str, bytes]] = []
    session.subscriber(expr, lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
    return got


def _commands(robot) -> list[str]:
    """The queries the robot's command queryable was asked (their ``from`` parameter),
    each answered ``ok``."""
    asked: list[str] = []

    def answer(q):
        asked.append(str(q.parameters))
        q.reply(str(q.key_expr), b"ok")

    robot.queryable(f"{CMD}/*", answer)
    return asked


@pytest.mark.realtime
@pytest.mark.parametrize("viewer,operator", [("viewer", "operator"), ("foxglove", "dashboard")])
def test_a_viewer_watches_but_its_spoofed_state_and_its_estop_never_arrive(acl_lab, viewer, operator):
    with (
        acl_lab.client("robot") as robot,
        acl_lab.client("recorder") as rec,
        acl_lab.client(viewer) as view,
        acl_lab.client(operator) as op,
    ):
        asked = _commands(robot)
        at_recorder, at_viewer, at_operator = (_log(s, f"{NS}/*/*/*") for s in (rec, view, op))
        pub = robot.publisher(STATE)
        assert _until(lambda: pub.matching_status.matching)  # the robot learns of its subscribers
        pub.put(b"robot-1")
        assert _until(lambda: all((STATE, b"robot-1") in got for got in (at_recorder, at_operator, at_viewer)))
        view.z.put(STATE, b"spoofed-by-viewer")  # then a message that does arrive, on the same path
        op.z.put(STATE, b"spoofed-by-operator")
        pub.put(b"robot-2")
        assert _until(lambda: (STATE, b"robot-2") in at_recorder and (STATE, b"robot-2") in at_operator)
        assert [p for _, p in at_recorder] == [b"robot-1", b"robot-2"]  # neither spoof reached the recorder
        assert b"spoofed-by-viewer" not in [p for _, p in at_operator]
        # a command: the viewer's query never reaches the robot and gets no reply; the operator's does
        assert view.get(f"{CMD}/estop?from={viewer}", timeout_s=QUERY_S) == []
        assert op.get(f"{CMD}/estop?from={operator}", timeout_s=WAIT_S) == [(f"{CMD}/estop", b"ok")]
        assert asked == [f"from={operator}"]


@pytest.mark.realtime
def test_a_viewer_reads_a_runs_config_but_a_robot_or_recorder_may_not_command(acl_lab):
    with (
        acl_lab.client("robot") as robot,
        acl_lab.client("robot") as other_robot,
        acl_lab.client("recorder") as rec,
        acl_lab.client("viewer") as view,
        acl_lab.client("operator") as op,
    ):
        asked = _commands(robot)
        robot.queryable(CONFIG, lambda q: q.reply(CONFIG, b"the-config"))
        at_viewer = _log(view, f"{NS}/*/*/*")
        assert _until(lambda: view.get(CONFIG, timeout_s=QUERY_S) == [(CONFIG, b"the-config")])
        assert other_robot.get(f"{CMD}/stop?from=robot", timeout_s=QUERY_S) == []
        assert rec.get(f"{CMD}/estop?from=recorder", timeout_s=QUERY_S) == []
        assert op.get(f"{CMD}/rearm?from=operator", timeout_s=WAIT_S) == [(f"{CMD}/rearm", b"ok")]
        assert asked == ["from=operator"]
        rec.z.put(STATE, b"spoofed-by-recorder")
        other_robot.z.put(STATE, b"robot")
        assert _until(lambda: at_viewer) and [p for _, p in at_viewer] == [b"robot"]


@pytest.mark.realtime
def test_the_robot_sees_the_recorders_token_and_ack_and_not_a_viewers_fake_recorder(acl_lab):
    token, received = f"{NS}/@recorder/rec-1", f"{NS}/@recorder/rec-1/received"
    fake, fake_received = f"{NS}/@recorder/fake", f"{NS}/@recorder/fake/received"
    with acl_lab.client("viewer") as view, acl_lab.client("recorder") as rec, acl_lab.client("robot") as robot:
        view.liveliness_token(fake)
        view.queryable(fake_received, lambda q: q.reply(fake_received, b"fake-ack"))
        rec.liveliness_token(token)
        rec.queryable(received, lambda q: q.reply(received, b"ack"))
        seen: list[str] = []
        robot.liveliness_subscriber(f"{NS}/@recorder/*", lambda s: seen.append(str(s.key_expr)), history=True)
        assert _until(lambda: token in seen)
        # the tokens alive, asked (a query the router answers; on a loaded machine its
        # answer came back empty once, and once with the token twice: asked again until
        # the deadline, and judged as a set)
        alive: list = []
        assert _until(lambda: alive.append(robot.liveliness_get(f"{NS}/@recorder/*", timeout_s=WAIT_S)) or alive[-1])
        assert set(alive[-1]) == {token}, alive
        assert robot.get(f"{NS}/@recorder/*/received?run=x", timeout_s=WAIT_S) == [(received, b"ack")]
        # the viewer's token, declared first, never arrived (the recorder's may come twice:
        # from the subscriber's history and as its declaration, as it did once under load)
        assert set(seen) == {token}, seen


@pytest.mark.realtime
@pytest.mark.parametrize("user,password", [("robot", "wrong"), ("intruder", "whatever"), (None, None)])
def test_a_wrong_password_an_unknown_user_or_no_credentials_cannot_connect(acl_lab, user, password):
    with pytest.raises(SessionError) as exc, acl_lab.client(user, password):
        pass
    msg = str(exc.value)
    assert msg.startswith(f"cannot open a Zenoh client session connecting to {acl_lab.endpoint}: ")
    assert "refused this session's credentials" in msg and "\n" not in msg
    assert ("credentials (none: RIG_ZENOH_USER unset)" if user is None else f"user {user!r}") in msg
    with acl_lab.client("robot"):  # the same router takes the right password
        pass


def test_the_tls_router_has_router_json5s_users_and_access_control(monkeypatch, tmp_path):
    """router-tls.json5 repeats router.json5's access control (JSON5 has no include):
    this keeps the two the same."""
    for v in ("RIG_ZENOH_USERS_FILE", "RIG_ZENOH_TLS_CA", "RIG_ZENOH_TLS_CERT", "RIG_ZENOH_TLS_KEY"):
        monkeypatch.setenv(v, str(tmp_path / v))

    def parsed(name):
        cfg = zenoh.Config.from_json5(expand_variables((ZENOH / name).read_text(), name))
        return {k: json.loads(cfg.get_json(k)) for k in ("access_control", "transport/auth/usrpwd", "mode")}

    plain, tls = parsed("router.json5"), parsed("router-tls.json5")
    assert plain == tls and plain["access_control"]["enabled"] is True
    assert plain["access_control"]["default_permission"] == "deny"
    roles = {p["id"] for p in plain["access_control"]["policies"]}
    assert {"operator", "viewer", "robot", "recorder"} <= roles


# ---------------------------------------------------------------------------- TLS


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    """A lab CA with a router certificate, an expired one, a client's and an expired
    client's; another CA's router and client certificates."""
    from rig.bench.certs import make_ca

    folder = tmp_path_factory.mktemp("certs")
    ca, other = make_ca(folder, "lab"), make_ca(folder, "other")
    long_ago = dt.datetime.now(dt.UTC) - dt.timedelta(days=3)
    return {
        "ca": ca,
        "router": ca.issue(folder, "router"),
        "expired": ca.issue(folder, "expired", days=1, not_before=long_ago),
        "foreign": other.issue(folder, "foreign"),
        "client": ca.issue(folder, "robot", client=True),
        "expired-client": ca.issue(folder, "old-robot", days=1, not_before=long_ago, client=True),
        "foreign-client": other.issue(folder, "foreign-robot", client=True),
    }


@pytest.fixture
def tls_lab(monkeypatch, tmp_path, certs):
    """``start(cert, mtls)``: the shipped router-tls.json5 with that certificate."""
    from contextlib import ExitStack

    with ExitStack() as stack:

        def start(cert: str = "router", mtls: bool = False) -> Lab:
            endpoint = free_endpoint().replace("tcp/", "tls/")
            lab = Lab(monkeypatch, tmp_path, "client-tls.json5")
            monkeypatch.setenv("RIG_ZENOH_LISTEN", endpoint)
            monkeypatch.setenv("RIG_ZENOH_CONNECT", endpoint)
            monkeypatch.setenv("RIG_ZENOH_TLS_CA", str(certs["ca"].cert))
            _clear_identity(monkeypatch)
            monkeypatch.setenv("RIG_ZENOH_TLS_CERT", str(certs[cert].cert))
            monkeypatch.setenv("RIG_ZENOH_TLS_KEY", str(certs[cert].key))
            monkeypatch.setenv("RIG_ZENOH_MTLS", "true" if mtls else "false")
            stack.enter_context(open_session(config_file=ZENOH / "router-tls.json5"))
            return lab

        yield start


@pytest.mark.realtime
def test_over_tls_a_client_trusting_the_ca_connects_and_the_roles_still_hold(tls_lab):
    lab = tls_lab()
    with lab.client("robot") as robot, lab.client("viewer") as view, lab.client("recorder") as rec:
        at_recorder = _log(rec, f"{NS}/*/*/*")
        pub = robot.publisher(STATE)
        assert _until(lambda: pub.matching_status.matching)
        view.z.put(STATE, b"spoofed")
        pub.put(b"robot")
        assert _until(lambda: at_recorder) and at_recorder == [(STATE, b"robot")]
    with pytest.raises(SessionError, match="credentials .* or its certificate"), lab.client("robot", "wrong"):
        pass


@pytest.mark.realtime
@pytest.mark.parametrize("cert", ["expired", "foreign"])
def test_over_tls_an_expired_router_certificate_or_another_cas_is_refused(tls_lab, cert):
    lab = tls_lab(cert)
    with pytest.raises(SessionError, match="or its certificate"), lab.client("robot"):
        pass


@pytest.mark.realtime
def test_mutual_tls_refuses_a_client_without_a_good_certificate_and_takes_one_with(tls_lab, certs):
    lab = tls_lab(mtls=True)
    for cert in (None, certs["expired-client"], certs["foreign-client"]):
        with pytest.raises(SessionError, match="or its certificate"), lab.client("robot", cert=cert):
            pass
    with lab.client("robot", cert=certs["client"]) as robot, lab.client("viewer", cert=certs["client"]) as view:
        got = _log(view, f"{NS}/*/*/*")
        pub = robot.publisher(STATE)
        assert _until(lambda: pub.matching_status.matching)
        pub.put(b"over-mtls")
        assert _until(lambda: got) and got == [(STATE, b"over-mtls")]


def test_rig_router_refuses_a_config_it_cannot_use_in_one_line(monkeypatch, tmp_path, capsys):
    from rig.cli import main

    monkeypatch.delenv("RIG_ZENOH_USERS_FILE", raising=False)
    assert main(["router", "--config", str(ZENOH / "router.json5")]) == 2
    assert capsys.readouterr().err == (
        f"rig router: {ZENOH / 'router.json5'}: ${{RIG_ZENOH_USERS_FILE}} is not set in the environment "
        "(and has no :-default)\n"
    )
    assert main(["router", "--config", str(ZENOH / "client.json5")]) == 2
    assert capsys.readouterr().err == f"rig router: {ZENOH / 'client.json5'}: mode is 'client', not 'router'\n"
    bad = tmp_path / "bad.json5"
    bad.write_text("{ mode: router")
    assert main(["router", "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"rig router: {bad}: not a usable Zenoh configuration (") and err.count("\n") == 1


@pytest.mark.realtime
def test_rig_health_checks_a_recorders_token_and_a_runs_config_with_the_services_identity(acl_lab, capsys):
    """The compose file's healthchecks: the recorder's (its token, as the recorder) and
    the controller's (its run's config queryable, as the robot); a viewer sees neither."""
    from rig.cli import main

    cfg = ["--zenoh-config", str(ZENOH / "client.json5"), "--timeout", "0.5"]
    with acl_lab.client("recorder") as rec, acl_lab.client("robot") as robot:
        acl_lab.identity("recorder")  # the check's identity: the environment's, as in the container
        assert main(["health", *cfg, "--liveliness", f"{NS}/@recorder/*"]) == 1  # none yet
        assert capsys.readouterr().err == f"rig health: no liveliness token on {NS}/@recorder/*\n"
        rec.liveliness_token(f"{NS}/@recorder/rec-1")
        assert _until(lambda: main(["health", *cfg, "--liveliness", f"{NS}/@recorder/*"]) == 0)
        robot.queryable(CONFIG, lambda q: q.reply(CONFIG, b"the-config"))
        acl_lab.identity("robot")
        assert _until(lambda: main(["health", *cfg, "--query", f"{NS}/*/*/config"]) == 0)
        acl_lab.identity("viewer")
        assert main(["health", *cfg, "--liveliness", f"{NS}/@recorder/*"]) == 1
    assert main(["health", "--tcp", acl_lab.endpoint, "--timeout", "0.5"]) == 0  # the router's port
    assert main(["health", "--tcp", free_endpoint(), "--timeout", "0.5"]) == 1


@pytest.mark.realtime
def test_the_security_bench_delivers_every_message_in_every_variant():
    """``rig bench --telemetry-security`` on a few messages: every variant's router and
    clients are the shipped configurations, and a put the ACL refused would be lost."""
    from rig.bench.security import VARIANTS, measure

    res = measure(300, 1)
    for v in VARIANTS:
        assert res[v]["lost"] == 0 and res[v]["put_per_s"] > 0, v
        assert res[v]["put_ratio_to_plain"] == pytest.approx(res[v]["put_per_s"] / res["plain"]["put_per_s"])


@pytest.mark.subprocess
def test_rig_control_publishes_through_the_acl_router_with_its_zenoh_config_and_identity(acl_lab):
    """``rig control --telemetry --zenoh-config client.json5`` as the robot: its spawned
    publishing process takes the file and the environment's identity (a process without
    them could not connect), and its run reaches a viewer. About 4 s, nearly all of it the
    pendulum's imports and the spawned process's: the one test of the real processes."""
    from rig.cli import main

    with acl_lab.client("viewer") as view:
        got = _log(view, f"{NS}/*/*/*")
        acl_lab.identity("robot")
        argv = ["control", "pendulum-steps", "--clock", "lockstep", "--duration", "0.2", "--telemetry"]
        argv += ["--namespace", NS, "--zenoh-config", str(ZENOH / "client.json5"), "--wait-subscribers", "2"]
        assert main(argv) == 0
        assert _until(lambda: any(k.endswith("/config") for k, _ in got))
    assert {k.rsplit("/", 1)[1] for k, _ in got} >= {"balance", "imu", "config"}


@pytest.mark.realtime
def test_through_the_acl_router_the_operators_estop_latches_the_run_and_the_viewers_never_arrives(acl_lab):
    """The rig's own command server and client (telemetry.commands) under the shipped
    roles: an operator's e-stop is answered and presses the run's e-stop, with who sent
    it; a viewer's gets no reply at all and presses nothing."""
    from rig.robots.wmr.robot import prepared
    from rig.runtime.operator import OperatorChannel
    from rig.scenario.wmr import load_scenario
    from telemetry.commands import CommandServer, send_command

    with prepared(load_scenario("robot-circle"), clock="lockstep", duration_s=1.0) as loop:
        channel = OperatorChannel(loop)
        with acl_lab.client("robot") as robot, CommandServer(robot, NS, "r1", "run-1", channel):
            with acl_lab.client("viewer") as view:
                r = send_command(view, NS, "r1", "estop", by="viewer", timeout_s=QUERY_S)
            assert not r["accepted"] and r["detail"].startswith("no reply from") and not loop.wd.estop.pressed
            with acl_lab.client("dashboard") as op:
                r = send_command(op, NS, "r1", "estop", by="dashboard", timeout_s=WAIT_S)
    assert r["accepted"] and r["run"] == "run-1" and loop.wd.estop.source == "operator dashboard"
    assert [(e["reason"], e["by"]) for e in loop.wd.events if e["event"] == "command"] == [("estop", "dashboard")]
