"""vot-toolkit's own ``vot evaluate`` running our served dsst over TraX, on tiny generated
sequences with polygon ground truth: a legacy supervised stack (the ``stt-trax`` runtime of
stt_bench/trax/vot_runtime.py) and a VOTS-style multi-object stack (the toolkit's ``trax``).

The supervised trajectories equal our own vot-supervised run's (same failures, same resets;
boxes to the 4 decimals a TraX rectangle carries) and the toolkit's analysis of its run
equals ours of our run; each object of the multi-object run is the trajectory of a tracker
of its own.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from stt_bench.evaluation import vot as va
from stt_bench.experiments.vot import VotSupervised, vot_ground_truth
from stt_bench.results import vot_files as vf
from tests.targets import textured_patch
from tests.vot_side import VOT_CLI, needs_vot, needs_vot_adapter

pytest.importorskip("trax")
pytestmark = [needs_vot, pytest.mark.slow]

W, H, N = 128, 96, 30
TW, TH = 24, 20
JUMP = 14  # the target jumps away on this frame: a failure, then a reset 5 frames later
SERVE = f"{sys.executable} -m stt_bench.trax.serve --tracker dsst"
EAO = (1, 20)


def _paths(k: int, seed: int) -> np.ndarray:
    """Top-left corners per frame of target ``k``: a smooth walk, one jump for target 0."""
    t = np.arange(N)
    x = 20 + 30 * (1 - np.cos(np.pi * t / N)) + 20 * k
    y = 30 + 10 * np.sin(2 * np.pi * t / N + seed) + 25 * k
    if k == 0:
        x = np.where(t >= JUMP, np.where(x < 50, x + 50, x - 50), x)
    return np.round(np.c_[x, y])


def _polygon(x: float, y: float) -> list[float]:
    """A slightly turned quadrilateral whose axis-aligned box is the target's box."""
    return [x + 1, y, x + TW, y + 1, x + TW - 1, y + TH, x, y + TH - 1]


def _sequence(folder: Path, seed: int, objects: int) -> None:
    """A vot-toolkit / stt-bench VOT sequence folder: frames, polygons, ``sequence`` file."""
    rng = np.random.default_rng(seed)
    background = cv2.GaussianBlur(rng.integers(0, 256, (H, W, 3), dtype=np.uint8), (3, 3), 0)
    patches = [textured_patch(rng, TH, TW) for _ in range(objects)]
    paths = [_paths(k, seed) for k in range(objects)]
    (folder / "color").mkdir(parents=True)
    for i in range(N):
        frame = background.copy()
        for patch, path in zip(patches, paths, strict=True):
            x, y = (int(v) for v in path[i])
            frame[y:y + TH, x:x + TW] = patch
        cv2.imwrite(str(folder / "color" / f"{i + 1:08d}.jpg"), cv2.cvtColor(frame,
                                                                             cv2.COLOR_RGB2BGR))
    for k, path in enumerate(paths):
        lines = "".join(",".join(f"{v:g}" for v in _polygon(*p)) + "\n" for p in path)
        name = "groundtruth.txt" if objects == 1 else f"groundtruth_{k + 1}.txt"
        (folder / name).write_text(lines)
    (folder / "sequence").write_text(f"channels.color=color/%08d.jpg\nwidth={W}\nheight={H}\n"
                                     f"length={N}\nfps=30\n")


def _workspace(root: Path, stack: dict, protocol: str, sequences: dict[str, int]) -> Path:
    (root / "sequences").mkdir(parents=True)
    for k, (name, objects) in enumerate(sequences.items()):
        _sequence(root / "sequences" / name, 3 + k, objects)
    (root / "sequences" / "list.txt").write_text("".join(n + "\n" for n in sequences))
    (root / "stack.yaml").write_text(json.dumps({"title": "stt", "experiments": {
        "baseline": stack}}))  # JSON is YAML
    (root / "config.yaml").write_text("stack: stack.yaml\nregistry:\n- ./trackers.ini\n")
    (root / "trackers.ini").write_text(f"[stt_dsst]\nlabel = stt-bench dsst\n"
                                       f"protocol = {protocol}\ncommand = {SERVE}\n"
                                       "timeout = 120\n")
    return root


def _vot(*args: str, cwd: Path) -> str:
    proc = subprocess.run([str(VOT_CLI), *args], capture_output=True, text=True, timeout=400,
                          cwd=cwd)
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output[-3000:]
    return output


