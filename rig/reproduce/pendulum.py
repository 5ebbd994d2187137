"""``rig reproduce pendulum``: paper 004, section VII and Tables IV-V, on the rig's
emulated pendulum (``drivers.sim.pendulum.plant``) at the paper's 100 Hz.

Each scheme runs the references of section VII, v_d = {0.4, 0, -0.2, 0} m/s and sigma_d
= {0.5, 0, -1.2, 0} rad/s, each held ``step_s`` (the paper gives no step lengths: 5 s),
after a stationary capture at power-up (``calibration_s``, motors off): the capture gives
the tilt filter its initial angle and gyro bias and, for the report, the covariances a
stationary capture measures (``tilt.estimate_covariances``). The schemes use the
configured covariances (``TiltConfig``): the accelerometer angle's error in motion is
the robot's own acceleration, far above its noise at rest; both are reported.

The schemes: LQG (section V), the cascade fuzzy FLC1-FLC3 (section VI) and the rig's AFC
(``controller.pendulum.afc``), each also on a robot off its nominal model
(``MISMATCH``), which is where AFC is meant to earn its place.

Table IV (the first step, 0 -> 0.4 m/s): rise time (10-90 %), 5 % settling time and
overshoot of the speed; the body's largest tilt (overshoot, deg) and the time after which
it stays within 5 % of that peak around its final value. Table V (Eq. 18-20, the whole
run): SAE, SSE, STAE, STSE of e_v (m/s), e_sigma (rad/s) and e_omega3 = -theta3' (deg/s),
and log10 of their product. The paper's Table V is from its robot; its Table IV has
simulation and implementation columns: both are printed beside the rig's.

Each run is ``rig control``'s for the pendulum (``rig.robots.pendulum.robot.PENDULUM``'s
``prepare`` on a scenario built in code, ``scenario``): the runtime's loop in lockstep,
the watchdog with the bundled scenario's thresholds, the hardware interface (the drives'
supply clip), the kind's tracking monitor; the run's clock starts after the capture. The
log is gathered by a sink (``PendulumLog``).

``--seconds S`` (5, 10, 15 or 20, the default) runs only the first S / 5 steps: Table IV
is unchanged (the first step's), Table V and the rest are over the steps run
(``run_steps``).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from controller.models.pendulum import PendulumParams
from controller.pendulum.afc import AfcConfig
from controller.pendulum.controllers import SCHEMES, PendulumControllerConfig
from controller.pendulum.runtime import V_STEPS
from controller.pendulum.tilt import capture_signals, estimate_covariances
from drivers.sim.components.imu import G
from drivers.sim.pendulum.plant import PendulumEmulatorConfig
from rig.analysis.metrics import overall_quality, quality_metrics
from rig.jobs import Stopped
from rig.progress import Progress
from rig.reproduce import SecondsError, finish, keep_finished, loop_record, loop_summary, need_seconds, run_loop
from rig.robots.kind import KindScenario
from rig.robots.pendulum.robot import PENDULUM, PENDULUM_DIR, PendulumHardwareSection, PendulumRun
from rig.runtime.clock import RealtimeSettings
from rig.runtime.safety import SafetyConfig

#: Table IV: {source: {scheme: (T_rise, T_5%, overshoot m/s, tilt overshoot deg, tilt T_5%)}}
PAPER_TABLE_IV = {
    "simulation": {"LQG": (0.73, 0.82, 0.0083, 29.9, 0.85), "FUZZY": (0.9, 1.78, 0.036, 25.6, 1.19)},
    "implementation": {"LQG": (0.38, 0.38, 0.018, 52.7, 0.71), "FUZZY": (0.27, 0.83, 0.14, 56.3, 0.91)},
}
#: Table V (the robot): {scheme: {measure: (e_v, e_sigma, e_omega3, log10 product)}}
PAPER_TABLE_V = {
    "FUZZY": {
        "SAE": (30.4780, 128.7299, 4.2689e3, 7.2240),
        "SSE": (6.5300, 218.3223, 1.1638e5, 8.2199),
        "STAE": (85.6093, 512.2402, 9.4892e3, 8.6192),
        "STSE": (20.3829, 955.1933, 1.6724e5, 9.5127),
    },
    "LQG": {
        "SAE": (30.8451, 150.3294, 3.7218e3, 7.2370),
        "SSE": (6.9708, 265.7726, 8.0833e4, 8.1754),
        "STAE": (101.2168, 581.9903, 9.1477e3, 8.7315),
        "STSE": (23.8399, 1.169e3, 1.2966e5, 9.5579),
    },
}
MEASURES = ("SAE", "SSE", "STAE", "STSE")
#: The robustness case: the true robot heavier and on a rougher floor than the controllers'
#: nominal model (Table VI): a 30 % heavier body (and its inertia), 5 x the ground friction,
#: 3 x the bearing friction
MISMATCH = {"m_b": 1.3, "J_A": 1.3, "f_v": 5.0, "b": 3.0}
COLUMNS = (
    "t",
    "v_d",
    "v",
    "sigma_d",
    "sigma",
    "theta3",
    "theta3_kalman",
    "theta3_acc",
    "theta3_rate",
    "u1",
    "u2",
    "bias",
    "bias_kalman",
)


class PendulumLog:
    """A loop sink: every period's row of ``COLUMNS`` from its ``Sample`` (the reference,
    the emulator's truth, the controller's estimate, the voltages as written)."""

    __slots__ = ("rows",)

    def __init__(self) -> None:
        self.rows: list = []

    def __call__(self, s) -> None:
        tr, d, ref = s.truth, s.controller.diag, s.reference
        u = s.command.voltage or (0.0, 0.0)  # the safe state carries none: the drives at 0 V
        self.rows.append(
            (
                s.t,
                ref.v,
                tr.speed,
                ref.sigma,
                tr.yaw_rate,
                tr.theta3,
                d.theta3,
                d.accel_tilt,
                tr.theta3_rate,
                u[0],
                u[1],
                tr.gyro_bias,
                d.bias,
            )
        )

    def log(self) -> dict:
        table = np.asarray(self.rows, dtype=float).reshape(-1, len(COLUMNS))
        return {c: table[:, i] for i, c in enumerate(COLUMNS)}


def safety() -> SafetyConfig:
    """The watchdog's thresholds of ``rig control``'s pendulum scenario
    (rig/scenarios/pendulum/pendulum-steps.toml: staleness, the IMU's validity, range and
    freshness)."""
    return PENDULUM.load(PENDULUM_DIR / "pendulum-steps.toml").safety


def scenario(
    scheme: str,
    *,
    step_s: float,
    steps: int,
    calibration_s: float,
    emulator: PendulumEmulatorConfig,
    controller: PendulumControllerConfig,
    safety: SafetyConfig,
    faults=(),
):
    """The pendulum scenario of one simulation, built in code: ``rig control``'s kind
    (``rig.robots.pendulum.robot.PENDULUM``) on section VII's steps at the controller's
    rate, the emulated robot and the controller's sections as given."""
    if controller.robot != PendulumParams() or controller.counts_per_motor_rev != emulator.encoder.counts_per_rev:
        raise ValueError("the pendulum's controllers keep the nominal model and know the emulated encoders")
    run = PendulumRun(
        rate_hz=controller.rate_hz,
        duration_s=steps * step_s,
        controller=scheme,
        step_s=step_s,
        calibration_s=calibration_s,
    )
    sections = {
        "tilt": controller.tilt,
        "lq": controller.lq,
        "fuzzy": controller.fuzzy,
        "afc": controller.afc,
        "emulator": emulator,
        "hardware": PendulumHardwareSection(),  # the emulated IMU read as mounted: no turn
    }
    return KindScenario(
        PENDULUM,
        f"reproduce-pendulum-{scheme}",
        "rig reproduce pendulum",
        run,
        safety,
        RealtimeSettings(),
        tuple(faults),
        sections,
    )


