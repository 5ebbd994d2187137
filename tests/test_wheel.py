"""The wheel works outside the repository: built from a clean copy of the sources, installed
in a new virtual environment (the locked dependencies from uv's cache, offline, as ``uv
sync`` left it), and run from a folder that is not a checkout: ``rig --version``, ``rig
check`` and ``rig demo`` find the bundled scenarios in the install, and so does every
other file the rig reads at run time (the EDS, the fault campaign, the Foxglove layouts)."""

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
#: the packages the wheel holds (pyproject's packages.find), copied with their data
PACKAGES = [p.rstrip("*") for p in PROJECT["tool"]["setuptools"]["packages"]["find"]["include"]]
TIMEOUT_S = 300  #: a step's bound; the whole test takes about 30 s on two idle cores

#: what the installed rig reports of its data files: each must be inside the install
FOUND = """
import json
from dashboards.foxglove.layout import HERE
from drivers.can.eds import SHIPPED_EDS, load_drive_eds
from rig.campaign.schema import DEFAULT_FILE, load_campaign
from rig.robots.layouts import layouts
from rig.scenario.wmr import SCENARIO_DIR
import rig

load_drive_eds(SHIPPED_EDS)  # parsed and checked, as rig emulate and the CAN master do
campaign = load_campaign()
print(json.dumps({
    "rig": rig.__file__, "scenarios": str(SCENARIO_DIR), "eds": str(SHIPPED_EDS),
    "campaign": str(DEFAULT_FILE), "entries": len(campaign.entry),
    "layouts": [str(p) for p in layouts().values()], "layouts_dir": str(HERE),
}))
"""


def _uv() -> str:
    uv = os.environ.get("UV") or shutil.which("uv")  # uv run sets $UV to itself
    if not uv:
        pytest.fail("uv is not found ($UV, PATH): the project installs with it (README)")
    return uv


def _run(cmd: list, cwd: Path, env: dict) -> str:
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))}: exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def _clean_copy(dest: Path) -> Path:
    """The project's sources (pyproject's packages, with their data) and lock, no build
    leftovers, in ``dest``."""
    dest.mkdir()
    for f in ("pyproject.toml", "README.md", "uv.lock"):
        shutil.copy2(ROOT / f, dest / f)
    junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    for package in PACKAGES:
        shutil.copytree(ROOT / package, dest / package, ignore=junk)
    return dest


@pytest.mark.subprocess
@pytest.mark.slow
def test_the_wheel_installed_in_a_new_venv_runs_rig_check_and_demo_from_elsewhere(tmp_path):
    uv = _uv()
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "UV_PROJECT_ENVIRONMENT")}
    src = _clean_copy(tmp_path / "src")
    _run([uv, "build", "--offline", "--wheel", "--out-dir", tmp_path / "dist", src], src, env)
    (wheel,) = (tmp_path / "dist").glob("afc_rig-*.whl")

    # every data file of the packages is in the wheel (a pattern that misses one fails here)
    names = set(zipfile.ZipFile(wheel).namelist())
    data = [p.relative_to(src).as_posix() for pkg in PACKAGES for p in (src / pkg).rglob("*") if p.is_file()]
    data = [p for p in data if not p.endswith(".py")]
    assert any(p.startswith("rig/scenarios/checks/") for p in data) and "drivers/can/afc-rig-drive.eds" in data
    assert [p for p in data if p not in names] == []

    venv = tmp_path / "venv"
    base = getattr(sys, "_base_executable", sys.executable)
    sync = [uv, "sync", "--offline", "--frozen", "--no-dev", "--no-install-project", "--python", base]
    _run(sync, src, {**env, "UV_PROJECT_ENVIRONMENT": str(venv)})
    _run([uv, "pip", "install", "--offline", "--no-deps", "--python", venv / "bin" / "python", wheel], src, env)
    shutil.rmtree(src)  # nothing of the sources is left to be found
    work = tmp_path / "elsewhere"
    work.mkdir()
    rig, site = venv / "bin" / "rig", venv / "lib"

    assert _run([rig, "--version"], work, env).strip().endswith(PROJECT["project"]["version"])

    found = json.loads(_run([venv / "bin" / "python", "-c", FOUND], work, env))
    for key in ("rig", "scenarios", "eds", "campaign", "layouts_dir", *found["layouts"]):
        path = Path(found.get(key, key))
        assert path.is_relative_to(site) and path.exists(), f"{key}: {path}"
    assert found["entries"] > 0 and len(found["layouts"]) == 3

    checked = _run([rig, "check", "checks/stale"], work, env)  # a bundled scenario, by its name
    stale = Path(found["scenarios"]) / "checks" / "stale.toml"
    assert checked.startswith("PASS") and f"({stale}," in checked, checked

    shown = _run([rig, "demo", "--no-telemetry", "--duration", "2", "--out", "demo"], work, env)
    result = json.loads((work / "demo" / "results.json").read_text())
    assert "rig demo: demo-zigzag" in shown and result["scenario"] == "demo-zigzag"
    assert sorted(result["controllers"]) == ["PD", "PD-AFC-LS-QC"]
    for c in result["controllers"].values():  # both ran the 2 s asked, at 1 kHz, without a fault
        assert not c["diverged"] and c["rejected"] == 0 and c["faults"] == [] and abs(c["simulated_s"] - 2.0) < 2e-3
    assert result["figures"] and all((work / f).is_file() for f in result["figures"])
