"""Offline multi-domain training (spec section 5.1) with the seed paper's losses.

Domains are the dataset's sequences (plus ``pre_extra_datasets``); iteration k draws its
mini-batch from domain k mod D: ``pre_batch_frames`` frames, ``pre_batch_pos`` positives and
``pre_batch_neg`` negatives per frame, one conv pass per frame on the negatives' scene (with
RT's scale jitter), adaptive RoIAlign, the classification loss (focal or CE) on the domain's
branch plus ``inst_alpha`` x the instance loss over up to ``inst_max_domains`` branches.
Gradients are summed over ``pre_seqbatch`` domains, clipped at ``grad_clip``, then one SGD step
(lr ``pre_lr``, momentum, weight decay on every parameter; ``pre_l2sp`` > 0 adds a pull of the
shared layers towards their starting values, L2-SP).

On a frozen backbone (MobileNetV2 always, VGG-M with ``pre_ft_layers=fc``) and with
``pre_feature_cache`` on, the conv pass is not repeated: each (frame, jitter scale) has one
fixed scene, the box covering every padded sample the sampler can draw around that frame's box,
whose feature map is computed once and kept fp16 on disk (stt_mdnet.feature_cache); the RoIs
are pooled from it. The jitter exponent clip(3 N(0,1), -2, 2) is rounded to the nearest of
``pre_cache_scales`` levels in [-2, 2]. With the cache off, one conv pass per frame and
iteration on the union of that iteration's negatives, with the continuous jitter (RT-MDNet).

Files written beside ``out`` (``X.pt``): ``X.pt`` (conv1-fc5, fp16, official key layout),
``X.ckpt`` (everything needed to resume: all branches, momentum, rng states, counters),
``X.csv`` (one row per domain iteration), ``X.loss.png``, and when checkpoints are
judged (the validation split, ``pre_val_count``, or ``pre_eval_root``): ``X.eval.csv`` /
``X.eval.png`` (AUC on the held-out sequences against the untrained control, over training
time), ``X.eval_runs.csv`` (each (checkpoint, sequence, seed) AUC of the
``pre_eval_seeds``), ``X.kN.pt`` (every judged checkpoint, N = domain iterations) and
``X.best.pt`` (the checkpoint that measured best there).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import json
import re
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stt_bench.contract import command_line, parse_seeds, plot_log, write_rows
from stt_mdnet import feature_cache as fcache
from stt_mdnet import sample_bank as sbank
from stt_mdnet.config import MDNetParams
from stt_mdnet.feature_cache import Entry, FeatureCache
from stt_mdnet.losses import binary_loss, focal_loss, instance_loss
from stt_mdnet.network import MDNet
from stt_mdnet.sample_bank import Bank
from stt_mdnet.sampling import gen_samples
from stt_mdnet.weights import resolve_weights, save_weights

__all__ = ["Domain", "collect_domains", "train"]


@dataclasses.dataclass
class Domain:
    """One training sequence: frame getter, usable frame indices and boxes; ``ident(i)``
    names frame i without decoding it (path, size, mtime) for the feature cache, or is None
    (then the cache digests the frame's pixels)."""

    name: str
    frame: Any  # callable(i) -> RGB uint8
    boxes: np.ndarray
    usable: np.ndarray
    ident: Any = None  # callable(i) -> str | None


def collect_domains(dataset: Any, min_frames: int = 2) -> list[Domain]:
    """Domains from a stt_bench Dataset (or any iterable of Sequence-like objects).

    As RT-MDNet's ImageNet-VID preparation: frames without a box, with a box under 4 px or
    larger than half the image in both width and height are not used; so rows of NaN (the
    target out of view) never become training frames.
    """
    out = []
    for seq in dataset:
        gt = np.asarray(seq.ground_truth, dtype=np.float64)
        ok = np.all(np.isfinite(gt), axis=1) & (gt[:, 2] >= 4) & (gt[:, 3] >= 4)
        size = getattr(seq, "image_size", None)
        if size:
            ok &= ~((gt[:, 2] > size[0] / 2) & (gt[:, 3] > size[1] / 2))
        usable = np.flatnonzero(ok)
        if len(usable) >= min_frames:
            frames = getattr(seq, "frames", None)
            ident = None if frames is None else (
                lambda i, fr=frames: fcache.frame_identity(fr, i))
            out.append(Domain(seq.name, seq.frame, gt, usable, ident))
    return out


def _frame_identity(dom: Domain, i: int) -> tuple[str, np.ndarray | None]:
    """Frame i's identity for the cache keys: its file's (no decoding), else a digest of its
    pixels, returned with the decoded frame so the caller need not decode it again."""
    ident = dom.ident(i) if dom.ident is not None else None
    if ident is not None:
        return ident, None
    image = dom.frame(i)
    return fcache.pixels_identity(image), image


class _Trainer:
    def __init__(self, domains: list[Domain], out: Path, params: MDNetParams, seed: int,
                 progress: bool, cache: FeatureCache | None | str = "auto") -> None:
        from stt_mdnet.tracker import MDNetTracker

        self.domains = domains
        self.out = out
        self.p = params
        self.seed = seed
        self.progress = progress
        # the tracker supplies the crop / RoI geometry, so training sees what tracking sees
        self.geo = MDNetTracker(params, seed=seed)
        self.net: MDNet = self.geo.net
        self.net.reset_branches(len(domains), torch.Generator().manual_seed(seed))
        # a frozen ImageNet backbone is never trained; VGG-M's conv1-3 are when asked
        self.train_conv = params.pre_ft_layers == "conv,fc" and self.net.is_vggm
        for block in self.net.conv_modules():
            for t in block.parameters():
                t.requires_grad_(self.train_conv)
        # frozen conv layers: their feature maps are computed once (module docstring)
        self.cache: FeatureCache | None = None
        if not self.train_conv and params.pre_feature_cache:
            self.cache = (FeatureCache(fcache.cache_root() / fcache.SUBDIR) if cache == "auto"
                          else cache if isinstance(cache, FeatureCache) else None)
        if self.cache is not None:
            n = params.pre_cache_scales
            self.levels = np.linspace(-2.0, 2.0, n) if n > 1 else np.zeros(1)
            self.cache_prefix = "|".join([
                f"backbone={params.backbone_id}",
                f"weights={fcache.weights_digest(self.net.conv_modules())}",
                f"feat_scale={params.feat_scale!r}", f"conv_bf16={bool(params.conv_bf16)}",
                f"channels_last={bool(params.channels_last)}",
                f"img_size={params.img_size}", f"padding={params.padding!r}",
                f"crop_quantum={params.crop_quantum}",
                f"receptive_field={params.receptive_field!r}",
                f"cover={self._cover_factors()!r}", f"min_size={params.sample_min_size!r}"])
        named = [(n, t) for n, t in self.net.named_parameters() if t.requires_grad]
        self.params = [t for _, t in named]
        self.momentum = [torch.zeros_like(t) for t in self.params]
        # L2-SP (Li et al., ICML 2018): the shared layers' starting values, which
        # pre_l2sp pulls them back towards; None for the per-domain fc6 branches. Taken
        # before any resume, so it is always the untrained head the tracker would start from.
        shared = set(self.net.shared_shapes())
        self.start = [t.detach().clone() if n in shared else None for n, t in named]
        self.rng = np.random.default_rng(seed)
        self.perms: dict[int, list[int]] = {}
        self.banks: dict[int, Bank] = {}
        self.k = 0
        self.elapsed = 0.0
        self.eval_rows: list[dict[str, float]] = []
        self.eval_runs: list[dict[str, Any]] = []
        self.best_auc = -1.0

    # --- state ---------------------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        return {"net": self.net.state_dict(), "momentum": self.momentum, "k": self.k,
                "elapsed": self.elapsed, "rng": self.rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(), "perms": self.perms,
                "eval_rows": self.eval_rows, "eval_runs": self.eval_runs,
                "best_auc": self.best_auc,
                "domains": [d.name for d in self.domains]}

    def load(self, st: dict[str, Any]) -> None:
        if st["domains"] != [d.name for d in self.domains]:
            raise ValueError(f"{self.out.with_suffix('.ckpt')}: checkpoint was trained on "
                             "other domains; remove it or train without --resume")
        self.net.load_state_dict(st["net"])
        self.momentum = st["momentum"]
        self.k = st["k"]
        self.elapsed = st["elapsed"]
        self.rng.bit_generator.state = st["rng"]
        torch.set_rng_state(st["torch_rng"])
        self.perms = st["perms"]
        self.eval_rows = st["eval_rows"]
        self.eval_runs = st.get("eval_runs", [])
        self.best_auc = st["best_auc"]

    # --- one domain iteration ------------------------------------------------------------

    def _frames(self, d: int) -> list[int]:
        dom = self.domains[d]
        picked: list[int] = []
        while len(picked) < min(self.p.pre_batch_frames, len(dom.usable)):
            perm = self.perms.get(d)
            if not perm:
                perm = [int(i) for i in self.rng.permutation(dom.usable)]
            picked.append(perm.pop())
            self.perms[d] = perm
        return picked

    def _cover_factors(self) -> tuple[float, float]:
        """(largest centre shift / mean box side, largest side growth) over the samplers."""
        p = self.p
        return (max(p.pre_trans_pos, p.pre_trans_neg),
                max(p.pre_scale_pos, p.pre_scale_neg) * p.pre_aspect)

    def _cover(self, box: np.ndarray, wh: tuple[int, int]) -> np.ndarray:
        """The union of every padded sample gen_samples can draw around ``box`` (its
        centre clip to the frame included): the fixed scene of the cached maps."""
        p = self.p
        trans, grow = self._cover_factors()
        ms = p.sample_min_size
        img = np.asarray(wh, dtype=np.float64)
        centre = box[:2] + box[2:] / 2
        shift = trans * box[2:].mean()
        side = np.clip(box[2:] * grow, ms, np.maximum(ms, img - ms))
        half = side * (0.5 + (p.padding - 1.0) / 2.0)
        lo = np.clip(centre - shift, 0, img) - half
        hi = np.clip(centre + shift, 0, img) + half
        return np.concatenate([lo, hi - lo])

    def _scene_map(self, dom: Domain, i: int, level: float) -> Entry:
        """The cached (frame, scale) scene, computed and stored on a miss."""
        assert self.cache is not None
        box = dom.boxes[i]
        ident, image = _frame_identity(dom, i)
        key = (f"{self.cache_prefix}|frame={ident}|box={[float(v) for v in box]!r}"
               f"|jitter={self.p.jitter_scale_base!r}^{float(level)!r}")
        entry = self.cache.get(key)
        if entry is None:
            if image is None:
                image = dom.frame(i)
            wh = (int(image.shape[1]), int(image.shape[0]))
            jitter = self.p.jitter_scale_base ** float(level)
            geo = self.geo
            sc = geo._scene(self._cover(box, wh), box[2:], jitter)
            with torch.no_grad():
                fmap = geo._conv(geo._to_tensor([geo._crop(image, sc)]))
            entry = Entry(fmap, sc.origin, sc.ratio, sc.size, wh)
            self.cache.put(key, entry)  # fp16 from here on, whether the cache was warm or not
        return entry

    def _samples(self, box: np.ndarray, wh: tuple[int, int], rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray]:
        """One frame's positives (gaussian around ``box``) and negatives (uniform)."""
        p = self.p
        pos = gen_samples("gaussian", box, p.pre_batch_pos, rng, wh, p.pre_trans_pos,
                          p.pre_scale_pos, p.pre_aspect, overlap=p.pre_overlap_pos,
                          min_size=p.sample_min_size)
        neg = gen_samples("uniform", box, p.pre_batch_neg, rng, wh, p.pre_trans_neg,
                          p.pre_scale_neg, p.pre_aspect, overlap=p.pre_overlap_neg,
                          min_size=p.sample_min_size)
        return pos, neg

    def _draw_cached(self, dom: Domain, i: int, rng: np.random.Generator
                     ) -> tuple[torch.Tensor, torch.Tensor]:
        """One frame's pooled positives and negatives from its cached scene map: the jitter
        level first, then the samples, all from ``rng``."""
        from stt_mdnet.tracker import _Scene

        geo = self.geo
        e = float(np.clip(3 * rng.standard_normal(), -2, 2))
        level = float(self.levels[np.argmin(np.abs(self.levels - e))])
        entry = self._scene_map(dom, i, level)
        geo.img_wh = entry.img_wh
        pos, neg = self._samples(dom.boxes[i], entry.img_wh, rng)
        if len(pos) == 0 or len(neg) == 0:
            empty = torch.zeros(0, self.net.in_dim)
            return empty, empty
        sc = _Scene(entry.origin, entry.ratio, entry.size)
        both = geo._pool(entry.fmap.float(), np.concatenate([pos, neg]), sc)
        return both[:len(pos)], both[len(pos):]

    def _bank(self, d: int) -> Bank:
        """Domain d's pre-pooled samples (stt_mdnet.sample_bank), loaded or built once."""
        bank = self.banks.get(d)
        if bank is not None:
            return bank
        p, dom = self.p, self.domains[d]
        # the frames' identities as the maps' keys name them (pixels where there is no file),
        # so two in-memory domains with one name and the same boxes never share a bank
        idents = [_frame_identity(dom, int(i))[0] for i in dom.usable]
        settings = "|".join(f"{k}={getattr(p, k)!r}" for k in (
            "pre_bank_slots", "pre_batch_pos", "pre_batch_neg", "pre_overlap_pos",
            "pre_overlap_neg", "pre_trans_pos", "pre_scale_pos", "pre_trans_neg",
            "pre_scale_neg", "pre_aspect", "jitter_scale_base", "pre_cache_scales"))
        key = sbank.bank_key(self.cache_prefix, dom.name, idents, dom.boxes[dom.usable],
                             settings, self.seed)
        folder = None if self.cache is None or self.cache.folder is None \
            else self.cache.folder.parent / sbank.SUBDIR

        def build() -> Bank:
            rng = sbank.domain_rng(self.seed, dom.name)
            with torch.no_grad():
                return sbank.build_bank(dom.usable, p.pre_bank_slots, p.pre_batch_pos,
                                        p.pre_batch_neg, self.net.in_dim,
                                        lambda i, r: self._draw_cached(dom, i, r), rng)

        bank = sbank.load_or_build(folder, key, build)
        self.banks[d] = bank
        return bank

    def _batch_cached(self, d: int) -> tuple[torch.Tensor, torch.Tensor]:
        if self.p.pre_bank_slots > 0:
            return self._bank(d).batch(self._frames(d), self.rng)
        dom = self.domains[d]
        pos_f, neg_f = [], []
        for i in self._frames(d):
            pos, neg = self._draw_cached(dom, i, self.rng)
            if len(pos):
                pos_f.append(pos)
                neg_f.append(neg)
        if not pos_f:
            return torch.zeros(0, self.net.in_dim), torch.zeros(0, self.net.in_dim)
        return torch.cat(pos_f), torch.cat(neg_f)

    def _batch(self, d: int) -> tuple[torch.Tensor, torch.Tensor]:
        if self.cache is not None:
            return self._batch_cached(d)
        p, dom, geo = self.p, self.domains[d], self.geo
        pos_f, neg_f = [], []
        for i in self._frames(d):
            image = dom.frame(i)
            box = dom.boxes[i]
            wh = (image.shape[1], image.shape[0])
            geo.img_wh = wh
            pos, neg = self._samples(box, wh, self.rng)
            if len(pos) == 0 or len(neg) == 0:
                continue
            jitter = p.jitter_scale_base ** float(np.clip(3 * self.rng.standard_normal(), -2, 2))
            sc = geo._scene(geo._scene_box(neg, clamp=False), box[2:], jitter)
            x = geo._to_tensor([geo._crop(image, sc)])
            if self.train_conv:
                fmap = self.net.features(x)
            else:  # frozen features: computed as tracking computes them (bf16 where native)
                with torch.no_grad():
                    fmap = geo._conv(x)
            both = geo._pool(fmap, np.concatenate([pos, neg]), sc)
            pos_f.append(both[:len(pos)])
            neg_f.append(both[len(pos):])
        if not pos_f:
            return torch.zeros(0, self.net.in_dim), torch.zeros(0, self.net.in_dim)
        return torch.cat(pos_f), torch.cat(neg_f)

    def step_domain(self, d: int) -> dict[str, float]:
        p = self.p
        pos, neg = self._batch(d)
        if len(pos) == 0:
            return {"loss": float("nan"), "cls": float("nan"), "inst": float("nan"),
                    "prec": float("nan")}
        self.net.train()
        logits_all = self.net.fc_all_branches(torch.cat([pos, neg]))  # (N, K, 2)
        own = logits_all[:, d]
        if p.loss == "focal":
            cls = focal_loss(own[:len(pos)], own[len(pos):], p.focal_gamma, p.focal_alpha,
                             p.focal_reduction)
        else:
            cls = binary_loss(own[:len(pos)], own[len(pos):])
        inst = torch.zeros(())
        if p.inst_alpha > 0 and len(self.domains) > 1:
            others = [o for o in self.rng.permutation(len(self.domains)) if o != d]
            others_t = torch.as_tensor(others[:max(1, p.inst_max_domains - 1)])
            inst = instance_loss(logits_all[:len(pos)], d, others_t)
        loss = cls + p.inst_alpha * inst
        loss.backward()
        with torch.no_grad():
            score = own[:, 1] - own[:, 0]
            top = torch.topk(score, len(pos)).indices
            prec = float((top < len(pos)).float().mean())
        return {"loss": loss.item(), "cls": cls.item(), "inst": inst.item(), "prec": prec}

    def apply_step(self) -> None:
        p = self.p
        torch.nn.utils.clip_grad_norm_(self.params, p.grad_clip)
        with torch.no_grad():
            for t, buf, t0 in zip(self.params, self.momentum, self.start, strict=True):
                if t.grad is None:
                    continue
                g = t.grad.add(t, alpha=p.w_decay)
                if p.pre_l2sp > 0 and t0 is not None:
                    g.add_(t - t0, alpha=p.pre_l2sp)
                buf.mul_(p.momentum).add_(g)
                t.add_(buf, alpha=-p.pre_lr)
                t.grad = None

    # --- evaluation against the random-conv control --------------------------------------

    def evaluate(self, seqs: list[tuple[str, list[Any], np.ndarray]], weights: str) -> float:
        """Mean success AUC over ``seqs`` (name, frames, ground truth) x ``pre_eval_seeds``;
        each (sequence, seed) AUC is kept in ``eval_runs`` for a paired comparison."""
        from stt_mdnet.evaluate import run_frames, sequence_auc
        from stt_mdnet.tracker import MDNetTracker

        aucs = []
        params = dataclasses.replace(self.p, weights=weights)
        for name, files, gt in seqs:
            for seed in parse_seeds(self.p.pre_eval_seeds):
                with torch.random.fork_rng(devices=[]):
                    boxes, _, _ = run_frames(MDNetTracker(params, seed=seed), files, gt[0])
                aucs.append(sequence_auc(boxes, gt))
                self.eval_runs.append({"elapsed_s": round(self.elapsed, 1), "iteration": self.k,
                                       "weights": "control" if weights == "random" else "trained",
                                       "sequence": name, "seed": seed, "auc": aucs[-1]})
        return float(np.mean(aucs)) if aucs else float("nan")


