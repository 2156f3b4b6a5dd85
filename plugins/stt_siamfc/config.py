"""SiamFC's configuration: one frozen dataclass for tracking and offline training.

Kept free of torch so that importing the plugin (``stt-bench list trackers``) stays cheap.
Tracking defaults are those of the authors' SiamFC-3s code (Bertinetto et al. 2016; the same
numbers are in siamfc-pytorch): exemplar 127, search 255, context 0.5 (w + h), 3 scales of
step 1.0375, scale penalty 0.9745, scale damping 0.59, cosine window influence 0.176, score
upsampled x16 bicubic. The feature extractor is ours (frozen ImageNet MobileNetV2 blocks).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SiamFCParams"]


@dataclass(frozen=True)
class SiamFCParams:
    """SiamFC on frozen ImageNet MobileNetV2 features (see docs for the measured choices)."""

    # --- features and weights ------------------------------------------------------------
    #: shipped weights (``default``), ``identity`` (the untrained head: identity adjust
    #: layer, the default score scale/bias) or a path to a file the trainer wrote
    weights: str = "default"
    #: MobileNetV2 blocks kept (``features[:n]``): 7 = 32 channels, 11 = 64, 14 = 96.
    #: Untrained head on otb-sample (kernel 10): 11 -> 0.544 mean AUC, 14 -> 0.563
    backbone_blocks: int = 14
    #: output stride of the backbone (the later stride-2 blocks dilate instead); 8 is SiamFC's
    backbone_stride: int = 8
    #: the exemplar is cropped this many stride cells wider on every side and its feature map
    #: cut back to the centre, so the kernel's cells see real context instead of padding.
    #: Untrained head on otb-sample, 14 blocks, kernel 10: 2 -> 0.563, 4 -> 0.566 (11 blocks,
    #: kernel 16: 0 -> 0.277, 2 -> 0.363)
    exemplar_margin: int = 4
    #: kernel width in cells after the centre cut (None: the full 127-px exemplar's 16).
    #: Untrained head on otb-sample, 14 blocks: 8 -> 0.544, 10 -> 0.563, 12 -> 0.563,
    #: 16 -> 0.543 (11 blocks: 0.527, 0.544, 0.499, 0.363)
    kernel_cells: int | None = 10
    #: NHWC tensors: the 14-block backbone on three 255-px crops 1.4x faster on CPU
    channels_last: bool = True
    #: what runs the frozen backbone: ``torch``, ``onnxruntime`` (its ONNX export, cached on
    #: disk; needs the ``onnx`` extra) or ``auto`` (onnxruntime when installed). The head and
    #: the correlation stay in torch. 1080p on a shared 2-core machine: 7.5 -> 12.0 FPS at
    #: one thread, 1.9 -> 6.6 at two (docs/trackers.md); features equal to ~2e-6 of their
    #: scale but not bit-equal to torch's. The default is "auto" (ONNX Runtime where the
    #: onnx extra is installed): on the 6 test sequences (otb-sample, vot-sample's bag)
    #: the boxes of the two runtimes agree to IoU 1.0000 on every frame, the AUCs to 4 decimals
    backbone_runtime: str = "auto"

    # --- tracking (the authors' SiamFC-3s values) ------------------------------------------
    exemplar_size: int = 127
    instance_size: int = 255
    context: float = 0.5
    num_scales: int = 3
    scale_step: float = 1.0375
    scale_penalty: float = 0.9745
    scale_lr: float = 0.59
    window_influence: float = 0.176
    response_up: int = 16
    #: the search size is kept within [min, max] x its first-frame value (authors' code)
    min_scale: float = 0.2
    max_scale: float = 5.0
    #: fill outside the frame with the frame's mean colour (authors' code) instead of
    #: replicating the border
    mean_border: bool = True

    # --- offline training (stt-bench train --tracker siamfc) ----------------------------------
    #: pairs in the fixed pool whose frozen features are computed once
    train_pairs: int = 2000
    #: at most this many frames between exemplar and search frame (SiamFC: 100)
    train_max_gap: int = 100
    #: the search crop is centred this many search-image pixels (uniform, each axis) off the
    #: target, so that the score map's centre is not always the answer
    train_shift: float = 32.0
    #: random stretch of the search crop (SiamFC's RandomStretch)
    train_stretch: float = 0.05
    #: positive label radius in search-image pixels (SiamFC: 16, i.e. 2 cells at stride 8)
    train_radius: float = 16.0
    train_batch: int = 16
    train_lr: float = 1e-3
    train_weight_decay: float = 5e-4
    #: steps per epoch (``--epochs`` counts epochs)
    train_steps_per_epoch: int = 200
    train_epochs: int = 10
    #: more datasets whose sequences give pairs too (comma-separated NAME or NAME:ROOT)
    train_extra_datasets: str = "stt-stills"
    #: OTB-layout folder of real held-out sequences evaluated against the untrained head
    #: (empty: no evaluation)
    train_eval_root: str = ""
    train_eval_frames: int = 100
    #: evaluate every this many steps (and at the end)
    train_eval_every: int = 500
    train_ckpt_every_s: float = 60.0
    #: stop after this much training time (0: run all epochs)
    train_max_minutes: float = 0.0

    def __post_init__(self) -> None:
        checks = [
            ("backbone_blocks", 4 <= self.backbone_blocks <= 17, "in 4..17"),
            ("backbone_stride", self.backbone_stride in (4, 8, 16), "4, 8 or 16"),
            ("exemplar_margin", self.exemplar_margin >= 0, ">= 0"),
            ("kernel_cells", self.kernel_cells is None or self.kernel_cells >= 1, ">= 1"),
            # stt_backbones.runtime.RUNTIMES, spelled out: this module stays free of torch
            ("backbone_runtime", self.backbone_runtime in ("torch", "onnxruntime", "auto"),
             "torch, onnxruntime or auto"),
            ("exemplar_size", self.exemplar_size >= 15 and self.exemplar_size % 2 == 1,
             "odd and >= 15"),
            ("instance_size", self.instance_size > self.exemplar_size
             and self.instance_size % 2 == 1, "odd and > exemplar_size"),
            ("context", self.context >= 0.0, ">= 0"),
            ("num_scales", self.num_scales >= 1 and self.num_scales % 2 == 1, "odd and >= 1"),
            ("scale_step", self.scale_step >= 1.0, ">= 1"),
            ("scale_penalty", 0.0 < self.scale_penalty <= 1.0, "in (0, 1]"),
            ("scale_lr", 0.0 <= self.scale_lr <= 1.0, "in [0, 1]"),
            ("window_influence", 0.0 <= self.window_influence <= 1.0, "in [0, 1]"),
            ("response_up", self.response_up >= 1, ">= 1"),
            ("min_scale", 0.0 < self.min_scale <= 1.0 <= self.max_scale,
             "in (0, 1] with max_scale >= 1"),
            ("train_pairs", self.train_pairs >= 1, ">= 1"),
            ("train_max_gap", self.train_max_gap >= 0, ">= 0"),
            ("train_batch", self.train_batch >= 1, ">= 1"),
            ("train_lr", self.train_lr > 0.0, "> 0"),
            ("train_radius", self.train_radius > 0.0, "> 0"),
            ("train_steps_per_epoch", self.train_steps_per_epoch >= 1, ">= 1"),
            ("train_epochs", self.train_epochs >= 1, ">= 1"),
        ]
        for name, ok, want in checks:
            if not ok:
                raise ValueError(f"{name} must be {want}, got {getattr(self, name)!r}")
        if (self.instance_size - self.exemplar_size) % (2 * self.backbone_stride):
            raise ValueError(f"instance_size - exemplar_size must be a multiple of "
                             f"2 x backbone_stride = {2 * self.backbone_stride} (search and "
                             f"exemplar centres on the same cell grid), got "
                             f"{self.instance_size} - {self.exemplar_size}")

    @property
    def backbone_id(self) -> str:
        """What the adjust layer sits on, e.g. ``mobilenetv2-11-s8``."""
        return f"mobilenetv2-{self.backbone_blocks}-s{self.backbone_stride}"
