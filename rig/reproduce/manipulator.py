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
left the arm (a run whose joint-space error passes 100 rad, or whose commands stop being
finite, is stopped and marked diverged). Plots like Figs. 4-15: outputs, errors, control
signals and (for the fuzzy controllers' observers) estimation errors.

Each run is ``rig control``'s for the arm (``rig.robots.arm.robot.ARM``'s ``prepare`` on a
scenario built in code, ``scenario``): the runtime's loop in lockstep, its watchdog, the
hardware interface's limits (the paper profile's: none, by default), the kind's tracking
monitor (its bound the 100 rad above), ``RuntimeArmController`` (whose observer starts
from the first reading); the log is gathered by a sink (``ArmLog``). The controllers:
T1/T2/T3 (``controller.arm.adaptive``: the same controller on type-1, interval type-2
and type-3 memberships, the rig's laws), T1-s6/T2-s6/T3-s6 (the same with section 6's
laws as printed) and PD-AFC-LS, PD-AFC-LS-QC (``controller.arm.afc``).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from controller.arm.adaptive import AdaptiveFuzzyConfig
from controller.arm.afc import ArmAfcConfig
from rig.jobs import Stopped, WorkerPool
from rig.progress import Progress
from rig.reproduce import finish, keep_finished, loop_record, loop_summary, run_loop
from rig.robots.arm.robot import ARM, ArmRun, DisturbanceSection
from rig.robots.kind import KindScenario
from rig.runtime.clock import RealtimeSettings
from rig.runtime.safety import SafetyConfig

#: T1/T2/T3 with the rig's laws (dead zone, boundary layer, learning rates that learn);
#: T1-s6/T2-s6/T3-s6 with section 6's as printed (AdaptiveFuzzyConfig.section_6)
CONTROLLERS = ("T1", "T2", "T3", "T1-s6", "T2-s6", "T3-s6", "PD-AFC-LS", "PD-AFC-LS-QC")
SECTION_6 = "-s6"
NOISE_VARIANCES = (0.0, 0.05, 0.20)
#: Table 1, RMSE for noise variance 0 / 0.05 / 0.20
PAPER_TABLE_1 = {"T1": (0.8134, 1.0214, 2.8745), "T2": (0.7512, 0.9541, 1.8410), "T3": (0.7412, 0.8417, 0.9214)}
#: the run diverged once |(e1, e2)| passes this (the kind's tracking monitor's bound)
DIVERGED_RAD = 100.0
#: the claim "type-3 beats type-1 and type-2" holds when its RMSE is this much below the
#: better of the two (Table 1's is 50 % below type-2's at variance 0.20)
CLAIM_MARGIN = 0.2
COLUMNS = ("t", "yr", "q1", "q2", "y1", "y2", "u1", "u2", "est1", "est2")
NAN2 = (math.nan, math.nan)


class ArmLog:
    """A loop sink: every period's row of ``COLUMNS`` from its ``Sample`` (the reference,
    the emulator's truth, the measured angles, the torques as written, the fuzzy
    controllers' observer), the learned parameters' norms every ``every`` periods, and
    the first period whose command was refused as not finite (the loop is then stopped:
    ``stop``, its ``ControlLoop.stop``)."""

    def __init__(self, every: int, stop) -> None:
        self.every, self.stop = every, stop
        self.rows: list = []
        self.norms: list = []
        self.non_finite_at: float | None = None

    def __call__(self, s) -> None:
        ctl = s.controller
        sc, d, rpc = ctl.scheme, ctl.diag, ctl.rad_per_count
        q1, q2 = s.truth.q1, s.truth.q2
        fuzzy = sc.fuzzy is not None
        est = d.estimate if fuzzy else NAN2
        u, counts = s.command.torque, s.reading.encoder_counts
        self.rows.append(
            (s.t, s.reference.joints()[0][0], q1, q2, counts[0] * rpc, counts[1] * rpc, u[0], u[1], est[0], est[1])
        )
        if fuzzy and s.k % self.every == 0:
            self.norms.append({"t": s.t, **sc.norms()})
        if self.non_finite_at is None and ctl.rejected:  # the guard zeroed a command that was not finite
            self.non_finite_at = s.t
            self.stop("a command not finite")

    def log(self) -> dict:
        table = np.asarray(self.rows, dtype=float).reshape(-1, len(COLUMNS))
        return {c: table[:, i] for i, c in enumerate(COLUMNS)}


