"""The OTB-100 table, checked on small generated folders named like OTB-100 sequences."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from stt_bench.datasets.base import Dataset, DatasetError
from stt_bench.datasets.fileio import DatasetWarning
from stt_bench.datasets.otb import load_otb
from stt_bench.datasets.otb100_table import OTB100, OTB_ATTRIBUTES, lookup
from tests.test_datasets_otb import gt_rows, write_frames, write_seq


@pytest.fixture(autouse=True)
def _no_user_config(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("STT_BENCH_CONFIG", raising=False)
    monkeypatch.delenv("STT_BENCH_DATA", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))


def load_quietly(root: Path) -> tuple[Dataset, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = load_otb(root)
    return ds, [str(w.message) for w in caught if issubclass(w.category, DatasetWarning)]


# --- the table itself ---------------------------------------------------------------------


def test_table_has_the_100_sequences_of_appendix_a() -> None:
    assert len(OTB100) == 100
    assert len({e.folder for e in OTB100.values()}) == 98  # Jogging and Skating2 hold two
    for e in OTB100.values():
        assert set(e.attributes) <= set(OTB_ATTRIBUTES), e.name
        assert e.end >= e.start >= 1
    assert sum(e.n_rows for e in OTB100.values()) == 59040
    assert OTB100["David"].start == 300 and OTB100["David"].n_rows == 471
    assert OTB100["BlurCar1"].start == 247 and OTB100["BlurCar1"].n_rows == 742
    assert OTB100["Board"].digits == 5
    assert OTB100["KiteSurf"].ext == "png"
    assert [e.name for e in OTB100.values() if e.ope_start != e.start] == ["Tiger1"]
    assert {e.name for e in OTB100.values() if e.invalid_rows} == \
        {"Biker", "Board", "Crowds", "Twinnings"}


def test_appendix_b_init_omit_is_attached_to_every_named_sequence() -> None:
    with_omit = {e.name for e in OTB100.values() if e.init_omit}
    assert len(with_omit) == 27
    assert {"FaceOcc1", "RedTeam", "Jogging-1", "Jogging-2", "Tiger1"} <= with_omit
    assert OTB100["Jogging-1"].init_omit == ((61, 83),)
    assert (181, 181) in OTB100["Freeman4"].init_omit  # a one-frame interval


@pytest.mark.parametrize(("spelling", "name"), [
    ("Jogging-1", "Jogging-1"), ("Jogging_1", "Jogging-1"), ("Jogging.1", "Jogging-1"),
    ("Jogging1", "Jogging-1"), ("skating2.2", "Skating2-2"), ("Skating2_1", "Skating2-1"),
    ("Human4", "Human4-2"), ("Human4_2", "Human4-2"), ("faceocc1", "FaceOcc1"),
    ("redteam", "RedTeam"), ("david", "David"),
])
def test_every_toolkit_spelling_is_an_alias(spelling: str, name: str) -> None:
    entry = lookup(spelling)
    assert entry is not None and entry.name == name


# --- generated OTB-100-like folders ---------------------------------------------------------


def test_david_frames_300_to_770(tmp_path: Path) -> None:
    write_seq(tmp_path, "David", 471, frames=range(1, 771))  # images 1-770 exist
    ds, notes = load_quietly(tmp_path)
    seq = ds["David"]
    assert notes == []  # images outside the table's range are expected, not news
    assert len(seq) == 471 and len(seq.frames) == 471
    assert seq.frames[0].name == "0300.jpg" and seq.frames[-1].name == "0770.jpg"
    assert seq.start_frame == 300
    np.testing.assert_array_equal(seq.init_box, [10, 20, 30, 40])
    assert seq.attributes == OTB100["David"].attributes
    assert seq.meta["otb100"] is True


def test_blurcar1_images_numbered_from_247(tmp_path: Path) -> None:
    write_seq(tmp_path, "BlurCar1", 742, frames=range(247, 989))
    seq = load_quietly(tmp_path)[0]["BlurCar1"]
    assert len(seq.frames) == 742 and seq.frames[0].name == "0247.jpg"
    assert seq.start_frame == 247


def test_diving_folder_longer_than_ground_truth(tmp_path: Path) -> None:
    write_seq(tmp_path, "Diving", 215, frames=range(1, 232))
    ds, notes = load_quietly(tmp_path)
    assert len(ds["Diving"].frames) == 215 and notes == []


def test_tiger1_ope_starts_at_frame_6(tmp_path: Path) -> None:
    write_seq(tmp_path, "Tiger1", 354, frames=range(1, 355))
    seq = load_quietly(tmp_path)[0]["Tiger1"]
    assert len(seq) == 349 and len(seq.frames) == 349
    assert seq.frames[0].name == "0006.jpg"
    assert seq.start_frame == 6
    np.testing.assert_array_equal(seq.init_box, [15, 25, 30, 40])  # GT row 6
    # initOmit, relative to the new first frame: 1-5 is gone, 9-15 -> 4-10, 332-354 -> 327-349.
    assert seq.init_omit[0] == (4, 10)
    assert seq.init_omit[-1] == (327, 349)
    assert len(seq.init_omit) == len(OTB100["Tiger1"].init_omit) - 1
    assert seq.meta["ope_trimmed_frames"] == 5


def test_jogging_two_targets_with_aliases(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "Jogging", 307, frames=range(1, 308),
                       gt_name="groundtruth_rect.1.txt")
    (folder / "groundtruth_rect.2.txt").write_text("\n".join(gt_rows(307, offset=3)))
    ds = load_quietly(tmp_path)[0]
    assert ds.names() == ["Jogging-1", "Jogging-2"]
    for spelling in ("Jogging_2", "Jogging.2", "Jogging2", "jogging-2"):
        assert ds.resolve(spelling) == "Jogging-2"
    assert ds.select(["Jogging.1"]).names() == ["Jogging-1"]
    assert ds["Jogging-1"].init_omit == ((61, 83),)
    assert ds["Jogging-2"].init_omit == ((40, 63),)
    np.testing.assert_array_equal(ds["Jogging-2"].init_box, [13, 23, 30, 40])


def test_human4_gives_only_target_2(tmp_path: Path) -> None:
    folder = write_seq(tmp_path, "Human4", 667, frames=range(1, 668),
                       gt_name="groundtruth_rect.2.txt")
    (folder / "groundtruth_rect.1.txt").write_text("")  # empty in the published zip
    ds, notes = load_quietly(tmp_path)
    assert ds.names() == ["Human4-2"] and notes == []
    assert ds.resolve("Human4") == "Human4-2"
    # A non-empty target 1 is still not an OTB-100 sequence.
    (folder / "groundtruth_rect.1.txt").write_text("\n".join(gt_rows(667)))
    assert load_quietly(tmp_path)[0].names() == ["Human4-2"]


def test_board_five_digits_and_zero_last_row(tmp_path: Path) -> None:
    rows = gt_rows(697) + ["0\t0\t0\t0"]
    write_seq(tmp_path, "Board", 698, frames=range(1, 699), digits=5,
              text="\n".join(r.replace(",", "\t") for r in rows))
    seq = load_quietly(tmp_path)[0]["Board"]
    assert len(seq.frames) == 698 and seq.frames[0].name == "00001.jpg"
    np.testing.assert_array_equal(seq.ground_truth[-1], 0)  # kept for the evaluator's rule


def test_truncated_copy_shorter_than_the_table_range(tmp_path: Path) -> None:
    # Like shared/data's Human3: the first 199 of 1698 frames and their 199 rows.
    write_seq(tmp_path, "Human3", 199, frames=range(1, 200))
    ds, notes = load_quietly(tmp_path)
    assert len(ds["Human3"]) == 199 and len(ds["Human3"].frames) == 199 and notes == []


def test_lower_case_folder_and_kitesurf_png(tmp_path: Path) -> None:
    write_seq(tmp_path, "david", 471, frames=range(1, 771))
    write_seq(tmp_path, "KiteSurf", 84, frames=range(1, 85), ext=".png")
    ds = load_quietly(tmp_path)[0]
    assert ds.resolve("David") == "David"
    assert len(ds["KiteSurf"].frames) == 84 and ds["KiteSurf"].frames[0].suffix == ".png"


def test_david_without_the_range_images_is_a_clear_error(tmp_path: Path) -> None:
    write_seq(tmp_path, "David", 471, frames=range(1, 101))
    with pytest.raises(DatasetError, match=r"no image numbered 300-770 \(the OTB-100 table"):
        load_otb(tmp_path)


def test_table_off_treats_david_as_any_folder(tmp_path: Path) -> None:
    write_seq(tmp_path, "David", 471, frames=range(1, 771))
    with pytest.warns(DatasetWarning, match="770 images for 471"):
        seq = load_otb(tmp_path, use_table=False)["David"]
    assert seq.frames[0].name == "0001.jpg" and seq.start_frame == 1 and seq.attributes == ()


def test_david_annotation_only(tmp_path: Path) -> None:
    write_seq(tmp_path, "David", 471, frames=None)
    seq = load_quietly(tmp_path)[0]["David"]
    assert seq.frames == [] and len(seq) == 471 and seq.start_frame == 300


def test_tiger1_annotation_only_is_trimmed_too(tmp_path: Path) -> None:
    write_seq(tmp_path, "Tiger1", 354, frames=None)
    seq = load_quietly(tmp_path)[0]["Tiger1"]
    assert len(seq) == 349 and seq.start_frame == 6


def test_many_frames_load_without_decoding_any(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    import cv2

    write_frames(tmp_path / "Doll" / "img", range(1, 3873))
    (tmp_path / "Doll" / "groundtruth_rect.txt").write_text("\n".join(gt_rows(3872)))

    def no_decoding(*args: object, **kwargs: object) -> None:
        raise AssertionError("a frame was decoded while loading")

    # not a wall-clock bound (those flake on a loaded machine): loading must not decode
    monkeypatch.setattr(cv2, "imread", no_decoding)
    monkeypatch.setattr(cv2, "imdecode", no_decoding)
    seq = load_quietly(tmp_path)[0]["Doll"]
    assert len(seq.frames) == 3872
