"""stt_mdnet: RoIAlign, losses, weights and configuration (fast, no ../shared)."""

from __future__ import annotations

import math
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest
import torch
from stt_mdnet.config import MDNetParams, OursNoInstParams, OursParams, RTMDNetParams
from stt_mdnet.losses import binary_loss, focal_loss, instance_loss
from stt_mdnet.network import SHARED_SHAPES, MDNet, roi_align_ada, roi_align_reference
from stt_mdnet.weights import WeightsError, load_shared, random_shared, save_weights

from stt_bench.contract.tracker import ParameterError, TrackerSpec, build_params


def _rois(rng: np.random.Generator, n: int, size: float) -> torch.Tensor:
    """RoIs of many sizes, some partly or wholly outside the map, some collapsed (x2 = x1+1)."""
    x1 = rng.uniform(-30, size, n)
    y1 = rng.uniform(-30, size, n)
    w = rng.choice([1.0, 5.0, 40.0, 90.0, 200.0], n) * rng.uniform(0.8, 1.2, n)
    h = rng.choice([1.0, 5.0, 40.0, 90.0, 200.0], n) * rng.uniform(0.8, 1.2, n)
    return torch.tensor(np.stack([x1, y1, x1 + w, y1 + h], 1), dtype=torch.float32)


def test_roi_align_matches_direct_reference() -> None:
    rng = np.random.default_rng(0)
    feat = torch.tensor(rng.standard_normal((1, 6, 13, 11)), dtype=torch.float32)
    rois = _rois(rng, 40, 100.0)
    fast = roi_align_ada(feat, rois)
    ref = roi_align_reference(feat, rois)
    assert fast.shape == (40, 6 * 9)
    assert torch.allclose(fast.double(), ref, atol=1e-5)
    # some RoIs use tap strides > 1 and some lie outside, so both code paths are covered
    assert (ref == 0).all(dim=1).any()


def test_roi_align_gradient_matches_reference() -> None:
    rng = np.random.default_rng(1)
    feat = torch.tensor(rng.standard_normal((1, 3, 9, 9)), requires_grad=True)
    rois = _rois(rng, 6, 60.0)
    weight = torch.tensor(rng.standard_normal((6, 27)))
    (roi_align_ada(feat.float(), rois).double() * weight).sum().backward()
    g_fast = feat.grad.clone()
    feat.grad = None
    (roi_align_reference(feat, rois) * weight).sum().backward()
    assert torch.allclose(g_fast, feat.grad, atol=1e-5)


def test_roi_align_batched_maps() -> None:
    rng = np.random.default_rng(2)
    feat = torch.tensor(rng.standard_normal((3, 4, 10, 10)), dtype=torch.float32)
    rois = _rois(rng, 9, 70.0)
    bidx = torch.tensor([0, 1, 2] * 3)
    out = roi_align_ada(feat, rois, batch_index=bidx)
    for i in range(9):
        one = roi_align_ada(feat[bidx[i]], rois[i:i + 1])
        assert torch.allclose(out[i:i + 1], one, atol=1e-6)


def test_roi_align_same_bits_for_either_memory_layout() -> None:
    """An NCHW map (ONNX Runtime's output) and a channels-last one (torch's fast path) pool
    to the same bits: both go through the one contiguous channel table, so which runtime
    ran the backbone never shows in the features beyond the backbone's own output."""
    rng = np.random.default_rng(3)
    feat = torch.tensor(rng.standard_normal((2, 64, 13, 25)), dtype=torch.float32)
    rois = _rois(rng, 300, 200.0)
    bidx = torch.tensor(rng.integers(0, 2, 300))
    nchw = roi_align_ada(feat, rois, 1.0 / 16, batch_index=bidx)
    last = roi_align_ada(feat.contiguous(memory_format=torch.channels_last), rois, 1.0 / 16,
                         batch_index=bidx)
    assert torch.equal(nchw, last)
    one = roi_align_ada(feat[0], rois, 1.0 / 16)
    assert torch.equal(one, roi_align_ada(feat[:1].contiguous(memory_format=torch.channels_last),
                                          rois, 1.0 / 16))


def test_network_shapes_and_lrn() -> None:
    net = MDNet(n_branches=3).eval()
    x = torch.zeros(1, 3, 107, 107)
    assert net.features(x).shape == (1, 512, 5, 5)
    assert net.features(torch.zeros(1, 3, 259, 259)).shape == (1, 512, 24, 24)
    assert net.fc_all_branches(torch.zeros(4, 4608)).shape == (4, 3, 2)
    lrn = net.conv1[2]
    v = torch.tensor([0.0, 1.0, 100.0, -3.0])
    assert torch.allclose(lrn(v), v / (2 + 1e-4 * v ** 2) ** 0.75)
    assert {k: tuple(t.shape) for k, t in net.shared_state().items()} == SHARED_SHAPES


