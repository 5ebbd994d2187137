"""``rig reproduce manipulator``: paper 002's Table 1 on the rig's emulated arm
(``drivers.sim.arm.plant``, the paper profile: ideal torque, the model integrated with
ODE3 at the control rate), and the rig's PD-AFC-LS beside the fuzzy controllers.

Every controller tracks y_r = sin t on both joints from rest for ``seconds`` (20 by
default; the paper does not say how long) at 1 kHz, under the sinusoidal disturbance,
with noise of each of Table 1's variances (0, 0.05, 0.20 rad^2) added to the measured
joint angles. Reported per controller and variance: the RMSE of each joint's tracking
(truth against reference, over the whole run: the paper does not say over what it takes
its RMSE) and their mean beside Table 1's; the control signals' total variation per
second (the chattering the paper says is absent); the largest torque; where the run
left the arm (a run whose angles pass 100 rad, or whose signals stop being finite, is
stopped and marked diverged). Plots like Figs. 4-15: outputs, errors, control signals
and (for the fuzzy controllers' observers) estimation errors. The controllers:
T1/T2/T3 (``controller.arm.adaptive``: the same controller on type-1, interval type-2
and type-3 memberships, the rig's laws), T1-s6/T2-s6/T3-s6 (the same with section 6's
laws as printed) and PD-AFC-LS, PD-AFC-LS-QC (``controller.arm.afc``).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from controller.arm.adaptive import AdaptiveFuzzyConfig
from controller.arm.runtime import ArmSine, Scheme
from drivers.interface import Command
from drivers.sim.arm.plant import ArmEmulatorConfig, VirtualArm
from rig.reproduce import finish

#: T1/T2/T3 with the rig's laws (dead zone, boundary layer, learning rates that learn);
#: T1-s6/T2-s6/T3-s6 with section 6's as printed (AdaptiveFuzzyConfig.section_6)
CONTROLLERS = ("T1", "T2", "T3", "T1-s6", "T2-s6", "T3-s6", "PD-AFC-LS", "PD-AFC-LS-QC")
SECTION_6 = "-s6"
NOISE_VARIANCES = (0.0, 0.05, 0.20)
#: Table 1, RMSE for noise variance 0 / 0.05 / 0.20
PAPER_TABLE_1 = {"T1": (0.8134, 1.0214, 2.8745), "T2": (0.7512, 0.9541, 1.8410), "T3": (0.7412, 0.8417, 0.9214)}
DIVERGED_RAD = 100.0
#: the claim "type-3 beats type-1 and type-2" holds when its RMSE is this much below the
#: better of the two (Table 1's is 50 % below type-2's at variance 0.20)
CLAIM_MARGIN = 0.2
COLUMNS = ("t", "yr", "q1", "q2", "y1", "y2", "u1", "u2", "est1", "est2")
NAN2 = (math.nan, math.nan)


def scheme(name: str, rate_hz: float, rad_per_count: float, torque_constant: float):
    """The controller a reproduction's name stands for (``CONTROLLERS``)."""

    if name.endswith(SECTION_6):
        return Scheme(name[: -len(SECTION_6)], rate_hz, rad_per_count, torque_constant, AdaptiveFuzzyConfig.section_6())
    return Scheme(name, rate_hz, rad_per_count, torque_constant)


def simulate(
    name: str,
    noise_variance: float,
    *,
    seconds: float = 20.0,
    rate_hz: float = 1000.0,
    seed: int = 1,
    norms_every_s: float = 1.0,
) -> dict:
    """One controller, one noise variance: the run's log (``COLUMNS``), the learned
    parameters' norms every ``norms_every_s`` (the fuzzy controllers'), and its end."""

    arm = VirtualArm(ArmEmulatorConfig(noise_variance=noise_variance, seed=seed))
    dt, rpc = 1.0 / rate_hz, arm.rad_per_count
    ctl = scheme(name, rate_hz, rpc, arm.config.motor.wheel_torque_constant)
    reference = ArmSine()  # y_r = sin t on both joints, as the runtime's
    n = int(round(seconds * rate_hz))
    every = max(1, int(round(norms_every_s * rate_hz)))
    rows = np.full((n, len(COLUMNS)), np.nan)
    norms = []
    diverged = None
    for k in range(n):
        t = k * dt
        m = arm.read()
        ref = reference.sample(t)
        u = ctl.step(m.encoder_counts, m.current, m.t, ref.joints())
        est = ctl.estimate() if ctl.fuzzy is not None else NAN2
        rows[k] = (
            t,
            ref.q1,
            arm.q[0],
            arm.q[1],
            m.encoder_counts[0] * rpc,
            m.encoder_counts[1] * rpc,
            u[0],
            u[1],
            est[0],
            est[1],
        )
        if ctl.fuzzy is not None and k % every == 0:
            norms.append({"t": t, **ctl.norms()})
        if not (math.isfinite(u[0]) and math.isfinite(u[1])) or np.abs(arm.q).max() > DIVERGED_RAD:
            diverged = t
            break
        arm.write(Command(u))
        arm.advance(dt)
    rows = rows[: k + 1]
    return {
        "log": {c: rows[:, i] for i, c in enumerate(COLUMNS)},
        "diverged_at_s": diverged,
        "seconds": seconds,
        "norms": norms,
    }


