"""``rig bench``: how fast the controller, the inference and the lockstep runs are.

Machines here are shared and noisy, so each figure is also given as a ratio to a
baseline measured in the same run: a fixed pure-Python kernel (200 float
multiply-adds in a loop), timed the same way.
"""

from __future__ import annotations

import platform
import sys
import time
import warnings

import numpy as np

from controller.estimators.inertia import FuzzyInertia, InertiaConfig, LaserSimulatorInertia
from controller.wmr.schemes import SCHEME_NAMES, Controller
from drivers.sim.wmr.emulator import VirtualWMR
from rig import jsonout
from rig.exits import EXIT_OK
from rig.jobs import Stopped
from rig.progress import Progress
from rig.robots.wmr.record import run_lockstep
from rig.scenario.wmr import load_scenario
from rig.tables import table


def _baseline_kernel() -> float:
    acc = 0.0
    x = 1.000001
    for _ in range(200):
        acc = acc * x + 0.5
    return acc


def _time_calls(fn, n: int) -> np.ndarray:
    out = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        fn()
        out[i] = clock() - t0
    return out / 1000.0  # us


def _stats(us: np.ndarray, baseline: float) -> dict:
    med = float(np.median(us))
    return {"median_us": med, "p99_us": float(np.percentile(us, 99)), "ratio_to_baseline": med / baseline}


