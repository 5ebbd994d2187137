"""A kind's view (``telemetry.view``) as the dashboards get it: in the run's config, kept
by the hub, and the web page's plots built from it alone; a made-up fourth kind with its
own stream and one plot shows nothing is hard-coded. Older configs without a view fall
back to the view given for the pulse stream, or to the raw stream. The Foxglove layout
is built from the same view. Fed directly: no Zenoh session, no server."""

import json
import re

import pytest
from bokeh.document import Document
from bokeh.models import ColumnDataSource
from bokeh.models import Plot as BokehPlot

from dashboards.foxglove.layout import build, paths, render
from dashboards.hub import TelemetryHub
from dashboards.web.app import DEG, DashboardSession, raw_view
from rig.robots.registry import KINDS, find
from rig.robots.wmr.telemetry import STATE
from rig.robots.wmr.view import VIEW as WMR_VIEW
from telemetry.schemas import CONFIG, MESSAGE_TYPES, Field, MessageType
from telemetry.session import key
from telemetry.view import MalformedView, Plot, Series, View

RUN = "20260101T000000.000Z-0000"

#: a fourth kind's pulse stream: a cart on a rail
CART = MessageType(
    "afc_rig.Cart",
    "cart",
    "A cart on a rail (a test's made-up kind).",
    (
        Field("seq", "integer", "per-stream counter"),
        Field("t", "number", "time, s"),
        Field("pos", "number", "position, m"),
        Field("angle", "number", "the pole's angle, rad"),
        Field("enable", "boolean", "enabled"),
        Field("lateness_us", "number", "lateness, us"),
        Field("compute_us", "number", "compute, us"),
    ),
    periodic="pulse",
)
CART_VIEW = View("cart", (Plot("cart position on the rail", "cart", "m", (Series("pos", "position"),)),))


class _Payload:
    def __init__(self, data: bytes) -> None:
        self.data = data

    def to_bytes(self) -> bytes:
        return self.data


class _Sample:
    def __init__(self, key_expr: str, payload: bytes) -> None:
        self.key_expr, self.payload = key_expr, _Payload(payload)


class _Subscribing:
    def subscriber(self, key_expr, handler):
        self.handler = handler


def _hub():
    session = _Subscribing()
    hub = TelemetryHub(session, namespace="t-v", display_hz=1000.0, query_configs=False)
    return hub, lambda stream, payload, run=RUN: session.handler(_Sample(key("t-v", "bot", run, stream), payload))


def _config(view: View | None = None, **extra) -> bytes:
    msg = CONFIG.blank(scenario="s", controller="c", profile="p", clock="lockstep", rate_hz=1000.0)
    del msg["view"]  # as an older publisher's
    if view is not None:
        msg["view"] = view.to_dict()
    return CONFIG.encode({**msg, **extra})


def _page(hub, **kw):
    doc = Document()
    page = DashboardSession(doc, hub, robot="bot", refresh_ms=100, window_points=1000, **kw)
    return doc, page


def _titles(doc) -> list[str]:
    """The plots' titles on the page, but the lateness histogram every page has."""
    return sorted(
        p.title.text for p in doc.select({"type": BokehPlot}) if not p.title.text.startswith("wake-up lateness")
    )


def _sources(doc) -> dict:
    skip = {"events", "lateness_hist"}
    return {s.name: s.data for s in doc.select({"type": ColumnDataSource}) if s.name and s.name not in skip}


@pytest.mark.parametrize("name", sorted(KINDS))
def test_each_kinds_view_survives_the_config_message(name):
    view = KINDS[name].view
    assert view is not None and view.plots
    decoded = CONFIG.decode(_config(view))
    assert View.from_dict(decoded["view"]) == view
    for stream, cols in view.columns().items():  # every field a view names is one its stream has
        assert set(cols) <= set(MESSAGE_TYPES[stream].field_names), (
            stream,
            set(cols) - set(MESSAGE_TYPES[stream].field_names),
        )
    assert MESSAGE_TYPES[view.pulse].periodic == "pulse"


def test_a_malformed_view_is_refused():
    good = CART_VIEW.to_dict()
    for bad in (
        {"plots": good["plots"]},
        {**good, "pulse": 3},
        {**good, "plots": [{**good["plots"][0], "series": []}]},
        {**good, "plots": [{**good["plots"][0], "degrees": "yes"}]},
        {**good, "plots": "cart"},
    ):
        with pytest.raises(MalformedView):
            View.from_dict(bad)
    assert View.from_dict(json.loads(json.dumps(good))) == CART_VIEW


def test_the_view_reaches_the_hub_through_the_config(monkeypatch):
    monkeypatch.setitem(MESSAGE_TYPES, "cart", CART)
    hub, put = _hub()
    put("config", _config(CART_VIEW))
    put("cart", CART.encode(CART.blank(seq=0, pos=0.5)))
    snap = hub.snapshot("bot", -1, {}, 0)
    assert snap["view"] == CART_VIEW and snap["kind"] == "cart"
    later, last = "20260101T000001.000Z-0001", "20260101T000002.000Z-0002"  # the next runs of bot
    put("config", _config(), later)  # the next run's config, from an older publisher: no view
    assert hub.snapshot("bot", -1, {}, 0)["view"] is None
    bad = {**CART_VIEW.to_dict(), "plots": 7}
    put("config", CONFIG.encode({**CONFIG.decode(_config()), "view": bad}), last)  # a malformed view
    snap = hub.snapshot("bot", -1, {}, 0)
    assert snap["view"] is None and snap["config"]["view"] == bad and hub.bad_views == 1 and hub.refused == {}


