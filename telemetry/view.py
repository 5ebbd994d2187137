"""What a robot kind shows of its telemetry, as data: its plots (``View``, ``Plot``,
``Series``), each of one stream's fields, with titles and axis labels.

A kind fills one in (``rig/robots/<kind>/view.py``) and hands it down: its row layout
carries it (``layout.view``), the publishing process puts it in the run's ``config``
message (``view``, as ``View.to_dict()``), the dashboards read it from there
(``View.from_dict``) and the Foxglove layouts are generated from it
(``dashboards.foxglove.layout.build``). Nothing below ``rig`` names a kind's plots.

``Plot.degrees``: the web dashboard shows the plot's fields in degrees (they are
published in radians; its unit's ``rad`` reads ``deg`` there); Foxglove shows them as
published.
"""

from __future__ import annotations

from dataclasses import dataclass


class MalformedView(ValueError):
    """A ``view`` that is not a valid view (a newer or foreign publisher's)."""


@dataclass(frozen=True)
class Series:
    y: str  #: the field on the y axis
    label: str  #: its legend
    x: str = "t"  #: the field on the x axis (the message's own time by default)


@dataclass(frozen=True)
class Plot:
    title: str
    stream: str  #: the stream whose fields it draws (``state``, ``imu``...)
    unit: str  #: the y axis' label, in the published unit
    series: tuple[Series, ...]
    x_label: str = "t (s)"
    degrees: bool = False  #: the web shows the fields in degrees (published in radians)
    equal_axes: bool = False  #: x and y on one scale (a path on the floor)

    @property
    def timed(self) -> bool:
        """Against the messages' time (the web's time plots share one time axis)."""
        return all(s.x == "t" for s in self.series)

    @property
    def web_unit(self) -> str:
        return self.unit.replace("rad", "deg") if self.degrees else self.unit


@dataclass(frozen=True)
class View:
    pulse: str  #: the kind's pulse stream (the one with ``enable`` and ``lateness_us``)
    plots: tuple[Plot, ...]

    @property
    def streams(self) -> tuple[str, ...]:
        """The streams the plots draw, the pulse first."""
        return tuple(dict.fromkeys([self.pulse, *(p.stream for p in self.plots)]))

    def columns(self) -> dict[str, tuple[str, ...]]:
        """stream -> the fields its plots draw: ``seq``, ``t`` and theirs, in order."""
        cols: dict[str, list[str]] = {s: ["seq", "t"] for s in self.streams}
        for p in self.plots:
            for s in p.series:
                cols[p.stream] += [f for f in (s.x, s.y) if f not in cols[p.stream]]
        return {s: tuple(c) for s, c in cols.items()}

    def degrees(self) -> dict[str, frozenset[str]]:
        """stream -> the fields the web shows in degrees."""
        out: dict[str, set[str]] = {s: set() for s in self.streams}
        for p in self.plots:
            if p.degrees:
                out[p.stream] |= {f for s in p.series for f in (s.x, s.y) if f not in ("seq", "t")}
        return {s: frozenset(f) for s, f in out.items()}

    def to_dict(self) -> dict:
        """Plain JSON (the config message's ``view``)."""
        return {
            "pulse": self.pulse,
            "plots": [
                {
                    "title": p.title,
                    "stream": p.stream,
                    "unit": p.unit,
                    "x_label": p.x_label,
                    "degrees": p.degrees,
                    "equal_axes": p.equal_axes,
                    "series": [{"x": s.x, "y": s.y, "label": s.label} for s in p.series],
                }
                for p in self.plots
            ],
        }

    @classmethod
    def from_dict(cls, d) -> View:
        """The view ``to_dict`` wrote; ``MalformedView`` for anything else."""
        try:
            plots = tuple(
                Plot(
                    _text(p["title"]),
                    _text(p["stream"]),
                    _text(p["unit"]),
                    tuple(Series(_text(s["y"]), _text(s["label"]), _text(s.get("x", "t"))) for s in p["series"]),
                    _text(p.get("x_label", "t (s)")),
                    _flag(p.get("degrees", False)),
                    _flag(p.get("equal_axes", False)),
                )
                for p in d["plots"]
            )
            view = cls(_text(d["pulse"]), plots)
        except (KeyError, TypeError, AttributeError) as exc:
            raise MalformedView(f"not a view: {type(exc).__name__} {exc}") from None
        if not all(p.series for p in plots):
            raise MalformedView("a plot without series")
        return view


def _text(v) -> str:
    if not isinstance(v, str):
        raise TypeError(f"expected a string, got {v!r:.40}")
    return v


def _flag(v) -> bool:
    if not isinstance(v, bool):
        raise TypeError(f"expected a boolean, got {v!r:.40}")
    return v
