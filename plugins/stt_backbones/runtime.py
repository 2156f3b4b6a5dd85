"""Inference runtimes for frozen backbones: torch itself, or ONNX Runtime on an exported graph.

A frozen conv net is a fixed graph of convolutions: ONNX Runtime's CPU kernels (its own NCHWc
convolutions, fused conv + activation + residual) run it faster than eager torch, while torch
keeps everything that learns online (benchmarks/bench_backbone_runtime.py gives the figures).

``frozen_runner(module, runtime)`` returns a callable mapping a float32 NCHW tensor (any batch,
any height / width) to the module's float32 NCHW output. The ONNX graph is exported once with
dynamic batch / height / width and cached on disk under ``$STT_BENCH_CACHE`` (default
``~/.cache/stt-bench``) as ``onnx/<name>-<key>.onnx``, the key hashing the weights, the
module's structure, the input spec and the torch version, so a changed backbone never reads a
stale graph. Sessions are shared per (file, thread count) within a process.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.util
import os
import tempfile
import threading
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

__all__ = ["INSTALL_HINT_ONNX", "RUNTIMES", "RuntimeUnavailable", "cache_dir", "export_onnx",
           "frozen_runner", "onnx_path", "runtime_available"]

RUNTIMES = ("torch", "onnxruntime", "auto")
INSTALL_HINT_ONNX = "pip install 'stt-bench[onnx]'"
#: opset 17: every op of a conv net, supported by onnxruntime >= 1.14
OPSET = 17
#: bump when the export itself changes (names, axes, opset): old files are then not reused
_FORMAT = "stt-onnx/1"

_sessions: dict[tuple[str, int], Any] = {}
_lock = threading.Lock()


class RuntimeUnavailable(RuntimeError):
    """The runtime asked for is not installed."""


def _import_ort() -> Any:
    """onnxruntime, or None when it cannot be imported (tests hide it via sys.modules)."""
    try:
        return importlib.import_module("onnxruntime")
    except ImportError:
        return None


def _have_onnx() -> bool:
    """Whether the ``onnx`` package is there: torch's exporter serialises through it."""
    try:
        return importlib.util.find_spec("onnx") is not None
    except ValueError:  # sys.modules["onnx"] is None: hidden
        return False


def _ort_usable() -> bool:
    return _import_ort() is not None and _have_onnx()


def runtime_available(runtime: str) -> bool:
    """Whether ``frozen_runner(..., runtime)`` can run here (``torch`` and ``auto`` always;
    ``onnxruntime`` needs both packages of the ``onnx`` extra)."""
    _check_name(runtime)
    return runtime != "onnxruntime" or _ort_usable()


def _check_name(runtime: str) -> None:
    if runtime not in RUNTIMES:
        raise ValueError(f"unknown backbone runtime {runtime!r}; expected one of "
                         f"{', '.join(RUNTIMES)}")


def cache_dir() -> Path:
    root = os.environ.get("STT_BENCH_CACHE") or Path.home() / ".cache" / "stt-bench"
    return Path(root).expanduser() / "onnx"


def _in_channels(module: nn.Module) -> int:
    for m in module.modules():
        if isinstance(m, nn.Conv2d):
            return int(m.in_channels)
    raise ValueError("frozen_runner needs a module whose first layer is a Conv2d (to know "
                     "its input channels)")


def _cache_key(module: nn.Module, channels: int) -> str:
    """sha256 of what the graph depends on: every tensor (non-persistent buffers included:
    FrozenMobileNetV2's normalisation is one), the structure (repr names strides, dilations,
    paddings), the input spec, the torch version and the export format."""
    h = hashlib.sha256()
    spec = f"{_FORMAT}|opset{OPSET}|float32 NCHW (N,{channels},H,W)|torch {torch.__version__}"
    h.update(spec.encode())
    h.update(repr(module).encode())
    tensors = list(module.named_parameters()) + list(module.named_buffers())
    for key, t in tensors:
        t = t.detach().to("cpu").contiguous()
        h.update(f"{key}:{t.dtype}:{tuple(t.shape)}".encode())
        h.update(t.numpy().tobytes() if t.dtype != torch.bfloat16
                 else t.float().numpy().tobytes())
    # module-level floats that forward uses (FrozenMobileNetV2.scale) are not tensors
    for m in module.modules():
        for attr in ("scale", "offset"):
            if isinstance(getattr(m, attr, None), int | float):
                h.update(f"{type(m).__name__}.{attr}={getattr(m, attr)!r}".encode())
    return h.hexdigest()[:16]


