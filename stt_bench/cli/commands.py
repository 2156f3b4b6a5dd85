"""The commands behind ``stt-bench run / report / list / train / serve``: each turns its
parsed arguments into calls of the Python API (:class:`stt_bench.Benchmark` for run and
report)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from stt_bench.cli.options import split_names
from stt_bench.contract.params import parse_sets
from stt_bench.errors import UsageError  # a bad command line: one line, exit 2


def _registry(args: argparse.Namespace) -> Any:
    from stt_bench.registry import Registry

    return Registry(args.plugin or [])


def _benchmark(args: argparse.Namespace, experiment_options: dict[str, str]) -> Any:
    """The :class:`stt_bench.Benchmark` of ``args``: --dataset / --root / --split /
    --sequences (a dataset with a ``test`` split is cut to it unless --split all or
    --sequences), --experiment with its --set options (and --fps, realtime's shortcut)."""
    from stt_bench.benchmark import Benchmark

    return Benchmark(args.dataset, root=args.root, split=getattr(args, "split", None),
                     sequences=split_names(getattr(args, "sequences", None)) or None,
                     experiment=args.experiment, options=experiment_options, fps=args.fps,
                     results=args.results, plugins=args.plugin or [])


def cmd_run(args: argparse.Namespace) -> int:
    """Benchmark.run, then Benchmark.report of what it ran (the same object a notebook
    uses)."""
    trackers = split_names(args.trackers)
    if not trackers:
        raise UsageError("--trackers needs at least one name (see `stt-bench list trackers`)")
    overrides = parse_sets(args.set, trackers, experiment=args.experiment)
    bench = _benchmark(args, overrides.pop(args.experiment, {}))
    summary = bench.run(
        trackers, params=overrides, seed=args.seed, jobs=args.jobs, threads=args.threads,
        executor=args.executor, scheduler=args.scheduler, timing=args.timing,
        force=args.force, progress=not args.quiet, command=["stt-bench", *sys.argv[1:]],
        timeout_frame=args.timeout_frame or None, timeout_seq=args.timeout_seq or None,
        memory_limit="auto" if args.memory_limit is None else args.memory_limit or None)
    ran = [name for name in trackers if name not in summary.unavailable]
    if not ran:
        raise UsageError("no tracker could run: " + "; ".join(
            f"{name}: {reason}" for name, reason in summary.unavailable.items()))
    dataset = bench.dataset
    print(f"\nRun summary ({dataset.name}, results in {Path(args.results) / dataset.name}):")
    print(summary.table())
    print()
    rep = bench.report(trackers=ran, plots=False)
    sys.stdout.write(rep.text)
    status = rep.status
    if summary.unavailable:
        for name, reason in summary.unavailable.items():
            print(f"stt-bench: {name} was not run (unavailable): {reason}", file=sys.stderr)
        status = max(status, 1)
    if summary.failed:
        print(f"stt-bench: {len(summary.failed)} job(s) failed; tracebacks are in the "
              "<sequence>.error.txt files", file=sys.stderr)
        return 1
    return status


def cmd_report(args: argparse.Namespace) -> int:
    """Benchmark.report: the table on stdout, the pages with --out."""
    if args.qualitative and not args.out:
        raise UsageError("--qualitative draws into --out DIR (give one)")
    if args.per_sequence and args.format == "csv":
        raise UsageError("--per-sequence prints md, latex or json (for a CSV with a row per "
                         "tracker and sequence, call stt_bench.evaluate)")
    try:
        frames = [int(f) for f in split_names(args.qualitative_frames)]
    except ValueError:
        raise UsageError(f"--qualitative-frames {args.qualitative_frames!r}: expected frame "
                         "numbers, e.g. 10,50,90") from None
    options = parse_sets(args.set, [], experiment=args.experiment).get(args.experiment, {})
    rep = _benchmark(args, options).report(
        args.out, trackers=split_names(args.trackers) or None, fmt=args.format,
        precision_threshold=args.precision_threshold, preset=args.preset,
        plots=not args.no_plots,
        qualitative_sequences=split_names(args.qualitative_sequences) or None,
        qualitative_frames=frames or None, qualitative_video=args.qualitative_video,
        per_sequence=args.per_sequence, cache=not args.no_cache)
    sys.stdout.write(rep.text)
    return rep.status


def cmd_pack(args: argparse.Namespace) -> int:
    """The submission archive of a test set whose ground truth is withheld."""
    from stt_bench.results.pack import pack_submission

    dataset = _benchmark(args, {}).dataset
    out = Path(args.out) if args.out else Path(f"{args.tracker}-{dataset.name}.zip")
    written = pack_submission(dataset, Path(args.results), args.tracker, out)
    print(f"{written}: {len(dataset)} sequences of {args.tracker} in the {dataset.name} "
          "server's layout")
    return 0


def cmd_download(args: argparse.Namespace) -> int:
    """Fetch, check, unpack a public benchmark and record its root."""
    import os

    from stt_bench.datasets.config import DATA_ENV, config_path
    from stt_bench.datasets.download import download_dataset

    base = os.environ.get(DATA_ENV)
    to = Path(args.to) if args.to else (Path(base) / args.name if base else Path(args.name))
    done = download_dataset(args.name, to, progress=not args.quiet and sys.stderr.isatty(),
                            keep_archives=args.keep_archives)
    print(f"{args.name} is in {done}; its root is recorded in {config_path()}")
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    registry = _registry(args)
    if args.what == "trackers":
        from stt_bench.contract.tracker import build_params, describe_params

        for name, spec in registry.trackers().items():
            reason = spec.unavailable(build_params(spec))
            note = f" [unavailable: {reason}]" if reason else ""
            print(f"{name:<14} {spec.source:<12} {spec.description}{note}")
            if args.verbose:
                for line in spec.details() if spec.details is not None else []:
                    print(f"{'':<16}{line}")
                for pname, ptype, default in describe_params(spec.params):
                    print(f"{'':<16}{spec.name}.{pname} ({ptype}) = {default!r}")
        if not registry.trackers():
            print("(no trackers registered)")
        return 0
    if args.what == "experiments":
        from stt_bench.contract.params import describe_params

        for name, spec in registry.experiments().items():
            print(f"{name:<16} {spec.source:<12} {spec.description}")
            if args.verbose:
                for pname, ptype, default in describe_params(spec.options):
                    print(f"{'':<18}{name}.{pname} ({ptype}) = {default!r}")
        return 0
    from stt_bench.datasets.listing import describe_datasets

    print(f"{'NAME':<18} {'PLUGIN':<10} {'LAYOUT':<18} STATUS; ROOT")
    for row in describe_datasets(registry):
        print(f"{row['name']:<18} {row.get('source', ''):<10} {row.get('layout', ''):<18} "
              f"{row['status']}; root: {row.get('root') or '-'}")
        if args.verbose and row.get("description"):
            print(f"{'':<18}{row['description']}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from stt_bench.contract.tracker import build_params

    registry = _registry(args)
    spec = registry.tracker_spec(args.tracker)
    if spec.trainer is None:
        raise UsageError(f"tracker {args.tracker!r} has no offline training")
    params = build_params(spec, parse_sets(args.set, [args.tracker]).get(args.tracker))
    dataset = registry.load_dataset(args.dataset, args.root)
    if args.split != "all":
        dataset = dataset.select(None, split=args.split)
    spec.trainer(dataset=dataset, out=Path(args.out), params=params, seed=args.seed,
                 epochs=args.epochs, resume=not args.no_resume, progress=not args.quiet)
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from stt_bench.trax.serve import serve

    overrides = parse_sets(args.set, [args.tracker]).get(args.tracker)
    return serve(args.tracker, overrides, seed=args.seed, plugins=args.plugin or [],
                 log=args.log, threads=args.threads)
