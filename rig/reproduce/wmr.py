"""Reproduce paper 000 (Tables 6-7) and the thesis 001 (Tables 5.5 and 5.10).

Every scheme runs on each path of the paper, with and without its disturbance, in the
'paper' fidelity profile; the rig's table is printed beside the paper's with a column
saying whether the schemes come out in the same order. What the paper's numbers can
and cannot be compared with is in docs/reproduction-wmr.md. ``--seconds S`` stops each
path's runs at S s (paper 000: at least ``PAPER_MIN_S``) or sets each run's length
(thesis 001: past its ATE windows); a shorter run is refused before anything runs.
"""

from __future__ import annotations

import itertools
import os
import time
from pathlib import Path

from rig.analysis.metrics import tracking_metrics
from rig.analysis.plots import plot_comparison
from rig.jobs import Stopped, WorkerPool
from rig.progress import Progress
from rig.reproduce import finish, keep_finished, need_seconds
from rig.robots.wmr.record import run_lockstep
from rig.scenario.wmr import load_scenario, parse_scenario

#: Reproductions record every 5th period (200 Hz at 1 kHz control): metrics and plots
#: come from those samples, which keeps 360 s runs light to move between processes.
RECORD_EVERY = 5

PAPER_SCHEMES = ("PD", "AFC-FL", "AFC-LS", "PD-AFC-FL", "PD-AFC-LS", "PD-AFC-LS-QC")
#: Paper 000, mean tracking errors in mm: {path: {disturbance: {axis: per scheme}}}
PAPER_TABLES = {
    "zigzag": {  # Table 6
        False: {
            "x": (-125, 0.7, 0.06, -0.05e-3, 0.75e-5, 0.65e-5),
            "y": (-100, 0.115, 0.075, -0.05e-3, -0.55e-5, -0.5e-5),
        },
        True: {
            "x": (-2.8e6, 0.7, 0.06, -0.05e-3, 0.75e-5, 0.65e-5),
            "y": (-4.25e6, 0.11, 0.075, -0.05e-3, -0.55e-5, -0.5e-5),
        },
    },
    "circle": {  # Table 7
        False: {
            "x": (-0.65, 5e-3, 4e-3, 0.1e-5, 0.75e-5, 0.7e-5),
            "y": (-2, 0.01e-3, 0.05e-4, -0.65e-5, -0.5e-5, -0.6e-5),
        },
        True: {
            "x": (-2.8e6, 5e-3, 4e-3, 0.1e-5, 0.75e-5, 0.7e-5),
            "y": (-4.25e6, 0.01e-3, 0.05e-4, -0.65e-5, -0.5e-5, -0.6e-5),
        },
    },
}
PAPER_SCENARIOS = {"zigzag": "paper-zigzag", "circle": "paper-circle"}
#: The shortest ``--seconds`` of ``rig reproduce wmr``: the zigzag's reference turns at its
#: first corner from 12 to 14 s (``Zigzag.corner_times``); a shorter run is a straight line
PAPER_MIN_S = 14.0

#: Thesis: PD, AFC, PD+AFC with fuzzy inertia; the rig's names for them.
THESIS_SCHEMES = {"PD": "PD", "AFC": "AFC-FL", "PD+AFC": "PD-AFC-FL"}
#: ATE % (Table 5.5 circle, 5.10 leaf): {path: {disturbance: {axis: (PD, AFC, PD+AFC)}}}
THESIS_TABLES = {
    "circle": {
        False: {"x": (0.42098, 0.42123, 0.41268), "y": (2.34, 1.3089, 1.3089), "avg": (1.38049, 0.865065, 0.86079)},
        True: {"x": (3.2116, 0.364, 0.348), "y": (14.276, 1.7164, 0.6922), "avg": (8.7438, 1.0402, 0.5201)},
    },
    "leaf": {
        False: {"x": (0.163, 0.364, 0.163), "y": (0.1108, 0.3807, 0.1107), "avg": (0.1369, 0.37235, 0.13685)},
        True: {"x": (3.935, 0.348, 0.067), "y": (2.483, 0.3498, 0.1028), "avg": (3.209, 0.3489, 0.0849)},
    },
}
#: The windows (s) of Tables 5.1-5.4 and 5.6-5.9 over which each ATE is averaged.
THESIS_WINDOWS = {
    "circle": {False: ((7, 10), (46, 50)), True: ((6, 9), (41, 45))},
    "leaf": {False: ((4, 7), (4, 7)), True: ((14, 17), (21, 24))},
}
THESIS_SCENARIOS = {"circle": "thesis-circle", "leaf": "thesis-leaf"}


