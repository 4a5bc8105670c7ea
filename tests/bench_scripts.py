"""Benchmark scripts loaded as modules, for the tests that call their functions and ``main`` in-process."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load_script(name: str) -> ModuleType:
    """``benchmarks/<name>.py`` as a module (its ``if __name__ == "__main__"`` block not run)."""
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_main(module: ModuleType, monkeypatch, *args: str) -> int:
    """The exit status of ``module.main()`` run with ``args`` as its command line (returned or raised)."""
    monkeypatch.setattr(sys, "argv", [module.__file__, *args])
    try:
        code = module.main()
    except SystemExit as exc:
        code = exc.code
    return int(code or 0)
