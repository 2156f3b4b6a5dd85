"""OTB layout: ground-truth parsing, frame listing, sizes, cfg.json / attrs.txt, every error."""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stt_bench.datasets.base import DatasetError
from stt_bench.datasets.fileio import (
    GROUND_TRUTH,
    DatasetWarning,
    image_size,
    list_frames,
    read_attribute_table,
)
from stt_bench.datasets.numbers import exact_table, fast_table
from stt_bench.datasets.otb import load_otb, parse_ground_truth

_ENCODED: dict[tuple[str, int, int], bytes] = {}


def frame_bytes(ext: str = ".jpg", w: int = 8, h: int = 6) -> bytes:
    """A tiny real image, encoded once per (ext, size) with cv2."""
    key = (ext, w, h)
    if key not in _ENCODED:
        img = np.full((h, w, 3), 90, np.uint8)
        img[: h // 2, : w // 2] = (20, 200, 40)
        ok, buf = cv2.imencode(ext, img)
        assert ok
        _ENCODED[key] = buf.tobytes()
    return _ENCODED[key]


def write_frames(folder: Path, numbers: Iterable[int], digits: int = 4, ext: str = ".jpg",
                 size: tuple[int, int] = (8, 6)) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    data = frame_bytes(ext, *size)
    for k in numbers:
        (folder / f"{k:0{digits}d}{ext}").write_bytes(data)


def gt_rows(n: int, offset: int = 0) -> list[str]:
    """n distinct boxes; row i (0-based) is [10+i+offset, 20+i+offset, 30, 40]."""
    return [f"{10 + i + offset},{20 + i + offset},30,40" for i in range(n)]


def write_seq(root: Path, name: str, n_rows: int, frames: Iterable[int] | None = None,
              gt_name: str = "groundtruth_rect.txt", sub: str = "img", digits: int = 4,
              ext: str = ".jpg", text: str | None = None) -> Path:
    """An OTB folder: ground truth (gt_rows unless ``text``) and frames ``frames``."""
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / gt_name).write_text(text if text is not None else "\n".join(gt_rows(n_rows)) + "\n")
    if frames is not None:
        write_frames(folder / sub if sub else folder, frames, digits, ext)
    return folder


@pytest.fixture(autouse=True)
def _no_user_config(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("STT_BENCH_CONFIG", raising=False)
    monkeypatch.delenv("STT_BENCH_DATA", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))


# --- ground-truth parsing ------------------------------------------------------------------


@pytest.mark.parametrize("text", [
    "1,2,3,4\n5,6,7,8\n",                     # comma
    "1\t2\t3\t4\n5\t6\t7\t8\n",               # tab
    "1 2 3 4\n5  6   7 8\n",                  # spaces
    "1\t2 3\t4\n5,6\t7 8",                    # mixed (BlurCar1), no final newline
    "1,2,3,4\r\n5,6,7,8\r\n",                 # CRLF
    "1, 2, 3, 4\n5 ,6 ,7 ,8\n\n\n  \n",       # comma + space, blank trailing lines
    "\ufeff1,2,3,4\n5,6,7,8\n",               # UTF-8 BOM
])
def test_ground_truth_delimiters_and_line_ends(tmp_path: Path, text: str) -> None:
    p = tmp_path / "groundtruth_rect.txt"
    p.write_bytes(text.encode("utf-8"))
    gt = parse_ground_truth(p)
    assert gt.dtype == np.float64
    np.testing.assert_array_equal(gt, [[1, 2, 3, 4], [5, 6, 7, 8]])


def test_nan_and_zero_rows_are_kept(tmp_path: Path) -> None:
    p = tmp_path / "g.txt"
    p.write_text("1,2,3,4\nNaN,NaN,NaN,NaN\n0,0,0,0\n-3,5.5,10,0\n")
    gt = parse_ground_truth(p)
    assert gt.shape == (4, 4)
    assert np.isnan(gt[1]).all()
    np.testing.assert_array_equal(gt[2], 0)
    np.testing.assert_array_equal(gt[3], [-3, 5.5, 10, 0])


