"""Aggregation: every tracker's boxes on a dataset in, per-sequence curves and the averaged
scores (overall, per attribute, per subset) out."""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stt_bench.boxes import invalid
from stt_bench.datasets.base import Dataset
from stt_bench.evaluation.metrics import (
    OP_THRESHOLDS,
    as_misses,
    count_greater,
    count_leq,
    frame_errors,
    left_out,
    prepare_boxes,
)
from stt_bench.evaluation.presets import (
    DEFAULT_RESAMPLES,
    DEFAULT_SEED,
    NORM_SCORE_AT,
    NORM_THRESHOLDS,
    Preset,
    precision_thresholds,
    preset_named,
)
from stt_bench.evaluation.significance import Significance, bootstrap_difference

# ----------------------------------------------------------------------------- results

@dataclass
class Scores:
    """Curves and scores averaged over a set of sequences (each sequence weight 1)."""

    n_sequences: int
    sequences: tuple[str, ...]
    success_curve: np.ndarray
    precision_curve: np.ndarray
    norm_precision_curve: np.ndarray
    success_auc: float
    precision: float
    norm_precision: float
    op50: float
    op75: float


@dataclass
class TrackerEvaluation:
    """One tracker on one dataset: per-sequence curves (rows in ``sequences`` order)."""

    name: str
    sequences: list[str]
    success: np.ndarray  # S x 21
    precision: np.ndarray  # S x (D + 1)
    norm_precision: np.ndarray  # S x 51
    precision_at: np.ndarray  # S: P at the ranking threshold
    op_at: np.ndarray  # S x 2: OP50, OP75 of each sequence
    n_frames: np.ndarray  # S
    overall: Scores
    attributes: dict[str, Scores]
    subsets: dict[str, Scores]
    missing: list[str]
    failed: list[str]
    padded: dict[str, int]  # sequence -> rows added to a short result
    sequence_fps: dict[str, float]
    fps: float
    #: boxes the tracker returned with a NaN or w / h <= 0 (before the preset's repair)
    invalid_boxes: int = 0

    @property
    def complete(self) -> bool:
        """Whether every dataset sequence has a result (none missing, none failed)."""
        return not self.missing and not self.failed

    def sequence_auc(self) -> np.ndarray:
        """Each sequence's success AUC (the mean of its success curve)."""
        return self.success.mean(axis=1)

    def sequence_scores(self) -> dict[str, dict[str, float]]:
        """Sequence -> its AUC, precision and FPS, for the per-sequence tables."""
        auc = self.sequence_auc()
        return {s: {"success_auc": float(auc[i]), "precision": float(self.precision_at[i]),
                    "fps": float(self.sequence_fps.get(s, math.nan))}
                for i, s in enumerate(self.sequences)}



@dataclass
class EvaluationResult:
    """Everything the reports need; no file paths inside."""

    dataset: str
    preset: str
    preset_description: str
    precision_threshold: float
    n_dataset_sequences: int
    success_thresholds: np.ndarray
    precision_thresholds: np.ndarray
    norm_thresholds: np.ndarray
    trackers: dict[str, TrackerEvaluation]
    significance: dict[str, Significance | None]
    attribute_names: dict[str, str]
    attribute_sizes: dict[str, int]
    subset_sizes: dict[str, int]
    warnings: list[str] = field(default_factory=list)
    resamples: int = DEFAULT_RESAMPLES
    seed: int = DEFAULT_SEED
    experiment: str = "OPE"  # as in the titles: "Success plots of TRE"
    #: Experiment-specific columns: header -> tracker -> value in percent (real-time: the
    #: frames the tracker saw, its deadline misses).
    extra_columns: dict[str, dict[str, float]] = field(default_factory=dict)
    #: The same per sequence: tracker -> column -> sequence -> value (fractions).
    sequence_extras: dict[str, dict[str, dict[str, float]]] = field(default_factory=dict)

    def ranking(self, key: str = "success_auc", group: str | None = None,
                kind: str = "overall") -> list[str]:
        """Tracker names, best first, by an overall / attribute / subset score."""
        def score(name: str) -> float:
            t = self.trackers[name]
            s = t.overall if kind == "overall" else getattr(t, kind).get(group)
            v = getattr(s, key) if s is not None else math.nan
            return -math.inf if math.isnan(v) else v
        return sorted(self.trackers, key=lambda n: (-score(n), n))

    @property
    def best(self) -> str | None:
        """The top tracker by AUC among those with results (the significance reference)."""
        ranked = [n for n in self.ranking() if self.trackers[n].sequences]
        return ranked[0] if ranked else None