def test_focal_loss_gamma0_is_cross_entropy() -> None:
    g = torch.Generator().manual_seed(0)
    pos, neg = torch.randn(7, 2, generator=g), torch.randn(11, 2, generator=g)
    assert torch.allclose(focal_loss(pos, neg, gamma=0.0), binary_loss(pos, neg))
    ce = torch.nn.functional.cross_entropy(torch.cat([pos, neg]),
                                           torch.tensor([1] * 7 + [0] * 11))
    assert torch.allclose(binary_loss(pos, neg), ce)


def test_focal_loss_gamma1_by_hand() -> None:
    pos = torch.tensor([[0.0, 2.0]])   # p(pos) = 1 / (1 + e^-2)
    neg = torch.tensor([[1.0, 0.0]])   # p(pos) = 1 / (1 + e)
    p1 = 1 / (1 + math.exp(-2))
    p2 = 1 / (1 + math.exp(1))
    by_hand = (-(1 - p1) * math.log(p1) - p2 * math.log(1 - p2)) / 2
    assert focal_loss(pos, neg, gamma=1.0).item() == pytest.approx(by_hand, rel=1e-6)
    assert focal_loss(pos, neg, gamma=1.0, reduction="sum_pos").item() == \
        pytest.approx(2 * by_hand, rel=1e-6)
    # alpha-balancing weights positives by alpha, negatives by 1 - alpha
    alpha = (-0.25 * (1 - p1) * math.log(p1) - 0.75 * p2 * math.log(1 - p2)) / 2
    assert focal_loss(pos, neg, 1.0, alpha=0.25).item() == pytest.approx(alpha, rel=1e-6)
    # the modulating factor is not detached: the gradient differs from the CE gradient x (1-p)
    z = pos.clone().requires_grad_(True)
    focal_loss(z, neg[:0], gamma=1.0).backward()
    s = 1 - p1
    expected = -(-s * (1 - s) * math.log(p1) + s * s)  # d/dz1 of -(1-p) log p, p = sigma(z1-z0)
    assert z.grad[0, 1].item() == pytest.approx(expected, rel=1e-5)


def test_instance_loss_toy_domains() -> None:
    # three domains; the positives of domain 1 score highest on branch 1 in the good case
    good = torch.tensor([[[0.0, -1.0], [0.0, 3.0], [0.0, 0.0]]] * 4)
    bad = torch.tensor([[[0.0, 3.0], [0.0, -1.0], [0.0, 0.0]]] * 4)
    lg, lb = instance_loss(good, 1), instance_loss(bad, 1)
    by_hand = -math.log(math.exp(3) / (math.exp(-1) + math.exp(3) + 1))
    assert lg.item() == pytest.approx(by_hand, rel=1e-6)
    assert lb.item() > lg.item()
    # restricting the competitors to domain 2 only: softmax over (own, 2)
    only2 = instance_loss(good, 1, others=torch.tensor([2]))
    assert only2.item() == pytest.approx(-math.log(math.exp(3) / (math.exp(3) + 1)), rel=1e-6)
    # class-0 logits do not matter
    shifted = good.clone()
    shifted[:, :, 0] = 5.0
    assert instance_loss(shifted, 1).item() == pytest.approx(lg.item())


def test_weights_round_trip(tmp_path: Path) -> None:
    shared = random_shared(3)
    path = tmp_path / "w.pt"
    save_weights(path, shared, {"what": "test"})
    back = load_shared(path)
    assert path.stat().st_size < 10 * 2 ** 20  # fp16 storage
    for k, v in shared.items():
        assert back[k].dtype == torch.float32
        assert torch.allclose(back[k], v, atol=2e-3, rtol=2e-3)
    net = MDNet(1)
    net.load_state_dict(back, strict=False)
    assert torch.equal(net.conv3[0].weight, back["conv3.0.weight"])
    # the seeded control is reproducible and differs between seeds
    assert torch.equal(random_shared(3)["conv1.0.weight"], shared["conv1.0.weight"])
    assert not torch.equal(random_shared(4)["conv1.0.weight"], shared["conv1.0.weight"])


def _official_state(seed: int) -> OrderedDict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return OrderedDict((k, torch.randn(*s, generator=g)) for k, s in SHARED_SHAPES.items())


def test_official_layout_loader(tmp_path: Path) -> None:
    state = _official_state(0)
    official = tmp_path / "rt-mdnet.pth"
    torch.save({"shared_layers": state}, official)
    loaded = load_shared(official)
    assert len(loaded) == 10
    assert all(torch.equal(loaded[k], state[k]) for k in state)
    # layers.-prefixed bare state dict
    prefixed = tmp_path / "prefixed.pth"
    torch.save(OrderedDict((f"layers.{k}", v) for k, v in state.items()), prefixed)
    assert torch.equal(load_shared(prefixed)["fc5.1.weight"], state["fc5.1.weight"])
    # a wrong shape names the tensor and both shapes
    bad = OrderedDict(state)
    bad["fc4.0.weight"] = torch.zeros(512, 4096)
    torch.save({"shared_layers": bad}, tmp_path / "bad.pth")
    with pytest.raises(WeightsError, match=r"fc4\.0\.weight.*\(512, 4096\).*\(512, 4608\)"):
        load_shared(tmp_path / "bad.pth")
    # the wrong kind of checkpoint
    torch.save({"model": {"backbone.weight": torch.zeros(3)}}, tmp_path / "other.pth")
    with pytest.raises(WeightsError, match="not an RT-MDNet"):
        load_shared(tmp_path / "other.pth")
    (tmp_path / "text.pth").write_text("not a checkpoint")
    with pytest.raises(WeightsError, match="text.pth"):
        load_shared(tmp_path / "text.pth")
    with pytest.raises(WeightsError, match="not found"):
        load_shared(tmp_path / "missing.pth")


