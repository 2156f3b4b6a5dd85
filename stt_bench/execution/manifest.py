"""Run manifests: everything needed to know how a result folder was produced."""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from stt_bench.results.store import ResultFileError, atomic_write_text

__all__ = ["VECTOR_FLAGS", "cpu_model", "cpu_summary", "cpu_vector_flags", "environment",
           "now_iso", "record_run"]


def now_iso() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _dist_version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def _cpuinfo() -> str:
    """Linux's /proc/cpuinfo ("" where there is none)."""
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


def cpu_model(cpuinfo: str | None = None) -> str:
    """The CPU model name (Linux /proc/cpuinfo), falling back to platform.processor()."""
    for line in (_cpuinfo() if cpuinfo is None else cpuinfo).splitlines():
        if line.lower().startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


#: the CPU flags that pick different kernels: hosts sold under one model name ("AMD EPYC")
#: differ in them, and with them in speed (2-3x at 1080p) and, for a tracker whose bf16 paths
#: run only where bf16 is native, in boxes
VECTOR_FLAGS = ("avx2", "fma", "avx512f", "avx512_vnni", "avx_vnni", "avx512_bf16", "amx_tile",
                "amx_bf16", "amx_int8")


def cpu_vector_flags(cpuinfo: str | None = None) -> list[str]:
    """The :data:`VECTOR_FLAGS` this CPU has (Linux /proc/cpuinfo; [] where it cannot tell)."""
    for line in (_cpuinfo() if cpuinfo is None else cpuinfo).splitlines():
        key, _, value = line.partition(":")
        if key.strip().lower() in ("flags", "features"):
            have = set(value.split())
            return [f for f in VECTOR_FLAGS if f in have]
    return []


def cpu_summary() -> str:
    """One line for a benchmark's header: the model name and its vector flags."""
    info = _cpuinfo()
    return f"{cpu_model(info)} [{' '.join(cpu_vector_flags(info)) or 'no flags read'}]"


def environment() -> dict[str, Any]:
    """Versions of the interpreter and numeric libraries, the CPU and the thread settings."""
    info = _cpuinfo()
    env: dict[str, Any] = {
        "stt_bench": _dist_version("stt-bench"),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_model(info),
        "cpu_flags": cpu_vector_flags(info),
        "cpu_count": os.cpu_count(),
        "numpy": _dist_version("numpy"),
        "opencv": None,
        "torch": None,
        "threads": {},
    }
    if "cv2" in sys.modules or _dist_version("opencv-contrib-python-headless"):
        import cv2

        env["opencv"] = cv2.__version__
        env["threads"]["opencv"] = cv2.getNumThreads()
    if "torch" in sys.modules:  # only report torch if something loaded it
        import torch

        env["torch"] = torch.__version__
        env["threads"]["torch"] = torch.get_num_threads()
        env["threads"]["torch_interop"] = torch.get_num_interop_threads()
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        if os.environ.get(var):
            env["threads"][var] = os.environ[var]
    return env


def record_run(path: Path, run: dict[str, Any]) -> None:
    """Append ``run`` to the manifest at ``path`` (a JSON object with a ``runs`` list).

    The top-level keys mirror the latest run so a reader can take ``run.json`` at face value;
    ``runs`` keeps the history of resumed runs into the same folder.
    """
    path = Path(path)
    history: list[dict[str, Any]] = []
    if path.is_file():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ResultFileError(f"{path}, line {exc.lineno}: manifest is not valid JSON "
                                  f"({exc.msg}); move it away to start a fresh run") from None
        runs = old.get("runs", []) if isinstance(old, dict) else None
        if not isinstance(runs, list):  # a hand-edited file: never .get() on a list
            raise ResultFileError(f"{path}: expected a JSON object whose \"runs\" is a list "
                                  "(the run manifest); move it away to start a fresh run")
        history = [r for r in runs if isinstance(r, dict)]
    if history and history[-1].get("run_id") == run.get("run_id"):
        history[-1] = run
    else:
        history.append(run)
    atomic_write_text(path, json.dumps({**run, "runs": history}, indent=2, default=str) + "\n")
