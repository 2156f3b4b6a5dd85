"""Offline training of SiamFC's head (adjust layer + score scale / bias) on a fixed pair pool.

SiamFC trains on (exemplar, search) pairs from one video at most ``train_max_gap`` frames
apart, with the logistic loss on every score-map cell and SiamFC's balanced label: cells
within ``train_radius`` search pixels (16 px = 2 cells at stride 8) of the target are positive,
the rest negative, each class weighted to half of the map's loss. Only the 1x1 adjust layer and
the score scale / bias learn; the backbone is frozen, so the frozen features of a fixed pool
of ``train_pairs`` pairs are computed once (float16, in memory: 216 kB a pair on the default
96-channel backbone, 0.43 GB for 2000) and every step is then only the adjust layer, the
correlation and its gradient. The pool is redrawn from the seed on every start (a resumed
run rebuilds the same pool instead of storing it).

Pairs: a dataset is drawn uniformly (the training set, then each of ``train_extra_datasets``),
then a sequence of it, a frame i and a frame j != i within the gap. The exemplar is cropped
from frame i exactly as tracking crops it; the search square is sized from frame j's own box
(SiamFC's training crops: the target at the exemplar's scale), stretched by up to
+-``train_stretch`` and centred up to ``train_shift`` search pixels off the target on each axis,
so the answer is not always the map's centre (with padded convolutions it could otherwise be
learnt from the border). Adam, lr ``train_lr``, L2 (``train_weight_decay``) on the adjust
layer's distance from the identity (the untrained head), which is where training starts. The
correlation of a batch is computed by FFT (:meth:`SiamFCNet.correlation`).

Files written beside ``out`` (``X.pt``): ``X.pt`` (the head, see :mod:`stt_siamfc.weights`),
``X.ckpt`` (head, optimiser, rng states, step counter, evaluation rows: rerunning the same
command resumes), ``X.csv`` (one row per step), ``X.loss.png``, ``X.json`` (summary), and when
``train_eval_root`` is set, ``X.eval.csv`` / ``X.eval.png`` (success AUC on the first
``train_eval_frames`` frames of real held-out sequences against the untrained head) and
``X.best.pt`` (the head that measured best there).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from stt_bench.contract import command_line, plot_log, write_rows
from stt_siamfc.config import SiamFCParams
from stt_siamfc.tracker import SiamFCTracker, crop_square
from stt_siamfc.weights import save_head

__all__ = ["PairPool", "TrainSequence", "collect_sequences", "label_maps", "train"]


@dataclasses.dataclass
class TrainSequence:
    """One training video: frame getter, boxes and the frames usable as pair members."""

    name: str
    frame: Any  # callable(i) -> RGB uint8
    boxes: np.ndarray
    usable: np.ndarray


def collect_sequences(dataset: Any) -> list[TrainSequence]:
    """Sequences of a Dataset (or any iterable of Sequence-like objects) with >= 2 frames
    whose box is finite and at least 4 px on each side."""
    out = []
    for seq in dataset:
        gt = np.asarray(seq.ground_truth, dtype=np.float64)
        ok = np.all(np.isfinite(gt), axis=1) & (gt[:, 2] >= 4) & (gt[:, 3] >= 4)
        usable = np.flatnonzero(ok)
        if len(usable) >= 2:
            out.append(TrainSequence(seq.name, seq.frame, gt, usable))
    return out


def label_maps(net: Any, targets: np.ndarray, radius: float) -> tuple[torch.Tensor,
                                                                         torch.Tensor]:
    """SiamFC's labels (N, S, S) and balanced weights for targets at ``targets`` (N, 2)
    search pixels from the search centre: 1 within ``radius``, else 0; positives and
    negatives each carry half of a map's weight."""
    s = net.score_size
    d = net.displacement(np.arange(s, dtype=np.float64))  # search px of cell k
    dx = d[None, None, :] - targets[:, 0, None, None]
    dy = d[None, :, None] - targets[:, 1, None, None]
    pos = (dx * dx + dy * dy) <= radius * radius
    n_pos = pos.sum(axis=(1, 2), keepdims=True)
    n_neg = s * s - n_pos
    weight = np.where(pos, 0.5 / np.maximum(n_pos, 1), 0.5 / np.maximum(n_neg, 1))
    return (torch.from_numpy(pos.astype(np.float32)),
            torch.from_numpy(weight.astype(np.float32)))


