"""``rig bench --telemetry-security``: what authentication and TLS cost telemetry, as a
ratio to the plain session, in one run.

Each variant is a Python router and two clients of it on loopback, state-sized payloads
put by one client (a ``robot``) to a subscriber in the other (a ``viewer``), through the
router:

* ``plain``: tcp, no users, no access control (``rig router`` without ``--config``);
* ``auth``: the shipped docker/zenoh/router.json5 and client.json5: user/password
  authentication and the roles' access control, which the router checks on every put;
* ``tls``: router-tls.json5 and client-tls.json5: the same over TLS (certificates made
  for the run, ``rig.bench.certs``);
* ``mtls``: the same with mutual TLS.

The variants run in alternating rounds (``rounds``) and each figure is the median over
them, so a machine busy for a moment weighs on every variant alike. Puts/s is the rate at
which the publisher's ``put`` returns; delivered/s counts up to the last arrival (at most
``DELIVERY_TIMEOUT_S`` after the last put).
"""

from __future__ import annotations

import os
import secrets
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

from rig import jsonout
from rig.bench.certs import make_ca
from rig.bench.telemetry import _state_payload
from rig.exits import EXIT_OK, EXIT_USAGE
from telemetry.session import free_endpoint, open_session

#: the shipped router and client configurations: a checkout's (or the image's) docker/zenoh/,
#: not in the wheel (deployment files); the bench refuses to run without them
ZENOH = Path(__file__).resolve().parents[2] / "docker" / "zenoh"
VARIANTS = ("plain", "auth", "tls", "mtls")
N_MESSAGES = 50_000  #: puts per variant and round (--quick: 10,000)
ROUNDS = 5  #: alternating rounds (--quick: 1)
DELIVERY_TIMEOUT_S = 10.0
_IDENTITY = ("RIG_ZENOH_USER", "RIG_ZENOH_PASSWORD", "RIG_ZENOH_PASSWORD_FILE", "RIG_ZENOH_MTLS")
_TLS = ("RIG_ZENOH_TLS_CERT", "RIG_ZENOH_TLS_KEY")


@contextmanager
def _environment(**values: str | None) -> Iterator[None]:
    """``os.environ`` with ``values`` set (None: unset), restored after."""
    old = {k: os.environ.get(k) for k in values}
    try:
        for k, v in values.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Lab:
    """The users file and certificates of a run, and each variant's sessions."""

    def __init__(self, folder: Path) -> None:
        self.passwords = {u: secrets.token_hex(8) for u in ("robot", "viewer")}
        self.users = folder / "users"
        self.users.write_text("".join(f"{u}:{p}\n" for u, p in self.passwords.items()))
        ca = make_ca(folder, "bench")
        self.ca, self.router, self.client = ca.cert, ca.issue(folder, "router"), ca.issue(folder, "client", client=True)

    @contextmanager
    def sessions(self, variant: str):
        """(publisher's session, subscriber's session) of a variant, its router open."""
        nobody = dict.fromkeys(_IDENTITY + _TLS)
        if variant == "plain":
            ep = free_endpoint()
            with _environment(**nobody), open_session(listen=ep, mode="router"):
                with open_session(connect=ep) as a, open_session(connect=ep) as b:
                    yield a, b
            return
        tls = variant in ("tls", "mtls")
        ep = free_endpoint().replace("tcp/", "tls/") if tls else free_endpoint()
        mtls = "true" if variant == "mtls" else "false"
        router_env = {"RIG_ZENOH_USERS_FILE": str(self.users), "RIG_ZENOH_LISTEN": ep, "RIG_ZENOH_CONNECT": ep}
        router_env.update(RIG_ZENOH_TLS_CA=str(self.ca), RIG_ZENOH_TLS_CERT=str(self.router.cert))
        router_env.update(RIG_ZENOH_TLS_KEY=str(self.router.key), RIG_ZENOH_MTLS=mtls)
        router_file, client_file = ("router-tls.json5", "client-tls.json5") if tls else ("router.json5", "client.json5")

        def client(user: str):
            mine = dict(nobody, RIG_ZENOH_USER=user, RIG_ZENOH_PASSWORD=self.passwords[user])
            if variant == "mtls":
                mine.update(RIG_ZENOH_MTLS="true", RIG_ZENOH_TLS_CERT=str(self.client.cert))
                mine.update(RIG_ZENOH_TLS_KEY=str(self.client.key))
            with _environment(**mine):  # the configuration is read from the environment on entering
                return stack.enter_context(open_session(config_file=ZENOH / client_file))

        with ExitStack() as stack, _environment(**router_env):
            with _environment(**dict.fromkeys(_IDENTITY[:3])):  # the router itself: no user
                stack.enter_context(open_session(config_file=ZENOH / router_file))
            yield client("robot"), client("viewer")


