"""stt_mdnet offline multi-domain training on tiny in-memory sequences (fast)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import torch
from stt_mdnet.config import OursParams
from stt_mdnet.weights import load_shared, random_shared


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Training on a frozen backbone keeps feature maps under $STT_BENCH_CACHE: a test's own."""
    monkeypatch.setenv("STT_BENCH_CACHE", str(tmp_path / "cache"))


@dataclass
class _Seq:
    name: str
    images: list[np.ndarray]
    ground_truth: np.ndarray
    image_size: tuple[int, int] = (96, 72)
    meta: dict = field(default_factory=dict)

    def frame(self, i: int) -> np.ndarray:
        return self.images[i]


def _dataset(n_domains: int = 3, n_frames: int = 4) -> list[_Seq]:
    rng = np.random.default_rng(0)
    seqs = []
    for d in range(n_domains):
        colour = rng.uniform(0, 255, 3)
        images, boxes = [], []
        for i in range(n_frames):
            img = rng.uniform(60, 120, (72, 96, 3))
            x, y = 20 + 4 * i + d, 18 + 2 * i
            img[y:y + 20, x:x + 24] = colour
            images.append(img.astype(np.uint8))
            boxes.append([x, y, 24, 20])
        seqs.append(_Seq(f"dom{d}", images, np.asarray(boxes, dtype=float)))
    return seqs


def _params(**kw: object) -> OursParams:
    base = dict(weights="random", backbone="vggm", pre_batch_frames=2, pre_batch_pos=8,
                pre_batch_neg=16, pre_seqbatch=2, pre_lr=1e-3, pre_ckpt_every_s=1e9,
                pre_val_count=0)
    base.update(kw)
    return OursParams(**base)  # type: ignore[arg-type]


@pytest.mark.slow
def test_train_writes_weights_log_and_resumes(tmp_path: Path) -> None:
    from stt_mdnet.train import train

    torch.set_num_threads(1)
    out = tmp_path / "ours.pt"
    train(dataset=_dataset(), out=out, params=_params(), seed=0, epochs=2, resume=False,
          progress=False)
    for suffix in (".pt", ".ckpt", ".csv", ".loss.png", ".json"):
        assert out.with_suffix(suffix).exists(), suffix
    rows = out.with_suffix(".csv").read_text().splitlines()
    assert len(rows) == 1 + 6  # header + 2 cycles x 3 domains
    losses = [float(r.split(",")[3]) for r in rows[1:]]
    assert all(np.isfinite(losses))
    trained = load_shared(out)
    start = random_shared(0)
    assert not torch.allclose(trained["conv1.0.weight"], start["conv1.0.weight"], atol=1e-4)
    # resume continues the count where it stopped and appends to the log
    train(dataset=_dataset(), out=out, params=_params(), seed=0, epochs=3, resume=True,
          progress=False)
    rows = out.with_suffix(".csv").read_text().splitlines()
    assert len(rows) == 1 + 9
    assert [r.split(",")[0] for r in rows[-3:]] == ["7", "8", "9"]


def test_fc_only_training_keeps_conv(tmp_path: Path) -> None:
    from stt_mdnet.train import train

    out = tmp_path / "fc.pt"
    train(dataset=_dataset(2, 3), out=out, params=_params(pre_ft_layers="fc", loss="ce",
                                                          inst_alpha=0.1),
          seed=1, epochs=1, resume=False, progress=False)
    trained, start = load_shared(out), random_shared(0)
    # fp16 storage: equal to the start within half-precision rounding
    assert torch.allclose(trained["conv2.0.weight"], start["conv2.0.weight"], rtol=1e-3,
                          atol=1e-4)
    assert not torch.allclose(trained["fc4.0.weight"], start["fc4.0.weight"], atol=1e-5)


@pytest.mark.slow
def test_l2sp_keeps_the_shared_layers_near_their_start(tmp_path: Path) -> None:
    from stt_mdnet.train import train

    def moved(l2sp: float) -> float:
        out = tmp_path / f"l2sp{l2sp}.pt"
        train(dataset=_dataset(2, 3), out=out,
              params=_params(pre_ft_layers="fc", pre_lr=1e-2, pre_seqbatch=1, pre_l2sp=l2sp),
              seed=0, epochs=4, resume=False, progress=False)
        return float((load_shared(out)["fc4.0.weight"] - random_shared(0)["fc4.0.weight"])
                     .norm())

    free, pulled = moved(0.0), moved(50.0)
    # the same seed and batches: only the pull differs, and it holds fc4 much closer
    assert 0 < pulled < 0.5 * free
    with pytest.raises(ValueError, match="pre_l2sp must be >= 0"):
        _params(pre_l2sp=-1.0)


