"""The ``got10k`` preset against got10k-toolkit itself, and properties of the vectorised core.

got10k's ExperimentOTB needs ``six`` (not always installed); without it the test replicates
ExperimentOTB._calc_curves (21 linspace IoU bins with >, 51 centre-error bins with <=, mean over
frames, then over sequences) on top of got10k's own ``rect_iou`` / ``center_error``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.evaluation import evaluate, sequence_curves

metrics = pytest.importorskip("got10k.utils.metrics")


def _got10k_curves(boxes: np.ndarray, anno: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """got10k ExperimentOTB.report for one sequence: boxes[0] = anno[0], then the curves."""
    boxes = boxes.copy()
    boxes[0] = anno[0]
    try:
        from got10k.experiments.otb import ExperimentOTB

        exp = ExperimentOTB.__new__(ExperimentOTB)  # no dataset download: only the maths
        exp.nbins_iou, exp.nbins_ce = 21, 51
        ious, ces = exp._calc_metrics(boxes, anno)
        return exp._calc_curves(ious, ces)
    except ImportError:  # six missing: same loop, got10k's own metric functions
        ious = metrics.rect_iou(boxes, anno)[:, None]
        ces = metrics.center_error(boxes, anno)[:, None]
        succ = np.mean(np.greater(ious, np.linspace(0, 1, 21)[None, :]), axis=0)
        prec = np.mean(np.less_equal(ces, np.arange(0, 51)[None, :]), axis=0)
        return succ, prec


def _random_sequences(rng: np.random.Generator, count: int) -> tuple[list[Sequence], dict]:
    seqs, boxes = [], {}
    for s in range(count):
        n = int(rng.integers(2, 120))
        gt = np.column_stack([rng.uniform(-20, 300, (n, 2)), rng.uniform(1, 80, (n, 2))])
        gt = np.round(gt)
        gt[rng.random(n) < 0.05] = 0  # zero rows (got10k scores them as real boxes)
        pred = gt + rng.normal(0, 15, (n, 4))
        pred[rng.random(n) < 0.05, 2] = 0  # zero width
        pred[rng.random(n) < 0.05] = np.nan  # lost
        pred[rng.random(n) < 0.05, 3] *= -1  # negative height
        seqs.append(Sequence(f"s{s}", [], gt))
        boxes[f"s{s}"] = np.round(pred, 3)
    return seqs, boxes


def test_got10k_preset_equals_got10k_toolkit() -> None:
    rng = np.random.default_rng(7)
    seqs, boxes = _random_sequences(rng, 25)
    ds = Dataset("otb", seqs)
    with np.errstate(invalid="ignore"):
        r = evaluate(ds, {"t": boxes}, preset="got10k")
        theirs = [_got10k_curves(boxes[s.name], s.ground_truth) for s in seqs]
    t = r.trackers["t"]
    succ = np.array([c[0] for c in theirs])
    prec = np.array([c[1] for c in theirs])
    np.testing.assert_allclose(t.success, succ, rtol=0, atol=1e-9)
    np.testing.assert_allclose(t.precision[:, :51], prec, rtol=0, atol=1e-9)
    # dataset level: got10k averages the sequences' curves, AUC = mean, precision = P[20]
    np.testing.assert_allclose(t.overall.success_curve, succ.mean(axis=0), atol=1e-9)
    assert abs(t.overall.success_auc - succ.mean(axis=0).mean()) < 1e-9
    assert abs(t.overall.precision - prec.mean(axis=0)[20]) < 1e-9


def test_got10k_preset_differs_from_otb_only_by_the_rules() -> None:
    rng = np.random.default_rng(11)
    seqs, boxes = _random_sequences(rng, 10)
    # on clean input (valid GT, valid boxes) all presets agree
    clean = {s.name: np.abs(np.nan_to_num(boxes[s.name], nan=5.0)) + 1 for s in seqs}
    clean_seqs = [Sequence(s.name, [], np.abs(s.ground_truth) + 1) for s in seqs]
    ds = Dataset("otb", clean_seqs)
    aucs = {p: evaluate(ds, {"t": clean}, preset=p).trackers["t"].overall.success_auc
            for p in ("otb", "got10k", "pytracking")}
    assert max(aucs.values()) - min(aucs.values()) < 1e-12


box_rows = arrays(np.float64, st.tuples(st.integers(2, 40), st.just(4)),
                  elements=st.floats(-50, 400, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(gt=box_rows, noise=st.floats(0, 60), seed=st.integers(0, 2**16))
def test_got10k_agreement_property(gt: np.ndarray, noise: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    gt = gt.copy()
    gt[:, 2:] = np.abs(gt[:, 2:]) + 1
    pred = gt + rng.normal(0, noise + 1e-9, gt.shape)
    with np.errstate(invalid="ignore"):
        ours = sequence_curves(pred, gt, "got10k")
        succ, prec = _got10k_curves(pred, gt)
    np.testing.assert_allclose(ours["success_curve"], succ, atol=1e-9)
    np.testing.assert_allclose(ours["precision_curve"][:51], prec, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**16), count=st.integers(1, 6),
       preset=st.sampled_from(["otb", "got10k", "pysot"]))
def test_vectorised_dataset_pass_equals_one_sequence_at_a_time(seed: int, count: int,
                                                               preset: str) -> None:
    rng = np.random.default_rng(seed)
    seqs, boxes = _random_sequences(rng, count)
    ds = Dataset("d", seqs)
    with np.errstate(invalid="ignore"):
        t = evaluate(ds, {"t": boxes}, preset=preset).trackers["t"]
        for i, s in enumerate(seqs):
            c = sequence_curves(boxes[s.name], s.ground_truth, preset)
            np.testing.assert_array_equal(t.success[i], c["success_curve"])
            np.testing.assert_array_equal(t.precision[i], c["precision_curve"])
            np.testing.assert_array_equal(t.norm_precision[i], c["norm_precision_curve"])
    assert np.all(np.diff(t.success, axis=1) <= 0) and np.all(np.diff(t.precision, axis=1) >= 0)
    assert np.all((t.success >= 0) & (t.success <= 1))
    assert t.overall.success_auc <= 20 / 21 + 1e-12
