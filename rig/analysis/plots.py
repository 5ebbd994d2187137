"""PNG figures of runs (matplotlib, Agg backend): one place for every plot the rig makes."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _decimate(data: dict, max_points: int = 4000) -> dict:
    n = len(data["t"])
    step = max(1, n // max_points)
    return {k: v[::step] for k, v in data.items()}


def plot_run(result, out: Path, prefix: str = "") -> list[Path]:
    """Path against reference, x/y errors, torques, inertia and disturbance estimates."""
    out.mkdir(parents=True, exist_ok=True)
    d = _decimate(result.data)
    t = d["t"]
    label = f"{result.controller} ({result.profile}{', disturbed' if result.disturbance else ''})"
    paths = []

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(d["x_ref"], d["y_ref"], "k--", lw=1.2, label="reference")
    ax.plot(d["x"], d["y"], lw=1.0, label="actual (emulator truth)")
    ax.plot(d["x_est"], d["y_est"], lw=0.8, alpha=0.7, label="odometry estimate")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"Path: {label}")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / f"{prefix}path.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, k in zip(axes, ("x", "y")):
        ax.plot(t, (d[f"{k}_ref"] - d[k]) * 1e3, lw=0.8)
        ax.set_ylabel(f"{k} error [mm]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"Tracking error (reference - actual): {label}")
    axes[1].set_xlabel("t [s]")
    paths.append(_save(fig, out / f"{prefix}errors.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, w, name in zip(axes, ("r", "l"), ("right", "left")):
        ax.plot(t, d[f"tau_cmd_{w}"], lw=0.8, label="commanded")
        ax.plot(t, d[f"tau_{w}"], lw=0.8, alpha=0.8, label="applied (motor)")
        ax.set_ylabel(f"{name} torque [N m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"Wheel torques: {label}")
    axes[1].set_xlabel("t [s]")
    paths.append(_save(fig, out / f"{prefix}torques.png"))

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, d["in_r"], lw=1, label="IN_R")
    ax.plot(t, d["in_l"], lw=1, label="IN_L")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("inertia [kg m^2]")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(f"Inertia estimates: {label}")
    paths.append(_save(fig, out / f"{prefix}inertia.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, w, name in zip(axes, ("r", "l"), ("right", "left")):
        ax.plot(t, d[f"td_est_{w}"], lw=0.8, label="AFC estimate tau_d*")
        ax.plot(t, -d[f"td_{w}"], "k--", lw=0.8, label="-(applied disturbance)")
        ax.set_ylabel(f"{name} [N m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title(f"Estimated disturbance torque: {label}")
    axes[1].set_xlabel("t [s]")
    paths.append(_save(fig, out / f"{prefix}disturbance.png"))
    return paths


def plot_comparison(results: list, out: Path, name: str, title: str) -> list[Path]:
    """Paths and error magnitudes of several controllers on one case."""
    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    ref = _decimate(results[0].data)
    axes[0].plot(ref["x_ref"], ref["y_ref"], "k--", lw=1.5, label="reference")
    for r in results:
        d = _decimate(r.data)
        err = np.hypot(d["x_ref"] - d["x"], d["y_ref"] - d["y"]) * 1e3
        axes[0].plot(d["x"], d["y"], lw=0.9, label=r.controller)
        axes[1].semilogy(d["t"], np.maximum(err, 1e-12), lw=0.8, label=r.controller)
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
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("|position error| [mm]")
    axes[1].grid(True, alpha=0.3)
    axes[1].legend(fontsize=7)
    axes[1].set_title("position error")
    fig.suptitle(title)
    return [_save(fig, out / f"{name}.png")]
