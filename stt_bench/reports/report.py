"""Reports: find stored results, evaluate them, print the table, write tables, plots, html.

:func:`run_report` is what ``stt-bench report`` (and the end of ``stt-bench run``) calls;
:func:`evaluate_results` is the same without any output, for scripts.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, TextIO

from stt_bench.datasets.base import Dataset
from stt_bench.evaluation import (
    EvaluationResult,
)
from stt_bench.evaluation.scoring import evaluate_experiment, evaluate_results, experiments_found
from stt_bench.experiments.base import Experiment
from stt_bench.experiments.otb import OPE
from stt_bench.experiments.vot import VotSupervised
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
    :func:`evaluate_results`). Warnings and the list of missing results go to ``log``
    (default stderr). Returns 0, or 1 when some tracker has failed sequences (or nothing was
    found).
    """
    log = sys.stderr if log is None else log
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r} (choose one of: {', '.join(FORMATS)})")
    from stt_bench.reports.tables import format_sequence_table, format_table

    if per_sequence and fmt == "csv":
        raise ValueError("the per-sequence table comes in md, latex or json (for a CSV, "
                         "stt_bench.evaluate gives one row per tracker and sequence)")
    table = format_sequence_table if per_sequence else format_table
    exp = experiment if experiment is not None else OPE()

    def write_out(**ope: Any) -> None:  # every experiment's pages, when --out is given
        if out is not None:
            _write_all(dataset, Path(results_dir), Path(out), trackers=trackers,
                       precision_threshold=precision_threshold, preset=preset, plots=plots,
                       qualitative=qualitative, **ope)
            print(f"report written to {Path(out) / 'index.html'}", file=log)

    if isinstance(exp, VotSupervised):
        from stt_bench.evaluation.vot_scoring import evaluate_vot
        from stt_bench.reports.vot import format_vot_table

        vot = evaluate_vot(dataset, Path(results_dir), exp, trackers)
        if not vot.trackers:
            print(f"stt-bench report: no VOT supervised results for dataset {dataset.name!r} "
                  f"under {results_dir} (looked for <results>/{dataset.name}/<tracker>/"
                  f"{exp.folder}/<seq>/<seq>_001.txt)", file=log)
            return 1
        stream.write(format_vot_table(vot, "json" if fmt == "json" else
                                      "csv" if fmt == "csv" else "md"))
        write_out()
        return 1 if any(t.failed for t in vot.trackers.values()) else 0
    if not isinstance(exp, OPE):
        result, _ = evaluate_experiment(dataset, results_dir, exp, trackers=trackers,
                                        precision_threshold=precision_threshold, preset=preset)
        if not result.trackers:
            print(f"stt-bench report: no {exp.title} results for dataset {dataset.name!r} "
                  f"under {results_dir} (looked for <results>/{dataset.name}/<tracker>/"
                  f"{exp.folder}/<seq>/<seq>_001.txt)", file=log)
            return 1
        _log_result(result, dataset, log)
        stream.write(table(result, fmt))
        write_out()
        return 1 if any(t.failed for t in result.trackers.values()) else 0

    result, found, notes = evaluate_results(dataset, results_dir, trackers=trackers,
                                            precision_threshold=precision_threshold,
                                            preset=preset, cache=cache)
    if not found:
        others = [e for e in experiments_found(dataset, results_dir) if not isinstance(e, OPE)]
        if others:
            print(f"stt-bench report: no OPE results for dataset {dataset.name!r}; results of "
                  f"{', '.join(e.folder for e in others)} are there (pass --experiment)", file=log)
            write_out()
            return 0 if out is not None else 1
        others = sorted(p.name for p in Path(results_dir).glob("*/*/run.json")
                        for p in [p.parent.parent] if p.name != dataset.name) \
            if Path(results_dir).is_dir() else []
        hint = (f"; results of {', '.join(dict.fromkeys(others))} are there: pass "
                f"--dataset {others[0]} (and --root)") if others else ""
        print(f"stt-bench report: no results for dataset {dataset.name!r} under {results_dir} "
              "(looked for <results>/<dataset>/<tracker>/<seq>.txt and the got10k, pysot, "
              f"pytracking and OTB .mat layouts){hint}", file=log)
        return 1
    _log_result(result, dataset, log)
    stream.write(table(result, fmt))
    write_out(ope=(result, found))
    failed = any(t.failed for t in result.trackers.values())
    return 1 if failed else 0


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
               plots: bool,
               ope: tuple[EvaluationResult, dict[str, TrackerResults]] | None = None,
               qualitative: dict[str, Any] | None = None) -> None:
    """Every experiment with results: OPE in ``out``, the others in ``out/<folder>``."""
    experiments = experiments_found(dataset, results_dir)
    pages = [(e.title, e.folder) for e in experiments]
    if not any(isinstance(e, OPE) for e in experiments) and ope is None:
        _write_links_page(out, dataset.name, pages)
    for exp in experiments:
        if isinstance(exp, OPE):
            result, found = ope if ope is not None else evaluate_results(
                dataset, results_dir, trackers=trackers,
                precision_threshold=precision_threshold, preset=preset)[:2]
            write_report(result, out, dataset=dataset, found=found, plots=plots,
                         pages=pages, here="", qualitative=qualitative)
        elif isinstance(exp, VotSupervised):
            from stt_bench.evaluation.vot_scoring import evaluate_vot
            from stt_bench.reports.html import experiment_links
            from stt_bench.reports.vot import write_vot_report

            vot = evaluate_vot(dataset, results_dir, exp, trackers)
            if vot.trackers:
                write_vot_report(vot, out / exp.folder, experiment_links(pages, exp.folder))
        else:
            result, _ = evaluate_experiment(dataset, results_dir, exp, trackers=trackers,
                                            precision_threshold=precision_threshold,
                                            preset=preset)
            write_report(result, out / exp.folder, dataset=None, found=None, plots=plots,
                         pages=pages, here=exp.folder)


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
