"""Evaluation speed: stt-bench's vectorised OPE against got10k-toolkit on the same files.

    python benchmarks/bench_evaluation.py [--sequences 100] [--trackers 10] [--frames 600]

Writes synthetic result files (got10k layout: ``<tracker>/<seq>.txt`` comma %.3f, plus
``times/<seq>_time.txt``) into a temporary folder, then times

1. ``stt_bench.evaluation.evaluate`` on the boxes in memory (curves, attributes, the paired
   bootstrap with 10,000 resamples: everything the table needs);
2. stt-bench end to end from the files (``evaluate_results``: discovery, reading, checks),
   cold (the evaluation cache off: every file read and scored) and warm (a repeated report:
   unchanged files are not read again, their evaluation comes from ``stt_bench.evaluation.cache``;
   the cache lives in a temporary folder here, and the files are 2 s old so none is "racy");
3. got10k's evaluation of the same files: ``ExperimentOTB.report`` with plotting disabled when
   got10k imports (it needs ``six``), otherwise the same loop built from got10k's own
   ``rect_iou`` / ``center_error`` and ``np.loadtxt`` (what ``report`` does per sequence);
4. with ``--cli``, ``stt-bench report`` itself (a fresh process: imports, dataset, table),
   cold, repeated and ``--no-cache``, against got10k's report in a fresh process too.

Prints the times and the ratios got10k / stt-bench, and checks the got10k-preset AUCs agree
(cold and warm give the same result, checked too).

    python benchmarks/bench_evaluation.py --lasot [--trackers 50] [--frames 2464]

is the LaSOT-scale run instead: the 280 test sequences in LaSOT's per-class layout
(annotations only: ``groundtruth.txt``, ``full_occlusion.txt``, ``out_of_view.txt``; LaSOT's
test videos average 2,464 frames, so 50 trackers are about 35 million result rows, ~1 GB of
text), result files in got10k's layout, then in fresh processes: ``stt-bench report
--dataset lasot`` with an empty cache (cold: every file read and scored), the same again (a
second report: cache hits), and got10k's LaSOT report of the same files (its ExperimentOTB
on its LaSOT class, plotting off). Only ``--distinct`` trackers' files (default 5) are
generated; the others are copies of them (the reports read every file all the same), which
keeps the generation short. ``--keep DIR`` keeps the tree, ``--reuse DIR`` times a kept one
again, ``--baseline CHECKOUT`` also times the stt-bench of another checkout (e.g. ``git
worktree add /tmp/base <commit>``) on the same files in the same run, cold then second
report, before this one, ``--no-got10k`` skips got10k's report and ``--times`` writes the
per-frame time files got10k's layout has beside the boxes (both reports read them). Each
line gives the load average when it ran: the machine is shared, so a figure under load is an
upper bound.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.evaluation import evaluate
from stt_bench.evaluation.scoring import evaluate_results


def make_data(n_seq: int, n_trk: int, n_frames: int, seed: int = 0
              ) -> tuple[Dataset, dict[str, dict[str, np.ndarray]]]:
    rng = np.random.default_rng(seed)
    seqs = []
    for s in range(n_seq):
        n = int(rng.integers(int(n_frames * 0.5), int(n_frames * 1.5)))
        xy = np.cumsum(rng.normal(0, 3, (n, 2)), axis=0) + 300
        wh = np.clip(np.cumsum(rng.normal(0, 0.5, (n, 2)), axis=0) + 60, 8, None)
        attrs = tuple(a for a in ("IV", "SV", "OCC", "DEF", "MB") if rng.random() < 0.4)
        seqs.append(Sequence(f"Seq{s:03d}", [], np.round(np.hstack([xy, wh])),
                             attributes=attrs))
    ds = Dataset("bench", seqs, attribute_names={a: a for a in ("IV", "SV", "OCC", "DEF",
                                                                "MB")})
    boxes = {f"Tracker{t}": {s.name: np.round(s.ground_truth + rng.normal(0, 4 + 2 * t,
                                                                          (len(s), 4)), 3)
                             for s in seqs} for t in range(n_trk)}
    return ds, boxes


def write_got10k(root: Path, boxes: dict[str, dict[str, np.ndarray]]) -> None:
    for tracker, per_seq in boxes.items():
        d = root / tracker
        (d / "times").mkdir(parents=True, exist_ok=True)
        for seq, b in per_seq.items():
            np.savetxt(d / f"{seq}.txt", b, fmt="%.3f", delimiter=",")
            np.savetxt(d / "times" / f"{seq}_time.txt", np.full(len(b), 0.01), fmt="%.8f")


def got10k_report(root: Path, ds: Dataset, trackers: list[str]) -> tuple[dict[str, float], str]:
    """got10k's evaluation of ``root``: success score per tracker, and which code ran."""
    try:
        from got10k.experiments.otb import ExperimentOTB

        class _Seqs:  # what ExperimentOTB.report iterates: (img_files, anno) + seq_names
            seq_names = ds.names()

            def __len__(self) -> int:
                return len(ds)

            def __iter__(self):  # noqa: ANN204
                return iter([([], s.ground_truth) for s in ds])

        exp = ExperimentOTB.__new__(ExperimentOTB)
        exp.dataset, exp.nbins_iou, exp.nbins_ce = _Seqs(), 21, 51
        exp.result_dir = str(root)
        exp.report_dir = tempfile.mkdtemp()
        exp.plot_curves = lambda names: None  # time the evaluation, not matplotlib
        perf = exp.report(trackers)
        return {t: perf[t]["overall"]["success_score"] for t in trackers}, "ExperimentOTB.report"
    except ImportError:
        from got10k.utils.metrics import center_error, rect_iou

        scores = {}
        for t in trackers:
            succ = np.zeros((len(ds), 21))
            for i, s in enumerate(ds):
                b = np.loadtxt(root / t / f"{s.name}.txt", delimiter=",")
                b[0] = s.ground_truth[0]
                ious = rect_iou(b, s.ground_truth)[:, None]
                ces = center_error(b, s.ground_truth)[:, None]
                succ[i] = np.mean(ious > np.linspace(0, 1, 21)[None, :], axis=0)
                _ = np.mean(ces <= np.arange(51)[None, :], axis=0)
                times = np.loadtxt(root / t / "times" / f"{s.name}_time.txt")
                _ = np.mean(1.0 / times[times > 0])
            scores[t] = float(np.mean(succ.mean(axis=0)))
        return scores, "got10k metrics + ExperimentOTB.report's loop (six missing)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sequences", type=int, default=100)
    ap.add_argument("--trackers", type=int, default=10)
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cli", action="store_true",
                    help="also time `stt-bench report` in a fresh process (imports included)")
    ap.add_argument("--lasot", action="store_true",
                    help="the LaSOT-scale run (280 test sequences, --trackers, --frames the "
                         "mean length) instead")
    ap.add_argument("--distinct", type=int, default=5,
                    help="--lasot: trackers whose files are generated; the rest are copies")
    ap.add_argument("--keep", metavar="DIR", help="--lasot: generate into DIR and keep it")
    ap.add_argument("--reuse", metavar="DIR", help="--lasot: time the tree --keep left in DIR")
    ap.add_argument("--baseline", metavar="CHECKOUT",
                    help="--lasot: also time the stt-bench of this checkout, same files")
    ap.add_argument("--no-got10k", action="store_true", help="--lasot: skip got10k's report")
    ap.add_argument("--times", action="store_true",
                    help="--lasot: write each result's times/<seq>_time.txt too")
    args = ap.parse_args()
    if args.lasot:
        lasot_scale(args)
        return
    ds, boxes = make_data(args.sequences, args.trackers, args.frames)
    n_frames = sum(len(s) for s in ds) * args.trackers
    print(f"{args.sequences} sequences x {args.trackers} trackers, {n_frames} frames in all "
          f"(cpu count {os.cpu_count()})")

    def best(fn) -> float:  # noqa: ANN001
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return min(times)

    t_mem = best(lambda: evaluate(ds, boxes))
    print(f"stt-bench evaluate (in memory, incl. attributes + bootstrap): {t_mem:8.3f} s")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "OTB2015"
        write_got10k(root, boxes)
        os.environ["STT_BENCH_CACHE"] = str(Path(tmp) / "cache")
        time.sleep(2.1)  # files younger than 2 s are never cached (racy timestamps)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t_cold = best(lambda: evaluate_results(ds, Path(tmp), preset="got10k",
                                                   cache=False))
            cold = evaluate_results(ds, Path(tmp), preset="got10k", cache=False)[0]
            t0 = time.perf_counter()
            evaluate_results(ds, Path(tmp), preset="got10k")  # fills the cache
            t_fill = time.perf_counter() - t0
            t_warm = best(lambda: evaluate_results(ds, Path(tmp), preset="got10k"))
            ours = evaluate_results(ds, Path(tmp), preset="got10k")[0]
        print(f"stt-bench from the files, cold (no cache):                {t_cold:8.3f} s")
        print(f"stt-bench from the files, first call (fills the cache):   {t_fill:8.3f} s")
        print(f"stt-bench from the files, repeated (cache hits):          {t_warm:8.3f} s")
        t0 = time.perf_counter()
        theirs, how = got10k_report(root, ds, list(boxes))
        t_g = time.perf_counter() - t0
        print(f"got10k on the same files ({how}): {t_g:8.3f} s")
        if args.cli:
            t_cli = cli_report(Path(tmp), ds, args)
    diff = max(abs(ours.trackers[t].overall.success_auc - theirs[t]) for t in theirs)
    same = all(np.array_equal(ours.trackers[t].success, cold.trackers[t].success)
               and ours.significance == cold.significance for t in theirs)
    print(f"ratio got10k / stt-bench: {t_g / t_cold:.1f}x cold, {t_g / t_warm:.1f}x repeated, "
          f"{t_g / t_mem:.1f}x vs in-memory evaluate")
    if args.cli:
        print(f"ratio got10k / stt-bench report (CLI, repeated): {t_g / t_cli:.1f}x")
    print(f"max |AUC(stt-bench got10k preset) - AUC(got10k)| = {diff:.2e}; "
          f"cached result identical to cold: {same}")


