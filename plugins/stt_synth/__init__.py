"""Procedural synthetic surgical sequences (stt-synth presets) and real-image stills.

The public names below are imported lazily, so that loading the plugin (at every start of the
command line) does not import OpenCV or scikit-image.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "generate_preset": "cache", "ensure_preset": "cache", "preset_key": "cache",
    "load_generated": "store", "verify_manifest": "store", "cache_root": "store",
    "get_preset": "presets", "PRESETS": "presets", "Preset": "presets",
    "SequencePlan": "presets",
    "SceneConfig": "render", "render_sequence": "render", "render_sequence_detailed": "render",
    "RenderedSequence": "render", "CHALLENGES": "render", "ATTRIBUTE_NAMES": "render",
    "StillsConfig": "stills", "render_still_sequence": "stills", "load_stills": "stills",
    "ensure_stills": "stills",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        module = importlib.import_module(f"{__name__}.{_EXPORTS[name]}")
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
