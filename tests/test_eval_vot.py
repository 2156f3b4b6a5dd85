"""VOT supervised analysis (stt_bench.evaluation.vot): file format, hand-computed cases, and
agreement with vot-toolkit 0.9.0's own numbers (fixture from benchmarks/vot_crosscheck.py)."""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stt_bench.evaluation import vot as va
from stt_bench.results import vot_files as vf
from stt_bench.results.store import ResultStore
from tests.vot_side import VOT_PYTHON, needs_vot

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
FIXTURE = TESTS / "data" / "vot_reference.json"
TOL = 1e-6

GT = [0.0, 0.0, 10.0, 10.0]
SAME = [0.0, 0.0, 10.0, 10.0]  # overlap 1
THIRD = [5.0, 0.0, 10.0, 10.0]  # overlap 50 / 150 = 1/3


# --------------------------------------------------------------------------- files

def test_write_is_the_toolkit_text_and_reads_back(tmp_path: Path) -> None:
    entries = [1, [10, 20.5, 30.1, 40], [-1.25, 0, 3, 4], 2, 0, 0, 0, 0, 1, [1, 2, 3, 4]]
    path = tmp_path / "seq_001.txt"
    vf.write_vot_trajectory(path, entries)
    assert path.read_text() == ("1\n10.0,20.5,30.100000381469727,40.0\n-1.25,0.0,3.0,4.0\n"
                                "2\n0\n0\n0\n0\n1\n1.0,2.0,3.0,4.0\n")
    back = vf.read_vot_trajectory(path)
    assert back.codes.tolist() == [1, -1, -1, 2, 0, 0, 0, 0, 1, -1]
    assert back.failures.tolist() == [3] and back.initializations.tolist() == [0, 8]
    assert np.isnan(back.boxes[0]).all()
    np.testing.assert_array_equal(back.boxes[1], np.float32([10, 20.5, 30.1, 40]))
    # Writing what was read gives the same text; no temporary file is left behind.
    again = tmp_path / "again.txt"
    vf.write_vot_trajectory(again, back)
    assert again.read_text() == path.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again.txt", "seq_001.txt"]


def test_write_replaces_atomically_and_keeps_the_old_file_on_bad_input(tmp_path: Path) -> None:
    path = tmp_path / "s_001.txt"
    vf.write_vot_trajectory(path, [1, [1, 2, 3, 4]])
    vf.write_vot_trajectory(path, [1, 2])
    assert path.read_text() == "1\n2\n"
    with pytest.raises(ValueError, match="code 7"):
        vf.write_vot_trajectory(path, [1, 7])
    with pytest.raises(ValueError, match="non-finite"):
        vf.write_vot_trajectory(path, [1, [1, math.nan, 3, 4]])
    assert path.read_text() == "1\n2\n"
    assert [p.name for p in tmp_path.iterdir()] == ["s_001.txt"]


def test_read_polygons_nan_and_codes_like_the_toolkit(tmp_path: Path) -> None:
    path = tmp_path / "p.txt"
    path.write_text("1\n1,2,5,2,5,6,1,6\n3.0,1.0,4.0,2.0,1.0,5.0\nnan,nan,nan,nan\n2.0\n 0 \n")
    traj = vf.read_vot_trajectory(path)
    assert traj.codes.tolist() == [1, -1, -1, 0, 2, 0]
    np.testing.assert_array_equal(traj.boxes[1], [1, 2, 4, 4])  # axis-aligned box of the polygon
    np.testing.assert_array_equal(traj.boxes[2], [1, 1, 3, 4])
    # The polygons themselves are kept (the overlap rasterises them) and written back.
    np.testing.assert_array_equal(traj.shapes[2], [3, 1, 4, 2, 1, 5])
    assert vf.format_vot_trajectory(traj).splitlines()[1] == "1.0,2.0,5.0,2.0,5.0,6.0,1.0,6.0"


@pytest.mark.parametrize(("text", "line", "what"), [
    ("1\n\n2\n", 2, "empty line"),
    ("1\n1,2,3\n", 2, "3 values"),
    ("1\n5\n", 2, "unknown code"),
    ("1\n1,2,x,4\n", 2, "not numbers"),
    ("1\n1,2,3,4\n1,2\n", 3, "2 values"),
    ("m0,0,2,2,1,9\n", 1, "run lengths cover 10 pixels"),
    ("1\nm0,0,2\n", 2, "a mask needs"),
    ("1\n1,inf,3,4\n", 2, "infinite"),
])
def test_read_malformed_names_file_line_and_expectation(tmp_path: Path, text: str, line: int,
                                                        what: str) -> None:
    path = tmp_path / "bad_001.txt"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        vf.read_vot_trajectory(path)
    msg = str(err.value)
    assert str(path) in msg and f"line {line}" in msg and what in msg and "expected" in msg