def test_params_profiles_and_overrides() -> None:
    fast, faithful = MDNetParams(), MDNetParams(profile="faithful")
    assert faithful.batch_neg_cand == 1024 and faithful.n_replicates == 100
    assert faithful.maxiter_init == 50 and faithful.jitter and faithful.collect_mode == "scene"
    assert fast.collect_mode == "map" and fast.batch_neg_cand < 1024
    assert fast.with_profile("faithful") == faithful
    spec = TrackerSpec(name="ours", factory=lambda p, s: None, params=OursParams)  # type: ignore
    p = build_params(spec, {"n_samples": "128", "profile": "faithful", "batch_neg_cand": "512",
                            "overlap_bbreg": "0.5,1"})
    assert p.n_samples == 128 and p.batch_neg_cand == 512 and p.overlap_bbreg == (0.5, 1.0)
    with pytest.raises(ParameterError, match="no parameter"):
        build_params(spec, {"n_sample": "1"})
    assert RTMDNetParams().loss == "ce" and RTMDNetParams().inst_alpha == 0.1
    assert OursParams().loss == "focal" and OursParams().inst_alpha == 0.2
    assert OursParams().focal_gamma == 1.0 and OursParams().focal_alpha is None
    assert OursNoInstParams().inst_alpha == 0.0


def test_rewritten_weights_file_is_reloaded(tmp_path: Path) -> None:
    import os

    from stt_mdnet.weights import shared_for

    path = tmp_path / "ckpt.pt"
    save_weights(path, random_shared(1))
    first = shared_for(str(path))["conv1.0.weight"].clone()
    save_weights(path, random_shared(2))
    stat = path.stat()
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    assert not torch.equal(shared_for(str(path))["conv1.0.weight"], first)


def test_shipped_names_resolve_per_backbone() -> None:
    from stt_mdnet.weights import WEIGHTS_DIR, resolve_weights

    assert resolve_weights("ours", "vggm") == WEIGHTS_DIR / "random-conv-seed0.pt"
    default = OursParams()
    assert default.backbone == "mobilenetv2" and default.backbone_id == "mobilenetv2-14-s8"
    path = resolve_weights("ours", default.backbone_id)
    assert path is None or path.is_file()
    with pytest.raises(WeightsError, match="mobilenetv2-7-s16.*weights=random"):
        resolve_weights("ours", "mobilenetv2-7-s16")
    with pytest.raises(WeightsError, match="unknown weights 'nope'.*ours"):
        resolve_weights("nope")


def test_backbone_choice_is_validated() -> None:
    with pytest.raises(ValueError, match="backbone must be"):
        OursParams(backbone="resnet")  # type: ignore[arg-type]


class _StubBackbone(torch.nn.Module):
    stride, offset, channels = 16, 7.5, 4

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x[:, :4]


def test_fc_width_shapes_draws_and_refusals(tmp_path: Path) -> None:
    backbone = _StubBackbone()
    net = MDNet(1, backbone=backbone, width=64)
    assert net.shared_shapes() == {"fc4.0.weight": (64, 36), "fc4.0.bias": (64,),
                                   "fc5.1.weight": (64, 64), "fc5.1.bias": (64,)}
    assert net.fc(torch.zeros(3, 36)).shape == (3, 2)
    assert tuple(net.branch_weight.shape) == (1, 2, 64)
    # the untrained head is drawn under the seed at the network's own width
    drawn = random_shared(5, net)
    assert drawn["fc5.1.weight"].shape == (64, 64)
    assert torch.equal(drawn["fc4.0.weight"], random_shared(5, net)["fc4.0.weight"])
    # the cache of drawn heads tells widths apart
    from stt_mdnet.weights import shared_for

    assert shared_for("random", 5, net, "stub")["fc4.0.weight"].shape == (64, 36)
    assert shared_for("random", 5, MDNet(1, backbone=backbone), "stub")["fc4.0.weight"].shape \
        == (512, 36)
    # a file of another width is refused naming the tensor and both shapes
    wide = MDNet(1, backbone=backbone)
    path = tmp_path / "wide.pt"
    save_weights(path, random_shared(0, wide), backbone_id="mobilenetv2-11-s16")
    with pytest.raises(WeightsError, match=r"fc4\.0\.weight.*\(512, 36\).*\(64, 36\)"):
        load_shared(path, net.shared_shapes(), "mobilenetv2-11-s16")
    with pytest.raises(ValueError, match="512 wide"):
        MDNet(1, width=256)
    with pytest.raises(ValueError, match="fc_width"):
        OursParams(backbone="vggm", fc_width=256)
    with pytest.raises(ValueError, match="fc_width"):
        OursParams(fc_width=0)
