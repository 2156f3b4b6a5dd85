"""Deferred (background) fine-tuning of the MDNet trackers: off the frame path, landing on a
fixed frame, and the same boxes on every rerun whatever the machine's load."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest
import torch
from stt_mdnet.config import OursParams
from stt_mdnet.tracker import MDNetTracker

from tests.test_mdnet_tracking import _sequence


def _params(**changes: object) -> OursParams:
    base = OursParams(weights="random", maxiter_init=12, lr_init=1e-3, n_neg_init=800,
                      n_bbreg=100, n_replicates=4, maxiter_update=4, long_interval=4,
                      online_update="deferred", init_deferred_iters=4, update_delay=3)
    return dataclasses.replace(base, **changes)


def _fc_state(tracker: MDNetTracker) -> list[torch.Tensor]:
    net = tracker.net
    return [t.detach().clone() for t in (net.fc4[0].weight, net.fc5[1].weight,
                                         net.branch_weight)]


def _run(params: OursParams, frames: list[np.ndarray], gt: np.ndarray) -> np.ndarray:
    tracker = MDNetTracker(params, seed=3)
    tracker.init(frames[0], gt[0])
    out = [gt[0]] + [tracker.update(f)[0] for f in frames[1:]]
    tracker.close()
    return np.asarray(out)


def _landings(tracker: MDNetTracker, frames: list[np.ndarray]) -> list[int]:
    """weights_frame after each update on ``frames`` (init done), then close."""
    landed = []
    for image in frames:
        tracker.update(image)
        landed.append(tracker.weights_frame)
    tracker.close()
    return landed


def test_first_frame_rest_lands_on_its_frame() -> None:
    frames, gt = _sequence(n=8)
    tracker = MDNetTracker(_params(long_interval=100, success_thr=-1e9), seed=0)
    tracker.init(frames[0], gt[0])
    after_init = _fc_state(tracker)
    assert tracker.weights_frame == 0
    for k in (1, 2):  # frames before the landing score with the head init left
        tracker.update(frames[k])
        assert all(torch.equal(a, b) for a, b in zip(after_init, _fc_state(tracker), strict=True))
    tracker.update(frames[3])  # update_delay = 3: the background iterations land here
    assert tracker.weights_frame == 3
    assert not all(torch.equal(a, b) for a, b in zip(after_init, _fc_state(tracker), strict=True))
    assert tracker.background_cpu_s > 0
    tracker.close()


def test_reruns_give_the_same_boxes_under_load() -> None:
    """The landing frame, not the clock, decides the head: a busy CPU beside the tracker
    (so the background job is late) changes nothing."""
    frames, gt = _sequence(n=24)
    quiet = _run(_params(), frames, gt)
    stop = threading.Event()

    def burn() -> None:
        x = np.random.default_rng(0).random((300, 300))
        while not stop.is_set():
            x = x @ x.T / 300.0

    hogs = [threading.Thread(target=burn, daemon=True) for _ in range(2)]
    for h in hogs:
        h.start()
    try:
        busy = _run(_params(), frames, gt)
    finally:
        stop.set()
        for h in hogs:
            h.join()
    np.testing.assert_array_equal(quiet, busy)


def test_a_request_while_one_is_in_flight_waits_for_it() -> None:
    """Updates never overlap: a long-term one due while the first frame's rest is still
    training starts when that lands (and its own landing is update_delay after)."""
    frames, gt = _sequence(n=10)
    tracker = MDNetTracker(_params(long_interval=2, success_thr=-1e9), seed=0)
    tracker.init(frames[0], gt[0])
    landed = _landings(tracker, frames[1:10])
    # init's job lands at 3 and starts the long-term update asked for on frame 2 -> 6;
    # frame 4's and 6's requests start at 6 -> lands at 9
    assert landed == [0, 0, 3, 3, 3, 6, 6, 6, 9]


def test_reinit_and_close_discard_the_job_in_flight() -> None:
    frames, gt = _sequence(n=6)
    tracker = MDNetTracker(_params(), seed=0)
    tracker.init(frames[0], gt[0])
    tracker.update(frames[1])
    tracker.init(frames[2], gt[2])  # VOT's re-initialisation: the old job must not land
    assert tracker.weights_frame == 0 and tracker._job is not None
    tracker.close()
    assert tracker._job is None


def test_inline_default_is_unchanged() -> None:
    assert OursParams().online_update == "inline"
    assert OursParams().backbone_runtime == "torch"
    rt = OursParams(profile="realtime")
    assert (rt.online_update, rt.backbone_runtime) == ("deferred", "auto")
    assert (rt.maxiter_update, OursParams().maxiter_update) == (10, 15)
    assert (rt.long_update_delay, OursParams().long_update_delay) == (10, 0)
    assert (rt.fail_update_delay, rt.fail_update_iters, rt.fail_update_forward,
            rt.fail_cancels_init, rt.fail_cancels_long) == (1, 3, False, True, True)
    fast = OursParams()
    assert (fast.fail_update_delay, fast.fail_update_iters, fast.fail_update_forward,
            fast.fail_cancels_init, fast.fail_cancels_long) == (0, 0, True, False, False)


def test_a_lost_target_relearns_on_the_next_frame() -> None:
    """Every frame fails: each short-term update lands on the next frame, and the first
    frame's rest in flight is brought forward to make room."""
    frames, gt = _sequence(n=7)
    tracker = MDNetTracker(_params(success_thr=1e9, long_interval=100, fail_update_delay=1),
                           seed=0)
    tracker.init(frames[0], gt[0])  # its rest would land at 3
    assert _landings(tracker, frames[1:7]) == [0, 2, 3, 4, 5, 6]


