"""The commands behind ``stt-bench run / report / list / train / serve``: each turns its
parsed arguments into one call of the Python API."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from stt_bench.api import UsageError  # a bad command line: reported in one line, exit 2
from stt_bench.cli.options import parse_sets, split_names


def _registry(args: argparse.Namespace) -> Any:
    from stt_bench.registry import Registry

    return Registry(args.plugin or [])


def _load_dataset(args: argparse.Namespace) -> Any:
    """The dataset of ``args`` restricted to --split / --sequences (api.select_dataset: a
    dataset with a ``test`` split is cut to it unless --split all or --sequences)."""
    from stt_bench.api import select_dataset
    from stt_bench.registry import Registry

    return select_dataset(args.dataset, root=args.root, split=getattr(args, "split", None),
                          sequences=split_names(getattr(args, "sequences", None)) or None,
                          registry=Registry(args.plugin or []))


def _experiment(args: argparse.Namespace) -> Any:
    from stt_bench.api import make_experiment

    return make_experiment(args.experiment, fps=args.fps)


def cmd_run(args: argparse.Namespace) -> int:
    """stt_bench.run, then stt_bench.report of what it ran (the same functions a notebook
    calls)."""
    from stt_bench import api

    trackers = split_names(args.trackers)
    if not trackers:
        raise UsageError("--trackers needs at least one name (see `stt-bench list trackers`)")
    overrides = parse_sets(args.set, trackers)
    registry = _registry(args)
    for name in trackers:  # fail fast on unknown names and bad --set before loading data
        from stt_bench.contract.tracker import build_params

        build_params(registry.tracker_spec(name), overrides.get(name))
    dataset = _load_dataset(args)
    exp = _experiment(args)
    summary = api.run(
        trackers, dataset, experiment=exp, results=args.results, params=overrides,
        seed=args.seed, jobs=args.jobs, threads=args.threads, executor=args.executor,
        scheduler=args.scheduler, timing=args.timing, force=args.force,
        progress=not args.quiet, plugins=args.plugin or [],
        command=["stt-bench", *sys.argv[1:]],
        timeout_frame=args.timeout_frame or None, timeout_seq=args.timeout_seq or None,
        memory_limit="auto" if args.memory_limit is None else args.memory_limit or None)
    ran = [name for name in trackers if name not in summary.unavailable]
    if not ran:
        raise UsageError("no tracker could run: " + "; ".join(
            f"{name}: {reason}" for name, reason in summary.unavailable.items()))
    print(f"\nRun summary ({dataset.name}, results in {Path(args.results) / dataset.name}):")
    print(summary.table())
    print()
    status = api.report(args.results, dataset, experiment=exp, trackers=ran, plots=False,
                        plugins=args.plugin or [])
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
    from stt_bench import api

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
    return api.report(args.results, _load_dataset(args), experiment=_experiment(args),
                      trackers=split_names(args.trackers) or None, fmt=args.format,
                      out=args.out, precision_threshold=args.precision_threshold,
                      preset=args.preset, plots=not args.no_plots, plugins=args.plugin or [],
                      qualitative_sequences=split_names(args.qualitative_sequences) or None,
                      qualitative_frames=frames or None,
                      qualitative_video=args.qualitative_video,
                      per_sequence=args.per_sequence, cache=not args.no_cache)


def cmd_list(args: argparse.Namespace) -> int:
    registry = _registry(args)
    if args.what == "trackers":
        from stt_bench.contract.tracker import build_params, describe_params

        for name, spec in registry.trackers().items():
            reason = spec.unavailable(build_params(spec))
            note = f" [unavailable: {reason}]" if reason else ""
            print(f"{name:<14} {spec.source:<12} {spec.description}{note}")
            if args.verbose:
                for pname, ptype, default in describe_params(spec.params):
                    print(f"{'':<16}{spec.name}.{pname} ({ptype}) = {default!r}")
        if not registry.trackers():
            print("(no trackers registered)")
        return 0
    from stt_bench.datasets.listing import describe_datasets

    print(f"{'NAME':<16} {'PLUGIN':<10} {'LAYOUT':<10} STATUS; ROOT")
    for row in describe_datasets(registry):
        print(f"{row['name']:<16} {row.get('source', ''):<10} {row.get('layout', ''):<10} "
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
