"""The synthetic presets: which sequences each holds, with their tools, challenges and seeds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stt_synth.render import CHALLENGES, SceneConfig
from stt_synth.tools import JAWED

__all__ = ["FULL_TOOL_COUNTS", "PRESETS", "Preset", "SequencePlan", "get_preset"]


@dataclass(frozen=True)
class SequencePlan:
    """One sequence of a preset: its name, split, scene and seed."""

    name: str
    split: str
    config: SceneConfig
    seed: int


@dataclass(frozen=True)
class Preset:
    name: str
    description: str
    sequences: tuple[SequencePlan, ...]
    precision_threshold: float = 50.0

    @property
    def n_frames(self) -> int:
        return sum(s.config.n_frames for s in self.sequences)


LAP, ROB = "m2cai-tool-tracking", "robot-assisted-tracking"
_SHORT = {LAP: "lap", ROB: "rob"}


def _small() -> Preset:
    # Hand-picked so that each of the 8 challenges occurs in exactly 3 of the 8 sequences.
    rows: list[tuple[str, str, tuple[str, ...], str | None, int]] = [
        (LAP, "grasper", ("DEF", "OCC", "SV"), "instrument", 90),
        (LAP, "hook", ("IV", "BC", "IPR"), None, 84),
        (LAP, "scissors", ("MB", "OPR", "DEF"), None, 96),
        (LAP, "clipper", ("OCC", "SV", "IV"), "flap", 88),
        (ROB, "robot-grasper", ("BC", "DEF", "MB"), None, 100),
        (ROB, "electrocoagulator", ("OCC", "IPR", "OPR"), "smoke", 82),
        (ROB, "force-sensor", ("SV", "IV", "MB"), None, 92),
        (ROB, "electrotome", ("BC", "OCC", "IPR", "OPR"), "instrument", 86),
    ]
    seqs = []
    for k, (subset, tool, ch, occ, n) in enumerate(rows):
        cfg = SceneConfig(tool=tool, challenges=tuple(sorted(ch)), n_frames=n, subset=subset,
                          occluder=occ)
        seqs.append(SequencePlan(f"{_SHORT[subset]}-{tool}-{k + 1:02d}", "test", cfg, 1001 + k))
    return Preset("stt-synth", "8 synthetic test sequences (718 frames, 1920x1080) posing the "
                  "8 STT challenges; the default dataset", tuple(seqs))


# Our choice of tool types for stt-synth-full (the paper's Table 1 is not reproduced here):
# subset -> tool -> (train, test) sequence counts. 28 train + 17 test = 45 sequences.
FULL_TOOL_COUNTS: dict[str, dict[str, tuple[int, int]]] = {
    LAP: {"grasper": (4, 2), "bipolar": (2, 2), "hook": (3, 2), "clipper": (2, 1),
          "irrigator": (2, 1), "scissors": (3, 1)},
    ROB: {"robot-grasper": (4, 2), "electrocoagulator": (3, 2), "force-sensor": (2, 2),
          "electrotome": (3, 2)},
}
FULL_FRAMES = 22591


def _pick_challenges(rng: np.random.Generator, tool: str, used: dict[str, int]) -> tuple[str, ...]:
    """3 to 5 challenges, favouring the ones used least so far (DEF only for jawed tools)."""
    pool = [c for c in CHALLENGES if c != "DEF" or tool in JAWED]
    k = int(rng.integers(3, 6))
    weights = np.array([1.0 / (1.0 + used[c]) ** 2 for c in pool])
    chosen = rng.choice(pool, size=k, replace=False, p=weights / weights.sum())
    for c in chosen:
        used[str(c)] += 1
    return tuple(sorted(str(c) for c in chosen))


def _full() -> Preset:
    rng = np.random.default_rng(20190001)
    entries: list[tuple[str, str, str]] = []  # (split, subset, tool)
    for split_idx, split in enumerate(("train", "test")):
        for subset, tools in FULL_TOOL_COUNTS.items():
            for tool, counts in tools.items():
                entries += [(split, subset, tool)] * counts[split_idx]
    raw = rng.uniform(300, 700, len(entries))
    lengths = np.floor(raw / raw.sum() * FULL_FRAMES).astype(int)
    lengths[: FULL_FRAMES - int(lengths.sum())] += 1  # exact total
    used = dict.fromkeys(CHALLENGES, 0)
    seqs, counters = [], {}
    for k, ((split, subset, tool), n) in enumerate(zip(entries, lengths, strict=True)):
        counters[(split, tool)] = counters.get((split, tool), 0) + 1
        ch = _pick_challenges(rng, tool, used)
        cfg = SceneConfig(tool=tool, challenges=ch, n_frames=int(n), subset=subset)
        name = f"{split}-{_SHORT[subset]}-{tool}-{counters[(split, tool)]:02d}"
        # train seeds and test seeds come from disjoint ranges: different scenes and motions
        seed = (200000 if split == "train" else 300000) + k
        seqs.append(SequencePlan(name, split, cfg, seed))
    return Preset("stt-synth-full", "45 synthetic sequences mirroring STT's Table 1: 28 train + "
                  "17 test, 22,591 frames at 1920x1080, laparoscopic and robot-assisted subsets",
                  tuple(seqs))


PRESETS = ("stt-synth", "stt-synth-full")


def get_preset(name: str) -> Preset:
    """The preset called ``name`` (``stt-synth`` or ``stt-synth-full``)."""
    if name == "stt-synth":
        return _small()
    if name == "stt-synth-full":
        return _full()
    raise ValueError(f"unknown synthetic preset {name!r}; expected one of {', '.join(PRESETS)}")
