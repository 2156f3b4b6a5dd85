"""Weights: the shipped fp16 files, the seeded random-conv control, the official layout (9.1)."""

from __future__ import annotations

import json
from collections import OrderedDict
from pathlib import Path
from typing import Any

import torch

from stt_mdnet.network import SHARED_SHAPES, MDNet

__all__ = ["WEIGHTS_DIR", "WeightsError", "load_shared", "random_shared", "resolve_weights",
           "save_weights", "shared_for"]

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
FORMAT = "stt_mdnet/1"

_cache: dict[tuple[str, int], dict[str, torch.Tensor]] = {}  # (file stamp, seed)


class WeightsError(ValueError):
    """A weights file that is missing, of the wrong kind or with the wrong tensor shapes."""


def random_shared(seed: int = 0) -> dict[str, torch.Tensor]:
    """The random-conv control: conv1-3 Kaiming-normal (fan-in, ReLU gain), zero bias, and
    fc4-fc5 at PyTorch's default init, all drawn under ``seed``.

    PyTorch's default conv init shrinks activations layer by layer (conv3 features of std ~1),
    which leaves online fine-tuning at lr 1e-4 almost no gradient; Kaiming keeps the scale.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        net = MDNet(n_branches=1)
        for conv in (net.conv1[0], net.conv2[0], net.conv3[0]):
            torch.nn.init.kaiming_normal_(conv.weight, nonlinearity="relu")
            torch.nn.init.zeros_(conv.bias)
    return {k: v.detach().clone() for k, v in net.shared_state().items()}


def resolve_weights(name: str) -> Path | None:
    """A shipped name (``ours``, ``rtmdnet``, ...) or a path; None for ``random``.

    A shipped name whose JSON says ``"same_as": "random"`` resolves to the random control.
    """
    if name in ("random", "none", ""):
        return None
    path = Path(name).expanduser()
    if path.suffix in (".pt", ".pth") or path.exists() or "/" in name:
        if not path.is_file():
            raise WeightsError(f"{path}: weights file not found")
        return path
    meta_path = WEIGHTS_DIR / f"{name}.json"
    if meta_path.is_file():
        meta = json.loads(meta_path.read_text())
        target = meta.get("file")
        if target in (None, "random"):
            return None
        return WEIGHTS_DIR / target
    shipped = sorted(p.stem for p in WEIGHTS_DIR.glob("*.json"))
    raise WeightsError(f"unknown weights {name!r}: give a file path or one of "
                       f"{', '.join(shipped + ['random'])}")


def _torch_load(path: Path) -> Any:
    """torch.load, weights-only first; a full unpickle only as the fallback for old official
    checkpoints (trusted files), then latin1 for Python 2 pickles (spec 9.1)."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as first:  # noqa: BLE001 - any failure: try the fallbacks, then report
        for extra in ({}, {"encoding": "latin1"}):
            try:
                return torch.load(path, map_location="cpu", weights_only=False, **extra)
            except Exception:  # noqa: BLE001, S112
                continue
        reason = str(first).strip().splitlines()[0][:120]
        raise WeightsError(f"{path}: not a PyTorch weights file ({type(first).__name__}: "
                           f"{reason})") from None


def load_shared(path: str | Path) -> dict[str, torch.Tensor]:
    """conv1-fc5 tensors (float32) from our own file, the official ``{'shared_layers': ...}``
    layout, a bare state dict or ``layers.``-prefixed keys; shapes are checked."""
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: weights file not found")
    obj = _torch_load(path)
    if isinstance(obj, dict) and "shared_layers" in obj:
        state = obj["shared_layers"]
    elif isinstance(obj, dict) and "state_dict" in obj:
        state = obj["state_dict"]
    else:
        state = obj
    if not isinstance(state, dict):
        raise WeightsError(f"{path}: expected a dict with 'shared_layers' (RT-MDNet / py-MDNet "
                           f"layout) or a state dict, got {type(obj).__name__}")
    clean: dict[str, torch.Tensor] = OrderedDict()
    for key, value in state.items():
        k = str(key)
        for prefix in ("module.", "layers."):
            if k.startswith(prefix):
                k = k[len(prefix):]
        if torch.is_tensor(value):
            clean[k] = value
    missing = [k for k in SHARED_SHAPES if k not in clean]
    if missing:
        have = ", ".join(list(clean)[:6]) or "no tensors"
        raise WeightsError(f"{path}: not an RT-MDNet / py-MDNet checkpoint: missing "
                           f"{', '.join(missing)} (found {have})")
    out: dict[str, torch.Tensor] = {}
    for k, shape in SHARED_SHAPES.items():
        if tuple(clean[k].shape) != shape:
            raise WeightsError(f"{path}: tensor {k} has shape {tuple(clean[k].shape)}, "
                               f"expected {shape}")
        out[k] = clean[k].detach().float().clone()
    return out


def save_weights(path: str | Path, shared: dict[str, torch.Tensor],
                 meta: dict[str, Any] | None = None) -> None:
    """Write conv1-fc5 as fp16 in the official key layout plus our metadata."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    layers = OrderedDict((k, shared[k].detach().to(torch.float16).clone()) for k in SHARED_SHAPES)
    torch.save({"format": FORMAT, "shared_layers": layers, "meta": dict(meta or {})}, path)


def shared_for(name: str, init_seed: int = 0) -> dict[str, torch.Tensor]:
    """Cached conv1-fc5 tensors for a weights name / path (``random`` -> seeded control)."""
    path = resolve_weights(name)
    # a rewritten file (the trainer's checkpoints) must not be served from the cache
    st = path.stat() if path is not None else None
    stamp = f"{path}:{st.st_mtime_ns}:{st.st_size}" if st is not None else "random"
    key = (stamp, init_seed)
    if key not in _cache:
        _cache[key] = random_shared(init_seed) if path is None else load_shared(path)
    return _cache[key]