def cli_report(tmp: Path, ds: Dataset, args: argparse.Namespace) -> float:
    """``stt-bench report`` on the same files as a user runs it: the dataset as an OTB folder
    (ground truth files written here), ``--format csv`` to stdout, cold then repeated."""
    data = tmp / "data"
    for s in ds:
        (data / s.name).mkdir(parents=True)
        np.savetxt(data / s.name / "groundtruth_rect.txt", s.ground_truth, fmt="%d",
                   delimiter=",")
    cmd = [sys.executable, "-m", "stt_bench", "report", "--dataset", "otb", "--root",
           str(data), "--results", str(tmp), "--preset", "got10k", "--format", "csv",
           "--no-plots"]
    times = []
    for i in range(1 + args.repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        times.append(time.perf_counter() - t0)
        print(f"stt-bench report (CLI, {'cold' if i == 0 else 'repeated'}):"
              f"{'':26s}{times[-1]:8.3f} s")
    t0 = time.perf_counter()
    subprocess.run([*cmd, "--no-cache"], check=True, capture_output=True)
    print(f"stt-bench report (CLI, --no-cache):{'':24s}{time.perf_counter() - t0:8.3f} s")
    theirs = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", GOT10K_PROCESS, str(data), str(tmp / "OTB2015")],
                       check=True, capture_output=True)
        theirs.append(time.perf_counter() - t0)
    print(f"got10k ExperimentOTB.report in a fresh process (imports, GT read):"
          f"{min(theirs):8.3f} s")
    print(f"ratio got10k / stt-bench report, both fresh processes: "
          f"{min(theirs) / min(times[1:]):.1f}x repeated, {min(theirs) / times[0]:.1f}x cold")
    return min(times[1:])


