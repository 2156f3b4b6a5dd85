"""The synthetic renderer: determinism, exact boxes, and that each challenge really happens."""

from __future__ import annotations

import numpy as np
import pytest
from stt_synth.render import (
    CHALLENGES,
    SceneConfig,
    encode_jpeg,
    render_sequence,
    render_sequence_detailed,
)


def tiny(**kw: object) -> SceneConfig:
    base = dict(width=192, height=108, render_scale=1.0, n_frames=40, extra_instrument=False)
    base.update(kw)
    return SceneConfig(**base)  # type: ignore[arg-type]


def test_same_seed_gives_identical_bytes_and_other_seeds_differ() -> None:
    cfg = tiny(challenges=("DEF", "MB", "OCC"), n_frames=12, occluder="smoke")
    a, gta, fa = render_sequence(cfg, 5)
    b, gtb, fb = render_sequence(cfg, 5)
    assert [encode_jpeg(f) for f in a] == [encode_jpeg(f) for f in b]
    np.testing.assert_array_equal(gta, gtb)
    for code in CHALLENGES:
        np.testing.assert_array_equal(fa[code], fb[code])
    c, gtc, _ = render_sequence(cfg, 6)
    assert not np.array_equal(a[0], c[0])
    assert a[0].shape == (108, 192, 3) and a[0].dtype == np.uint8


def test_output_is_upscaled_to_the_requested_size_and_boxes_follow() -> None:
    cfg = SceneConfig(width=320, height=180, render_scale=0.5, n_frames=6, extra_instrument=False)
    r = render_sequence_detailed(cfg, 3)
    assert r.frames[0].shape == (180, 320, 3)
    for (x0, y0), mask, box in zip(*zip(*r.head_masks, strict=True), r.ground_truth,
                                    strict=True):
        rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
        # internal pixels are 2x2 output pixels: the box is the upscaled mask's extent
        assert box[0] == (x0 + cols[0]) * 2 + 1 and box[1] == (y0 + rows[0]) * 2 + 1
        assert box[2] == (cols[-1] - cols[0] + 1) * 2 and box[3] == (rows[-1] - rows[0] + 1) * 2


@pytest.mark.parametrize("tool", ["grasper", "hook", "irrigator", "scissors"])
def test_box_is_the_exact_extent_of_the_rendered_head_mask(tool: str) -> None:
    r = render_sequence_detailed(tiny(tool=tool, challenges=("IPR", "OPR"), n_frames=10), 11)
    for ((x0, y0), mask), box in zip(r.head_masks, r.ground_truth, strict=True):
        ys, xs = np.nonzero(mask)
        # 1-based OTB convention: x_otb = x_pixel0 + 1, width counts whole pixels
        assert box[0] == x0 + xs.min() + 1 and box[1] == y0 + ys.min() + 1
        assert box[2] == xs.max() - xs.min() + 1 and box[3] == ys.max() - ys.min() + 1
        assert box[0] >= 1 and box[1] >= 1 and box[0] + box[2] - 1 <= 192
        assert box[1] + box[3] - 1 <= 108


def test_scale_variation_spans_at_least_a_factor_two() -> None:
    r = render_sequence_detailed(tiny(challenges=("SV",)), 2)
    assert r.scale.max() / r.scale.min() >= 2.0
    area = r.ground_truth[:, 2] * r.ground_truth[:, 3]
    assert area.max() / area.min() >= 3.0  # the box follows the head's depth
    assert r.frame_attributes["SV"].any()
    calm = render_sequence_detailed(tiny(challenges=()), 2)
    assert calm.scale.max() / calm.scale.min() < 1.5 and not calm.frame_attributes["SV"].any()


@pytest.mark.parametrize("kind", ["instrument", "flap", "smoke"])
def test_occlusion_covers_part_of_the_head_for_a_while(kind: str) -> None:
    r = render_sequence_detailed(tiny(challenges=("OCC",), occluder=kind, n_frames=60), 4)
    occ = r.frame_attributes["OCC"]
    assert 0 < occ.sum() < len(occ)  # for a while, not throughout
    assert not occ[0]  # the first frame shows the whole head
    assert (r.coverage[occ] >= 0.1).all() and (r.coverage[~occ] < 0.1).all()
    assert r.meta["occluder"] == kind


def test_without_occ_nothing_covers_the_target() -> None:
    r = render_sequence_detailed(tiny(challenges=("BC", "IV")), 9)
    assert (r.coverage == 0).all() and not r.frame_attributes["OCC"].any()


@pytest.mark.parametrize("code,tool", [("IV", "hook"), ("BC", "bipolar"), ("DEF", "grasper"),
                                       ("IPR", "irrigator"), ("OPR", "clipper"),
                                       ("MB", "scissors")])
def test_each_challenge_is_labelled_only_where_asked(code: str, tool: str) -> None:
    r = render_sequence_detailed(tiny(tool=tool, challenges=(code,), n_frames=60), 21)
    assert r.frame_attributes[code].sum() >= 3
    if code != "BC":  # BC is about the twin's distance; the rest compare with frame 1
        assert not r.frame_attributes[code][0]
    for other in CHALLENGES:
        if other != code:
            assert not r.frame_attributes[other].any(), other


def test_def_opens_the_jaws_so_the_head_box_changes_shape() -> None:
    r = render_sequence_detailed(tiny(tool="grasper", challenges=("DEF",), n_frames=60), 8)
    sizes = [int(m.sum()) for _, m in r.head_masks]
    assert max(sizes) / min(sizes) > 1.15


def test_robot_subset_and_bad_configurations() -> None:
    r = render_sequence(tiny(tool="force-sensor", subset="robot-assisted-tracking",
                             n_frames=4), 1)
    assert len(r[0]) == 4
    with pytest.raises(ValueError, match="jawed"):
        SceneConfig(tool="hook", challenges=("DEF",))
    with pytest.raises(ValueError, match="not in subset"):
        SceneConfig(tool="hook", subset="robot-assisted-tracking")
    with pytest.raises(ValueError, match="unknown challenge"):
        SceneConfig(challenges=("FM",))
