"""The web dashboard's operator panel: e-stop, re-arm and arm buttons, the run's safety
state, and the heartbeat of the dead man from the operator's open page.

``OperatorLink`` is the server's side, one per ``rig dashboard``: it sends a page's
commands to a robot with ``telemetry.commands.send_command`` over the dashboard's Zenoh
session, as the dashboard's identity (``telemetry.commands.identity``: its Zenoh user),
never on the Bokeh event loop's thread. Each kind of command has its own threads, so an
e-stop is never queued behind a re-arm waiting (up to a second) for the loop's judgment,
nor behind a heartbeat to a robot that does not answer.

``OperatorPanel`` is one page's part (``dashboards.web.app.DashboardSession``): the
buttons (``estop``, ``rearm``, ``arm``: shown only while the run waits to be armed, i.e.
latched ``disarmed``), the safety state (``safety``: armed, or the latched reason and its
detail; the operator heard how long ago, by whom, the timeout) and the last command's
reply (``reply``: accepted or refused, and why). The heartbeat comes from the browser: a
JavaScript timer in the page (``setInterval``, every ``beat_ms``) bumps the hidden model
``beat``; each change that reaches the server sends one ``heartbeat`` to the robot (none
while the last is unanswered). The server never beats on its own, so a closed page, a
closed laptop or a lost network stops the heartbeats within about one interval, and the
run's dead man (``[safety] operator_timeout_ms``) latches ``operator``.

With the router's access-control lists (docs/deployment.md) a dashboard whose user may
not command gets no reply at all: the page says "no reply: not allowed or not running".
"""

from __future__ import annotations

import html
from concurrent.futures import ThreadPoolExecutor
from functools import partial

from bokeh.events import DocumentReady
from bokeh.layouts import column, row
from bokeh.models import Button, CustomJS, Div

from telemetry.commands import identity, send_command

BEAT_MS = 250  #: the page's heartbeat interval (rig dashboard --heartbeat-ms)
TIMEOUT_S = 2.0  #: how long a command waits for the robot's reply (rig dashboard --command-timeout-s)
#: the commands each pool sends: the e-stop alone, the ones the loop judges, the heartbeats
POOLS = {"estop": ("estop",), "judged": ("rearm", "arm", "stop"), "heartbeat": ("heartbeat",)}


class OperatorLink:
    """The dashboard's commands to the robots of namespace ``ns`` over ``session`` (a
    ``telemetry.session.Session``), sent as ``by`` (default ``identity()``); ``timeout_s``:
    how long each waits for its reply. Close it before the session."""

    def __init__(self, session, ns: str, *, by: str | None = None, timeout_s: float = TIMEOUT_S) -> None:
        self.session, self.ns, self.timeout_s = session, ns, timeout_s
        self.by = by or identity()
        self.sent: dict[str, int] = {}  #: commands sent, by name
        self._pools = {
            name: ThreadPoolExecutor(max_workers=4, thread_name_prefix=f"dashboard-{name}") for name in POOLS
        }
        self._pool_of = {c: self._pools[name] for name, cs in POOLS.items() for c in cs}

    def send(self, robot: str, command: str, done, reason: str = "") -> None:
        """Send ``command`` to ``robot`` on the command's own threads; ``done(reply)`` is
        called there with the reply (``send_command``'s: a refusal where none came)."""
        self.sent[command] = self.sent.get(command, 0) + 1

        def work() -> None:
            try:
                r = send_command(
                    self.session, self.ns, robot, command, by=self.by, reason=reason, timeout_s=self.timeout_s
                )
            except Exception as exc:  # the session closing under it: said on the page, never raised
                r = {"command": command, "accepted": False, "detail": f"not sent: {type(exc).__name__}: {exc}"}
            done(r)

        self._pool_of[command].submit(work)

    def close(self) -> None:
        for pool in self._pools.values():
            pool.shutdown(wait=True, cancel_futures=True)


def _no_reply(r: dict) -> bool:
    return not r.get("accepted") and not r.get("run") and str(r.get("detail", "")).startswith("no reply")


def reply_html(r: dict) -> str:
    """A command's reply as the page shows it."""
    name = html.escape(str(r.get("command", "?")))
    if _no_reply(r):
        return f"<b style='color:#b00'>{name}: no reply: not allowed or not running</b> ({html.escape(r['detail'])})"
    verdict = "<b style='color:#080'>accepted</b>" if r.get("accepted") else "<b style='color:#b00'>refused</b>"
    by = f" (as {html.escape(r['by'])})" if r.get("by") else ""
    return f"{name} {verdict}{by}: {html.escape(str(r.get('detail', '')))}"