#: got10k's report as a user runs it: a fresh process, its imports, the GT read from the
#: OTB folders (what its OTB dataset class does), plotting off
GOT10K_PROCESS = """
import os, sys, tempfile
import numpy as np
from got10k.experiments.otb import ExperimentOTB
data, res = sys.argv[1], sys.argv[2]
names = sorted(os.listdir(data))
class Seqs:
    seq_names = names
    def __len__(self): return len(names)
    def __iter__(self):
        return iter([([], np.loadtxt(os.path.join(data, n, 'groundtruth_rect.txt'),
                                     delimiter=',')) for n in names])
exp = ExperimentOTB.__new__(ExperimentOTB)
exp.dataset, exp.nbins_iou, exp.nbins_ce = Seqs(), 21, 51
exp.result_dir, exp.report_dir = res, tempfile.mkdtemp()
exp.plot_curves = lambda names: None
exp.report(sorted(os.listdir(res)))
"""

def write_lasot(data: Path, results: Path, n_trk: int, mean_frames: int, distinct: int,
                seed: int = 0, times: bool = False) -> int:
    """LaSOT's 280 test sequences (annotations) under ``data`` and ``n_trk`` trackers'
    got10k-layout results under ``results`` (with ``times``: ``times/<seq>_time.txt`` too);
    returns the result rows written."""
    import shutil

    from stt_bench.datasets.benchmark_tables import lasot_test_names

    rng = np.random.default_rng(seed)
    rows = 0
    first = [results / f"Tracker{t:02d}" for t in range(min(distinct, n_trk))]
    for folder in first:
        folder.mkdir(parents=True)
    for name in lasot_test_names():
        n = int(rng.integers(int(mean_frames * 0.4), int(mean_frames * 1.6)))
        seq = data / name.rsplit("-", 1)[0] / name
        seq.mkdir(parents=True)
        xy = np.cumsum(rng.normal(0, 3, (n, 2)), axis=0) + 300
        wh = np.clip(np.cumsum(rng.normal(0, 0.5, (n, 2)), axis=0) + 60, 8, None)
        gt = np.round(np.hstack([xy, wh]))
        np.savetxt(seq / "groundtruth.txt", gt, fmt="%d", delimiter=",")
        occ = (rng.random(n) < 0.05).astype(int)
        (seq / "full_occlusion.txt").write_text(",".join(map(str, occ)))
        (seq / "out_of_view.txt").write_text(",".join(["0"] * n))
        (seq / "nlp.txt").write_text("a target\n")
        for t, folder in enumerate(first):
            pred = np.round(gt + rng.normal(0, 4 + 2 * t, gt.shape), 3)
            np.savetxt(folder / f"{name}.txt", pred, fmt="%.3f", delimiter=",")
            if times:
                (folder / "times").mkdir(exist_ok=True)
                np.savetxt(folder / "times" / f"{name}_time.txt",
                           rng.uniform(0.005, 0.05, n), fmt="%.8f")
        rows += n * n_trk
    for t in range(len(first), n_trk):  # copies: every file is still read by every report
        shutil.copytree(first[t % len(first)], results / f"Tracker{t:02d}")
    return rows


