"""The benchmark scripts (``benchmarks/*.py``) as modules, for the tests of what they compute."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType


def load_benchmark(name: str) -> ModuleType:
    """``benchmarks/<name>.py`` imported once per session (as ``benchmarks_<name>``:
    dataclasses look their module up in ``sys.modules``), its folder on the path."""
    key = f"benchmarks_{name}"
    folder = Path(__file__).resolve().parents[1] / "benchmarks"
    if str(folder) not in sys.path:              # as when run as a script: its siblings import
        sys.path.append(str(folder))
    if key not in sys.modules:
        path = folder / f"{name}.py"
        spec = importlib.util.spec_from_file_location(key, path)
        sys.modules[key] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules[key])
    return sys.modules[key]