class PairPool:
    """Frozen backbone features of ``n`` (exemplar, search) pairs, drawn under ``seed``."""

    def __init__(self, sources: list[list[TrainSequence]], params: SiamFCParams,
                 geo: SiamFCTracker, n: int, seed: int, progress: bool) -> None:
        p, net = params, geo.net
        rng = np.random.default_rng([seed, 1])  # the pool's own stream: the same on resume
        self.names: list[str] = []
        zs, xs, targets = [], [], []
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=n, desc="pairs", unit="pair")
        batch_z: list[np.ndarray] = []
        batch_x: list[np.ndarray] = []

        def flush() -> None:
            if not batch_z:
                return
            zf = net.cut(net.features(geo._tensor(batch_z)))
            xf = net.features(geo._tensor(batch_x))
            zs.append(zf.to(torch.float16))
            xs.append(xf.to(torch.float16))
            batch_z.clear()
            batch_x.clear()

        for _ in range(n):
            seqs = sources[int(rng.integers(len(sources)))]
            seq = seqs[int(rng.integers(len(seqs)))]
            i = int(rng.choice(seq.usable))
            near = seq.usable[(np.abs(seq.usable - i) <= p.train_max_gap) & (seq.usable != i)]
            j = int(rng.choice(near)) if len(near) else i
            stretch = 1.0 + p.train_stretch * float(rng.uniform(-1.0, 1.0))
            shift = rng.uniform(-p.train_shift, p.train_shift, 2)
            z, x = self._crops(geo, seq, i, j, stretch, shift)
            batch_z.append(z)
            batch_x.append(x)
            targets.append(-shift)  # the crop is centred `shift` off the target
            self.names.append(f"{seq.name}:{i}:{j}")
            if len(batch_z) == 8:
                flush()
            if bar is not None:
                bar.update(1)
        flush()
        if bar is not None:
            bar.close()
        self.z = torch.cat(zs)
        self.x = torch.cat(xs)
        self.labels, self.weights = label_maps(net, np.asarray(targets), p.train_radius)

    @staticmethod
    def _crops(geo: SiamFCTracker, seq: TrainSequence, i: int, j: int, stretch: float,
               shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The exemplar of frame i (as tracking's init crops it) and the search square of
        frame j around its target, stretched and shifted (``shift`` in search pixels)."""
        from stt_dsst.dsst import frame_sampler

        p, net = geo.params, geo.net
        out = []
        for k, size, crop_px in ((i, p.exemplar_size, net.exemplar_crop),
                                 (j, p.instance_size, p.instance_size)):
            image = seq.frame(k)
            box = seq.boxes[k]
            wh = (int(image.shape[1]), int(image.shape[0]))
            fill = image.reshape(-1, 3).mean(axis=0).round().astype(np.uint8) \
                if p.mean_border else None
            pad = p.context * float(box[2] + box[3])
            z_sz = float(np.sqrt((box[2] + pad) * (box[3] + pad)))
            side = z_sz * crop_px / p.exemplar_size
            centre = box[:2] + box[2:] / 2.0
            if k == j and size == p.instance_size:
                side *= stretch
                centre = centre + shift * side / p.instance_size
            out.append(crop_square(frame_sampler(image, True), wh, centre, side, crop_px, fill))
        return out[0], out[1]

    def __len__(self) -> int:
        return len(self.names)


class _Trainer:
    def __init__(self, out: Path, params: SiamFCParams, seed: int) -> None:
        self.out = out
        self.p = params
        self.geo = SiamFCTracker(dataclasses.replace(params, weights="identity"), seed=seed)
        self.net = self.geo.net
        self.params = [self.net.adjust.weight, self.net.adjust.bias, self.net.score_scale,
                       self.net.score_bias]
        for t in self.params:
            t.requires_grad_(True)
        self.identity = self.net.adjust.weight.detach().clone()
        self.opt = torch.optim.Adam(self.params, lr=params.train_lr)
        self.rng = np.random.default_rng([seed, 2])
        self.order: list[int] = []
        self.step = 0
        self.elapsed = 0.0
        self.eval_rows: list[dict[str, float]] = []
        self.best_auc = -1.0

    def state(self, signature: list[str]) -> dict[str, Any]:
        return {"head": self.net.trainable_state(), "opt": self.opt.state_dict(),
                "rng": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                "order": self.order, "step": self.step, "elapsed": self.elapsed,
                "eval_rows": self.eval_rows, "best_auc": self.best_auc,
                "signature": signature}

    def load(self, st: dict[str, Any], signature: list[str]) -> None:
        if st["signature"] != signature:
            raise ValueError(f"{self.out.with_suffix('.ckpt')}: checkpoint was trained on "
                             "another pair pool; remove it or train with --no-resume")
        self.net.load_state_dict(st["head"], strict=False)
        self.opt.load_state_dict(st["opt"])
        self.rng.bit_generator.state = st["rng"]
        torch.set_rng_state(st["torch_rng"])
        self.order = list(st["order"])
        self.step = int(st["step"])
        self.elapsed = float(st["elapsed"])
        self.eval_rows = list(st["eval_rows"])
        self.best_auc = float(st["best_auc"])

    def batch(self, n_pairs: int) -> np.ndarray:
        picked = []
        while len(picked) < min(self.p.train_batch, n_pairs):
            if not self.order:
                self.order = [int(i) for i in self.rng.permutation(n_pairs)]
            picked.append(self.order.pop())
        return np.asarray(picked)

    def train_step(self, pool: PairPool) -> dict[str, float]:
        idx = torch.from_numpy(self.batch(len(pool)))
        net = self.net
        net.train()
        kernels = net.adjust(pool.z[idx].float())
        logits = net.score(kernels, pool.x[idx].float(), paired=True)
        labels, weights = pool.labels[idx], pool.weights[idx]
        loss = F.binary_cross_entropy_with_logits(logits, labels, weights, reduction="sum")
        loss = loss / len(idx)
        decay = self.p.train_weight_decay * (net.adjust.weight - self.identity).square().sum()
        self.opt.zero_grad()
        (loss + decay).backward()
        self.opt.step()
        with torch.no_grad():
            flat = logits.reshape(len(idx), -1)
            hit = labels.reshape(len(idx), -1).gather(1, flat.argmax(1, keepdim=True))
            prob = torch.sigmoid(logits)
            pos = labels > 0.5
            return {"loss": loss.item(), "peak_in_radius": float(hit.mean()),
                    "pos_prob": float(prob[pos].mean()), "neg_prob": float(prob[~pos].mean())}

    def evaluate(self, root: Path, frames: int, weights: str) -> float:
        from stt_bench.contract import load_otb, sequence_curves, track_frames

        aucs = []
        params = dataclasses.replace(self.p, weights=weights)
        for seq in load_otb(root, name=root.name):
            n = min(len(seq), frames) if frames else len(seq)
            gt = seq.ground_truth[:n]
            # the core's timed loop, frames decoded lazily between the timed calls
            out = track_frames(SiamFCTracker(params, seed=0), (seq.frame(i) for i in range(n)),
                               gt[0])
            aucs.append(float(sequence_curves(out.boxes, gt, "otb")["success_auc"]))
        return float(np.mean(aucs)) if aucs else float("nan")


def _command(dataset: Any) -> str:
    return command_line(f"stt_siamfc.train.train(dataset={getattr(dataset, 'name', '?')!r})")


def train(dataset: Any, out: Path, params: SiamFCParams, seed: int = 0,
          epochs: int | None = None, resume: bool = False, progress: bool = True) -> None:
    """``stt-bench train --tracker siamfc`` entry point; see the module docstring.

    ``epochs`` x ``train_steps_per_epoch`` steps (default ``params.train_epochs``);
    ``train_max_minutes`` > 0 stops earlier.
    """
    from stt_bench import load_dataset

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    sources = [collect_sequences(dataset)]
    for extra in [e for e in params.train_extra_datasets.split(",") if e]:
        name, _, root = extra.partition(":")
        sources.append(collect_sequences(load_dataset(name, root or None)))
    sources = [s for s in sources if s]
    if not sources:
        raise ValueError(f"dataset {getattr(dataset, 'name', dataset)!r} has no sequence with "
                         "two or more usable frames to train on")
    torch.manual_seed(seed)
    tr = _Trainer(out, params, seed)
    t0 = time.perf_counter()
    pool = PairPool(sources, params, tr.geo, params.train_pairs, seed, progress)
    pool_s = time.perf_counter() - t0
    signature = [f"{seed}:{len(pool)}", *pool.names[:50]]
    ckpt = out.with_suffix(".ckpt")
    if resume and ckpt.exists():
        tr.load(torch.load(ckpt, map_location="cpu", weights_only=False), signature)
    total = (epochs if epochs is not None else params.train_epochs) * \
        params.train_steps_per_epoch
    log_path, eval_path = out.with_suffix(".csv"), out.with_suffix(".eval.csv")
    fields = ["step", "elapsed_s", "loss", "peak_in_radius", "pos_prob", "neg_prob"]
    new_log = not (resume and log_path.exists() and tr.step > 0)
    log = log_path.open("w" if new_log else "a", newline="")
    writer = csv.writer(log)
    if new_log:
        writer.writerow(fields)
    eval_root = Path(params.train_eval_root).expanduser() if params.train_eval_root else None
    meta = {"command": _command(dataset), "seed": seed, "pairs": len(pool),
            "data": [getattr(dataset, "name", "?"),
                     *[e for e in params.train_extra_datasets.split(",") if e]],
            "params": dataclasses.asdict(params), "torch": str(torch.__version__),
            "backbone": params.backbone_id, "pool_build_s": round(pool_s, 1)}

    def save(path: Path = out, extra: dict[str, Any] | None = None) -> None:
        save_head(path, tr.net.trainable_state(), params.backbone_id,
                  {**meta, "steps": tr.step, "training_time_s": round(tr.elapsed, 1),
                   **(extra or {})})

    def checkpoint() -> None:
        log.flush()
        save()
        torch.save(tr.state(signature), ckpt)

    def run_eval() -> None:
        if eval_root is None:
            return
        if not tr.eval_rows:  # the untrained head, once
            ctrl = tr.evaluate(eval_root, params.train_eval_frames, "identity")
            tr.eval_rows.append({"step": 0, "elapsed_s": 0.0, "auc": ctrl,
                                 "untrained_auc": ctrl})
        save()
        auc = tr.evaluate(eval_root, params.train_eval_frames, str(out))
        ctrl = tr.eval_rows[0]["untrained_auc"]
        tr.eval_rows.append({"step": tr.step, "elapsed_s": round(tr.elapsed, 1), "auc": auc,
                             "untrained_auc": ctrl})
        if auc > tr.best_auc:
            tr.best_auc = auc
            save(out.with_suffix(".best.pt"), {"eval_auc": auc, "untrained_auc": ctrl})
        write_rows(eval_path, tr.eval_rows)
        plot_log(eval_path, out.with_suffix(".eval.png"), "step", ["auc", "untrained_auc"],
                 "success AUC on held-out real sequences")

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=min(tr.step, total), desc="train", unit="step")
    last_ckpt = tr.elapsed
    while tr.step < total:
        if params.train_max_minutes > 0 and tr.elapsed >= params.train_max_minutes * 60:
            break
        t_step = time.perf_counter()
        stats = tr.train_step(pool)
        tr.step += 1
        tr.elapsed += time.perf_counter() - t_step
        writer.writerow([tr.step, round(tr.elapsed, 3)] + [round(stats[k], 5)
                                                           for k in fields[2:]])
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{stats['loss']:.4f}", hit=f"{stats['peak_in_radius']:.2f}")
        if tr.elapsed - last_ckpt >= params.train_ckpt_every_s:
            checkpoint()
            last_ckpt = tr.elapsed
        if eval_root is not None and tr.step % params.train_eval_every == 0:
            run_eval()
    if bar is not None:
        bar.close()
    if eval_root is not None and (not tr.eval_rows or tr.eval_rows[-1]["step"] != tr.step):
        run_eval()
    checkpoint()
    log.close()
    plot_log(log_path, out.with_suffix(".loss.png"), "step", ["loss", "peak_in_radius"],
             "SiamFC head training (logistic loss; argmax within the label radius)")
    summary = {"steps": tr.step, "training_time_s": round(tr.elapsed, 1),
               "eval": tr.eval_rows, "best_auc": tr.best_auc}
    out.with_suffix(".json").write_text(json.dumps({**meta, **summary}, indent=2,
                                                   default=str) + "\n")