def test_a_lost_target_need_not_hurry_the_job_in_flight() -> None:
    """fail_update_forward=False: the first frame's rest (due at 5) lands when it was due,
    not on the frame after the first failure; the short-term updates then land one frame
    after each is asked for."""
    frames, gt = _sequence(n=9)
    params = _params(init_deferred_scenes=True, init_update_delay=5, long_interval=100,
                     success_thr=1e9, fail_update_delay=1, fail_update_forward=False)
    tracker = MDNetTracker(params, seed=0)
    tracker.init(frames[0], gt[0])
    assert _landings(tracker, frames[1:9]) == [0, 0, 0, 0, 5, 6, 7, 8]
    hurried = MDNetTracker(dataclasses.replace(params, fail_update_forward=True), seed=0)
    hurried.init(frames[0], gt[0])
    assert _landings(hurried, frames[1:9]) == [0, 2, 3, 4, 5, 6, 7, 8]


def test_a_lost_target_gives_the_first_frames_rest_up() -> None:
    """fail_cancels_init: frame 1 fails while the first frame's job is in flight; that job is
    given up (its box regressor never lands) and the short-term update lands on frame 2,
    without waiting for it; close joins it and counts its CPU."""
    frames, gt = _sequence(n=6)
    params = _params(init_deferred_scenes=True, init_update_delay=5, long_interval=100,
                     success_thr=1e9, fail_update_delay=1, fail_update_forward=False,
                     fail_cancels_init=True)
    tracker = MDNetTracker(params, seed=0)
    tracker.init(frames[0], gt[0])
    inline_bbreg, first_job = tracker.bbreg, tracker._job
    landed = [_update_weights_frame(tracker, f) for f in frames[1:6]]
    assert landed == [0, 2, 3, 4, 5] and first_job.cancelled.is_set()
    assert tracker.bbreg is inline_bbreg
    tracker.close()
    assert not first_job.thread.is_alive() and tracker.background_cpu_s > 0
    again = _run(params, frames, gt)
    assert np.array_equal(again, _run(params, frames, gt))


def test_short_term_updates_run_fail_update_iters() -> None:
    frames, gt = _sequence(n=6)
    tracker = MDNetTracker(_params(success_thr=1e9, long_interval=100, fail_update_delay=1,
                                   fail_update_iters=2, maxiter_update=4), seed=0)
    tracker.init(frames[0], gt[0])
    train = tracker._train
    runs: list[tuple[str, int]] = []

    def spy(*args: object, **kw: object) -> None:
        runs.append((threading.current_thread().name, int(args[3])))  # type: ignore[call-overload]
        train(*args, **kw)  # type: ignore[arg-type]

    tracker._train = spy  # type: ignore[method-assign]
    _landings(tracker, frames[1:6])
    assert runs and {r for r in runs if r[0] == "mdnet-short"} == {("mdnet-short", 2)}