def controller_step_times(n: int, baseline: float) -> dict:
    """Time ``Controller.step`` per scheme inside a real lockstep loop (paper circle)."""
    sc = load_scenario("paper-circle")
    traj = sc.trajectory()
    period = 1.0 / sc.run.rate_hz
    out = {}
    clock = time.perf_counter_ns
    for name in SCHEME_NAMES:
        r0 = traj.sample(0.0)
        pose0 = (r0.x, r0.y, r0.phi)
        emu = VirtualWMR(sc.emulator, pose0, None, control_period=period)
        ctrl = Controller(name, sc.controller, pose0)
        times = np.empty(n)
        for k in range(n):
            meas = emu.read()
            ref = traj.sample(k * period)
            t0 = clock()
            cmd = ctrl.step(meas, ref)
            times[k] = clock() - t0
            emu.write(cmd)
            emu.advance(period)
        out[name] = _stats(times[n // 10 :] / 1000.0, baseline)
    return out


def inference_times(n: int, baseline: float) -> dict:
    cfg = InertiaConfig()
    rng = np.random.default_rng(0)
    headings = list(np.radians(rng.uniform(0.1, 359.9, n)))
    ls, fl = LaserSimulatorInertia(cfg), FuzzyInertia(cfg)
    it = iter(headings)
    out = {"ls": _stats(_time_calls(lambda: ls.estimate(next(it)), n), baseline)}
    it = iter(headings)
    out["type1_mamdani"] = _stats(_time_calls(lambda: fl.estimate(next(it)), n), baseline)
    try:
        sim = _skfuzzy_system(cfg)
    except ImportError as exc:
        out["scikit_fuzzy"] = {"error": f"scikit-fuzzy not installed ({exc})"}
        return out
    degs = iter(list(np.degrees(headings)))

    def sk():
        sim.input["phi"] = next(degs)
        sim.compute()

    m = max(50, n // 20)
    out["scikit_fuzzy"] = _stats(_time_calls(sk, m), baseline)
    out["ls_speedup_vs_scikit_fuzzy"] = out["scikit_fuzzy"]["median_us"] / out["ls"]["median_us"]
    out["type1_speedup_vs_scikit_fuzzy"] = out["scikit_fuzzy"]["median_us"] / out["type1_mamdani"]["median_us"]
    return out


def _skfuzzy_system(cfg: InertiaConfig):
    """The Table 4/5 estimator in scikit-fuzzy: 0.5 deg and 0.0005 kg m^2 universes."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import skfuzzy as fuzz
        from skfuzzy import control as ctrl
    phi = ctrl.Antecedent(np.arange(0.0, 360.0 + 1e-9, 0.5), "phi")
    outs = {}
    for name, lvs in (("inr", cfg.inr_variables), ("inl", cfg.inl_variables)):
        lo, hi = min(v.start for v in lvs), max(v.end for v in lvs)
        c = ctrl.Consequent(np.arange(lo, hi + 1e-12, cfg.output_resolution), name)
        for v in lvs:
            c[v.name] = fuzz.trimf(c.universe, [v.start, v.mid, v.end])
        outs[name] = c
    for v in cfg.heading_variables:
        phi[v.name] = fuzz.trimf(phi.universe, [v.start, v.mid, v.end])
    rules = [ctrl.Rule(phi[h], (outs["inr"][r], outs["inl"][l])) for h, r, l in cfg.rules]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


def lockstep_speed(duration: float) -> dict:
    out = {}
    for profile, scen in (("paper", "paper-circle"), ("realistic", "robot-circle")):
        sc = load_scenario(scen, profile=profile)
        r = run_lockstep(sc, "PD-AFC-LS-QC", duration_s=duration)
        out[profile] = {
            "scenario": scen,
            "controller": "PD-AFC-LS-QC",
            "rate_hz": sc.run.rate_hz,
            "simulated_s": duration,
            "wall_s": r.wall_s,
            "realtime_factor": duration / r.wall_s,
        }
    return out


def controller_table(res: dict) -> str:
    rows = [(name, s["median_us"], s["p99_us"], s["ratio_to_baseline"]) for name, s in res.items()]
    return "controller step (us):\n" + table(("scheme", "median", "p99", "x baseline"), rows, indent="  ")


def inference_table(inf: dict) -> str:
    names = ("ls", "type1_mamdani", "scikit_fuzzy")
    rows = [(n, inf[n]["median_us"], inf[n]["p99_us"]) for n in names if "error" not in inf[n]]
    lines = [
        "inertia inference on the Table 4/5 estimator (us):",
        table(("estimator", "median", "p99"), rows, indent="  "),
    ]
    lines += [f"  {n}: {inf[n]['error']}" for n in names if "error" in inf[n]]
    if "ls_speedup_vs_scikit_fuzzy" in inf:
        lines.append(
            f"  LS is {inf['ls_speedup_vs_scikit_fuzzy']:.0f} x and type-1"
            f" {inf['type1_speedup_vs_scikit_fuzzy']:.0f} x faster than scikit-fuzzy"
        )
    return "\n".join(lines)


def lockstep_table(res: dict) -> str:
    rows = [
        (profile, s["scenario"], s["controller"], s["rate_hz"], s["simulated_s"], s["wall_s"], s["realtime_factor"])
        for profile, s in res.items()
    ]
    header = ("profile", "scenario", "controller", "Hz", "simulated s", "wall s", "x real time")
    return "lockstep runs:\n" + table(header, rows, indent="  ")


def main(args) -> int:
    """Each part timed in turn, its table printed as it ends (``--json``: the whole at the
    end); stopped by a signal (``rig.jobs.Stopped``), the parts that ended are kept:
    printed already, or in the JSON printed then."""
    quick = getattr(args, "quick", False)
    baseline = float(np.median(_time_calls(_baseline_kernel, 2000 if quick else 20000)))
    res: dict = {
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
        "baseline_us": baseline,
    }
    parts = (
        ("controller_step", "controller step", lambda: controller_step_times(3000 if quick else 20000, baseline)),
        ("inference", "inference", lambda: inference_times(2000 if quick else 20000, baseline)),
        ("lockstep", "lockstep speed", lambda: lockstep_speed(5.0 if quick else 20.0)),
    )
    shown = {"controller_step": controller_table, "inference": inference_table, "lockstep": lockstep_table}
    if not args.json:
        print(f"baseline kernel: {baseline:.2f} us (ratios below are against it)", flush=True)
    try:
        with Progress(len(parts), "bench", unit="part") as progress:
            for key, what, fn in parts:
                with progress.item(what):
                    res[key] = fn()
                    if not args.json:
                        print(shown[key](res[key]), flush=True)
    except Stopped as stop:
        done = [what for key, what, _ in parts if key in res]
        if args.json:
            print(jsonout.dumps("bench-suite", res))
        print(
            f"rig bench: stopped by {stop.signal}; kept {', '.join(done) or 'nothing'} (printed above"
            f"{' as JSON' if args.json else ''})",
            file=sys.stderr,
        )
        return stop.exit
    if args.json:
        print(jsonout.dumps("bench-suite", res))
    return EXIT_OK