def safety_html(state: dict | None, beats: int, by: str) -> str:
    """The run's safety state as the last reply carried it, and this page's heartbeat."""
    mine = f"this page's heartbeat: {beats} sent as <b>{html.escape(by)}</b>"
    if not state:
        return f"safety: <b>unknown</b> (no reply yet) &nbsp;|&nbsp; {mine}"
    if state.get("armed"):
        arm = "<b style='color:#080'>ARMED</b>"
    else:
        arm = (
            f"<b style='color:#b00'>LATCHED: {html.escape(str(state.get('latched')))}</b> "
            f"({html.escape(str(state.get('detail', ''))[:160])})"
        )
    op = state.get("operator") or {}
    timeout = op.get("timeout_ms")
    ago = op.get("heard_ms_ago")
    heard = (
        f"operator heard {ago:.0f} ms ago from <b>{html.escape(str(op.get('by')))}</b>"
        if ago is not None
        else "no operator heard yet"
    )
    dead_man = f"dead man {timeout:g} ms" if timeout is not None else "no dead man"
    return f"safety: {arm} &nbsp;|&nbsp; {heard}; {dead_man} &nbsp;|&nbsp; {mine}"


class OperatorPanel:
    """One page's buttons, safety state and heartbeat for the robot ``robot()`` names (the
    page's chosen one), over ``link``; ``beat_ms``: the page's heartbeat interval."""

    def __init__(self, doc, link: OperatorLink, robot, *, beat_ms: int = BEAT_MS) -> None:
        self.doc, self.link, self.robot = doc, link, robot
        self.beats = 0  #: heartbeats this page has sent
        self.state: dict | None = None  #: the run's safety state, from the last reply
        self._beating = False  #: a heartbeat is unanswered (the next beat is skipped)
        self.estop = Button(label="E-STOP", button_type="danger", name="estop", width=220, height=60)
        self.rearm = Button(label="RE-ARM", button_type="warning", name="rearm", width=120, height=60)
        self.arm = Button(label="ARM", button_type="success", name="arm", width=120, height=60, visible=False)
        self.safety = Div(name="safety", text=safety_html(None, 0, link.by), sizing_mode="stretch_width")
        self.reply = Div(name="reply", text="", sizing_mode="stretch_width")
        self.beat = Div(name="beat", text="0", visible=False)  #: bumped by the page's timer
        self.estop.on_click(partial(self._command, "estop"))
        self.rearm.on_click(partial(self._command, "rearm"))
        self.arm.on_click(partial(self._command, "arm"))
        self.beat.on_change("text", self._on_beat)
        # the page's clock: the click's time (Unix ms) for rig bench --estop-click, and the beat
        self.estop.js_on_click(
            CustomJS(code="(window.rigEstopClicks ||= []).push(performance.timeOrigin + performance.now())")
        )
        doc.js_on_event(
            DocumentReady,
            CustomJS(
                args={"beat": self.beat, "ms": int(beat_ms)},
                code="setInterval(() => { beat.text = String(Number(beat.text) + 1) }, ms)",
            ),
        )
        self.root = column(
            row(self.estop, self.rearm, self.arm, column(self.safety, self.reply, sizing_mode="stretch_width")),
            self.beat,
            sizing_mode="stretch_width",
        )

    # ------------------------------------------------------------ Bokeh's thread
    def _command(self, command: str, _event=None) -> None:
        robot = self.robot()
        if robot is None:
            self.reply.text = f"{command}: no robot to send it to (none publishes yet)"
            return
        self.reply.text = f"{html.escape(command)}: sent to {html.escape(robot)} ..."
        self.link.send(robot, command, self._from_thread, reason="the web dashboard's button")

    def _on_beat(self, attr, old, new) -> None:
        robot = self.robot()
        if robot is None or self._beating:
            return
        self._beating = True
        self.beats += 1
        self.link.send(robot, "heartbeat", self._from_thread)

    def _show(self, r: dict) -> None:
        if r.get("command") == "heartbeat":
            self._beating = False
            if r.get("accepted"):
                self.state = r.get("state") or None
            elif _no_reply(r):
                self.state = None
        else:
            self.reply.text = reply_html(r)
            if r.get("state"):
                self.state = r["state"]
        latched = (self.state or {}).get("latched")
        self.arm.visible = latched == "disarmed"
        self.safety.text = safety_html(self.state, self.beats, self.link.by) + (
            f" &nbsp;|&nbsp; {reply_html(r)}" if r.get("command") == "heartbeat" and not r.get("accepted") else ""
        )

    # ------------------------------------------------------------ the link's threads
    def _from_thread(self, r: dict) -> None:
        """A reply, on the link's thread: shown on Bokeh's (the only safe way to it)."""
        try:
            self.doc.add_next_tick_callback(partial(self._show, r))
        except Exception:  # the page closed meanwhile
            pass
