"""Controllers from outside the rig, named ``module:Class`` (an importable module, or a
``.py`` file's path, then the class): in a scenario's ``run.controller`` or on the
command line (``--controller``), checked when the scenario loads. The class is built as
``Class(config, pose0)`` (``config``: the scenario's ``ControllerConfig``; ``pose0``: the
start pose x, y, phi) and runs behind the rig's ``Guard`` (``controller.contract.Guarded``).
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

from controller.contract import Guarded
from controller.wmr.schemes import SCHEME_NAMES, Controller, ControllerConfig, WmrDiagnostics

_NAN2 = (float("nan"), float("nan"))
#: what the rig records of a controller that keeps no diagnostics of its own
NO_DIAGNOSTICS = WmrDiagnostics((float("nan"),) * 6, _NAN2, _NAN2, _NAN2, _NAN2, _NAN2, _NAN2)


def is_plugin(name) -> bool:
    return isinstance(name, type) or (isinstance(name, str) and ":" in name)


def _from_file(path: Path):
    """A ``.py`` file as a module, imported once per process (keyed by its resolved path)."""
    key = f"rig_plugin:{path.resolve()}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, path.resolve())
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        sys.modules[key] = module  # only once it imported whole
    return sys.modules[key]


def controller_class(spec: str) -> type:
    """The class ``module:Class`` names; ``ValueError`` says what is wrong."""
    module_name, _, cls_name = spec.rpartition(":")
    if not module_name or not cls_name:
        raise ValueError("expected module:Class (a module or a .py file, then the class)")
    if module_name.endswith(".py") and not Path(module_name).is_file():
        raise ValueError(f"no file {module_name}")
    try:
        module = _from_file(Path(module_name)) if module_name.endswith(".py") else importlib.import_module(module_name)
    except Exception as exc:  # the user's module failed to import: say so in one line
        raise ValueError(f"cannot import {module_name}: {type(exc).__name__}: {exc}") from None
    cls = getattr(module, cls_name, None)
    if not isinstance(cls, type):
        raise ValueError(f"{module_name} has no class {cls_name}")
    if not callable(getattr(cls, "step", None)):
        raise ValueError(f"{spec} has no step(measurement, reference) method")
    return cls


def controller_name(name) -> str:
    """How a run names its controller: a scheme's name, or ``module:Class``."""
    return f"{name.__module__}:{name.__qualname__}" if isinstance(name, type) else name


def make_controller(name, config: ControllerConfig, pose0):
    """The controller a run steps: one of the rig's schemes by name, or a class from
    outside (``module:Class`` or the class itself) behind the ``Guard``."""
    if not is_plugin(name):
        return Controller(name, config, pose0)
    cls = name if isinstance(name, type) else controller_class(name)
    return Guarded(cls(config, pose0), controller_name(name), NO_DIAGNOSTICS)


def check_controller(name: str) -> str | None:
    """Why ``name`` names no controller (None: it does)."""
    if is_plugin(name):
        try:
            controller_class(name)
        except ValueError as exc:
            return str(exc)
        return None
    return None if name in SCHEME_NAMES else f"expected one of {', '.join(SCHEME_NAMES)}, or module:Class"
