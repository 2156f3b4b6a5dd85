"""Reports: find stored results, evaluate them, print the table, write tables, plots, html.

:func:`run_report` is what ``stt-bench report`` (and the end of ``stt-bench run``) calls;
:func:`evaluate_results` is the same without any output, for scripts.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import TextIO

from stt_bench.datasets.base import Dataset
from stt_bench.evaluation import EvaluationResult, evaluate
from stt_bench.foreign import TrackerResults, find_results
from stt_bench.results import ResultFileError, atomic_write_text

__all__ = ["evaluate_results", "run_report"]

FORMATS = ("md", "csv", "latex", "json")


def _check_lengths(dataset: Dataset, found: dict[str, TrackerResults]) -> list[str]:
    """Errors for longer result files, warnings (naming the file) for shorter ones."""
    notes: list[str] = []
    for tr in found.values():
        notes.extend(tr.notes)
        for seq, boxes in tr.boxes.items():
            n_gt = len(dataset[seq])
            path = tr.files[seq]
            if len(boxes) > n_gt:
                raise ResultFileError(
                    f"{path}: {len(boxes)} boxes but sequence {seq!r} has {n_gt} ground-truth "
                    f"rows (frames {dataset[seq].start_frame}-"
                    f"{dataset[seq].start_frame + n_gt - 1}); a result may not be longer")
            if len(boxes) < n_gt:
                notes.append(f"{path}: {len(boxes)} boxes for {n_gt} ground-truth rows; padded "
                             f"the last {n_gt - len(boxes)} frame(s) with the previous box "
                             "(OTB rule)")
    return notes


def evaluate_results(dataset: Dataset, results_dir: Path, *, trackers: list[str] | None = None,
                     precision_threshold: float | None = None, preset: str = "otb"
                     ) -> tuple[EvaluationResult, dict[str, TrackerResults], list[str]]:
    """Find, check and evaluate the stored results; returns (result, found, notes)."""
    skipped: list[str] = []
    found = find_results(dataset, Path(results_dir), trackers, skipped=skipped)
    notes = skipped + _check_lengths(dataset, found)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # padding is reported above, naming the file
        result = evaluate(
            dataset, {t: tr.boxes for t, tr in found.items()}, preset=preset,
            precision_threshold=precision_threshold,
            fps={t: tr.fps for t, tr in found.items()},
            failed={t: list(tr.failed) for t, tr in found.items()},
        )
    result.warnings = notes + [w for w in result.warnings if "padded" not in w]
    return result, found, notes


def run_report(dataset: Dataset, results_dir: Path, *, trackers: list[str] | None = None,
               fmt: str = "md", out: Path | None = None, precision_threshold: float | None = None,
               preset: str = "otb", plots: bool = True, stream: TextIO = sys.stdout,
               log: TextIO | None = None) -> int:
    """Evaluate the results under ``results_dir`` for ``dataset`` and report them.

    Prints the table in ``fmt`` (only that, so any format can be piped) to ``stream``. With
    ``out`` it also writes
    table.md/.csv/.tex/.json, the plots (PNG + PDF, unless ``plots`` is False) and index.html.
    Warnings and the list of missing results go to ``log`` (default stderr).
    Returns 0, or 1 when some tracker has failed sequences (or nothing was found).
    """
    log = sys.stderr if log is None else log
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r} (choose one of: {', '.join(FORMATS)})")
    from stt_bench.report.tables import format_table

    result, found, notes = evaluate_results(dataset, results_dir, trackers=trackers,
                                            precision_threshold=precision_threshold,
                                            preset=preset)
    if not found:
        print(f"stt-bench report: no results for dataset {dataset.name!r} under {results_dir} "
              "(looked for <results>/<dataset>/<tracker>/<seq>.txt and the got10k, pysot, "
              "pytracking and OTB .mat layouts)", file=log)
        return 1
    for note in result.warnings:
        print(f"warning: {note}", file=log)
    for name, t in result.trackers.items():
        if t.missing:
            print(f"{name}: missing results for {len(t.missing)} of {len(dataset)} sequences: "
                  f"{', '.join(t.missing)}", file=log)
        if t.failed:
            print(f"{name}: failed on {len(t.failed)} sequence(s) (see the .error.txt files): "
                  f"{', '.join(t.failed)}", file=log)

    stream.write(format_table(result, fmt))
    if out is not None:
        write_report(result, Path(out), dataset=dataset, found=found, plots=plots)
        print(f"report written to {Path(out) / 'index.html'}", file=log)
    failed = any(t.failed for t in result.trackers.values())
    return 1 if failed else 0


def write_report(result: EvaluationResult, out: Path, *, dataset: Dataset | None = None,
                 found: dict[str, TrackerResults] | None = None, plots: bool = True
                 ) -> list[Path]:
    """Write the tables, the plots and index.html into ``out``; returns the files written."""
    from stt_bench.report.tables import format_table

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for ext, fmt in (("md", "md"), ("csv", "csv"), ("tex", "latex"), ("json", "json")):
        path = out / f"table.{ext}"
        atomic_write_text(path, format_table(result, fmt))
        written.append(path)
    figures: list[Path] = []
    if plots:
        from stt_bench.report.plots import write_plots

        figures = write_plots(result, out)
        if dataset is not None and found:
            from stt_bench.report.qualitative import write_qualitative

            figures += write_qualitative(result, dataset,
                                         {t: tr.boxes for t, tr in found.items()}, out)
    written += figures
    from stt_bench.report.html import write_index

    written.append(write_index(result, out, figures))
    return written


