"""Paired bootstrap over sequences: the interval of a difference between two trackers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stt_bench.evaluation.presets import DEFAULT_RESAMPLES, DEFAULT_SEED


@dataclass(frozen=True)
class Significance:
    """Paired bootstrap over sequences of (this tracker - reference), fractions."""

    reference: str
    n_sequences: int
    auc_diff: float
    auc_low: float
    auc_high: float
    precision_diff: float
    precision_low: float
    precision_high: float


_COUNTS_CACHE: dict[tuple[int, int, int], np.ndarray] = {}


def _resample_counts(n: int, resamples: int, seed: int) -> np.ndarray:
    """R x n matrix: how often each sequence is drawn in each resample (fixed seed)."""
    key = (n, resamples, seed)
    counts = _COUNTS_CACHE.get(key)
    if counts is None:
        idx = np.random.default_rng(seed).integers(0, n, size=(resamples, n))
        flat = (np.arange(resamples)[:, None] * n + idx).ravel()
        counts = np.bincount(flat, minlength=resamples * n).reshape(resamples, n)
        counts = counts.astype(np.float64)
        if len(_COUNTS_CACHE) > 8:
            _COUNTS_CACHE.clear()
        _COUNTS_CACHE[key] = counts
    return counts


def bootstrap_difference(diff: np.ndarray, resamples: int = DEFAULT_RESAMPLES,
                         seed: int = DEFAULT_SEED, level: float = 0.95
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean of paired per-sequence differences and its percentile bootstrap interval.

    Sequences are drawn with replacement ``resamples`` times (``np.random.default_rng(seed)``);
    each resample's mean is a row of draw counts times ``diff`` (one matrix product).
    ``diff`` may be 1-D (S) or 2-D (K x S: K paired metrics resampled with the same
    draws). Returns (mean, low, high), scalars or arrays of K.
    """
    d = np.asarray(diff, dtype=np.float64)
    n = d.shape[-1]
    if n == 0:
        raise ValueError("bootstrap needs at least one sequence")
    counts = _resample_counts(n, resamples, seed)
    alpha = (1.0 - level) / 2.0
    means = (d @ counts.T) / n  # (..., resamples)
    low, high = np.percentile(means, [100 * alpha, 100 * (1 - alpha)], axis=-1)
    return d.mean(axis=-1), low, high
