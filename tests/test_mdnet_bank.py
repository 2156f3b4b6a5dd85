"""The trainer's pre-pooled sample bank and its validation split (fast, deterministic)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from stt_mdnet import sample_bank
from stt_mdnet.feature_cache import FeatureCache
from stt_mdnet.train import _Trainer, collect_domains, train, validation_split

from tests.test_mdnet_train import _dataset, _params


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """train() keeps maps and banks under $STT_BENCH_CACHE: a test's own."""
    monkeypatch.setenv("STT_BENCH_CACHE", str(tmp_path / "cache"))


def _trainer(tmp_path: Path, **kw: object) -> _Trainer:
    torch.manual_seed(0)
    return _Trainer(collect_domains(_dataset()), tmp_path / "x.pt",
                    _params(pre_ft_layers="fc", **kw), 0, False,
                    cache=FeatureCache(tmp_path / "cache" / "mdnet-features"))


def test_a_bank_slot_is_one_iterations_draw_for_its_frame(tmp_path: Path) -> None:
    tr = _trainer(tmp_path, pre_bank_slots=3)
    bank = tr._bank(0)
    dom = tr.domains[0]
    assert bank.frames.tolist() == dom.usable.tolist() and bank.ok.all()
    assert bank.pos.shape == (len(dom.usable), 3, 8, tr.net.in_dim)
    assert bank.neg.shape == (len(dom.usable), 3, 16, tr.net.in_dim)
    # replaying the domain's own stream gives the same pooled rows, frame by frame and slot
    # by slot, rounded to fp16 as stored
    rng = sample_bank.domain_rng(0, dom.name)
    with torch.no_grad():
        for r, i in enumerate(dom.usable):
            for s in range(3):
                pos, neg = tr._draw_cached(dom, int(i), rng)
                assert torch.equal(bank.pos[r, s], sample_bank._fill(pos, 8).half())
                assert torch.equal(bank.neg[r, s], sample_bank._fill(neg, 16).half())


def test_a_bank_is_built_once_and_read_back(tmp_path: Path) -> None:
    first = _trainer(tmp_path)._bank(1)
    files = list((tmp_path / "cache" / "mdnet-banks").glob("*.pt"))
    assert len(files) == 1
    again = _trainer(tmp_path)
    again.cache.get = None  # type: ignore[assignment,method-assign]  # no map may be read
    second = again._bank(1)
    assert torch.equal(first.pos, second.pos) and torch.equal(first.neg, second.neg)
    # another seed draws other samples, in a bank of its own
    torch.manual_seed(0)
    other = _Trainer(collect_domains(_dataset()), tmp_path / "y.pt",
                     _params(pre_ft_layers="fc"), 5, False,
                     cache=FeatureCache(tmp_path / "cache" / "mdnet-features"))._bank(1)
    assert not torch.equal(first.pos, other.pos)
    assert len(list((tmp_path / "cache" / "mdnet-banks").glob("*.pt"))) == 2


def test_a_damaged_bank_file_is_rebuilt(tmp_path: Path) -> None:
    expected = _trainer(tmp_path)._bank(0).pos.clone()  # a copy: the bank maps its file
    (path,) = (tmp_path / "cache" / "mdnet-banks").glob("*.pt")
    damaged = path.read_bytes()[:100]
    path.unlink()  # a new file, as a crash would leave it (never rewritten under a mapping)
    path.write_bytes(damaged)
    second = _trainer(tmp_path)._bank(0)
    assert torch.equal(expected, second.pos) and path.stat().st_size > 100


def test_banked_training_steps_are_deterministic_and_finite(tmp_path: Path) -> None:
    losses = []
    for run in range(2):
        tr = _trainer(tmp_path / str(run))
        torch.manual_seed(1)
        losses.append([tr.step_domain(k % 3)["loss"] for k in range(6)])
    assert losses[0] == losses[1] and all(np.isfinite(losses[0]))


def test_the_bank_rejects_a_negative_slot_count() -> None:
    with pytest.raises(ValueError, match="pre_bank_slots must be >= 0"):
        _params(pre_bank_slots=-1)


def test_validation_split_keeps_videos_whole_and_is_blind() -> None:
    names = ["a__group1_1", "b__group1_3", "c__car10", "d__car14", "e__bike1", "f__Gull2",
             "g__S0310", "h__boat1"]
    val = validation_split(names, 3)
    assert len(val) >= 3 and set(val) < set(names)
    # a video's sub-sequences go together, never split between training and validation
    assert ("a__group1_1" in val) == ("b__group1_3" in val)
    assert validation_split(list(reversed(names)), 3) == sorted(val, key=val.index)
    assert validation_split(names, 0) == [] and validation_split(["x_1", "x_2"], 1) == []
    # a request larger than the data leaves at least one video to train on
    assert len({n.split("__")[1].split("_")[0] for n in set(names) - set(validation_split(
        names, 99))}) >= 1


def test_train_holds_the_validation_split_out(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    import json

    judged: list[list[str]] = []

    def fake_evaluate(self: _Trainer, seqs: list, weights: str) -> float:
        judged.append([s[0] for s in seqs])
        self.eval_runs.append({"weights": weights, "auc": 0.5})
        return 0.5

    monkeypatch.setattr(_Trainer, "evaluate", fake_evaluate)
    out = tmp_path / "v.pt"
    train(dataset=_dataset(4, 3), out=out, params=_params(pre_val_count=1, pre_ft_layers="fc"),
          seed=0, epochs=1, progress=False)
    meta = json.loads(out.with_suffix(".json").read_text())
    val, trained = meta["validation_sequences"], meta["train_sequences"]
    assert len(val) == 1 and len(trained) == 3 and not set(val) & set(trained)
    assert judged and all(j == val for j in judged)  # control, start, end: all on it