@pytest.mark.parametrize(("text", "line", "words"), [
    ("1,2,3,4\n1,2,3\n", 2, ["found 3 numbers", "expected 4 numbers"]),
    ("1,2,3,4\n1,2,3,4,5\n", 2, ["found 5 numbers"]),
    ("1,2,3,4\n5,6,7,8\n9,x,1,2\n", 3, ["'x' is not a number"]),
    ("1,2,3,4\n\n5,6,7,8\n", 2, ["empty line before the end"]),
    ("1,,2,3\n", 1, ["not a number", "nothing between two separators"]),
    ("1,2,inf,4\n", 1, ["not a finite number"]),
    ("x y w h\n1,2,3,4\n", 1, ["'x' is not a number"]),
    ("1,2,3,4\n5,6,7,8,\n", 2, ["nothing between two separators"]),
    (",1,2,3,4\n", 1, ["nothing between two separators"]),
    ("1,2,3,4\n1 2 3\n1 2 3 4 5\n", 2, ["found 3 numbers"]),
    ("1,2,3,4\n1,2,3,4\n1,2,3,4,5\n", 3, ["found 5 numbers"]),
])
def test_ground_truth_errors_name_file_and_line(tmp_path: Path, text: str, line: int,
                                                words: list[str]) -> None:
    p = tmp_path / "Seq" / "groundtruth_rect.txt"
    p.parent.mkdir()
    p.write_text(text)
    with pytest.raises(DatasetError) as err:
        parse_ground_truth(p)
    msg = str(err.value)
    assert f"{p}:{line}:" in msg
    for w in words:
        assert w in msg
    # The same error comes out of the dataset loader.
    with pytest.raises(DatasetError, match=f"groundtruth_rect.txt:{line}:"):
        load_otb(tmp_path)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.lists(st.one_of(st.integers(-500, 5000).map(str),
                                   st.floats(-1e4, 1e4, allow_nan=False).map(repr),
                                   st.sampled_from(["nan", "NaN", "1e2", "-0.5"])),
                         min_size=1, max_size=6), min_size=1, max_size=30),
       st.lists(st.sampled_from([",", "\t", " ", ", ", " ,", "  ", "\t "]), min_size=1),
       st.sampled_from(["\n", "\r\n"]), st.booleans())
def test_fast_and_exact_parsers_agree(rows: list[list[str]], seps: list[str], eol: str,
                                      final_newline: bool) -> None:
    lines = [
        "".join(tok + (seps[(i + j) % len(seps)] if j < len(row) - 1 else "")
                for j, tok in enumerate(row))
        for i, row in enumerate(rows)
    ]
    text = eol.join(lines) + (eol if final_newline else "")
    exact = exact_table(Path("g.txt"), text.splitlines(), GROUND_TRUTH)
    fast = fast_table(text.splitlines(), GROUND_TRUTH)
    if fast is None:
        assert len({len(r) for r in exact}) > 1  # declined only for ragged rows
    else:
        np.testing.assert_array_equal(fast, np.asarray(exact, dtype=np.float64))


def test_ground_truth_not_utf8(tmp_path: Path) -> None:
    p = tmp_path / "g.txt"
    p.write_bytes(b"1,2,3,4\n\xff\xfe,1,2\n")
    with pytest.raises(DatasetError, match="not UTF-8"):
        parse_ground_truth(p)


# --- frames -------------------------------------------------------------------------------


def test_frames_sorted_numerically_any_padding_and_first_number(tmp_path: Path) -> None:
    folder = tmp_path / "S"
    write_frames(folder / "img", [9, 10, 11, 100], digits=1)  # 9.jpg 10.jpg 11.jpg 100.jpg
    frame_dir, frames = list_frames(folder)
    assert frame_dir == folder / "img"
    assert [p.name for _, p in frames] == ["9.jpg", "10.jpg", "11.jpg", "100.jpg"]
    assert [k for k, _ in frames] == [9, 10, 11, 100]


