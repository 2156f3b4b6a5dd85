"""Weights: the shipped fp16 files, the seeded random controls, the official layout (9.1).

A weights file holds what :meth:`MDNet.shared_shapes` names: conv1-fc5 on VGG-M (the official
``{'shared_layers': ...}`` layout), fc4-fc5 on a frozen backbone, whose own weights come from
their package. Our files record the backbone they were trained on (``backbone_id``), and a
file for another backbone is refused with a message naming both.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from pathlib import Path
from typing import Any

import torch

from stt_mdnet.network import SHARED_SHAPES, MDNet

__all__ = ["WEIGHTS_DIR", "WeightsError", "build_network", "load_shared", "random_shared",
           "resolve_weights", "save_weights", "shared_for"]

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
FORMAT = "stt_mdnet/2"

# (file stamp, backbone, seed, shapes): the head drawn at one width is not served at another
_cache: dict[tuple[str, str, int, str], dict[str, torch.Tensor]] = {}
_backbones: dict[tuple[int, int, float, bool], torch.nn.Module] = {}


class WeightsError(ValueError):
    """A weights file that is missing, of the wrong kind or with the wrong tensor shapes."""


def build_network(params: Any, n_branches: int = 1) -> MDNet:
    """An MDNet on ``params.backbone``; a frozen backbone is shared by the networks of the
    process that want it in the same memory format (read once, never trained; one per
    format, so a channels-last tracker never changes the weights another one runs on)."""
    if params.backbone == "vggm":
        return MDNet(n_branches)
    from stt_backbones import BackboneError, FrozenMobileNetV2

    channels_last = bool(params.channels_last)
    key = (params.backbone_blocks, params.backbone_stride, float(params.feat_scale),
           channels_last)
    if key not in _backbones:
        try:
            backbone = FrozenMobileNetV2(params.backbone_blocks, params.backbone_stride,
                                         params.feat_scale)
        except BackboneError as exc:
            raise WeightsError(str(exc)) from None
        if channels_last:
            backbone = backbone.to(memory_format=torch.channels_last)
        _backbones[key] = backbone
    return MDNet(n_branches, backbone=_backbones[key], width=params.fc_width)


def random_shared(seed: int = 0, net: MDNet | None = None) -> dict[str, torch.Tensor]:
    """The untrained control, all drawn under ``seed``: fc4-fc5 at PyTorch's default init,
    and on VGG-M also conv1-3 Kaiming-normal (fan-in, ReLU gain) with zero bias.

    PyTorch's default conv init shrinks activations layer by layer (conv3 features of std ~1),
    which leaves online fine-tuning at lr 1e-4 almost no gradient; Kaiming keeps the scale.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        if net is None or net.is_vggm:
            fresh = MDNet(n_branches=1)
            for conv in (fresh.conv1[0], fresh.conv2[0], fresh.conv3[0]):
                torch.nn.init.kaiming_normal_(conv.weight, nonlinearity="relu")
                torch.nn.init.zeros_(conv.bias)
        else:  # the frozen backbone draws nothing: fc4-fc5 get the constructor's draws
            fresh = MDNet(n_branches=1, backbone=net.backbone, width=net.width)
    return {k: v.detach().clone() for k, v in fresh.shared_state().items()}


def resolve_weights(name: str, backbone_id: str = "vggm") -> Path | None:
    """A shipped name (``ours``, ``rtmdnet``, ...) or a path; None for ``random``.

    A shipped name's JSON lists one file per backbone (``"files": {backbone_id: file}``);
    ``"random"`` there means the random control.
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
        files = meta.get("files", {})
        if backbone_id not in files:
            raise WeightsError(f"shipped weights {name!r} exist for backbone "
                               f"{', '.join(sorted(files)) or 'none'}, not {backbone_id}: "
                               f"use weights=random (untrained layers) or a file path")
        target = files[backbone_id]
        return None if target in (None, "random") else WEIGHTS_DIR / target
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


def load_shared(path: str | Path, shapes: dict[str, tuple[int, ...]] | None = None,
                backbone_id: str = "vggm") -> dict[str, torch.Tensor]:
    """The ``shapes`` tensors (default VGG-M conv1-fc5) as float32 from our own file, the
    official ``{'shared_layers': ...}`` layout, a bare state dict or ``layers.``-prefixed
    keys; shapes and the recorded backbone are checked."""
    shapes = dict(SHARED_SHAPES) if shapes is None else shapes
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: weights file not found")
    obj = _torch_load(path)
    recorded = obj.get("backbone", "vggm") if isinstance(obj, dict) and "format" in obj \
        else None
    if recorded is not None and recorded != backbone_id:
        raise WeightsError(f"{path}: trained on backbone {recorded}, but the tracker runs "
                           f"{backbone_id} (set the backbone* parameters to match)")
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
    missing = [k for k in shapes if k not in clean]
    if missing:
        have = ", ".join(list(clean)[:6]) or "no tensors"
        raise WeightsError(f"{path}: not an RT-MDNet / py-MDNet checkpoint: missing "
                           f"{', '.join(missing)} (found {have})")
    out: dict[str, torch.Tensor] = {}
    for k, shape in shapes.items():
        if tuple(clean[k].shape) != shape:
            raise WeightsError(f"{path}: tensor {k} has shape {tuple(clean[k].shape)}, "
                               f"expected {shape}")
        out[k] = clean[k].detach().float().clone()
    return out


def save_weights(path: str | Path, shared: dict[str, torch.Tensor],
                 meta: dict[str, Any] | None = None, backbone_id: str = "vggm") -> None:
    """Write the tensors as fp16 in the official key layout plus the backbone and metadata."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    layers = OrderedDict((k, v.detach().to(torch.float16).clone()) for k, v in shared.items())
    torch.save({"format": FORMAT, "backbone": backbone_id, "shared_layers": layers,
                "meta": dict(meta or {})}, path)


def shared_for(name: str, init_seed: int = 0, net: MDNet | None = None,
               backbone_id: str = "vggm") -> dict[str, torch.Tensor]:
    """Cached weights-file tensors of ``net`` (default VGG-M) for a weights name / path
    (``random`` -> the seeded control)."""
    path = resolve_weights(name, backbone_id)
    # a rewritten file (the trainer's checkpoints) must not be served from the cache
    st = path.stat() if path is not None else None
    stamp = f"{path}:{st.st_mtime_ns}:{st.st_size}" if st is not None else "random"
    shapes = net.shared_shapes() if net is not None else None
    key = (stamp, backbone_id, init_seed, str(shapes))
    if key not in _cache:
        _cache[key] = random_shared(init_seed, net) if path is None else \
            load_shared(path, shapes, backbone_id)
    return _cache[key]