def scenario(
    name: str,
    noise_variance: float,
    *,
    seconds: float,
    rate_hz: float,
    seed: int,
    safety: SafetyConfig,
    faults=(),
):
    """The arm scenario of one simulation, built in code: ``rig control``'s kind
    (``rig.robots.arm.robot.ARM``) in the paper profile, y_r = sin t under the default
    sinusoidal disturbance, Table 1's noise variance, the reproduction's seed; no current
    calibration (the paper profile's sensors are exact); the run diverged once the
    joint-space error passes ``DIVERGED_RAD`` (no bound on the rates)."""
    base = name.removesuffix(SECTION_6)
    run = ArmRun(
        rate_hz=rate_hz,
        duration_s=seconds,
        controller=base,
        profile="paper",
        noise_variance=noise_variance,
        calibration_s=0.0,
        max_joint_error_rad=DIVERGED_RAD,
        max_joint_rate_rad_s=sys.float_info.max,
        seed=seed,
    )
    fuzzy = AdaptiveFuzzyConfig.section_6() if name.endswith(SECTION_6) else AdaptiveFuzzyConfig()
    sections = {"fuzzy": fuzzy, "afc": ArmAfcConfig(), "disturbance": DisturbanceSection()}
    return KindScenario(
        ARM,
        f"reproduce-manipulator-{name}-{noise_variance:g}",
        "rig reproduce manipulator",
        run,
        safety,
        RealtimeSettings(),
        tuple(faults),
        sections,
    )


def simulate(
    name: str,
    noise_variance: float,
    *,
    seconds: float = 20.0,
    rate_hz: float = 1000.0,
    seed: int = 1,
    norms_every_s: float = 1.0,
    safety: SafetyConfig | None = None,
    faults=(),
) -> dict:
    """One controller, one noise variance, run by the runtime's loop in lockstep as ``rig
    control`` runs the arm (the watchdog and the limits of ``safety``, by default the
    paper profile's: no limit; the scenario's ``faults``): the run's log (``COLUMNS``),
    the learned parameters' norms every ``norms_every_s`` (the fuzzy controllers'), both
    gathered by a sink, where it diverged, and the loop's record (``loop``)."""
    if name not in CONTROLLERS:
        raise ValueError(f"controller {name!r}: expected one of {', '.join(CONTROLLERS)}")
    sc = scenario(
        name,
        noise_variance,
        seconds=seconds,
        rate_hz=rate_hz,
        seed=seed,
        safety=safety or SafetyConfig(),
        faults=faults,
    )
    hw, loop = sc.kind.prepare(sc, "lockstep")
    rec = ArmLog(max(1, int(round(norms_every_s * rate_hz))), loop.stop)
    loop.add_sink(rec)
    res = run_loop(hw, loop, f"rig reproduce manipulator: {name}, noise variance {noise_variance:g}")
    diverged = res.t_diverged if res.diverged else rec.non_finite_at
    return {
        "log": rec.log(),
        "diverged_at_s": diverged,
        "seconds": seconds,
        "norms": rec.norms,
        "loop": loop_record(res, diverged),
    }


def chattering_tv_per_s(t, u) -> list[float]:
    """The chattering of control signals: each row of ``u`` (one signal a row, sampled at
    the times ``t``) as its total variation per second, sum |u_{k+1} - u_k| over the
    span t_last - t_first (N m/s for torques; NaN steps left out)."""
    tt, uu = np.asarray(t, dtype=float), np.atleast_2d(np.asarray(u, dtype=float))
    span = max(tt[-1] - tt[0], 1e-9)
    return (np.nansum(np.abs(np.diff(uu, axis=1)), axis=1) / span).tolist()


