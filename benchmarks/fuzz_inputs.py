"""The bad-input fuzzing campaign (issue 16), the big run.

    .venv/bin/python benchmarks/fuzz_inputs.py --cases 10000 [--seconds 240] [--seed 0]

Runs ``--cases`` mutated files through each reader (the generators of ``tests/fuzz_cases.py``,
the same as ``tests/test_fuzz_inputs.py``), cycling the mutation kinds, and prints a table of
reader x outcome (loaded / clear error / other exception). ``--seconds`` stops early when the
time is up (the table says how many cases ran). Each distinct "other" outcome is listed once
with the case (reader, mutation, seed) that reproduces it. Exit status 1 when any occurred.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.fuzz_cases import IS_ROOT, KINDS, OTHER, OUTCOMES, readers, run_one  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=10000, help="cases per reader")
    ap.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0: no)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    kinds = list(KINDS)  # as root, the unreadable case runs in a child without root's rights
    rs = readers()
    counts: dict[str, Counter[str]] = {r.name: Counter() for r in rs}
    others: dict[tuple[str, str], tuple[str, int]] = {}
    start = time.perf_counter()
    done = 0
    with tempfile.TemporaryDirectory(prefix="stt-fuzz-") as tmp:
        folder = Path(tmp)
        for i in range(args.cases):
            if args.seconds and time.perf_counter() - start > args.seconds:
                break
            kind = kinds[i % len(kinds)]
            seed = args.seed * 1_000_003 + i
            for r in rs:
                outcome, detail = run_one(folder, r, kind, seed)
                counts[r.name][outcome] += 1
                if outcome == OTHER:
                    others.setdefault((r.name, kind + " " + detail.split(":")[0][:60]),
                                      (f"{kind} seed {seed}: {detail}", 0))
            done = i + 1
    took = time.perf_counter() - start
    width = max(len(r.name) for r in rs)
    print(f"{done} cases per reader, {len(kinds)} mutation kinds, {took:.0f} s"
          + (" (as root: the unreadable case read without CAP_DAC_OVERRIDE)" if IS_ROOT else ""))
    print(f"| {'reader':<{width}} | " + " | ".join(OUTCOMES) + " |")
    print(f"|{'-' * (width + 2)}|" + "|".join("-" * (len(o) + 2) for o in OUTCOMES) + "|")
    for r in rs:
        print(f"| {r.name:<{width}} | "
              + " | ".join(f"{counts[r.name][o]:>{len(o)}}" for o in OUTCOMES) + " |")
    for (name, _), (example, _n) in sorted(others.items()):
        print(f"OTHER {name}: {example}")
    return 1 if others else 0


if __name__ == "__main__":
    sys.exit(main())
