"""The presets' generate-on-first-use cache, their content key, and `dataset generate`.

The files themselves (STT layout, checksum manifest) are written and read by
:mod:`stt_synth.store`; a folder that fails its manifest check is never used.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import uuid
from pathlib import Path

import numpy as np

from stt_bench.contract import DatasetError
from stt_synth.presets import Preset, SequencePlan, get_preset
from stt_synth.render import (
    ATTRIBUTE_NAMES,
    CHALLENGES,
    JPEG_QUALITY,
    render_sequence_detailed,
)
from stt_synth.stills import StillsConfig, stills_key, write_stills
from stt_synth.store import (
    MANIFEST,
    STAMP,
    FrameSink,
    SequenceJob,
    cache_root,
    ensure_generated,
    generate_into,
    source_digest,
    verify_manifest,
    write_dataset,
)

__all__ = [
    "GENERATOR_VERSION",
    "ensure_preset",
    "generate_preset",
    "preset_cache_dir",
    "preset_key",
    "write_preset",
]

# Bump whenever a change to the renderer or the presets changes any output byte. The key also
# hashes the generator's own code (store.source_digest), so an edit regenerates even if nobody
# bumps this.
GENERATOR_VERSION = "2"


def _plan_json(plan: SequencePlan) -> dict:
    return {"name": plan.name, "split": plan.split, "seed": plan.seed,
            "config": dataclasses.asdict(plan.config)}


def preset_key(preset: Preset) -> str:
    """A digest of everything that decides the bytes: generator version and source, scenes,
    seeds, codec and library versions."""
    import cv2

    blob = json.dumps({"generator": GENERATOR_VERSION, "source": source_digest(),
                       "jpeg_quality": JPEG_QUALITY,
                       "opencv": cv2.__version__, "numpy": np.__version__,
                       "name": preset.name, "sequences": [_plan_json(p) for p in preset.sequences]},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _preset_job(plan: SequencePlan) -> SequenceJob:
    def render(sink: FrameSink) -> tuple[np.ndarray, dict[str, np.ndarray], tuple[str, ...],
                                         dict]:
        r = render_sequence_detailed(plan.config, plan.seed, sink=sink)
        meta = _plan_json(plan) | {"subset": plan.config.subset, "tool": plan.config.tool,
                                   "render": r.meta, "generator": GENERATOR_VERSION}
        return r.ground_truth, r.frame_attributes, plan.config.challenges, meta

    return SequenceJob(plan.name, plan.config.subset, plan.split, plan.config.n_frames, render)


def write_preset(preset: Preset, out: Path, progress: bool = True) -> Path:
    """Render ``preset`` into the empty or absent folder ``out``; the manifest comes last."""
    info = {"name": preset.name, "description": preset.description,
            "generator": GENERATOR_VERSION, "key": preset_key(preset),
            "precision_threshold": preset.precision_threshold,
            "attribute_names": ATTRIBUTE_NAMES}
    return write_dataset(out, info, [_preset_job(p) for p in preset.sequences], CHALLENGES,
                         progress)


def _resolve(preset: str | Preset) -> Preset:
    if isinstance(preset, Preset):
        return preset
    try:
        return get_preset(preset)
    except ValueError as exc:
        raise DatasetError(f"{exc} (or stt-stills)") from None


def preset_cache_dir(preset: str | Preset) -> Path:
    """Where the cache keeps ``preset`` (the folder name carries the content key)."""
    p = _resolve(preset)
    return cache_root() / "synthetic" / f"{p.name}-{preset_key(p)}"


def ensure_preset(preset: str | Preset, progress: bool = True) -> Path:
    """The cached folder of ``preset`` (a name or a Preset), generated or regenerated as needed.

    A folder that fails its manifest check (missing, half-written, corrupt) is deleted and
    rendered again; it is never used.
    """
    p = _resolve(preset)
    return ensure_generated(lambda d: write_preset(p, d, progress), preset_cache_dir(p), p.name)


def generate_preset(name: str | Preset, out: Path, progress: bool = True) -> Path:
    """Write preset ``name`` (stt-synth, stt-synth-full, stt-stills) in STT layout to ``out``.

    ``out`` must be absent or empty; returns it. Copies the cache when that holds a valid
    copy, else renders. A folder already holding a valid copy of the same preset version is
    left as it is.
    """
    out = Path(out).expanduser()
    if name == "stt-stills":
        key, cached = stills_key(StillsConfig()), None

        def write(d: Path) -> Path:
            return write_stills(StillsConfig(), d, progress)
    else:
        p = _resolve(name)
        key, cached = preset_key(p), preset_cache_dir(p)

        def write(d: Path) -> Path:
            return write_preset(p, d, progress)
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out}: exists and is not a folder")
    if out.exists() and any(out.iterdir()):
        if (out / MANIFEST).is_file() and verify_manifest(out) is None:
            info = json.loads((out / "dataset.json").read_text())
            if info.get("key") == key:
                return out
        raise DatasetError(f"{out}: folder is not empty; give a new or empty folder")
    if out.exists():
        out.rmdir()
    if cached is not None and cached.is_dir() and verify_manifest(cached) is None:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.{uuid.uuid4().hex[:6]}.partial")
        shutil.copytree(cached, tmp, ignore=shutil.ignore_patterns(STAMP))
        os.rename(tmp, out)
        return out
    return generate_into(write, out)
