"""The progress reporter (``rig.progress``) in its plain-line mode, on a clock of the
test's own: the count, each item's time and the ETA (the mean pace so far times the
items left, computed here from the clock's readings), the last line's total, the
continuous mode's tenths, and -q's silence (the logging level ``rig.cli`` sets)."""

import io
import logging

import pytest

from rig.cli import build_parser, log_level
from rig.progress import Progress, duration_text


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def plain(total, what="wmr", **kw):
    clock, out = Clock(), io.StringIO()
    return Progress(total, what, stream=out, tty=False, quiet=False, clock=clock, **kw), clock, out


def test_each_item_is_a_line_with_its_count_its_time_and_the_eta():
    p, clock, out = plain(12)
    clock.t += 4.0
    p.done("circle PD-AFC-LS-QC", 4.1)
    clock.t += 6.0  # two items in 10 s: 5 s each, 10 left
    p.done("circle PD", 5.9)
    lines = out.getvalue().splitlines()
    assert lines[0] == f"1/12 wmr: circle PD-AFC-LS-QC done in 4.1 s, ETA {duration_text(4.0 * 11)}"
    assert lines[1] == f"2/12 wmr: circle PD done in 5.9 s, ETA {duration_text(10.0 / 2 * 10)}"
    assert lines[1].endswith("ETA 50 s") and p.eta_s() == pytest.approx(50.0)


def test_the_last_item_says_the_whole_jobs_time_and_no_eta():
    p, clock, out = plain(2, "bench")
    for _ in range(2):
        clock.t += 61.0
        p.done("step")
    last = out.getvalue().splitlines()[-1]
    assert last == "2/2 bench: step done, all 2 in 2 min 02 s"


def test_no_eta_before_the_first_item():
    p, _, _ = plain(3)
    assert p.eta_s() is None


def test_durations_read_as_people_write_them():
    assert [duration_text(s) for s in (4.06, 30.4, 125.0, 3720.0, -1.0)] == [
        "4.1 s",
        "30 s",
        "2 min 05 s",
        "1 h 02 min",
        "0.0 s",
    ]


def test_a_continuous_quantity_prints_a_line_each_tenth():
    p, clock, out = plain(10.0, "calibrate tilt: capture", unit="s")
    for k in range(1, 41):  # a quarter of a second at a time, on the clock
        clock.t += 0.25
        p.advance_to(k * 0.25)
    lines = out.getvalue().splitlines()
    assert len(lines) == 10
    assert lines[0] == f"1.0/10 s calibrate tilt: capture, ETA {duration_text(9.0)}"
    assert lines[-1] == "10.0/10 s calibrate tilt: capture"
    p.advance_to(5.0)  # never backwards
    assert p.count == 10.0 and len(out.getvalue().splitlines()) == 10


@pytest.mark.parametrize("argv, shown", [([], True), (["-q"], False), (["--log-level", "error"], False)])
def test_q_silences_it_through_the_logging_level(argv, shown):
    args = build_parser().parse_args(["reproduce", "wmr", *argv])
    root = logging.getLogger()
    before = root.level
    try:
        root.setLevel(log_level(args))  # as rig.cli.main does
        out = io.StringIO()
        p = Progress(2, "wmr", stream=out, tty=False)
        p.done("one")
        assert bool(out.getvalue()) is shown
        assert p.count == 1  # counted all the same
    finally:
        root.setLevel(before)


def test_on_a_terminal_it_is_tqdms_bar_with_the_count():
    out = io.StringIO()
    with Progress(4, "wmr", stream=out, tty=True, quiet=False) as p:
        p.done("circle PD", 1.0)
        assert p.bar is not None and p.bar.n == 1 and p.bar.total == 4
    text = out.getvalue()
    assert "circle PD done in 1.0 s" in text and "1/4" in text


def test_an_item_is_done_only_when_its_block_ends_without_an_exception():
    p, clock, out = plain(3, "bench")
    with p.item("controller step"):
        clock.t += 2.5
    with pytest.raises(KeyboardInterrupt), p.item("inference"):
        clock.t += 1.0
        raise KeyboardInterrupt
    assert p.count == 1
    assert out.getvalue().splitlines() == [f"1/3 bench: controller step done in 2.5 s, ETA {duration_text(2.5 * 2)}"]
