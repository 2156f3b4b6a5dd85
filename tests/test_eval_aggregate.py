"""Dataset aggregates, attributes, subsets, missing results, aliases and the paired bootstrap."""

from __future__ import annotations

import numpy as np
import pytest

from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.evaluation import bootstrap_difference, evaluate, sequence_curves


def _dataset() -> tuple[Dataset, dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)
    seqs, gts = [], {}
    attrs = [("IV", "SV"), ("SV",), ("OCC",), ("IV",), (), ("SV", "OCC")]
    for i, a in enumerate(attrs):
        n = 20 + 5 * i
        gt = np.column_stack([np.linspace(10, 100, n), np.full(n, 30.0), np.full(n, 40.0),
                              np.full(n, 30.0)])
        name = f"Seq{i}"
        seqs.append(Sequence(name, [], gt, attributes=a,
                             aliases=(f"seq_{i}",) if i == 2 else ()))
        gts[name] = gt + rng.normal(0, 2 + 3 * i, gt.shape)
    ds = Dataset("toy", seqs, attribute_names={"IV": "Illumination Variation",
                                               "SV": "Scale Variation", "OCC": "Occlusion",
                                               "LR": "Low Resolution"},
                 subsets={"first-half": ["Seq0", "Seq1", "seq_2"]})
    return ds, gts


def test_overall_is_the_mean_of_sequence_curves() -> None:
    ds, boxes = _dataset()
    r = evaluate(ds, {"t": boxes})
    t = r.trackers["t"]
    curves = [sequence_curves(boxes[s.name], s.ground_truth) for s in ds]
    succ = np.mean([c["success_curve"] for c in curves], axis=0)
    np.testing.assert_allclose(t.overall.success_curve, succ)
    assert t.overall.success_auc == pytest.approx(np.mean([c["success_auc"] for c in curves]))
    assert t.overall.precision == pytest.approx(np.mean([c["precision"] for c in curves]))
    assert t.overall.op50 == pytest.approx(succ[10]) and t.overall.op75 == pytest.approx(succ[15])
    assert t.overall.n_sequences == 6 and t.complete


def test_attributes_and_subsets_average_their_sequences() -> None:
    ds, boxes = _dataset()
    r = evaluate(ds, {"t": boxes})
    t = r.trackers["t"]
    assert r.attribute_sizes == {"IV": 2, "SV": 3, "OCC": 2, "LR": 0}
    auc = t.sequence_auc()
    assert t.attributes["SV"].success_auc == pytest.approx(auc[[0, 1, 5]].mean())
    assert t.attributes["SV"].sequences == ("Seq0", "Seq1", "Seq5")
    assert t.attributes["LR"].n_sequences == 0
    assert r.subset_sizes == {"first-half": 3}  # "seq_2" is an alias of Seq2
    assert t.subsets["first-half"].success_auc == pytest.approx(auc[:3].mean())


def test_missing_failed_and_aliases() -> None:
    ds, boxes = _dataset()
    partial = {k: v for k, v in boxes.items() if k not in ("Seq4", "Seq5", "Seq2")}
    partial["seq_2"] = boxes["Seq2"]  # found through the alias
    partial["Other"] = boxes["Seq0"]  # not in the dataset: ignored with a note
    r = evaluate(ds, {"t": partial}, failed={"t": ["Seq5"]})
    t = r.trackers["t"]
    assert t.missing == ["Seq4"] and t.failed == ["Seq5"]
    assert t.sequences == ["Seq0", "Seq1", "Seq2", "Seq3"]
    assert t.overall.n_sequences == 4 and not t.complete
    assert any("'Other' is not in dataset" in w for w in r.warnings)


def test_bootstrap_is_deterministic_and_brackets_the_mean() -> None:
    d = np.random.default_rng(1).normal(-0.02, 0.05, 40)
    m1, lo1, hi1 = bootstrap_difference(d)
    m2, lo2, hi2 = bootstrap_difference(d)
    assert (m1, lo1, hi1) == (m2, lo2, hi2)
    assert lo1 < m1 < hi1
    # the normal-theory interval is close to the bootstrap one for 40 draws
    se = d.std(ddof=1) / np.sqrt(d.size)
    assert lo1 == pytest.approx(m1 - 1.96 * se, abs=0.4 * se)
    assert hi1 == pytest.approx(m1 + 1.96 * se, abs=0.4 * se)
    m, lo, hi = bootstrap_difference(np.full(10, 0.03))
    assert m == pytest.approx(0.03) and lo == pytest.approx(0.03) and hi == pytest.approx(0.03)


def test_significance_against_the_best_tracker() -> None:
    ds, boxes = _dataset()
    worse = {k: v + 6.0 for k, v in boxes.items()}
    r = evaluate(ds, {"good": boxes, "worse": worse, "same": dict(boxes)})
    assert r.best in ("good", "same")
    assert r.significance[r.best] is None
    s = r.significance["worse"]
    assert s is not None and s.n_sequences == 6
    assert s.auc_high < 0 and s.auc_low <= s.auc_diff <= s.auc_high
    other = "same" if r.best == "good" else "good"
    same = r.significance[other]
    assert same.auc_diff == 0 and same.auc_low == 0 and same.auc_high == 0
    t = r.trackers
    assert s.auc_diff == pytest.approx(t["worse"].overall.success_auc
                                       - t[r.best].overall.success_auc)


def test_significance_pairs_only_common_sequences() -> None:
    ds, boxes = _dataset()
    fewer = {k: v for k, v in boxes.items() if k != "Seq0"}
    r = evaluate(ds, {"all": boxes, "fewer": {k: v + 3 for k, v in fewer.items()}})
    assert r.significance["fewer"].n_sequences == 5
    a = r.trackers["all"]
    f = r.trackers["fewer"]
    expected = f.sequence_auc().mean() - a.sequence_auc()[1:].mean()
    assert r.significance["fewer"].auc_diff == pytest.approx(expected)


def test_ranking_puts_empty_trackers_last() -> None:
    ds, boxes = _dataset()
    r = evaluate(ds, {"none": {}, "t": boxes})
    assert r.ranking() == ["t", "none"] and r.best == "t"
    assert r.trackers["none"].overall.n_sequences == 0