def _sign(v: float) -> int:
    return (v > 0) - (v < 0)


def ordering_agreement(rig_values, paper_values) -> str:
    """'yes' if |rig| and |paper| put the schemes in the same order, else 'k/N pairs'.

    A pair agrees when both say the same of it: i worse, j worse, or a tie. An undefined
    rig value (None: no finite sample) counts as the worst.
    """
    rig = [float("inf") if v is None else abs(v) for v in rig_values]
    paper = [abs(v) for v in paper_values]
    pairs = list(itertools.combinations(range(len(rig)), 2))
    agree = sum(_sign(rig[i] - rig[j]) == _sign(paper[i] - paper[j]) for i, j in pairs)
    return "yes" if agree == len(pairs) else f"{agree}/{len(pairs)} pairs"


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    return f"{v:.3g}"


def _entry(result, metrics) -> dict:
    keys = ("mean_x_mm", "mean_y_mm", "mean_abs_mm", "max_mm", "rms_mm")
    entry = {k: metrics[k] for k in keys}
    entry["diverged"] = result.diverged
    if result.diverged:
        entry["t_diverged"] = result.t_diverged
    return entry


def _label(spec, r) -> str:
    scen, controller, disturbance, algebraic = spec[:4]
    return (
        f"{scen} {'disturbed' if disturbance else 'nominal'} {'algebraic ' if algebraic else ''}{controller}: "
        f"mean|e| {r.metrics['mean_abs_mm']:.4g} mm{' DIVERGED' if r.diverged else ''}"
    )


def _job(spec):
    """One run of a reproduction (a module-level function, so a worker process can run it)."""
    scen_name, controller, disturbance, algebraic, *duration = spec
    sc = load_scenario(scen_name)
    if algebraic:
        doc = {**sc.document, "run": {**sc.document.get("run", {}), "afc_algebraic": True}}
        sc = parse_scenario(doc, sc.source)
    return run_lockstep(
        sc, controller, disturbance=disturbance, record_every=RECORD_EVERY, duration_s=duration[0] if duration else None
    )


def _finished_row(spec, r) -> dict:
    """What the partial results keep of one finished run."""
    scen, controller, disturbance, algebraic, seconds = spec
    return {
        "scenario": scen,
        "controller": controller,
        "disturbance": disturbance,
        "afc": "algebraic" if algebraic else "sampled",
        "seconds": seconds,
        **_entry(r, r.metrics),
    }


def run_jobs(specs: list, out: Path, what: str, workers: int | None = None) -> dict:
    """Run every spec, on all cores (``rig.jobs.WorkerPool``), the progress on stderr;
    returns {spec: RunResult}. Stopped by a signal (``rig.jobs.Stopped``): the runs that
    finished are kept in ``out``'s partial results (``rig.reproduce.keep_finished``)."""
    workers = workers or min(len(specs), os.cpu_count() or 1)
    runs = {}
    try:
        with Progress(len(specs), what) as progress, WorkerPool(workers) as pool:
            for spec, r, took in pool.completed(_job, specs):
                runs[spec] = r
                progress.done(_label(spec, r), took)
    except Stopped as stop:
        keep_finished(out, stop, [_finished_row(s, r) for s, r in runs.items()], len(specs), what)
        raise
    return runs