def test_frames_in_sequence_folder_png_and_prefixes(tmp_path: Path) -> None:
    folder = tmp_path / "S"
    folder.mkdir()
    for k in (3, 1, 2):
        (folder / f"frame_{k:05d}.png").write_bytes(frame_bytes(".png"))
    (folder / "groundtruth_rect.txt").write_text("\n".join(gt_rows(3)))
    ds = load_otb(tmp_path)
    seq = ds["S"]
    assert [p.name for p in seq.frames] == ["frame_00001.png", "frame_00002.png",
                                            "frame_00003.png"]
    assert seq.image_size == (8, 6)


def test_mixed_extensions_use_the_majority_and_say_so(tmp_path: Path) -> None:
    folder = tmp_path / "S"
    write_frames(folder / "img", range(1, 5))
    (folder / "img" / "preview.png").write_bytes(frame_bytes(".png"))
    with pytest.warns(DatasetWarning, match="using the .jpg ones"):
        _, frames = list_frames(folder)
    assert len(frames) == 4


def test_two_images_with_one_number_is_an_error(tmp_path: Path) -> None:
    folder = tmp_path / "S" / "img"
    write_frames(folder, [1, 2], digits=4)
    write_frames(folder, [2], digits=1)
    with pytest.raises(DatasetError, match="both frame 2"):
        list_frames(tmp_path / "S")


@pytest.mark.parametrize("ext", [".jpg", ".png"])
def test_image_size_from_header_matches_decoder(tmp_path: Path, ext: str) -> None:
    p = tmp_path / f"portrait{ext}"
    p.write_bytes(frame_bytes(ext, 6, 10))
    assert image_size(p) == (6, 10)
    img = cv2.imread(str(p))
    assert (img.shape[1], img.shape[0]) == (6, 10)


def test_image_size_of_unreadable_file_is_none(tmp_path: Path) -> None:
    p = tmp_path / "broken.jpg"
    p.write_bytes(b"\xff\xd8\xff")
    assert image_size(p) is None


# --- sequences ----------------------------------------------------------------------------


def test_generic_sequence_row_i_is_frame_i(tmp_path: Path) -> None:
    write_seq(tmp_path, "Mine", 5, frames=range(7, 12))
    seq = load_otb(tmp_path)["Mine"]
    assert len(seq) == 5 and len(seq.frames) == 5
    assert seq.frames[0].name == "0007.jpg"
    np.testing.assert_array_equal(seq.init_box, [10, 20, 30, 40])
    assert seq.start_frame == 1
    assert seq.meta["origin"] == 1
    assert seq.image_size == (8, 6)
    assert seq.attributes == ()


def test_more_frames_than_rows_uses_first_n_and_says_it_once(tmp_path: Path) -> None:
    write_seq(tmp_path, "Long", 3, frames=range(1, 9))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        seq = load_otb(tmp_path)["Long"]
    msgs = [str(w.message) for w in caught if issubclass(w.category, DatasetWarning)]
    assert len(msgs) == 1 and "8 images for 3 ground-truth rows" in msgs[0]
    assert [p.name for p in seq.frames] == ["0001.jpg", "0002.jpg", "0003.jpg"]


def test_fewer_frames_than_rows_names_file_and_line(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "Short", 6, frames=range(1, 5))
    with pytest.raises(DatasetError) as err:
        load_otb(tmp_path)
    msg = str(err.value)
    assert f"{folder / 'groundtruth_rect.txt'}:5:" in msg
    assert "holds 4 images for 6 rows" in msg


def test_annotation_only_folder_is_valid(tmp_path: Path) -> None:
    write_seq(tmp_path, "Ann", 4, frames=None)
    seq = load_otb(tmp_path)["Ann"]
    assert seq.frames == [] and not seq.has_images and len(seq) == 4
    assert seq.image_size is None
    with pytest.raises(DatasetError, match="no images"):
        seq.frame(0)


