"""Presets, the STT-layout writer, the checksum manifest and the regenerate-on-damage cache."""

from __future__ import annotations

import ast
import json
import os
import re
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from stt_synth import cache, store
from stt_synth.cache import ensure_preset, generate_preset, preset_cache_dir, preset_key
from stt_synth.presets import (
    FULL_TOOL_COUNTS,
    Preset,
    SequencePlan,
    get_preset,
)
from stt_synth.render import CHALLENGES, SceneConfig
from stt_synth.store import MANIFEST, load_generated, verify_manifest

from stt_bench.datasets.base import DatasetError


def tiny_preset(name: str = "tiny") -> Preset:
    def cfg(tool: str, subset: str, ch: tuple[str, ...]) -> SceneConfig:
        return SceneConfig(tool=tool, subset=subset, challenges=ch, n_frames=5, width=96,
                           height=64, render_scale=1.0, extra_instrument=False)

    return Preset(name, "tiny test preset", (
        SequencePlan("a", "train", cfg("grasper", "m2cai-tool-tracking", ("DEF", "SV")), 1),
        SequencePlan("b", "test", cfg("electrotome", "robot-assisted-tracking", ("IPR",)), 2),
    ))


@pytest.fixture()
def cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("STT_BENCH_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != ".verified"}


def test_written_preset_is_stt_layout_and_loads_back(cache_dir: Path) -> None:
    root = ensure_preset(tiny_preset())
    assert root.parent == cache_dir / "synthetic" and preset_key(tiny_preset()) in root.name
    seq_dir = root / "m2cai-tool-tracking" / "a"
    assert sorted(p.name for p in (seq_dir / "img").iterdir()) == [
        f"{i:04d}.jpg" for i in range(1, 6)]
    rows = (seq_dir / "groundtruth_rect.txt").read_text().splitlines()
    assert len(rows) == 5 and all(len(r.split(",")) == 4 for r in rows)
    assert (seq_dir / "attrs.txt").read_text() == "DEF, SV\n"
    header = (seq_dir / "frame_attributes.csv").read_text().splitlines()[0]
    assert header == ",".join(CHALLENGES)
    ds = load_generated(root)
    assert ds.names() == ["a", "b"] and ds.precision_threshold == 50.0
    assert ds.splits == {"train": ["a"], "test": ["b"]}
    assert ds.subsets == {"m2cai-tool-tracking": ["a"], "robot-assisted-tracking": ["b"]}
    seq = ds["a"]
    assert seq.attributes == ("DEF", "SV") and seq.image_size == (96, 64)
    assert set(seq.frame_attributes) == set(CHALLENGES)
    assert seq.frame(0).shape == (64, 96, 3)
    first = [float(v) for v in rows[0].split(",")]
    np.testing.assert_array_equal(seq.ground_truth[0], first)
    assert (seq.ground_truth[:, :2] >= 1).all()  # 1-based
    manifest = (root / MANIFEST).read_text().splitlines()
    listed = {line.split("  ", 1)[1] for line in manifest}
    assert listed == set(snapshot(root)) - {MANIFEST}


def test_generation_is_reproducible_byte_for_byte(cache_dir: Path, tmp_path: Path) -> None:
    a = snapshot(generate_preset(tiny_preset(), tmp_path / "one", progress=False))
    b = snapshot(cache.write_preset(tiny_preset(), tmp_path / "two", progress=False))
    assert a == b


def test_corrupt_file_is_detected_and_regenerated(cache_dir: Path) -> None:
    root = ensure_preset(tiny_preset())
    good = snapshot(root)
    frame = root / "robot-assisted-tracking" / "b" / "img" / "0003.jpg"
    data = bytearray(frame.read_bytes())
    data[len(data) // 2] ^= 0xFF  # same size, one flipped byte
    frame.write_bytes(bytes(data))
    assert "checksum" in verify_manifest(root)
    with pytest.raises(DatasetError, match="not a complete synthetic preset"):
        load_generated(root)
    again = ensure_preset(tiny_preset())
    assert again == root and snapshot(root) == good


def test_corruption_behind_an_unchanged_mtime_is_caught_by_a_full_check(cache_dir: Path
                                                                          ) -> None:
    root = ensure_preset(tiny_preset())
    gt = root / "m2cai-tool-tracking" / "a" / "groundtruth_rect.txt"
    st = gt.stat()
    text = gt.read_text()
    gt.write_text(text.replace("1", "2", 1).ljust(len(text))[: len(text)])
    os.utime(gt, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert verify_manifest(root, full=True) is not None


def test_half_written_cache_is_never_used(cache_dir: Path) -> None:
    root = ensure_preset(tiny_preset())
    good = snapshot(root)
    (root / MANIFEST).unlink()  # as if generation died before its last step
    (root / "m2cai-tool-tracking" / "a" / "img" / "0005.jpg").unlink()
    assert "missing" in verify_manifest(root)
    assert snapshot(ensure_preset(tiny_preset())) == good
    # a leftover private folder from a killed run is ignored and does not block
    (root.parent / f".{root.name}.123.abc.partial").mkdir()
    assert ensure_preset(tiny_preset()) == root


def test_missing_listed_file_and_bad_manifest_lines(cache_dir: Path) -> None:
    root = ensure_preset(tiny_preset())
    (root / "robot-assisted-tracking" / "b" / "meta.json").unlink()
    assert "listed in" in verify_manifest(root)
    (root / MANIFEST).write_text("nonsense\n")
    assert "line 1" in verify_manifest(root)


def test_generator_version_is_part_of_the_key(monkeypatch: pytest.MonkeyPatch) -> None:
    before = preset_key(tiny_preset())
    monkeypatch.setattr(cache, "GENERATOR_VERSION", "999")
    assert preset_key(tiny_preset()) != before
    assert preset_key(tiny_preset("other")) != preset_key(tiny_preset())


def test_generate_refuses_a_non_empty_folder_but_accepts_its_own_output(cache_dir: Path,
                                                                         tmp_path: Path) -> None:
    out = tmp_path / "out"
    generate_preset(tiny_preset(), out, progress=False)
    assert generate_preset(tiny_preset(), out, progress=False) == out  # already there
    other = tmp_path / "busy"
    other.mkdir()
    (other / "x.txt").write_text("mine")
    with pytest.raises(DatasetError, match="not empty"):
        generate_preset(tiny_preset(), other, progress=False)
    with pytest.raises(DatasetError, match="unknown synthetic preset"):
        generate_preset("nope", tmp_path / "n", progress=False)
    info = json.loads((out / "dataset.json").read_text())
    assert info["key"] == preset_key(tiny_preset())


def test_generate_copies_a_valid_cache(cache_dir: Path, tmp_path: Path) -> None:
    root = ensure_preset(tiny_preset())
    out = generate_preset(tiny_preset(), tmp_path / "copy", progress=False)
    assert snapshot(out) == snapshot(root)
    assert preset_cache_dir(tiny_preset()) == root


def test_default_preset_size() -> None:
    p = get_preset("stt-synth")
    assert len(p.sequences) == 8 and all(s.split == "test" for s in p.sequences)
    assert all(80 <= s.config.n_frames <= 100 for s in p.sequences)
    assert p.n_frames == 718 and p.precision_threshold == 50.0
    assert {(s.config.width, s.config.height) for s in p.sequences} == {(1920, 1080)}
    for code in CHALLENGES:
        assert sum(code in s.config.challenges for s in p.sequences) >= 3
    subsets = {s.config.subset for s in p.sequences}
    assert subsets == {"m2cai-tool-tracking", "robot-assisted-tracking"}


def test_full_preset_mirrors_table_1() -> None:
    p = get_preset("stt-synth-full")
    train = [s for s in p.sequences if s.split == "train"]
    test = [s for s in p.sequences if s.split == "test"]
    assert len(train) == 28 and len(test) == 17 and p.n_frames == 22591
    assert {(s.config.width, s.config.height) for s in p.sequences} == {(1920, 1080)}
    assert not {s.seed for s in train} & {s.seed for s in test}
    assert len({s.name for s in p.sequences}) == 45
    for subset, tools in FULL_TOOL_COUNTS.items():
        for tool, (n_train, n_test) in tools.items():
            assert sum(s.config.tool == tool and s.config.subset == subset for s in train) \
                == n_train
            assert sum(s.config.tool == tool and s.config.subset == subset for s in test) \
                == n_test
    for code in CHALLENGES:
        assert sum(code in s.config.challenges for s in test) >= 3, code
    assert p == get_preset("stt-synth-full")  # deterministic definition


def test_plugin_contributes_the_three_datasets() -> None:
    from stt_bench.registry import Registry

    reg = Registry(["stt_synth.plugin"], entry_point_plugins=False,
                   env=False)
    specs = reg.datasets()
    assert {"stt-synth", "stt-synth-full", "stt-stills"} <= set(specs)
    assert specs["stt-synth"].precision_threshold == 50.0
    assert not specs["stt-synth"].needs_root


def test_the_stt_layout_loader_reads_a_generated_preset(cache_dir: Path, tmp_path: Path
                                                        ) -> None:
    stt = pytest.importorskip("stt_bench.datasets.stt")
    out = generate_preset(tiny_preset(), tmp_path / "stt", progress=False)
    ours = load_generated(out)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # it notes that 96x64 is not STT's 1920x1080
        theirs = stt.load_stt(out)
    assert sorted(theirs.names()) == sorted(ours.names())
    for seq in ours:
        other = theirs[seq.name]
        np.testing.assert_array_equal(other.ground_truth, seq.ground_truth)
        assert set(other.attributes) == set(seq.attributes)
        for code, flags in seq.frame_attributes.items():
            np.testing.assert_array_equal(other.frame_attributes[code], flags)


def test_plugin_loads_a_generated_root(cache_dir: Path, tmp_path: Path) -> None:
    from stt_synth.plugin import stt_bench_datasets

    out = generate_preset(tiny_preset(), tmp_path / "given", progress=False)
    spec = next(s for s in stt_bench_datasets() if s.name == "stt-synth")
    ds = spec.load(out)
    assert ds.names() == ["a", "b"] and ds.root == out


def test_package_exports_are_lazy_and_point_at_the_implementations() -> None:
    import stt_synth as synthetic

    assert synthetic.generate_preset is generate_preset
    assert synthetic.get_preset is get_preset
    with pytest.raises(AttributeError):
        _ = synthetic.no_such_name


# --- the source digest in the cache key -----------------------------------------------------


def _package_copy(dest: Path, edit: dict[str, Callable[[str], str]] | None = None) -> Path:
    """The generator's source files copied to ``dest``, each passed through ``edit[name]``."""
    here = Path(store.__file__).parent
    dest.mkdir()
    for name in store.SOURCES:
        text = (here / name).read_text()
        (dest / name).write_text((edit or {}).get(name, lambda t: t)(text))
    return dest


def _as_before_the_move(text: str) -> str:
    """Imports as they read in stt_bench/datasets/synthetic, reordered and re-wrapped."""
    text = re.sub(r"^(\s*from )stt_synth\.", r"\1stt_bench.datasets.synthetic.", text,
                  flags=re.M)
    return text.replace("import hashlib\nimport json\n", "import json\n\nimport hashlib\n")


def test_an_import_only_change_keeps_the_source_digest(tmp_path: Path) -> None:
    assert store.source_digest(_package_copy(tmp_path / "same")) == store.source_digest()
    moved = _package_copy(tmp_path / "moved", {n: _as_before_the_move for n in store.SOURCES})
    assert (moved / "cache.py").read_text() != (tmp_path / "same" / "cache.py").read_text()
    assert store.source_digest(moved) == store.source_digest()


def test_a_code_change_changes_the_source_digest(tmp_path: Path) -> None:
    edited = _package_copy(tmp_path / "edited", {
        "render.py": lambda t: t.replace('CHALLENGES = ("IV",', 'CHALLENGES = ("IV", "XX",')})
    assert store.source_digest(edited) != store.source_digest()


def test_only_import_statements_are_left_out_of_the_digest() -> None:
    strip = store.code_without_imports
    src = (b"from a import (\n    b,\n    c,\n)\nimport d\n\n\ndef f():\n    import e\n"
           b"    return 1\n")
    other = (b"import d\nfrom z.a import (b,\n                 c)\n\ndef f():\n"
             b"    from x import e\n    return 1\n")
    assert strip(src) == strip(other) == b"def f():\n    return 1\n"
    assert strip(src.replace(b"return 1", b"return 2")) != strip(src)
    # a statement sharing a line with an import still counts
    assert strip(b"import os; X = 1\n") != strip(b"import os; X = 2\n")
    assert strip(b"x = 'import y'\n") == b"x = 'import y'\n"  # text in a string is code


def test_the_generator_modules_import_each_other_without_a_circle() -> None:
    here = Path(store.__file__).parent
    graph: dict[str, set[str]] = {}
    for path in here.glob("*.py"):
        tree = ast.parse(path.read_text())
        graph[path.stem] = {n.module.split(".")[1] for n in ast.walk(tree)
                            if isinstance(n, ast.ImportFrom) and n.module
                            and n.module.startswith("stt_synth.")}
    state: dict[str, int] = {}

    def visit(mod: str, path: tuple[str, ...]) -> None:  # depth-first, lazy imports included
        if state.get(mod) == 2:
            return
        assert state.get(mod) != 1, f"import circle: {' -> '.join((*path, mod))}"
        state[mod] = 1
        for dep in graph.get(mod, ()):
            visit(dep, (*path, mod))
        state[mod] = 2

    for mod in graph:
        visit(mod, ())
    assert "cache" not in graph["stills"] and "stills" not in graph["store"]


def test_dataset_generate_is_the_plugins_own_action(cache_dir: Path, tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from stt_bench.cli.app import main

    monkeypatch.setattr(cache, "get_preset", lambda name: tiny_preset(name))
    out = tmp_path / "gen"
    assert main(["dataset", "generate", "tiny", "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().out == f"wrote tiny in STT layout to {out}\n"
    assert load_generated(out).names() == ["a", "b"]
    with pytest.raises(SystemExit):
        main(["dataset", "generate", "--help"])
    assert "--out DIR" in capsys.readouterr().out