class PaddingWarning(UserWarning):
    """A result shorter than its ground truth was completed by the preset's rule."""


def padding_rule(preset: str | Preset, rows: int) -> str:
    """How ``preset`` completes a result ``rows`` short, in words."""
    p = preset_named(preset)
    if p.pad == "nan":
        how = ("NaN rows, which repair to the previous box" if p.repair == "otb"
               else "NaN rows (not repaired: they score as misses)")
    else:
        how = "zero-size rows (misses)"
    return f"padded the last {rows} frame(s) with {how} ({p.name} rule)"

def _aggregate(t_seqs: list[str], succ: np.ndarray, prec: np.ndarray, norm: np.ndarray,
               prec_at: np.ndarray, op_at: np.ndarray, rows: np.ndarray,
               drop_zero: bool = False) -> Scores:
    n = int(rows.size)
    if n == 0:
        nan = math.nan
        return Scores(0, (), np.full(succ.shape[1], nan), np.full(prec.shape[1], nan),
                      np.full(norm.shape[1], nan), nan, nan, nan, nan, nan)
    # the LaSOT / OTB toolkits' plotDrawSave.m averages only the sequences whose curve sums
    # above eps (aa = aa(sum(aa,2)>eps,:)), each plot on its own
    s_rows, p_rows, n_rows = (_nonzero(c, rows) if drop_zero else rows
                              for c in (succ, prec, norm))
    with warnings.catch_warnings():  # no sequence left: NaN, as MATLAB's mean of nothing
        warnings.simplefilter("ignore", RuntimeWarning)
        sc = succ[s_rows].mean(axis=0)
        pc = prec[p_rows].mean(axis=0)
        nc = norm[n_rows].mean(axis=0)
        return Scores(
            n_sequences=n, sequences=tuple(t_seqs[i] for i in rows), success_curve=sc,
            precision_curve=pc, norm_precision_curve=nc, success_auc=float(sc.mean()),
            precision=float(prec_at[p_rows].mean()),
            norm_precision=float(nc[int(round(NORM_SCORE_AT * 100))]),
            op50=float(op_at[s_rows, 0].mean()), op75=float(op_at[s_rows, 1].mean()),
        )