def _video(name: str) -> str:
    """The video a sequence comes from: names that differ only by a trailing ``_N`` are
    sub-sequences of one video (UAV123's ``group1_1``, ``group1_3``); a ``source__`` prefix
    (the pool's folder names) is not part of it."""
    return re.sub(r"_\d+$", "", name.split("__")[-1]).lower()


def validation_split(names: list[str], count: int) -> list[str]:
    """About ``count`` sequences held out from training for choosing checkpoints, picked
    blind: whole videos (:func:`_video`) in the order of the SHA-1 of their name, until
    ``count`` sequences are in. Deterministic, and no sequence is chosen by its scores."""
    if count <= 0:
        return []
    videos: dict[str, list[str]] = {}
    for n in names:
        videos.setdefault(_video(n), []).append(n)
    if len(videos) < 2:
        return []  # one video: nothing can be held out without emptying the training set
    out: list[str] = []
    for v in sorted(videos, key=lambda v: hashlib.sha1(v.encode()).hexdigest()):
        if len(out) >= count or len(videos) - len(set(map(_video, out))) <= 1:
            break
        out += videos[v]
    return out


def _eval_sequences(seqs: list[Any], max_frames: int) -> list[tuple[str, list[Any], np.ndarray]]:
    """(name, frames, ground truth) from each sequence's first frame with a usable box (the
    tracker starts there), cut to ``max_frames`` (0 = all)."""
    out = []
    for seq in seqs:
        gt = np.asarray(seq.ground_truth, dtype=np.float64)
        ok = np.flatnonzero(np.all(np.isfinite(gt), axis=1) & (gt[:, 2] > 0) & (gt[:, 3] > 0))
        if len(ok) == 0:
            continue
        first = int(ok[0])
        end = len(gt) if max_frames <= 0 else min(len(gt), first + max_frames)
        frames = getattr(seq, "frames", None)
        files = list(frames[first:end]) if frames is not None else \
            [seq.frame(i) for i in range(first, end)]
        out.append((seq.name, files, gt[first:end]))
    return out


