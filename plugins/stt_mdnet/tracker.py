"""RT-MDNet online tracking (spec section 6) with the seed paper's losses.

Only the search region is ever cropped from the frame (cv2.warpAffine computes output pixels
only), so the cost does not grow with frame size. Features come from one conv pass per scene and
one vectorised RoIAlign per sample set; only fc4-fc6 learn online.

With ``online_update="deferred"`` the fine-tuning leaves the frame path: an update triggered on
frame t trains a copy of fc4-fc6 in a background thread on a snapshot of the sample memory and
lands (weights and momentum swapped in) at the start of frame t + ``update_delay`` (a
short-term update after a failed frame: t + ``fail_update_delay`` where that is set). Landing by
frame number, never by clock, keeps the boxes identical on every rerun and machine.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager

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

#: replicate crops per backbone pass in a background job (it can stop between passes)
REPLICATE_CHUNK = 5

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

    def buffers_in_order(self) -> list[torch.Tensor | None]:
        return [self.buffers.get(id(t)) for params, _ in self.groups for t in params]

    def fork(self, groups: list[tuple[list[torch.Tensor], float]]) -> _SGD:
        """The same optimiser on other tensors (a background copy), momentum cloned."""
        twin = _SGD(groups, self.momentum, self.weight_decay)
        flat = [t for params, _ in groups for t in params]
        for t, buf in zip(flat, self.buffers_in_order(), strict=True):
            if buf is not None:
                twin.buffers[id(t)] = buf.clone()
        return twin

    def adopt(self, twin: _SGD) -> None:
        """Take a background copy's momentum buffers for this optimiser's own tensors."""
        flat = [t for params, _ in self.groups for t in params]
        for t, buf in zip(flat, twin.buffers_in_order(), strict=True):
            if buf is not None:
                self.buffers[id(t)] = buf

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


class _NetHead:
    """The live network's fc4-fc6 as the fine-tuning loop sees it (the inline path)."""

    def __init__(self, net: torch.nn.Module, fc_params: list[torch.Tensor]) -> None:
        self.net = net
        self.params = fc_params + [net.branch_weight, net.branch_bias]

    def score(self, x: torch.Tensor) -> torch.Tensor:
        self.net.eval()
        return self.net.fc(x)

    def train_logits(self, x: torch.Tensor) -> torch.Tensor:
        self.net.train()
        return self.net.fc(x)

    def done(self) -> None:
        self.net.eval()


class _CopyHead:
    """A detached copy of fc4-fc6 that a background thread trains, with its own dropout
    stream (``generator``), so nothing it does touches the live network or global RNG."""

    def __init__(self, net: torch.nn.Module, generator: torch.Generator) -> None:
        lin4, lin5 = net.fc4[0], net.fc5[1]
        self.params = [t.detach().clone().requires_grad_(True) for t in (
            lin4.weight, lin4.bias, lin5.weight, lin5.bias, net.branch_weight, net.branch_bias)]
        self.generator = generator

    def _forward(self, x: torch.Tensor, drop: bool) -> torch.Tensor:
        w4, b4, w5, b5, bw, bb = self.params
        h = torch.relu(torch.nn.functional.linear(x, w4, b4))
        if drop:
            h = h * self._mask(h)
        h = torch.relu(torch.nn.functional.linear(h, w5, b5))
        if drop:
            h = h * self._mask(h)
        return h @ bw[0].t() + bb[0]

    def _mask(self, h: torch.Tensor) -> torch.Tensor:
        # dropout p = 0.5 as MDNet's, scaled by 1 / (1 - p)
        return (torch.rand(h.shape, generator=self.generator) >= 0.5).to(h.dtype) * 2.0

    def score(self, x: torch.Tensor) -> torch.Tensor:
        return self._forward(x, drop=False)

    def train_logits(self, x: torch.Tensor) -> torch.Tensor:
        return self._forward(x, drop=True)

    def done(self) -> None:
        pass

    @torch.no_grad()
    def load_into(self, net: torch.nn.Module) -> None:
        lin4, lin5 = net.fc4[0], net.fc5[1]
        for live, new in zip((lin4.weight, lin4.bias, lin5.weight, lin5.bias,
                              net.branch_weight, net.branch_bias), self.params, strict=True):
            live.copy_(new)


