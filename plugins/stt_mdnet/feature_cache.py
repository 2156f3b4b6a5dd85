"""On-disk fp16 cache of frozen-backbone feature maps for offline training.

With the backbone frozen (``pre_ft_layers=fc``, or always on MobileNetV2), every training
iteration would run the same conv passes again; the trainer instead computes each
(frame, jitter scale) scene's feature map once and pools its RoIs from the stored map.

An entry is one ``.npz`` file (uncompressed) under ``<root>/mdnet-features/<digest[:2]>/``
holding the map (fp16, C x H x W), the scene geometry (origin, ratio, size), the frame size
and the full key text. The file name is the SHA-1 of the key, and the key names everything the
map depends on: the backbone id, a digest of the frozen weights, the feature settings, the
frame's identity (path, byte size and mtime, or a digest of its pixels when it has no file),
its box and the scale. Writes go to a temporary file that is renamed into place (atomic on
POSIX), so a reader sees a whole entry or none (no fsync: an entry a power cut truncates
fails the read checks like any other); an entry that cannot be read, is truncated,
fails zip's CRC check or holds another key is a miss: it is deleted and recomputed.

A small in-memory layer (``mem_mb``) keeps recently used maps so that hot frames skip the
disk read too.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zipfile
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["ENV_CACHE", "Entry", "FeatureCache", "cache_root", "frame_identity",
           "weights_digest"]

ENV_CACHE = "STT_BENCH_CACHE"
SUBDIR = "mdnet-features"
FORMAT = "stt_mdnet.features/1"


def cache_root() -> Path:
    """$STT_BENCH_CACHE, else ~/.cache/stt-bench (as the synthetic-data store)."""
    env = os.environ.get(ENV_CACHE)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "stt-bench"


def weights_digest(modules: list[torch.nn.Module]) -> str:
    """SHA-1 over the names, shapes and bytes of the modules' parameters and buffers."""
    h = hashlib.sha1()
    for m in modules:
        for name, t in list(m.state_dict().items()):
            a = t.detach().cpu()
            h.update(f"{name}:{tuple(a.shape)}:{a.dtype};".encode())
            if a.dtype == torch.bfloat16:
                a = a.float()
            h.update(a.numpy().tobytes())  # C order whatever the memory format
    return h.hexdigest()


def frame_identity(frames: Any, i: int) -> str | None:
    """A stable identity for frame ``i`` of a sequence's ``frames`` without decoding it:
    ``path|bytes|mtime_ns`` for an image file, the video's plus the frame index for a
    video; None when there is no file to name (the caller then digests the pixels)."""
    try:
        if isinstance(frames, (list, tuple)):
            path = Path(frames[i])
            index = ""
        elif hasattr(frames, "path") and hasattr(frames, "start"):
            path = Path(frames.path)
            index = f"#{int(frames.start) + int(i)}"
        else:
            return None
        st = path.stat()
    except (OSError, TypeError, ValueError, IndexError):
        return None
    return f"{path.resolve()}{index}|{st.st_size}|{st.st_mtime_ns}"


def pixels_identity(image: np.ndarray) -> str:
    a = np.ascontiguousarray(image)
    return f"pixels:{a.shape}:{a.dtype}:{hashlib.sha1(a.tobytes()).hexdigest()}"


class Entry:
    """One cached scene: its feature map (fp16, 1 x C x H x W) and geometry."""

    __slots__ = ("fmap", "origin", "ratio", "size", "img_wh")

    def __init__(self, fmap: torch.Tensor, origin: np.ndarray, ratio: np.ndarray,
                 size: tuple[int, int], img_wh: tuple[int, int]) -> None:
        self.fmap = fmap
        self.origin = np.asarray(origin, dtype=np.float64)
        self.ratio = np.asarray(ratio, dtype=np.float64)
        self.size = (int(size[0]), int(size[1]))
        self.img_wh = (int(img_wh[0]), int(img_wh[1]))

    @property
    def nbytes(self) -> int:
        return self.fmap.numel() * self.fmap.element_size()


class FeatureCache:
    """Get/put feature-map entries by key text; ``folder=None`` keeps nothing on disk."""

    def __init__(self, folder: Path | None, mem_mb: float = 1024.0) -> None:
        self.folder = Path(folder) if folder is not None else None
        self.mem_limit = int(mem_mb * 2**20)
        self.mem: OrderedDict[str, Entry] = OrderedDict()
        self.mem_bytes = 0
        self.hits = self.misses = self.bad = 0

    def path(self, key: str) -> Path:
        assert self.folder is not None
        digest = hashlib.sha1(key.encode()).hexdigest()
        return self.folder / digest[:2] / f"{digest}.npz"

    def get(self, key: str) -> Entry | None:
        entry = self.mem.get(key)
        if entry is not None:
            self.mem.move_to_end(key)
            self.hits += 1
            return entry
        if self.folder is not None:
            entry = self._read(key)
            if entry is not None:
                self.hits += 1
                self._remember(key, entry)
                return entry
        self.misses += 1
        return None

    def put(self, key: str, entry: Entry) -> None:
        entry.fmap = entry.fmap.to(torch.float16).contiguous()
        self._remember(key, entry)
        if self.folder is not None:
            self._write(key, entry)

    # --- memory ----------------------------------------------------------------------------

    def _remember(self, key: str, entry: Entry) -> None:
        if self.mem_limit <= 0 or entry.nbytes > self.mem_limit:
            return
        old = self.mem.pop(key, None)
        if old is not None:
            self.mem_bytes -= old.nbytes
        self.mem[key] = entry
        self.mem_bytes += entry.nbytes
        while self.mem_bytes > self.mem_limit and self.mem:
            _, dropped = self.mem.popitem(last=False)
            self.mem_bytes -= dropped.nbytes

    # --- disk ------------------------------------------------------------------------------

    def _read(self, key: str) -> Entry | None:
        path = self.path(key)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["format"]) != FORMAT or str(z["key"]) != key:
                    raise ValueError("another entry")
                fmap = z["fmap"]
                geo = z["geometry"]
                if fmap.dtype != np.float16 or fmap.ndim != 3 or geo.shape != (8,) \
                        or not np.all(np.isfinite(geo)):
                    raise ValueError("malformed entry")
                entry = Entry(torch.from_numpy(np.array(fmap))[None], geo[0:2], geo[2:4],
                              (int(geo[4]), int(geo[5])), (int(geo[6]), int(geo[7])))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, RuntimeError):
            self.bad += 1
            path.unlink(missing_ok=True)  # a corrupt entry is a miss; it is written again
            return None
        return entry

    def _write(self, key: str, entry: Entry) -> None:
        path = self.path(key)
        geo = np.array([*entry.origin, *entry.ratio, *entry.size, *entry.img_wh],
                       dtype=np.float64)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".npz")
            try:
                with os.fdopen(fd, "wb") as f:
                    np.savez(f, format=np.array(FORMAT), key=np.array(key),
                             fmap=entry.fmap[0].numpy(), geometry=geo)
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError:
            pass  # a full or read-only disk costs speed, not the training run
