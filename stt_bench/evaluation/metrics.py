"""Per-frame errors and per-sequence curves: pure numpy, no I/O.

All frames of every sequence are processed in one vectorised pass per tracker: the curves are
histograms of ``searchsorted`` bins per sequence (``np.bincount``), never a Python loop over
frames or thresholds."""

from __future__ import annotations

import numpy as np

from stt_bench.boxes import centers
from stt_bench.boxes import iou as box_iou
from stt_bench.evaluation.presets import NORM_THRESHOLDS, Preset, precision_thresholds, preset_named

#: OP50 / OP75: the fraction of frames whose IoU exceeds these (counted at the thresholds
#: themselves, not read off a preset's success curve, whose thresholds may be others).
OP_THRESHOLDS = np.array([0.5, 0.75])


def _forward_fill(boxes: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Replace each row where ``keep`` is False by the last kept row before it.

    ``keep[0]`` must be True for every segment start (frame 1 of each sequence), so a fill
    never crosses from one sequence into the next when sequences are concatenated.
    """
    if keep.all():
        return boxes
    src = np.where(keep, np.arange(keep.size), 0)
    np.maximum.accumulate(src, out=src)
    if not boxes.flags.f_contiguous:
        return boxes[src]
    out = np.empty_like(boxes)  # column-major, as evaluate passes them: column by column
    for j in range(boxes.shape[1]):
        out[:, j] = boxes[:, j][src]
    return out


def prepare_boxes(pred: np.ndarray, gt: np.ndarray, preset: str | Preset = "otb",
                  starts: np.ndarray | None = None, label: str = "result", *,
                  copy: bool = True) -> np.ndarray:
    """The predictions as the preset scores them: frame 1 forced, bad rows repaired.

    ``pred`` and ``gt`` are N x 4 (already the same length); ``starts`` marks the first row of
    each sequence when several are concatenated (default: row 0 only). ``copy=False``: a
    float64 ``pred`` may be changed in place (the caller's own buffer).
    """
    p = preset_named(preset)
    pred = np.array(pred, dtype=np.float64, copy=True if copy else None).reshape(-1, 4)
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 4)
    if starts is None:
        starts = np.zeros(1, dtype=np.intp)
    if p.reject:
        bad = np.isnan(pred).any(axis=1) | (pred[:, 2:] < 0).any(axis=1)
        bad[starts] = False  # frame 1 is replaced by the GT anyway
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise ValueError(f"{label}: row {row + 1} has a NaN or negative size "
                             f"({pred[row].tolist()}); the {p.name} preset rejects it")
    if p.force_first and not p.repair_before_force:
        pred[starts] = gt[starts]
    if p.repair == "otb":
        keep = ~(np.isnan(pred).any(axis=1) | (pred[:, 2] <= 0) | (pred[:, 3] <= 0))
        keep[starts] = True
        pred = _forward_fill(pred, keep)
    elif p.repair == "zero":
        keep = ~(pred[:, 2:] == 0).any(axis=1) | np.isnan(gt).any(axis=1)
        keep[starts] = True
        pred = _forward_fill(pred, keep)
    if p.force_first and p.repair_before_force:
        pred[starts] = gt[starts]
    return pred


def frame_errors(pred: np.ndarray, gt: np.ndarray, preset: str | Preset = "otb"
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame IoU, centre error (px) and normalized centre error of *prepared* boxes.

    Invalid ground-truth frames get IoU -1 (a miss for every success threshold) and the
    preset's invalid centre error (OTB: -1, a hit for every precision threshold).
    """
    p = preset_named(preset)
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 4)
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 4)
    iou = box_iou(pred, gt, p.iou_form)
    diff = centers(pred) - centers(gt)
    with np.errstate(invalid="ignore", divide="ignore"):
        cle = np.sqrt((diff ** 2).sum(axis=1))
        ncle = np.sqrt(((diff / gt[:, 2:]) ** 2).sum(axis=1))
    all4 = (gt > 0).all(axis=1)  # False for NaN rows (absent target)
    if p.iou_valid == "all4":
        iou = np.where(all4, iou, -1.0)
    if p.center_valid != "none":
        cvalid = all4 if p.center_valid == "all4" else (centers(gt) > 0).all(axis=1)
        cle = np.where(cvalid, cle, p.invalid_center)
        ncle = np.where(cvalid, ncle, -1.0)
    return iou, cle, ncle