def measures(run: dict) -> dict:
    log = run["log"]
    e = np.stack((log["yr"] - log["q1"], log["yr"] - log["q2"]))
    u = np.stack((log["u1"], log["u2"]))
    rmse = np.sqrt(np.nanmean(e * e, axis=1))
    span = max(log["t"][-1] - log["t"][0], 1e-9)
    est = np.stack((log["est1"] - log["q1"], log["est2"] - log["q2"]))
    return {
        "rmse_rad": rmse.tolist(),
        "rmse_mean_rad": float(rmse.mean()),
        "chattering_tv_per_s": (np.nansum(np.abs(np.diff(u, axis=1)), axis=1) / span).tolist(),
        "max_torque_nm": np.nanmax(np.abs(u), axis=1).tolist(),
        "observer_rmse_rad": None if np.isnan(est).all() else np.sqrt(np.nanmean(est * est, axis=1)).tolist(),
        "diverged_at_s": run["diverged_at_s"],
    }


def _one(job) -> tuple:
    name, var, seconds = job
    run = simulate(name, var, seconds=seconds)
    return name, var, measures(run), run["log"]


def plot(logs: dict, var: float, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 2, figsize=(12, 11), sharex=True)
    for j in range(2):
        first = next(iter(logs.values()))
        ax[0, j].plot(first["t"], first["yr"], "k:", label="y_r = sin t")
        for name, log in logs.items():
            q = log[f"q{j + 1}"]
            ax[0, j].plot(log["t"], q, label=name)
            ax[1, j].plot(log["t"], log["yr"] - q, label=name)
            ax[2, j].plot(log["t"], log[f"u{j + 1}"], label=name, lw=0.7)
            if not np.isnan(log[f"est{j + 1}"]).all():
                ax[3, j].plot(log["t"], log[f"est{j + 1}"] - q, label=name)
        for a, label in zip(ax[:, j], (f"q{j + 1} (rad)", "error (rad)", f"u{j + 1} (N m)", "observer error (rad)")):
            a.set_ylabel(label)
            a.grid(True, alpha=0.3)
            a.legend(fontsize=7)
        ax[2, j].set_ylim(*np.clip(ax[2, j].get_ylim(), -200, 200))
        ax[3, j].set_xlabel("t (s)")
    fig.suptitle(f"2-DOF arm, y_r = sin t, measurement noise variance {var:g} rad^2 (cf. paper 002 Figs. 4-15)")
    path = out / f"arm-noise-{var:g}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def reproduce(
    out: Path, seconds: float = 20.0, controllers=CONTROLLERS, variances=NOISE_VARIANCES, workers: int = 2
) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(c, v, seconds) for v in variances for c in controllers]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        done = list(pool.map(_one, jobs))
    res = {
        "seconds": seconds,
        "rate_hz": 1000.0,
        "profile": "paper",
        "paper_table_1": PAPER_TABLE_1,
        "controllers": {c: {} for c in controllers},
        "figures": [],
    }
    for name, var, m, _ in done:
        res["controllers"][name][f"{var:g}"] = m
    for var in variances:
        res["figures"].append(str(plot({n: log for n, v, _, log in done if v == var}, var, out)))
    return res


def markdown(res: dict) -> str:
    vs = sorted({v for c in res["controllers"].values() for v in c}, key=float)
    lines = [
        f"## Paper 002, Table 1: RMSE (rad, mean of the two joints; {res['seconds']:g} s of y_r = sin t)",
        "",
        "| controller | " + " | ".join(f"var {v}: rig (paper)" for v in vs) + " |",
        "|---|" + "---|" * len(vs),
    ]
    for name, by_var in res["controllers"].items():
        paper = PAPER_TABLE_1.get(name.removesuffix(SECTION_6))
        cells = []
        for i, v in enumerate(vs):
            m = by_var[v]
            cell = f"{m['rmse_mean_rad']:.4g}" + (
                f" (diverged at {m['diverged_at_s']:.2f} s)" if m["diverged_at_s"] is not None else ""
            )
            cells.append(cell + (f" ({paper[i]})" if paper and i < len(paper) else ""))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Chattering: total variation of the control signals per second (N m/s, joint 1 / joint 2)",
        "",
        "| controller | " + " | ".join(f"var {v}" for v in vs) + " |",
        "|---|" + "---|" * len(vs),
    ]
    for name, by_var in res["controllers"].items():
        lines.append(
            f"| {name} | " + " | ".join("{:.3g} / {:.3g}".format(*by_var[v]["chattering_tv_per_s"]) for v in vs) + " |"
        )
    for suffix, laws in (("", "the rig's laws"), (SECTION_6, "section 6's laws as printed")):
        got = {k: res["controllers"].get(f"{k}{suffix}", {}).get("0.2") for k in ("T1", "T2", "T3")}
        if all(got.values()):
            t3, best = got["T3"]["rmse_mean_rad"], min(got["T1"]["rmse_mean_rad"], got["T2"]["rmse_mean_rad"])
            margin = 1.0 - t3 / best
            verdict = (
                "does not hold"
                if margin <= 0
                else f"holds by {100 * margin:.1f} % only (the paper's margin is a factor 2 over type-2)"
                if margin < CLAIM_MARGIN
                else "holds"
            )
            lines += [
                "",
                f"The paper's claim that type-3 beats type-2 and type-1 at noise variance 0.20, with "
                f"{laws}: {verdict} (T3 {t3:.4g} against T1 {got['T1']['rmse_mean_rad']:.4g}, "
                f"T2 {got['T2']['rmse_mean_rad']:.4g}).",
            ]
    return "\n".join(lines)


def main(args) -> int:
    out = Path(args.out or "out/reproduce-manipulator")
    t0 = time.perf_counter()
    res = reproduce(out, seconds=getattr(args, "seconds", None) or 20.0)
    res["wall_s"] = time.perf_counter() - t0
    return finish(out, res, markdown(res), args.json)
