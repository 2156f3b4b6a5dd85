"""The plugin contract holds: plugins and the examples reach the core only through ``stt_bench``
and ``stt_bench.contract`` (whose names stay put when the core moves), no plugin leans on
another plugin's private names, and the contract's small helpers mean what they say."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stt_bench
import stt_bench.contract as contract
from stt_bench.boxes import invalid
from tests.conftest import REPO

ROOTS = (REPO / "plugins", REPO / "docs" / "examples")
ALLOWED = {"stt_bench", "stt_bench.contract"}
CORE_SUBMODULES = {p.stem for p in (REPO / "stt_bench").iterdir()
                   if p.suffix == ".py" or (p / "__init__.py").is_file()} - {"__init__"}


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _top_package(path: Path) -> str | None:
    """The outermost package holding ``path`` (a folder with ``__init__.py``), if any."""
    top = None
    for parent in path.parents:
        if not (parent / "__init__.py").is_file():
            break
        top = parent.name
    return top


def _sources() -> list[Path]:
    return sorted(p for root in ROOTS for p in root.rglob("*.py"))


def _packages() -> set[str]:
    return {pkg for p in _sources() if (pkg := _top_package(p)) is not None}


def import_problems(source: str, where: str, own: str | None,
                    packages: set[str]) -> list[str]:
    """``where:line: what`` for each import of ``source`` that breaks the contract: a core
    module other than ``stt_bench`` / ``stt_bench.contract``, a private core name, or a
    private name (or module) of a plugin package other than ``own``. Every import counts,
    also those inside functions and ``importlib.import_module("...")`` with a literal."""
    problems: list[str] = []

    def check_module(module: str, names: list[str], line: int) -> None:
        top = module.partition(".")[0]
        if top == "stt_bench":
            if module not in ALLOWED:
                problems.append(f"{where}:{line}: imports {module}; plugins import stt_bench "
                                "or stt_bench.contract only")
            for name in names:
                if module == "stt_bench" and name in CORE_SUBMODULES - {"contract"}:
                    problems.append(f"{where}:{line}: imports the core module stt_bench.{name}"
                                    "; plugins import stt_bench or stt_bench.contract only")
                elif _private(name):
                    problems.append(f"{where}:{line}: imports the private {module}.{name}")
        elif top in packages and top != own:
            parts = module.split(".")[1:]
            for name in [p for p in parts if _private(p)] + [n for n in names if _private(n)]:
                problems.append(f"{where}:{line}: imports {name} of {module}, private to the "
                                f"plugin {top}; make it public there")

    for node in ast.walk(ast.parse(source, filename=where)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                check_module(alias.name, [], node.lineno)
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            check_module(node.module, [a.name for a in node.names], node.lineno)
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and (getattr(node.func, "attr", None) == "import_module"
                   or getattr(node.func, "id", None) in ("import_module", "__import__"))):
            check_module(node.args[0].value, [], node.lineno)
    return problems


def test_plugins_import_only_the_contract() -> None:
    packages = _packages()
    files = _sources()
    assert len(files) > 40 and {"stt_dsst", "stt_eco", "stt_trax", "stt_ncc"} <= packages
    problems = [problem for path in files
                for problem in import_problems(path.read_text(), str(path.relative_to(REPO)),
                                               _top_package(path), packages)]
    assert not problems, "\n".join(problems)


def test_the_checker_sees_what_it_forbids() -> None:
    source = (
        "import stt_bench\n"
        "from stt_bench import Tracker, contract\n"
        "from stt_bench.contract import initial_box\n"
        "from stt_dsst.fdsst import upsample_1d\n"
        "from stt_eco.tracker import _own_private\n"
        "from stt_bench.boxes import iou\n"                       # 6
        "def f():\n"
        "    import stt_bench.execution.loop\n"                   # 8
        "    from stt_bench import boxes, _hidden\n"              # 9 (twice)
        "    from stt_dsst.fdsst import _top, __version__\n"      # 10
        "    from stt_dsst._impl import thing\n"                  # 11
        "    importlib.import_module('stt_bench.registry')\n"     # 12
        "from stt_bench.contract.tracker import Tracker\n"        # 13
    )
    problems = import_problems(source, "x.py", "stt_eco", {"stt_dsst", "stt_eco"})
    lines = [int(p.split(":")[1]) for p in problems]
    assert sorted(lines) == [6, 8, 9, 9, 10, 11, 12, 13], problems
    assert any("private to the plugin stt_dsst" in p for p in problems)


def test_contract_names_resolve_to_their_definitions() -> None:
    from stt_bench.contract.tracker import Tracker
    from stt_bench.execution.loop import track_frames
    from stt_bench.experiments.base import Experiment

    assert len(set(contract.__all__)) == len(contract.__all__)
    values = {name: getattr(contract, name) for name in contract.__all__}
    assert values["Tracker"] is Tracker and values["track_frames"] is track_frames
    assert values["Experiment"] is Experiment
    assert set(contract.__all__) <= set(dir(contract))
    shared = set(stt_bench.__all__) & set(contract.__all__)
    assert {"Tracker", "TrackerSpec", "DatasetSpec", "hookimpl"} <= shared
    assert all(getattr(stt_bench, n) is values[n] for n in shared)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        contract.nothing  # noqa: B018


def test_importing_the_contract_stays_light() -> None:
    """The layers above the contract load on first use only (else: an import cycle)."""
    code = ("import sys, stt_bench.contract as c\n"
            "print(sorted((set(c._LAZY.values()) | {'argparse', 'cv2', 'torch'})"
            " & set(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO).stdout.strip()
    assert out == "[]"


class _Closing:
    def __init__(self) -> None:
        self.closed = 0

    def close(self) -> None:
        self.closed += 1


class _Plain(contract.Tracker):
    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        pass

    def update(self, image: np.ndarray) -> np.ndarray:
        return np.zeros(4)


def test_close_tracker_closes_what_can_be_closed() -> None:
    closing = _Closing()
    contract.close_tracker(closing)
    assert closing.closed == 1
    contract.close_tracker(None)
    contract.close_tracker(object())  # a duck-typed tracker without close
    contract.close_tracker(type("NotCallable", (), {"close": 3})())
    plain = _Plain()
    assert plain.reported_time is None
    contract.close_tracker(plain)  # Tracker.close: a no-op by default


@pytest.mark.parametrize(("box", "valid"), [
    ([1, 2, 3, 4], True), (np.array([[0.5, 0, 1e-9, 2]]), True), ((1, 2, 0, 4), False),
    ([1, 2, 3, -1], False), ([np.nan, 2, 3, 4], False), ([1, 2, np.inf, 4], False),
    ([1, 2, 3], False), ("lost", False), (None, False), ([[1, 2], [3]], False)])
def test_valid_box(box: object, valid: bool) -> None:
    assert contract.valid_box(box) is valid
    if np.asarray(box, dtype=object).size == 4 and not isinstance(box, str):
        assert valid == (not invalid(np.asarray(box, dtype=np.float64).reshape(1, 4))[0])


def test_initial_box_names_the_tracker() -> None:
    assert contract.initial_box([1, 2, 3, 4], "t").dtype == np.float64
    with pytest.raises(ValueError, match=r"^t: expected an initial box .* got \[1.0, 2.0, 0.0"):
        contract.initial_box([1, 2, 0, 4], "t")
    with pytest.raises(ValueError, match="^t: expected an initial box .* got lost$"):
        contract.initial_box("lost", "t")


def test_as_box_reads_every_update_result() -> None:
    box, conf = contract.as_box((np.ones(4), 0.5))
    assert box.tolist() == [1.0] * 4 and conf == 0.5
    box, conf = contract.as_box([[1, 2, 3, 4]], 0)
    assert box.shape == (4,) and np.isnan(conf)
    with pytest.raises(TypeError, match=r"^update\(\) returned \(3,\) values; expected a box"):
        contract.as_box((1.0, 2.0, 3.0))
    with pytest.raises(TypeError, match=r"^update\(\) on frame 7 returned 'lost'"):
        contract.as_box("lost", 6)
