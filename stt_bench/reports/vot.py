"""The ``vot-supervised`` report: accuracy, robustness and EAO per tracker, as vot-toolkit.

Reads ``<results>/<dataset>/<tracker>/vot-supervised/<seq>/<seq>_NNN.txt`` (the toolkit's own
layout and text format), scores it with :mod:`stt_bench.evaluation.vot` (checked against
vot-toolkit 0.9.0), and writes a table, a per-sequence table, the EAO curve plot and an
index.html. Differences to the best tracker (by EAO) in per-sequence accuracy and failures
come with a paired bootstrap interval over sequences, as the OPE tables.
"""

from __future__ import annotations

import html
import io
import json
import math
from pathlib import Path

from stt_bench.evaluation.vot_scoring import VotEvaluation
from stt_bench.results.store import atomic_write_text

__all__ = [
    "HEADERS", "SEQUENCE_HEADERS", "caption", "format_vot_sequence_table",
    "format_vot_table", "vot_sequence_rows", "write_vot_report",
]


def _rows(result: VotEvaluation) -> list[list[str]]:
    rows = []
    for name in result.ranking():
        t = result.trackers[name]
        sig = result.significance.get(name)
        d_acc = d_fail = "best"
        if sig is not None:
            d_acc = f"{100 * sig[0]:+.1f} [{100 * sig[1]:+.1f}, {100 * sig[2]:+.1f}]"
            d_fail = f"{sig[3]:+.2f} [{sig[4]:+.2f}, {sig[5]:+.2f}]"
        rows.append([name, f"{t.eao:.3f}", f"{100 * t.overall.accuracy:.1f}",
                     f"{t.overall.failures:.2f}", f"{t.overall.robustness:.3f}",
                     f"{t.fps:.1f}" if math.isfinite(t.fps) else "-",
                     f"{len(t.sequences)}/{result.n_sequences}", d_acc, d_fail])
    return rows


HEADERS = ["Tracker", "EAO", "Accuracy (%)", "Failures / seq.", "Robustness (AR)", "FPS",
           "Sequences", "ΔAccuracy vs best [95% CI]", "ΔFailures vs best [95% CI]"]


def caption(result: VotEvaluation) -> str:
    e = result.experiment
    return (f"VOT supervised on {result.dataset} ({result.n_sequences} sequences): failure at "
            f"overlap 0, re-initialised {e.skip} frames later, accuracy without {e.burnin} "
            f"frames after each (re)initialisation, EAO over lengths {e.eao_low}-{e.eao_high}, "
            "overlaps as vot-toolkit (pixels, bounded by the image)")