def reproduce_paper(out: Path, *, algebraic: bool = False, seconds: float | None = None) -> dict:
    """``seconds``: stop each path's runs there instead of at the path's end (zigzag 56 s,
    circle 66 s): Tables 6-7 are then the mean errors over that first part of each path,
    which must hold the zigzag's first corner (``PAPER_MIN_S``)."""
    need_seconds(seconds, PAPER_MIN_S, f"Table 6's zigzag turns its first corner by {PAPER_MIN_S:g} s")
    lengths = {scen: load_scenario(scen).run.duration_s for scen in PAPER_SCENARIOS.values()}
    if seconds is not None:
        lengths = {scen: min(seconds, s) for scen, s in lengths.items()}
    cases = []
    modes = [False, True] if algebraic else [False]
    specs = [
        (scen, name, dist, alg, lengths[scen])
        for scen in PAPER_SCENARIOS.values()
        for alg in modes
        for dist in (False, True)
        for name in PAPER_SCHEMES
    ]
    runs = run_jobs(specs, out, "wmr")
    for path, scen_name in PAPER_SCENARIOS.items():
        for alg in modes:
            for dist in (False, True):
                results, controllers = [], {}
                for name in PAPER_SCHEMES:
                    r = runs[(scen_name, name, dist, alg, lengths[scen_name])]
                    controllers[name] = _entry(r, r.metrics)
                    results.append(r)
                tag = f"{path}-{'disturbed' if dist else 'nominal'}{'-algebraic' if alg else ''}"
                figs = plot_comparison(
                    results,
                    out / "figures",
                    tag,
                    f"paper 000, {path}, {'with' if dist else 'without'} disturbance"
                    f"{', AFC solved as algebraic loop' if alg else ''}",
                )
                table = PAPER_TABLES[path][dist]
                case = {
                    "path": path,
                    "disturbance": dist,
                    "profile": "paper",
                    "afc": "algebraic" if alg else "sampled",
                    "seconds": lengths[scen_name],
                    "controllers": controllers,
                    "paper": {
                        "mean_x_mm": dict(zip(PAPER_SCHEMES, table["x"])),
                        "mean_y_mm": dict(zip(PAPER_SCHEMES, table["y"])),
                    },
                    "ordering_agrees": {
                        ax: ordering_agreement([controllers[s][f"mean_{ax}_mm"] for s in PAPER_SCHEMES], table[ax])
                        for ax in ("x", "y")
                    },
                    "figures": [str(f) for f in figs],
                }
                cases.append(case)
    return {"paper": "000", "cases": cases, "seconds": seconds}  # None: each path to its end


def reproduce_thesis(out: Path, *, seconds: float | None = None) -> dict:
    """``seconds``: each run's length instead of the scenarios' 360 s. The ATE windows
    end by 50 s, so any length past them gives the same ATE tables (the whole-run errors,
    mean |e| and the rest, are of the shorter run)."""
    end = max(b for w in THESIS_WINDOWS.values() for pair in w.values() for _, b in pair)
    need_seconds(seconds, end, f"the thesis's ATE windows run to {end:g} s")
    cases = []
    specs = [
        (scen, name, dist, False, seconds)
        for scen in THESIS_SCENARIOS.values()
        for dist in (False, True)
        for name in THESIS_SCHEMES.values()
    ]
    runs = run_jobs(specs, out, "wmr-thesis")
    for path, scen_name in THESIS_SCENARIOS.items():
        for dist in (False, True):
            wx, wy = THESIS_WINDOWS[path][dist]
            results, controllers = [], {}
            for thesis_name, name in THESIS_SCHEMES.items():
                r = runs[(scen_name, name, dist, False, seconds)]
                d = r.data
                m = tracking_metrics(d["t"], d["x_ref"], d["y_ref"], d["x"], d["y"], window=wx, window_y=wy)
                entry = _entry(r, r.metrics)
                entry.update(
                    {
                        "ate_x_pct": m["ate_x_pct"],
                        "ate_y_pct": m["ate_y_pct"],
                        "ate_pct": m["ate_pct"],
                        "thesis_name": thesis_name,
                    }
                )
                controllers[name] = entry
                results.append(r)
            tag = f"thesis-{path}-{'disturbed' if dist else 'nominal'}"
            figs = plot_comparison(
                results, out / "figures", tag, f"thesis 001, {path}, {'with' if dist else 'without'} disturbance"
            )
            table = THESIS_TABLES[path][dist]
            names = list(THESIS_SCHEMES.values())
            case = {
                "path": path,
                "disturbance": dist,
                "profile": "paper",
                "afc": "sampled",
                "controllers": controllers,
                "paper": {f"ate_{ax}_pct": dict(zip(names, table[ax])) for ax in ("x", "y")}
                | {"ate_pct": dict(zip(names, table["avg"]))},
                "windows_s": {"x": wx, "y": wy},
                "ordering_agrees": {
                    ax: ordering_agreement([controllers[s][key] for s in names], table[ax])
                    for ax, key in (("x", "ate_x_pct"), ("y", "ate_y_pct"), ("avg", "ate_pct"))
                },
                "figures": [str(f) for f in figs],
            }
            cases.append(case)
    return {"paper": "001", "cases": cases, "seconds": seconds}  # None: the scenarios' own 360 s


