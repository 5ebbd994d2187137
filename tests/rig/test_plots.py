"""rig.analysis.plots and the reproductions' figures, read from the figure objects (not the
pixels): a line and a label per fault at its t on every time axis, the shaded intervals
where the marks say, the path's crosses where the robot was (the closed-form path at the
fault's t), commanded and applied torques both drawn, a log error axis from the nonzero
errors' range."""

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Rectangle

from rig.analysis.marks import Fault, Marks
from rig.analysis.plots import comparison_figure, run_figures
from rig.reproduce import manipulator, pendulum
from rig.robots.wmr.record import CHANNELS, RunResult

T = np.arange(4001) * 1e-3  #: 4 s at 1 kHz (below plot_run's decimation)
LAG = 0.05  #: the made-up robot's lag behind its reference, s
MARKS = Marks(
    faults=(Fault(1.0, "stale"), Fault(2.5, "deadline")),
    disturbance=((0.5, 1.5),),
    safe_state=((1.0, 2.0), (2.5, 4.0)),
)


def _result(applied: bool = True) -> RunResult:
    """A circle of radius 1 (x = sin t, y = 1 - cos t), the robot LAG s behind; without
    the applied torques and disturbance (NaN) where ``applied`` is false."""
    d = {c: np.zeros_like(T) for c in CHANNELS}
    d["t"] = T
    d["x_ref"], d["y_ref"] = np.sin(T), 1 - np.cos(T)
    d["x"], d["y"] = np.sin(T - LAG), 1 - np.cos(T - LAG)
    d["x_est"], d["y_est"] = d["x"], d["y"]
    for w in ("r", "l"):
        d[f"tau_cmd_{w}"] = np.sin(2 * T)
        d[f"tau_{w}"] = 0.9 * np.sin(2 * T) if applied else np.full_like(T, np.nan)
        d[f"td_{w}"] = np.zeros_like(T) if applied else np.full_like(T, np.nan)  # as a recording has it
    return RunResult("made-up", "PD", "paper", True, d, {})


def _fault_lines(ax) -> list[float]:
    return [float(line.get_xdata()[0]) for line in ax.lines if line.get_gid() == "fault"]


def _fault_labels(ax) -> list[str]:
    return [t.get_text() for t in ax.texts if t.get_gid() == "fault"]


def _spans(ax, gid: str) -> list[tuple[float, float]]:
    out = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches if p.get_gid() == gid]
    assert all(isinstance(p, Rectangle) for p in ax.patches if p.get_gid() == gid)
    return out


def _assert_marked(ax, marks: Marks = MARKS) -> None:
    assert _fault_lines(ax) == [f.t for f in marks.faults]
    labels = _fault_labels(ax)
    assert len(labels) == len(marks.faults)
    for f, text in zip(marks.faults, labels):
        assert f.reason in text and f"{f.t:.4g} s" in text
    for gid, want in (("disturbance", marks.disturbance), ("safe_state", marks.safe_state)):
        got = _spans(ax, gid)
        assert len(got) == len(want) and np.allclose(got, want, rtol=0, atol=1e-12), (gid, got)
    legend = [t.get_text() for t in ax.get_legend().get_texts()] if ax.get_legend() else []
    if ax.get_legend():  # each shading named once
        assert legend.count("disturbance") == 1 and legend.count("safe state") == 1


def test_every_time_axis_of_a_run_is_marked_and_the_path_shows_where_it_faulted():
    figs = run_figures(_result(), MARKS)
    try:
        assert set(figs) == {"path", "errors", "torques", "inertia", "disturbance"}
        for name, fig in figs.items():
            if name == "path":
                continue
            for ax in fig.axes:
                _assert_marked(ax)
            assert "FAULTED: stale at t = 1 s (+1 more)" in fig.axes[0].get_title()
        (ax,) = figs["path"].axes
        crosses = [line for line in ax.lines if line.get_gid() == "fault"]
        assert len(crosses) == 2 and not ax.patches  # no time axis: no shading
        for f, cross in zip(MARKS.faults, crosses):
            # the closed-form path at the fault's time
            want = (np.sin(f.t - LAG), 1 - np.cos(f.t - LAG))
            assert (cross.get_xdata()[0], cross.get_ydata()[0]) == pytest.approx(want, abs=1e-6)
        assert [a.get_text() for a in ax.texts] == ["stale at 1 s", "deadline at 2.5 s"]
        assert "FAULTED" in ax.get_title()
    finally:
        plt.close("all")


def test_an_unfaulted_run_has_no_marks_and_its_title_says_nothing():
    figs = run_figures(_result(), Marks())
    try:
        for fig in figs.values():
            for ax in fig.axes:
                assert not _fault_lines(ax) and not ax.patches and not _fault_labels(ax)
                assert "FAULTED" not in ax.get_title()
    finally:
        plt.close("all")


