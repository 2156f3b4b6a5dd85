"""Reports: formatting only. Tables, plots, the qualitative strip, html and the VOT report of
an evaluation that :mod:`stt_bench.evaluation.scoring` computed."""

from stt_bench.reports.report import FORMATS, run_report, write_report

__all__ = ["FORMATS", "run_report", "write_report"]