def measures(run: dict) -> dict:
    log = run["log"]
    e = np.stack((log["yr"] - log["q1"], log["yr"] - log["q2"]))
    u = np.stack((log["u1"], log["u2"]))
    rmse = np.sqrt(np.nanmean(e * e, axis=1))
    est = np.stack((log["est1"] - log["q1"], log["est2"] - log["q2"]))
    return {
        "rmse_rad": rmse.tolist(),
        "rmse_mean_rad": float(rmse.mean()),
        "chattering_tv_per_s": chattering_tv_per_s(log["t"], u),
        "max_torque_nm": np.nanmax(np.abs(u), axis=1).tolist(),
        "observer_rmse_rad": None if np.isnan(est).all() else np.sqrt(np.nanmean(est * est, axis=1)).tolist(),
        "diverged_at_s": run["diverged_at_s"],
        "loop": run["loop"],
    }


def _one(job) -> tuple:
    name, var, seconds = job
    run = simulate(name, var, seconds=seconds)
    return name, var, measures(run), run["log"]


def plot(logs: dict, var: float, out: Path, marks=None) -> Path:
    """``figure`` written as ``arm-noise-{var}.png`` in ``out``."""
    from rig.analysis.plots import save

    return save(figure(logs, var, marks), out / f"arm-noise-{var:g}.png", dpi=100, tight=False)


def figure(logs: dict, var: float, marks=None):
    """Each joint's angle, error, torque and observer error for each run in ``logs``
    (cf. paper 002 Figs. 4-15); every axis marked with ``marks`` (a run's faults and
    intervals, ``rig.analysis.marks``: ``rig report``'s one run)."""
    from rig.analysis.plots import mark_events, plt, titled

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
            mark_events(a, marks)
            a.set_ylabel(label)
            a.grid(True, alpha=0.3)
            a.legend(fontsize=7)
        ax[2, j].set_ylim(*np.clip(ax[2, j].get_ylim(), -200, 200))
        ax[3, j].set_xlabel("t (s)")
    title = f"2-DOF arm, y_r = sin t, measurement noise variance {var:g} rad^2 (cf. paper 002 Figs. 4-15)"
    fig.suptitle(titled(title, marks))
    return fig


def reproduce(
    out: Path, seconds: float = 20.0, controllers=CONTROLLERS, variances=NOISE_VARIANCES, workers: int = 2
) -> dict:
    """Every controller at every variance on ``workers`` processes (``rig.jobs.WorkerPool``),
    the progress on stderr. Stopped by a signal: the runs that finished are kept
    (``rig.reproduce.keep_finished``)."""
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(c, v, seconds) for v in variances for c in controllers]
    finished: dict = {}
    try:
        with Progress(len(jobs), "manipulator") as progress, WorkerPool(workers) as pool:
            for job, r, took in pool.completed(_one, jobs):
                finished[job] = r
                m = r[2]
                diverged = "" if m["diverged_at_s"] is None else f", diverged at {m['diverged_at_s']:.2f} s"
                progress.done(f"{job[0]} noise variance {job[1]:g}: RMSE {m['rmse_mean_rad']:.4g} rad{diverged}", took)
    except Stopped as stop:
        rows = [{"controller": n, "noise_variance": v, "seconds": s, **finished[(n, v, s)][2]} for n, v, s in finished]
        keep_finished(out, stop, rows, len(jobs), "manipulator")
        raise
    done = [finished[job] for job in jobs]  # the jobs' order: the results' keys in it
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
    records = [m["loop"] for by_var in res["controllers"].values() for m in by_var.values() if "loop" in m]
    if records:
        lines += ["", loop_summary(records)]
    return "\n".join(lines)


def main(args) -> int:
    out = Path(args.out or "out/reproduce-manipulator")
    t0 = time.perf_counter()
    res = reproduce(out, seconds=getattr(args, "seconds", None) or 20.0)
    res["wall_s"] = time.perf_counter() - t0
    return finish(out, res, markdown(res), args.json, "manipulator")