def test_training_on_the_imagenet_backbone_learns_fc_only(tmp_path: Path) -> None:
    from stt_mdnet.train import train
    from stt_mdnet.weights import WeightsError, build_network

    params = _params(backbone="mobilenetv2", backbone_blocks=7)
    out = tmp_path / "mnv2.pt"
    train(dataset=_dataset(2, 3), out=out, params=params, seed=0, epochs=1, resume=False,
          progress=False)
    net = build_network(params)
    saved = torch.load(out, weights_only=True)
    assert saved["backbone"] == "mobilenetv2-7-s8" == params.backbone_id
    assert set(saved["shared_layers"]) == set(net.shared_shapes())  # fc4-fc5 only
    trained = load_shared(out, net.shared_shapes(), params.backbone_id)
    start = random_shared(0, net)
    assert not torch.allclose(trained["fc4.0.weight"], start["fc4.0.weight"], atol=1e-5)
    # its feature maps were computed once, into the cache
    assert list((tmp_path / "cache" / "mdnet-features").rglob("*.npz"))
    # the frozen ImageNet blocks did not move (they are shared by every network)
    from stt_backbones import FrozenMobileNetV2

    fresh = FrozenMobileNetV2(7, 8, params.feat_scale)
    assert all(torch.equal(a, b) for a, b in
               zip(net.backbone.state_dict().values(), fresh.state_dict().values(),
                   strict=True))
    # a file trained on one backbone is refused by a tracker on another, naming both
    with pytest.raises(WeightsError, match="mobilenetv2-7-s8.*vggm"):
        load_shared(out)


@pytest.mark.slow
def test_train_evaluates_against_random_control(tmp_path: Path) -> None:
    import cv2
    from stt_mdnet.train import train

    seq = _dataset(1, 5)[0]
    root = tmp_path / "otb" / "Toy"
    (root / "img").mkdir(parents=True)
    for i, img in enumerate(seq.images):
        cv2.imwrite(str(root / "img" / f"{i + 1:04d}.jpg"), img[:, :, ::-1])
    (root / "groundtruth_rect.txt").write_text(
        "\n".join(",".join(str(int(v)) for v in b) for b in seq.ground_truth) + "\n")
    out = tmp_path / "ev.pt"
    # the OTB folder is also an extra training domain (NAME:ROOT), as a user's data would be
    params = _params(pre_eval_root=str(tmp_path / "otb"), pre_eval_every_s=1e9,
                     maxiter_init=3, n_neg_init=300, n_bbreg=50, maxiter_update=2,
                     pre_extra_datasets=f"otb:{tmp_path / 'otb'}", pre_eval_seeds="3-4")
    train(dataset=_dataset(2, 3), out=out, params=params, seed=0, epochs=1, resume=False,
          progress=False)
    import json

    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["domains"] == 3 and summary["iterations"] == 3
    rows = out.with_suffix(".eval.csv").read_text().splitlines()
    assert rows[0] == "elapsed_s,iteration,auc,control_auc"
    assert len(rows) == 1 + 2  # control (which is also the untrained start), final
    assert out.with_suffix(".best.pt").exists() and out.with_suffix(".eval.png").exists()
    # one row per (checkpoint, sequence, seed), for paired comparisons afterwards; each
    # evaluated checkpoint is kept beside the weights (k = domain iterations so far)
    runs = out.with_suffix(".eval_runs.csv").read_text().splitlines()
    assert runs[0] == "elapsed_s,iteration,weights,sequence,seed,auc"
    assert [r.split(",")[2:5] for r in runs[1:3]] == [["control", "Toy", "3"],
                                                       ["control", "Toy", "4"]]
    assert len(runs) == 1 + 2 * 2
    assert not (tmp_path / "ev.k0.pt").exists() and (tmp_path / "ev.k3.pt").exists()


def test_eval_seeds_are_checked_when_the_params_are_made() -> None:
    from stt_bench.contract.training import parse_seeds

    assert parse_seeds("100-102") == [100, 101, 102] and parse_seeds("1,5") == [1, 5]
    with pytest.raises(ValueError, match="pre_eval_seeds: expected seeds like"):
        _params(pre_eval_seeds="1-x")
