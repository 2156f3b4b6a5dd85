"""The built-in experiments, registered through the same ``stt_bench_experiments`` hook a
third-party package uses (entry point ``experiments`` in pyproject.toml)."""

from __future__ import annotations

from typing import Any

from stt_bench.contract.hookspecs import ExperimentSpec, hookimpl
from stt_bench.experiments.otb import OPE, SRE, TRE
from stt_bench.experiments.realtime import Realtime, RealtimeOptions
from stt_bench.experiments.vot import VotOptions, VotSupervised

__all__ = ["SPECS", "stt_bench_experiments"]


def _vot(options: Any) -> VotSupervised:
    return VotSupervised(options.skip, options.burnin, options.repetitions, options.eao_low,
                         options.eao_high)


SPECS: list[ExperimentSpec] = [
    ExperimentSpec("ope", lambda _: OPE(), description="OTB one-pass evaluation: frame 1, "
                   "ground-truth box, to the end"),
    ExperimentSpec("tre", lambda _: TRE(), description="OTB temporal robustness: 20 start "
                   "frames, each run to the end"),
    ExperimentSpec("sre", lambda _: SRE(), description="OTB spatial robustness: 12 perturbed "
                   "initial boxes"),
    ExperimentSpec("realtime", lambda o: Realtime(o.fps, o.preload_mb), options=RealtimeOptions,
                   description="a camera at fps that the tracker must keep up with: missed "
                   "frames report the last finished box"),
    ExperimentSpec("vot-supervised", _vot, options=VotOptions,
                   description="VOT's reset-based protocol: accuracy, robustness, EAO"),
]


@hookimpl
def stt_bench_experiments() -> list[ExperimentSpec]:
    return list(SPECS)
