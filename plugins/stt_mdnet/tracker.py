"""RT-MDNet online tracking (spec section 6) with the seed paper's losses.

Only the search region is ever cropped from the frame (cv2.warpAffine computes output pixels
only), so the cost does not grow with frame size. Features come from one conv pass per scene and
one vectorised RoIAlign per sample set; only fc4-fc6 learn online.
"""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np
import torch

from stt_bench.contract import Tracker
from stt_mdnet.bbreg import BBoxRegressor
from stt_mdnet.config import MDNetParams
from stt_mdnet.losses import binary_loss, focal_loss
from stt_mdnet.network import roi_align_ada
from stt_mdnet.sampling import gen_samples, iou_one
from stt_mdnet.weights import build_network, shared_for

__all__ = ["MDNetTracker"]


class _Scene:
    """A scene crop's geometry: image point (x, y) -> crop pixel ((x - ox) * rx, ...)."""

    def __init__(self, origin: np.ndarray, ratio: np.ndarray, size: tuple[int, int]) -> None:
        self.origin = origin
        self.ratio = ratio
        self.size = size  # (w, h) in crop pixels


class _SGD:
    """torch.optim.SGD's update (momentum, L2 weight decay, dampening 0) in a few lines.

    torch.optim imports torch._dynamo on first use (~3 s here), which would dominate the
    first frame of a fresh process.
    """

    def __init__(self, groups: list[tuple[list[torch.Tensor], float]], momentum: float,
                 weight_decay: float) -> None:
        self.groups = groups
        self.momentum = momentum
        self.weight_decay = weight_decay
        self.buffers: dict[int, torch.Tensor] = {}

    def zero_grad(self) -> None:
        for params, _ in self.groups:
            for t in params:
                t.grad = None

    @torch.no_grad()
    def step(self) -> None:
        for params, lr in self.groups:
            for t in params:
                if t.grad is None:
                    continue
                d = t.grad.add(t, alpha=self.weight_decay) if self.weight_decay else t.grad
                buf = self.buffers.get(id(t))
                if buf is None:
                    buf = self.buffers[id(t)] = d.clone()
                else:
                    buf.mul_(self.momentum).add_(d)
                t.add_(buf, alpha=-lr)


class _Bank:
    """Per-frame feature entries in one preallocated ring (no big torch.cat per update)."""

    def __init__(self, n_slots: int, capacity: int, dim: int) -> None:
        self.data = torch.empty(n_slots, capacity, dim)
        self.flat = self.data.view(n_slots * capacity, dim)
        self.count = np.zeros(n_slots, dtype=np.int64)
        self.order: deque[int] = deque(maxlen=n_slots)  # slot ids, oldest first
        self.capacity = capacity
        self.next = 0

    def append(self, feats: torch.Tensor) -> None:
        slot = self.next % self.data.shape[0]
        n = min(len(feats), self.capacity)
        self.data[slot, :n] = feats[:n]
        self.count[slot] = n
        self.order.append(slot)
        self.next += 1

    def __len__(self) -> int:
        return len(self.order)

    def rows(self, last: int | None = None) -> torch.Tensor:
        """Flat row indices of the newest ``last`` entries (all if None)."""
        slots = list(self.order)[-last:] if last else list(self.order)
        return torch.from_numpy(np.concatenate(
            [s * self.capacity + np.arange(self.count[s]) for s in slots]))


