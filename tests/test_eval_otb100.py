"""Optional acceptance: the published OTB-100 raw results reproduce the MATLAB toolkit's figures.

Needs data that is not part of the project; skipped unless both variables are set:

- ``STT_BENCH_OTB100_ROOT``: an (annotation-only is enough) OTB-100 folder
  (``<Seq>/groundtruth_rect*.txt``);
- ``STT_BENCH_OTB100_RESULTS``: a results folder holding MDNet's published OTB-100 results
  (e.g. pysot layout ``OTB100/MDNet/<seq>.txt``) and/or KCF's OTB .mat files
  (``<seq>_KCF.mat``).

Expected (MATLAB toolkit, OPE, 20 px): MDNet AUC 0.6776, P@20 0.9094; KCF AUC 0.4771.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest

ROOT = os.environ.get("STT_BENCH_OTB100_ROOT")
RESULTS = os.environ.get("STT_BENCH_OTB100_RESULTS")

pytestmark = pytest.mark.skipif(not (ROOT and RESULTS and Path(ROOT).is_dir()
                                     and Path(RESULTS).is_dir()),
                                reason="STT_BENCH_OTB100_ROOT / STT_BENCH_OTB100_RESULTS not set")

EXPECTED = {"MDNet": (0.6776, 0.9094), "KCF": (0.4771, None)}


def test_published_otb100_figures() -> None:
    import stt_bench
    from stt_bench.evaluation.scoring import evaluate_results

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = stt_bench.load_dataset("otb", ROOT)
        result = evaluate_results(ds, Path(RESULTS), precision_threshold=20)[0]
    checked = 0
    for name, (auc, prec) in EXPECTED.items():
        t = result.trackers.get(name)
        if t is None:
            continue
        assert t.overall.n_sequences == 100
        assert round(t.overall.success_auc, 4) == auc
        if prec is not None:
            assert round(t.overall.precision, 4) == prec
        checked += 1
    if not checked:
        pytest.skip(f"no MDNet or KCF results under {RESULTS}")