def test_a_long_term_refresh_lands_later_unless_the_target_is_lost() -> None:
    """long_update_delay: the long-term update lands 6 frames after it starts; once a frame
    fails, the one in flight lands where an update_delay job would have (frame 3 + 3)."""
    frames, gt = _sequence(n=8)
    params = _params(long_interval=2, success_thr=-1e9, long_update_delay=6)
    tracker = MDNetTracker(params, seed=0)
    tracker.init(frames[0], gt[0])  # its rest lands at 3, then frame 2's request starts
    landed = [_update_weights_frame(tracker, f) for f in frames[1:5]]
    assert landed == [0, 0, 3, 3] and tracker._job.land_at == 9
    tracker.params = dataclasses.replace(params, success_thr=1e9)  # from frame 5: lost
    landed += [_update_weights_frame(tracker, f) for f in frames[5:8]]
    tracker.close()
    assert landed == [0, 0, 3, 3, 3, 6, 6]


def _update_weights_frame(tracker: MDNetTracker, image: np.ndarray) -> int:
    tracker.update(image)
    return tracker.weights_frame


@pytest.mark.parametrize("change", [{"online_update": "later"}, {"update_delay": 0},
                                    {"fail_update_delay": -1}, {"long_update_delay": -1},
                                    {"fail_update_iters": -1},
                                    {"idle_backbone_threads": -1}, {"init_threads": -1},
                                    {"backbone_runtime": "tensorrt"}])
def test_bad_settings_say_what_is_allowed(change: dict[str, object]) -> None:
    with pytest.raises(ValueError, match=next(iter(change))):
        OursParams(**change)  # type: ignore[arg-type]


def test_a_longer_job_lands_proportionally_later() -> None:
    """The first frame's rest of 8 iterations against maxiter_update = 4: 2 x update_delay."""
    frames, gt = _sequence(n=8)
    tracker = MDNetTracker(_params(init_deferred_iters=8, long_interval=100, success_thr=-1e9),
                           seed=0)
    tracker.init(frames[0], gt[0])
    assert _landings(tracker, frames[1:8]) == [0, 0, 0, 0, 0, 6, 6]


def test_frame_threads_apply_to_the_call_only() -> None:
    """frame_threads=1 runs init/update on one thread and gives the caller's count back."""
    frames, gt = _sequence(n=3)
    before = torch.get_num_threads()
    seen: list[int] = []
    tracker = MDNetTracker(_params(frame_threads=1), seed=0)
    conv = tracker._conv

    def spy(x: torch.Tensor) -> torch.Tensor:
        seen.append(torch.get_num_threads())
        return conv(x)

    tracker._conv = spy  # type: ignore[method-assign]
    tracker.init(frames[0], gt[0])
    tracker.update(frames[1])
    tracker.close()
    assert seen and set(seen) == {1}
    assert torch.get_num_threads() == before


def test_init_threads_apply_to_the_first_frame_only() -> None:
    """init_threads=2 runs init on two threads (no job runs then), update on frame_threads,
    never more than the caller's count, and gives the caller's count back."""
    frames, gt = _sequence(n=3)
    before = torch.get_num_threads()
    for caller, want in ((2, [2, 1]), (1, [1, 1])):
        torch.set_num_threads(caller)
        try:
            tracker = MDNetTracker(_params(frame_threads=1, init_threads=2), seed=0)
            seen: list[int] = []
            conv = tracker._conv

            def spy(x: torch.Tensor, conv: object = conv, seen: list[int] = seen
                    ) -> torch.Tensor:
                if threading.current_thread() is threading.main_thread():
                    seen.append(torch.get_num_threads())
                return conv(x)  # type: ignore[operator]

            tracker._conv = spy  # type: ignore[method-assign]
            tracker.init(frames[0], gt[0])
            first = set(seen)
            seen.clear()
            tracker.update(frames[1])
            tracker.close()
            assert [first, set(seen)] == [{want[0]}, {want[1]}]
            assert torch.get_num_threads() == caller
        finally:
            torch.set_num_threads(before)