class _Job:
    """One background fine-tuning run of ``head`` with ``twin`` (a fork of ``opt``);
    ``wait`` joins it (and re-raises what it raised)."""

    def __init__(self, work: Callable[[_Job], None], asked_at: int, land_at: int, kind: str,
                 head: _CopyHead, twin: _SGD, opt: _SGD, reads_bank: bool = False) -> None:
        self.asked_at = asked_at  # the frame that asked for it
        self.land_at = land_at
        self.kind = kind
        self.head, self.twin, self.opt = head, twin, opt
        self.cpu_s = 0.0
        self.error: BaseException | None = None
        #: what the job hands over besides the head, run on the frame it lands (the first
        #: frame's job: its bounding-box regressor fitted on every scene's samples)
        self.on_land: list[Callable[[], None]] = []
        #: set once the job no longer reads the live sample memory (a job training on the
        #: memory, ``reads_bank``, gathers its rows first, in its own thread): the frame path
        #: waits for it before writing to the memory's ring
        self.gathered = threading.Event()
        #: set when the frame path has given up on the job (fail_cancels_*): it stops at
        #: its next step and its results are never used
        self.cancelled = threading.Event()
        if not reads_bank:
            self.gathered.set()
        self._work = work
        self.thread = threading.Thread(target=self._run, daemon=True, name=f"mdnet-{kind}")
        self.thread.start()

    def _run(self) -> None:
        torch.set_num_threads(1)  # per thread: the frame path keeps its own thread count
        start = time.thread_time()
        try:
            self._work(self)
        except BaseException as exc:  # noqa: BLE001 - re-raised on the frame it lands
            self.error = exc
        finally:
            self.gathered.set()  # a failed gather must not hold the frame path
            self.cpu_s = time.thread_time() - start

    def wait(self) -> None:
        self.thread.join()
        if self.error is not None:
            raise RuntimeError(f"background {self.kind} update failed: {self.error}") \
                from self.error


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
        self._backbone: Callable[[torch.Tensor], torch.Tensor] | None = None
        #: idle_backbone_threads in effect: the backbone runs in ONNX Runtime
        self._spare_threads = 0
        self._caller_threads = torch.get_num_threads()
        if p.backbone_runtime != "torch" and not self.net.is_vggm:
            from stt_backbones.runtime import frozen_runner, runtime_available

            def runner() -> Callable[[torch.Tensor], torch.Tensor]:
                # its session opens with the calling thread's count
                return frozen_runner(self.net.backbone, p.backbone_runtime,
                                     channels_last=bool(p.channels_last),
                                     name=f"mdnet-{p.backbone_id}")

            with self._threads(p.frame_threads):
                self._backbone = runner()
            # "onnxruntime" got here only if it is installed; "auto" picked it iff it is
            if p.idle_backbone_threads and runtime_available("onnxruntime"):
                self._spare_threads = p.idle_backbone_threads
                with self._threads(self._spare_threads):
                    runner()  # opens that session now: no frame pays for it
        self._job: _Job | None = None
        self._abandoned: list[_Job] = []  # jobs given up on, still finishing their step
        self._pending: str | None = None
        #: thread CPU seconds of the background updates since the last ``init``
        self.background_cpu_s = 0.0
        #: frame index (0 = the first frame) at which the last weight update landed
        self.weights_frame = 0

    def _frame_threads(self) -> AbstractContextManager[None]:
        """update on ``frame_threads``; the caller's own count (the runner's ``--threads``)
        is kept as the most a backbone pass may take."""
        self._caller_threads = torch.get_num_threads()
        return self._threads(self.params.frame_threads)

    def _backbone_threads(self) -> AbstractContextManager[None]:
        """A frame's backbone pass: ``idle_backbone_threads`` while no background job trains
        (the other core is then free), else the frame path's count. Jobs start only after
        the frame's features, so none can start during the pass."""
        busy = any(job.thread.is_alive() for job in self._unjoined_jobs())
        return self._threads(0 if busy else min(self._spare_threads, self._caller_threads))

    @staticmethod
    @contextmanager
    def _threads(want: int) -> Iterator[None]:
        """The caller's torch thread count set to ``want`` (0: left alone) for one call, then
        put back (torch's setting is per thread: a background job keeps its own one)."""
        before = torch.get_num_threads()
        if not want or want == before:
            yield
            return
        torch.set_num_threads(want)
        try:
            yield
        finally:
            torch.set_num_threads(before)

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
               shift: tuple[float, float] = (0.0, 0.0), max_px: int = 0) -> _Scene:
        """Crop geometry putting the target at ``img_size * jitter`` pixels (anisotropic);
        a crop over ``max_px`` pixels (when > 0) is scaled down to that area as a whole."""
        p = self.params
        ratio = p.img_size * jitter / np.maximum(target_wh, 1e-6)
        want = scene_box[2:] * ratio
        if max_px > 0 and want[0] * want[1] > max_px:
            shrink = float(np.sqrt(max_px / (want[0] * want[1])))
            ratio, want = ratio * shrink, want * shrink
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

    def _features(self, image: np.ndarray, sc: _Scene) -> torch.Tensor:
        """A scene's features on the frame path (a background job calls _crop_features)."""
        crop = self._crop(image, sc)
        with self._backbone_threads():
            return self._crop_features([crop])

    @torch.no_grad()
    def _crop_features(self, crops: list[np.ndarray]) -> torch.Tensor:
        """The frozen backbone on crops already cut (one batch)."""
        return self._conv(self._to_tensor(crops))

    def _conv(self, x: torch.Tensor) -> torch.Tensor:
        if self._backbone is not None:
            return self._backbone(x)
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

    @staticmethod
    def _index_stream(n: int, total: int, rng: np.random.Generator) -> np.ndarray:
        """``total`` indices from concatenated shuffles of range(n) (RT's repeated perms)."""
        reps = -(-total // max(n, 1))
        return np.concatenate([rng.permutation(n) for _ in range(reps)])[:total]

    # --- background updates (online_update="deferred") -------------------------------------

    def _defer(self, kind: str, opt: _SGD,
               tables: Callable[[_Job], tuple[torch.Tensor, torch.Tensor]], iters: int,
               land_after: int = 0, reads_bank: bool = False) -> None:
        """Start fine-tuning a copy of the head in the background on the positive / negative
        feature tables that ``tables(job)`` returns, first thing in the job (snapshots, the
        first frame's deferred feature passes, or the memory's rows gathered: ``reads_bank``
        says it reads the live sample memory, which the frame path then leaves alone until
        it is done). It lands at frame ``frame_idx + update_delay`` (scaled by its iterations
        against maxiter_update), or ``land_after`` frames on where that is given."""
        p = self.params
        rng = np.random.default_rng(int(self.rng.integers(2 ** 63)))
        gen = torch.Generator().manual_seed(int(self.rng.integers(2 ** 63)))
        head = _CopyHead(self.net, gen)
        # the optimiser's groups are (fc4 + fc5, lr) and (fc6, lr * lr_mult_fc6), in that order
        twin = opt.fork([(head.params[:4], opt.groups[0][1]), (head.params[4:], opt.groups[1][1])])

        def work(job: _Job) -> None:
            pos, neg = tables(job)
            job.gathered.set()
            self._train(twin, pos, neg, iters, head=head, rng=rng, stop=job.cancelled)

        # a job lands update_delay frames after it was asked for per maxiter_update
        # iterations it runs: the first frame's longer rest gets proportionally longer
        delay = max(1, math.ceil(p.update_delay * iters / max(1, p.maxiter_update)))
        if kind == "short" and p.fail_update_delay:  # the target is lost: relearn sooner
            delay = p.fail_update_delay
        if kind == "long" and p.long_update_delay:  # a refresh: no frame is waiting for it
            delay = p.long_update_delay
        if land_after:
            delay = land_after
        self._job = _Job(work, self.frame_idx, self.frame_idx + delay, kind, head, twin, opt,
                         reads_bank)

    def _request(self, kind: str) -> None:
        """A long- or short-term update is due: start it now, or once the one in flight lands
        (a short-term request wins: the target was lost)."""
        if self._job is None:
            self._start(kind)
            return
        p = self.params
        if kind == "short" and ((self._job.kind == "init" and p.fail_cancels_init)
                                or (self._job.kind == "long" and p.fail_cancels_long)):
            self._abandon()  # relearn now from the head the frames score with
            self._pending = None
            self._start(kind)
            return
        if kind == "short" and p.fail_update_delay and p.fail_update_forward:
            # what is in flight lands early, then the short-term update runs
            soon = self.frame_idx + p.fail_update_delay
            self._job.land_at = min(self._job.land_at, soon)
        elif kind == "short" and self._job.kind == "long" and p.long_update_delay:
            # the target is lost: a long-term refresh in flight lands when an update_delay
            # job would have, not later, so the short-term one is not held back by it
            soon = max(self.frame_idx + 1, self._job.asked_at + p.update_delay)
            self._job.land_at = min(self._job.land_at, soon)
        if self._pending != "short":
            self._pending = kind

    def _fine_tune(self, kind: str) -> None:
        """A short-term ("short": the last n_frames_short positives) or long-term ("long")
        update: inline, or requested from the background under online_update=deferred."""
        p = self.params
        if p.online_update == "deferred":
            self._request(kind)
            return
        self._train(self.opt_update, self.pos_mem.flat, self.neg_mem.flat, p.maxiter_update,
                    *self._update_rows(kind))
        self.weights_frame = self.frame_idx

    def _update_rows(self, kind: str) -> tuple[torch.Tensor, torch.Tensor]:
        """The memory rows an update trains on: a short-term one only the last n_frames_short
        frames' positives, a long-term one all of them; every kept negative either way."""
        last = self.params.n_frames_short if kind == "short" else None
        return self.pos_mem.rows(last), self.neg_mem.rows()

    def _start(self, kind: str) -> None:
        pos_rows, neg_rows = self._update_rows(kind)  # chosen now: the ring moves on
        pos_flat, neg_flat = self.pos_mem.flat, self.neg_mem.flat

        def gather(job: _Job) -> tuple[torch.Tensor, torch.Tensor]:
            # in the job's thread (~5-10 ms of copying off the frame path); the next
            # _collect waits for it before overwriting a slot
            return pos_flat[pos_rows], neg_flat[neg_rows]

        p = self.params
        iters = p.fail_update_iters if kind == "short" and p.fail_update_iters \
            else p.maxiter_update
        self._defer(kind, self.opt_update, gather, iters, reads_bank=True)

    def _land(self) -> None:
        """Swap in the background job's weights when its frame has come (waiting if the job
        is late: the frame, not the clock, decides what the head is)."""
        job = self._job
        if job is None or job.land_at > self.frame_idx:
            return
        job.wait()
        self._job = None
        self.background_cpu_s += job.cpu_s
        job.head.load_into(self.net)
        job.opt.adopt(job.twin)
        for hand_over in job.on_land:
            hand_over()
        self.weights_frame = self.frame_idx
        if self._pending is not None:
            kind, self._pending = self._pending, None
            self._start(kind)

    def _abandon(self) -> None:
        """Give up on the job in flight without waiting for it: it stops at its next step
        (joined, and its CPU counted, at ``close`` or the next ``init``)."""
        assert self._job is not None
        self._job.cancelled.set()
        self._abandoned.append(self._job)
        self._job = None

    def _unjoined_jobs(self) -> list[_Job]:
        """Jobs not joined yet: the one in flight and those given up on."""
        return ([self._job] if self._job is not None else []) + self._abandoned

    def _drop_job(self) -> None:
        """Wait for a job in flight and discard it (a re-``init`` or ``close``)."""
        for job in self._unjoined_jobs():
            job.thread.join()
            self.background_cpu_s += job.cpu_s
        self._job = None
        self._abandoned = []
        self._pending = None

    def close(self) -> None:
        self._drop_job()

    def _train(self, opt: _SGD, pos: torch.Tensor, neg: torch.Tensor,
               iters: int, pos_rows: torch.Tensor | None = None,
               neg_rows: torch.Tensor | None = None, *,
               head: _NetHead | _CopyHead | None = None,
               rng: np.random.Generator | None = None,
               stop: threading.Event | None = None) -> None:
        """RT-MDNet's fine-tuning loop with hard-negative mining (spec 6.2 step 4).

        ``pos`` / ``neg`` are feature tables; ``*_rows`` restrict them to some rows (a bank's
        entries) without copying the table. ``head`` / ``rng`` default to the live network and
        the tracker's stream (a background job passes its own copies).
        """
        p = self.params
        head = head if head is not None else _NetHead(self.net, self.fc_params)
        rng = rng if rng is not None else self.rng
        n_pos = len(pos_rows) if pos_rows is not None else len(pos)
        n_neg = len(neg_rows) if neg_rows is not None else len(neg)
        if n_pos == 0 or n_neg == 0 or iters <= 0:
            return
        n_cand = max(p.batch_neg, p.batch_neg_cand)
        pos_idx = torch.from_numpy(self._index_stream(n_pos, iters * p.batch_pos, rng))
        neg_idx = torch.from_numpy(self._index_stream(n_neg, iters * n_cand, rng))
        if pos_rows is not None:
            pos_idx = pos_rows[pos_idx]
        if neg_rows is not None:
            neg_idx = neg_rows[neg_idx]
        params = head.params
        for it in range(iters):
            if stop is not None and stop.is_set():
                return
            pb = pos[pos_idx[it * p.batch_pos:(it + 1) * p.batch_pos]]
            cand = neg[neg_idx[it * n_cand:(it + 1) * n_cand]]
            if n_cand > p.batch_neg:
                with torch.no_grad(), self._autocast(mining=True):
                    score = torch.cat([head.score(cand[s:s + p.batch_test])[:, 1].float()
                                       for s in range(0, len(cand), p.batch_test)])
                nb = cand[torch.topk(score, min(p.batch_neg, len(cand))).indices]
            else:
                nb = cand
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bool(p.train_bf16)):
                logits = head.train_logits(torch.cat([pb, nb]))
            logits = logits.float()
            loss = self._loss(logits[:len(pb)], logits[len(pb):])
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, p.grad_clip)
            opt.step()
        head.done()

    # --- first frame -----------------------------------------------------------------------

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        p = self.params
        self._caller_threads = torch.get_num_threads()
        threads = min(p.init_threads, self._caller_threads) if p.init_threads \
            else p.frame_threads
        with self._threads(threads):
            self._init(image, box)

    def _init(self, image: np.ndarray, box: np.ndarray) -> None:
        p = self.params
        self._drop_job()
        self.background_cpu_s = 0.0
        self.weights_frame = 0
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
        self.opt_init = self._make_optimizer(p.lr_init)
        self.opt_update = self._make_optimizer(p.lr_update)
        later = min(max(0, p.init_deferred_iters), p.maxiter_init) \
            if p.online_update == "deferred" else 0
        samples = {"pos": pos, "neg": neg, "bb": bb}
        self.bbreg = BBoxRegressor(p.bbreg_ridge, p.overlap_bbreg, p.scale_bbreg)
        if later and p.init_deferred_scenes:
            pos_f, neg_f = self._init_split(image, target, scenes, samples, picks, later)
        else:
            parts = [self._scene_samples(self._features(image, sc), sc, k, samples, picks)
                     for k, sc in enumerate(scenes)]
            rep = self._replicates(image, target) if p.n_replicates > 0 else None
            pos_f, neg_f, bb_f, bb_boxes = self._join(parts, rep)
            if len(bb_boxes) > p.n_bbreg:
                keep = self.rng.permutation(len(bb_boxes))[:p.n_bbreg]
                bb_f, bb_boxes = bb_f[torch.from_numpy(keep)], bb_boxes[keep]
            self._fit_fc6(pos_f, neg_f)
            self._train(self.opt_init, pos_f, neg_f, p.maxiter_init - later)
            self.frame_idx = 0
            if later:  # the rest of the first frame's training, off the frame path
                self._defer("init", self.opt_init, lambda job: (pos_f, neg_f), later)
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
        self.n_fail = 0
        self.fail_run = 0  # consecutive failed frames up to now

    @torch.no_grad()
    def _fit_fc6(self, pos: torch.Tensor, neg: torch.Tensor) -> None:
        """``init_fc6=ridge``: fc6 from a class-balanced ridge regression of +1 (positives)
        and -1 (negatives) on the first frame's fc5 features, split as +-f / 2 over the two
        logits so that the positive logit (the tracker's score) is f / 2."""
        p = self.params
        if p.init_fc6 != "ridge" or len(pos) == 0 or len(neg) == 0:
            return
        self.net.eval()
        h = self.net.fc5(self.net.fc4(torch.cat([pos, neg]))).double()
        h = torch.cat([h, torch.ones(len(h), 1, dtype=h.dtype)], dim=1)  # a bias column
        y = torch.cat([torch.ones(len(pos)), -torch.ones(len(neg))]).double()
        w = torch.cat([torch.full((len(pos),), 0.5 / len(pos)),
                       torch.full((len(neg),), 0.5 / len(neg))]).double()
        gram = h.t() @ (h * w[:, None])
        penalty = torch.eye(len(gram), dtype=h.dtype) * (
            p.init_ridge * float(gram.diagonal()[:-1].mean()))
        penalty[-1, -1] = 0.0  # the bias is not shrunk
        coef = torch.linalg.solve(gram + penalty, h.t() @ (w * y))
        f = coef.float() / 2.0
        self.net.branch_weight[0, 1] = f[:-1]
        self.net.branch_weight[0, 0] = -f[:-1]
        self.net.branch_bias[0, 1] = f[-1]
        self.net.branch_bias[0, 0] = -f[-1]

    def _pick_pairs(self, n: int, n_scenes: int, want: int) -> tuple[np.ndarray, np.ndarray]:
        """(scene index, sample index) of ``want`` random (sample, scene) pairs."""
        total = n * n_scenes
        flat = self.rng.permutation(total)[:min(want, total)] if n_scenes > 1 else \
            np.arange(min(n, want))
        return flat // max(n, 1), flat % max(n, 1)

    @torch.no_grad()
    def _scene_samples(self, fmap: torch.Tensor, sc: _Scene, k: int,
                       samples: dict[str, np.ndarray],
                       picks: dict[str, tuple[np.ndarray, np.ndarray]]
                       ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
        """Features of the first frame's (sample, scene) pairs that fell on scene ``k``:
        positives, negatives, regression samples and those samples' boxes."""
        sel = {name: picks[name][1][picks[name][0] == k] for name in samples}
        out = [self._pool(fmap, samples[name][sel[name]], sc) for name in ("pos", "neg", "bb")]
        return out[0], out[1], out[2], samples["bb"][sel["bb"]]

    @staticmethod
    def _join(parts: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]],
              rep: tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray] | None
              ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
        """The per-scene sample sets (and the replicates' last) as one set each."""
        every = parts + ([rep] if rep else [])
        return (torch.cat([e[0] for e in every]), torch.cat([e[1] for e in every]),
                torch.cat([e[2] for e in every]), np.concatenate([e[3] for e in every]))

    def _init_split(self, image: np.ndarray, target: np.ndarray, scenes: list[_Scene],
                    samples: dict[str, np.ndarray],
                    picks: dict[str, tuple[np.ndarray, np.ndarray]], later: int
                    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The first frame with its feature passes split (``init_deferred_scenes``): the
        plain scene's samples are pooled, trained on and fitted inline; the jittered scenes
        and the replicate crops (cropped here, so the job never holds the frame) are run
        through the backbone by the background job, which then trains ``later`` iterations
        on every sample and refits the box regressor, both landing together. Returns the
        inline positive / negative tables (the sample memory starts from them)."""
        p = self.params
        crops = [self._crop(image, sc) for sc in scenes]
        plan = self._replicate_plan(image, target) if p.n_replicates > 0 else None
        with self._backbone_threads():
            fmap0 = self._crop_features(crops[:1])
        first = self._scene_samples(fmap0, scenes[0], 0, samples, picks)
        pos0, neg0, bb0, bb_boxes0 = first
        self._fit_fc6(pos0, neg0)
        self._train(self.opt_init, pos0, neg0, p.maxiter_init - later)
        if p.bbreg and len(bb_boxes0) > 1:
            self.bbreg.fit(bb0, bb_boxes0, target)
        sub_rng = np.random.default_rng(int(self.rng.integers(2 ** 63)))

        def prepare(job: _Job) -> tuple[torch.Tensor, torch.Tensor]:
            parts = [first]
            for k, (crop, sc) in enumerate(zip(crops, scenes, strict=True)):
                if k and not job.cancelled.is_set():  # given up on: no more passes
                    fmap = self._crop_features([crop])
                    parts.append(self._scene_samples(fmap, sc, k, samples, picks))
            # given up on during the scenes, this passes no replicate chunk at all
            rep = self._replicate_features(plan, job.cancelled) if plan is not None else None
            if job.cancelled.is_set():
                return pos0[:0], neg0[:0]  # train on nothing, land nothing
            pos_f, neg_f, bb_f, bb_boxes = self._join(parts, rep)
            if len(bb_boxes) > p.n_bbreg:
                keep = sub_rng.permutation(len(bb_boxes))[:p.n_bbreg]
                bb_f, bb_boxes = bb_f[torch.from_numpy(keep)], bb_boxes[keep]
            if p.bbreg and len(bb_boxes) > 1:
                reg = BBoxRegressor(p.bbreg_ridge, p.overlap_bbreg, p.scale_bbreg)
                reg.fit(bb_f, bb_boxes, target)
                job.on_land.append(lambda: setattr(self, "bbreg", reg))
            return pos_f, neg_f

        self.frame_idx = 0
        self._defer("init", self.opt_init, prepare, later, land_after=p.init_update_delay)
        return pos0, neg0

    def _replicates(self, image: np.ndarray, target: np.ndarray
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
        """RT's extra first-frame crops: shifted / scaled copies at one fixed size, batched."""
        return self._replicate_features(self._replicate_plan(image, target))

    def _replicate_plan(self, image: np.ndarray, target: np.ndarray
                        ) -> tuple[list[np.ndarray], list[_Scene], list[np.ndarray],
                                   list[np.ndarray], list[np.ndarray]]:
        """The replicates' crops, scenes and (pos, neg, regression) sample boxes: every draw
        from the tracker's stream, in RT's order; no backbone pass."""
        p = self.params
        n = p.n_replicates
        size = int(p.img_size * p.replicate_pad)
        shift = np.clip(2 * self.rng.standard_normal((n, 2)), -p.replicate_shift_px,
                        p.replicate_shift_px)
        scale = p.replicate_scale_base ** np.clip(self.rng.standard_normal(n), -2, 2)
        centre = target[:2] + target[2:] / 2
        crops, scenes = [], []
        pos_l, neg_l, bb_l = [], [], []
        wh = self.img_wh
        for i in range(n):  # n small crops; the conv pass is one batch
            span = target[2:] * p.replicate_pad * scale[i]
            sc = _Scene(centre + shift[i] - span / 2, np.array([size, size]) / span,
                        (size, size))
            scenes.append(sc)
            crops.append(self._crop(image, sc))
        for _ in range(n):
            pos_l.append(gen_samples("gaussian", target, p.replicate_n_pos, self.rng, wh,
                                     p.trans_pos, p.scale_pos, overlap=p.overlap_pos_init,
                                     min_size=p.sample_min_size))
            neg_l.append(gen_samples("uniform", target, p.replicate_n_neg, self.rng, wh,
                                     p.replicate_trans_neg, p.scale_neg_init,
                                     p.aspect_neg_init, overlap=p.overlap_neg_init,
                                     min_size=p.sample_min_size))
            bb_l.append(gen_samples("uniform", target, p.replicate_n_bbreg, self.rng, wh,
                                    p.trans_bbreg, p.scale_bbreg_gen, p.aspect_bbreg,
                                    overlap=p.overlap_bbreg, scale_range=p.scale_bbreg,
                                    min_size=p.sample_min_size))
        return crops, scenes, pos_l, neg_l, bb_l

    @torch.no_grad()
    def _replicate_features(self, plan: tuple[list[np.ndarray], list[_Scene],
                                              list[np.ndarray], list[np.ndarray],
                                              list[np.ndarray]],
                            stop: threading.Event | None = None
                            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, np.ndarray]:
        """The replicates' features: batched backbone passes, then each crop's samples.

        A background job (``stop`` given) passes REPLICATE_CHUNK crops at a time and stops
        between passes once given up on: the 25 crops in one pass were ~90 ms of a core that
        a cancelled job kept from the frames after it (the outputs are the same bits).
        """
        crops, scenes, pos_l, neg_l, bb_l = plan
        if stop is None:
            fmaps = self._crop_features(crops)
        else:
            chunks = []
            for s in range(0, len(crops), REPLICATE_CHUNK):
                if stop.is_set():  # empty: the job checks ``stop`` and drops them
                    return torch.zeros(0), torch.zeros(0), torch.zeros(0), np.zeros((0, 4))
                chunks.append(self._crop_features(crops[s:s + REPLICATE_CHUNK]))
            fmaps = torch.cat(chunks)
        pooled: list[list[torch.Tensor]] = [[], [], []]
        for i, sc in enumerate(scenes):
            fm = fmaps[i:i + 1]
            for out, boxes in zip(pooled, (pos_l[i], neg_l[i], bb_l[i]), strict=True):
                out.append(self._pool(fm, boxes, sc))
        return (torch.cat(pooled[0]), torch.cat(pooled[1]), torch.cat(pooled[2]),
                np.concatenate(bb_l))

    # --- later frames ----------------------------------------------------------------------

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        with self._frame_threads():
            return self._update(image)

    def _update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        p = self.params
        self.frame_idx += 1
        self.img_wh = (int(image.shape[1]), int(image.shape[0]))
        wh = self.img_wh
        cands = gen_samples("gaussian", self.target, p.n_samples, self.rng, wh, self.trans,
                            p.scale_f, valid=True, min_size=p.sample_min_size)
        sc = self._scene(self._scene_box(cands, clamp=True), self.target[2:],
                         max_px=p.scene_max_px)
        fmap = self._features(image, sc)
        with torch.inference_mode():
            feats = self._pool(fmap, cands, sc)
        # a job landing now is joined only here, where its head is first needed: it has
        # had this frame's crop and backbone pass (on the frame path's core) to finish
        self._land()
        with torch.inference_mode():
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
                self._fine_tune("short")  # short-term update: recent positives only
        elif self.frame_idx % p.long_interval == 0:
            self._fine_tune("long")
        return result, score

    def _collect(self, image: np.ndarray, fmap: torch.Tensor, sc: _Scene,
                 cands: np.ndarray, cand_feats: torch.Tensor) -> None:
        """Training samples around the new target (spec 6.3 step 5), per ``collect_mode``."""
        p = self.params
        wh = self.img_wh
        if self._job is not None:
            self._job.gathered.wait()  # a job still copying the memory's rows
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
