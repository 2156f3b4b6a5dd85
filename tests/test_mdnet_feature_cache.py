"""stt_mdnet offline training's feature cache (frozen backbone) and NaN ground-truth rows, on
tiny generated sequences (fast, deterministic)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from stt_mdnet.feature_cache import FeatureCache
from stt_mdnet.train import _Trainer, collect_domains, train

from tests.test_mdnet_train import _dataset, _params


def _run(tmp_path: Path, cache: FeatureCache | None | str, n: int = 6,
         **kw: object) -> tuple[_Trainer, list[float]]:
    torch.manual_seed(0)  # dropout masks
    kw.setdefault("pre_bank_slots", 0)  # the maps themselves (the bank: test_mdnet_bank.py)
    tr = _Trainer(collect_domains(_dataset()), tmp_path / "x.pt",
                  _params(pre_ft_layers="fc", **kw), 0, False, cache=cache)
    return tr, [tr.step_domain(k % 3)["loss"] for k in range(n)]


def test_cache_is_used_only_on_a_frozen_backbone(tmp_path: Path) -> None:
    torch.manual_seed(0)
    doms = collect_domains(_dataset())
    cache = FeatureCache(tmp_path)
    assert _Trainer(doms, tmp_path / "a.pt", _params(pre_ft_layers="fc"), 0, False,
                    cache=cache).cache is cache
    # conv layers that learn have no fixed features; and the parameter turns it off
    assert _Trainer(doms, tmp_path / "b.pt", _params(), 0, False, cache=cache).cache is None
    assert _Trainer(doms, tmp_path / "c.pt", _params(pre_ft_layers="fc",
                                                     pre_feature_cache=False),
                    0, False, cache=cache).cache is None


def test_cold_warm_and_memory_only_runs_give_the_same_losses(tmp_path: Path) -> None:
    cold_cache = FeatureCache(tmp_path / "c")
    _, cold = _run(tmp_path, cold_cache)
    assert cold_cache.misses > 0 and all(np.isfinite(cold))
    assert list((tmp_path / "c").rglob("*.npz"))
    warm_cache = FeatureCache(tmp_path / "c")
    _, warm = _run(tmp_path, warm_cache)
    assert warm_cache.misses == 0 and warm_cache.hits == cold_cache.misses
    _, memory = _run(tmp_path, FeatureCache(None))
    assert warm == cold == memory  # fp16 maps whether computed now or read back


def test_cached_map_is_the_direct_conv_pass_to_fp16(tmp_path: Path) -> None:
    tr, _ = _run(tmp_path, FeatureCache(tmp_path / "c"), n=1)
    dom = tr.domains[0]
    for level in (-2.0, 0.0, 2.0):
        entry = tr._scene_map(dom, 1, level)
        image = dom.frame(1)
        sc = tr.geo._scene(tr._cover(dom.boxes[1], (96, 72)), dom.boxes[1][2:],
                           tr.p.jitter_scale_base ** level)
        assert np.allclose(entry.origin, sc.origin) and entry.size == sc.size
        with torch.no_grad():
            direct = tr.geo._conv(tr.geo._to_tensor([tr.geo._crop(image, sc)]))
        cached = entry.fmap.float()
        assert cached.shape == direct.shape
        scale = float(direct.abs().max())
        assert float((cached - direct).abs().max()) <= 2e-3 * scale
        boxes = np.asarray([dom.boxes[1], dom.boxes[1] + [3, -2, 4, 2]])
        a = tr.geo._pool(cached, boxes, sc)
        b = tr.geo._pool(direct, boxes, sc)
        assert torch.allclose(a, b, rtol=2e-3, atol=2e-3 * scale)


def test_the_cover_scene_holds_every_sample(tmp_path: Path) -> None:
    from stt_mdnet.sampling import gen_samples

    tr, _ = _run(tmp_path, FeatureCache(None), n=0)
    p, rng = tr.p, np.random.default_rng(1)
    box, wh = np.array([40.0, 30.0, 24.0, 20.0]), (96, 72)
    cover = tr._cover(box, wh)
    neg = gen_samples("uniform", box, 2000, rng, wh, p.pre_trans_neg, p.pre_scale_neg,
                      p.pre_aspect)
    union = tr.geo._scene_box(neg, clamp=False)
    assert np.all(union[:2] >= cover[:2] - 1e-9)
    assert np.all(union[:2] + union[2:] <= cover[:2] + cover[2:] + 1e-9)
    assert np.all(union[2:] >= 0.9 * cover[2:])  # and not much larger than what is drawn


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty"])
def test_a_corrupt_entry_is_recomputed(tmp_path: Path, damage: str) -> None:
    _, first = _run(tmp_path, FeatureCache(tmp_path / "c"))
    files = sorted((tmp_path / "c").rglob("*.npz"))
    victim = files[0]
    data = victim.read_bytes()
    victim.write_bytes({"truncate": data[:len(data) // 2],
                        "garbage": data[:100] + b"\x00junk" * 50 + data[350:],
                        "empty": b""}[damage])
    cache = FeatureCache(tmp_path / "c")
    _, again = _run(tmp_path, cache)
    assert again == first
    assert cache.bad == 1 and cache.misses == 1
    assert victim.read_bytes() == data  # written again whole (same bytes: same map)
    assert not list((tmp_path / "c").rglob(".tmp-*"))


def _otb_folder(root: Path) -> Path:
    """One OTB-layout sequence of 6 frames whose rows 2 and 4 are NaN (out of view)."""
    seq = root / "seqA"
    (seq / "img").mkdir(parents=True)
    rng = np.random.default_rng(0)
    rows = []
    for i in range(6):
        img = rng.uniform(60, 120, (72, 96, 3)).astype(np.uint8)
        x, y = 20 + 3 * i, 18 + i
        img[y:y + 20, x:x + 24] = (200, 40, 40)
        cv2.imwrite(str(seq / "img" / f"{i + 1:04d}.jpg"), img)
        rows.append("NaN,NaN,NaN,NaN" if i in (2, 4) else f"{x},{y},24,20")
    (seq / "groundtruth_rect.txt").write_text("\n".join(rows) + "\n")
    return seq


def test_nan_rows_of_an_otb_folder_are_skipped(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    from stt_bench import load_dataset

    _otb_folder(tmp_path / "pool")
    dataset = load_dataset("otb", str(tmp_path / "pool"))
    seqs = list(dataset)
    assert len(seqs) == 1 and np.isnan(seqs[0].ground_truth[[2, 4]]).all()
    (dom,) = collect_domains(seqs)
    assert dom.usable.tolist() == [0, 1, 3, 5]
    assert dom.ident(0) and dom.ident(0) != dom.ident(1)  # a file's identity, no decoding
    monkeypatch.setenv("STT_BENCH_CACHE", str(tmp_path / "cache"))
    torch.set_num_threads(1)
    out = tmp_path / "w" / "ours.pt"
    train(dataset=dataset, out=out, params=_params(pre_ft_layers="fc", pre_batch_frames=4),
          seed=0, epochs=2, progress=False)
    rows = out.with_suffix(".csv").read_text().splitlines()[1:]
    assert len(rows) == 2 and all(np.isfinite(float(r.split(",")[3])) for r in rows)
    assert list((tmp_path / "cache" / "mdnet-features").rglob("*.npz"))