def _timed_reports(label: str, cmd: list[str], env: dict[str, str], cache: Path,
                   cwd: str | None = None) -> tuple[list[float], str]:
    """A cold report (empty cache) and a second one, each a fresh process (run in ``cwd``:
    ``python -m`` imports from there first); their times and the second's output."""
    import shutil

    shutil.rmtree(cache, ignore_errors=True)
    timings = []
    for what in ("cold (empty cache: every file read and scored)",
                 "second report, fresh process (cache hits)"):
        t0 = time.perf_counter()
        done = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env,
                              cwd=cwd)
        timings.append(time.perf_counter() - t0)
        print(f"{label} report --dataset lasot, {what}: {timings[-1]:8.2f} s "
              f"(load {os.getloadavg()[0]:.1f})")
    return timings, done.stdout


def lasot_scale(args: argparse.Namespace) -> None:
    """The LaSOT-scale report timings (see the module docstring)."""
    import json

    base = Path(args.reuse or args.keep or tempfile.mkdtemp(prefix="lasot-bench-"))
    data, results = base / "LaSOT", base / "results" / "LaSOT"
    if args.reuse:
        rows = sum(f.read_bytes().count(b"\n") for f in results.glob("*/*.txt"))
        n_trk = len([d for d in results.iterdir() if d.is_dir()])
        print(f"LaSOT layout (kept in {base}): 280 test sequences x {n_trk} trackers = "
              f"{rows} result rows (cpu count {os.cpu_count()})")
    else:
        t0 = time.perf_counter()
        rows = write_lasot(data, results, args.trackers, args.frames, args.distinct,
                           times=args.times)
        print(f"LaSOT layout: 280 test sequences x {args.trackers} trackers = {rows} result "
              f"rows (generated in {time.perf_counter() - t0:.0f} s; cpu count "
              f"{os.cpu_count()}, load {os.getloadavg()[0]:.1f})")
        time.sleep(2.1)  # files younger than 2 s are never cached (racy timestamps)
    env = {**os.environ, "STT_BENCH_CACHE": str(base / "cache")}
    cmd = [sys.executable, "-m", "stt_bench", "report", "--dataset", "lasot", "--root",
           str(data), "--results", str(base / "results"), "--preset", "got10k", "--format",
           "json", "--no-plots"]
    if args.baseline:
        checkout = str(Path(args.baseline).resolve())
        old, old_out = _timed_reports(f"baseline ({args.baseline})", cmd,
                                      {**env, "PYTHONPATH": checkout}, base / "cache",
                                      cwd=checkout)
    timings, out = _timed_reports("stt-bench", cmd, env, base / "cache")
    ours = {t: v["success_auc"] for t, v in json.loads(out)["trackers"].items()}
    if args.baseline:
        same = json.loads(old_out) == json.loads(out)
        print(f"baseline / this: {old[0] / timings[0]:.1f}x cold, {old[1] / timings[1]:.1f}x "
              f"second report; identical report JSON: {same}")
    if not args.no_got10k:
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", GOT10K_LASOT_PROCESS, str(data),
                               str(results)], check=True, capture_output=True, text=True)
        t_g = time.perf_counter() - t0
        theirs = json.loads(done.stdout.strip().splitlines()[-1])
        print(f"got10k LaSOT report (ExperimentOTB on its LaSOT class), fresh process: "
              f"{t_g:8.2f} s (load {os.getloadavg()[0]:.1f})")
        diff = max(abs(ours[t] - theirs[t]) for t in theirs)
        print(f"ratio got10k / stt-bench: {t_g / timings[0]:.1f}x cold, "
              f"{t_g / timings[1]:.1f}x second report; max |AUC(got10k preset) - AUC(got10k)|"
              f" = {diff:.2e}")
    if not (args.keep or args.reuse):
        import shutil

        shutil.rmtree(base)