def _command(dataset: Any) -> str:
    return command_line(f"stt_mdnet.train.train(dataset={getattr(dataset, 'name', '?')!r})")


def train(dataset: Any, out: Path, params: MDNetParams, seed: int = 0,
          epochs: int | None = None, resume: bool = False, progress: bool = True) -> None:
    """``stt-bench train`` entry point: multi-domain training; see the module docstring.

    ``epochs`` = cycles over all domains (default ``params.pre_n_cycles``);
    ``params.pre_max_minutes`` > 0 stops earlier, after that much training time.
    """
    from stt_bench import load_dataset

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    seqs = list(dataset)
    # the validation split: held out of training, the only judge of checkpoints (an OTB
    # folder given as pre_eval_root replaces it)
    val_names = [] if params.pre_eval_root else \
        validation_split([s.name for s in seqs], params.pre_val_count)
    domains = collect_domains([s for s in seqs if s.name not in set(val_names)])
    for extra in [e for e in params.pre_extra_datasets.split(",") if e]:
        # NAME or NAME:ROOT, e.g. stt-stills or otb:/data/OTB100 (every sequence a domain)
        name, _, root = extra.partition(":")
        domains += collect_domains(load_dataset(name, root or None))
    if not domains:
        raise ValueError(f"dataset {getattr(dataset, 'name', dataset)!r} has no sequence with "
                         "two or more usable frames to train on")
    torch.manual_seed(seed)
    tr = _Trainer(domains, out, params, seed, progress)
    ckpt = out.with_suffix(".ckpt")
    if resume and ckpt.exists():
        tr.load(torch.load(ckpt, map_location="cpu", weights_only=False))
    n_cycles = epochs if epochs is not None else params.pre_n_cycles
    total = n_cycles * len(domains)
    log_path = out.with_suffix(".csv")
    eval_path = out.with_suffix(".eval.csv")
    new_log = not (resume and log_path.exists() and tr.k > 0)
    log = log_path.open("w" if new_log else "a", newline="")
    writer = csv.writer(log)
    if new_log:
        writer.writerow(["iteration", "domain", "elapsed_s", "loss", "cls", "inst", "prec"])
    if params.pre_eval_root:
        from stt_bench.contract import load_otb

        root = Path(params.pre_eval_root).expanduser()
        val_seqs = _eval_sequences(list(load_otb(root, name=root.name)), params.pre_eval_frames)
    else:
        val_seqs = _eval_sequences([s for s in seqs if s.name in set(val_names)],
                                   params.pre_eval_frames)
    judged = bool(val_seqs)
    starts_untrained = resolve_weights(params.weights, params.backbone_id) is None
    meta = {"command": _command(dataset),
            "seed": seed, "domains": len(domains), "params": dataclasses.asdict(params),
            "train_sequences": [d.name for d in domains],
            "validation_sequences": [v[0] for v in val_seqs],
            "torch": str(torch.__version__), "backbone": params.backbone_id}

    def save(tag: str = "") -> None:
        save_weights(out, tr.net.shared_state(), {**meta, "iterations": tr.k,
                                                  "training_time_s": round(tr.elapsed, 1),
                                                  "tag": tag}, params.backbone_id)
        torch.save(tr.state(), ckpt)

    def run_eval() -> None:
        if not judged:
            return
        if not tr.eval_rows:  # the control, once
            ctrl = tr.evaluate(val_seqs, "random")
            tr.eval_rows.append({"elapsed_s": 0.0, "iteration": 0, "auc": ctrl,
                                 "control_auc": ctrl})
        if tr.k == 0 and starts_untrained:  # the start is the control: judged already
            write_rows(eval_path, tr.eval_rows)
            write_rows(out.with_suffix(".eval_runs.csv"), tr.eval_runs)
            return
        save("eval")
        # every evaluated checkpoint is kept, so any of them can be tested afterwards
        snap = out.with_name(f"{out.stem}.k{tr.k}.pt")
        save_weights(snap, tr.net.shared_state(), {**meta, "iterations": tr.k,
                                                   "training_time_s": round(tr.elapsed, 1)},
                     params.backbone_id)
        auc = tr.evaluate(val_seqs, str(snap))
        tr.eval_rows.append({"elapsed_s": round(tr.elapsed, 1), "iteration": tr.k, "auc": auc,
                             "control_auc": tr.eval_rows[0]["control_auc"]})
        if auc > tr.best_auc:
            tr.best_auc = auc
            save_weights(out.with_suffix(".best.pt"), tr.net.shared_state(),
                         {**meta, "iterations": tr.k, "training_time_s": round(tr.elapsed, 1),
                          "eval_auc": auc, "control_auc": tr.eval_rows[0]["control_auc"]},
                         params.backbone_id)
        write_rows(eval_path, tr.eval_rows)
        write_rows(out.with_suffix(".eval_runs.csv"), tr.eval_runs)
        plot_log(eval_path, out.with_suffix(".eval.png"), "elapsed_s", ["auc", "control_auc"],
                 "success AUC on the validation sequences")

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=min(tr.k, total), desc="train", unit="domain")
    last_ckpt = last_eval = tr.elapsed
    if tr.k == 0 and judged:
        run_eval()
    while tr.k < total:
        if params.pre_max_minutes > 0 and tr.elapsed >= params.pre_max_minutes * 60:
            break
        t0 = time.perf_counter()
        d = tr.k % len(domains)
        stats = tr.step_domain(d)
        tr.k += 1
        if tr.k % max(1, params.pre_seqbatch) == 0 or tr.k == total:
            tr.apply_step()
        tr.elapsed += time.perf_counter() - t0
        writer.writerow([tr.k, domains[d].name, round(tr.elapsed, 2)]
                        + [round(stats[k], 5) for k in ("loss", "cls", "inst", "prec")])
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{stats['loss']:.4f}", prec=f"{stats['prec']:.2f}")
        if tr.elapsed - last_ckpt >= params.pre_ckpt_every_s:
            log.flush()
            save()
            last_ckpt = tr.elapsed
        due = (tr.k % params.pre_eval_every_k == 0 if params.pre_eval_every_k > 0
               else tr.elapsed - last_eval >= params.pre_eval_every_s)
        if judged and due:
            run_eval()
            last_eval = tr.elapsed
    if bar is not None:
        bar.close()
    log.close()
    save("final")
    if judged and (not tr.eval_rows or tr.eval_rows[-1]["iteration"] != tr.k):
        run_eval()
    plot_log(log_path, out.with_suffix(".loss.png"), "iteration", ["loss", "cls", "inst"],
             "multi-domain training loss")
    summary = {"iterations": tr.k, "training_time_s": round(tr.elapsed, 1),
               "eval": tr.eval_rows, "best_auc": tr.best_auc}
    if tr.cache is not None:
        summary["feature_cache"] = {"folder": str(tr.cache.folder), "hits": tr.cache.hits,
                                    "misses": tr.cache.misses, "bad_entries": tr.cache.bad}
    out.with_suffix(".json").write_text(json.dumps({**meta, **summary}, indent=2) + "\n")
