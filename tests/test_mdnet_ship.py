"""Shipping trained weights only when they beat the untrained head on validation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from stt_mdnet.ship import judge_run, ship

from tests.conftest import benchmark_module


def _run(tmp_path: Path, gain: float) -> Path:
    run = tmp_path / "run" / "ours.pt"
    run.parent.mkdir()
    rows = ["elapsed_s,iteration,weights,sequence,seed,auc"]
    for seq in ("a", "b", "c"):
        for seed in (0, 1):
            base = 0.4 + 0.05 * seed + (0.1 if seq == "b" else 0.0)
            rows.append(f"0.0,0,control,{seq},{seed},{base}")
            rows.append(f"120.0,500,trained,{seq},{seed},{base + gain / 2}")
            rows.append(f"240.0,1000,trained,{seq},{seed},{base + gain + 0.01 * seed}")
    run.with_suffix(".eval_runs.csv").write_text("\n".join(rows) + "\n")
    params = {k: 0 for k in ("loss", "focal_gamma", "inst_alpha", "pre_lr", "pre_seqbatch",
                             "pre_batch_frames", "pre_batch_pos", "pre_batch_neg",
                             "pre_bank_slots", "pre_max_minutes", "pre_eval_seeds", "w_decay",
                             "momentum", "grad_clip")}
    run.with_suffix(".json").write_text(json.dumps({
        "backbone": "mobilenetv2-14-s8", "params": params, "seed": 0, "torch": "x",
        "command": "stt-bench train", "train_sequences": ["t1"],
        "validation_sequences": ["a", "b", "c"]}))
    for k in (500, 1000):
        run.with_name(f"ours.k{k}.pt").write_bytes(f"weights {k}".encode())
    return run


def _card(tmp_path: Path) -> Path:
    wdir = tmp_path / "weights"
    wdir.mkdir()
    (wdir / "ours.json").write_text(json.dumps({
        "files": {"mobilenetv2-14-s8": "random", "vggm": "random-conv-seed0.pt"},
        "backbones": {"mobilenetv2-14-s8": {"backbone": {"network": "MobileNetV2"}}}}))
    return wdir


def test_the_best_checkpoint_ships_when_its_interval_is_above_zero(tmp_path: Path) -> None:
    run, wdir = _run(tmp_path, 0.05), _card(tmp_path)
    verdict = judge_run(run)
    assert [c["iteration"] for c in verdict["checkpoints"]] == [500, 1000]
    best = verdict["best"]
    assert best["iteration"] == 1000 and best["runs"] == 6
    assert best["diff"] == pytest.approx(0.055) and best["low"] > 0
    (pool := tmp_path / "pool").mkdir()
    (pool / "PROVENANCE.tsv").write_text("folder\tsource\n")
    assert ship(run, "ours", pool, wdir)
    card = json.loads((wdir / "ours.json").read_text())
    name = card["files"]["mobilenetv2-14-s8"]
    assert (wdir / name).read_bytes() == b"weights 1000"
    entry = card["backbones"]["mobilenetv2-14-s8"]
    assert entry["backbone"] == {"network": "MobileNetV2"}  # the backbone's own record kept
    assert entry["data"]["validation_sequences"] == ["a", "b", "c"]
    assert len(entry["data"]["pool_provenance_sha256"]) == 64
    assert "+5.5 points" in entry["why"] and card["files"]["vggm"] == "random-conv-seed0.pt"


def test_the_untrained_head_stays_when_training_did_not_win(tmp_path: Path) -> None:
    run, wdir = _run(tmp_path, -0.02), _card(tmp_path)
    assert not ship(run, "ours", None, wdir)
    card = json.loads((wdir / "ours.json").read_text())
    assert card["files"]["mobilenetv2-14-s8"] == "random"
    assert "untrained head ships" in card["backbones"]["mobilenetv2-14-s8"]["why"]
    assert not list(wdir.glob("*.pt"))


def test_training_curves_prints_each_checkpoint_and_draws_one_panel_per_variant(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mod = benchmark_module("training_curves")
    run = _run(tmp_path, gain=-0.02)
    out = tmp_path / "curves.png"
    assert mod.main([f"ours={run}", "--out", str(out)]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ours")]
    # one row per judged checkpoint: the difference is trained - untrained on the same runs
    assert [r.split("|")[3].strip() for r in rows] == ["500", "1000"]
    assert rows[1].split("|")[8].strip().startswith("-1.5")  # seeds 0, 1: -2 and -1 points
    assert out.stat().st_size > 0
    with pytest.raises(SystemExit, match="eval_runs.csv"):
        mod.main([f"ours={tmp_path / 'missing.pt'}"])


@pytest.mark.parametrize("tracker", ["ours", "rtmdnet", "ours-noinst"])
def test_the_realtime_profile_runs_an_untrained_head_on_its_own_backbone(tracker: str) -> None:
    """The shipped cards name the untrained head for the realtime profile's backbone (12
    blocks, stride 8), for its earlier features (11 blocks at stride 8 and 16, 14 blocks at
    stride 16): at 14 and 12 blocks it is the 14-block head's draws (fc4-fc5 keep their shape,
    96 channels), at 11 blocks fc4 takes 64 x 3 x 3 inputs at either stride."""
    import torch
    from stt_mdnet.config import OursNoInstParams, OursParams, RTMDNetParams
    from stt_mdnet.weights import build_network, resolve_weights, shared_for

    cls = {"ours": OursParams, "rtmdnet": RTMDNetParams, "ours-noinst": OursNoInstParams}[tracker]
    fast, realtime = cls(), cls(profile="realtime")
    before = cls(profile="realtime", backbone_blocks=14, backbone_stride=16)
    s16 = cls(profile="realtime", backbone_blocks=11, backbone_stride=16)
    narrower = cls(profile="realtime", backbone_blocks=11)
    assert (realtime.backbone_id, before.backbone_id, s16.backbone_id, narrower.backbone_id) == (
        "mobilenetv2-12-s8", "mobilenetv2-14-s16", "mobilenetv2-11-s16", "mobilenetv2-11-s8")
    for p in (realtime, before, s16, narrower):
        assert resolve_weights(p.weights, p.backbone_id) is None
    heads = [shared_for(p.weights, p.init_seed, build_network(p), p.backbone_id)
             for p in (fast, before, realtime, narrower, s16)]
    assert all(h.keys() == heads[0].keys() for h in heads)
    for same in (heads[1], heads[2]):
        assert all(torch.equal(heads[0][k], same[k]) for k in heads[0])
    assert all(torch.equal(heads[3][k], heads[4][k]) for k in heads[3])
    assert heads[2]["fc4.0.weight"].shape == (512, 96 * 9)
    assert heads[3]["fc4.0.weight"].shape == (512, 64 * 9)
