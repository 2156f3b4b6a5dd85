"""One-pass evaluation (OPE): the OTB MATLAB toolkit's rules, and the other toolkits as presets.

Pure numpy, no I/O: boxes and ground truth in, curves and scores out. The rules are those of
``docs/evaluation.md`` (the OTB toolkit's ``calcSeqErrRobust.m`` / ``genPerfMat.m``); a preset
switches each rule to what got10k-toolkit, pysot-toolkit or pytracking do instead.

One module per job: :mod:`.presets` (each toolkit's rules and thresholds), :mod:`.metrics`
(per-frame errors, per-sequence curves), :mod:`.aggregation` (all trackers on a dataset:
overall, per attribute, per subset) and :mod:`.significance` (the paired bootstrap).
"""

from __future__ import annotations

from stt_bench.evaluation.aggregation import (
    DatasetIndex,
    EvaluationResult,
    PaddingWarning,
    Scores,
    TrackerEvaluation,
    assemble,
    evaluate,
    evaluate_tracker,
    padding_rule,
)
from stt_bench.evaluation.metrics import OP_THRESHOLDS, frame_errors, prepare_boxes, sequence_curves
from stt_bench.evaluation.presets import (
    DEFAULT_RESAMPLES,
    DEFAULT_SEED,
    NORM_SCORE_AT,
    NORM_THRESHOLDS,
    PRESETS,
    Preset,
    matlab_colon,
    precision_thresholds,
)
from stt_bench.evaluation.significance import Significance, bootstrap_difference

__all__ = [
    "DEFAULT_RESAMPLES",
    "DEFAULT_SEED",
    "NORM_SCORE_AT",
    "NORM_THRESHOLDS",
    "OP_THRESHOLDS",
    "PRESETS",
    "DatasetIndex",
    "EvaluationResult",
    "PaddingWarning",
    "Preset",
    "Scores",
    "Significance",
    "TrackerEvaluation",
    "assemble",
    "bootstrap_difference",
    "evaluate",
    "evaluate_tracker",
    "frame_errors",
    "matlab_colon",
    "padding_rule",
    "precision_thresholds",
    "prepare_boxes",
    "sequence_curves",
]