def test_a_free_core_speeds_the_backbone_and_changes_no_box() -> None:
    """idle_backbone_threads=2 (ONNX Runtime): a frame's backbone pass takes 2 threads
    while no background job trains and 1 while one does, and the boxes are bit for bit
    those of one thread throughout."""
    pytest.importorskip("onnxruntime", reason="the onnx extra")
    pytest.importorskip("onnx", reason="the onnx extra")
    frames, gt = _sequence(n=12)
    base = _params(backbone_runtime="onnxruntime", frame_threads=1)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        tracker = MDNetTracker(dataclasses.replace(base, idle_backbone_threads=2), seed=3)
        seen: list[tuple[int, bool]] = []
        conv = tracker._conv

        def spy(x: torch.Tensor) -> torch.Tensor:
            if threading.current_thread() is threading.main_thread():  # not a job's pass
                job = tracker._job
                seen.append((torch.get_num_threads(), job is not None and job.thread.is_alive()))
            return conv(x)

        tracker._conv = spy  # type: ignore[method-assign]
        tracker.init(frames[0], gt[0])
        spare = [gt[0]] + [tracker.update(f)[0] for f in frames[1:]]
        tracker.close()
        assert torch.get_num_threads() == 2
        alone = _run(base, frames, gt)
    finally:
        torch.set_num_threads(before)
    # a job never starts during a pass, so one alive then was alive when the count was set
    assert all(threads == 1 for threads, busy in seen if busy)
    assert {threads for threads, _ in seen} <= {1, 2} and (2, False) in seen
    np.testing.assert_array_equal(np.asarray(spare), alone)


def test_split_first_frame_leaves_the_other_passes_to_the_job() -> None:
    """init_deferred_scenes: init runs the backbone on the plain scene only; the job runs the
    6 jittered scenes and the replicate batch, and its box regressor lands with its head."""
    frames, gt = _sequence(n=6)
    tracker = MDNetTracker(_params(init_deferred_scenes=True, init_update_delay=4,
                                   long_interval=100, success_thr=-1e9), seed=0)
    conv = tracker._conv
    calls: list[str] = []

    def spy(x: torch.Tensor) -> torch.Tensor:
        calls.append(threading.current_thread().name)
        return conv(x)

    tracker._conv = spy  # type: ignore[method-assign]
    tracker.init(frames[0], gt[0])
    inline = [c for c in calls if not c.startswith("mdnet-")]
    assert len(inline) == 1
    first_bbreg = tracker.bbreg
    assert _landings(tracker, frames[1:6]) == [0, 0, 0, 4, 4]
    in_job = [c for c in calls if c == "mdnet-init"]
    assert len(in_job) == 7  # 6 jittered scenes + 1 batch of replicates
    assert tracker.bbreg is not first_bbreg and tracker.bbreg.weight is not None


def test_split_first_frame_reruns_give_the_same_boxes() -> None:
    frames, gt = _sequence(n=12)
    params = _params(init_deferred_scenes=True, init_update_delay=3)
    first = _run(params, frames, gt)
    assert np.array_equal(first, _run(params, frames, gt))
    assert not np.array_equal(first, _run(_params(), frames, gt))


def test_init_update_delay_must_not_be_negative() -> None:
    with pytest.raises(ValueError, match="init_update_delay"):
        OursParams(init_update_delay=-1)


def test_ridge_fc6_in_the_split_first_frame_is_used_and_repeatable() -> None:
    """init_fc6=ridge with the first frame split: the head that scores frame 1 starts from
    the ridge fit (other boxes than a random fc6 gives), and reruns give the same boxes."""
    frames, gt = _sequence(n=8)
    params = _params(init_deferred_scenes=True, init_update_delay=5, init_fc6="ridge",
                     maxiter_init=6, init_deferred_iters=4)
    ridge = _run(params, frames, gt)
    assert np.array_equal(ridge, _run(params, frames, gt))
    assert not np.array_equal(ridge, _run(dataclasses.replace(params, init_fc6="random"),
                                          frames, gt))


def test_a_lost_target_gives_a_long_term_refresh_up() -> None:
    """fail_cancels_long: frame 5 fails while the long-term refresh asked for at frame 3 is
    in flight (due at 9); that job is given up, not hurried, and the short-term updates land
    one frame after each failed frame asks for one."""
    frames, gt = _sequence(n=8)
    params = _params(long_interval=2, success_thr=-1e9, long_update_delay=6,
                     fail_update_delay=1, fail_update_forward=False, fail_cancels_long=True)
    tracker = MDNetTracker(params, seed=0)
    tracker.init(frames[0], gt[0])
    landed = [_update_weights_frame(tracker, f) for f in frames[1:5]]
    refresh = tracker._job
    assert landed == [0, 0, 3, 3] and refresh.kind == "long" and refresh.land_at == 9
    tracker.params = dataclasses.replace(params, success_thr=1e9)  # from frame 5: lost
    landed += [_update_weights_frame(tracker, f) for f in frames[5:8]]
    assert landed == [0, 0, 3, 3, 3, 6, 7] and refresh.cancelled.is_set()
    tracker.close()
    assert not refresh.thread.is_alive()