def simulate(
    scheme: str,
    *,
    step_s: float = 5.0,
    steps: int = len(V_STEPS),
    calibration_s: float = 5.0,
    seed: int = 0,
    emulator: PendulumEmulatorConfig | None = None,
    controller: PendulumControllerConfig | None = None,
    safety_config: SafetyConfig | None = None,
    faults=(),
) -> dict:
    """One scheme through the first ``steps`` of the four steps (all by default), run by
    the runtime's loop in lockstep as ``rig control`` runs the pendulum (its watchdog with
    ``safety_config``, by default the bundled scenario's; the scenario's ``faults``); the
    log as arrays (``COLUMNS``), gathered by a sink, and the loop's record (``loop``)."""
    cfg = controller or PendulumControllerConfig()
    emu = emulator or PendulumEmulatorConfig(seed=seed)
    sc = scenario(
        scheme,
        step_s=step_s,
        steps=steps,
        calibration_s=calibration_s,
        emulator=emu,
        controller=cfg,
        safety=safety_config or safety(),
        faults=faults,
    )
    hw, loop = sc.kind.prepare(sc, "lockstep")
    rec = PendulumLog()
    loop.add_sink(rec)
    res = run_loop(hw, loop, f"rig reproduce pendulum: {scheme}")
    # the stationary capture at power-up, before the run: the covariances it measures
    gyro, acc = capture_signals(hw.capture)
    measured = estimate_covariances(
        gyro, acc, cfg.rate_hz, accel_digit_rad=emu.imu.accel_resolution / G, gyro_digit=emu.imu.gyro_resolution
    )
    log: dict = rec.log()
    log["measured_covariances"] = {"q_angle": measured.q_angle, "q_bias": measured.q_bias, "r_angle": measured.r_angle}
    log["step_s"] = step_s
    log["loop"] = loop_record(res)
    return log


