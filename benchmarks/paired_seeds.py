"""Trackers compared over (sequence, seed) runs, paired, with bootstrap intervals.

Deep trackers are chaotic: one seed on a few sequences proves nothing. Run the same trackers
with several ``stt-bench run --seed S --results DIR/seedS`` and give this script the folders:

    .venv/bin/python benchmarks/paired_seeds.py --seeds 0-4 --ref ours \\
        --run otb:../shared/data/otb-sample=runs/otb/seed{seed} \\
        --run vot:../shared/data/vot-sample=runs/vot/seed{seed}

Every ``--run DATASET[:ROOT]=PATTERN`` adds that dataset's sequences; all (dataset, sequence,
seed) runs are pooled. ``PATTERN@LABEL`` names the trackers of those folders ``TRACKER@LABEL``,
so one tracker run twice with different settings (say the folders of an older default) is
compared with itself: ``--run otb:ROOT=new/seed{seed} --run otb:ROOT=old/seed{seed}@old
--ref ours@old``. A PATTERN without ``{seed}`` serves every seed: the one run of a
deterministic tracker (CSRT, DSST give the same boxes for every seed), paired with each seed
of the others; compare against it ``--by sequence``, since its runs are not independent.
When two runs hold the same tracker name for a sequence, the later ``--run`` wins.
Scores come from the core evaluator (OTB rules; precision at each
dataset's own ranking threshold), and each difference to ``--ref`` is the mean over the
paired runs with a 95 % percentile bootstrap interval (10,000 resamples of the runs, seed 0).
FPS is the mean over runs of each run's tracking FPS (first frame excluded, as the report).

``--by sequence`` averages each sequence's seeds first and resamples sequences instead: the
honest interval when a tracker is deterministic (its seeds repeat the same boxes, so runs are
not independent draws) or when few sequences stand behind many runs.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from stt_bench import load_dataset
from stt_bench.contract.training import parse_seeds
from stt_bench.evaluation import bootstrap_difference, evaluate
from stt_bench.results.discovery import find_results


def collect(runs: list[str], seeds: list[int], trackers: list[str] | None
            ) -> dict[str, dict[tuple[str, str, int], tuple[float, float, float]]]:
    """tracker -> (dataset, sequence, seed) -> (AUC, precision, FPS)."""
    table: dict[str, dict[tuple[str, str, int], tuple[float, float, float]]] = {}
    for run in runs:
        data, _, pattern = run.partition("=")
        name, _, root = data.partition(":")
        pattern, _, label = pattern.rpartition("@") if "@" in pattern else (pattern, "", "")
        if not pattern:
            raise SystemExit(f"--run {run!r}: expected DATASET[:ROOT]=PATTERN[@LABEL]")
        dataset = load_dataset(name, root or None)
        for seed in seeds:
            found = find_results(dataset, pattern.format(seed=seed))
            if label:
                found = {f"{t}@{label}": r for t, r in found.items()}
            if trackers:  # each folder may hold only some of them
                found = {t: r for t, r in found.items() if t in trackers}
            result = evaluate(dataset, {t: r.boxes for t, r in found.items()},
                              fps={t: r.fps for t, r in found.items()})
            for tname, tev in result.trackers.items():
                for seq, sc in tev.sequence_scores().items():
                    table.setdefault(tname, {})[(name, seq, seed)] = (
                        sc["success_auc"], sc["precision"], sc["fps"])
    return table


def main(argv: list[str] | None = None) -> int:
    # the module docstring is the manual: --help shows all of it, examples included
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--run", action="append", required=True,
                    metavar="DATASET[:ROOT]=PATTERN",
                    help="a dataset and the results folders of its runs, {seed} standing for "
                         "the seed; @LABEL renames their trackers (repeatable)")
    ap.add_argument("--seeds", default="0", help="e.g. 0-4 or 0,2,5")
    ap.add_argument("--ref", required=True, help="tracker the others are compared with")
    ap.add_argument("--trackers", help="only these (comma-separated)")
    ap.add_argument("--by", choices=("run", "sequence"), default="run",
                    help="resample (sequence, seed) runs (default) or whole sequences")
    args = ap.parse_args(argv)
    trackers = args.trackers.split(",") if args.trackers else None
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        raise SystemExit(f"--seeds: {exc}") from None
    table = collect(args.run, seeds, trackers)
    if args.ref not in table:
        raise SystemExit(f"no results for --ref {args.ref!r} (found {', '.join(table)})")
    keys = sorted(table[args.ref])
    unit = "runs" if args.by == "run" else "sequences (each the mean of its seeds)"
    print(f"{len(keys)} (dataset, sequence, seed) runs; differences are {args.ref} - other, "
          f"in points, paired over the runs both trackers have; bootstrap over {unit}")
    print(f"| tracker | runs | AUC % | precision % | FPS | {args.ref} - tracker AUC "
          f"[95 % CI] | precision [95 % CI] |")
    print("|---|---|---|---|---|---|---|")
    for tname in sorted(table, key=lambda t: -np.mean([v[0] for v in table[t].values()])):
        rows = table[tname]
        vals = np.array([rows[k] for k in sorted(rows)])
        line = (f"| {tname} | {len(rows)} | {100 * vals[:, 0].mean():.1f} | "
                f"{100 * vals[:, 1].mean():.1f} | {np.nanmean(vals[:, 2]):.1f} |")
        shared = [k for k in keys if k in rows]
        if tname != args.ref and shared:
            diff = np.array([table[args.ref][k][:2] for k in shared]) \
                - np.array([rows[k][:2] for k in shared])
            if args.by == "sequence":  # mean over each sequence's seeds, then resample those
                seqs = sorted({k[:2] for k in shared})
                diff = np.array([diff[[k[:2] == q for k in shared]].mean(axis=0)
                                 for q in seqs])
            mean, lo, hi = bootstrap_difference(diff.T)
            for j in range(2):
                line += f" {100 * mean[j]:+.1f} [{100 * lo[j]:+.1f}, {100 * hi[j]:+.1f}] |"
        else:
            line += " | |"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
