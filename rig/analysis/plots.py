"""PNG figures of runs (matplotlib, Agg backend): one place for every plot the rig makes."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rig.analysis.marks import Marks  # noqa: E402

#: how the marks look: the faults' lines and labels, the shaded intervals
FAULT_COLOR = "tab:red"
SPANS = (("disturbance", "tab:orange"), ("safe_state", "tab:red"))
SPAN_ALPHA = 0.12
LOG_PAD_DECADES = 0.05  #: a log axis reaches this far beyond the data's nonzero range


def save(fig, path: Path, dpi: int = 110, tight: bool = True) -> Path:
    """Write a figure as PNG and close it: every figure the rig writes goes through here."""
    if tight:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _decimate(data: dict, max_points: int = 4000) -> dict:
    n = len(data["t"])
    step = max(1, n // max_points)
    return {k: v[::step] for k, v in data.items()}


def mark_events(ax, marks: Marks | None) -> None:
    """Mark a time axis with a run's ``marks`` (``rig.analysis.marks``): a vertical line
    and a label (reason, t) per fault, the disturbance's and the safe state's intervals
    shaded (in the legend once each). Call it before ``ax.legend()``."""
    if marks is None:
        return
    for (name, color), spans in zip(SPANS, (marks.disturbance, marks.safe_state)):
        for i, (a, b) in enumerate(spans):
            label = name.replace("_", " ") if i == 0 else "_nolegend_"
            ax.axvspan(a, b, color=color, alpha=SPAN_ALPHA, lw=0, gid=name, label=label)
    for f in marks.faults:
        ax.axvline(f.t, color=FAULT_COLOR, lw=1.0, gid="fault")
        ax.text(
            f.t,
            0.97,
            f"{f.reason} at {f.t:.4g} s ",
            transform=ax.get_xaxis_transform(),
            rotation=90,
            ha="right",
            va="top",
            fontsize=7,
            color=FAULT_COLOR,
            gid="fault",
        )


def mark_path(ax, marks: Marks | None, t: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """Mark an x-y path where the robot was when each fault latched (its position at the
    fault's t, interpolated over the samples ``t``): a cross and a label."""
    if marks is None:
        return
    for f in marks.faults:
        xf, yf = float(np.interp(f.t, t, x)), float(np.interp(f.t, t, y))
        ax.plot([xf], [yf], "x", color=FAULT_COLOR, ms=9, mew=2, gid="fault")
        ax.annotate(
            f"{f.reason} at {f.t:.4g} s",
            (xf, yf),
            xytext=(5, 5),
            textcoords="offset points",
            fontsize=7,
            color=FAULT_COLOR,
            gid="fault",
        )


def titled(title: str, marks: Marks | None) -> str:
    """A plot's title, saying when the run faulted (its first fault, and how many)."""
    if marks is None or not marks.faults:
        return title
    f, more = marks.faults[0], len(marks.faults) - 1
    return f"{title}\nFAULTED: {f.reason} at t = {f.t:.4g} s" + (f" (+{more} more)" if more else "")


def _line(ax, t, y, label: str, missing: str, **kw) -> None:
    """Plot ``y`` over ``t``; a series with no finite value is said in the legend
    (``missing``), not drawn."""
    if np.isfinite(y).any():
        ax.plot(t, y, label=label, **kw)
    else:
        ax.plot([], [], label=missing, **kw)


def run_figures(result, marks: Marks | None = None, applied: str = "applied (motor)", truth: bool = True) -> dict:
    """The figures of ``plot_run`` by file name (unsaved): path against reference, x/y
    errors, torques (commanded, and ``applied``: what the data's ``tau_r``/``tau_l``
    are), inertia and disturbance estimates; every time axis marked with ``marks``, the
    path where each fault latched. ``truth``: the data's x, y are the emulator's truth
    (else the estimate, drawn once and the truth said missing: a real robot's recording)."""
    d = _decimate(result.data)
    t = d["t"]
    label = f"{result.controller} ({result.profile}{', disturbed' if result.disturbance else ''})"
    figs = {}

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(d["x_ref"], d["y_ref"], "k--", lw=1.2, label="reference")
    if truth:
        ax.plot(d["x"], d["y"], lw=1.0, label="actual (emulator truth)")
    else:
        ax.plot([], [], lw=1.0, label="truth: not in the recording")
    ax.plot(d["x_est"], d["y_est"], lw=0.8, alpha=0.7, label="odometry estimate")
    mark_path(ax, marks, result.data["t"], result.data["x"], result.data["y"])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.set_title(titled(f"Path: {label}", marks))
    ax.legend(fontsize=8)
    figs["path"] = fig

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, k in zip(axes, ("x", "y")):
        ax.plot(t, (d[f"{k}_ref"] - d[k]) * 1e3, lw=0.8)
        mark_events(ax, marks)
        ax.set_ylabel(f"{k} error [mm]")
        ax.grid(True, alpha=0.3)
    actual = "actual" if truth else "estimate"
    axes[0].set_title(titled(f"Tracking error (reference - {actual}): {label}", marks))
    axes[1].set_xlabel("t [s]")
    figs["errors"] = fig

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, w, name in zip(axes, ("r", "l"), ("right", "left")):
        ax.plot(t, d[f"tau_cmd_{w}"], lw=0.9, label="commanded")
        _line(ax, t, d[f"tau_{w}"], applied, "applied: not in the recording", lw=0.9, ls="--", alpha=0.9)
        mark_events(ax, marks)
        ax.set_ylabel(f"{name} torque [N m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(titled(f"Wheel torques: {label}", marks))
    axes[1].set_xlabel("t [s]")
    figs["torques"] = fig

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, d["in_r"], lw=1, label="IN_R")
    ax.plot(t, d["in_l"], lw=1, label="IN_L")
    mark_events(ax, marks)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("inertia [kg m^2]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(titled(f"Inertia estimates: {label}", marks))
    figs["inertia"] = fig

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, w, name in zip(axes, ("r", "l"), ("right", "left")):
        ax.plot(t, d[f"td_est_{w}"], lw=0.8, label="AFC estimate tau_d*")
        _line(
            ax,
            t,
            -d[f"td_{w}"],
            "-(applied disturbance)",
            "applied disturbance: not in the recording",
            color="k",
            ls="--",
            lw=0.8,
        )
        mark_events(ax, marks)
        ax.set_ylabel(f"{name} [N m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(titled(f"Estimated disturbance torque: {label}", marks))
    axes[1].set_xlabel("t [s]")
    figs["disturbance"] = fig
    return figs


def plot_run(
    result,
    out: Path,
    prefix: str = "",
    marks: Marks | None = None,
    applied: str = "applied (motor)",
    truth: bool = True,
) -> list[Path]:
    """``run_figures`` written as PNGs in ``out`` (``{prefix}path.png``, ...)."""
    out.mkdir(parents=True, exist_ok=True)
    figs = run_figures(result, marks, applied, truth)
    return [save(fig, out / f"{prefix}{name}.png") for name, fig in figs.items()]


def plot_comparison(results: list, out: Path, name: str, title: str) -> list[Path]:
    """``comparison_figure`` written as ``{name}.png`` in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    return [save(comparison_figure(results, title), out / f"{name}.png")]


def comparison_figure(results: list, title: str):
    """Paths and error magnitudes of several controllers on one case; the errors on a
    log axis from where they are not zero (a run starting on its reference has none at
    t = 0), its limits from their nonzero range."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    ref = _decimate(results[0].data)
    nonzero = []  #: each run's nonzero errors: a log axis starts where the error does
    axes[0].plot(ref["x_ref"], ref["y_ref"], "k--", lw=1.5, label="reference")
    for r in results:
        d = _decimate(r.data)
        err = np.hypot(d["x_ref"] - d["x"], d["y_ref"] - d["y"]) * 1e3
        axes[0].plot(d["x"], d["y"], lw=0.9, label=r.controller)
        axes[1].semilogy(d["t"], np.where(err > 0, err, np.nan), lw=0.8, label=r.controller)
        nonzero.append(err[err > 0])
    lim = np.array([ref["x_ref"].min(), ref["x_ref"].max(), ref["y_ref"].min(), ref["y_ref"].max()])
    pad = 0.2 * max(lim[1] - lim[0], lim[3] - lim[2], 1.0)
    axes[0].set_xlim(lim[0] - pad, lim[1] + pad)
    axes[0].set_ylim(lim[2] - pad, lim[3] + pad)
    axes[0].set_aspect("equal")
    axes[0].grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].set_title("paths (view on the reference)")
    axes[1].set_ylim(*log_limits(np.concatenate(nonzero)))
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("|position error| [mm]")
    axes[1].grid(True, alpha=0.3)
    axes[1].legend(fontsize=7)
    axes[1].set_title("position error")
    fig.suptitle(title)
    return fig


def log_limits(positive: np.ndarray, pad_decades: float = LOG_PAD_DECADES) -> tuple[float, float]:
    """A log axis's limits from the data's nonzero range (``positive``: its finite values
    above zero), ``pad_decades`` beyond each end; (1e-3, 1) when there are none."""
    v = positive[np.isfinite(positive) & (positive > 0)]
    if not len(v):
        return 1e-3, 1.0
    return float(v.min()) * 10**-pad_decades, float(v.max()) * 10**pad_decades