def test_commanded_and_applied_torques_are_both_drawn_and_a_missing_one_is_said():
    figs = run_figures(_result(), None, applied="measured (Kt i)")
    try:
        for ax in figs["torques"].axes:
            cmd, app = (next(x for x in ax.lines if x.get_label() == name) for name in ("commanded", "measured (Kt i)"))
            assert np.array_equal(cmd.get_ydata(), np.sin(2 * T))
            assert np.array_equal(app.get_ydata(), 0.9 * np.sin(2 * T))
            assert app.get_linestyle() == "--" and cmd.get_linestyle() == "-"  # told apart where they overlap
    finally:
        plt.close("all")
    figs = run_figures(_result(applied=False), None)
    try:
        for ax in figs["torques"].axes:
            (missing,) = [x for x in ax.lines if x.get_label() == "applied: not in the recording"]
            assert len(missing.get_xdata()) == 0  # said, not drawn as a copy
            assert "applied: not in the recording" in [t.get_text() for t in ax.get_legend().get_texts()]
        for ax in figs["disturbance"].axes:  # the true disturbance is not in a recording either
            legend = [t.get_text() for t in ax.get_legend().get_texts()]
            assert "applied disturbance: not in the recording" in legend
    finally:
        plt.close("all")


def test_without_the_truth_the_path_draws_the_estimate_once_and_says_the_truth_is_missing():
    r = _result()
    r.data["x"], r.data["y"] = r.data["x_est"], r.data["y_est"]  # as rig report's data has it
    figs = run_figures(r, None, truth=False)
    try:
        (ax,) = figs["path"].axes
        drawn = [x for x in ax.lines if len(x.get_xdata())]
        assert [x.get_label() for x in drawn] == ["reference", "odometry estimate"]
        assert "truth: not in the recording" in [t.get_text() for t in ax.get_legend().get_texts()]
        assert "(reference - estimate)" in figs["errors"].axes[0].get_title()
    finally:
        plt.close("all")


def test_the_log_error_axis_starts_where_the_error_is_not_zero():
    a, b = _result(), _result()
    for r, gain in ((a, 1e-3), (b, 1e-2)):  # on the reference at t = 0: no error there
        r.data["x"] = r.data["x_ref"] + gain * T**2
        r.data["y"] = r.data["y_ref"].copy()
    fig = comparison_figure([a, b], "made-up")
    try:
        ax = fig.axes[1]
        assert ax.get_yscale() == "log"
        errors = np.concatenate([1e3 * gain * T[1:] ** 2 for gain in (1e-3, 1e-2)])  # mm, t > 0
        lo, hi = ax.get_ylim()
        assert errors.min() / 1.2 <= lo <= errors.min() and errors.max() <= hi <= 1.2 * errors.max()
        for line in ax.lines:  # the zero error at t = 0 is not drawn (once clamped to 1e-12)
            y = np.asarray(line.get_ydata(), dtype=float)
            assert np.isnan(y[0]) and np.all(y[1:] > 0)
    finally:
        plt.close("all")


def test_the_pendulum_and_arm_figures_are_marked_on_every_axis():
    t = T
    log = {k: np.sin(t) for k in ("v_d", "sigma_d", "v", "sigma", "theta3", "u1", "u2")}
    fig = pendulum.figure({"AFC": {"t": t, **log}}, MARKS)
    try:
        for ax in fig.axes:
            _assert_marked(ax)
        assert "FAULTED: stale" in fig.get_suptitle()
    finally:
        plt.close("all")
    arm = {k: np.sin(t) for k in ("yr", "q1", "q2", "y1", "y2", "u1", "u2", "est1", "est2")}
    fig = manipulator.figure({"T3": {"t": t, **arm}}, 0.0, MARKS)
    try:
        assert len(fig.axes) == 8
        for ax in fig.axes:
            _assert_marked(ax)
        assert "FAULTED: stale" in fig.get_suptitle()
    finally:
        plt.close("all")


def test_rig_run_marks_the_watchdogs_fault_on_its_figures(tmp_path, capsys, monkeypatch):
    """rig/scenarios/checks/stale.toml freezes the readings at 3 s: the watchdog latches
    ``stale`` once one is older than 3 periods (the check's own reading: 3.003 s); every
    time axis rig run draws has its line there and the safe state from there on."""
    import json
    from pathlib import Path

    import rig.analysis.plots as plots
    from rig.cli import main

    seen = []

    def save(fig, path, *a, **kw):  # kept to be read, not written (the PNGs: tests/rig/test_report.py)
        seen.append((path.name, fig))
        plt.close(fig)
        return path

    monkeypatch.setattr(plots, "save", save)
    stale = Path(__file__).resolve().parents[2] / "rig" / "scenarios" / "checks" / "stale.toml"
    assert main(["run", str(stale), "--duration", "3.2", "--out", str(tmp_path), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    ((fault,),) = [out["faults"]]
    assert fault["reason"] == "stale" and fault["t"] == pytest.approx(3.003, abs=1e-9)
    ((a, b),) = out["intervals"]["safe_state"]
    assert a == fault["t"] and b == pytest.approx(3.2 - 1e-3, abs=1e-9)  # the last period's t
    assert len(seen) == 5
    for name, fig in seen:
        for ax in fig.axes:
            if name == "path.png":
                assert [x.get_gid() for x in ax.lines].count("fault") == 1
                continue
            assert _fault_lines(ax) == [fault["t"]] and _fault_labels(ax) == [f"stale at {fault['t']:.4g} s "]
            assert _spans(ax, "safe_state") == [(a, pytest.approx(b))]