def step_response(t, y, y0: float, y1: float) -> dict:
    """Rise time 10-90 %, 5 % settling time, overshoot beyond y1 (signed toward the step)."""
    span = y1 - y0
    rel = (y - y0) / span
    i10, i90 = np.argmax(rel >= 0.1), np.argmax(rel >= 0.9)
    rise = float(t[i90] - t[i10]) if rel.max() >= 0.9 else None
    outside = np.where(np.abs(y - y1) > 0.05 * abs(span))[0]
    settle = (
        float(t[outside[-1] + 1] - t[0])
        if len(outside) and outside[-1] + 1 < len(t)
        else (0.0 if not len(outside) else None)
    )
    return {"rise_s": rise, "settling_s": settle, "overshoot": float(max(0.0, (y - y1).max() * math.copysign(1, span)))}


def table_iv(log: dict) -> dict:
    n = int(round(log["step_s"] / (log["t"][1] - log["t"][0])))
    t, v, th = log["t"][:n], log["v"][:n], np.degrees(log["theta3"][:n])
    speed = step_response(t, v, 0.0, V_STEPS[0])
    peak = float(np.abs(th).max())
    final = float(np.mean(th[-n // 10 :]))
    out = np.where(np.abs(th - final) > 0.05 * peak)[0]
    tilt_settle = float(t[out[-1] + 1]) if len(out) and out[-1] + 1 < n else None
    return {
        "rise_s": speed["rise_s"],
        "settling_s": speed["settling_s"],
        "overshoot_m_s": speed["overshoot"],
        "tilt_overshoot_deg": peak,
        "tilt_settling_s": tilt_settle,
    }


def table_v(log: dict) -> dict:
    """Eq. 18-20 as Table V gives them: the sums over the 100 Hz samples (not dt-scaled)
    of e_v, e_sigma and e_omega3 (deg/s), and log10 of their product (None if one is 0)."""

    t = log["t"]
    errors = (log["v_d"] - log["v"], log["sigma_d"] - log["sigma"], -np.degrees(log["theta3_rate"]))
    per = [quality_metrics(t, e, scaled_by_dt=False) for e in errors]
    overall = overall_quality(per)
    return {name: (*(q[name] for q in per), overall[name]) for name in MEASURES}


def tilt_quality(log: dict) -> dict:
    """The Kalman tilt against the accelerometer alone, RMS against the truth: over the
    run and over the first 2 s after each step (the speed steps' transients)."""
    n = int(round(log["step_s"] / (log["t"][1] - log["t"][0])))
    k2 = int(round(2.0 / (log["t"][1] - log["t"][0])))
    steps = np.zeros(len(log["t"]), bool)
    for s in range(len(V_STEPS)):  # the steps past a shorter log's end are empty slices
        steps[s * n : s * n + k2] = True
    out = {}
    for label, mask in (("run", np.ones_like(steps)), ("steps", steps)):
        kal = math.degrees(float(np.sqrt(np.mean((log["theta3_kalman"][mask] - log["theta3"][mask]) ** 2))))
        acc = math.degrees(float(np.sqrt(np.mean((log["theta3_acc"][mask] - log["theta3"][mask]) ** 2))))
        out[label] = {"kalman_rms_deg": kal, "accel_rms_deg": acc, "ratio": acc / kal}
    out["bias_final"] = {"true": float(log["bias"][-1]), "kalman": float(log["bias_kalman"][-1])}
    return out


def plot(logs: dict, out: Path, marks=None) -> Path:
    """``figure`` written as ``fig5-steps.png`` in ``out``."""
    from rig.analysis.plots import save

    return save(figure(logs, marks), out / "fig5-steps.png", tight=False)


def figure(logs: dict, marks=None):
    """Speed, yaw rate, tilt and voltages of each run in ``logs`` over section VII's
    steps (cf. paper 004 Fig. 5); every axis marked with ``marks`` (a run's faults and
    intervals, ``rig.analysis.marks``: ``rig report``'s one run)."""
    from rig.analysis.plots import mark_events, plt, titled

    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    first = next(iter(logs.values()))
    ax[0].plot(first["t"], first["v_d"], "k:", label="reference")
    ax[1].plot(first["t"], first["sigma_d"], "k:", label="reference")
    for name, log in logs.items():
        ax[0].plot(log["t"], log["v"], label=name)
        ax[1].plot(log["t"], log["sigma"], label=name)
        ax[2].plot(log["t"], np.degrees(log["theta3"]), label=name)
        ax[3].plot(log["t"], log["u1"], label=f"{name} u1")
        ax[3].plot(log["t"], log["u2"], "--", label=f"{name} u2")
    for a, label in zip(ax, ("speed s' (m/s)", "yaw rate psi' (rad/s)", "tilt theta3 (deg)", "voltage (V)")):
        mark_events(a, marks)
        a.set_ylabel(label)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    ax[3].set_xlabel("t (s)")
    fig.suptitle(titled("Pendulum robot, section VII's steps (cf. paper 004 Fig. 5)", marks))
    return fig


def fmt(x) -> str:
    return "n/a" if x is None else (f"{x:.4g}" if abs(x) < 1e4 else f"{x:.4e}")


def markdown(res: dict) -> str:
    lines = [
        "## Table IV: the first step (0 -> 0.4 m/s, 0 -> 0.5 rad/s)",
        "",
        "| | " + " | ".join(f"rig {s}" for s in res["schemes"]) + " | paper sim LQG | paper sim FUZZY | "
        "paper robot LQG | paper robot FUZZY |",
        "|---" * (len(res["schemes"]) + 5) + "|",
    ]
    keys = ("rise_s", "settling_s", "overshoot_m_s", "tilt_overshoot_deg", "tilt_settling_s")
    names = ("T_rise (s)", "T_5% (s)", "speed overshoot (m/s)", "tilt overshoot (deg)", "tilt T_5% (s)")
    for j, (key, name) in enumerate(zip(keys, names)):
        paper = [PAPER_TABLE_IV[src][s][j] for src in ("simulation", "implementation") for s in ("LQG", "FUZZY")]
        lines.append(
            f"| {name} | "
            + " | ".join(fmt(res["schemes"][s]["table_iv"][key]) for s in res["schemes"])
            + " | "
            + " | ".join(fmt(p) for p in paper)
            + " |"
        )
    lines += [
        "",
        f"## Table V: error integrals of the whole run ({res['seconds']:g} s; e_v m/s, e_sigma rad/s, e_omega3 deg/s)",
        "",
    ]
    for s, r in res["schemes"].items():
        lines += [
            f"**{s}** (rig, then the paper's robot where it has this scheme)",
            "",
            "| | e_v | e_sigma | e_omega3 | log10 product |",
            "|---|---|---|---|---|",
        ]
        for m in MEASURES:
            lines.append(f"| {m} | " + " | ".join(fmt(x) for x in r["table_v"][m]) + " |")
            if s in PAPER_TABLE_V:
                lines.append(f"| {m} (paper) | " + " | ".join(fmt(x) for x in PAPER_TABLE_V[s][m]) + " |")
        lines.append("")
    lines += [
        "## Robustness: the true robot off the nominal model",
        f"(x {MISMATCH} of Table VI; the controllers keep the nominal model)",
        "",
        "| scheme | steady speed error per step, nominal (m/s) | ... mismatched | largest tilt (deg) nominal / "
        "mismatched | SAE overall nominal / mismatched |",
        "|---|---|---|---|---|",
    ]
    for s, r in res["schemes"].items():
        mm = r["mismatch"]
        lines.append(
            f"| {s} | {', '.join(f'{x:.3f}' for x in r['steady_speed_error_m_s'])} | "
            f"{', '.join(f'{x:.3f}' for x in mm['steady_speed_error_m_s'])} | "
            f"{r['max_abs_tilt_deg']:.1f} / {mm['max_abs_tilt_deg']:.1f} | "
            f"{r['table_v']['SAE'][3]:.3f} / {mm['table_v']['SAE'][3]:.3f} |"
        )
    lines += [
        "",
        "## What the AFC loop adds",
        "(AFC beside the same outer loop and QC with Q_i = 0, `AfcConfig.disturbance_feedback = false`)",
        "",
        "| robot | scheme | SAE e_v | SAE e_sigma | SAE e_omega3 | steady speed error, 0.4 m/s step (m/s) | "
        "largest tilt (deg) |",
        "|---|---|---|---|---|---|---|",
    ]
    for robot, ablated in res["afc_without_disturbance_feedback"].items():
        full = res["schemes"]["AFC"] if robot == "nominal" else res["schemes"]["AFC"]["mismatch"]
        for name, r in (("AFC", full), ("AFC, Q_i = 0", ablated)):
            sae = r["table_v"]["SAE"]
            lines.append(
                f"| {robot} | {name} | {sae[0]:.1f} | {sae[1]:.1f} | {sae[2]:.4g} | "
                f"{r['steady_speed_error_m_s'][0]:.4f} | {r['max_abs_tilt_deg']:.1f} |"
            )
    lines += ["", "## Which scheme wins which measure (lower is better; Table IV: faster and smaller)", ""]
    for key, wins in res["winners"].items():
        lines.append(f"- {key}: {wins}")
    lines += [
        "",
        "## The Kalman tilt (Eq. 13) against the accelerometer alone",
        "",
        "| scheme | window | Kalman RMS (deg) | accelerometer RMS (deg) | ratio | bias true / estimated (rad/s) |",
        "|---|---|---|---|---|---|",
    ]
    for s, r in res["schemes"].items():
        q = r["tilt"]
        for w in ("steps", "run"):
            lines.append(
                f"| {s} | {w} | {q[w]['kalman_rms_deg']:.3f} | {q[w]['accel_rms_deg']:.3f} | "
                f"{q[w]['ratio']:.1f} | {q['bias_final']['true']:.5f} / {q['bias_final']['kalman']:.5f} |"
            )
    d = res["design"]
    lines += [
        "",
        "## The LQ design beside Eq. 11-12",
        "",
        f"- K (rig) = {d['K']}; paper {d['paper_K']}",
        f"- N_x (rig) = {d['N_x']}; paper {d['paper_N_x']}",
        f"- N_u (rig) = {d['N_u']}; paper {d['paper_N_u']}",
        f"- controllability rank of (A~, B~): {d['rank']} (the paper: 4; see controller/pendulum/design.py)",
        "",
        "## The linearisation at theta3 = 0 beside Eq. D",
        "",
        "| block | entry | rig | paper | rig / paper |",
        "|---|---|---|---|---|",
    ]
    for e in d["eq_d"]:
        ratio = "" if e["ratio"] is None else f"{e['ratio']:.3f}"
        lines.append(f"| {e['block']} | ({e['row']}, {e['col']}) | {e['rig']:.4g} | {e['paper']:.4g} | {ratio} |")
    lines += ["", "## The runs", "", loop_summary(runs(res))]
    return "\n".join(lines)


def runs(res: dict) -> list[dict]:
    """The loop's record of every simulation of a reproduction's results."""
    out = []
    for r in res["schemes"].values():
        out += [r["loop"], r["mismatch"]["loop"]]
    return out + [r["loop"] for r in res["afc_without_disturbance_feedback"].values()]


def eq_d_entries(d) -> list[dict]:
    """Every non-zero entry of Eq. D's blocks, the rig's beside the paper's."""
    from controller.pendulum.design import PAPER_EQ_D, blocks

    rig = blocks(d.a_t, d.b_t)
    out = []
    for name, paper in PAPER_EQ_D.items():
        for (i, j), pv in np.ndenumerate(np.asarray(paper, dtype=float)):
            if pv != 0.0:
                rv = float(rig[name][i, j])
                out.append(
                    {"block": name, "row": i + 1, "col": j + 1, "rig": rv, "paper": float(pv), "ratio": rv / float(pv)}
                )
    return out


def winners(res: dict) -> dict:
    out = {}
    for key in ("rise_s", "settling_s", "overshoot_m_s", "tilt_overshoot_deg", "tilt_settling_s"):
        vals = {s: r["table_iv"][key] for s, r in res["schemes"].items() if r["table_iv"][key] is not None}
        out[f"Table IV {key}"] = min(vals, key=vals.get) if vals else None
    for m in MEASURES:
        for j, e in enumerate(("e_v", "e_sigma", "e_omega3", "overall")):
            vals = {s: r["table_v"][m][j] for s, r in res["schemes"].items()}
            out[f"Table V {m} {e}"] = min(vals, key=vals.get)
    return out


def steady_errors(log: dict, reference: str = "v_d", actual: str = "v") -> list[float]:
    """|reference - actual| over the last second of each step, largest (the speed's, m/s,
    by default; ``"sigma_d", "sigma"``: the yaw rate's, rad/s)."""
    n = int(round(log["step_s"] / (log["t"][1] - log["t"][0])))
    k = n // 5
    e = log[actual] - log[reference]
    return [float(np.abs(e[(s + 1) * n - k : (s + 1) * n]).max()) for s in range(len(log["t"]) // n)]


def mismatched_robot() -> PendulumEmulatorConfig:
    p = PendulumParams()
    return PendulumEmulatorConfig(robot=replace(p, **{k: getattr(p, k) * f for k, f in MISMATCH.items()}))


def _outcome(log: dict) -> dict:
    last_s = int(round(1.0 / (log["t"][1] - log["t"][0])))  # a second's samples
    tilt = np.degrees(np.abs(log["theta3"]))
    return {
        "table_iv": table_iv(log),
        "table_v": table_v(log),
        "steady_speed_error_m_s": steady_errors(log),
        "steady_yaw_rate_error_rad_s": steady_errors(log, "sigma_d", "sigma"),
        "max_abs_tilt_deg": float(tilt.max()),
        # over the run's last second: at rest again, when the run ends on a step to 0 m/s
        "final_abs_tilt_deg": float(tilt[-last_s:].max()),
        "loop": log["loop"],
    }


def run_steps(seconds: float | None, step_s: float = 5.0) -> int:
    """How many of the four steps a run of ``seconds`` holds (None: all four, the paper's
    run). A shorter run is a prefix of whole steps: Table IV is the first step's, Table V
    and the rest are computed over the steps run; anything else is refused
    (:class:`rig.reproduce.SecondsError`)."""
    if seconds is None:
        return len(V_STEPS)
    need_seconds(seconds, step_s, f"Table IV is the first step's, which ends at {step_s:g} s")
    steps = round(seconds / step_s)
    if steps > len(V_STEPS) or abs(seconds - steps * step_s) > 1e-9:
        whole = ", ".join(f"{k * step_s:g}" for k in range(1, len(V_STEPS) + 1))
        raise SecondsError(seconds, f"the run is a prefix of section VII's {step_s:g} s steps: {whole} s")
    return steps


def reproduce(out: Path, step_s: float = 5.0, seconds: float | None = None) -> dict:
    """``seconds``: run only the first steps (``run_steps``) instead of all four."""
    from controller.pendulum.design import PAPER_K, PAPER_NU, PAPER_NX, design

    steps = run_steps(seconds, step_s)
    out.mkdir(parents=True, exist_ok=True)
    rate_hz = PendulumControllerConfig().rate_hz
    logs, res = {}, {"step_s": step_s, "seconds": steps * step_s, "rate_hz": rate_hz, "schemes": {}}
    # the ablation: AFC's outer loop and QC without the AFC loop proper (Q_i = 0)
    no_q = PendulumControllerConfig(afc=AfcConfig(disturbance_feedback=False))
    robots = (("nominal", None), ("mismatched", mismatched_robot()))
    finished: list[dict] = []  # each run's outcome as it ends: what a stop keeps
    total = 2 * len(SCHEMES) + len(robots)
    progress = Progress(total, "pendulum")

    def run(scheme: str, robot: str, emulator=None, controller=None, label: str = "") -> dict:
        t0 = time.perf_counter()
        log = simulate(scheme, step_s=step_s, steps=steps, emulator=emulator, controller=controller)
        outcome = _outcome(log)
        finished.append({"scheme": label or scheme, "robot": robot, **outcome})
        progress.done(f"{label or scheme} on the {robot} robot", time.perf_counter() - t0)
        return {"log": log, "outcome": outcome}

    try:
        with progress:
            for scheme in SCHEMES:
                nominal = run(scheme, "nominal")
                logs[scheme] = nominal["log"]
                off = run(scheme, "mismatched", emulator=mismatched_robot())
                res["schemes"][scheme] = {
                    **nominal["outcome"],
                    "tilt": tilt_quality(nominal["log"]),
                    "measured_covariances": nominal["log"]["measured_covariances"],
                    "mismatch": off["outcome"],
                }
            res["afc_without_disturbance_feedback"] = {
                robot: run("AFC", robot, emulator=emu, controller=no_q, label="AFC without Q_i")["outcome"]
                for robot, emu in robots
            }
    except Stopped as stop:
        keep_finished(out, stop, finished, total, "pendulum")
        raise
    d = design()
    res["design"] = {
        "K": np.round(d.k, 3).tolist(),
        "N_x": np.round(d.n_x, 3).tolist(),
        "N_u": np.round(d.n_u, 3).tolist(),
        "rank": d.rank,
        "paper_K": PAPER_K.tolist(),
        "paper_N_x": PAPER_NX.tolist(),
        "paper_N_u": PAPER_NU.tolist(),
        "eq_d": eq_d_entries(d),
    }
    res["winners"] = winners(res)
    res["figures"] = [str(plot(logs, out))]
    return res


def main(args) -> int:
    out = Path(args.out or "out/reproduce-pendulum")
    t0 = time.perf_counter()
    res = reproduce(out, seconds=args.seconds)
    res["wall_s"] = time.perf_counter() - t0
    return finish(out, res, markdown(res), args.json, "pendulum")
