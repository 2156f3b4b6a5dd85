"""Pre-pooled training samples: each frame's RoI features drawn and pooled once.

On a frozen backbone a training iteration's features depend only on the frame, the jitter
scale and the sample boxes, so the trainer can draw them ahead: for every usable frame of a
domain, ``slots`` independent draws of exactly what one iteration would draw for that frame
(one jitter level, ``pre_batch_pos`` positives, ``pre_batch_neg`` negatives), pooled by the
adaptive RoIAlign from the cached scene maps and kept fp16. An iteration then picks one slot
per frame and only runs fc4-fc6 forward and backward: milliseconds instead of the pooling's
hundreds (docs/mdnet.md, "Training cost").

The draws come from a random stream of their own per domain (seeded by the training seed and
the domain's name), so a bank does not depend on when it is built, and one domain's bank is
one file under ``<cache>/mdnet-banks/`` (written atomically, keyed like the feature maps plus
the sampler settings and the seed, and read memory-mapped): ours, ours-noinst and rtmdnet
trained with one seed share it, on disk and in memory. A slot that drew fewer samples than
asked repeats its own rows to fill the batch; a slot that drew none is marked empty and its
frame sits the iteration out, as it would uncached.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

__all__ = ["SUBDIR", "Bank", "bank_key", "build_bank", "load_or_build"]

SUBDIR = "mdnet-banks"
FORMAT = "stt_mdnet.bank/1"

#: (frame index, rng) -> (positive features (p, D), negative features (n, D)) of one draw
DrawFn = Callable[[int, np.random.Generator], tuple[torch.Tensor, torch.Tensor]]


class Bank:
    """One domain's pre-pooled samples: ``pos`` (F, S, P, D) and ``neg`` (F, S, N, D) fp16,
    ``ok`` (F, S) bool, ``frames`` the F frame indices (the domain's usable frames)."""

    def __init__(self, frames: np.ndarray, pos: torch.Tensor, neg: torch.Tensor,
                 ok: torch.Tensor) -> None:
        self.frames = np.asarray(frames, dtype=np.int64)
        self.pos, self.neg, self.ok = pos, neg, ok
        self.row = {int(f): r for r, f in enumerate(self.frames)}

    @property
    def slots(self) -> int:
        return int(self.pos.shape[1])

    def batch(self, frames: list[int], rng: np.random.Generator
              ) -> tuple[torch.Tensor, torch.Tensor]:
        """Positives and negatives of ``frames``, one random slot each (float32)."""
        rows = np.array([self.row[int(f)] for f in frames], dtype=np.int64)
        slots = rng.integers(0, self.slots, len(rows))
        keep = self.ok[rows, slots].numpy()
        rows, slots = torch.as_tensor(rows[keep]), torch.as_tensor(slots[keep])
        d = self.pos.shape[-1]
        return (self.pos[rows, slots].reshape(-1, d).float(),
                self.neg[rows, slots].reshape(-1, d).float())


def _fill(x: torch.Tensor, n: int) -> torch.Tensor:
    """``x`` (m, D) to exactly n rows, repeating its rows in order when m < n."""
    if len(x) >= n:
        return x[:n]
    return x[torch.arange(n) % len(x)]


def build_bank(frames: np.ndarray, slots: int, n_pos: int, n_neg: int, dim: int,
               draw: DrawFn, rng: np.random.Generator,
               progress: Callable[[], None] | None = None) -> Bank:
    """Draw and pool ``slots`` batches per frame (module docstring)."""
    f = len(frames)
    pos = torch.zeros(f, slots, n_pos, dim, dtype=torch.float16)
    neg = torch.zeros(f, slots, n_neg, dim, dtype=torch.float16)
    ok = torch.zeros(f, slots, dtype=torch.bool)
    for r, i in enumerate(frames):
        for s in range(slots):
            p, n = draw(int(i), rng)
            if len(p) and len(n):
                pos[r, s] = _fill(p, n_pos).to(torch.float16)
                neg[r, s] = _fill(n, n_neg).to(torch.float16)
                ok[r, s] = True
        if progress is not None:
            progress()
    return Bank(frames, pos, neg, ok)


def bank_key(prefix: str, name: str, idents: list[str], boxes: np.ndarray, settings: str,
             seed: int) -> str:
    """The text a bank depends on: the feature-map key prefix, the domain's frames (their
    identities and boxes), the sampler settings and the seed."""
    h = hashlib.sha1()
    for ident in idents:
        h.update(ident.encode())
    h.update(np.ascontiguousarray(boxes, dtype=np.float64).tobytes())
    return f"{FORMAT}|{prefix}|domain={name}|frames={h.hexdigest()}|{settings}|seed={seed}"


def domain_rng(seed: int, name: str) -> np.random.Generator:
    """The bank's own stream for one domain: independent of the visiting order."""
    return np.random.default_rng([int(seed), zlib.crc32(name.encode())])


def _path(folder: Path, key: str) -> Path:
    return folder / f"{hashlib.sha1(key.encode()).hexdigest()}.pt"


def load_or_build(folder: Path | None, key: str, build: Callable[[], Bank]) -> Bank:
    """The bank stored under ``key`` in ``folder``, else built and stored (atomically; a
    disk that cannot take it costs the next run the build, not this one)."""
    path = _path(folder, key) if folder is not None else None
    if path is not None and path.is_file():
        bank = _read(path, key)
        if bank is not None:
            return bank
        path.unlink(missing_ok=True)
    bank = build()
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".pt")
            os.close(fd)
            try:
                torch.save({"key": key, "frames": torch.as_tensor(bank.frames),
                            "pos": bank.pos, "neg": bank.neg, "ok": bank.ok}, tmp)
                os.replace(tmp, path)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError:
            return bank
        # served from the file from now on: trainings side by side share its page cache
        return _read(path, key) or bank
    return bank


def _read(path: Path, key: str) -> Bank | None:
    """The bank in ``path``, memory-mapped (a pool's banks are GBs, and several trainings
    read the same files); None when the file is damaged or holds another key."""
    try:
        st = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
        if st.get("key") == key:
            return Bank(st["frames"].numpy(), st["pos"], st["neg"], st["ok"])
    except Exception:  # noqa: BLE001 - a truncated or foreign file is a miss
        pass
    return None
