"""Benchmark scripts are not package modules: tests load them by path, once each."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
if str(BENCHMARKS) not in sys.path:  # their shared script_args, as the scripts reach it
    sys.path.insert(0, str(BENCHMARKS))


def load_script(script: str, name: str) -> ModuleType:
    """``benchmarks/<group>/<script>`` (``script`` may name its group, or the file alone)
    as the module ``name`` (kept in sys.modules: dataclasses look their module up there).
    Its folder goes on sys.path, as running a script puts it (some scripts import their
    siblings), and so does benchmarks/ (their script_args)."""
    path = BENCHMARKS / script
    if not path.exists():
        (path,) = BENCHMARKS.glob(f"*/{script}")
    for folder in (BENCHMARKS, path.parent):
        if str(folder) not in sys.path:
            sys.path.insert(0, str(folder))
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]
