"""Command-line interface: argument parsing only; each command calls the Python API."""

from __future__ import annotations

import argparse
import sys
import textwrap
import warnings
from collections.abc import Iterator
from typing import Any

from stt_bench import __version__
from stt_bench.cli.commands import (
    cmd_download,
    cmd_list,
    cmd_pack,
    cmd_report,
    cmd_run,
    cmd_serve,
    cmd_train,
)
from stt_bench.errors import SttBenchError, install_warning_format, one_line
from stt_bench.execution.settings import DEFAULT_DATASET

#: stt_bench.evaluation.PRESETS' names, spelled out so that parsing imports no numpy
PRESET_NAMES = ["otb", "got10k", "pysot", "pytracking", "lasot", "got10k-uav"]

__all__ = ["build_parser", "main", "plugin_commands"]


EXAMPLES = """\
examples:
  stt-bench run --trackers ours,rtmdnet,csrt          # embedded synthetic set, no data needed
  stt-bench run --trackers kcf --dataset otb --root ~/data/OTB100 --jobs 2
  stt-bench run --trackers csrt --set csrt.padding=3 --sequences seq001,seq002
  stt-bench report --dataset otb --root ~/data/OTB100 --format latex --out report/
  stt-bench run --trackers kcf,csrt,dsst,ours --experiment realtime --set realtime.fps=30
  stt-bench run --trackers dsst --experiment vot-supervised --dataset vot --root ~/data/vot2018
  stt-bench serve --tracker dsst                      # TraX on stdio, for vot-toolkit
  stt-bench track --tracker csrt --source clip.mp4 --init 400,180,130,90 --realtime --jsonl -
  stt-bench list trackers            # also: list datasets, list experiments
  stt-bench pack --dataset got10k-test --root ~/data/GOT-10k --tracker dsst
  stt-bench train --tracker ours --dataset stt-synth-full --split train --out ours.pt

Results go to <results>/<dataset>/<tracker>/<sequence>.txt (x,y,w,h per frame) with
<sequence>_time.txt (seconds per frame) and run.json (the manifest); a rerun skips complete
sequences. Docs: docs/ in the source tree.
"""


def plugin_commands(argv: list[str]) -> list[Any]:
    """The actions plugins add under ``stt-bench dataset`` (the stt_bench_cli_commands hook),
    e.g. stt_synth's ``generate``. Collected only when ``argv`` is a ``dataset`` command, so
    every other command and ``--help`` load no plugin to build their parser."""
    pre = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    pre.add_argument("--plugin", action="append", default=[])
    pre.add_argument("command", nargs="?")
    try:
        known, _ = pre.parse_known_args(argv)
    except argparse.ArgumentError:  # e.g. a bare --plugin: the real parser says what is wrong
        return []
    if known.command != "dataset":
        return []
    from stt_bench.registry import Registry

    return list(Registry(known.plugin).commands().values())


def _add_plugin_commands(ds_sub: Any, commands: list[Any]) -> None:
    """Each plugin action as a ``stt-bench dataset`` subcommand; one that clashes with a
    built-in action or whose options fail to build is one warning line, the rest still load."""
    from stt_bench.registry import PluginWarning

    for spec in commands:
        if spec.name in ds_sub.choices:
            warnings.warn(f"stt-bench: plugin {spec.source!r} adds `{spec.command}`, which "
                          "stt-bench already has; left out", PluginWarning, stacklevel=2)
            continue
        options = argparse.ArgumentParser(add_help=False)
        try:
            if spec.arguments is not None:
                spec.arguments(options)
            argparse.ArgumentParser(parents=[options])  # e.g. its own -h: a clash, caught here
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not break the CLI
            warnings.warn(f"stt-bench: plugin {spec.source!r} failed to add the options of "
                          f"`{spec.command}`: {type(exc).__name__}: {exc}", PluginWarning,
                          stacklevel=2)
            continue
        cmd = ds_sub.add_parser(spec.name, parents=[options], help=spec.help,
                                description=spec.description or spec.help)
        cmd.set_defaults(func=spec.run)


class ExperimentNames:
    """The registered experiments' names, as argparse ``choices``: the registry is built
    only when a name is checked or listed, so ``--help`` and a command without
    ``--experiment`` load no plugin for it; ``--plugin`` modules given on the command line
    count."""

    def __init__(self, plugins: list[str]) -> None:
        self.plugins = plugins
        self._names: list[str] | None = None

    def _load(self) -> list[str]:
        if self._names is None:
            from stt_bench.registry import Registry

            self._names = list(Registry(self.plugins).experiments())
        return self._names

    def __contains__(self, name: object) -> bool:
        return name in self._load()

    def __iter__(self) -> Iterator[str]:
        return iter(self._load())


