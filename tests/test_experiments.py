"""Experiments beyond OPE: TRE / SRE plans against the OTB MATLAB rules, pooled evaluation,
the real-time clock, and the runner / report on each experiment's layout."""

from __future__ import annotations

import io
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.datasets.otb100_table import OTB100
from stt_bench.evaluation import evaluate, sequence_curves
from stt_bench.evaluation.scoring import evaluate_experiment
from stt_bench.execution.runner import run_benchmark
from stt_bench.experiments.catalog import make_experiment
from stt_bench.experiments.otb import SRE, SRE_SHIFTS, TRE, sre_box, tre_starts
from stt_bench.experiments.realtime import Realtime, realtime_schedule
from stt_bench.registry import Registry
from stt_bench.reports import run_report
from stt_bench.results.parser import read_boxes, read_times
from stt_bench.results.runs import collect_runs, read_seen
from stt_bench.results.store import ResultStore
from tests.conftest import TOY_PLUGIN

# --- the OTB MATLAB rules, transcribed literally (1-based loops) as the anchor -------------


def _matlab_colon_literal(a: float, step: float, b: float) -> list[float]:
    n = math.floor((b - a) / step + 1e-10)
    return [a + k * step for k in range(n + 1)]


def _split_seq_tre_literal(n: int, omit: list[tuple[int, int]], gt: np.ndarray,
                           seg_num: int = 20, min_num: int = 20) -> list[int]:
    """splitSeqTRE.m line by line; returns 1-based start frames."""
    idx = list(range(1, n + 1))
    for a, b in omit:
        for j in range(a, b + 1):
            if 1 <= j <= n:
                idx[j - 1] = 0
    idx = [i for i in idx if i > 0]
    idx = [i for i in idx if not (np.any(gt[i - 1] <= 0) or np.isnan(gt[i - 1].sum()))]
    end_idx = None
    for i in range(len(idx), 0, -1):
        if n - idx[i - 1] + 1 >= min_num:
            end_idx = i
            break
    assert end_idx is not None
    picks = [math.floor(v) for v in _matlab_colon_literal(1, end_idx / (seg_num - 1), end_idx)]
    return [idx[p - 1] for p in [*picks, end_idx]]


def _sequence(n: int, omit: tuple[tuple[int, int], ...] = (), invalid: tuple[int, ...] = (),
              size: tuple[int, int] = (320, 240)) -> Sequence:
    gt = np.tile([10.0, 20.0, 30.0, 40.0], (n, 1))
    for i in invalid:
        gt[i] = [0, 0, 0, 0] if i % 2 else np.nan
    return Sequence("s", [], gt, init_omit=omit, image_size=size)


