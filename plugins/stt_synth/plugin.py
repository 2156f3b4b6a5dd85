"""The synthetic datasets' plugin: stt-synth (the default), stt-synth-full and stt-stills, and
the ``stt-bench dataset generate`` action that writes them to a folder."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import stt_bench
from stt_bench.contract import Dataset, DatasetSpec

PRESET_NAMES = ("stt-synth", "stt-synth-full", "stt-stills")


def _preset_loader(name: str) -> Callable[[Path | None], Dataset]:
    def load(root: Path | None) -> Dataset:
        from stt_synth.cache import ensure_preset
        from stt_synth.store import load_generated

        # --root: a folder written by `stt-bench dataset generate`; else the cache
        return load_generated(root if root is not None else ensure_preset(name))

    return load


def _load_stills(root: Path | None) -> Dataset:
    # scikit-image is imported only here, so listing datasets works without the train extra
    from stt_synth.stills import load_stills

    return load_stills(root=root)


@stt_bench.hookimpl
def stt_bench_datasets() -> list[DatasetSpec]:
    return [
        DatasetSpec(
            name="stt-synth", load=_preset_loader("stt-synth"),
            description="synthetic STT stand-in: 8 test sequences, 718 frames at 1920x1080, "
                        "generated on first use (the default dataset)",
            layout="stt", precision_threshold=50.0, needs_root=False),
        DatasetSpec(
            name="stt-synth-full", load=_preset_loader("stt-synth-full"),
            description="synthetic mirror of STT's Table 1: 28 train + 17 test sequences, "
                        "22,591 frames at 1920x1080, generated on first use",
            layout="stt", precision_threshold=50.0, needs_root=False),
        DatasetSpec(
            name="stt-stills", load=_load_stills,
            description="real-photo training sequences: 300 x 20 frames at 480x360 made from "
                        "scikit-image's sample photos (needs the `train` extra)",
            layout="otb", precision_threshold=20.0, needs_root=False),
    ]


def _generate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", metavar="NAME", help=", ".join(PRESET_NAMES)
                        + " (stt-stills needs the `train` extra)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="folder to write; absent or empty (one already holding this "
                             "preset is left as it is)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _generate(args: argparse.Namespace) -> int:
    # the renderer (OpenCV) is imported only when the action runs, never for --help
    from stt_synth.cache import generate_preset

    path = generate_preset(args.name, Path(args.out), progress=not args.quiet)
    print(f"wrote {args.name} in STT layout to {path}")
    return 0


@stt_bench.hookimpl
def stt_bench_cli_commands() -> list[stt_bench.CommandSpec]:
    return [stt_bench.CommandSpec(
        name="generate", help="write a synthetic preset in STT layout",
        description="Write a synthetic preset (the files the cache holds, with their sha256 "
                    "manifest) in STT layout to --out, for other toolkits or another machine; "
                    "a valid cached copy is copied, else it is rendered. Then: stt-bench run "
                    "--dataset NAME --root DIR.",
        arguments=_generate_arguments, run=_generate)]