def _nonzero(curves: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The ``rows`` whose curve sums above MATLAB's eps."""
    return rows[curves[rows].sum(axis=1) > np.finfo(np.float64).eps]



def _as_runs(value: Any) -> list[tuple[int, np.ndarray]]:
    """``[(start, boxes), ...]`` from one N x 4 array (OPE: a single run from frame 1) or a
    list of (0-based start frame, boxes from that frame on) pairs (TRE, SRE)."""
    if isinstance(value, list | tuple) and value and isinstance(value[0], tuple):
        return [(int(s), np.asarray(b, dtype=np.float64).reshape(-1, 4)) for s, b in value]
    return [(0, np.asarray(value, dtype=np.float64).reshape(-1, 4))]


@dataclass
class _GroundTruthPass:
    """Segments' ground truth joined for one vectorised pass, column-major (``[:, k]`` of a
    row-major N x 4 array is a strided walk; numpy's per-column work is several times faster
    on contiguous columns), and what depends on it alone: which frames are misses or left
    out of the count (:func:`left_out`), each frame's segment and its place in it."""

    gt: np.ndarray  # N x 4, Fortran order
    seg_len: np.ndarray
    starts: np.ndarray  # the first row of each segment
    seg: np.ndarray  # each row's segment
    later: np.ndarray  # rows past a segment's first (frame 1 is the initial box)
    miss: np.ndarray | None
    drop: np.ndarray | None

    @classmethod
    def build(cls, index: DatasetIndex, keys: tuple[tuple[int, int], ...]) -> _GroundTruthPass:
        gts = [index.gts[i][start:] for i, start in keys]
        seg_len = np.array([len(g) for g in gts], dtype=np.intp)
        gt = np.empty((int(seg_len.sum()), 4), order="F")
        np.concatenate(gts, out=gt)
        starts = np.concatenate([[0], np.cumsum(seg_len)[:-1]]).astype(np.intp)
        seg = np.repeat(np.arange(len(keys)), seg_len)
        later = np.ones(len(gt), dtype=bool)
        later[starts] = False
        flags = [index.absent[i] if i < len(index.absent) else None for i, _ in keys]
        absent = None
        if any(f is not None for f in flags):
            absent = np.concatenate([np.zeros(len(g), dtype=bool) if f is None else f[start:]
                                     for f, g, (_, start) in zip(flags, gts, keys,
                                                                 strict=True)])
        miss, drop = left_out(index.preset, gt, absent)
        return cls(gt=gt, seg_len=seg_len, starts=starts, seg=seg, later=later, miss=miss,
                   drop=drop)


@dataclass
class DatasetIndex:
    """What every tracker's evaluation on one dataset shares: names, ground truth, groups and
    the preset's thresholds (built once per :func:`evaluate`)."""

    dataset: Dataset
    preset: Preset
    threshold: float  # the precision score's threshold (px)
    pthr: np.ndarray  # precision curve thresholds
    names: list[str]
    pos: dict[str, int]
    gts: list[np.ndarray]
    attr_codes: list[str]
    attr_rows: dict[str, list[int]]
    subset_rows: dict[str, list[int]]
    #: each sequence's benchmark-flagged absent frames (None: no flags)
    absent: list[np.ndarray | None] = field(default_factory=list)
    #: the ground truth side of a scoring pass, by its segments (every OPE tracker with the
    #: same sequences shares one: LaSOT's 700,000 rows are joined and judged once)
    _passes: dict[tuple[tuple[int, int], ...], _GroundTruthPass] = field(
        default_factory=dict, repr=False, compare=False)

    def ground_truth_pass(self, keys: tuple[tuple[int, int], ...]) -> _GroundTruthPass:
        """The ground truth of the segments ``keys`` ((sequence row, 0-based start) each),
        joined in that order, with what the preset derives from it alone."""
        found = self._passes.get(keys)
        if found is None:
            found = self._passes[keys] = _GroundTruthPass.build(self, keys)
        return found

    @classmethod
    def build(cls, dataset: Dataset, preset: str | Preset = "otb",
              precision_threshold: float | None = None) -> DatasetIndex:
        """The index of ``dataset`` for ``preset`` (ValueError for a negative threshold)."""
        p = preset_named(preset)
        thr = float(dataset.precision_threshold if precision_threshold is None
                    else precision_threshold)
        if not thr >= 0:
            raise ValueError(f"precision threshold must be >= 0 px, got {thr}")
        names = dataset.names()
        pos = {n: i for i, n in enumerate(names)}
        attr_codes = list(dataset.attribute_names) or sorted(
            {a for s in dataset for a in s.attributes})
        return cls(
            dataset=dataset, preset=p, threshold=thr, pthr=precision_thresholds(thr),
            names=names, pos=pos,
            gts=[np.asarray(s.ground_truth, dtype=np.float64).reshape(-1, 4) for s in dataset],
            attr_codes=attr_codes,
            attr_rows={a: [i for i, s in enumerate(dataset) if a in s.attributes]
                       for a in attr_codes},
            subset_rows={k: sorted(pos[n] for n in {dataset.resolve(m) for m in v} if n in pos)
                         for k, v in dataset.subsets.items()},
            absent=[None if s.absent is None else np.asarray(s.absent, dtype=bool)
                    for s in dataset],
        )


def evaluate(dataset: Dataset, boxes: Mapping[str, Mapping[str, np.ndarray]],
             preset: str | Preset = "otb", precision_threshold: float | None = None, *,
             fps: Mapping[str, Mapping[str, float]] | None = None,
             failed: Mapping[str, SequenceABC[str]] | None = None,
             resamples: int = DEFAULT_RESAMPLES, seed: int = DEFAULT_SEED,
             experiment: str = "OPE") -> EvaluationResult:
    """Evaluate trackers' boxes on ``dataset`` (``experiment`` names the protocol in titles).

    ``boxes[tracker][sequence]`` is an N x 4 ``[x, y, w, h]`` array (sequence names or
    aliases), or for TRE / SRE a list of ``(start, boxes)`` runs (0-based start frame, boxes
    from that frame on) whose counts are pooled per sequence, as the OTB toolkit does. A
    result shorter than the ground truth is padded per the preset (a warning names it); a
    longer one raises ValueError. Dataset sequences without boxes are listed as ``missing``
    (or ``failed`` when named in ``failed``) and the tracker is scored over the rest.
    ``fps[tracker][sequence]`` is the tracking FPS of each sequence (optional). The
    precision score is P at ``precision_threshold`` (default: the dataset's).
    """
    index = DatasetIndex.build(dataset, preset, precision_threshold)
    notes: list[str] = []
    trackers = {
        name: evaluate_tracker(index, name, per_seq, fps=(fps or {}).get(name),
                               failed=(failed or {}).get(name, ()), notes=notes)
        for name, per_seq in boxes.items()
    }
    return assemble(index, trackers, notes, resamples=resamples, seed=seed,
                    experiment=experiment)


def assemble(index: DatasetIndex, trackers: dict[str, TrackerEvaluation],
             notes: list[str] | None = None, *, resamples: int = DEFAULT_RESAMPLES,
             seed: int = DEFAULT_SEED, experiment: str = "OPE",
             significance_columns: dict[str, Significance | None] | None = None
             ) -> EvaluationResult:
    """The result of trackers evaluated one by one (:func:`evaluate_tracker`), with the
    significance columns, which compare each tracker against the best (computed here unless
    ``significance_columns`` brings them, e.g. from a cache)."""
    p = index.preset
    result = EvaluationResult(
        dataset=index.dataset.name, preset=p.name, preset_description=p.description,
        precision_threshold=index.threshold, n_dataset_sequences=len(index.names),
        success_thresholds=p.success_thresholds.copy(), precision_thresholds=index.pthr,
        norm_thresholds=NORM_THRESHOLDS.copy(), trackers=trackers, significance={},
        attribute_names={a: index.dataset.attribute_names.get(a, a) for a in index.attr_codes},
        attribute_sizes={a: len(r) for a, r in index.attr_rows.items()},
        subset_sizes={k: len(r) for k, r in index.subset_rows.items()},
        warnings=list(notes or []), resamples=resamples, seed=seed, experiment=experiment,
    )
    result.significance = (significance(result, resamples, seed)
                           if significance_columns is None else dict(significance_columns))
    return result


def evaluate_tracker(index: DatasetIndex, tname: str,
                     per_seq: Mapping[str, np.ndarray | list[tuple[int, np.ndarray]]], *,
                     fps: Mapping[str, float] | None = None, failed: SequenceABC[str] = (),
                     notes: list[str] | None = None) -> TrackerEvaluation:
    """One tracker's curves and scores (see :func:`evaluate` for ``per_seq``); a sequence
    that is not in the dataset is named in ``notes`` and ignored."""
    dataset, names = index.dataset, index.names
    chosen = _chosen_runs(index, tname, per_seq, notes)
    rows = sorted(chosen)
    t_failed = sorted({dataset.resolve(f) or f for f in failed} - {names[i] for i in rows})
    missing = [names[i] for i in range(len(names))
               if i not in chosen and names[i] not in t_failed]
    segments = _segments(index, tname, rows, chosen)
    curves = _sequence_curves(index, tname, segments, len(rows))
    t_seqs = [names[i] for i in rows]
    local = {g: i for i, g in enumerate(rows)}
    all_rows = np.arange(len(rows))

    def pick(group: list[int]) -> np.ndarray:
        return np.array([local[g] for g in group if g in local], dtype=np.intp)

    agg = (t_seqs, curves.success, curves.precision, curves.norm_precision,
           curves.precision_at, curves.op_at)
    drop = index.preset.zero_curves == "drop"
    seq_fps = {(dataset.resolve(s) or s): float(v) for s, v in (fps or {}).items()}
    fvals = np.array([seq_fps.get(s, math.nan) for s in t_seqs], dtype=np.float64)
    fvals = fvals[np.isfinite(fvals)]
    return TrackerEvaluation(
        name=tname, sequences=t_seqs, success=curves.success, precision=curves.precision,
        norm_precision=curves.norm_precision, precision_at=curves.precision_at,
        op_at=curves.op_at, n_frames=curves.lengths,
        overall=_aggregate(*agg, all_rows, drop),
        attributes={a: _aggregate(*agg, pick(r), drop) for a, r in index.attr_rows.items()},
        subsets={k: _aggregate(*agg, pick(r), drop) for k, r in index.subset_rows.items()},
        missing=missing, failed=t_failed, padded=segments.padded, sequence_fps=seq_fps,
        invalid_boxes=curves.invalid_boxes,
        fps=float(fvals.mean()) if fvals.size else math.nan,
    )


def _chosen_runs(index: DatasetIndex, tname: str,
                 per_seq: Mapping[str, np.ndarray | list[tuple[int, np.ndarray]]],
                 notes: list[str] | None) -> dict[int, list[tuple[int, np.ndarray]]]:
    """The runs of each dataset sequence the tracker has results for, by dataset row: names
    and aliases resolved, sequences the dataset does not hold named in ``notes``."""
    dataset, pos = index.dataset, index.pos
    chosen: dict[int, list[tuple[int, np.ndarray]]] = {}
    for sname, arr in per_seq.items():
        canonical = sname if sname in pos else dataset.resolve(sname)
        if canonical is None:
            if notes is not None:
                notes.append(f"{tname}: sequence {sname!r} is not in dataset "
                             f"{dataset.name!r}; ignored")
            continue
        chosen[pos[canonical]] = _as_runs(arr)
    return chosen


@dataclass
class _Segments:
    """One segment per run, each as long as the ground truth from its start on: TRE / SRE
    runs start later or from another box, and their counts are pooled per sequence."""

    preds: list[np.ndarray]  # the run's boxes, padded to its ground truth
    keys: list[tuple[int, int]]  # (sequence row, 0-based start): the ground truth's part
    owner: list[int]  # the row of the tracker's sequence each segment belongs to
    own_rows: list[int]  # rows the tracker gave (before padding)
    padded: dict[str, int]  # sequence -> rows added to its short results


def _segments(index: DatasetIndex, tname: str, rows: list[int],
              chosen: dict[int, list[tuple[int, np.ndarray]]]) -> _Segments:
    """Every run as a segment; a short run is padded by the preset's rule (and said, with a
    :class:`PaddingWarning`), a run longer than its ground truth is a ValueError."""
    p, names, gts = index.preset, index.names, index.gts
    out = _Segments([], [], [], [], {})
    for local_row, i in enumerate(rows):
        for start, pr in chosen[i]:
            n_gt = len(gts[i]) - start
            if not 0 <= start < len(gts[i]):
                raise ValueError(f"{tname}/{names[i]}: a run starts at frame {start + 1} "
                                 f"but the sequence has {len(gts[i])} frames")
            if len(pr) > n_gt:
                raise ValueError(f"{tname}/{names[i]}: {len(pr)} result rows but the ground "
                                 f"truth has {n_gt}; a result may not be longer")
            out.own_rows.append(len(pr))
            if len(pr) < n_gt:
                fill = np.nan if p.pad == "nan" else 0.0
                short = len(pr)
                pr = np.vstack([pr, np.full((n_gt - short, 4), fill)])
                out.padded[names[i]] = out.padded.get(names[i], 0) + n_gt - short
                # the short result is recorded in ``padded`` (the report names the
                # file); the warning has its own type so callers can tell it apart.
                # stacklevel 4: the caller of evaluate_tracker's caller, as before the split
                warnings.warn(f"{tname}/{names[i]}: result has {short} rows, ground "
                              f"truth {n_gt}; {padding_rule(p, n_gt - short)}",
                              PaddingWarning, stacklevel=4)
            out.preds.append(pr)
            out.keys.append((i, start))
            out.owner.append(local_row)
    return out


@dataclass
class _Curves:
    """Per-sequence curves of one tracker (rows: its sequences), counts pooled over runs."""

    success: np.ndarray
    precision: np.ndarray
    norm_precision: np.ndarray
    precision_at: np.ndarray
    op_at: np.ndarray
    lengths: np.ndarray  # frames per sequence, over all its runs
    invalid_boxes: int


def _own_invalid(pred: np.ndarray, gtp: _GroundTruthPass, own_rows: list[int]) -> int:
    """The tracker's own invalid boxes (NaN, w or h <= 0), before any repair; frame 1 is
    the initial box and padding rows are the evaluator's, so neither counts."""
    own = gtp.later
    if any(n != length for n, length in zip(own_rows, gtp.seg_len.tolist(), strict=True)):
        frame_no = np.arange(len(pred)) - np.repeat(gtp.starts, gtp.seg_len)
        own = own & (frame_no < np.repeat(np.asarray(own_rows), gtp.seg_len))
    return int((invalid(pred) & own).sum())


def _sequence_curves(index: DatasetIndex, tname: str, segments: _Segments,
                     s_count: int) -> _Curves:
    """All segments scored in one vectorised pass (boxes prepared by the preset), their
    counts pooled per sequence and divided by the pooled frame count, as OTB does."""
    p, thr, pthr = index.preset, index.threshold, index.pthr
    n_seg = len(segments.preds)
    if not n_seg:
        return _Curves(success=np.zeros((0, p.success_thresholds.size)),
                       precision=np.zeros((0, pthr.size)),
                       norm_precision=np.zeros((0, NORM_THRESHOLDS.size)),
                       precision_at=np.zeros(0), op_at=np.zeros((0, OP_THRESHOLDS.size)),
                       lengths=np.zeros(0, dtype=np.intp), invalid_boxes=0)
    gtp = index.ground_truth_pass(tuple(segments.keys))
    seg_len, seg, drop, gt = gtp.seg_len, gtp.seg, gtp.drop, gtp.gt
    # column-major like the ground truth: every per-column step reads contiguous memory
    pred = np.empty(gt.shape, order="F")
    np.concatenate(segments.preds, out=pred)
    invalid_boxes = _own_invalid(pred, gtp, segments.own_rows)
    prepared = prepare_boxes(pred, gt, p, starts=gtp.starts, label=tname, copy=False)
    iou, cle, ncle = frame_errors(prepared, gt, p)
    for mask in (gtp.miss, drop):
        iou, cle, ncle = as_misses(mask, iou, cle, ncle)
    owner = np.asarray(segments.owner, dtype=np.intp)
    # OPE has one segment per sequence (owner is 0..S-1): no pooling needed
    one_each = n_seg == s_count

    def pooled(counts: np.ndarray) -> np.ndarray:
        if one_each:
            return counts.astype(np.float64)
        out = np.zeros((s_count, *counts.shape[1:]))
        np.add.at(out, owner, counts)
        return out

    lengths = np.bincount(owner, weights=seg_len, minlength=s_count).astype(np.intp)
    scored = seg_len if drop is None else seg_len - np.bincount(seg, weights=drop,
                                                                minlength=n_seg)
    totals = np.bincount(owner, weights=scored, minlength=s_count)
    denom = np.maximum(totals, 1)[:, None].astype(np.float64)
    # the success curve's and OP's thresholds binned at once, the counts then picked (as
    # row-major arrays: the later means over sequences add in memory order)
    iou_thr = np.union1d(p.success_thresholds, OP_THRESHOLDS)
    above = count_greater(iou, seg, n_seg, iou_thr)

    def pick(thresholds: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(above[:, np.searchsorted(iou_thr, thresholds)])

    within = count_leq(cle, seg, n_seg, pthr)
    at = int(np.searchsorted(pthr, thr))
    hits = np.ascontiguousarray(within[:, at]) if at < pthr.size and pthr[at] == thr else \
        np.bincount(seg, weights=(cle <= thr), minlength=n_seg)
    return _Curves(
        success=pooled(pick(p.success_thresholds)) / denom,
        precision=pooled(within) / denom,
        norm_precision=pooled(count_leq(ncle, seg, n_seg, NORM_THRESHOLDS)) / denom,
        precision_at=pooled(hits) / denom[:, 0],
        op_at=pooled(pick(OP_THRESHOLDS)) / denom,
        lengths=lengths, invalid_boxes=invalid_boxes,
    )


def significance(result: EvaluationResult, resamples: int, seed: int
                 ) -> dict[str, Significance | None]:
    """Each tracker against the best (by AUC) over their common sequences; None for the
    best itself and for a tracker with no sequence in common."""
    best = result.best
    out: dict[str, Significance | None] = {}
    if best is None:
        return {n: None for n in result.trackers}
    ref = result.trackers[best]
    ref_pos = {s: i for i, s in enumerate(ref.sequences)}
    ref_auc = ref.sequence_auc()
    for name, t in result.trackers.items():
        if name == best:
            out[name] = None
            continue
        common = [(i, ref_pos[s]) for i, s in enumerate(t.sequences) if s in ref_pos]
        if not common:
            out[name] = None
            continue
        mine, theirs = (np.array(c, dtype=np.intp) for c in zip(*common, strict=True))
        diffs = np.stack([t.sequence_auc()[mine] - ref_auc[theirs],
                          t.precision_at[mine] - ref.precision_at[theirs]])
        mean, low, high = bootstrap_difference(diffs, resamples, seed)
        out[name] = Significance(
            reference=best, n_sequences=len(common),
            auc_diff=float(mean[0]), auc_low=float(low[0]), auc_high=float(high[0]),
            precision_diff=float(mean[1]), precision_low=float(low[1]),
            precision_high=float(high[1]),
        )
    return out
