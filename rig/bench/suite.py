"""``rig bench``: how fast the controller, the inference and the lockstep runs are.

Machines here are shared and noisy, so each figure is also given as a ratio to a
baseline measured in the same run: a fixed pure-Python kernel (200 float
multiply-adds in a loop), timed the same way.
"""

from __future__ import annotations

import platform
import time
import warnings

import numpy as np

from controller.estimators.inertia import FuzzyInertia, InertiaConfig, LaserSimulatorInertia
from controller.wmr.schemes import SCHEME_NAMES, Controller
from drivers.sim.wmr.emulator import VirtualWMR
from rig import jsonout
from rig.exits import EXIT_OK
from rig.robots.wmr.record import run_lockstep
from rig.scenario.wmr import load_scenario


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


def main(args) -> int:
    quick = getattr(args, "quick", False)
    baseline = float(np.median(_time_calls(_baseline_kernel, 2000 if quick else 20000)))
    res = {
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
        "baseline_us": baseline,
        "controller_step": controller_step_times(3000 if quick else 20000, baseline),
        "inference": inference_times(2000 if quick else 20000, baseline),
        "lockstep": lockstep_speed(5.0 if quick else 20.0),
    }
    if args.json:
        print(jsonout.dumps("bench-suite", res))
        return EXIT_OK
    print(f"baseline kernel: {baseline:.2f} us (ratios below are against it)")
    print("controller step (us):")
    for name, s in res["controller_step"].items():
        print(
            f"  {name:14s} median {s['median_us']:7.2f}  p99 {s['p99_us']:7.2f}"
            f"  ({s['ratio_to_baseline']:.2f} x baseline)"
        )
    inf = res["inference"]
    print("inertia inference on the Table 4/5 estimator (us):")
    for name in ("ls", "type1_mamdani", "scikit_fuzzy"):
        s = inf[name]
        if "error" in s:
            print(f"  {name:14s} {s['error']}")
        else:
            print(f"  {name:14s} median {s['median_us']:8.2f}  p99 {s['p99_us']:8.2f}")
    if "ls_speedup_vs_scikit_fuzzy" in inf:
        print(
            f"  LS is {inf['ls_speedup_vs_scikit_fuzzy']:.0f} x and type-1"
            f" {inf['type1_speedup_vs_scikit_fuzzy']:.0f} x faster than scikit-fuzzy"
        )
    for profile, s in res["lockstep"].items():
        print(
            f"lockstep {profile:9s}: {s['realtime_factor']:.1f} x real time"
            f" ({s['controller']} at {s['rate_hz']:.0f} Hz)"
        )
    return EXIT_OK