def test_cfg_json_range_and_attributes(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "Port", 5, frames=range(1, 11))
    (folder / "cfg.json").write_text(json.dumps(
        {"name": "Port", "startFrame": 3, "endFrame": 7, "attributes": ["SV", "def"],
         "nz": 4, "ext": "jpg"}))
    seq = load_otb(tmp_path)["Port"]
    assert [p.name for p in seq.frames] == [f"{k:04d}.jpg" for k in range(3, 8)]
    assert seq.start_frame == 3
    assert seq.attributes == ("SV", "DEF")


def test_cfg_json_range_outside_the_images(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "Port", 5, frames=range(1, 6))
    (folder / "cfg.json").write_text(json.dumps({"startFrame": 50, "endFrame": 54}))
    with pytest.raises(DatasetError, match=r"no image numbered 50-54 .*cfg\.json"):
        load_otb(tmp_path)


def test_cfg_json_errors(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "Port", 2, frames=range(1, 3))
    (folder / "cfg.json").write_text('{\n  "startFrame": 1,\n  "endFrame": \n}\n')
    with pytest.raises(DatasetError, match=r"cfg\.json:4: not valid JSON"):
        load_otb(tmp_path)
    (folder / "cfg.json").write_text('{"startFrame": "one"}')
    with pytest.raises(DatasetError, match=r"cfg\.json: startFrame is 'one'"):
        load_otb(tmp_path)


def test_attrs_txt(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "A", 2, frames=range(1, 3))
    (folder / "attrs.txt").write_text("SV, DEF, FM, OPR, BC")  # as in the OTB python port
    assert load_otb(tmp_path)["A"].attributes == ("SV", "DEF", "FM", "OPR", "BC")


def test_frame_attributes_file(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "A", 3, frames=range(1, 4))
    (folder / "frame_attributes.csv").write_text("OCC,MB\n0,1\n1,1\n0,0\n")
    seq = load_otb(tmp_path)["A"]
    np.testing.assert_array_equal(seq.frame_attributes["OCC"], [False, True, False])
    np.testing.assert_array_equal(seq.frame_attributes["MB"], [True, True, False])
    (folder / "frame_attributes.csv").write_text("OCC,MB\n0,1\n1,2\n")
    with pytest.raises(DatasetError, match=r"frame_attributes\.csv:3:"):
        load_otb(tmp_path)


def test_generic_multi_target_folder(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "Pair", 3, frames=range(1, 4), gt_name="groundtruth_rect.1.txt")
    (folder / "groundtruth_rect.2.txt").write_text("\n".join(gt_rows(3, offset=5)))
    ds = load_otb(tmp_path)
    assert ds.names() == ["Pair-1", "Pair-2"]
    assert ds["Pair_2"].name == ds["Pair.2"].name == ds["Pair2"].name == "Pair-2"
    np.testing.assert_array_equal(ds["Pair-2"].init_box, [15, 25, 30, 40])
    assert ds["Pair-1"].frames == ds["Pair-2"].frames


def test_empty_ground_truth_file_is_skipped_with_a_warning(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "E", 3, frames=range(1, 4), gt_name="groundtruth_rect.1.txt")
    (folder / "groundtruth_rect.2.txt").write_text("\n")
    with pytest.warns(DatasetWarning, match=r"groundtruth_rect\.2\.txt: empty"):
        ds = load_otb(tmp_path)
    assert ds.names() == ["E-1"]


def test_nested_folders_give_subsets_splits_and_unique_names(tmp_path: Path) -> None:
    write_seq(tmp_path / "train" / "lap", "s1", 2, frames=range(1, 3))
    write_seq(tmp_path / "test" / "lap", "s2", 2, frames=range(1, 3))
    write_seq(tmp_path / "test" / "robot", "s1", 2, frames=range(1, 3))
    ds = load_otb(tmp_path)
    assert sorted(ds.names()) == ["s2", "test/robot/s1", "train/lap/s1"]
    assert ds.subsets == {"lap": ["s2", "train/lap/s1"], "robot": ["test/robot/s1"]}
    assert sorted(ds.splits["test"]) == ["s2", "test/robot/s1"]
    assert ds.select(split="train").names() == ["train/lap/s1"]


