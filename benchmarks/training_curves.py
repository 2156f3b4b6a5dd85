"""Validation AUC against training minutes, per variant, from ``stt-bench train`` runs.

    python benchmarks/training_curves.py [--out docs/images/pool-training-curves.png] \\
        ours=runs/ours-a.pt ours-noinst=runs/noinst-a.pt rtmdnet=runs/rtmdnet-a.pt ...

Each ``LABEL=RUN.pt`` names a training run whose ``RUN.eval_runs.csv`` holds one validation
AUC per (checkpoint, sequence, seed); a label given twice adds a second run to that variant's
panel. For every judged checkpoint it prints the mean AUC, the untrained head's mean on the
same runs and their paired difference with a 95 % bootstrap interval (the rule
``stt_mdnet.ship`` ships by), and it draws one panel per variant: each run's validation AUC
over its training minutes, the interval as a band, the untrained head as a dashed line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from stt_mdnet.ship import judge_run


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", metavar="LABEL=RUN.pt")
    ap.add_argument("--out", type=Path, help="write the figure here (PNG)")
    args = ap.parse_args(argv)

    panels: dict[str, list[tuple[str, list[dict]]]] = {}
    print("| variant | run | iterations | minutes | runs | val AUC | untrained | "
          "trained - untrained [95 %] |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for item in args.runs:
        label, sep, path = item.partition("=")
        if not sep:
            raise SystemExit(f"{item!r}: expected LABEL=RUN.pt")
        run = Path(path)
        if not run.with_suffix(".eval_runs.csv").is_file():
            raise SystemExit(f"{run.with_suffix('.eval_runs.csv')}: no such file "
                             "(was the run judged on a validation split?)")
        points = judge_run(run)["checkpoints"]
        panels.setdefault(label, []).append((run.stem, points))
        for c in points:
            print(f"| {label} | {run.stem} | {c['iteration']} | {c['minutes']:.1f} | "
                  f"{c['runs']} | {100 * c['auc']:.1f} | {100 * c['control_auc']:.1f} | "
                  f"{100 * c['diff']:+.1f} [{100 * c['low']:+.1f}, {100 * c['high']:+.1f}] |")
    if args.out:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4),
                                 sharey=True, squeeze=False)
        for ax, (label, runs) in zip(axes[0], panels.items(), strict=True):
            for stem, points in runs:
                xs = [0.0] + [c["minutes"] for c in points]
                ctrl = [100 * points[0]["control_auc"]] if points else []
                ys = ctrl + [100 * c["auc"] for c in points]
                line, = ax.plot(xs, ys, marker="o", label=stem)
                lo = ctrl + [100 * (c["control_auc"] + c["low"]) for c in points]
                hi = ctrl + [100 * (c["control_auc"] + c["high"]) for c in points]
                ax.fill_between(xs, lo, hi, color=line.get_color(), alpha=0.15)
                if ctrl:
                    ax.axhline(ctrl[0], color=line.get_color(), ls="--", lw=0.8)
            ax.set_title(f"{label} (dashed: untrained head)")
            ax.set_xlabel("training minutes")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        axes[0][0].set_ylabel("validation success AUC (%)")
        fig.tight_layout()
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.out, dpi=110)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