# ------------------------------------------------------------------- report
def _paper_markdown(res: dict) -> str:
    lines = [
        "# Paper 000, Tables 6-7: mean tracking error (mm), rig beside paper",
        "",
        "Error = reference - actual of the tracked point C, against the emulator's truth, "
        "'paper' profile (ideal sensors and actuators, ODE3 at the control rate).",
        "",
    ]
    if res.get("seconds") is not None:
        lines += [
            f"Shortened run (--seconds {res['seconds']:g}): the means are over each path's first "
            f"{res['seconds']:g} s, not the paper's whole paths.",
            "",
        ]
    for case in res["cases"]:
        lines.append(
            f"## {case['path']}, {'with' if case['disturbance'] else 'without'} disturbance, AFC {case['afc']}"
        )
        lines.append("")
        lines.append("| axis | " + " | ".join(PAPER_SCHEMES) + " | ordering agrees |")
        lines.append("|---|" + "---|" * (len(PAPER_SCHEMES) + 1))
        for ax in ("x", "y"):
            cells = []
            for s in PAPER_SCHEMES:
                c = case["controllers"][s]
                flag = " (diverged)" if c["diverged"] else ""
                cells.append(f"{_fmt(c[f'mean_{ax}_mm'])}{flag} / {_fmt(case['paper'][f'mean_{ax}_mm'][s])}")
            lines.append(f"| {ax} rig / paper | " + " | ".join(cells) + f" | {case['ordering_agrees'][ax]} |")
        cells = [_fmt(case["controllers"][s]["mean_abs_mm"]) for s in PAPER_SCHEMES]
        lines.append("| mean abs (rig) | " + " | ".join(cells) + " | |")
        lines.append("")
        lines += [f"![{case['path']}]({Path(f).relative_to(Path(f).parent.parent)})" for f in case["figures"]]
        lines.append("")
    return "\n".join(lines)


def _thesis_markdown(res: dict) -> str:
    names = list(THESIS_SCHEMES.values())
    lines = [
        "# Thesis 001, Tables 5.5 and 5.10: average tracking error ATE %, rig beside thesis",
        "",
        "ATE % = |mean(actual) - mean(reference)| / |mean(reference)| * 100, sampled at whole seconds "
        "over the thesis's windows.",
        "",
    ]
    for case in res["cases"]:
        lines.append(
            f"## {case['path']}, {'with' if case['disturbance'] else 'without'} disturbance "
            f"(windows x {case['windows_s']['x']} s, y {case['windows_s']['y']} s)"
        )
        lines.append("")
        lines.append(
            "| | "
            + " | ".join(f"{n} ({case['controllers'][n]['thesis_name']})" for n in names)
            + " | ordering agrees |"
        )
        lines.append("|---|" + "---|" * (len(names) + 1))
        for ax, key in (("x", "ate_x_pct"), ("y", "ate_y_pct"), ("avg", "ate_pct")):
            cells = [f"{_fmt(case['controllers'][n][key])} / {_fmt(case['paper'][key][n])}" for n in names]
            lines.append(f"| {ax} rig / thesis | " + " | ".join(cells) + f" | {case['ordering_agrees'][ax]} |")
        cells = [_fmt(case["controllers"][n]["mean_abs_mm"]) for n in names]
        lines.append("| mean abs error, mm (rig) | " + " | ".join(cells) + " | |")
        lines.append("")
        lines += [f"![{case['path']}]({Path(f).relative_to(Path(f).parent.parent)})" for f in case["figures"]]
        lines.append("")
    return "\n".join(lines)


def main(args) -> int:
    thesis = args.paper == "wmr-thesis"
    out = Path(args.out or f"out/reproduce-{args.paper}")
    t0 = time.perf_counter()
    res = (
        reproduce_thesis(out, seconds=args.seconds)
        if thesis
        else reproduce_paper(out, algebraic=args.algebraic, seconds=args.seconds)
    )
    res["wall_s"] = time.perf_counter() - t0
    notes = Path(__file__).resolve().parents[2] / "docs" / "reproduction-wmr.md"
    tables = _thesis_markdown(res) if thesis else _paper_markdown(res)
    md = tables
    if notes.exists():
        md += "\n\n---\n\nWhy the numbers differ (docs/reproduction-wmr.md):\n\n" + notes.read_text()
    # a diverged PD under the paper's disturbance is part of the reproduction, not a failure
    return finish(out, res, md, args.json, args.paper, shown=tables)