def format_vot_table(result: VotEvaluation, fmt: str = "md") -> str:
    """The table in ``md``, ``csv`` or ``json`` (``latex`` gives the markdown table too)."""
    if fmt == "json":
        doc = {"dataset": result.dataset, "experiment": "vot-supervised",
               "options": result.experiment.options(),
               "trackers": {n: {"eao": t.eao, "accuracy": t.overall.accuracy,
                                "failures": t.overall.failures,
                                "robustness": t.overall.robustness,
                                "fps": t.fps if math.isfinite(t.fps) else None,
                                "sequences": {s: {"accuracy": r.accuracy, "failures": r.failures}
                                              for s, r in zip(t.sequences, t.per_sequence,
                                                              strict=True)},
                                "failed": t.failed, "missing": t.missing}
                            for n, t in result.trackers.items()}}
        return json.dumps(doc, indent=2) + "\n"
    rows = _rows(result)
    if fmt == "csv":
        import csv

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(HEADERS)
        w.writerows(rows)
        return buf.getvalue()
    lines = [f"**{caption(result)}**", "", "| " + " | ".join(HEADERS) + " |",
             "|---|" + "---:|" * (len(HEADERS) - 1)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    best = result.ranking()[0] if result.trackers else None
    if best is not None and len(result.trackers) > 1:
        lines += ["", f"Δ columns: tracker − {best} (best EAO), mean over the sequences both "
                      "have, with the 95% paired-bootstrap interval over sequences; accuracy "
                      "in percentage points, failures per sequence."]
    for t in result.trackers.values():
        if t.failed or t.missing:
            lines.append(f"{t.name}: scored over {len(t.sequences)} of {result.n_sequences} "
                         f"sequences ({len(t.failed)} failed, {len(t.missing)} missing)")
    return "\n".join(lines) + "\n"


def vot_sequence_rows(result: VotEvaluation) -> tuple[list[str], list[tuple[str, list[
        tuple[str, bool]]]]]:
    """(trackers in EAO order, rows): per sequence, each tracker's accuracy (%) and failures
    as (text, best); the highest accuracy and the fewest failures of a row are best."""
    from stt_bench.reports.tables import merge_orders

    names = result.ranking()
    per = {n: dict(zip(result.trackers[n].sequences, result.trackers[n].per_sequence,
                       strict=True)) for n in names}
    rows = []
    for seq in merge_orders([result.trackers[n].sequences for n in names]):
        got = [per[n].get(seq) for n in names]
        acc = [r.accuracy for r in got if r is not None and math.isfinite(r.accuracy)]
        fail = [r.failures for r in got if r is not None and math.isfinite(r.failures)]
        cells: list[tuple[str, bool]] = []
        for r in got:
            if r is None:
                cells += [("–", False), ("–", False)]
                continue
            cells += [(f"{100 * r.accuracy:.1f}", bool(acc) and r.accuracy == max(acc)),
                      (f"{r.failures:.2f}", bool(fail) and r.failures == min(fail))]
        rows.append((seq, cells))
    return names, rows


SEQUENCE_HEADERS = ["Accuracy (%)", "Failures"]


def format_vot_sequence_table(result: VotEvaluation) -> str:
    """Markdown, rows = sequences, each tracker's accuracy and failures; each row's best (the
    highest accuracy, the fewest failures) in bold."""
    names, rows = vot_sequence_rows(result)
    headers = ["Sequence"] + [f"{n} {h}" for n in names for h in SEQUENCE_HEADERS]
    lines = [f"**Per-sequence scores: {caption(result)}**", "",
             "| " + " | ".join(headers) + " |", "|---|" + "---:|" * (len(headers) - 1)]
    lines += ["| " + " | ".join([seq] + [f"**{t}**" if best else t for t, best in cells]) + " |"
              for seq, cells in rows]
    lines += ["", "Failures: mean over the repetitions; the best of each row in bold; – = no "
                  "score (missing or failed)."]
    return "\n".join(lines) + "\n"


def _vot_sequence_html(result: VotEvaluation) -> str:
    e = html.escape
    names, rows = vot_sequence_rows(result)
    if not rows:
        return ""
    k = len(SEQUENCE_HEADERS)
    groups = "".join(f'<th colspan="{k}">{e(n)}</th>' for n in names)
    heads = "".join(f"<th>{e(h)}</th>" for h in SEQUENCE_HEADERS) * len(names)
    body = "".join(f"<tr><td>{e(seq)}</td>" + "".join(
        f"<td><strong>{e(t)}</strong></td>" if best else f"<td>{e(t)}</td>"
        for t, best in cells) + "</tr>" for seq, cells in rows)
    return (f"<details><summary>Per-sequence scores ({len(rows)} sequences; the best of each "
            f'row in bold)</summary><table><thead><tr><th rowspan="2">Sequence</th>{groups}'
            f"</tr><tr>{heads}</tr></thead><tbody>{body}</tbody></table></details>")


def write_vot_report(result: VotEvaluation, out: Path, links: str = "") -> list[Path]:
    """table.md/.csv/.json, table_sequences.md, the EAO curve (PNG, PDF; redrawn only when
    its data changed) and index.html in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for ext in ("md", "csv", "json"):
        path = out / f"table.{ext}"
        atomic_write_text(path, format_vot_table(result, ext))
        written.append(path)
    path = out / "table_sequences.md"  # table.json has them already
    atomic_write_text(path, format_vot_sequence_table(result))
    written.append(path)
    from stt_bench.reports.plots import eao_plot

    figures = eao_plot(result, out)
    written += figures
    e = html.escape
    rows = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>"
                   for r in _rows(result))
    head = "".join(f"<th>{e(h)}</th>" for h in HEADERS)
    imgs = "".join(f'<figure><img src="{e(p.name)}" alt="EAO curve"></figure>'
                   for p in figures if p.suffix == ".png")
    page = (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>stt-bench '
            f"report: {e(result.dataset)} (VOT supervised)</title></head><body>"
            f"<h1>stt-bench report: {e(result.dataset)} (VOT supervised)</h1>{links}"
            f"<p>{e(caption(result))}.</p><table><thead><tr>{head}</tr></thead><tbody>{rows}"
            f"</tbody></table>{_vot_sequence_html(result)}<p>Tables: <a href='table.md'>md</a>"
            " · <a href='table.csv'>csv</a> · <a href='table.json'>json</a> · <a "
            f"href='table_sequences.md'>per sequence</a></p>{imgs}</body></html>\n")
    index = out / "index.html"
    atomic_write_text(index, page)
    return [*written, index]