def onnx_path(module: nn.Module, name: str = "backbone") -> Path:
    """Where the ONNX graph of ``module`` is (or would be) cached."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in name)
    return cache_dir() / f"{safe}-{_cache_key(module, _in_channels(module))}.onnx"


@contextlib.contextmanager
def _eval_mode(module: nn.Module):
    """eval() for the export, the module's own mode restored after (it may be shared)."""
    modes = [(m, m.training) for m in module.modules()]
    module.eval()
    try:
        yield
    finally:
        for m, mode in modes:
            m.training = mode


def export_onnx(module: nn.Module, name: str = "backbone") -> Path:
    """The cached ONNX graph of ``module``, exported now if missing (written atomically, so
    a concurrent reader never sees half a file)."""
    path = onnx_path(module, name)
    if path.is_file():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    channels = _in_channels(module)
    # any size works for the trace (axes are dynamic); 64 keeps the export quick
    dummy = torch.zeros(1, channels, 64, 64)
    fd, tmp = tempfile.mkstemp(prefix=path.stem + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        with _eval_mode(module), torch.no_grad(), warnings.catch_warnings():
            # the TorchScript exporter (dynamo=False) warns it is legacy; the dynamo one
            # needs onnxscript, which the extra does not pull in
            warnings.simplefilter("ignore")
            torch.onnx.export(module, (dummy,), tmp, dynamo=False, input_names=["x"],
                              output_names=["y"], opset_version=OPSET,
                              dynamic_axes={"x": {0: "n", 2: "h", 3: "w"},
                                            "y": {0: "n", 2: "oh", 3: "ow"}},
                              do_constant_folding=True)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide the cache from other users
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    return path


def _session(path: Path, threads: int) -> Any:
    key = (str(path), threads)
    with _lock:
        sess = _sessions.get(key)
        if sess is None:
            ort = _import_ort()
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = threads
            opts.inter_op_num_threads = 1
            opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
            opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
            opts.use_deterministic_compute = True
            # no spinning workers between calls: the trackers' own numpy / torch work shares
            # the cores with them
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
            sess = ort.InferenceSession(str(path), sess_options=opts,
                                        providers=["CPUExecutionProvider"])
            # a session's first run sets up its thread pool and memory arena (~2x a call
            # measured); a tiny one here keeps that off the tracker's first frame
            channels = sess.get_inputs()[0].shape[1]
            sess.run(None, {"x": np.zeros((1, int(channels), 32, 32), dtype=np.float32)})
            _sessions[key] = sess
    return sess


def frozen_runner(module: nn.Module, runtime: str = "torch", *, channels_last: bool = False,
                  name: str = "backbone") -> Callable[[torch.Tensor], torch.Tensor]:
    """A callable running the frozen ``module`` on float32 NCHW tensors, under no_grad.

    ``torch``: the module itself (in channels_last memory format if asked, converted in place
    as ``nn.Module.to`` does, so pass a module kept for that format; the output is made
    NCHW-contiguous). ``channels_last`` does not matter to onnxruntime (one file for both).
    ``onnxruntime``: its ONNX export (cached on disk, see the module
    docstring) in an onnxruntime session with torch's current thread count; raises
    :class:`RuntimeUnavailable` when onnxruntime is not installed. ``auto``: onnxruntime when
    importable, else torch. The module must not change after this call (its weights key the
    cached graph).
    """
    _check_name(runtime)
    if runtime == "auto":
        runtime = "onnxruntime" if _ort_usable() else "torch"
    if runtime == "torch":
        return _torch_runner(module, channels_last)
    missing = [n for n, ok in (("onnxruntime", _import_ort() is not None),
                               ("onnx", _have_onnx())) if not ok]
    if missing:
        raise RuntimeUnavailable(f"backbone runtime 'onnxruntime' asked for, but "
                                 f"{' and '.join(missing)} not installed: "
                                 f"{INSTALL_HINT_ONNX} (or use runtime 'torch' / 'auto')")
    path = export_onnx(module, name)
    _session(path, torch.get_num_threads())  # created now: the first frame pays nothing

    def run(x: torch.Tensor) -> torch.Tensor:
        # torch's thread count may be set after construction (the runner does): follow it
        sess = _session(path, torch.get_num_threads())
        arr = np.ascontiguousarray(x.detach().to(torch.float32).numpy())
        return torch.from_numpy(sess.run(None, {"x": arr})[0])

    return run


def _torch_runner(module: nn.Module, channels_last: bool
                  ) -> Callable[[torch.Tensor], torch.Tensor]:
    if channels_last:
        module = module.to(memory_format=torch.channels_last)

    def run(x: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            if channels_last:
                x = x.contiguous(memory_format=torch.channels_last)
            return module(x).contiguous()

    return run
