"""Root resolution, datasets.toml, the built-in datasets plugin and `list datasets` rows."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

import stt_bench
from stt_bench.datasets import builtin
from stt_bench.datasets.base import DatasetError
from stt_bench.datasets.config import (
    BUILTIN,
    config_path,
    load_config,
    require_root,
    resolve_root,
)
from stt_bench.datasets.listing import describe_datasets
from stt_bench.registry import Registry
from tests.test_datasets_otb import write_seq
from tests.test_datasets_vot_stt import write_vot


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("STT_BENCH_CONFIG", raising=False)
    monkeypatch.delenv("STT_BENCH_DATA", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))


def registry() -> Registry:
    return Registry(["stt_bench.datasets.builtin"], entry_point_plugins=False, env=False)


def write_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, text: str) -> Path:
    path = tmp_path / "conf" / "datasets.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    monkeypatch.setenv("STT_BENCH_CONFIG", str(path))
    return path


# --- config file --------------------------------------------------------------------------


def test_config_path_default_and_override(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert config_path() == tmp_path / "xdg" / "stt-bench" / "datasets.toml"
    monkeypatch.delenv("XDG_CONFIG_HOME")
    assert config_path() == Path.home() / ".config" / "stt-bench" / "datasets.toml"
    monkeypatch.setenv("STT_BENCH_CONFIG", str(tmp_path / "x.toml"))
    assert config_path() == tmp_path / "x.toml"


def test_missing_default_config_is_empty_but_a_named_one_is_an_error(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert load_config() == {}
    monkeypatch.setenv("STT_BENCH_CONFIG", str(tmp_path / "nope.toml"))
    with pytest.raises(DatasetError, match=r"nope\.toml: dataset config file does not exist"):
        load_config()


def test_config_entries(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_config(tmp_path, monkeypatch, '''
[otb]
root = "/data/OTB100"

[my-endovis]
layout = "otb"
root = "endovis"            # relative to this file
precision_threshold = 30
attributes = "table.csv"
description = "EndoVis"

[surg]
layout = "stt"
root = "~/surg"
''')
    entries = load_config()
    assert entries["otb"].layout == "otb" and entries["otb"].root == Path("/data/OTB100")
    assert entries["otb"].threshold == 20.0
    mine = entries["my-endovis"]
    assert mine.root == path.parent / "endovis"
    assert mine.threshold == 30.0 and mine.attributes == Path("table.csv")
    assert entries["surg"].threshold == 50.0
    assert entries["surg"].root == Path.home() / "surg"


@pytest.mark.parametrize(("text", "words"), [
    ("[a]\nlayout = \"otb\"\nroot = \n", "invalid TOML"),
    ("[a]\nlayout = \"otb\"\nrot = \"x\"\n", "[a]: unknown key 'rot'"),
    ("[a]\nlayout = \"kitti\"\n", "[a]: layout 'kitti'"),
    ("[a]\nroot = \"x\"\n", "[a]: no layout"),
    ("[a]\nlayout = \"otb\"\nprecision_threshold = -3\n", "precision_threshold = -3"),
    ("[a]\nlayout = \"otb\"\nroot = 5\n", "root = 5; expected a string"),
    ("[otb]\nlayout = \"vot\"\n", "built-in dataset 'otb' has layout 'otb'"),
    ("a = 3\n", "'a' must be a table"),
])
def test_config_errors_name_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                     text: str, words: str) -> None:
    path = write_config(tmp_path, monkeypatch, text)
    with pytest.raises(DatasetError) as err:
        load_config()
    assert str(err.value).startswith(f"{path}:")
    assert words in str(err.value)


def test_invalid_toml_message_has_the_line(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    write_config(tmp_path, monkeypatch, '[a]\nlayout = "otb"\nroot = \n')
    with pytest.raises(DatasetError, match="line 3"):
        load_config()


# --- root resolution ----------------------------------------------------------------------


def test_root_precedence(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = tmp_path / "data"
    (data / "otb").mkdir(parents=True)
    (data / "VOT").mkdir()
    monkeypatch.setenv("STT_BENCH_DATA", str(data))
    assert resolve_root("otb").path == data / "otb"
    assert resolve_root("otb").origin == "STT_BENCH_DATA"
    assert resolve_root("vot").path == data / "VOT"  # case-insensitive match
    assert resolve_root("stt").path is None and "no subfolder 'stt'" in resolve_root("stt").problem
    write_config(tmp_path, monkeypatch, '[otb]\nroot = "/from/config"\n')
    assert resolve_root("otb").path == Path("/from/config")
    assert resolve_root("otb").origin.startswith("config ")
    assert resolve_root("otb", tmp_path / "explicit").path == tmp_path / "explicit"
    assert resolve_root("otb", tmp_path / "explicit").origin == "--root"


def test_require_root_says_every_way(tmp_path: Path) -> None:
    with pytest.raises(DatasetError) as err:
        require_root("stt")
    msg = str(err.value)
    assert "--root DIR" in msg and "datasets.toml" in msg and "STT_BENCH_DATA" in msg


# --- the plugin ---------------------------------------------------------------------------


def test_builtin_plugin_contributes_otb_stt_vot_and_config_entries(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write_seq(tmp_path / "endo", "clip1", 3, frames=range(1, 4))
    write_config(tmp_path, monkeypatch, f'''
[my-endovis]
layout = "otb"
root = "{tmp_path / 'endo'}"
precision_threshold = 30
''')
    specs = {s.name: s for s in builtin.stt_bench_datasets()}
    assert set(specs) == {*BUILTIN, "my-endovis"}
    assert specs["stt"].precision_threshold == 50.0
    assert specs["otb"].precision_threshold == specs["vot"].precision_threshold == 20.0
    assert specs["my-endovis"].precision_threshold == 30.0
    reg = registry()
    assert reg.datasets()["my-endovis"].source == "stt_bench.datasets.builtin"
    ds = reg.load_dataset("my-endovis")
    assert ds.names() == ["clip1"] and ds.precision_threshold == 30.0 and ds.name == "my-endovis"


def test_load_through_registry_with_each_root_source(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    write_seq(tmp_path / "a", "s1", 2, frames=range(1, 3))
    write_vot(tmp_path / "data" / "vot", "v1", ["1,2,3,4"])
    reg = registry()
    assert reg.load_dataset("otb", tmp_path / "a").names() == ["s1"]
    monkeypatch.setenv("STT_BENCH_DATA", str(tmp_path / "data"))
    assert reg.load_dataset("vot").names() == ["v1"]
    with pytest.raises(DatasetError, match="dataset 'otb' needs a root folder"):
        reg.load_dataset("otb")
    write_config(tmp_path, monkeypatch, f'[otb]\nroot = "{tmp_path / "a"}"\n')
    assert reg.load_dataset("otb").names() == ["s1"]


def test_load_dataset_public_api(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write_seq(tmp_path, "s1", 2, frames=range(1, 3))
    monkeypatch.setattr("stt_bench.registry._default", registry())
    assert stt_bench.load_dataset("otb", tmp_path).names() == ["s1"]


def test_broken_config_keeps_the_builtins(tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_config(tmp_path, monkeypatch, "[x\n")
    reg = registry()
    assert set(reg.datasets()) == set(BUILTIN) and reg.problems == []
    with pytest.raises(DatasetError, match=f"{path}: invalid TOML"):
        reg.load_dataset("otb", tmp_path)
    rows = {r["name"]: r for r in describe_datasets(reg)}
    assert not rows["otb"]["available"] and "invalid TOML" in rows["otb"]["reason"]


# --- list datasets ------------------------------------------------------------------------


def test_describe_datasets(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    write_seq(tmp_path / "otbroot", "s1", 3, frames=range(1, 4))
    write_seq(tmp_path / "otbroot", "s2", 2, frames=range(1, 6))  # more frames: a note
    write_config(tmp_path, monkeypatch, f'''
[otb]
root = "{tmp_path / 'otbroot'}"
[gone]
layout = "vot"
root = "{tmp_path / 'missing'}"
''')
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # listing collects notes instead of warning
        rows = {r["name"]: r for r in describe_datasets(registry())}
    assert list(rows) == sorted({"gone", *BUILTIN})
    otb = rows["otb"]
    assert otb["available"] and otb["sequences"] == 2 and otb["frames"] == 5
    assert otb["root"] == str(tmp_path / "otbroot") and otb["root_from"].startswith("config")
    assert otb["layout"] == "otb" and otb["source"] == "stt_bench.datasets.builtin"
    assert len(otb["notes"]) == 1 and "using the first 2" in otb["notes"][0]
    assert otb["status"] == "2 sequences, 5 frames"
    assert rows["gone"]["status"].startswith("unavailable: ")
    assert not rows["gone"]["available"] and "does not exist" in rows["gone"]["reason"]
    assert not rows["stt"]["available"] and "--root" in rows["stt"]["reason"]
    assert rows["stt"]["precision_threshold"] == 50.0
    # --root for one dataset
    write_vot(tmp_path / "vr", "v1", ["1,2,3,4"])
    rows = {r["name"]: r for r in describe_datasets(registry(), {"vot": tmp_path / "vr"})}
    assert rows["vot"]["sequences"] == 1 and rows["vot"]["root_from"] == "--root"


def test_describe_does_not_load_generated_datasets(tmp_path: Path) -> None:
    plugin = tmp_path / "gen_plugin.py"
    plugin.write_text('''
import stt_bench
from stt_bench import DatasetSpec

def _load(root):
    raise AssertionError("listing must not generate")

@stt_bench.hookimpl
def stt_bench_datasets():
    return [DatasetSpec(name="gen", load=_load, needs_root=False, layout="synthetic")]
''')
    reg = Registry([str(plugin)], entry_point_plugins=False, env=False)
    (row,) = describe_datasets(reg)
    assert row["name"] == "gen" and row["available"] and row["sequences"] is None
    assert row["status"].startswith("built in")
