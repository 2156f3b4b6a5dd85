"""VOT layout (boxes, polygons, tags, list.txt) and STT layout (subsets, attributes, size)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from stt_bench.datasets.base import DatasetError
from stt_bench.datasets.fileio import DatasetWarning
from stt_bench.datasets.stt import STT_ATTRIBUTES, load_stt
from stt_bench.datasets.vot import load_vot, parse_vot_ground_truth
from tests.test_datasets_otb import frame_bytes, write_frames, write_seq


@pytest.fixture(autouse=True)
def _no_user_config(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("STT_BENCH_CONFIG", raising=False)
    monkeypatch.delenv("STT_BENCH_DATA", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))


def write_vot(root: Path, name: str, lines: list[str], n_frames: int | None = None,
              sub: str = "") -> Path:
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    count = len(lines) if n_frames is None else n_frames
    if count:
        write_frames(folder / sub if sub else folder, range(1, count + 1), digits=8)
    return folder


# --- VOT ----------------------------------------------------------------------------------


def test_vot_polygons_become_axis_aligned_boxes(tmp_path: Path) -> None:
    folder = write_vot(tmp_path, "bag", [
        "291.827,203.603,396.382,264.289,442.173,185.397,337.618,124.711",  # VOT2015 bag row 1
        "10,20,30,40",                                                       # a plain box
        "0,0,4,0,4,3,0,3,2,5",                                               # 5 corners
        "nan,nan,nan,nan",
    ])
    seq = load_vot(tmp_path)["bag"]
    np.testing.assert_allclose(seq.ground_truth[0], [291.827, 124.711, 150.346, 139.578])
    np.testing.assert_array_equal(seq.ground_truth[1], [10, 20, 30, 40])
    np.testing.assert_array_equal(seq.ground_truth[2], [0, 0, 4, 5])
    assert np.isnan(seq.ground_truth[3]).all()
    assert [p.name for p in seq.frames] == [f"{k:08d}.jpg" for k in range(1, 5)]
    assert seq.frames[0].parent == folder
    assert seq.meta["origin"] == 0
    assert seq.image_size == (8, 6)


@pytest.mark.parametrize(("line", "words"), [
    ("1,2,3", "found 3 numbers"),
    ("1,2,3,4,5", "found 5 numbers"),
    ("1,2,3,4,5,6,7", "found 7 numbers"),
    ("1,2,a,4", "'a' is not a number"),
    ("m1,2,3", "segmentation mask"),
])
def test_vot_errors_name_file_and_line(tmp_path: Path, line: str, words: str) -> None:
    folder = write_vot(tmp_path, "s", ["1,2,3,4", "1,2,3,4", line])
    with pytest.raises(DatasetError) as err:
        load_vot(tmp_path)
    assert f"{folder / 'groundtruth.txt'}:3:" in str(err.value)
    assert words in str(err.value)


def test_vot_color_folder_and_frame_count_rules(tmp_path: Path) -> None:
    write_vot(tmp_path, "a", ["1,2,3,4"] * 3, n_frames=5, sub="color")
    with pytest.warns(DatasetWarning, match="5 images for 3"):
        seq = load_vot(tmp_path)["a"]
    assert len(seq.frames) == 3 and seq.frames[0].parent.name == "color"
    folder = write_vot(tmp_path, "b", ["1,2,3,4"] * 4, n_frames=2)
    with warnings.catch_warnings(), \
            pytest.raises(DatasetError, match=rf"{folder / 'groundtruth.txt'}:3: .* 2 images"):
        warnings.simplefilter("ignore", DatasetWarning)
        load_vot(tmp_path)


def test_vot_annotation_only_and_list_txt(tmp_path: Path) -> None:
    write_vot(tmp_path, "zeta", ["1,2,3,4"], n_frames=0)
    write_vot(tmp_path, "alpha", ["1,2,3,4"])
    assert load_vot(tmp_path).names() == ["alpha", "zeta"]
    (tmp_path / "list.txt").write_text("zeta\nalpha\n")
    ds = load_vot(tmp_path)
    assert ds.names() == ["zeta", "alpha"] and ds["zeta"].frames == []
    (tmp_path / "list.txt").write_text("zeta\nghost\n")
    with pytest.raises(DatasetError, match=r"list\.txt:2: sequence 'ghost'"):
        load_vot(tmp_path)


def test_vot_tags_are_frame_attributes(tmp_path: Path) -> None:
    folder = write_vot(tmp_path, "t", ["1,2,3,4"] * 4)
    (folder / "occlusion.tag").write_text("0\n1\n1\n0\n")
    (folder / "illum_change.tag").write_text("0\n0\n")  # shorter: the rest are 0
    (folder / "camera_motion.label").write_text("1\n0\n0\n0\n")
    seq = load_vot(tmp_path)["t"]
    np.testing.assert_array_equal(seq.frame_attributes["OCC"], [0, 1, 1, 0])
    np.testing.assert_array_equal(seq.frame_attributes["IV"], [0, 0, 0, 0])
    assert seq.attributes == ("OCC", "CM")
    (folder / "occlusion.tag").write_text("0\n2\n")
    with pytest.raises(DatasetError, match=r"occlusion\.tag:2:"):
        load_vot(tmp_path)


def test_vot_parse_accepts_tabs_and_crlf(tmp_path: Path) -> None:
    p = tmp_path / "groundtruth.txt"
    p.write_bytes(b"1\t2\t3\t4\r\n0 0 2 0 2 2 0 2")
    np.testing.assert_array_equal(parse_vot_ground_truth(p), [[1, 2, 3, 4], [0, 0, 2, 2]])


# --- STT ----------------------------------------------------------------------------------


def _stt_tree(root: Path) -> None:
    for split, subset, name in [("train", "m2cai-tool-tracking", "lap01"),
                                ("test", "m2cai-tool-tracking", "lap02"),
                                ("test", "robot-assisted-tracking", "rob01")]:
        write_seq(root / split / subset, name, 3, frames=range(1, 4))


def test_stt_subsets_splits_threshold(tmp_path: Path) -> None:
    _stt_tree(tmp_path)
    with pytest.warns(DatasetWarning, match="STT frames are 1920x1080"):
        ds = load_stt(tmp_path)
    assert ds.precision_threshold == 50.0
    assert ds.attribute_names == STT_ATTRIBUTES
    assert list(STT_ATTRIBUTES) == ["IV", "BC", "DEF", "OCC", "IPR", "SV", "OPR", "MB"]
    assert ds.subsets == {"m2cai-tool-tracking": ["lap02", "lap01"],
                          "robot-assisted-tracking": ["rob01"]}
    assert ds.splits == {"test": ["lap02", "rob01"], "train": ["lap01"]}
    assert ds["lap01"].subset == "m2cai-tool-tracking"
    assert ds["lap01"].meta["layout"] == "stt"


def test_stt_full_hd_frames_say_nothing(tmp_path: Path) -> None:
    folder = tmp_path / "lap" / "s1"
    (folder / "img").mkdir(parents=True)
    (folder / "img" / "0001.jpg").write_bytes(frame_bytes(".jpg", 1920, 1080))
    (folder / "groundtruth_rect.txt").write_text("100,200,300,400\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = load_stt(tmp_path)
    assert ds["s1"].image_size == (1920, 1080)


def test_stt_attributes_per_sequence_and_from_a_table(tmp_path: Path) -> None:
    _stt_tree(tmp_path)
    folder = tmp_path / "train" / "m2cai-tool-tracking" / "lap01"
    (folder / "attrs.txt").write_text("IV, OCC\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DatasetWarning)
        assert load_stt(tmp_path)["lap01"].attributes == ("IV", "OCC")
        (tmp_path / "attributes.csv").write_text(
            "sequence,IV,BC,DEF,OCC,IPR,SV,OPR,MB\nlap02,0,1,0,0,0,0,0,1\nrob01,1,1,1,1,1,1,1,1\n")
        ds = load_stt(tmp_path)
    assert ds["lap01"].attributes == ("IV", "OCC")  # not in the table: keeps attrs.txt
    assert ds["lap02"].attributes == ("BC", "MB")
    assert ds["rob01"].attributes == tuple(STT_ATTRIBUTES)


def test_stt_unknown_attribute_is_an_error(tmp_path: Path) -> None:
    _stt_tree(tmp_path)
    attrs = tmp_path / "test" / "robot-assisted-tracking" / "rob01" / "attrs.txt"
    attrs.write_text("IV\nFM\n")  # FM is an OTB attribute, not one of STT's 8
    with pytest.raises(DatasetError, match=rf"{attrs}:2: unknown attribute 'FM'"):
        load_stt(tmp_path)
    attrs.unlink()
    table = tmp_path / "mine.txt"
    table.write_text("rob01: IV, LR\n")
    with pytest.raises(DatasetError, match=rf"{table}:1: unknown attribute 'LR'"):
        load_stt(tmp_path, attributes=table)


def test_stt_does_not_apply_the_otb100_table(tmp_path: Path) -> None:
    write_seq(tmp_path / "lap", "David", 5, frames=range(1, 6))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DatasetWarning)
        seq = load_stt(tmp_path)["David"]
    assert len(seq.frames) == 5 and seq.start_frame == 1 and seq.attributes == ()


def test_stt_empty_root(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no sequence found .* STT layout"):
        load_stt(tmp_path)
