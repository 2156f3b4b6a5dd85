"""The VOT cross-check on real data: a VOT sequence with polygon ground truth (by default
../shared/data/vot-sample/bag, VOT2015's), scored by vot-toolkit 0.9.0 and by us.

For each deterministic tracker (default dsst, kcf and mosse; mosse fails on bag) it makes
three supervised runs of the sequence:

``vot``     ``vot evaluate`` of ``stt-bench serve --tracker T`` over TraX (the toolkit's run);
``after``   our vot-supervised run, failures decided on the polygons as the toolkit does;
``before``  our run with the polygons read as their axis-aligned box (what stt-bench did
            before regions: the same run with ``meta["regions"]`` dropped).

Then ``vot analysis`` scores all of them (AR per sequence, average AR, EAO curve and score)
and so do we, with the polygons (``after``) and with their boxes (``before``); it prints the
largest absolute difference from the toolkit per measure, and how the runs' trajectories
compare (frames whose code differs, largest box difference where both hold a box).

    make vot-venv
    .venv/bin/python benchmarks/vot_real_crosscheck.py [--root DIR] [--sequence bag]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_ROOT = REPO.parent / "shared" / "data" / "vot-sample"
DEFAULT_VOT = REPO / ".venv-vot" / "bin" / "vot"
EXPERIMENT = "baseline"
EAO_LOW, EAO_HIGH = 108, 371  # VOT2015's interval
ANALYSES = [{"type": "supervised_ar"}, {"type": "supervised_average_ar"},
            {"type": "supervised_eao_curve"},
            {"type": "supervised_eao_score", "low": EAO_LOW, "high": EAO_HIGH}]


def _vot(vot: Path, *args: str, cwd: Path) -> None:
    proc = subprocess.run([str(vot), *args], capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        raise RuntimeError(f"vot {args[0]} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n"
                           f"{proc.stderr[-3000:]}")


def _workspace(ws: Path, dataset: Any, labels: list[str], trackers: list[str]) -> None:
    """A vot-toolkit workspace over the sequences (frames linked, not copied)."""
    seqs = ws / "sequences"
    seqs.mkdir(parents=True)
    for seq in dataset:
        folder = seqs / seq.name
        folder.mkdir()
        (folder / "color").symlink_to(Path(seq.frames[0]).resolve().parent)
        pattern = "%0" + str(len(Path(seq.frames[0]).stem)) + "d" + Path(seq.frames[0]).suffix
        width, height = seq.frame_size()
        (folder / "sequence").write_text(f"channels.color=color/{pattern}\nwidth={width}\n"
                                         f"height={height}\nlength={len(seq)}\nfps=30\n")
        shutil.copyfile(seq.meta["gt_file"], folder / "groundtruth.txt")
    (seqs / "list.txt").write_text("".join(s.name + "\n" for s in dataset))
    stack = {"title": "stt real cross-check", "experiments": {EXPERIMENT: {
        "type": "supervised", "repetitions": 1, "skip_initialize": 5, "analyses": ANALYSES}}}
    (ws / "stack.yaml").write_text(json.dumps(stack))  # JSON is YAML
    (ws / "config.yaml").write_text("stack: stack.yaml\nregistry:\n- ./trackers.ini\n")
    served = "".join(f"[vot_{t}]\nlabel = vot_{t}\nprotocol = stt-trax\ncommand = "
                     f"{sys.executable} -m stt_bench.trax.serve --tracker {t}\ntimeout = 120\n"
                     for t in trackers)
    stored = "".join(f"[{label}]\nlabel = {label}\nprotocol = trax\ncommand = none\n"
                     for label in labels if not label.startswith("vot_"))
    (ws / "trackers.ini").write_text(served + stored)


def _ours(trajs: dict[str, Any], dataset: Any, polygons: bool) -> dict[str, Any]:
    """Our analysis of one label's runs: per sequence AR, average AR, EAO curve and score."""
    from stt_bench.evaluation import vot as va
    from stt_bench.experiments.vot import vot_ground_truth

    per_seq, runs, gts, bounds = {}, [], [], []
    for seq in dataset:
        gt = vot_ground_truth(seq) if polygons else np.asarray(seq.ground_truth)
        per_seq[seq.name] = va.sequence_ar([trajs[seq.name]], gt, bounds=seq.frame_size())
        runs.append(trajs[seq.name])
        gts.append(gt)
        bounds.append(seq.frame_size())
    curve = va.eao_curve(runs, gts, bounds)
    avg = va.average_ar(list(per_seq.values()))
    return {"accuracy": [r.accuracy for r in per_seq.values()],
            "failures": [r.failures for r in per_seq.values()],
            "average_accuracy": avg.accuracy, "average_failures": avg.failures,
            "eao_curve": curve.tolist(), "eao": va.eao_score(curve, EAO_LOW, EAO_HIGH)}


def _theirs(grids: list[Any], index: int) -> dict[str, Any]:
    """The toolkit's numbers for tracker ``index`` of the analysis report: one row per
    tracker, a per-sequence analysis' row holding a cell per sequence (just the cell when
    there is one sequence), a cell being the analysis' tuple."""
    ar, avg, curve, score = (grid[index] for grid in grids)
    cells = ar if isinstance(ar[0], list) else [ar]
    return {"accuracy": [c[0] for c in cells], "failures": [c[1] for c in cells],
            "average_accuracy": avg[0], "average_failures": avg[1],
            "eao_curve": curve[0], "eao": score[0]}