def left_out(preset: str | Preset, gt: np.ndarray, absent: np.ndarray | None
             ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The frames the preset scores as misses, and those it drops from the frame total
    (None: none), from the benchmark's absent flags and the NaN ground-truth rows."""
    p = preset_named(preset)
    miss = None
    if p.absent == "miss" and absent is not None and np.any(absent):
        miss = np.asarray(absent, dtype=bool)
    drop = None
    if p.nan_gt == "drop":
        nan_rows = np.isnan(np.asarray(gt, dtype=np.float64)).any(axis=1)
        drop = nan_rows if nan_rows.any() else None
    return miss, drop


def as_misses(mask: np.ndarray | None, iou: np.ndarray, cle: np.ndarray, ncle: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The frames of ``mask`` made misses for every threshold (IoU -1, centre errors inf)."""
    if mask is None or not mask.any():
        return iou, cle, ncle
    return (np.where(mask, -1.0, iou), np.where(mask, np.inf, cle),
            np.where(mask, np.inf, ncle))


# ----------------------------------------------------------------------------- curves

class _Bins:
    """``np.searchsorted(thr, v, side="left")`` (how many thresholds lie below each value),
    equal to it and about twice as fast on LaSOT-size arrays: two lookups in small tables
    and one comparison instead of a binary search per value.

    ``f(v) = clip(floor((v - lo) * scale), -1, cells)`` is monotone in ``v`` (each step
    rounds monotonically), so a threshold whose cell ``f`` is below ``f(v)`` is below ``v``
    and one whose cell is above is above; ``cells`` is chosen so that no cell holds two
    thresholds, and the one a cell may hold is compared with ``v``. Values are never NaN
    here (the counts map NaN to an infinity first)."""

    def __init__(self, thr: np.ndarray) -> None:
        self.thr = thr
        self.tables: tuple[np.ndarray, np.ndarray] | None = None
        lo, hi = (float(thr[0]), float(thr[-1])) if thr.size else (0.0, 0.0)
        if not (np.isfinite(thr).all() and hi > lo and (np.diff(thr) > 0).all()):
            return  # unsorted, repeated, infinite or one value: numpy's binary search
        cells = 4 * thr.size
        while cells <= 1 << 16:
            self.lo, self.scale, self.cells = lo, cells / (hi - lo), cells
            at = self._cells(thr)
            if (np.diff(at) > 0).all():
                # index -1 (below lo) is the last entry of each table
                below = np.zeros(cells + 2, dtype=np.intp)
                below[:cells + 1] = np.searchsorted(at, np.arange(cells + 1), side="left")
                held = np.full(cells + 2, np.inf)
                held[at] = thr
                self.tables = below, held
                return
            cells *= 2

    def _cells(self, values: np.ndarray) -> np.ndarray:
        with np.errstate(over="ignore"):  # 1e308 * scale is inf: the top cell all the same
            y = (values - self.lo) * self.scale
        np.floor(y, out=y)
        np.clip(y, -1, self.cells, out=y)
        return y.astype(np.intp)

    def below(self, values: np.ndarray) -> np.ndarray:
        """#{thr < v} for each value."""
        if self.tables is None:
            return np.searchsorted(self.thr, values, side="left")
        below, held = self.tables
        c = self._cells(values)
        return below[c] + (held[c] < values)


_BINS: dict[bytes, _Bins] = {}


def _bins(thr: np.ndarray) -> _Bins:
    thr = np.asarray(thr, dtype=np.float64)
    key = thr.tobytes()
    found = _BINS.get(key)
    if found is None:
        found = _BINS[key] = _Bins(thr.copy())
    return found


def count_greater(values: np.ndarray, seg: np.ndarray, n_seg: int,
                   thr: np.ndarray) -> np.ndarray:
    """counts[s, j] = #{values > thr[j]} within segment s (NaN never counts)."""
    t = thr.size
    v = np.where(np.isnan(values), -np.inf, values)
    k = _bins(thr).below(v)  # number of thresholds strictly below v
    hist = np.bincount(seg * (t + 1) + k, minlength=n_seg * (t + 1)).reshape(n_seg, t + 1)
    return np.cumsum(hist[:, ::-1], axis=1)[:, ::-1][:, 1:]


def count_leq(values: np.ndarray, seg: np.ndarray, n_seg: int,
               thr: np.ndarray) -> np.ndarray:
    """counts[s, j] = #{values <= thr[j]} within segment s (NaN never counts)."""
    t = thr.size
    v = np.where(np.isnan(values), np.inf, values)
    k = _bins(thr).below(v)  # first threshold >= v
    hist = np.bincount(seg * (t + 1) + k, minlength=n_seg * (t + 1)).reshape(n_seg, t + 1)
    return np.cumsum(hist, axis=1)[:, :t]


def sequence_curves(pred: np.ndarray, gt: np.ndarray, preset: str | Preset = "otb",
                    precision_threshold: float = 20.0, absent: np.ndarray | None = None
                    ) -> dict[str, np.ndarray | float]:
    """Success, precision and normalized-precision curves of one sequence.

    ``pred`` must have as many rows as ``gt`` (use :func:`evaluate` for padding rules);
    ``absent`` flags the frames the benchmark marks target absent (see :class:`Preset`).
    Returns the three curves, their thresholds and the sequence's AUC and precision score.
    """
    p = preset_named(preset)
    gt = np.asarray(gt, dtype=np.float64).reshape(-1, 4)
    pred = np.asarray(pred, dtype=np.float64).reshape(-1, 4)
    if pred.shape != gt.shape:
        raise ValueError(f"expected {gt.shape[0]} boxes, got {pred.shape[0]}")
    prepared = prepare_boxes(pred, gt, p)
    iou, cle, ncle = frame_errors(prepared, gt, p)
    miss, drop = left_out(p, gt, absent)
    for mask in (miss, drop):
        iou, cle, ncle = as_misses(mask, iou, cle, ncle)
    seg = np.zeros(len(gt), dtype=np.intp)
    n = max(len(gt) - (int(drop.sum()) if drop is not None else 0), 1)
    pthr = precision_thresholds(precision_threshold)
    succ = count_greater(iou, seg, 1, p.success_thresholds)[0] / n
    prec = count_leq(cle, seg, 1, pthr)[0] / n
    norm = count_leq(ncle, seg, 1, NORM_THRESHOLDS)[0] / n
    return {
        "success_thresholds": p.success_thresholds.copy(), "success_curve": succ,
        "precision_thresholds": pthr, "precision_curve": prec,
        "norm_thresholds": NORM_THRESHOLDS.copy(), "norm_precision_curve": norm,
        "success_auc": float(succ.mean()),
        "precision": float(np.count_nonzero(cle <= precision_threshold) / n),
        "iou": iou, "center_error": cle,
    }