def _plugins_in(argv: list[str]) -> list[str]:
    """The --plugin values of ``argv`` (before the real parser runs)."""
    pre = argparse.ArgumentParser(add_help=False, exit_on_error=False)
    pre.add_argument("--plugin", action="append", default=[])
    try:
        return pre.parse_known_args(argv)[0].plugin
    except argparse.ArgumentError:  # a bare --plugin: the real parser says what is wrong
        return []


def _shared_parsers(plugins: list[str]) -> dict[str, argparse.ArgumentParser]:
    """The option groups several commands share: --plugin, the dataset selection, the
    experiment."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--plugin", action="append", metavar="MODULE_OR_FILE.py",
                        help="load a plugin module or .py file (repeatable); "
                             "STT_BENCH_PLUGINS adds more")
    data = argparse.ArgumentParser(add_help=False)
    data.add_argument("--dataset", default=DEFAULT_DATASET,
                      help=f"dataset name (default: {DEFAULT_DATASET}, the embedded synthetic "
                           "set; see `stt-bench list datasets`)")
    data.add_argument("--root", help="dataset folder (overrides STT_BENCH_DATA and the config)")
    data.add_argument("--sequences", metavar="A,B", help="only these sequences")
    data.add_argument("--split", help="train, test or all (default: test where the dataset "
                                      "has splits, else all)")
    experiment = argparse.ArgumentParser(add_help=False)
    experiment.add_argument(
        "--experiment", default="ope", choices=ExperimentNames(plugins), metavar="NAME",
        help="protocol (default ope; `stt-bench list experiments -v` lists them with their "
             "options): tre = OTB's 20 start frames, sre = OTB's 12 perturbed initial boxes, "
             "realtime = a camera at realtime.fps that the tracker must keep up with (see "
             "docs/evaluation.md), vot-supervised = VOT's reset-based protocol with "
             "accuracy, robustness and EAO; set options with --set NAME.OPTION=VALUE")
    experiment.add_argument("--fps", type=float, default=None,
                            help="camera frame rate of --experiment realtime (default 30): "
                                 "the same as --set realtime.fps=FPS")
    return {"common": common, "data": data, "experiment": experiment}


def _add_run(sub: Any, shared: dict[str, argparse.ArgumentParser]) -> None:
    fmt = argparse.RawDescriptionHelpFormatter
    run = sub.add_parser("run", parents=[shared["common"], shared["data"],
                                         shared["experiment"]], formatter_class=fmt,
                         help="run trackers over a dataset and print the comparison table",
                         description=textwrap.dedent("""\
        Run each tracker on each sequence in the common timed loop (frames are decoded in a
        prefetch thread; only init/update are timed), write the results atomically, then
        print the comparison table. Complete sequences are skipped, so an interrupted run
        resumes; a tracker that raises is recorded and the run goes on (exit status 1)."""))
    run.add_argument("--trackers", required=True, metavar="A,B",
                     help="comma-separated tracker names, e.g. ours,rtmdnet,csrt")
    run.add_argument("--results", default="results", help="results folder (default: ./results)")
    run.add_argument("--jobs", type=int, default=1,
                     help="worker processes; each gets cores/jobs threads (default 1)")
    run.add_argument("--threads", type=int, help="threads per job (default: cores / jobs)")
    run.add_argument("--timeout-frame", type=float, default=300.0, metavar="S",
                     help="a tracker that gives no frame for S seconds is killed and its run "
                          "recorded as failed (default 300; 0: no watchdog)")
    run.add_argument("--timeout-seq", type=float, default=0.0, metavar="S",
                     help="the same for a whole run of a sequence (default 0: none)")
    run.add_argument("--memory-limit", type=float, metavar="MIB",
                     help="the same for a job whose process uses more than MIB MiB of memory "
                          "(default: 80%% of this machine's; 0: none)")
    run.add_argument("--executor", default="local", choices=["local", "dask"],
                     help="where jobs run: local (this machine; --jobs processes) or dask "
                          "(pip install stt-bench[dask]; see docs/distributed.md)")
    run.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                     help="a running Dask scheduler (default with --executor dask: a "
                          "LocalCluster sized to this machine)")
    run.add_argument("--timing", default="parallel", choices=["parallel", "serial"],
                     help="serial: one timed job per host at a time, so FPS is measured on a "
                          "machine that no other job of the run slows down (dask)")
    run.add_argument("--force", action="store_true", help="re-run complete sequences")
    run.add_argument("--set", action="append", metavar="NAME.PARAM=VALUE",
                     help="set a tracker parameter or an option of the experiment "
                          "(repeatable), e.g. csrt.padding=3, realtime.fps=60")
    run.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)


def _add_report(sub: Any, shared: dict[str, argparse.ArgumentParser]) -> None:
    rep = sub.add_parser("report", parents=[shared["common"], shared["data"],
                                            shared["experiment"]],
                         formatter_class=argparse.RawDescriptionHelpFormatter,
                         help="evaluate stored results: tables and plots",
                         description="Evaluate the results in --results against the dataset's "
                                     "ground truth (our layout, or got10k / pysot / pytracking "
                                     "/ OTB .mat results) and write tables and plots.")
    rep.add_argument("--results", default="results", help="results folder (default: ./results)")
    rep.add_argument("--trackers", metavar="A,B", help="only these trackers (default: all found)")
    rep.add_argument("--format", default="md", choices=["md", "csv", "latex", "json"],
                     help="table format printed (default md)")
    rep.add_argument("--out", help="write tables, plots (PNG, PDF) and index.html here")
    rep.add_argument("--precision-threshold", type=float, metavar="PX",
                     help="ranking threshold in pixels (default: the dataset's; STT 50, OTB 20)")
    rep.add_argument("--preset", default=None, choices=PRESET_NAMES,
                     help="metric rules (default: the dataset's benchmark's, e.g. lasot for "
                          "LaSOT; otb, the MATLAB toolkit's, for the others)")
    rep.add_argument("--set", action="append", metavar="EXPERIMENT.OPTION=VALUE",
                     help="an option of the experiment whose results to read (repeatable), "
                          "e.g. realtime.fps=60")
    rep.add_argument("--no-plots", action="store_true", help="tables only")
    rep.add_argument("--per-sequence", action="store_true",
                     help="print the per-sequence table (a row per sequence, each tracker's "
                          "AUC, precision, FPS) instead of the summary (md, latex or json)")
    rep.add_argument("--no-cache", action="store_true",
                     help="read and score every result file again (by default a tracker whose "
                          "files are unchanged since an earlier report is not re-read; "
                          "STT_BENCH_EVAL_CACHE=off does the same)")
    rep.add_argument("--qualitative", action="store_true",
                     help="the paper's Fig. 5: chosen frames with every tracker's box, one PNG "
                          "grid (drawn with every --out report; this flag asks for it)")
    rep.add_argument("--qualitative-sequences", metavar="A,B",
                     help="sequences of the qualitative figure (default: the 3 where the "
                          "trackers disagree most)")
    rep.add_argument("--qualitative-frames", metavar="N,M",
                     help="frame numbers (as the images are numbered) of each row (default: 4 "
                          "evenly spaced)")
    rep.add_argument("--qualitative-video", action="store_true",
                     help="also one mp4 per qualitative sequence with all trackers' boxes")
    rep.set_defaults(func=cmd_report)


def _add_pack(sub: Any, shared: dict[str, argparse.ArgumentParser]) -> None:
    pack = sub.add_parser("pack", parents=[shared["common"], shared["data"]],
                          help="write a tracker's test results as a benchmark server's archive",
                          description="GOT-10k and TrackingNet withhold their test ground "
                                      "truth: write the zip their evaluation servers take "
                                      "(--dataset got10k-test or trackingnet).")
    pack.add_argument("--results", default="results", help="results folder (default: "
                                                           "./results)")
    pack.add_argument("--tracker", required=True, help="the tracker whose results to pack")
    pack.add_argument("--out", help="the archive (default: <tracker>-<dataset>.zip)")
    pack.set_defaults(func=cmd_pack, experiment="ope", fps=None)


def _add_download(ds_sub: Any) -> None:
    dl = ds_sub.add_parser(
        "download", help="fetch a public benchmark, unpack it, record its root",
        description="Fetch NAME's archives (resuming an interrupted download), check them, "
                    "unpack them into the layout its loader reads and set its root in "
                    "datasets.toml. For benchmarks behind a registration it says where to "
                    "get them.")
    dl.add_argument("name", help="dataset name, e.g. tc128, lasot, otb or vot2018")
    dl.add_argument("--to", help="the dataset folder to create (default: $STT_BENCH_DATA/NAME "
                                 "if set, else ./NAME)")
    dl.add_argument("--keep-archives", action="store_true",
                    help="keep the downloaded archives after unpacking")
    dl.add_argument("--quiet", action="store_true", help="no progress bar")
    dl.set_defaults(func=cmd_download)


def _add_list_train_serve(sub: Any, shared: dict[str, argparse.ArgumentParser]) -> None:
    fmt = argparse.RawDescriptionHelpFormatter
    lst = sub.add_parser("list", parents=[shared["common"]],
                         help="list registered trackers, datasets or experiments")
    lst.add_argument("what", choices=["trackers", "datasets", "experiments"])
    lst.add_argument("-v", "--verbose", action="store_true", help="show parameters / details")
    lst.set_defaults(func=cmd_list)

    train = sub.add_parser("train", parents=[shared["common"]], formatter_class=fmt,
                           help="offline training of a tracker that supports it",
                           description="Offline (multi-domain) training, e.g. "
                                       "stt-bench train --tracker ours --dataset stt-synth-full "
                                       "--split train --out ours.pt")
    train.add_argument("--tracker", required=True)
    train.add_argument("--dataset", default="stt-synth-full")
    train.add_argument("--root")
    train.add_argument("--split", default="train", help="train (default), test or all")
    train.add_argument("--out", required=True, help="weights file to write")
    train.add_argument("--epochs", type=int)
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--set", action="append", metavar="TRACKER.PARAM=VALUE")
    train.add_argument("--no-resume", action="store_true",
                       help="ignore an existing checkpoint beside --out")
    train.add_argument("--quiet", action="store_true")
    train.set_defaults(func=cmd_train)

    srv = sub.add_parser("serve", parents=[shared["common"]], formatter_class=fmt,
                         help="serve a tracker over the TraX protocol on stdin/stdout",
                         description="Serve one tracker to vot-toolkit or any TraX client, "
                                     "e.g. in trackers.ini: command = stt-bench serve "
                                     "--tracker dsst (see docs/plugins.md)")
    from stt_bench.trax.serve import add_serve_arguments  # light: trax is imported when serving

    add_serve_arguments(srv, plugin=False)  # the same options as python -m stt_bench.trax
    srv.set_defaults(func=cmd_serve)


def build_parser(commands: list[Any] | None = None,
                 plugins: list[str] | None = None) -> argparse.ArgumentParser:
    """The whole parser; ``commands``: plugin actions for ``stt-bench dataset`` (see
    :func:`plugin_commands`); ``plugins``: the --plugin values, whose experiments
    ``--experiment`` accepts."""
    shared = _shared_parsers(list(plugins or []))
    parser = argparse.ArgumentParser(
        prog="stt-bench", formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=EXAMPLES,
        description="Benchmark real-time surgical-instrument trackers with OTB one-pass "
                    "evaluation (success AUC, precision at the dataset's pixel threshold, FPS).")
    parser.add_argument("--version", action="version", version=f"stt-bench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_run(sub, shared)
    _add_report(sub, shared)
    _add_pack(sub, shared)
    _add_list_train_serve(sub, shared)

    from stt_bench.cli import track  # argparse only at import: --help stays light

    track.add_track_parser(sub, shared["common"])

    # --plugin here (before ACTION) loads plugins that add actions, e.g. `generate` (stt_synth)
    ds = sub.add_parser("dataset", parents=[shared["common"]], help="dataset tools")
    ds_sub = ds.add_subparsers(dest="dataset_command", metavar="ACTION", required=True)
    track.add_dataset_import_parser(ds_sub)
    _add_download(ds_sub)
    _add_plugin_commands(ds_sub, commands or [])
    return parser


def main(argv: list[str] | None = None) -> int:
    install_warning_format()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        commands = plugin_commands(argv)
    except LookupError as exc:  # RegistryError: a --plugin typo, two plugins adding one action
        print(f"stt-bench: error: {one_line(exc)}", file=sys.stderr)
        return 2
    parser = build_parser(commands, _plugins_in(argv))
    try:
        args = parser.parse_args(argv)
    except SttBenchError as exc:  # a --plugin typo met while checking --experiment
        print(f"stt-bench: error: {one_line(exc)}", file=sys.stderr)
        return 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (SttBenchError, FileNotFoundError, NotADirectoryError) as exc:
        # the user's to fix: one line, exit status 2, no traceback
        print(f"stt-bench: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("stt-bench: interrupted; complete sequences are kept, rerun to resume",
              file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