class MDNetTracker(Tracker):
    """RT-MDNet tracker; the loss and weights come from the params (ours / rtmdnet / ablation)."""

    name = "ours"
    Params = MDNetParams

    def __init__(self, params: MDNetParams | None = None, seed: int = 0) -> None:
        super().__init__(params, seed)
        p: MDNetParams = self.params
        self.net = build_network(p)
        self.net.load_state_dict(shared_for(p.weights, p.init_seed, self.net, p.backbone_id),
                                 strict=False)
        self.fc_params = (list(self.net.fc4.parameters()) + list(self.net.fc5.parameters()))
        if p.channels_last:
            self.net = self.net.to(memory_format=torch.channels_last)

    # --- geometry --------------------------------------------------------------------------

    def _scene_box(self, boxes: np.ndarray, clamp: bool) -> np.ndarray:
        """Union of the samples padded by ``padding`` (spec 3.1), with the tracking clamps."""
        pad = (self.params.padding - 1.0) / 2.0
        x1 = (boxes[:, 0] - pad * boxes[:, 2]).min()
        y1 = (boxes[:, 1] - pad * boxes[:, 3]).min()
        x2 = (boxes[:, 0] + (1 + pad) * boxes[:, 2]).max()
        y2 = (boxes[:, 1] + (1 + pad) * boxes[:, 3]).max()
        box = np.array([x1, y1, x2 - x1, y2 - y1])
        if clamp:
            w_img, h_img = self.img_wh
            if box[0] > w_img:
                box[0] = w_img - 1
            if box[1] > h_img:
                box[1] = h_img - 1
            if box[0] + box[2] < 0:
                box[2] = -box[0] + 1
            if box[1] + box[3] < 0:
                box[3] = -box[1] + 1
        return box

    def _scene(self, scene_box: np.ndarray, target_wh: np.ndarray, jitter: float = 1.0,
               shift: tuple[float, float] = (0.0, 0.0)) -> _Scene:
        """Crop geometry putting the target at ``img_size * jitter`` pixels (anisotropic)."""
        p = self.params
        ratio = p.img_size * jitter / np.maximum(target_wh, 1e-6)
        want = scene_box[2:] * ratio
        q = max(1, int(p.crop_quantum))
        if q == 1:
            size = np.maximum(want.astype(int), 1)
            origin = scene_box[:2].copy()
        else:
            # a few fixed crop sizes: keep the union's centre, grow/shrink it to the size
            size = np.maximum(np.round(want / q).astype(int) * q, q)
            centre = scene_box[:2] + scene_box[2:] / 2
            origin = centre - size / ratio / 2
        origin = origin + np.asarray(shift)
        return _Scene(origin, ratio, (int(size[0]), int(size[1])))

    def _crop(self, image: np.ndarray, sc: _Scene) -> np.ndarray:
        """The scene resampled bilinearly; outside the frame is black (0)."""
        m = np.array([[1.0 / sc.ratio[0], 0.0, sc.origin[0]],
                      [0.0, 1.0 / sc.ratio[1], sc.origin[1]]])
        return cv2.warpAffine(image, m, sc.size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))

    def _to_tensor(self, crops: list[np.ndarray]) -> torch.Tensor:
        x = torch.from_numpy(np.stack(crops)).permute(0, 3, 1, 2).float()
        if self.params.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return x

    def _rois(self, boxes: np.ndarray, sc: _Scene) -> torch.Tensor:
        """Sample boxes -> RoIs in map-origin pixels (samples2maskroi, spec 3.2).

        The RoI spans the cells whose receptive field lies inside the padded box: centres
        from ``margin`` past its start to ``margin + 1`` before its end, shifted by the
        centre of cell 0 (VGG-M: margin = offset = 37 gives RT's ``[lo, hi - 75]``).
        """
        p = self.params
        pad = (p.padding - 1.0) / 2.0
        margin = (p.receptive_field - 1.0) / 2.0
        xy = boxes[:, :2] - sc.origin
        wh = boxes[:, 2:]
        lo = (xy - pad * wh) * sc.ratio + (margin - self.net.offset)
        hi = (xy + (1 + pad) * wh) * sc.ratio - (margin + self.net.offset + 1.0)
        hi = np.maximum(hi, lo + 1)
        return torch.from_numpy(np.concatenate([lo, hi], axis=1)).float()

    def _pool(self, fmap: torch.Tensor, boxes: np.ndarray, sc: _Scene) -> torch.Tensor:
        if len(boxes) == 0:
            return torch.zeros((0, self.net.in_dim))
        return roi_align_ada(fmap, self._rois(boxes, sc), 1.0 / self.net.stride,
                             adaptive=self.params.adaptive_align)

    @torch.no_grad()
    def _features(self, image: np.ndarray, sc: _Scene) -> torch.Tensor:
        return self._conv(self._to_tensor([self._crop(image, sc)]))

    def _conv(self, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bool(self.params.conv_bf16)):
            return self.net.features(x).float()

    # --- online learning -------------------------------------------------------------------

    def _make_optimizer(self, lr: float) -> _SGD:
        p = self.params
        groups = [(self.fc_params, lr),
                  ([self.net.branch_weight, self.net.branch_bias], lr * p.lr_mult_fc6)]
        return _SGD(groups, momentum=p.momentum, weight_decay=p.w_decay)

    def _autocast(self, mining: bool = False) -> torch.autocast:
        p = self.params
        on = bool(p.fc_bf16) or (mining and bool(p.mine_bf16))
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=on)

    def _loss(self, pos_logits: torch.Tensor, neg_logits: torch.Tensor) -> torch.Tensor:
        p = self.params
        if p.loss == "focal" and p.focal_online:
            return focal_loss(pos_logits, neg_logits, p.focal_gamma, p.focal_alpha,
                              p.focal_reduction)
        return binary_loss(pos_logits, neg_logits)

    def _index_stream(self, n: int, total: int) -> np.ndarray:
        """``total`` indices from concatenated shuffles of range(n) (RT's repeated perms)."""
        reps = -(-total // max(n, 1))
        return np.concatenate([self.rng.permutation(n) for _ in range(reps)])[:total]

    def _train(self, opt: _SGD, pos: torch.Tensor, neg: torch.Tensor,
               iters: int, pos_rows: torch.Tensor | None = None,
               neg_rows: torch.Tensor | None = None) -> None:
        """RT-MDNet's fine-tuning loop with hard-negative mining (spec 6.2 step 4).

        ``pos`` / ``neg`` are feature tables; ``*_rows`` restrict them to some rows (a bank's
        entries) without copying the table.
        """
        p = self.params
        n_pos = len(pos_rows) if pos_rows is not None else len(pos)
        n_neg = len(neg_rows) if neg_rows is not None else len(neg)
        if n_pos == 0 or n_neg == 0 or iters <= 0:
            return
        n_cand = max(p.batch_neg, p.batch_neg_cand)
        pos_idx = torch.from_numpy(self._index_stream(n_pos, iters * p.batch_pos))
        neg_idx = torch.from_numpy(self._index_stream(n_neg, iters * n_cand))
        if pos_rows is not None:
            pos_idx = pos_rows[pos_idx]
        if neg_rows is not None:
            neg_idx = neg_rows[neg_idx]
        params = self.fc_params + [self.net.branch_weight, self.net.branch_bias]
        for it in range(iters):
            pb = pos[pos_idx[it * p.batch_pos:(it + 1) * p.batch_pos]]
            cand = neg[neg_idx[it * n_cand:(it + 1) * n_cand]]
            if n_cand > p.batch_neg:
                self.net.eval()
                with torch.no_grad(), self._autocast(mining=True):
                    score = torch.cat([self.net.fc(cand[s:s + p.batch_test])[:, 1].float()
                                       for s in range(0, len(cand), p.batch_test)])
                nb = cand[torch.topk(score, min(p.batch_neg, len(cand))).indices]
            else:
                nb = cand
            self.net.train()
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bool(p.train_bf16)):
                logits = self.net.fc(torch.cat([pb, nb]))
            logits = logits.float()
            loss = self._loss(logits[:len(pb)], logits[len(pb):])
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, p.grad_clip)
            opt.step()
        self.net.eval()

    # --- first frame -----------------------------------------------------------------------

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        p = self.params
        torch.manual_seed(self.seed)
        self.rng = np.random.default_rng(self.seed)
        gen = torch.Generator().manual_seed(self.seed)
        self.net.reset_branches(1, generator=gen)
        self.net.eval()
        self.img_wh = (int(image.shape[1]), int(image.shape[0]))
        target = np.asarray(box, dtype=np.float64).reshape(4).copy()
        target[2:] = np.maximum(target[2:], 1.0)
        self.target = target
        wh = self.img_wh
        pos = gen_samples("gaussian", target, p.n_pos_init, self.rng, wh, p.trans_pos,
                          p.scale_pos, overlap=p.overlap_pos_init, min_size=p.sample_min_size)
        neg = gen_samples("uniform", target, p.n_neg_init, self.rng, wh, p.trans_neg_init,
                          p.scale_neg_init, p.aspect_neg_init, overlap=p.overlap_neg_init,
                          min_size=p.sample_min_size)
        neg = neg[self.rng.permutation(len(neg))]
        bb = gen_samples("uniform", target, p.n_bbreg, self.rng, wh, p.trans_bbreg,
                         p.scale_bbreg_gen, p.aspect_bbreg, overlap=p.overlap_bbreg,
                         scale_range=p.scale_bbreg, min_size=p.sample_min_size)
        scene_box = self._scene_box(neg, clamp=False)
        if p.jitter:
            j = p.jitter_scale_base
            jitters = [(1.0, (0.0, 0.0)), (1.0, (-p.jitter_shift_px, 0.0)),
                       (1.0, (0.0, -p.jitter_shift_px)), (j ** -1, (0.0, 0.0)),
                       (j, (0.0, 0.0)), (j ** -2, (0.0, 0.0)), (j ** 2, (0.0, 0.0))]
        else:
            jitters = [(1.0, (0.0, 0.0))]
        scenes = [self._scene(scene_box, target[2:], s, sh) for s, sh in jitters]
        # subsample (sample, jitter) pairs before extraction: 45k RoIs otherwise (spec 6.2)
        picks = {name: self._pick_pairs(len(arr), len(scenes), n)
                 for name, arr, n in (("pos", pos, p.n_pos_init), ("neg", neg, p.n_neg_init),
                                      ("bb", bb, p.n_bbreg))}
        feats: dict[str, list[torch.Tensor]] = {"pos": [], "neg": [], "bb": []}
        boxes_bb: list[np.ndarray] = []
        for k, sc in enumerate(scenes):
            fmap = self._features(image, sc)
            with torch.no_grad():
                for name, arr in (("pos", pos), ("neg", neg), ("bb", bb)):
                    sel = picks[name][1][picks[name][0] == k]
                    feats[name].append(self._pool(fmap, arr[sel], sc))
                    if name == "bb":
                        boxes_bb.append(arr[sel])
        rep = self._replicates(image, target) if p.n_replicates > 0 else None
        pos_f = torch.cat(feats["pos"] + ([rep[0]] if rep else []))
        neg_f = torch.cat(feats["neg"] + ([rep[1]] if rep else []))
        bb_f = torch.cat(feats["bb"] + ([rep[2]] if rep else []))
        bb_boxes = np.concatenate(boxes_bb + ([rep[3]] if rep else []))
        if len(bb_boxes) > p.n_bbreg:
            keep = self.rng.permutation(len(bb_boxes))[:p.n_bbreg]
            bb_f, bb_boxes = bb_f[torch.from_numpy(keep)], bb_boxes[keep]

        self.opt_init = self._make_optimizer(p.lr_init)
        self.opt_update = self._make_optimizer(p.lr_update)
        self._train(self.opt_init, pos_f, neg_f, p.maxiter_init)

        self.bbreg = BBoxRegressor(p.bbreg_ridge, p.overlap_bbreg, p.scale_bbreg)
        if p.bbreg and len(bb_boxes) > 1:
            self.bbreg.fit(bb_f, bb_boxes, target)

        dim = self.net.in_dim
        self.pos_mem = _Bank(p.n_frames_long, max(p.n_pos_update, p.n_pos_memory_init), dim)
        self.neg_mem = _Bank(p.n_frames_short, max(p.n_neg_update, p.n_neg_memory_init), dim)
        pi = torch.from_numpy(self.rng.permutation(len(pos_f))[:p.n_pos_memory_init])
        ni = torch.from_numpy(self.rng.permutation(len(neg_f))[:p.n_neg_memory_init])
        self.pos_mem.append(pos_f[pi])
        self.neg_mem.append(neg_f[ni])
        self.trans = p.trans_f
        self.frame_idx = 0
        self.n_fail = 0
        self.fail_run = 0  # consecutive failed frames up to now

    def _pick_pairs(self, n: int, n_scenes: int, want: int) -> tuple[np.ndarray, np.ndarray]:
        """(scene index, sample index) of ``want`` random (sample, scene) pairs."""
        total = n * n_scenes
        flat = self.rng.permutation(total)[:min(want, total)] if n_scenes > 1 else \
            np.arange(min(n, want))
        return flat // max(n, 1), flat % max(n, 1)

    def _replicates(self, image: np.ndarray, target: np.ndarray
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
        """RT's extra first-frame crops: shifted / scaled copies at one fixed size, batched."""
        p = self.params
        n = p.n_replicates
        size = int(p.img_size * p.replicate_pad)
        shift = np.clip(2 * self.rng.standard_normal((n, 2)), -p.replicate_shift_px,
                        p.replicate_shift_px)
        scale = p.replicate_scale_base ** np.clip(self.rng.standard_normal(n), -2, 2)
        centre = target[:2] + target[2:] / 2
        crops, scenes = [], []
        pos_l, neg_l, bb_l, bbox_l = [], [], [], []
        wh = self.img_wh
        for i in range(n):  # n small crops; the conv pass below is one batch
            span = target[2:] * p.replicate_pad * scale[i]
            sc = _Scene(centre + shift[i] - span / 2, np.array([size, size]) / span,
                        (size, size))
            scenes.append(sc)
            crops.append(self._crop(image, sc))
        with torch.no_grad():
            fmaps = self._conv(self._to_tensor(crops))
            for i, sc in enumerate(scenes):
                ps = gen_samples("gaussian", target, p.replicate_n_pos, self.rng, wh,
                                 p.trans_pos, p.scale_pos, overlap=p.overlap_pos_init,
                                 min_size=p.sample_min_size)
                ns = gen_samples("uniform", target, p.replicate_n_neg, self.rng, wh,
                                 p.replicate_trans_neg, p.scale_neg_init, p.aspect_neg_init,
                                 overlap=p.overlap_neg_init, min_size=p.sample_min_size)
                bs = gen_samples("uniform", target, p.replicate_n_bbreg, self.rng, wh,
                                 p.trans_bbreg, p.scale_bbreg_gen, p.aspect_bbreg,
                                 overlap=p.overlap_bbreg, scale_range=p.scale_bbreg,
                                 min_size=p.sample_min_size)
                fm = fmaps[i:i + 1]
                pos_l.append(self._pool(fm, ps, sc))
                neg_l.append(self._pool(fm, ns, sc))
                bb_l.append(self._pool(fm, bs, sc))
                bbox_l.append(bs)
        return torch.cat(pos_l), torch.cat(neg_l), torch.cat(bb_l), np.concatenate(bbox_l)

    # --- later frames ----------------------------------------------------------------------

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        p = self.params
        self.frame_idx += 1
        self.img_wh = (int(image.shape[1]), int(image.shape[0]))
        wh = self.img_wh
        cands = gen_samples("gaussian", self.target, p.n_samples, self.rng, wh, self.trans,
                            p.scale_f, valid=True, min_size=p.sample_min_size)
        sc = self._scene(self._scene_box(cands, clamp=True), self.target[2:])
        fmap = self._features(image, sc)
        with torch.inference_mode():
            feats = self._pool(fmap, cands, sc)
            with self._autocast():
                logits = self.net.fc(feats).float()
            scores = logits[:, 1] - logits[:, 0] if p.score_mode == "margin" else logits[:, 1]
        top = torch.topk(scores, p.top_k).indices.numpy()
        score = float(scores[top].mean())
        self.target = cands[top].mean(axis=0)
        success = score > p.success_thr
        self.n_fail += int(not success)
        self.fail_run = 0 if success else self.fail_run + 1
        self.trans = p.trans_f if success else p.trans_f_expand
        result = self.target.copy()
        if success and p.bbreg:
            result = self.bbreg.predict(feats[torch.from_numpy(top)], cands[top], wh).mean(0)

        if success and self.frame_idx % max(1, p.collect_interval) == 0:
            self._collect(image, fmap, sc, cands, feats)
        if not success:
            if (self.fail_run - 1) % max(1, p.fail_update_interval) == 0:
                # short-term update: recent positives only
                self._train(self.opt_update, self.pos_mem.flat, self.neg_mem.flat,
                            p.maxiter_update, self.pos_mem.rows(p.n_frames_short),
                            self.neg_mem.rows())
        elif self.frame_idx % p.long_interval == 0:  # long-term update
            self._train(self.opt_update, self.pos_mem.flat, self.neg_mem.flat,
                        p.maxiter_update, self.pos_mem.rows(), self.neg_mem.rows())
        return result, score

    def _collect(self, image: np.ndarray, fmap: torch.Tensor, sc: _Scene,
                 cands: np.ndarray, cand_feats: torch.Tensor) -> None:
        """Training samples around the new target (spec 6.3 step 5), per ``collect_mode``."""
        p = self.params
        wh = self.img_wh
        if p.collect_mode == "candidates":
            r = iou_one(cands, self.target)
            pos_i = np.flatnonzero((r >= p.overlap_pos_update[0]) & (r <= p.overlap_pos_update[1]))
            neg_i = np.flatnonzero((r >= p.overlap_neg_update[0]) & (r <= p.overlap_neg_update[1]))
            if len(pos_i) and len(neg_i):
                feats = cand_feats.clone()  # an inference tensor -> a normal one
                self.pos_mem.append(feats[torch.from_numpy(pos_i[:p.n_pos_update])])
                self.neg_mem.append(feats[torch.from_numpy(neg_i[:p.n_neg_update])])
            return
        trans_neg = p.trans_neg_map if p.collect_mode == "map" else p.trans_neg_update
        pos = gen_samples("gaussian", self.target, p.n_pos_update, self.rng, wh, p.trans_pos,
                          p.scale_pos, overlap=p.overlap_pos_update, min_size=p.sample_min_size)
        neg = gen_samples("uniform", self.target, p.n_neg_update, self.rng, wh, trans_neg,
                          p.scale_neg_update, overlap=p.overlap_neg_update,
                          min_size=p.sample_min_size)
        if len(pos) == 0 or len(neg) == 0:
            return
        if p.collect_mode == "scene":
            sc = self._scene(self._scene_box(neg, clamp=False), self.target[2:])
            fmap = self._features(image, sc)
        with torch.no_grad():
            both = self._pool(fmap, np.concatenate([pos, neg]), sc)
        self.pos_mem.append(both[:len(pos)])
        self.neg_mem.append(both[len(pos):])
