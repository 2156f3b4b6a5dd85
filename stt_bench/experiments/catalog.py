"""The experiments by name."""

from __future__ import annotations

from typing import Any

from stt_bench.experiments.base import Experiment
from stt_bench.experiments.otb import OPE, SRE, TRE
from stt_bench.experiments.realtime import Realtime
from stt_bench.experiments.vot import VotSupervised

__all__ = ["EXPERIMENTS", "make_experiment"]


EXPERIMENTS: dict[str, type[Experiment]] = {
    "ope": OPE, "tre": TRE, "sre": SRE, "realtime": Realtime, "vot-supervised": VotSupervised,
}


def make_experiment(name: str, **options: Any) -> Experiment:
    """An experiment by name; ``options`` are its settings (``fps`` for realtime)."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose one of: "
                         f"{', '.join(EXPERIMENTS)}")
    cls = EXPERIMENTS[name]
    if cls is Realtime:
        return Realtime(**{k: v for k, v in options.items() if k == "fps" and v is not None})
    if cls is VotSupervised:
        keys = ("skip", "burnin", "repetitions", "eao_low", "eao_high")
        return VotSupervised(**{k: v for k, v in options.items() if k in keys and v is not None})
    return cls()
