"""Latency and outputs of the frozen backbones under torch, ONNX Runtime and OpenVINO.

The backbones are the trackers' own: MDNet's MobileNetV2 (``OursParams``' blocks, stride and
feature scale, as ``stt_mdnet.weights.build_network`` builds it) and SiamFC's
(``stt_siamfc.network.build_backbone``), at the input shapes the trackers feed them: MDNet's
scene crops (multiples of ``crop_quantum`` = 16 px, one per frame, ~200-480 px) and the first
frame's 25 replicate crops of 192 px in one batch; SiamFC's exemplar crop (127 + 2 x 8 x
margin px) and its three 255-px search crops.

Runtimes are timed round-robin (each call of one runtime is followed by one of the next), so a
shared machine's load falls on all of them alike; the ratio is to plain torch in the same run.
"cpu" is process CPU time per call (all threads), less sensitive to the load than the wall time.
"first" is the first call of that shape (torch's oneDNN and the runtimes prime kernels per
shape). Max abs diff is against plain torch's output, also relative to its largest value.
OpenVINO runs the same ONNX file (compiled once, dynamic shapes), when it is installed.

    .venv/bin/python benchmarks/bench_backbone_runtime.py [--threads 2] [--calls 30]
        [--warmup 3] [--nets mdnet,siamfc] [--runtimes torch,torch-cl,onnxruntime,openvino]
        [--siamfc-otb ../shared/data/otb-sample/Crossing --siamfc-frames 60]

``--siamfc-otb`` adds the tracker itself: SiamFC (its default params, shipped head) at
1920x1080 with backbone_runtime torch and onnxruntime, stepped in lockstep, with FPS of
``update``, the CPU time per update, the AUC and how far the boxes are from torch's.
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from stt_backbones import FrozenMobileNetV2
from stt_backbones.runtime import export_onnx, frozen_runner, runtime_available

Runner = Callable[[torch.Tensor], torch.Tensor]


def load() -> str:
    try:
        out = subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout
        return out.strip().split("load average:")[-1].strip()
    except (OSError, subprocess.CalledProcessError):
        return ", ".join(f"{v:.2f}" for v in os.getloadavg())


def openvino_runner(module: torch.nn.Module, name: str, threads: int) -> Runner:
    import openvino as ov

    core = ov.Core()
    compiled = core.compile_model(core.read_model(str(export_onnx(module, name))), "CPU",
                                  {"INFERENCE_NUM_THREADS": threads,
                                   "PERFORMANCE_HINT": "LATENCY",
                                   "INFERENCE_PRECISION_HINT": "f32"})
    request = compiled.create_infer_request()

    def run(x: torch.Tensor) -> torch.Tensor:
        arr = np.ascontiguousarray(x.numpy())
        return torch.from_numpy(request.infer({0: arr})[0].copy())

    return run


def nets() -> dict[str, tuple[torch.nn.Module, list[tuple[str, tuple[int, ...]]]]]:
    from stt_mdnet.config import OursParams
    from stt_siamfc.config import SiamFCParams
    from stt_siamfc.network import build_backbone

    mp = OursParams()
    mdnet = FrozenMobileNetV2(mp.backbone_blocks, mp.backbone_stride, mp.feat_scale)
    sp = SiamFCParams()
    siam = build_backbone(sp.backbone_blocks, sp.backbone_stride, False)
    z = sp.exemplar_size + 2 * sp.backbone_stride * sp.exemplar_margin
    return {
        "mdnet": (mdnet, [(f"scene {s}", (1, 3, s, s)) for s in (208, 304, 400, 480)]
                  + [("scene 320x224", (1, 3, 224, 320)), ("replicates", (25, 3, 192, 192))]),
        "siamfc": (siam, [("exemplar", (1, 3, z, z)),
                          ("search x3", (sp.num_scales, 3, sp.instance_size,
                                         sp.instance_size))]),
    }


def otb_sequence(root: Path, frames: int, size: tuple[int, int]
                 ) -> tuple[list[np.ndarray], np.ndarray]:
    """The first ``frames`` frames of an OTB folder (the core loader's), resized to ``size``,
    with their ground truth scaled alike."""
    import cv2

    from stt_bench.datasets.otb import load_otb_folder

    seq = load_otb_folder(root)[0]
    n = min(frames, len(seq))
    images = [seq.frame(i) for i in range(n)]
    h, w = images[0].shape[:2]
    sx, sy = size[0] / w, size[1] / h
    images = [cv2.resize(im, size, interpolation=cv2.INTER_LINEAR) for im in images]
    gt = seq.ground_truth[:n] * [sx, sy, sx, sy] + [1 - sx, 1 - sy, 0, 0]  # 1-based pixels
    return images, gt


def siamfc_fps(root: Path, frames: int, runtimes: list[str]) -> None:
    """SiamFC at 1080p with each backbone runtime, the trackers stepped in lockstep (frame i
    of one, then of the next), so the machine's load falls on all alike."""
    import stt_bench
    from stt_bench.boxes import iou
    from stt_bench.evaluation import sequence_curves

    images, gt = otb_sequence(root, frames, (1920, 1080))
    trackers = {rt: stt_bench.load_tracker("siamfc", {"backbone_runtime": rt}, seed=0)
                for rt in runtimes}
    boxes: dict[str, list[np.ndarray]] = {rt: [gt[0]] for rt in runtimes}
    wall: dict[str, list[float]] = {rt: [] for rt in runtimes}
    cpu: dict[str, list[float]] = {rt: [] for rt in runtimes}
    for tr in trackers.values():
        tr.init(images[0], gt[0])
    for im in images[1:]:
        for rt, tr in trackers.items():
            t0, c0 = time.perf_counter(), time.process_time()
            box, _ = tr.update(im)
            wall[rt].append(time.perf_counter() - t0)
            cpu[rt].append(time.process_time() - c0)
            boxes[rt].append(np.asarray(box))
    print(f"\nsiamfc on {root.name}, {len(images)} frames at 1920x1080 (update only)")
    print(f"  {'runtime':<13}{'FPS':>7}{'median ms':>11}{'cpu ms':>8}{'AUC':>7}"
          f"{'IoU to torch (mean/min)':>25}")
    ref = np.array(boxes[runtimes[0]])
    for rt in runtimes:
        b = np.array(boxes[rt])
        auc = float(sequence_curves(b, gt, "otb")["success_auc"])
        agree = iou(b, ref)
        print(f"  {rt:<13}{len(wall[rt]) / sum(wall[rt]):>7.1f}{np.median(wall[rt]) * 1e3:>11.1f}"
              f"{np.median(cpu[rt]) * 1e3:>8.1f}{auc:>7.3f}"
              f"{f'{agree.mean():.3f} / {agree.min():.3f}':>25}")
    print(f"  (load now {load()})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--calls", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--nets", default="mdnet,siamfc")
    ap.add_argument("--runtimes", default="torch,torch-cl,onnxruntime,openvino")
    ap.add_argument("--siamfc-otb", type=Path, default=None, metavar="SEQUENCE_DIR",
                    help="also time siamfc at 1080p on this OTB sequence, torch vs onnxruntime")
    ap.add_argument("--siamfc-frames", type=int, default=60)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    start_load = load()
    print(f"torch {torch.__version__}, threads {args.threads}, load at start {start_load}")
    wanted = args.runtimes.split(",")
    for net_name, (module, shapes) in nets().items():
        if net_name not in args.nets.split(","):
            continue
        name = f"bench-{net_name}"
        runners: dict[str, Runner] = {}
        for rt in wanted:
            t0 = time.perf_counter()
            if rt == "torch":
                runners[rt] = frozen_runner(module, "torch")
            elif rt == "torch-cl":
                # a copy: the channels-last conversion must not change the plain one's weights
                runners[rt] = frozen_runner(copy.deepcopy(module), "torch", channels_last=True)
            elif rt == "onnxruntime" and runtime_available("onnxruntime"):
                runners[rt] = frozen_runner(module, "onnxruntime", name=name)
            elif rt == "openvino" and importlib.util.find_spec("openvino"):
                runners[rt] = openvino_runner(module, name, args.threads)
            else:
                print(f"  {rt}: not installed, skipped")
                continue
            print(f"{net_name}: {rt} ready in {(time.perf_counter() - t0) * 1e3:.0f} ms")
        print(f"\n{net_name} ({type(module).__name__}, stride {module.stride}, "
              f"{module.channels} ch)")
        print(f"  {'input':<16}{'runtime':<13}{'first':>8}{'median':>9}{'p95':>9}"
              f"{'ratio':>7}{'cpu':>8}{'max|diff|':>11}{'rel':>9}")
        for label, shape in shapes:
            x = torch.rand(shape, generator=torch.Generator().manual_seed(0)) * 255.0
            ref = runners["torch"](x) if "torch" in runners else None
            times: dict[str, list[float]] = {rt: [] for rt in runners}
            cpu: dict[str, list[float]] = {rt: [] for rt in runners}
            first: dict[str, float] = {}
            outs: dict[str, torch.Tensor] = {}
            for i in range(args.warmup + args.calls + 1):
                order = list(runners)
                order = order[i % len(order):] + order[:i % len(order)]  # rotate who goes first
                for rt in order:
                    t0, c0 = time.perf_counter(), time.process_time()
                    y = runners[rt](x)
                    dt, dc = time.perf_counter() - t0, time.process_time() - c0
                    if i == 0:
                        first[rt], outs[rt] = dt, y
                    elif i > args.warmup:
                        times[rt].append(dt)
                        cpu[rt].append(dc)
            base = float(np.median(times["torch"])) if "torch" in times else None
            for rt, ts in times.items():
                med, p95 = float(np.median(ts)), float(np.percentile(ts, 95))
                ratio = f"{med / base:.2f}" if base else "-"
                if ref is not None:
                    diff = float((outs[rt] - ref).abs().max())
                    rel = diff / max(float(ref.abs().max()), 1e-12)
                    d = f"{diff:>11.2e}{rel:>9.1e}"
                else:
                    d = ""
                print(f"  {label:<16}{rt:<13}{first[rt] * 1e3:>8.1f}{med * 1e3:>9.1f}"
                      f"{p95 * 1e3:>9.1f}{ratio:>7}{np.median(cpu[rt]) * 1e3:>8.1f}{d}")
            print(f"  (N x C x H x W = {' x '.join(map(str, shape))}; load now {load()})")
    if args.siamfc_otb is not None:
        siamfc_fps(args.siamfc_otb, args.siamfc_frames, ["torch", "onnxruntime"])
    end = load()
    quiet = max(float(v) for v in end.replace(",", " ").split()[:1] + start_load.replace(
        ",", " ").split()[:1]) < 0.3
    print(f"\nload at end {end}: "
          + ("quiet machine" if quiet else "NOT quiet (1-min load >= 0.3): figures are under "
             "contention; compare ratios within this run, not absolute times"))


if __name__ == "__main__":
    main()
