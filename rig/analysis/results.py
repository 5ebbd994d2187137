"""Writing run results: JSON that is always valid (finite numbers) and the plots."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def finite(obj):
    """Recursively replace non-finite floats so the JSON is strict and parseable."""
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(path: Path, obj) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(finite(obj), indent=2, allow_nan=False) + "\n")
    return path


def dumps(obj) -> str:
    return json.dumps(finite(obj), indent=2, allow_nan=False)