def test_root_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist"):
        load_otb(tmp_path / "nope")
    with pytest.raises(DatasetError, match="no sequence found"):
        load_otb(tmp_path)
    with pytest.raises(DatasetError, match="needs a root folder"):
        load_otb(None)


# --- attribute tables ---------------------------------------------------------------------


def test_attribute_table_forms(tmp_path: Path) -> None:
    p = tmp_path / "t.txt"
    p.write_text("# a comment\nseq1: IV, BC\nseq2,OCC,SV\nseq3 DEF MB\nseq4:\n")
    assert read_attribute_table(p) == {"seq1": ("IV", "BC"), "seq2": ("OCC", "SV"),
                                       "seq3": ("DEF", "MB"), "seq4": ()}
    p.write_text("sequence,IV,OCC,SV\nseq1,1,0,1\nseq2,0,0,0\n")
    assert read_attribute_table(p) == {"seq1": ("IV", "SV"), "seq2": ()}


def test_attribute_table_errors(tmp_path: Path) -> None:
    p = tmp_path / "t.csv"
    p.write_text("sequence,IV,OCC\nseq1,1,0\nseq2,1,maybe\n")
    with pytest.raises(DatasetError, match=rf"{p}:3: 'maybe' under OCC"):
        read_attribute_table(p)
    p.write_text("sequence,IV,OCC\nseq1,1\n")
    with pytest.raises(DatasetError, match=rf"{p}:2: found 2 cells"):
        read_attribute_table(p)
    p.write_text("seq1: IV, XX\n")
    with pytest.raises(DatasetError, match=rf"{p}:1: unknown attribute 'XX'"):
        read_attribute_table(p, vocabulary={"IV", "BC"})


def test_dataset_attribute_table_overrides_and_accepts_aliases(tmp_path: Path) -> None:
    write_seq(tmp_path, "Pair", 2, frames=range(1, 3), gt_name="groundtruth_rect.1.txt")
    folder = write_seq(tmp_path, "Solo", 2, frames=range(1, 3))
    (folder / "attrs.txt").write_text("IV")
    (tmp_path / "attributes.csv").write_text("Pair_1: OCC\nSolo: SV\nGhost: IV\n")
    with pytest.warns(DatasetWarning, match="no sequence named Ghost"):
        ds = load_otb(tmp_path)
    assert ds["Pair-1"].attributes == ("OCC",)
    assert ds["Solo"].attributes == ("SV",)
    with pytest.raises(DatasetError, match="attribute table .* does not exist"):
        load_otb(tmp_path, attributes=Path("missing.csv"))


def test_dataset_lookup_by_name_or_alias_sees_every_edit_of_the_list() -> None:
    """Dataset[name] uses a position table; replacing, appending or reordering sequences
    must never return a stale one."""
    from stt_bench.datasets.base import Dataset, Sequence

    def seq(name: str, *aliases: str) -> Sequence:
        return Sequence(name, [], np.ones((2, 4)), aliases=aliases)

    ds = Dataset("d", [seq("A", "a1"), seq("B"), seq("C", "B")])
    assert ds["a1"].name == "A" and ds["B"].name == "B"  # a name beats a later alias
    ds.sequences[0] = seq("Z")  # replaced in place: same list, same length
    assert ds["Z"].name == "Z"
    with pytest.raises(KeyError):
        ds["a1"]
    ds.sequences.append(seq("D", "dd"))
    assert ds["dd"].name == "D"
    ds.sequences = list(reversed(ds.sequences))
    assert ds.resolve("B") == "C"  # now the first sequence answering to "B" is C (alias)