def throughput(pub_session, sub_session, n: int, key: str = "bench/robot/run/state") -> dict:
    """``n`` state payloads put on ``key`` by one session, counted at a subscriber of the
    other: puts/s and delivered/s."""
    payload = _state_payload(1)
    got = [0]
    sub_session.subscriber(key, lambda s: got.__setitem__(0, got[0] + 1))
    pub = pub_session.publisher(key)
    end = time.monotonic() + 5.0
    while not pub.matching_status.matching and time.monotonic() < end:
        time.sleep(0.01)
    t0 = time.perf_counter()
    for _ in range(n):
        pub.put(payload)
    sent = time.perf_counter() - t0
    end = time.monotonic() + DELIVERY_TIMEOUT_S
    while got[0] < n and time.monotonic() < end:
        time.sleep(0.005)
    total = time.perf_counter() - t0
    return {"put_per_s": n / sent, "delivered_per_s": got[0] / total, "received": got[0], "messages": n}


def measure(n: int, rounds: int, variants: tuple[str, ...] = VARIANTS) -> dict:
    """Each variant's medians over ``rounds`` alternating rounds, and its ratios to plain."""
    runs: dict[str, list[dict]] = {v: [] for v in variants}
    with tempfile.TemporaryDirectory() as tmp:
        lab = _Lab(Path(tmp))
        for _ in range(rounds):
            for v in variants:
                with lab.sessions(v) as (a, b):
                    runs[v].append(throughput(a, b, n))
    out: dict = {"messages": n, "rounds": rounds, "bytes": len(_state_payload(1))}
    for v in variants:
        out[v] = {k: statistics.median(r[k] for r in runs[v]) for k in ("put_per_s", "delivered_per_s")}
        out[v]["lost"] = sum(r["messages"] - r["received"] for r in runs[v])
    if "plain" in variants:
        for v in variants:
            for k in ("put_per_s", "delivered_per_s"):
                out[v][f"{k.split('_per_s')[0]}_ratio_to_plain"] = out[v][k] / out["plain"][k]
    return out


def main(args) -> int:
    if not (ZENOH / "router.json5").is_file():
        where = f"the repository's docker/zenoh/ ({ZENOH})"
        print(f"rig bench: --telemetry-security needs {where}: run it from a checkout", file=sys.stderr)
        return EXIT_USAGE
    res = measure(10_000 if args.quick else N_MESSAGES, 1 if args.quick else ROUNDS)
    if args.json:
        print(jsonout.dumps("bench-telemetry-security", res))
        return EXIT_OK
    print(
        f"telemetry through a router on loopback, {res['bytes']} B state payloads, {res['messages']:,} a variant, "
        f"medians of {res['rounds']} alternating round(s):"
    )
    for v in VARIANTS:
        r = res[v]
        print(
            f"  {v:6s}: put {r['put_per_s']:>10,.0f}/s ({r['put_ratio_to_plain']:.2f} x plain), delivered "
            f"{r['delivered_per_s']:>10,.0f}/s ({r['delivered_ratio_to_plain']:.2f} x plain), lost {r['lost']}"
        )
    return EXIT_OK