def _largest(a: dict[str, Any], b: dict[str, Any]) -> dict[str, float]:
    out = {}
    for key in a:
        x, y = np.atleast_1d(a[key]).astype(float), np.atleast_1d(b[key]).astype(float)
        out[key] = math.inf if x.shape != y.shape else float(np.max(np.abs(x - y)))
    return out


def _compare_runs(a: Any, b: Any) -> dict[str, float]:
    both = (a.codes == -1) & (b.codes == -1)
    diff = np.abs(a.boxes[both] - b.boxes[both])
    return {"frames_with_other_code": int(np.count_nonzero(a.codes != b.codes)),
            "largest_box_difference": float(diff.max()) if diff.size else 0.0,
            "failures": [int(np.count_nonzero(a.codes == 2)), int(np.count_nonzero(b.codes == 2))]}


def crosscheck(root: Path, sequences: list[str], trackers: list[str], vot: Path,
               work: Path) -> dict[str, Any]:
    from stt_bench.api import run
    from stt_bench.datasets.base import Dataset
    from stt_bench.datasets.vot import load_vot
    from stt_bench.evaluation.vot_scoring import evaluate_vot
    from stt_bench.experiments.vot import VotSupervised
    from stt_bench.results import vot_files as vf
    from stt_bench.results.store import ResultStore

    full = load_vot(root, name="vot-real")
    dataset = Dataset(full.name, [full[s] for s in sequences])
    boxes_only = Dataset(full.name, [replace(s, meta={k: v for k, v in s.meta.items()
                                                      if k != "regions"}) for s in dataset])
    for label, ds in (("after", dataset), ("before", boxes_only)):
        summary = run(trackers, ds, experiment=VotSupervised(), results=work / label,
                      progress=False)
        if summary.failed:
            raise RuntimeError(f"our {label} run failed: {summary.failed}")
    labels = [f"{kind}_{t}" for t in trackers for kind in ("vot", "after", "before")]
    ws = work / "ws"
    _workspace(ws, dataset, labels, trackers)
    for t in trackers:
        for kind in ("after", "before"):
            for seq in dataset:
                src = ResultStore(work / kind).run_path(dataset.name, t, seq.name,
                                                        "vot-supervised", 1)
                dst = vf.vot_trajectory_path(ws / "results", f"{kind}_{t}", EXPERIMENT,
                                             seq.name)
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, dst)
                shutil.copyfile(src.with_name(src.stem + "_time.value"),
                                dst.with_name(dst.stem + "_time.value"))
        _vot(vot, "evaluate", "--workspace", str(ws), f"vot_{t}", cwd=ws)
    _vot(vot, "analysis", "--workspace", str(ws), "--name", "ref", "--format", "json", *labels,
         cwd=ws)
    report = json.loads((ws / "analysis" / "ref.json").read_text())
    grids = report["results"][EXPERIMENT]["results"]
    order = list(report["trackers"])  # the rows' order
    trajs = {label: {s.name: vf.read_vot_trajectory(vf.vot_result_path(
        ws / "results", label, EXPERIMENT, s.name)) for s in dataset} for label in labels}
    out: dict[str, Any] = {"toolkit": report["toolkit"], "sequences": sequences,
                           "analysis": {}, "runs": {}}
    for label in labels:
        theirs = _theirs(grids, order.index(label))
        out["analysis"][label] = {
            "after": _largest(_ours(trajs[label], dataset, True), theirs),
            "before": _largest(_ours(trajs[label], dataset, False), theirs)}
    for t in trackers:
        out["runs"][t] = {kind: {s.name: _compare_runs(trajs[f"vot_{t}"][s.name],
                                                       trajs[f"{kind}_{t}"][s.name])
                                 for s in dataset} for kind in ("after", "before")}
    # What stt-bench's VOT report shows (evaluate_vot over the stored runs), against the
    # toolkit's analysis of the same files.
    scored = evaluate_vot(dataset, work / "after", VotSupervised(eao_low=EAO_LOW,
                                                                 eao_high=EAO_HIGH))
    out["report"] = {}
    for t in trackers:
        mine = scored.trackers[t]
        ours = {"accuracy": [r.accuracy for r in mine.per_sequence],
                "failures": [r.failures for r in mine.per_sequence],
                "average_accuracy": mine.overall.accuracy,
                "average_failures": mine.overall.failures,
                "eao_curve": mine.eao_curve.tolist(), "eao": mine.eao}
        out["report"][t] = _largest(ours, _theirs(grids, order.index(f"after_{t}")))
    out["largest"] = {when: {m: max(out["analysis"][lb][when][m] for lb in labels)
                             for m in out["analysis"][labels[0]][when]}
                      for when in ("after", "before")}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=DEFAULT_ROOT,
                        help="a VOT-layout dataset folder (default ../shared/data/vot-sample)")
    parser.add_argument("--sequence", action="append", help="sequence name (repeatable; "
                        "default bag)")
    parser.add_argument("--trackers", default="dsst,kcf,mosse")
    parser.add_argument("--vot", type=Path, default=DEFAULT_VOT,
                        help="the side venv's vot command (default .venv-vot/bin/vot)")
    parser.add_argument("--json-out", type=Path)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="vot-real-") as tmp:
        result = crosscheck(args.root, args.sequence or ["bag"], args.trackers.split(","),
                            args.vot, Path(tmp))
    text = json.dumps(result, indent=1)
    print(text)
    if args.json_out:
        args.json_out.write_text(text)
    worst = max([*result["largest"]["after"].values(),
                 *(v for r in result["report"].values() for v in r.values())])
    return 0 if worst <= 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