def test_a_made_up_kind_gets_exactly_the_plots_its_view_names(monkeypatch):
    """A fourth kind: its own pulse stream, one plot of one field. The page has that plot
    and that source, with the published values, and nothing of the three kinds."""
    monkeypatch.setitem(MESSAGE_TYPES, "cart", CART)
    hub, put = _hub()
    put("config", _config(CART_VIEW))
    sent = [CART.blank(seq=k, t=k * 1e-3, pos=0.25 * k, angle=1.0, enable=True) for k in range(5)]
    for m in sent:
        put("cart", CART.encode(m))
    doc, page = _page(hub, views={"state": WMR_VIEW})
    page.refresh()
    assert _titles(doc) == ["cart position on the rail"]
    got = _sources(doc)
    assert set(got) == {"cart"} and set(got["cart"]) == {"seq", "t", "pos"}
    assert list(got["cart"]["pos"]) == [m["pos"] for m in sent] and list(got["cart"]["seq"]) == list(range(5))
    assert "robot <b>bot</b>" in page.status.text


def test_the_page_converts_a_degrees_plot_and_labels_it():
    view = View(
        "state",
        (
            Plot("heading", "state", "rad", (Series("phi_ref", "reference"),), degrees=True),
            Plot("x", "state", "m", (Series("x_ref", "x"),)),
        ),
    )
    hub, put = _hub()
    put("config", _config(view))
    put("state", STATE.encode(STATE.blank(seq=0, phi_ref=0.5, x_ref=0.5)))
    doc, page = _page(hub)
    page.refresh()
    data = _sources(doc)["state"]
    assert list(data["phi_ref"]) == [pytest.approx(0.5 * DEG)] and list(data["x_ref"]) == [0.5]
    axes = {p.title.text: p.yaxis[0].axis_label for p in doc.select({"type": BokehPlot})}
    assert axes["heading"] == "deg" and axes["x"] == "m"


def test_a_run_without_a_view_falls_back_then_takes_the_view_when_its_config_comes():
    """An older run's stream without a config: the view given for its pulse stream, or
    the raw stream when none is; its config's view, arriving later (a dashboard started
    mid-run asks for it), replaces either and the window is shown again from its start."""
    hub, put = _hub()
    for k in range(3):
        put("state", STATE.encode(STATE.blank(seq=k, t=k * 1e-3, x_ref=1.0 + k, e_x=0.1)))
    doc, page = _page(hub, views={"state": WMR_VIEW})
    page.refresh()
    assert _titles(doc) == sorted(p.title for p in WMR_VIEW.plots)
    assert list(_sources(doc)["state"]["x_ref"]) == [1.0, 2.0, 3.0]

    raw_doc, raw_page = _page(hub)
    raw_page.refresh()
    numbers = [f.name for f in STATE.fields if f.kind == "number" and f.name != "t"]
    assert _titles(raw_doc) == sorted(f"state.{n}" for n in numbers) and raw_view("state") == raw_page.view
    assert set(_sources(raw_doc)["state"]) == {"seq", "t", *numbers}

    mine = View("state", (Plot("only e_x", "state", "m", (Series("e_x", "e_x"),)),))
    hub.robots["bot"].config = CONFIG.decode(_config(mine))  # as the hub's config query files it
    hub._configure(hub.robots["bot"], hub.robots["bot"].config)
    for p in (page, raw_page):
        p.refresh()
    for d in (doc, raw_doc):
        assert _titles(d) == ["only e_x"]
        assert list(_sources(d)["state"]["e_x"]) == [0.1, 0.1, 0.1]  # the whole window, not only what is new


def test_the_foxglove_layout_of_a_made_up_kind_is_its_view(monkeypatch):
    monkeypatch.setitem(MESSAGE_TYPES, "cart", CART)
    text = render(CART_VIEW, "cart-bot")
    named = set(paths(text))
    assert {("cart-bot/cart", "pos"), ("cart-bot/cart", "t"), ("cart-bot/cart", "enable")} <= named
    assert not {t for t, _ in named} - {"cart-bot/cart", "cart-bot/loop"}  # nothing of another kind
    titles = re.findall(r'"title": "([^"]*)"', text)
    assert "cart position on the rail" in titles and "wake-up lateness per period" in titles
    assert build(CART_VIEW, "cart-bot").to_json() == build(CART_VIEW, "cart-bot").to_json()


@pytest.mark.parametrize("name", sorted(KINDS))
def test_each_kinds_layout_draws_each_of_its_views_plots(name):
    view = KINDS[name].view
    text = render(view, name)
    for p in view.plots:
        assert json.dumps(p.title) in text, p.title
        for s in p.series:
            assert {(f"{name}/{p.stream}", s.y), (f"{name}/{p.stream}", s.x)} <= set(paths(text)), (p.title, s)


@pytest.mark.parametrize("scenario", ["robot-circle", "pendulum-steps", "arm-sine"])
def test_the_row_layout_a_kind_publishes_with_carries_the_kinds_view(scenario):
    """What ``rig control --telemetry`` publishes in the config (the layout's view) is the
    view the Foxglove layout is generated from (the kind's)."""
    kind, path = find(scenario)
    layout = kind.layout(kind.load(path))
    assert layout.view is kind.view and layout.streams[0] == kind.view.pulse
    assert set(kind.view.streams) <= set(layout.streams)
