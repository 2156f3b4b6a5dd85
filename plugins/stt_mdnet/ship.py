"""Shipping a training run's weights, by the rule of docs/mdnet.md ("Shipped weights").

A run of ``stt-bench train`` judged its checkpoints on its validation split against the
untrained head (``X.eval_runs.csv``: one AUC per checkpoint, sequence and seed). The
checkpoint with the best mean there ships only if its paired difference to the untrained
head over those (sequence, seed) runs has a 95 % bootstrap interval above zero; otherwise
the untrained head stays, and the variant's JSON records why, with the interval.

    python -m stt_mdnet.ship RUN.pt --tracker ours [--pool ../shared/data/train-pool]

writes ``weights/<tracker>-<backbone>.pt`` (fp16 fc4-fc5, the trainer's own file) and rewrites
``weights/<tracker>.json``'s entry for the backbone: what was trained on which data (the
pool's PROVENANCE.tsv digest), the schedule, the training time and the validation score.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["judge_run", "ship"]


def judge_run(run: Path) -> dict[str, Any]:
    """Every judged checkpoint of ``run`` (X.pt) against the control, paired over the
    (sequence, seed) runs: ``{"checkpoints": [...], "best": {...} | None}``."""
    from stt_bench.contract import bootstrap_difference

    rows = list(csv.DictReader(run.with_suffix(".eval_runs.csv").open()))
    control = {(r["sequence"], r["seed"]): float(r["auc"]) for r in rows
               if r["weights"] == "control"}
    by_k: dict[int, dict[tuple[str, str], float]] = {}
    minutes: dict[int, float] = {}
    for r in rows:
        if r["weights"] == "trained":
            k = int(r["iteration"])
            by_k.setdefault(k, {})[(r["sequence"], r["seed"])] = float(r["auc"])
            minutes[k] = float(r["elapsed_s"]) / 60
    out = []
    for k in sorted(by_k):
        keys = sorted(set(by_k[k]) & set(control))
        diff = np.array([by_k[k][key] - control[key] for key in keys])
        mean, low, high = bootstrap_difference(diff)
        out.append({"iteration": k, "minutes": round(minutes[k], 2), "runs": len(keys),
                    "auc": float(np.mean([by_k[k][key] for key in keys])),
                    "control_auc": float(np.mean([control[key] for key in keys])),
                    "diff": float(mean), "low": float(low), "high": float(high)})
    best = max(out, key=lambda c: c["auc"]) if out else None
    return {"checkpoints": out, "best": best}


def _run_meta(run: Path, best: dict[str, Any] | None) -> dict[str, Any]:
    """The run's summary (X.json, written when training ends); for a run stopped before
    its end, the metadata its best judged checkpoint carries."""
    summary = run.with_suffix(".json")
    if summary.is_file():
        return json.loads(summary.read_text())
    if best is None:
        raise FileNotFoundError(f"{summary}: no summary and no judged checkpoint")
    import torch

    snap = run.with_name(f"{run.stem}.k{best['iteration']}.pt")
    return dict(torch.load(snap, map_location="cpu", weights_only=True)["meta"])


def _digest(path: Path) -> str | None:
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None


def ship(run: Path, tracker: str, pool: Path | None = None,
         weights_dir: Path | None = None) -> bool:
    """Ship ``run``'s best checkpoint for ``tracker`` if it beat the untrained head on the
    validation split (module docstring); True when trained weights now ship."""
    from stt_mdnet.weights import WEIGHTS_DIR

    weights_dir = weights_dir or WEIGHTS_DIR
    verdict = judge_run(run)
    best = verdict["best"]
    meta = _run_meta(run, best)
    backbone = meta["backbone"]
    card_path = weights_dir / f"{tracker}.json"
    card = json.loads(card_path.read_text())
    params = meta["params"]
    entry: dict[str, Any] = {
        "data": {"train_sequences": meta.get("train_sequences"),
                 "validation_sequences": meta.get("validation_sequences"),
                 "pool_provenance_sha256": _digest(pool / "PROVENANCE.tsv") if pool else None},
        "schedule": {k: params[k] for k in (
            "loss", "focal_gamma", "inst_alpha", "pre_lr", "pre_seqbatch", "pre_batch_frames",
            "pre_batch_pos", "pre_batch_neg", "pre_bank_slots", "pre_max_minutes",
            "pre_eval_seeds", "w_decay", "momentum", "grad_clip")},
        "seed": meta["seed"], "torch": meta["torch"], "command": meta["command"],
        "validation": verdict["checkpoints"],
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    won = best is not None and best["low"] > 0
    if won:
        assert best is not None
        name = f"{tracker}-{backbone}.pt"
        src = run.with_name(f"{run.stem}.k{best['iteration']}.pt")
        shutil.copyfile(src, weights_dir / name)
        card["files"][backbone] = name
        entry.update(kind=f"trained fc4-fc5 ({best['iteration']} domain iterations, "
                          f"{best['minutes']:.1f} min of training)",
                     why=(f"validation AUC {best['auc']:.3f} against the untrained head's "
                          f"{best['control_auc']:.3f}: {100 * best['diff']:+.1f} points "
                          f"[{100 * best['low']:+.1f}, {100 * best['high']:+.1f}] over "
                          f"{best['runs']} paired (sequence, seed) runs"))
    else:
        card["files"][backbone] = "random"
        why = "no checkpoint was judged" if best is None else (
            f"the best checkpoint ({best['iteration']} iterations) scored "
            f"{100 * best['diff']:+.1f} AUC points [{100 * best['low']:+.1f}, "
            f"{100 * best['high']:+.1f}] against the untrained head on the validation split: "
            "not above zero, so the untrained head ships")
        entry.update(kind="untrained fc4-fc5 (training did not win on validation)", why=why)
    old = card.get("backbones", {}).get(backbone, {})
    if "backbone" in old:
        entry["backbone"] = old["backbone"]
    if not won and "how" in old:
        entry["how"] = old["how"]  # how the untrained head that still ships is drawn
    card.setdefault("backbones", {})[backbone] = entry
    card_path.write_text(json.dumps(card, indent=2) + "\n")
    return won


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="the training run's weights file (X.pt)")
    ap.add_argument("--tracker", required=True, help="ours, rtmdnet or ours-noinst")
    ap.add_argument("--pool", type=Path, help="the training data folder (for its provenance)")
    args = ap.parse_args(argv)
    won = ship(args.run, args.tracker, args.pool)
    for c in judge_run(args.run)["checkpoints"]:
        print(f"k={c['iteration']:>6} {c['minutes']:6.1f} min  AUC {c['auc']:.3f} "
              f"(untrained {c['control_auc']:.3f})  {100 * c['diff']:+.1f} "
              f"[{100 * c['low']:+.1f}, {100 * c['high']:+.1f}] over {c['runs']} runs")
    print(f"{args.tracker}: {'trained weights ship' if won else 'the untrained head ships'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