@needs_vot_adapter
def test_vot_evaluate_supervised_equals_our_run(tmp_path: Path) -> None:
    from stt_bench.api import run
    from stt_bench.datasets.vot import load_vot
    from stt_bench.results.store import ResultStore

    analyses = [{"type": "supervised_ar"}, {"type": "supervised_average_ar"},
                {"type": "supervised_eao_curve"},
                {"type": "supervised_eao_score", "low": EAO[0], "high": EAO[1]}]
    ws = _workspace(tmp_path / "ws", {"type": "supervised", "repetitions": 1,
                                      "skip_initialize": 5, "analyses": analyses},
                    "stt-trax", {"s1": 1, "s2": 1})
    output = _vot("evaluate", "--workspace", str(ws), "stt_dsst", cwd=ws)
    assert "Evaluation concluded successfuly" in output  # the toolkit's spelling
    _vot("analysis", "--workspace", str(ws), "--name", "ref", "--format", "json", "stt_dsst",
         cwd=ws)
    report = json.loads((ws / "analysis" / "ref.json").read_text())
    grids = report["results"]["baseline"]["results"]

    dataset = load_vot(ws / "sequences", name="gen")
    assert dataset["s1"].meta["regions"].shape == (N, 8)
    experiment = VotSupervised()
    summary = run("dsst", dataset, experiment=experiment, results=tmp_path / "ours",
                  progress=False)
    assert not summary.failed
    store = ResultStore(tmp_path / "ours")
    per_seq, trajs, gts = [], [], []
    for seq in dataset:
        theirs = vf.read_vot_trajectory(vf.vot_result_path(ws / "results", "stt_dsst",
                                                           "baseline", seq.name))
        ours = vf.read_vot_trajectory(store.run_path("gen", "dsst", seq.name,
                                                     "vot-supervised", 1))
        # The same failures and resets; boxes to a TraX rectangle's 4 decimals.
        assert theirs.codes.tolist() == ours.codes.tolist()
        np.testing.assert_allclose(theirs.boxes, ours.boxes, rtol=0, atol=2e-4)
        gt = vot_ground_truth(seq)
        per_seq.append(va.sequence_ar([ours], gt, bounds=(W, H)))
        trajs.append(ours)
        gts.append(gt)
    assert sum(r.failures for r in per_seq) >= 1  # the jump made a reset
    # The toolkit's analysis of its run equals ours of our run.
    for (acc, fails, _, length), mine in zip(grids[0], per_seq, strict=True):
        assert (acc, fails, length) == pytest.approx((mine.accuracy, mine.failures,
                                                      mine.length), abs=1e-6)
    overall = va.average_ar(per_seq)
    assert grids[1][0][0] == pytest.approx(overall.accuracy, abs=1e-6)
    assert grids[1][0][1] == pytest.approx(overall.failures, abs=1e-6)
    curve = va.eao_curve(trajs, gts, (W, H))
    np.testing.assert_allclose(grids[2][0][0], curve, rtol=0, atol=1e-6)
    assert grids[3][0][0] == pytest.approx(va.eao_score(curve, *EAO), abs=1e-6)


def test_vot_evaluate_multi_object_one_tracker_per_object(tmp_path: Path) -> None:
    from stt_bench.contract.tracker import build_params
    from stt_bench.execution.loop import as_box
    from stt_bench.registry import Registry

    ws = _workspace(tmp_path / "ws", {"type": "unsupervised", "repetitions": 1,
                                      "multiobject": True}, "trax", {"pair": 2, "single": 1})
    output = _vot("evaluate", "--workspace", str(ws), "stt_dsst", cwd=ws)
    assert "Evaluation concluded successfuly" in output
    spec = Registry().tracker_spec("dsst")
    for name, objects in (("pair", ("1", "2")), ("single", ("",))):
        folder = ws / "sequences" / name
        frames = [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB)
                  for p in sorted((folder / "color").iterdir())]
        for obj in objects:
            gt_file = folder / (f"groundtruth_{obj}.txt" if obj else "groundtruth.txt")
            stem = f"{name}_{obj}_001" if obj else f"{name}_001"
            traj = vf.read_vot_trajectory(ws / "results" / "stt_dsst" / "baseline" / name /
                                          f"{stem}.bin")
            # A tracker of its own over the same frames, from the polygon's box (dsst draws
            # no random numbers, so the seed each object gets does not matter).
            poly = np.loadtxt(gt_file, delimiter=",")
            xs, ys = poly[0, 0::2], poly[0, 1::2]
            tracker = spec.factory(build_params(spec, None), 0)
            tracker.init(frames[0], np.array([xs.min(), ys.min(), np.ptp(xs), np.ptp(ys)]))
            alone = np.array([as_box(tracker.update(f))[0] for f in frames[1:]])
            assert traj.codes[0] == vf.TrajectoryCodes.INITIALIZATION
            np.testing.assert_allclose(traj.boxes[1:], alone, rtol=0, atol=2e-4)


SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "vot-sample"


@needs_vot_adapter
@pytest.mark.skipif(not (SHARED / "bag").is_dir(), reason=f"no real VOT sequence at {SHARED}")
def test_real_polygon_sequence_scores_equal_the_toolkit(tmp_path: Path) -> None:
    """bag (VOT2015, polygons): vot evaluate of our served trackers and our own runs, all
    scored by vot analysis and by us (benchmarks/vot_real_crosscheck.py)."""
    from tests.conftest import REPO

    out = tmp_path / "real.json"
    proc = subprocess.run([sys.executable, str(REPO / "benchmarks" / "vot_real_crosscheck.py"),
                           "--root", str(SHARED), "--trackers", "dsst,mosse", "--vot",
                           str(VOT_CLI), "--json-out", str(out)], capture_output=True,
                          text=True, timeout=500, cwd=REPO)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    result = json.loads(out.read_text())
    assert max(result["largest"]["after"].values()) <= 1e-6  # float32 EAO: ~1e-7
    # The VOT report's numbers (evaluate_vot) too.
    assert max(v for r in result["report"].values() for v in r.values()) <= 1e-6
    assert result["largest"]["before"]["accuracy"] > 0.01  # what the box reading cost
    for tracker, runs in result["runs"].items():
        same = runs["after"]["bag"]
        assert same["frames_with_other_code"] == 0, tracker
        assert same["largest_box_difference"] <= 2e-4, tracker  # a TraX rectangle's digits
    assert result["runs"]["mosse"]["after"]["bag"]["failures"][0] >= 1  # resets exercised
