"""The public benchmarks' layouts (GOT-10k, LaSOT, TrackingNet, UAV123, NfS, TC-128, DTB70):
each generated small in tmp_path, read by our loader and by got10k-toolkit's dataset class,
and scored by both: our scores equal got10k-toolkit's experiment to 1e-9.

got10k-toolkit 0.1.3 has experiments for GOT-10k, UAV123, NfS, TColor128 and DTB70 only; for
LaSOT and TrackingNet its dataset classes are scored with its ExperimentOTB (what its later
ExperimentLaSOT does). Its bugs are stepped around where they are met: LaSOT's constructor
fails before it reads its split list; TrackingNet looks for frames in ``TRAIN_<i>/<seq>/``
(not ``frames/<seq>/``) and sorts them by ``int(<whole path>)``. Plots are switched off
(they only draw the same numbers).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from stt_bench.datasets.base import Dataset, DatasetError
from stt_bench.datasets.benchmark_tables import UAV123_SUBSEQUENCES, lasot_test_names
from stt_bench.datasets.benchmarks import (
    load_dtb70,
    load_got10k,
    load_lasot,
    load_nfs,
    load_tc128,
    load_trackingnet,
    load_uav123,
)
from stt_bench.evaluation import evaluate
from stt_bench.evaluation.got10k_ao import evaluate_ao

got10k = pytest.importorskip("got10k")
pytest.importorskip("six")

W, H = 320, 240
#: the largest difference each comparison measured (printed with pytest -s)
MEASURED: dict[str, float] = {}


@pytest.fixture(autouse=True)
def _no_user_config(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv("STT_BENCH_CONFIG", raising=False)
    monkeypatch.delenv("STT_BENCH_DATA", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv("STT_BENCH_CACHE", str(tmp_path / "cache"))  # a test's own caches
    monkeypatch.delenv("STT_BENCH_EVAL_CACHE", raising=False)


def _jpeg() -> bytes:
    import cv2

    ok, data = cv2.imencode(".jpg", np.zeros((H, W, 3), np.uint8))
    assert ok
    return data.tobytes()


JPEG = _jpeg()


def _frames(folder: Path, numbers: range, pattern: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for k in numbers:
        (folder / (pattern % k)).write_bytes(JPEG)


def _gt(rng: np.random.Generator, n: int) -> np.ndarray:
    xy = rng.uniform(-10, 260, (n, 2))
    wh = rng.uniform(5, 90, (n, 2))
    return np.round(np.column_stack([xy, wh]), 2)


def _pred(rng: np.random.Generator, gt: np.ndarray) -> np.ndarray:
    pred = np.nan_to_num(gt, nan=50.0) + rng.normal(0, 12, gt.shape)
    pred[:, 2:] = np.abs(pred[:, 2:]) + 1
    return np.round(pred, 3)  # what '%.3f' writes, so both sides read the same numbers


def _save(path: Path, rows: np.ndarray, fmt: str = "%.3f") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, rows, fmt=fmt, delimiter=",")


def _otb_experiment(cls: type, dataset: Any, results: Path, reports: Path) -> Any:
    """got10k's OTB-style experiment around ``dataset`` (its own constructor would look for
    the data in its own place), plots off."""
    exp = cls.__new__(cls)
    exp.dataset, exp.result_dir, exp.report_dir = dataset, str(results), str(reports)
    exp.nbins_iou, exp.nbins_ce = 21, 51
    exp.plot_curves = lambda *a, **k: None
    return exp


def _compare_otb(label: str, ours: Dataset, boxes: dict[str, np.ndarray], exp: Any,
                 preset: str) -> float:
    """Our ``preset`` scores against got10k's report of the same boxes: overall and per
    sequence success and precision curves and scores; returns the largest difference."""
    for name, b in boxes.items():
        _save(Path(exp.result_dir) / "t" / f"{name}.txt", b)
    theirs = exp.report(["t"])["t"]
    with np.errstate(invalid="ignore"):
        t = evaluate(ours, {"t": boxes}, preset=preset, resamples=10).trackers["t"]
    o = theirs["overall"]
    diffs = [
        np.abs(t.overall.success_curve - np.array(o["success_curve"])).max(),
        np.abs(t.overall.precision_curve[:51] - np.array(o["precision_curve"])).max(),
        abs(t.overall.success_auc - o["success_score"]),
        abs(t.overall.precision - o["precision_score"]),
    ]
    for i, name in enumerate(t.sequences):
        s = theirs["seq_wise"][name]
        diffs.append(np.abs(t.success[i] - np.array(s["success_curve"])).max())
        diffs.append(np.abs(t.precision[i, :51] - np.array(s["precision_curve"])).max())
    assert sorted(t.sequences) == sorted(theirs["seq_wise"])
    worst = float(max(diffs))
    MEASURED[label] = worst
    print(f"{label}: largest difference {worst:.3g}")
    assert worst <= 1e-9
    return worst


# --- GOT-10k ----------------------------------------------------------------------------


def _got10k_tree(root: Path, rng: np.random.Generator, split: str = "val",
                 count: int = 4) -> dict[str, np.ndarray]:
    names = [f"GOT-10k_{split.capitalize()}_{i:06d}" for i in range(1, count + 1)]
    (root / split).mkdir(parents=True)
    (root / split / "list.txt").write_text("\n".join(names) + "\n")
    gts = {}
    for name in names:
        n = int(rng.integers(8, 30))
        folder = root / split / name
        _frames(folder, range(1, n + 1), "%08d.jpg")
        gt = _gt(rng, n)
        _save(folder / "groundtruth.txt", gt[:1] if split == "test" else gt, "%.2f")
        cover = rng.integers(0, 9, n)
        cover[0] = 8
        np.savetxt(folder / "cover.label", cover, fmt="%d")
        np.savetxt(folder / "absence.label", (cover == 0).astype(int), fmt="%d")
        np.savetxt(folder / "cut_by_image.label", np.zeros(n, int), fmt="%d")
        (folder / "meta_info.ini").write_text(
            f"[METAINFO]\nurl: https://example.org/{name}\nobject_class: ant\n"
            f"resolution: ({W}, {H})\n")
        gts[name] = gt
    return gts


def test_got10k_ao_equals_got10k_toolkit(tmp_path: Path) -> None:
    from got10k.experiments import ExperimentGOT10k

    rng = np.random.default_rng(1)
    gts = _got10k_tree(tmp_path / "GOT-10k", rng)
    ds = load_got10k(tmp_path / "GOT-10k")
    assert ds.names() == list(gts) and not ds.withheld
    assert all(s.image_size == (W, H) and s.absent is not None for s in ds)
    results = tmp_path / "res"
    runs: dict[str, list[np.ndarray]] = {}
    for name, gt in gts.items():
        runs[name] = [_pred(rng, gt) for _ in range(3)]  # three repetitions, pooled
        for r, b in enumerate(runs[name], start=1):
            _save(results / "GOT-10k" / "t" / name / f"{name}_{r:03d}.txt", b)
        np.savetxt(results / "GOT-10k" / "t" / name / f"{name}_time.txt",
                   np.full((len(gt), 3), 0.01), fmt="%.8f", delimiter=",")
    exp = ExperimentGOT10k(str(tmp_path / "GOT-10k"), subset="val",
                           result_dir=str(results), report_dir=str(tmp_path / "rep"))
    exp.plot_curves = lambda *a, **k: None
    theirs = exp.report(["t"])["t"]
    ours = evaluate_ao(ds, runs)
    o = theirs["overall"]
    diffs = [abs(ours.ao - o["ao"]), abs(ours.sr50 - o["sr"]),
             float(np.abs(ours.success_curve - np.array(o["succ_curve"])).max())]
    for name, s in theirs["seq_wise"].items():
        diffs += [abs(ours.sequences[name]["ao"] - s["ao"]),
                  abs(ours.sequences[name]["sr50"] - s["sr"])]
    MEASURED["GOT-10k AO/SR"] = max(diffs)
    print(f"GOT-10k AO/SR: largest difference {max(diffs):.3g}")
    assert max(diffs) <= 1e-9
    # keeping the absent frames is the other preset: it scores more frames
    kept = evaluate_ao(ds, runs, absent="keep")
    assert kept.n_frames == sum(3 * (len(g) - 1) for g in gts.values()) > ours.n_frames


def test_got10k_test_split_withholds_ground_truth(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    gts = _got10k_tree(tmp_path, rng, split="test", count=2)
    ds = load_got10k(tmp_path, name="got10k-test", subset="test")
    assert "not public" in ds.withheld and "\n" not in ds.withheld
    for seq in ds:
        assert len(seq) == len(seq.frames) == len(gts[seq.name])
        np.testing.assert_array_equal(seq.init_box, gts[seq.name][0])
        assert np.isnan(seq.ground_truth[1:]).all()


# --- LaSOT ------------------------------------------------------------------------------


def _lasot_tree(root: Path, rng: np.random.Generator, flat: bool,
                extra: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    gts = {}
    for name in (*lasot_test_names(), *extra):
        cls = name.rsplit("-", 1)[0]
        folder = root / name if flat else root / cls / name
        n = int(rng.integers(3, 7))
        _frames(folder / "img", range(1, n + 1), "%08d.jpg")
        gt = _gt(rng, n)
        _save(folder / "groundtruth.txt", gt, "%.2f")
        occ = (rng.random(n) < 0.2).astype(int)
        occ[0] = 0
        (folder / "full_occlusion.txt").write_text(",".join(map(str, occ)))
        (folder / "out_of_view.txt").write_text(",".join(["0"] * n))
        (folder / "nlp.txt").write_text(f"the {cls}\n")
        gts[name] = gt
    return gts


def _got10k_lasot(root: Path) -> Any:
    """got10k's LaSOT class on ``root``: 0.1.3's constructor fails twice before it reads its
    split list (``_check_integrity`` called with an argument too many, then ``basename`` of a
    generator), so its attributes are set as its constructor goes on to set them: the test
    names of its lasot.json, ``<root>/<class>/<name>/img`` and ``groundtruth.txt`` beside."""
    from got10k.datasets import LaSOT

    lasot = LaSOT.__new__(LaSOT)
    split = json.loads((Path(got10k.__file__).parent / "datasets" / "lasot.json").read_text())
    lasot.root_dir, lasot.subset, lasot.return_meta = str(root), "test", False
    lasot.seq_names = split["test"]
    lasot.seq_dirs = [os.path.join(str(root), n[:n.rfind("-")], n, "img")
                      for n in lasot.seq_names]
    lasot.anno_files = [os.path.join(os.path.dirname(d), "groundtruth.txt")
                        for d in lasot.seq_dirs]
    return lasot


def test_lasot_equals_got10k_and_both_layouts_read_alike(tmp_path: Path) -> None:
    from got10k.experiments import ExperimentOTB

    rng = np.random.default_rng(3)
    gts = _lasot_tree(tmp_path / "per-class", rng, flat=False, extra=("airplane-2",))
    ds = load_lasot(tmp_path / "per-class")
    assert ds.names() == sorted(lasot_test_names()) and len(ds) == 280  # the extra left out
    assert ds["airplane-1"].subset == "airplane" and "nlp" in ds["airplane-1"].meta
    assert len(load_lasot(tmp_path / "per-class", subset="all")) == 281
    boxes = {n: _pred(rng, gts[n]) for n in ds.names()}
    theirs = _got10k_lasot(tmp_path / "per-class")
    assert sorted(theirs.seq_names) == ds.names()  # our test list is LaSOT's
    exp = _otb_experiment(ExperimentOTB, theirs, tmp_path / "res", tmp_path / "rep")
    _compare_otb("LaSOT (got10k preset)", ds, boxes, exp, "got10k")
    # the flat layout (every <class>-<n> at the root) reads the same sequences and scores
    for name in gts:
        folder = tmp_path / "flat" / name
        folder.mkdir(parents=True)
        os.replace(tmp_path / "per-class" / name.rsplit("-", 1)[0] / name, folder)
    flat = load_lasot(tmp_path / "flat")
    assert flat.names() == ds.names()
    a = evaluate(ds, {"t": boxes}, preset="lasot", resamples=10).trackers["t"].overall
    b = evaluate(flat, {"t": boxes}, preset="lasot", resamples=10).trackers["t"].overall
    assert a.success_auc == b.success_auc and a.norm_precision == b.norm_precision


def _lasot_official(pred: np.ndarray, gt: np.ndarray, absent: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """LaSOT's MATLAB toolkit (calc_seq_err_robust.m + eval_tracker.m), one frame at a time:
    repair, frame 1 := GT, absent frames removed from the hits (not the frame count), +1-pixel
    overlap, invalid GT: overlap -1 and centre error -1."""
    res = pred.copy()
    for i in range(1, len(gt)):
        r = res[i]
        if (np.isnan(r).any() or r[2] <= 0 or r[3] <= 0) and not np.isnan(gt[i]).any():
            res[i] = res[i - 1]
    res[0] = gt[0]
    keep = ~absent
    r, g = res[keep], gt[keep]
    c, cg = r[:, :2] + (r[:, 2:] - 1) / 2, g[:, :2] + (g[:, 2:] - 1) / 2
    err = np.sqrt(((c - cg) ** 2).sum(axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):  # zero-size GT: invalid anyway
        nerr = np.sqrt(((c / g[:, 2:] - cg / g[:, 2:]) ** 2).sum(axis=1))
    valid = (g > 0).all(axis=1)
    ov = np.full(len(g), -1.0)
    for k in np.flatnonzero(valid):
        left = max(r[k, 0], g[k, 0])
        right = min(r[k, 0] + r[k, 2] - 1, g[k, 0] + g[k, 2] - 1)
        top = max(r[k, 1], g[k, 1])
        bottom = min(r[k, 1] + r[k, 3] - 1, g[k, 1] + g[k, 3] - 1)
        inter = max(0.0, right - left + 1) * max(0.0, bottom - top + 1)
        ov[k] = inter / (r[k, 2] * r[k, 3] + g[k, 2] * g[k, 3] - inter)
    err[~valid], nerr[~valid] = -1, -1
    n = len(gt)
    succ = np.array([(ov > t).sum() for t in np.arange(21) * 0.05]) / n
    prec = np.array([(err <= t).sum() for t in range(51)]) / n
    norm = np.array([(nerr <= t / 100).sum() for t in range(51)]) / n
    return succ, prec, norm


def test_lasot_preset_follows_the_lasot_toolkit(tmp_path: Path) -> None:
    from stt_bench.datasets.base import Sequence

    rng = np.random.default_rng(4)
    seqs, boxes, expected = [], {}, []
    for i in range(12):
        n = int(rng.integers(5, 60))
        gt = _gt(rng, n)
        gt[rng.random(n) < 0.1] = 0  # LaSOT writes absent boxes as zeros
        gt[0] = [10, 10, 30, 30]
        absent = rng.random(n) < 0.15
        absent[0] = False
        if i == 7:  # the target absent throughout: every curve zero, left out of the means
            absent[:] = True
        pred = _pred(rng, np.where(gt > 0, gt, 40))
        pred[rng.random(n) < 0.1, 2] = 0  # repaired to the previous box
        seqs.append(Sequence(f"s{i}", [], gt, absent=absent))
        boxes[f"s{i}"] = pred
        expected.append(_lasot_official(pred, gt, absent))
    t = evaluate(Dataset("lasot", seqs), {"t": boxes}, preset="lasot",
                 resamples=10).trackers["t"]
    succ, prec, norm = (np.array([e[k] for e in expected]) for k in range(3))

    def draw_save(curves: np.ndarray) -> np.ndarray:  # plotDrawSave.m's average
        kept = curves[curves.sum(axis=1) > np.finfo(np.float64).eps]
        return kept.mean(axis=0)

    assert not succ[7].any() and not prec[7].any() and not norm[7].any()
    worst = max(np.abs(t.success - succ).max(), np.abs(t.precision[:, :51] - prec).max(),
                np.abs(t.norm_precision - norm).max(),
                abs(t.overall.norm_precision - draw_save(norm)[20]),
                abs(t.overall.success_auc - draw_save(succ).mean()),
                abs(t.overall.precision - draw_save(prec)[20]),
                np.abs(t.overall.precision_curve[:51] - draw_save(prec)).max())
    assert t.overall.n_sequences == 12  # every sequence scored, 11 in each average
    MEASURED["LaSOT (lasot preset vs its MATLAB rules)"] = worst
    assert worst <= 1e-9


# --- TrackingNet ------------------------------------------------------------------------


def test_trackingnet_equals_got10k(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import got10k.datasets.trackingnet as tn_module
    from got10k.datasets import TrackingNet
    from got10k.experiments import ExperimentOTB

    rng = np.random.default_rng(5)
    gts = {}
    for c in range(12):  # got10k wants all twelve chunks; two hold sequences here
        for sub in ("anno", "frames"):
            (tmp_path / f"TRAIN_{c}" / sub).mkdir(parents=True)
    for chunk in ("TRAIN_2", "TRAIN_11"):
        for i in range(3):
            name = f"{chunk[6:]}{i}xYz_{i}"
            n = int(rng.integers(4, 25))
            _frames(tmp_path / chunk / "frames" / name, range(n), "%d.jpg")  # 0-based
            gts[name] = _gt(rng, n)
            _save(tmp_path / chunk / "anno" / f"{name}.txt", gts[name], "%.2f")
    ds = load_trackingnet(tmp_path, name="trackingnet-train", subset="train")
    assert sorted(ds.names()) == sorted(gts)
    assert ds["20xYz_0"].frames[0].name == "0.jpg"
    boxes = {n: _pred(rng, g) for n, g in gts.items()}
    # 0.1.3 sorts frames by int(<whole path>[:-4]); sort by the file's number instead
    monkeypatch.setattr(tn_module, "sorted", lambda xs, key=None: sorted(xs) if key is None
                        else sorted(xs, key=lambda p: int(os.path.basename(p)[:-4])),
                        raising=False)
    theirs = TrackingNet(str(tmp_path), subset="train")
    # 0.1.3 looks for the frames in TRAIN_<i>/<seq>/, beside the frames/ folder it checks for
    theirs.seq_dirs = [os.path.join(os.path.dirname(d), "frames", os.path.basename(d))
                       for d in theirs.seq_dirs]
    exp = _otb_experiment(ExperimentOTB, theirs, tmp_path / "res", tmp_path / "rep")
    _compare_otb("TrackingNet (got10k preset)", ds, boxes, exp, "got10k")


def test_trackingnet_test_withholds_ground_truth(tmp_path: Path) -> None:
    rng = np.random.default_rng(6)
    _frames(tmp_path / "TEST" / "frames" / "abc", range(9), "%d.jpg")
    _save(tmp_path / "TEST" / "anno" / "abc.txt", _gt(rng, 1), "%.2f")
    ds = load_trackingnet(tmp_path)
    assert len(ds["abc"]) == 9 and "not public" in ds.withheld


# --- UAV123 -----------------------------------------------------------------------------


def test_uav123_equals_got10k_with_subsequence_ranges(tmp_path: Path) -> None:
    from got10k.datasets import UAV123
    from got10k.experiments import ExperimentUAV123

    rng = np.random.default_rng(7)
    root = tmp_path / "UAV123"
    gts = {}
    for name in ("bird1_1", "person8_2"):
        video, k = name.rsplit("_", 1)
        first, last = UAV123_SUBSEQUENCES[video][int(k) - 1]
        _frames(root / "data_seq" / "UAV123" / video, range(first, last + 1), "%06d.jpg")
        gt = _gt(rng, last - first + 1)
        gt[rng.random(len(gt)) < 0.1] = np.nan  # UAV123 writes NaN rows for absent targets
        gt[0] = [20, 20, 40, 40]
        gts[name] = gt
        _save(root / "anno" / "UAV123" / f"{name}.txt", gt, "%.2f")
    flags = np.zeros(12, int)
    flags[[0, 4]] = 1
    att = root / "anno" / "UAV123" / "att"
    att.mkdir()
    (att / "bird1_1.txt").write_text(",".join(map(str, flags)))
    for extra in ("readme.txt", "license.txt"):  # got10k wants > 3 entries at the root
        (root / extra).write_text("")
    ds = load_uav123(root)
    assert ds["person8_2"].start_frame == 1075
    assert ds["person8_2"].frames[0].name == "001075.jpg"
    assert ds["bird1_1"].attributes == ("SV", "FOC")
    assert ds.subsets == {} and ds["bird1_1"].subset is None
    boxes = {n: _pred(rng, g) for n, g in gts.items()}
    exp = _otb_experiment(ExperimentUAV123, UAV123(str(root), "UAV123"), tmp_path / "res",
                          tmp_path / "rep")
    _compare_otb("UAV123 (got10k-uav preset)", ds, boxes, exp, "got10k-uav")


def test_uav20l_equals_got10k(tmp_path: Path) -> None:
    from got10k.datasets import UAV123
    from got10k.experiments import ExperimentUAV123

    rng = np.random.default_rng(14)
    root = tmp_path / "UAV123"
    gt = _gt(rng, 1717)  # car3, UAV20L's shortest video, whole
    gt[rng.random(len(gt)) < 0.05] = np.nan
    gt[0] = [20, 20, 40, 40]
    _frames(root / "data_seq" / "UAV123" / "car3", range(1, 1718), "%06d.jpg")
    _save(root / "anno" / "UAV20L" / "car3.txt", gt, "%.2f")
    for extra in ("readme.txt", "license.txt"):  # got10k wants > 3 entries at the root
        (root / extra).write_text("")
    ds = load_uav123(root, name="uav20l", version="UAV20L")
    assert ds.names() == ["car3"] and ds.preset == "got10k-uav"
    exp = _otb_experiment(ExperimentUAV123, UAV123(str(root), "UAV20L"), tmp_path / "res",
                          tmp_path / "rep")
    _compare_otb("UAV20L (got10k-uav preset)", ds, {"car3": _pred(rng, gt)}, exp, "got10k-uav")


def test_uav123_tables_equal_got10k_config() -> None:
    meta = json.loads((Path(got10k.__file__).parent / "datasets" / "uav123.json").read_text())
    ours = {f"{v}_{k}": (a, b) for v, parts in UAV123_SUBSEQUENCES.items()
            for k, (a, b) in enumerate(parts, start=1)}
    theirs = {n: (m["start_frame"], m["end_frame"]) for n, m in meta["UAV123"].items()
              if n != m["folder_name"]}
    assert ours == theirs


# --- NfS, TC-128, DTB70 -----------------------------------------------------------------


@pytest.mark.parametrize("fps", [30, 240])
def test_nfs_equals_got10k(tmp_path: Path, fps: int) -> None:
    from got10k.datasets import NfS
    from got10k.experiments import ExperimentNfS

    rng = np.random.default_rng(8)
    per_frame = 8 if fps == 30 else 1  # the 30 FPS folder carries the 240 FPS annotation
    for name, n in (("Basketball", 12), ("bee", 7)):
        _frames(tmp_path / name / str(fps) / name, range(1, n + 1), "%05d.jpg")
        gt = _gt(rng, n * per_frame)
        lines = [f"{i} {x:.2f} {y:.2f} {x + w:.2f} {y + h:.2f} {i} 0 0 0 \"person\""
                 for i, (x, y, w, h) in enumerate(gt, start=1)]
        (tmp_path / name / str(fps) / f"{name}.txt").write_text("\n".join(lines) + "\n")
    ds = load_nfs(tmp_path, fps=fps)
    assert [len(s) for s in ds] == [12, 7]
    boxes = {s.name: _pred(rng, s.ground_truth) for s in ds}
    exp = _otb_experiment(ExperimentNfS, NfS(str(tmp_path), fps), tmp_path / "r",
                          tmp_path / "p")
    _compare_otb(f"NfS {fps} (got10k preset)", ds, boxes, exp, "got10k")


def test_tc128_equals_got10k(tmp_path: Path) -> None:
    from got10k.datasets import TColor128
    from got10k.experiments import ExperimentTColor128

    rng = np.random.default_rng(9)
    for name, (first, last) in (("Airport_ce", (1, 9)), ("Ball_ce1", (3, 20))):
        _frames(tmp_path / name / "img", range(1, last + 2), "%04d.jpg")
        _save(tmp_path / name / f"{name}_gt.txt", _gt(rng, last - first + 1), "%.2f")
        (tmp_path / name / f"{name}_frames.txt").write_text(f"{first},{last}\n")
    (tmp_path / "Airport_ce" / "Airport_ce_att.txt").write_text("IV, SV\n")
    ds = load_tc128(tmp_path)
    assert ds["Ball_ce1"].start_frame == 3 and ds["Ball_ce1"].frames[0].name == "0003.jpg"
    assert ds["Airport_ce"].attributes == ("IV", "SV")
    boxes = {s.name: _pred(rng, s.ground_truth) for s in ds}
    exp = _otb_experiment(ExperimentTColor128, TColor128(str(tmp_path), download=False),
                          tmp_path / "r", tmp_path / "p")
    _compare_otb("TC-128 (got10k preset)", ds, boxes, exp, "got10k")


def test_dtb70_equals_got10k(tmp_path: Path) -> None:
    from got10k.datasets import DTB70
    from got10k.experiments import ExperimentDTB70

    rng = np.random.default_rng(10)
    for name, n in (("Animal1", 15), ("Car2", 6), ("Yacht4", 11)):
        _frames(tmp_path / name / "img", range(1, n + 1), "%05d.jpg")
        _save(tmp_path / name / "groundtruth_rect.txt", _gt(rng, n), "%.2f")
    (tmp_path / "Car2" / "attributes.txt").write_text("1,0,1,0,0,0,0,0,0,0,0\n")
    ds = load_dtb70(tmp_path)
    assert ds["Car2"].attributes == ("SV", "OCC")
    boxes = {s.name: _pred(rng, s.ground_truth) for s in ds}
    exp = _otb_experiment(ExperimentDTB70, DTB70(str(tmp_path)), tmp_path / "r", tmp_path / "p")
    _compare_otb("DTB70 (got10k preset)", ds, boxes, exp, "got10k")


# --- a folder in the wrong layout: one line naming what was expected --------------------


@pytest.mark.parametrize(("loader", "words"), [
    (load_got10k, "val/list.txt"), (load_lasot, "groundtruth.txt"),
    (load_trackingnet, "TEST/anno"), (load_uav123, "anno/UAV123"),
    (load_nfs, "30/Basketball.txt"), (load_tc128, "_gt.txt"),
    (load_dtb70, "groundtruth_rect.txt"),
])
def test_wrong_layout_is_one_line_naming_what_was_expected(tmp_path: Path, loader: Any,
                                                           words: str) -> None:
    (tmp_path / "something" / "img").mkdir(parents=True)  # an OTB-ish folder, not theirs
    (tmp_path / "something" / "groundtruth_rect.txt").write_text("1,2,3,4\n") \
        if loader is not load_dtb70 else None
    with pytest.raises(DatasetError) as err:
        loader(tmp_path)
    message = str(err.value)
    assert "\n" not in message and "expected" in message
    assert words.replace("/", os.sep) in message or words in message


def test_builtin_names_are_listed_and_load(tmp_path: Path) -> None:
    from stt_bench.datasets.listing import describe_datasets
    from stt_bench.registry import Registry

    rng = np.random.default_rng(11)
    _got10k_tree(tmp_path / "g", rng, count=2)
    reg = Registry(["stt_bench.datasets.builtin"], entry_point_plugins=False, env=False)
    rows = {r["name"]: r for r in describe_datasets(reg, {"got10k": tmp_path / "g"})}
    for name in ("got10k", "got10k-test", "lasot", "lasot-ext", "trackingnet", "uav123",
                 "uav20l", "nfs", "nfs240", "tc128", "dtb70"):
        assert name in rows
    assert rows["got10k"]["available"] and rows["got10k"]["sequences"] == 2
    assert reg.load_dataset("got10k", tmp_path / "g").names()[0] == "GOT-10k_Val_000001"


# --- report, pack -----------------------------------------------------------------------


def _write_results(results: Path, dataset: str, tracker: str, boxes: dict[str, np.ndarray]
                   ) -> None:
    for name, b in boxes.items():
        _save(results / dataset / tracker / f"{name}.txt", b)
        np.savetxt(results / dataset / tracker / f"{name}_time.txt", np.full(len(b), 0.02),
                   fmt="%.6f")


def test_pack_writes_each_servers_archive(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                          ) -> None:
    import zipfile

    from stt_bench.cli.app import main

    rng = np.random.default_rng(12)
    gts = _got10k_tree(tmp_path / "g", rng, split="test", count=3)
    boxes = {n: _pred(rng, g) for n, g in gts.items()}
    _write_results(tmp_path / "res", "got10k-test", "t", boxes)
    out = tmp_path / "sub" / "t.zip"
    assert main(["pack", "--dataset", "got10k-test", "--root", str(tmp_path / "g"),
                 "--results", str(tmp_path / "res"), "--tracker", "t", "--out", str(out)]) == 0
    with zipfile.ZipFile(out) as zf:
        names = set(zf.namelist())
        first = next(iter(gts))
        got = np.loadtxt(zf.open(f"{first}/{first}_001.txt"), delimiter=",")
    assert names == {f"{n}/{n}_{k}.txt" for n in gts for k in ("001", "time")}
    np.testing.assert_allclose(got, boxes[first], atol=1e-4)
    # the report of a withheld test set is one line saying so
    assert main(["report", "--dataset", "got10k-test", "--root", str(tmp_path / "g"),
                 "--results", str(tmp_path / "res"), "--no-plots", "--no-cache"]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert "not public" in printed[-1] and "pack" in printed[-1]
    # a sequence missing: one line, and no archive left behind
    (tmp_path / "res" / "got10k-test" / "t" / f"{first}.txt").unlink()
    bad = tmp_path / "sub" / "bad.zip"
    assert main(["pack", "--dataset", "got10k-test", "--root", str(tmp_path / "g"),
                 "--results", str(tmp_path / "res"), "--tracker", "t", "--out", str(bad)]) != 0
    assert not bad.exists() and sorted(p.name for p in bad.parent.iterdir()) == ["t.zip"]

    tn = tmp_path / "tn"
    for name in ("a1", "b2"):
        _frames(tn / "TEST" / "frames" / name, range(5), "%d.jpg")
        _save(tn / "TEST" / "anno" / f"{name}.txt", _gt(rng, 1), "%.2f")
    _write_results(tmp_path / "res", "trackingnet", "t",
                   {n: _pred(rng, _gt(rng, 5)) for n in ("a1", "b2")})
    out = tmp_path / "tn.zip"
    assert main(["pack", "--dataset", "trackingnet", "--root", str(tn), "--results",
                 str(tmp_path / "res"), "--tracker", "t", "--out", str(out)]) == 0
    with zipfile.ZipFile(out) as zf:
        assert sorted(zf.namelist()) == ["a1.txt", "b2.txt"]


def test_report_uses_the_benchmarks_preset_and_got10k_columns(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from stt_bench.cli.app import PRESET_NAMES, main
    from stt_bench.evaluation import PRESETS

    assert list(PRESETS) == PRESET_NAMES
    rng = np.random.default_rng(13)
    gts = _got10k_tree(tmp_path / "g", rng, count=3)
    boxes = {n: _pred(rng, g) for n, g in gts.items()}
    _write_results(tmp_path / "res", "got10k", "t", boxes)
    assert main(["report", "--dataset", "got10k", "--root", str(tmp_path / "g"), "--results",
                 str(tmp_path / "res"), "--no-plots", "--no-cache", "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["preset"] == "got10k"  # the dataset's own, with none asked for
    ao = evaluate_ao(load_got10k(tmp_path / "g"), boxes)
    columns = doc["trackers"]["t"]
    assert abs(columns["AO"] - 100 * ao.ao) < 1e-9 and abs(columns["SR0.5"] - 100 * ao.sr50) < 1e-9


@pytest.mark.parametrize(("flags", "words"), [("0,x,0", "expected one number per frame"),
                                              ("0,0", "2 flags for 3 ground-truth rows")])
def test_lasot_bad_flag_file_is_one_line(tmp_path: Path, flags: str, words: str) -> None:
    folder = tmp_path / "airplane" / "airplane-1"
    folder.mkdir(parents=True)
    _save(folder / "groundtruth.txt", _gt(np.random.default_rng(0), 3), "%.2f")
    (folder / "full_occlusion.txt").write_text(flags)
    with pytest.raises(DatasetError, match=words) as err:
        load_lasot(tmp_path, subset="all")  # no img/: annotations only, as LaSOT's toolkit
    assert "full_occlusion.txt" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("where", ["att", "annos/att"])
def test_lasot_reads_its_toolkits_attribute_files(tmp_path: Path, where: str) -> None:
    """With the toolkit's ``annos/att/<seq>.txt`` copied into the root, each sequence has its
    flagged attributes of LaSOT's 14 (in the toolkit's order), and a report has a table per
    attribute over the sequences flagged; without them, FOC and OV as before."""
    from stt_bench.datasets.benchmark_tables import LASOT_ATTRIBUTES

    rng = np.random.default_rng(31)
    gts = _lasot_tree(tmp_path / "L", rng, flat=False)
    plain = load_lasot(tmp_path / "L")
    assert list(plain.attribute_names) == ["FOC", "OV"]
    assert all(s.attributes == () for s in plain)
    att = tmp_path / "L" / where
    att.mkdir(parents=True)
    flagged = {}
    for i, name in enumerate(sorted(gts)[:40]):
        flags = (rng.random(14) < 0.3).astype(int)
        flags[0] = i % 2  # IV on every other one
        (att / f"{name}.txt").write_text(",".join(map(str, flags)) + "\n")
        flagged[name] = tuple(c for c, f in zip(LASOT_ATTRIBUTES, flags, strict=True) if f)
    ds = load_lasot(tmp_path / "L")
    assert list(ds.attribute_names) == list(LASOT_ATTRIBUTES)
    assert ds.attribute_names["ARC"] == "Aspect Ratio Change"
    for s in ds:
        assert s.attributes == flagged.get(s.name, ()), s.name
    result = evaluate(ds, {"t": {n: g for n, g in gts.items()}}, "lasot")
    assert result.attribute_sizes["IV"] == 20
    assert result.trackers["t"].attributes["IV"].n_sequences == 20
    (att / f"{sorted(gts)[0]}.txt").write_text("0,1,0\n")
    with pytest.raises(DatasetError, match=r"expected one line of 14 comma-separated 0/1 "
                                           r"flags, for IV, POC, DEF") as err:
        load_lasot(tmp_path / "L")
    assert "\n" not in str(err.value)


def test_empty_token_scan_equals_the_regex_it_replaces() -> None:
    """The ground-truth parser's check for empty tokens is string scans, not the regex (a
    third of loading LaSOT): every text over its alphabet up to 6 characters gets one
    verdict from both."""
    import itertools

    from stt_bench.datasets.numbers import _NOT_PLAIN, may_hold_empty_token

    for n in range(7):
        for chars in itertools.product("1, \t\nx", repeat=n):
            text = "".join(chars)
            assert bool(_NOT_PLAIN.search(text)) == may_hold_empty_token(text), repr(text)


def test_lasot_tables_come_back_from_the_cache_until_a_file_changes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import stt_bench.datasets.benchmarks as benchmarks

    rng = np.random.default_rng(15)
    gts = _lasot_tree(tmp_path / "L", rng, flat=False)
    old = 1_000_000_000  # files older than the racy window, as a downloaded dataset's are
    for path in (tmp_path / "L").rglob("*.txt"):
        os.utime(path, (old, old))
    first = load_lasot(tmp_path / "L")
    assert len(list((tmp_path / "cache" / "tables").glob("*.npz"))) == 1

    def no_parse(path: Path) -> np.ndarray:
        raise AssertionError(f"{path} parsed again")

    monkeypatch.setattr(benchmarks, "_boxes", no_parse)
    monkeypatch.setattr(benchmarks, "_plain_ground_truth", no_parse)  # the batch reader
    again = load_lasot(tmp_path / "L")  # every array from the cache
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.ground_truth, b.ground_truth)
        np.testing.assert_array_equal(a.absent, b.absent)
        assert a.frame_attributes.keys() == b.frame_attributes.keys()
    monkeypatch.undo()
    monkeypatch.setenv("STT_BENCH_CACHE", str(tmp_path / "cache"))
    # an edited file (same size, same mtime kept) is another inode or size: parsed again
    name = "airplane-1"
    gt_file = tmp_path / "L" / "airplane" / name / "groundtruth.txt"
    edited = gts[name].copy()
    edited[0, 0] += 1000
    _save(gt_file, edited, "%.2f")
    os.utime(gt_file, (old + 5, old + 5))
    np.testing.assert_array_equal(load_lasot(tmp_path / "L")[name].ground_truth, edited)
    monkeypatch.setenv("STT_BENCH_EVAL_CACHE", "off")  # the one switch turns it off too
    monkeypatch.setattr(benchmarks, "_boxes", no_parse)
    monkeypatch.setattr(benchmarks, "_plain_ground_truth", no_parse)
    with pytest.raises(AssertionError, match="parsed again"):
        load_lasot(tmp_path / "L")