def _binary(frames: list) -> bytes:
    """vot-toolkit's binary trajectory of ``frames`` (codes, boxes, polygons, (x, y, w, h,
    rle) masks), packed here from its documented layout."""
    out = [struct.pack("<hI", 1, len(frames))]
    for f in frames:
        if isinstance(f, int):
            out.append(struct.pack("<BI", 0, f))
        elif isinstance(f, tuple):
            x, y, w, h, rle = f
            out.append(struct.pack(f"<BhhHHH{len(rle)}H", 3, x, y, w, h, len(rle), *rle))
        elif len(f) == 4:
            out.append(struct.pack("<Bffff", 1, *f))
        else:
            out.append(struct.pack(f"<BH{len(f)}f", 2, len(f) // 2, *f))
    return b"".join(out)


def test_binary_results_read_like_text(tmp_path: Path) -> None:
    frames = [1, [10.5, 20.0, 30.1, 40.0], [1.0, 2.0, 5.0, 2.0, 5.0, 6.0, 1.0, 6.0],
              (3, -2, 3, 2, [1, 2, 3]), [math.nan, 0.0, 1.0, 1.0], 2, 0]
    binary = tmp_path / "seq_001.bin"
    binary.write_bytes(_binary(frames))
    text = tmp_path / "seq_001.txt"
    text.write_text("1\n10.5,20.0,30.1,40.0\n1,2,5,2,5,6,1,6\nm3,-2,3,2,1,2,3\nnan,0,1,1\n2\n0\n")
    a, b = vf.read_vot_trajectory(binary), vf.read_vot_trajectory(text)
    assert a.codes.tolist() == b.codes.tolist() == [1, -1, -1, -1, 0, 2, 0]
    np.testing.assert_array_equal(a.boxes[1], np.float32([10.5, 20.0, 30.1, 40.0]))
    np.testing.assert_array_equal(a.shapes[2], b.shapes[2])
    np.testing.assert_array_equal(a.shapes[3].mask, [[0, 1, 1], [0, 0, 0]])
    assert a.shapes[3].offset == b.shapes[3].offset == (3, -2)
    # The text written from either is the same (float32 values as the toolkit writes them).
    assert vf.format_vot_trajectory(a) == vf.format_vot_trajectory(b)
    assert vf.format_vot_trajectory(a).splitlines()[1:4] == [
        "10.5,20.0,30.100000381469727,40.0", "1.0,2.0,5.0,2.0,5.0,6.0,1.0,6.0",
        "m3,-2,3,2,1,2,3"]
    # vot evaluate's .bin is found where there is no .txt.
    root = tmp_path / "ws"
    path = vf.vot_trajectory_path(root, "t", "baseline", "seq")
    path.parent.mkdir(parents=True)
    path.with_suffix(".bin").write_bytes(binary.read_bytes())
    assert vf.vot_result_path(root, "t", "baseline", "seq").suffix == ".bin"


def test_read_rejects_broken_binary_and_missing_files(tmp_path: Path) -> None:
    path = tmp_path / "seq_001.bin"
    path.write_bytes(b"\x01\x00\x02\x00\x00\x00\x00")
    with pytest.raises(ValueError, match="ends early"):
        vf.read_vot_trajectory(path)
    path.write_bytes(_binary([1]) + b"\x00")
    with pytest.raises(ValueError, match="bytes after"):
        vf.read_vot_trajectory(path)
    path.write_bytes(_binary([1]).replace(b"\x00\x01\x00\x00\x00", b"\x00\x07\x00\x00\x00"))
    with pytest.raises(ValueError, match="unknown code 7"):
        vf.read_vot_trajectory(path)
    with pytest.raises(ValueError, match="cannot read"):
        vf.read_vot_trajectory(tmp_path / "missing.txt")


def test_result_layout_and_times(tmp_path: Path) -> None:
    traj, times = [1, [1, 2, 3, 4], 2, 0], [0.25, 0.01, 0.5, None]
    # Written as the runner writes a VOT run; vot-toolkit's workspace has no dataset level,
    # so its results folder (tmp_path) is the store's dataset folder.
    store = ResultStore(tmp_path.parent)
    store.write_run(tmp_path.name, "trk", "seq", "baseline", 2,
                    {"": vf.format_vot_trajectory(traj),
                     "_time.value": vf.format_vot_times(times, frames=len(traj))})
    tpath = vf.vot_trajectory_path(tmp_path, "trk", "baseline", "seq", 2)
    time_path = vf.vot_time_path(tmp_path, "trk", "baseline", "seq", 2)
    assert tpath == tmp_path / "trk" / "baseline" / "seq" / "seq_002.txt"
    assert time_path == tmp_path / "trk" / "baseline" / "seq" / "seq_002_time.value"
    assert tpath == store.run_path(tmp_path.name, "trk", "seq", "baseline", 2)
    assert time_path == store.run_path(tmp_path.name, "trk", "seq", "baseline", 2,
                                       "_time.value")
    assert time_path.read_text() == "0.25\n0.01\n0.5\n\n"
    np.testing.assert_array_equal(vf.read_vot_times(time_path), [0.25, 0.01, 0.5, np.nan])
    store.write_run(tmp_path.name, "t", "s", "e", 1, {"": vf.format_vot_trajectory(traj)})
    assert vf.vot_trajectory_path(tmp_path, "t", "e", "s").is_file()
    assert not vf.vot_time_path(tmp_path, "t", "e", "s").exists()
    with pytest.raises(ValueError, match="3 times for 4 frames"):
        vf.format_vot_times(times[:3], frames=len(traj))
    time_path.write_text("0.1\nfast\n")
    with pytest.raises(ValueError, match="line 2"):
        vf.read_vot_times(time_path)


# --------------------------------------------------------------------------- overlap

def test_overlap_pixel_conventions() -> None:
    nan = [math.nan] * 4
    a = [SAME, THIRD, [0.5, 0, 10, 10], [1.5, 0, 10, 10], [95, 10, 20, 10], nan, nan, [3, 3, 4, 4]]
    b = [GT, GT, GT, GT, [90, 10, 20, 10], GT, nan, [100, 100, 4, 4]]
    got = va.vot_overlap(a, b)
    # 0.5 and 1.5 round half-to-even to 0 and 2; [95, 10, 20, 10] vs [90, ...]: 15 / 25 columns.
    np.testing.assert_allclose(got, [1, 1 / 3, 1, 8 / 12, 0.6, 0, 1, 0])
    # Clipped to a 100 x 50 image: columns 95..99 and 90..99 -> 5 / 10.
    assert va.vot_overlap([[95, 10, 20, 10]], [[90, 10, 20, 10]], (100, 50))[0] == 0.5
    # Entirely outside the image, or an empty raster: 0.
    assert va.vot_overlap([[200, 0, 5, 5]], [[201, 0, 5, 5]], (100, 50))[0] == 0.0
    # Equal to the continuous IoU for integer boxes inside the image.
    from stt_bench.boxes import iou
    rng = np.random.default_rng(0)
    boxes = np.c_[rng.integers(5, 50, (50, 2)), rng.integers(2, 30, (50, 2))].astype(float)
    other = boxes + rng.integers(-5, 6, (50, 4))
    other[:, 2:] = np.maximum(other[:, 2:], 2)
    np.testing.assert_allclose(va.vot_overlap(boxes, other, (200, 200)), iou(boxes, other))


# --------------------------------------------------------------------------- hand cases

def test_accuracy_burnin_unknown_and_failures() -> None:
    traj = [1, SAME, THIRD, SAME, 2, 0, 0, 0, 0, 1, THIRD, SAME]
    gt = [GT] * len(traj)
    # burnin 2: frames 0-1 and 9-10 out, failure 4 and skipped 5-8 out -> frames 2, 3, 11.
    assert va.accuracy(traj, gt, burnin=2) == pytest.approx((1 / 3 + 1 + 1) / 3)
    # burnin 0: the init frames count with overlap 0.
    assert va.accuracy(traj, gt, burnin=0) == pytest.approx((0 + 1 + 1 / 3 + 1 + 0 + 1 / 3 + 1)
                                                            / 7)
    # Skipped frames count (overlap 0) when not ignored.
    assert va.accuracy(traj, gt, burnin=2, ignore_unknown=False) == pytest.approx(
        (1 / 3 + 1 + 0 + 0 + 0 + 0 + 1) / 7)
    # The default burn-in of 10 leaves nothing: 0, not NaN.
    assert va.accuracy(traj, gt) == 0.0
    # Unknown ground truth counts as overlap 0.
    gt_nan = [GT] * 3 + [[math.nan] * 4] + [GT] * 8
    assert va.accuracy(traj, gt_nan, burnin=2) == pytest.approx((1 / 3 + 0 + 1) / 3)
    with pytest.raises(ValueError, match="ground truth has 3 frames"):
        va.accuracy(traj, gt[:3])


def test_robustness_and_ar_aggregation() -> None:
    run_a = [1, SAME, 2, 0, 0, 0, 0, 1, SAME, 2]
    run_b = [1, SAME, SAME, SAME, SAME, SAME, SAME, SAME, SAME, SAME]
    assert va.robustness(run_a) == 2 and va.robustness(run_b) == 0
    gt = [GT] * 10
    seq = va.sequence_ar([run_a, run_b], gt, burnin=1)
    assert seq.failures == 1.0 and seq.length == 10
    assert seq.accuracy == pytest.approx((1.0 + 1.0) / 2)  # run_a's frames 1 and 8 are 1 too
    assert seq.robustness == pytest.approx(math.exp(-30 * 1 / 10))
    other = va.ARResult(accuracy=0.5, failures=3.0, robustness=0.0, length=30.0)
    avg = va.average_ar([seq, other])
    assert avg.accuracy == pytest.approx((1.0 * 10 + 0.5 * 30) / 40)
    assert avg.failures == pytest.approx((1 * 10 + 3 * 30) / 40)
    assert avg.length == 20 and avg.robustness == pytest.approx(math.exp(-30 * 2.5 / 20))
    assert va.cumulative_failures([seq, other]) == 4.0


def test_eao_curve_and_score_by_hand() -> None:
    t1 = [1, SAME, THIRD, 2, 0]  # segment [0, 1, 1/3], ended by a failure
    t2 = [1, SAME, SAME, THIRD]  # reaches the end: [0, 1, 1, 1/3]
    t3 = [1, THIRD]  # reaches the end: [0, 1/3]
    gts = [[GT] * 5, [GT] * 4, [GT] * 2]
    curve = va.eao_curve([t1, t2, t3], gts)
    # j=1: (1 + 1 + 1/3) / 3; j=2: (2/3 + 1) / 2 (t3 no longer counts); j=3: (4/9 + 7/9) / 2.
    np.testing.assert_allclose(curve, [0, 7 / 9, 5 / 6, 11 / 18])
    assert va.eao_score(curve, 1, 2) == pytest.approx((7 / 9 + 5 / 6) / 2)
    assert va.eao_score(curve, 2, 100) == pytest.approx((5 / 6 + 11 / 18) / 2)  # cut short
    assert math.isnan(va.eao_score(curve, 10, 20))
    segs = va.eao_segments(t1, gts[0])
    assert len(segs) == 1 and segs[0][1] is True
    np.testing.assert_allclose(segs[0][0], [0, 1, 1 / 3])
    # One (width, height) for all runs, or one per run, give the same curve here.
    np.testing.assert_allclose(va.eao_curve([t1, t2, t3], gts, (640, 480)), curve)
    np.testing.assert_allclose(va.eao_curve([t1, t2, t3], gts, [(640.0, 480.0)] * 3), curve)
    with pytest.raises(ValueError, match="one ground truth per trajectory"):
        va.eao_curve([t1], gts)


def test_defaults_are_the_toolkits() -> None:
    assert (va.DEFAULT_BURNIN, va.DEFAULT_SKIP_INITIALIZE, va.DEFAULT_SENSITIVITY) == (10, 5, 30)
    assert (va.DEFAULT_EAO_LOW, va.DEFAULT_EAO_HIGH) == (100, 356)


# --------------------------------------------------------------------------- vs vot-toolkit

def _fixture() -> dict:
    return json.loads(FIXTURE.read_text())


def _read_inputs(fix: dict, tmp_path: Path) -> list[tuple[dict, np.ndarray, list]]:
    out = []
    for s in fix["inputs"]["sequences"]:
        gt_path = tmp_path / s["name"] / "groundtruth.txt"
        gt_path.parent.mkdir()
        gt_path.write_text("".join(line + "\n" for line in s["groundtruth"]))
        runs = []
        for rep, lines in enumerate(s["runs"], start=1):
            path = vf.vot_trajectory_path(tmp_path / "results", "t", "baseline", s["name"], rep)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text("".join(line + "\n" for line in lines))
            runs.append(vf.read_vot_trajectory(path))
            # Our writer reproduces the file the toolkit read.
            vf.write_vot_trajectory(path.with_suffix(".again"), runs[-1])
            assert path.with_suffix(".again").read_text() == path.read_text()
        out.append((s, vf.read_vot_trajectory(gt_path).regions(), runs))
    return out


def test_matches_vot_toolkit_reference(tmp_path: Path) -> None:
    fix = _fixture()
    ref = fix["reference"]
    assert fix["toolkit"] == "0.9.0" and ref["files_differing_from_toolkit"] == 0
    seqs = _read_inputs(fix, tmp_path)

    pairs = fix["inputs"]["overlap_pairs"]
    nanbox = [None if row is None else [math.nan if v is None else v for v in row]
              for row in pairs["a"] + pairs["b"]]
    n = len(pairs["a"])
    ours = [va.vot_overlap([nanbox[i]], [nanbox[n + i]], tuple(bd) if bd else None)[0]
            for i, bd in enumerate(pairs["bounds"])]
    # Polygons are in the fixture, against rectangles and polygons (rasterised, not boxes).
    assert sum(row is not None and len(row) > 4 for row in pairs["a"]) >= 300
    np.testing.assert_allclose(ours, ref["overlaps"], rtol=0, atol=TOL)

    for key, entry in fix["analyses"]:
        bounded = entry.get("bounded", True)
        sens = float(entry.get("sensitivity", 30))
        per_seq = {s["name"]: va.sequence_ar(runs, gt, entry.get("burnin", 10),
                                             entry.get("ignore_unknown", True),
                                             (s["width"], s["height"]) if bounded else None, sens)
                   for s, gt, runs in seqs}
        kind = entry["type"]
        if kind == "supervised_ar":
            for name, r in per_seq.items():
                for field in ("accuracy", "failures", "robustness", "length"):
                    assert getattr(r, field) == pytest.approx(ref[key][name][field], abs=TOL), \
                        (key, name, field)
        elif kind == "supervised_average_ar":
            avg = va.average_ar(list(per_seq.values()), sens)
            for field in ("accuracy", "failures", "robustness", "length"):
                assert getattr(avg, field) == pytest.approx(ref[key][field], abs=TOL), (key, field)
        elif kind == "cumulative_failures":
            assert va.cumulative_failures(list(per_seq.values())) == ref[key]
        else:
            trajs = [r for _, _, runs in seqs for r in runs]
            gts = [gt for _, gt, runs in seqs for _ in runs]
            bds = [(s["width"], s["height"]) if bounded else None for s, _, runs in seqs
                   for _ in runs]
            curve = va.eao_curve(trajs, gts, bds)
            if kind == "supervised_eao_curve":
                np.testing.assert_allclose(curve, ref[key], rtol=0, atol=TOL)
            else:
                assert va.eao_score(curve, entry["low"], entry["high"]) == pytest.approx(
                    ref[key], abs=TOL), key
    # The fixture really exercises failures, repetitions and the no-failure case, and
    # failures on polygon ground truth, with box and polygon predictions.
    assert ref["cumulative_failures"] > 0 and ref["ar"]["delta"]["failures"] == 0
    assert ref["ar"]["hotel"]["failures"] > 0 and ref["ar"]["india"]["failures"] > 0
    assert any("," in line and line.count(",") == 7 for _, _, runs in seqs
               for line in vf.format_vot_trajectory(runs[-1]).splitlines())


@needs_vot
def test_live_crosscheck_with_vot_toolkit(tmp_path: Path) -> None:
    out = tmp_path / "crosscheck.json"
    proc = subprocess.run([sys.executable, str(REPO / "benchmarks" / "vot_crosscheck.py"),
                           "--vot-python", str(VOT_PYTHON), "--json-out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=REPO)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["toolkit"] == "0.9.0"
    assert result["max_abs_difference"]["files_differing_from_toolkit"] == 0
    assert result["max_abs_difference_overall"] <= TOL
    # The fixture holds the same numbers the toolkit gives today.
    fixture_ref = _fixture()["reference"]
    assert result["reference"]["eao_curve"] == pytest.approx(fixture_ref["eao_curve"], abs=1e-12)
