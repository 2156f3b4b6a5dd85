"""The report: the printed table of one experiment, and with ``--out`` the tables, plots and
html of every experiment that has results.

:func:`run_report` is what ``stt-bench report`` (and the end of ``stt-bench run``) calls; the
scores come from :mod:`stt_bench.evaluation.scoring`, this module only formats them.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

from stt_bench.datasets.base import Dataset
from stt_bench.evaluation import (
    EvaluationResult,
)
from stt_bench.evaluation.scoring import ExperimentScores, experiments_found, score
from stt_bench.experiments.base import Experiment
from stt_bench.experiments.catalog import make_experiment
from stt_bench.results.discovery import TrackerResults
from stt_bench.results.store import atomic_write_text

__all__ = ["FORMATS", "run_report", "write_report"]


FORMATS = ("md", "csv", "latex", "json")


def run_report(dataset: Dataset, results_dir: Path, *, trackers: list[str] | None = None,
               fmt: str = "md", out: Path | None = None, precision_threshold: float | None = None,
               preset: str = "otb", plots: bool = True, stream: TextIO = sys.stdout,
               log: TextIO | None = None, experiment: Experiment | None = None,
               qualitative: dict[str, Any] | None = None, per_sequence: bool = False,
               cache: bool = True) -> int:
    """Evaluate the results under ``results_dir`` for ``dataset`` and report them.

    Prints the table of ``experiment`` (default OPE) in ``fmt`` (only that, so any format can
    be piped) to ``stream``. With ``out`` it also writes table.md/.csv/.tex/.json, the plots
    (PNG + PDF, unless ``plots`` is False) and index.html for every experiment that has
    results (OPE in ``out``, the others in ``out/<experiment>/``), each page linking the rest.
    ``qualitative`` ({"sequences": [...], "frames": [...], "video": bool}) chooses what the
    qualitative figure (the paper's Fig. 5) shows; by default three sequences where the
    trackers disagree most, four frames each.
    ``per_sequence`` prints the per-sequence table (rows = sequences; md, latex or json)
    instead of the summary. ``cache=False`` reads and scores every result file afresh (see
    :func:`~stt_bench.evaluation.scoring.evaluate_results`). Warnings and the list of missing
    results go to ``log`` (default stderr). Returns 0, or 1 when some tracker has failed
    sequences (or nothing was found).
    """
    log = sys.stderr if log is None else log
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r} (choose one of: {', '.join(FORMATS)})")
    if per_sequence and fmt == "csv":
        raise ValueError("the per-sequence table comes in md, latex or json (for a CSV, "
                         "stt_bench.evaluate gives one row per tracker and sequence)")
    if dataset.withheld:  # nothing to score against: say where results are scored instead
        stream.write(dataset.withheld + "\n")
        return 0
    exp = experiment if experiment is not None else make_experiment("ope")

    def write_out(ope: ExperimentScores | None = None) -> None:  # every experiment's pages
        if out is not None:
            _write_all(dataset, Path(results_dir), Path(out), trackers=trackers,
                       precision_threshold=precision_threshold, preset=preset, plots=plots,
                       qualitative=qualitative, ope=ope)
            print(f"report written to {Path(out) / 'index.html'}", file=log)

    scores = score(dataset, results_dir, exp, trackers=trackers,
                   precision_threshold=precision_threshold, preset=preset, cache=cache)
    if scores.empty:
        return _nothing_found(scores, dataset, Path(results_dir), log, write_out, out)
    stream.write(_format(scores, dataset, fmt, per_sequence, log))
    write_out(scores if scores.found is not None else None)
    return 1 if scores.failed else 0


def _format(scores: ExperimentScores, dataset: Dataset, fmt: str, per_sequence: bool,
            log: TextIO) -> str:
    """The table of ``scores`` in ``fmt`` (warnings and missing results go to ``log``)."""
    from stt_bench.evaluation.vot_scoring import VotEvaluation

    if isinstance(scores.result, VotEvaluation):
        from stt_bench.reports.vot import format_vot_table

        return format_vot_table(scores.result, "json" if fmt == "json" else
                                "csv" if fmt == "csv" else "md")
    from stt_bench.reports.tables import format_sequence_table, format_table

    _log_result(scores.result, dataset, log)
    table = format_sequence_table if per_sequence else format_table
    return table(scores.result, fmt)


def _nothing_found(scores: ExperimentScores, dataset: Dataset, results_dir: Path,
                   log: TextIO, write_out: Callable[[], None], out: Path | None) -> int:
    """Say where the results were looked for (and which other results are there)."""
    exp = scores.experiment
    looked = scores.analysis.looked_for(dataset, exp)
    if exp.folder:
        print(f"stt-bench report: no {exp.title} results for dataset {dataset.name!r} "
              f"under {results_dir} (looked for {looked})", file=log)
        return 1
    others = [e for e in experiments_found(dataset, results_dir) if e.folder]
    if others:
        print(f"stt-bench report: no OPE results for dataset {dataset.name!r}; results of "
              f"{', '.join(e.folder for e in others)} are there (pass --experiment)", file=log)
        write_out()
        return 0 if out is not None else 1
    elsewhere = sorted(p.name for p in results_dir.glob("*/*/run.json")
                       for p in [p.parent.parent] if p.name != dataset.name) \
        if results_dir.is_dir() else []
    hint = (f"; results of {', '.join(dict.fromkeys(elsewhere))} are there: pass "
            f"--dataset {elsewhere[0]} (and --root)") if elsewhere else ""
    print(f"stt-bench report: no results for dataset {dataset.name!r} under {results_dir} "
          f"(looked for {looked}){hint}", file=log)
    return 1


def _log_result(result: EvaluationResult, dataset: Dataset, log: TextIO) -> None:
    for note in result.warnings:
        print(f"warning: {note}", file=log)
    for name, t in result.trackers.items():
        if t.missing:
            print(f"{name}: missing results for {len(t.missing)} of {len(dataset)} sequences: "
                  f"{', '.join(t.missing)}", file=log)
        if t.failed:
            print(f"{name}: failed on {len(t.failed)} sequence(s) (see the .error.txt files): "
                  f"{', '.join(t.failed)}", file=log)


def _write_all(dataset: Dataset, results_dir: Path, out: Path, *,
               trackers: list[str] | None, precision_threshold: float | None, preset: str,
               plots: bool, ope: ExperimentScores | None = None,
               qualitative: dict[str, Any] | None = None) -> None:
    """Every experiment with results: OPE in ``out``, the others in ``out/<folder>``."""
    from stt_bench.evaluation.vot_scoring import VotEvaluation

    experiments = experiments_found(dataset, results_dir)
    pages = [(e.title, e.folder) for e in experiments]
    if all(e.folder for e in experiments) and ope is None:
        _write_links_page(out, dataset.name, pages)
    for exp in experiments:
        scores = ope if ope is not None and not exp.folder else score(
            dataset, results_dir, exp, trackers=trackers,
            precision_threshold=precision_threshold, preset=preset)
        if isinstance(scores.result, VotEvaluation):
            from stt_bench.reports.html import experiment_links
            from stt_bench.reports.vot import write_vot_report

            if scores.result.trackers:
                write_vot_report(scores.result, out / exp.folder,
                                 experiment_links(pages, exp.folder))
            continue
        write_report(scores.result, out / exp.folder,
                     dataset=dataset if scores.found is not None else None,
                     found=scores.found, plots=plots, pages=pages, here=exp.folder,
                     qualitative=qualitative if scores.found is not None else None)


def _write_links_page(out: Path, dataset: str, pages: list[tuple[str, str]]) -> None:
    import html

    links = "".join(f'<li><a href="{html.escape(folder)}/index.html">{html.escape(title)}'
                    "</a></li>" for title, folder in pages)
    atomic_write_text(out / "index.html", f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>stt-bench report: {html.escape(dataset)}
</title></head><body><h1>stt-bench report: {html.escape(dataset)}</h1>
<p>Experiments with results:</p><ul>{links}</ul></body></html>
""")


