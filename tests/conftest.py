"""Shared fixtures of the core tests: the toy plugin and a generated dataset root."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
TOY_PLUGIN = TESTS / "plugins" / "toy_plugin.py"


@pytest.fixture(scope="session")
def toy_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder the toy dataset generates its sequences into (once per session)."""
    return tmp_path_factory.mktemp("toy-data")


@pytest.fixture(scope="session")
def toy_registry():
    from stt_bench.registry import Registry

    return Registry([str(TOY_PLUGIN)], entry_point_plugins=False, env=False)


def run_cli(*args: str, env: dict[str, str] | None = None,
            timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``python -m stt_bench ARGS`` in a subprocess (for kill, exit-status and env tests)."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "stt_bench", *args], capture_output=True,
                          text=True, timeout=timeout, env=full_env, cwd=REPO)


def benchmark_module(name: str) -> ModuleType:
    """``benchmarks/NAME.py`` imported as a module (the folder is not a package)."""
    spec = importlib.util.spec_from_file_location(name, REPO / "benchmarks" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