#: got10k's LaSOT report in a fresh process: its LaSOT class (0.1.3's constructor fails before
#: reading its split list, so its attributes are set as it would set them), its ExperimentOTB
#: report over every tracker, plotting off; prints each tracker's success score as JSON
GOT10K_LASOT_PROCESS = """
import json, os, sys, tempfile
import got10k
from got10k.datasets import LaSOT
from got10k.experiments.otb import ExperimentOTB
data, res = sys.argv[1], sys.argv[2]
split = json.load(open(os.path.join(os.path.dirname(got10k.__file__), 'datasets', 'lasot.json')))
lasot = LaSOT.__new__(LaSOT)
lasot.root_dir, lasot.subset, lasot.return_meta = data, 'test', False
lasot.seq_names = split['test']
lasot.seq_dirs = [os.path.join(data, n[:n.rfind('-')], n, 'img') for n in lasot.seq_names]
lasot.anno_files = [os.path.join(os.path.dirname(d), 'groundtruth.txt') for d in lasot.seq_dirs]
exp = ExperimentOTB.__new__(ExperimentOTB)
exp.dataset, exp.nbins_iou, exp.nbins_ce = lasot, 21, 51
exp.result_dir, exp.report_dir = res, tempfile.mkdtemp()
exp.plot_curves = lambda names: None
names = sorted(os.listdir(res))
perf = exp.report(names)
print(json.dumps({t: perf[t]['overall']['success_score'] for t in names}))
"""

if __name__ == "__main__":
    main()