def write_report(result: EvaluationResult, out: Path, *, dataset: Dataset | None = None,
                 found: dict[str, TrackerResults] | None = None, plots: bool = True,
                 pages: list[tuple[str, str]] | None = None, here: str = "",
                 qualitative: dict[str, Any] | None = None) -> list[Path]:
    """Write the tables, the plots and index.html into ``out``; returns the files written.

    ``pages`` (title, folder relative to the report root) are the experiments the index
    links to; ``here`` is this page's own folder ("" = the root)."""
    from stt_bench.reports.tables import format_sequence_table, format_table

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for ext, fmt in (("md", "md"), ("csv", "csv"), ("tex", "latex"), ("json", "json")):
        path = out / f"table.{ext}"
        atomic_write_text(path, format_table(result, fmt))
        written.append(path)
    for ext, fmt in (("md", "md"), ("tex", "latex")):  # table.json has them already
        path = out / f"table_sequences.{ext}"
        atomic_write_text(path, format_sequence_table(result, fmt))
        written.append(path)
    figures: list[Path] = []
    if plots:
        from stt_bench.reports.plots import FigureCache, write_plots

        # one plots.json for the folder: figures whose data is unchanged are not redrawn
        cache = FigureCache(out)
        try:
            figures = write_plots(result, out, cache)
            if dataset is not None and found:
                from stt_bench.reports.qualitative import write_qualitative

                figures += write_qualitative(result, dataset,
                                             {t: tr.boxes for t, tr in found.items()}, out,
                                             **(qualitative or {}), cache=cache)
        finally:
            cache.save()  # what was drawn before a failure need not be drawn again
    written += figures
    from stt_bench.reports.html import write_index

    written.append(write_index(result, out, figures, pages=pages or [], here=here))
    return written