def test_tre_starts_follow_split_seq_tre_on_every_otb100_sequence() -> None:
    for entry in OTB100.values():
        n = entry.n_rows
        omit = tuple((a - entry.start + 1, b - entry.start + 1) for a, b in entry.init_omit)
        seq = _sequence(n, omit, invalid=(3, n // 2) if n > 40 else ())
        ours = [s + 1 for s in tre_starts(seq)]
        assert ours == _split_seq_tre_literal(n, list(omit), seq.ground_truth), entry.name
        assert len(ours) == 20 and n - ours[-1] + 1 >= 20
    tiger = OTB100["Tiger1"]
    seq = _sequence(tiger.n_rows, tuple(tiger.init_omit))
    assert tre_starts(seq)[0] == 5  # frames 1-5 are in Tiger1's initOmit: OPE starts at 6


def test_tre_on_a_short_sequence_is_the_ope_run() -> None:
    assert tre_starts(_sequence(12)) == [0]
    assert tre_starts(_sequence(12, invalid=(0,))) == [1]


def _shift_init_bb_literal(r: list[float], kind: str, img_h: int, img_w: int) -> list[float]:
    """shiftInitBB.m line by line (MATLAB round: halves away from zero)."""
    def mround(v: float) -> float:
        return math.copysign(math.floor(abs(v) + 0.5), v)
    r = list(r)
    center = [r[0] + r[2] / 2, r[1] + r[3] / 2]
    br_x, br_y = r[0] + r[2] - 1, r[1] + r[3] - 1
    if kind.startswith("scale_"):
        ratio = int(kind[6:]) / 10
        w, h = ratio * r[2], ratio * r[3]
        r = [mround(v) for v in (center[0] - w / 2, center[1] - h / 2, w, h)]
    elif kind == "left":
        r[0] -= math.ceil(0.1 * r[2])
    elif kind == "right":
        r[0] += math.ceil(0.1 * r[2])
    elif kind == "up":
        r[1] -= math.ceil(0.1 * r[3])
    elif kind == "down":
        r[1] += math.ceil(0.1 * r[3])
    else:
        if "Left" in kind:
            r[0] = mround(r[0] - 0.1 * r[2])
        else:
            br_x = mround(br_x + 0.1 * r[2])
        if kind.startswith("top"):
            r[1] = mround(r[1] - 0.1 * r[3])
        else:
            br_y = mround(br_y + 0.1 * r[3])
        r[2], r[3] = br_x - r[0] + 1, br_y - r[1] + 1
    r[0] = max(r[0], 1)
    r[1] = max(r[1], 1)
    if r[0] + r[2] - 1 > img_w:
        r[2] = img_w - r[0] + 1
    if r[1] + r[3] - 1 > img_h:
        r[3] = img_h - r[1] + 1
    return r


def test_sre_boxes_follow_shift_init_bb() -> None:
    assert sre_box(np.array([10, 20, 30, 40.0]), "left", 320, 240).tolist() == [7, 20, 30, 40]
    assert sre_box(np.array([10, 20, 30, 40.0]), "topLeft", 320, 240).tolist() == [7, 16, 33, 44]
    assert sre_box(np.array([10, 20, 30, 40.0]), "scale_8", 320, 240).tolist() == [13, 24, 24, 32]
    rng = np.random.default_rng(0)
    for _ in range(300):
        w_img, h_img = 320, 240
        box = [float(rng.integers(1, 300)), float(rng.integers(1, 220)),
               float(rng.integers(3, 120)), float(rng.integers(3, 120))]
        for kind in SRE_SHIFTS:
            ours = sre_box(np.array(box), kind, w_img, h_img).tolist()
            assert ours == _shift_init_bb_literal(box, kind, h_img, w_img), (box, kind)
    plan = SRE().plan(_sequence(30, invalid=(0,)))
    assert len(plan) == 12 and {p.start for p in plan} == {1}  # on the OPE segment
    assert [p.label for p in plan] == list(SRE_SHIFTS) and plan[0].index == 1


def test_pooled_evaluation_equals_counts_over_runs() -> None:
    rng = np.random.default_rng(1)
    gt = np.column_stack([rng.uniform(10, 50, 40), rng.uniform(10, 50, 40),
                          np.full(40, 20.0), np.full(40, 30.0)])
    ds = Dataset("d", [Sequence("a", [], gt), Sequence("b", [], gt[:30])])
    runs = {"a": [(0, gt + rng.normal(0, 4, gt.shape)), (10, gt[10:] + 3.0)],
            "b": [(5, gt[5:30] + rng.normal(0, 8, (25, 4)))]}
    res = evaluate(ds, {"t": runs}, experiment="TRE")
    assert res.experiment == "TRE"
    c1 = sequence_curves(runs["a"][0][1], gt)
    c2 = sequence_curves(runs["a"][1][1], gt[10:])
    pooled = (c1["success_curve"] * 40 + c2["success_curve"] * 30) / 70
    np.testing.assert_allclose(res.trackers["t"].success[0], pooled)
    assert res.trackers["t"].n_frames.tolist() == [70, 25]
    b = sequence_curves(runs["b"][0][1], gt[5:30])
    np.testing.assert_allclose(res.trackers["t"].success[1], b["success_curve"])
    # a single run from frame 1 is OPE, array or list alike
    one = evaluate(ds, {"t": {"a": runs["a"][0][1], "b": [(0, gt[:30] + 1.0)]}})
    ope = evaluate(ds, {"t": {"a": runs["a"][0][1], "b": gt[:30] + 1.0}})
    np.testing.assert_array_equal(one.trackers["t"].success, ope.trackers["t"].success)


def test_realtime_schedule_by_hand() -> None:
    # 10 FPS camera (0.1 s); init 0.05 s; frame 1 (arrives 0.1) takes 0.25 s, so frames 2
    # and 3 arrive while it is busy; it finishes at 0.35, when 3 is the newest: 2 is missed.
    # Frame 3 then takes 0.08 s and finishes at 0.43, after its deadline 0.4.
    times = np.array([0.05, 0.25, np.nan, 0.08, 0.05, 0.05])
    seen = np.array([1, 1, 0, 1, 1, 1], dtype=bool)
    source, late = realtime_schedule(times, seen, 10.0)
    # frames 1 and 2 (deadlines 0.2, 0.3) still show the init box, frame 3 shows frame 1's
    assert source.tolist() == [0, 0, 0, 1, 4, 5]
    assert late.tolist() == [False, True, False, True, False, False]
    # zero-time updates never show a later frame's box
    source, late = realtime_schedule(np.zeros(4), np.ones(4, dtype=bool), 10.0)
    assert source.tolist() == [0, 1, 2, 3] and not late.any()
    with pytest.raises(ValueError, match="fps"):
        make_experiment("realtime", fps=0)


# --- the runner and the report on each layout ---------------------------------------------


@pytest.fixture(scope="module")
def moving(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    """Two 40-frame sequences of a square moving right (files on disk, as a real dataset)."""
    root = tmp_path_factory.mktemp("moving")
    seqs = []
    for s in range(2):
        folder = root / f"m{s}"
        folder.mkdir()
        gt, frames = [], []
        for i in range(40):
            img = np.full((60, 80, 3), 30 + 40 * s, np.uint8)
            x, y = 5 + i, 10 + s * 5
            img[y:y + 12, x:x + 16] = 220
            path = folder / f"{i:04d}.png"
            cv2.imwrite(str(path), img)
            frames.append(path)
            gt.append([x + 1, y + 1, 16, 12])
        seqs.append(Sequence(f"m{s}", frames, np.asarray(gt, np.float64), image_size=(80, 60),
                             meta={"origin": 1}))
    return Dataset("moving", seqs, precision_threshold=20.0, root=root)


def _run(reg: Registry, ds: Dataset, results: Path, trackers: list[str], exp: object,
         **kw: object) -> object:
    return run_benchmark(reg, ds, trackers, results, progress=False, experiment=exp,
                         plugins=[str(TOY_PLUGIN)], **kw)


@pytest.mark.slow
def test_tre_runs_resume_and_report(toy_registry: Registry, moving: Dataset,
                                    tmp_path: Path) -> None:
    summary = _run(toy_registry, moving, tmp_path, ["toy-walk", "toy-static"], TRE())
    assert not summary.failed and len(summary.outcomes) == 2 * 2 * 20
    store = ResultStore(tmp_path)
    first = store.run_path("moving", "toy-walk", "m0", "tre", 1)
    assert first == tmp_path / "moving" / "toy-walk" / "tre" / "m0" / "m0_001.txt"
    starts = tre_starts(moving["m0"])
    last = read_boxes(store.run_path("moving", "toy-walk", "m0", "tre", 20))
    assert len(last) == 40 - starts[-1] and len(read_boxes(first)) == 40
    np.testing.assert_array_equal(last[0], moving["m0"].ground_truth[starts[-1]])
    assert (tmp_path / "moving" / "toy-walk" / "tre" / "run.json").is_file()
    # an interrupted run resumes: one lost run is redone, with the same boxes
    lost = store.run_path("moving", "toy-walk", "m1", "tre", 7)
    before = lost.read_bytes()
    lost.unlink()
    again = _run(toy_registry, moving, tmp_path, ["toy-walk", "toy-static"], TRE())
    assert [(o.sequence, o.run) for o in again.outcomes] == [("m1", 7)]
    assert lost.read_bytes() == before
    # evaluation pools the 20 runs; the static tracker drifts off the moving target
    result, _ = evaluate_experiment(moving, tmp_path, TRE())
    assert result.experiment == "TRE" and set(result.trackers) == {"toy-walk", "toy-static"}
    assert result.trackers["toy-static"].n_frames[0] == sum(40 - s for s in starts)
    out = tmp_path / "report"
    text = io.StringIO()
    rc = run_report(moving, tmp_path, experiment=TRE(), out=out, stream=text, log=io.StringIO())
    assert rc == 0 and "**TRE on moving (2 sequences)" in text.getvalue()
    assert (out / "tre" / "index.html").is_file() and (out / "tre" / "success.png").is_file()
    assert "TRE" in (out / "index.html").read_text()  # no OPE results: a page of links


def test_sre_runs_start_from_perturbed_boxes(toy_registry: Registry, moving: Dataset,
                                             tmp_path: Path) -> None:
    _run(toy_registry, moving, tmp_path, ["toy-static"], SRE())
    store = ResultStore(tmp_path)
    for plan in SRE().plan(moving["m0"]):
        boxes = read_boxes(store.run_path("moving", "toy-static", "m0", "sre", plan.index))
        np.testing.assert_array_equal(boxes[0], plan.init_box)  # what the tracker was given
        np.testing.assert_array_equal(boxes[-1], plan.init_box)  # a static tracker stays
    found = collect_runs(moving, tmp_path, SRE())
    assert len(found["toy-static"].runs["m0"]) == 12


def _assert_seen_follows_the_clock(times: np.ndarray, seen: np.ndarray, fps: float) -> None:
    """Realtime.execute's rule, on the stored seconds: frame k is processed iff the tracker is
    free before frame k + 1 arrives (free: when the last processed frame, started at its
    arrival or when the tracker was free, finished). A tie within the 7 decimals the file
    keeps may go either way."""
    period = 1.0 / fps
    assert seen[0] and np.isnan(times[~seen]).all() and np.isfinite(times[seen]).all()
    free = times[0]
    for k in range(1, len(seen)):
        due = (k + 1) * period
        if abs(free - due) > 1e-6:
            assert seen[k] == (free < due), (k, free, due)
        if seen[k]:
            free = max(free, k * period) + times[k]


def test_realtime_misses_frames_and_replays_exactly(toy_registry: Registry, moving: Dataset,
                                                    tmp_path: Path) -> None:
    # toy-sleep takes 10 ms per update: at 200 FPS (5 ms) it sees every other frame at most
    exp = Realtime(200.0)
    _run(toy_registry, moving, tmp_path, ["toy-sleep", "toy-walk"], exp,
         overrides={"toy-sleep": {"delay": 0.01}})
    store = ResultStore(tmp_path)
    seq = moving["m0"]

    def path(tracker: str, suffix: str = "") -> Path:
        return store.run_path("moving", tracker, "m0", "realtime-200fps", 1, suffix)

    # Which frames each tracker saw follows from its stored times, whatever the machine's
    # speed (how many it sees here is the benchmark's: benchmarks/bench_realtime.py)
    seen_share: dict[str, list[float]] = {"toy-sleep": [], "toy-walk": []}
    for tracker_name, share in seen_share.items():
        for s in moving.sequences:
            seen = read_seen(store.run_path("moving", tracker_name, s.name, exp.folder, 1,
                                            "_seen"), len(s))
            times = read_times(store.run_path("moving", tracker_name, s.name, exp.folder, 1,
                                              "_time"))
            _assert_seen_follows_the_clock(times, seen, exp.fps)
            share.append(float(seen.mean()))
            if tracker_name == "toy-sleep":
                # the override reached the tracker: a 10 ms sleep is never shorter, i.e. 2
                # frames, so after frame 0 it never sees two frames in a row
                assert (times[seen][1:] >= 0.01).all() and seen[1:].any()
                assert not (seen[1:-1] & seen[2:]).any(), seen.astype(int)
    stored = read_boxes(path("toy-walk"))
    # replaying with the stored flags and times gives the stored boxes, whatever the clock
    from stt_bench.execution.jobs import _seed_everything, job_seed

    seed = job_seed(0, "m0", "realtime-200fps", 1)
    _seed_everything(seed)
    tracker = toy_registry.make_tracker("toy-walk", seed=seed)
    replayed = exp.replay(tracker, seq, read_seen(path("toy-walk", "_seen"), len(seq)),
                          read_times(path("toy-walk", "_time")))
    np.testing.assert_allclose(replayed, stored, atol=5e-5)  # files keep 4 decimals
    result, _ = evaluate_experiment(moving, tmp_path, exp)
    assert result.experiment == "real-time at 200 FPS"
    seen_col = result.extra_columns["Frames seen (%)"]
    for tracker_name, share in seen_share.items():  # the mean over sequences of the files
        assert seen_col[tracker_name] == pytest.approx(100 * np.mean(share))
    assert seen_col["toy-sleep"] <= 100 * (1 + 20) / 40  # frame 0, then every other at most
    assert seen_col["toy-walk"] > seen_col["toy-sleep"]  # microseconds against 10 ms


def test_realtime_decodes_up_front_what_fits_and_streams_the_rest(
        toy_registry: Registry, moving: Dataset, monkeypatch: pytest.MonkeyPatch) -> None:
    """preload_mb: a sequence that fits is decoded before the first frame is timed (no
    prefetch thread), one that does not is streamed; a deterministic tracker's boxes are
    the same either way."""
    import stt_bench.experiments.realtime as realtime_module
    from stt_bench.experiments.base import RunPlan

    seq = moving["m0"]
    streamed: list[int] = []
    real = realtime_module.FramePrefetcher

    def spy(sequence: object, **kw: object) -> object:
        streamed.append(1)
        return real(sequence, **kw)

    monkeypatch.setattr(realtime_module, "FramePrefetcher", spy)
    boxes = {}
    for budget in (2048.0, 0.0):
        exp = Realtime(1e-3, preload_mb=budget)  # a slow camera: every frame is seen
        plan = RunPlan(1, 0, np.asarray(seq.ground_truth[0], dtype=np.float64))
        boxes[budget] = exp.execute(toy_registry.make_tracker("toy-walk"), seq, plan).boxes
        assert exp.options() == {"fps": 1e-3, "preload_mb": budget}
    assert streamed == [1]  # only the budget of 0 MiB streamed
    np.testing.assert_array_equal(boxes[2048.0], boxes[0.0])
    with pytest.raises(ValueError, match="preload_mb"):
        Realtime(30.0, preload_mb=-1)


def test_vot_supervised_fails_reinitialises_and_reports(toy_registry: Registry,
                                                        moving: Dataset, tmp_path: Path) -> None:
    from stt_bench.evaluation.vot_scoring import evaluate_vot
    from stt_bench.experiments.vot import VotSupervised
    from stt_bench.results.vot_files import read_vot_times, read_vot_trajectory

    exp = VotSupervised()
    _run(toy_registry, moving, tmp_path, ["toy-static"], exp)
    store = ResultStore(tmp_path)
    path = store.run_path("moving", "toy-static", "m0", "vot-supervised", 1)
    assert path == tmp_path / "moving/toy-static/vot-supervised/m0/m0_001.txt"
    traj = read_vot_trajectory(path)
    # a static box on a target moving 1 px per frame (16 px wide): overlap 0 on frame 16,
    # frames 17-20 skipped, initialised again on frame 21 (0-based), failing again on 37
    expected = [1] + [-1] * 15 + [2, 0, 0, 0, 0, 1] + [-1] * 15 + [2, 0, 0]
    assert traj.codes.tolist() == expected
    times = read_vot_times(store.run_path("moving", "toy-static", "m0", "vot-supervised", 1,
                                          "_time.value"))
    assert np.isnan(times[traj.codes == 0]).all() and np.isfinite(times[traj.codes == 1]).all()
    result = evaluate_vot(moving, tmp_path, exp)
    t = result.trackers["toy-static"]
    assert t.overall.failures == 2.0 and t.sequences == ["m0", "m1"]
    text = io.StringIO()
    rc = run_report(moving, tmp_path, experiment=exp, stream=text, out=tmp_path / "rep",
                    log=io.StringIO())
    assert rc == 0 and "| toy-static |" in text.getvalue()
    assert (tmp_path / "rep" / "vot-supervised" / "eao.png").is_file()
