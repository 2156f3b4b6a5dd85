"""The comparison table (the paper's Table 2 and more) in Markdown, CSV, LaTeX and JSON, and
the per-sequence table (rows = sequences, each tracker's AUC, precision and FPS) in Markdown
and LaTeX (:func:`format_sequence_table`; index.html shows it too, JSON has it already).

Scores are shown in percent in the human formats and as fractions in [0, 1] in JSON. The
JSON schema is stable (scripts read it)::

    {"dataset", "preset", "precision_threshold",
     "trackers": {NAME: {"success_auc", "precision", "norm_precision", "op50", "fps",
                         "n_sequences", "missing": [...], "failed": [...],
                         "sequences": {SEQ: {"success_auc", "precision", "fps"}}}}}

Non-finite numbers (an FPS that was never measured) are ``null`` in JSON.
"""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any

from stt_bench.evaluation import EvaluationResult, Significance

__all__ = [
    "format_sequence_table",
    "format_table",
    "merge_orders",
    "sequence_table",
    "table_csv",
    "table_json",
    "table_latex",
    "table_markdown",
    "table_rows",
    "table_sequences_latex",
    "table_sequences_markdown",
]

INCOMPLETE_MARK = "*"


def _thr(result: EvaluationResult) -> str:
    t = result.precision_threshold
    return f"{t:g}"


def _pct(v: float, digits: int = 1) -> str:
    return "–" if not math.isfinite(v) else f"{100 * v:.{digits}f}"


def _fps(v: float) -> str:
    return "–" if not math.isfinite(v) else (f"{v:.1f}" if v < 1000 else f"{v:.0f}")


def _sig(sig: Significance | None, which: str, is_best: bool) -> str:
    if is_best:
        return "best"
    if sig is None:
        return "–"
    d, lo, hi = (getattr(sig, f"{which}_{k}") for k in ("diff", "low", "high"))
    return f"{100 * d:+.1f} [{100 * lo:+.1f}, {100 * hi:+.1f}]"


def table_rows(result: EvaluationResult) -> list[dict[str, Any]]:
    """One dict per tracker, best success AUC first, with raw numbers and display strings."""
    rows = []
    best = result.best
    n_all = result.n_dataset_sequences
    for name in result.ranking():
        t = result.trackers[name]
        o = t.overall
        sig = result.significance.get(name)
        rows.append({
            "tracker": name,
            "incomplete": o.n_sequences < n_all,
            "success_auc": o.success_auc,
            "precision": o.precision,
            "fps": t.fps,
            "norm_precision": o.norm_precision,
            "op50": o.op50,
            "op75": o.op75,
            "n_sequences": o.n_sequences,
            "n_missing": len(t.missing),
            "n_failed": len(t.failed),
            "n_padded": len(t.padded),
            "significance": sig,
            "auc_vs_best": _sig(sig, "auc", name == best),
            "precision_vs_best": _sig(sig, "precision", name == best),
        })
    return rows


def table_headers(result: EvaluationResult) -> list[str]:
    thr = _thr(result)
    return ["Tracker", "Success AUC (%)", f"Precision@{thr}px (%)", "FPS",
            "Norm. precision (%)", "OP50 (%)", "Sequences", "Failed",
            "ΔAUC vs best [95% CI]", f"ΔP@{thr} vs best [95% CI]", *result.extra_columns]


def display_value(result: EvaluationResult, row: dict[str, Any]) -> list[str]:
    n_all = result.n_dataset_sequences
    name = row["tracker"] + (INCOMPLETE_MARK if row["incomplete"] else "")
    return [name, _pct(row["success_auc"]), _pct(row["precision"]), _fps(row["fps"]),
            _pct(row["norm_precision"]), _pct(row["op50"]),
            f"{row['n_sequences']}/{n_all}", str(row["n_failed"]),
            row["auc_vs_best"], row["precision_vs_best"],
            *(f"{values.get(row['tracker'], float('nan')):.1f}"
              for values in result.extra_columns.values())]


def caption(result: EvaluationResult) -> str:
    """The one-line statement every report carries: dataset, preset, threshold."""
    return (f"{result.experiment} on {result.dataset} ({result.n_dataset_sequences} "
            f"sequences), preset `{result.preset}`, precision at {_thr(result)} px")


def footnotes(result: EvaluationResult) -> list[str]:
    """What a reader must know beyond the numbers: incomplete trackers, failures, padding."""
    notes = []
    n_all = result.n_dataset_sequences
    for name in result.ranking():
        t = result.trackers[name]
        if t.overall.n_sequences < n_all:
            parts = []
            if t.missing:
                parts.append(f"{len(t.missing)} missing ({_list(t.missing)})")
            if t.failed:
                parts.append(f"{len(t.failed)} failed ({_list(t.failed)})")
            notes.append(f"{INCOMPLETE_MARK} {name}: scored over {t.overall.n_sequences} of "
                         f"{n_all} sequences; " + ", ".join(parts))
        if t.padded:
            notes.append(f"{name}: short result padded ({result.preset} rule) on "
                         f"{_list(sorted(t.padded))}")
        if t.invalid_boxes:
            total = int(t.n_frames.sum())
            notes.append(f"{name}: {t.invalid_boxes} of {total} boxes invalid (NaN or w/h <= 0)"
                         f" as the tracker returned them; scored by the {result.preset} rule")
    best = result.best
    if best is not None and len(result.trackers) > 1:
        notes.append(f"Δ columns: tracker − {best} in percentage points, mean over the "
                     f"sequences both have, with the 95% paired-bootstrap interval "
                     f"({result.resamples} resamples of sequences, seed {result.seed}); an "
                     "interval that contains 0 is no evidence of a difference.")
    return notes


def _list(names: list[str], limit: int = 8) -> str:
    return ", ".join(names[:limit]) + (f", … (+{len(names) - limit})" if len(names) > limit
                                       else "")


def table_markdown(result: EvaluationResult) -> str:
    headers = table_headers(result)
    lines = [f"**{caption(result)}**", "",
             "| " + " | ".join(headers) + " |",
             "|" + "|".join(["---"] + ["---:"] * (len(headers) - 1)) + "|"]
    for row in table_rows(result):
        lines.append("| " + " | ".join(display_value(result, row)) + " |")
    notes = footnotes(result)
    if notes:
        lines.append("")
        lines.extend(notes)
    return "\n".join(lines) + "\n"


def table_csv(result: EvaluationResult) -> str:
    """Raw numbers (percent), one row per tracker; preset and threshold in every row."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["tracker", "success_auc_pct", "precision_pct", "fps", "norm_precision_pct",
                "op50_pct", "op75_pct", "n_sequences", "n_dataset_sequences", "complete",
                "n_missing", "n_failed", "auc_diff_vs_best_pp", "auc_diff_low_pp",
                "auc_diff_high_pp", "precision_diff_vs_best_pp", "precision_diff_low_pp",
                "precision_diff_high_pp", "dataset", "preset", "precision_threshold_px",
                "experiment", "invalid_boxes", *result.extra_columns])

    def num(v: float, scale: float = 100.0) -> str:
        return "" if v is None or not math.isfinite(v) else f"{scale * v:.4f}"

    for row in table_rows(result):
        s: Significance | None = row["significance"]
        sig = ([num(s.auc_diff), num(s.auc_low), num(s.auc_high), num(s.precision_diff),
                num(s.precision_low), num(s.precision_high)] if s is not None
               else ["0.0000" if row["auc_vs_best"] == "best" else ""] * 6)
        w.writerow([row["tracker"], num(row["success_auc"]), num(row["precision"]),
                    num(row["fps"], 1.0), num(row["norm_precision"]), num(row["op50"]),
                    num(row["op75"]), row["n_sequences"], result.n_dataset_sequences,
                    int(not row["incomplete"]), row["n_missing"], row["n_failed"], *sig,
                    result.dataset, result.preset, _thr(result), result.experiment,
                    result.trackers[row["tracker"]].invalid_boxes,
                    *(num(v.get(row["tracker"], math.nan), 1.0)
                      for v in result.extra_columns.values())])
    return buf.getvalue()


_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
        "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\~{}", "^": r"\^{}"}


def _tex(s: str) -> str:
    return "".join(_TEX.get(c, c) for c in s)


def table_latex(result: EvaluationResult) -> str:
    """A booktabs table; the best score of each column in bold (plain LaTeX, no packages
    beyond booktabs)."""
    thr = _thr(result)
    rows = table_rows(result)
    head = ["Tracker", r"AUC (\%)", rf"P@{thr}px (\%)", "FPS", r"NP (\%)", r"OP50 (\%)",
            "Seq.", "Fail.", r"$\Delta$AUC [95\% CI]", rf"$\Delta$P@{thr} [95\% CI]"]
    best = {k: max((r[k] for r in rows if math.isfinite(r[k])), default=math.nan)
            for k in ("success_auc", "precision", "fps", "norm_precision", "op50")}

    def cell(row: dict[str, Any], key: str, text: str) -> str:
        return rf"\textbf{{{text}}}" if math.isfinite(row[key]) and row[key] == best[key] \
            else text

    body = []
    for r in rows:
        name = _tex(r["tracker"]) + (r"$^{*}$" if r["incomplete"] else "")
        cells = [name, cell(r, "success_auc", _pct(r["success_auc"])),
                 cell(r, "precision", _pct(r["precision"])), cell(r, "fps", _fps(r["fps"])),
                 cell(r, "norm_precision", _pct(r["norm_precision"])),
                 cell(r, "op50", _pct(r["op50"])),
                 f"{r['n_sequences']}/{result.n_dataset_sequences}", str(r["n_failed"]),
                 r["auc_vs_best"].replace("–", "--"), r["precision_vs_best"].replace("–", "--")]
        body.append(" & ".join(c.replace("–", "--") for c in cells) + r" \\")
    what = "One-pass evaluation" if result.experiment == "OPE" else _tex(result.experiment)
    cap = (f"{what} on {_tex(result.dataset)} "
           f"({result.n_dataset_sequences} sequences), preset {_tex(result.preset)}, "
           f"precision at {thr} px.")
    if any(r["incomplete"] for r in rows):
        cap += r" $^{*}$Scored over fewer sequences than the dataset has."
    if len(rows) > 1:
        cap += (r" $\Delta$: difference to the best tracker in percentage points with the "
                r"95\% paired-bootstrap interval over sequences.")
    return "\n".join([
        r"\begin{table}[t]", r"\centering", r"\caption{" + cap + "}",
        r"\begin{tabular}{l" + "r" * (len(head) - 1) + "}", r"\toprule",
        " & ".join(head) + r" \\", r"\midrule", *body, r"\bottomrule", r"\end{tabular}",
        r"\end{table}", "",
    ])


def _finite(v: float) -> float | None:
    return float(v) if v is not None and math.isfinite(v) else None


def table_json(result: EvaluationResult) -> dict[str, Any]:
    """The stable JSON document (scores as fractions in [0, 1])."""
    trackers: dict[str, Any] = {}
    for name in result.ranking():
        t = result.trackers[name]
        o = t.overall
        trackers[name] = {
            "success_auc": _finite(o.success_auc),
            "precision": _finite(o.precision),
            "norm_precision": _finite(o.norm_precision),
            "op50": _finite(o.op50),
            "fps": _finite(t.fps),
            "n_sequences": o.n_sequences,
            "invalid_boxes": t.invalid_boxes,
            "missing": list(t.missing),
            "failed": list(t.failed),
            "sequences": {s: {k: _finite(v) for k, v in d.items()}
                          for s, d in t.sequence_scores().items()},
            **{header: _finite(values.get(name, math.nan))
               for header, values in result.extra_columns.items()},
        }
    doc: dict[str, Any] = {"dataset": result.dataset, "preset": result.preset,
                           "precision_threshold": result.precision_threshold,
                           "trackers": trackers}
    if result.experiment != "OPE":  # OPE's document stays exactly the stable one
        doc["experiment"] = result.experiment
    return doc


def format_table(result: EvaluationResult, fmt: str) -> str:
    """The table as text in ``fmt`` (md, csv, latex/tex, json)."""
    if fmt == "md":
        return table_markdown(result)
    if fmt == "csv":
        return table_csv(result)
    if fmt in ("latex", "tex"):
        return table_latex(result)
    if fmt == "json":
        return json.dumps(table_json(result), indent=2) + "\n"
    raise ValueError(f"unknown table format {fmt!r} (md, csv, latex, json)")


# ----------------------------------------------------------------------------- per sequence

def merge_orders(orders: list[list[str]]) -> list[str]:
    """Every name of ``orders`` once, in their common order (the dataset's: each tracker lists
    its sequences in it), a name one list lacks going in after its predecessor in another."""
    merged: list[str] = []
    for names in orders:
        at = 0
        for name in names:
            if name in merged:
                at = merged.index(name) + 1
            else:
                merged.insert(at, name)
                at += 1
    return merged


def sequence_table(result: EvaluationResult) -> dict[str, Any]:
    """The per-sequence table as data: ``trackers`` (ranking order), ``columns`` (keys of
    :meth:`TrackerEvaluation.sequence_scores`; ``fps`` only when some sequence's is known),
    ``headers`` (one per column) and ``rows``: one (sequence, cells) per sequence, each cell
    (value, text, best) per tracker and column, tracker-major; the best finite value of each
    column kind in a row is marked, as the main LaTeX table marks each column's best."""
    trackers = result.ranking()
    scores = {n: result.trackers[n].sequence_scores() for n in trackers}
    with_fps = any(math.isfinite(d["fps"]) for sc in scores.values() for d in sc.values())
    columns = ["success_auc", "precision"] + (["fps"] if with_fps else [])
    thr = _thr(result)
    names = {"success_auc": "AUC (%)", "precision": f"P@{thr}px (%)", "fps": "FPS"}
    shown = {"success_auc": _pct, "precision": _pct, "fps": _fps}
    rows = []
    for seq in merge_orders([result.trackers[n].sequences for n in trackers]):
        values = {(n, k): scores[n].get(seq, {}).get(k, math.nan)
                  for n in trackers for k in columns}
        best = {k: max((v for (_, key), v in values.items() if key == k and math.isfinite(v)),
                       default=math.nan) for k in columns}
        rows.append((seq, [(values[n, k], shown[k](values[n, k]),
                            math.isfinite(values[n, k]) and values[n, k] == best[k])
                           for n in trackers for k in columns]))
    return {"trackers": trackers, "columns": columns,
            "headers": [names[k] for k in columns], "rows": rows}


def tracker_label(result: EvaluationResult, name: str) -> str:
    t = result.trackers[name]
    return name + (INCOMPLETE_MARK if t.overall.n_sequences < result.n_dataset_sequences
                   else "")


def table_sequences_markdown(result: EvaluationResult) -> str:
    """Rows = sequences, per tracker its AUC, precision (and FPS); each row's best in bold."""
    table = sequence_table(result)
    headers = ["Sequence"] + [f"{tracker_label(result, n)} {h}" for n in table["trackers"]
                              for h in table["headers"]]
    lines = [f"**Per-sequence scores: {caption(result)}**", "",
             "| " + " | ".join(headers) + " |",
             "|" + "|".join(["---"] + ["---:"] * (len(headers) - 1)) + "|"]
    for seq, cells in table["rows"]:
        lines.append("| " + " | ".join([seq] + [f"**{text}**" if best else text
                                                for _, text, best in cells]) + " |")
    note = "The best score of each row in bold; – = no score (missing, failed or not measured)"
    if any(tracker_label(result, n) != n for n in table["trackers"]):
        note += (f"; {INCOMPLETE_MARK} = scored over fewer sequences than the dataset has "
                 "(see table.md)")
    lines += ["", note + "."]
    return "\n".join(lines) + "\n"


def table_sequences_latex(result: EvaluationResult) -> str:
    """A booktabs table: one column group per tracker; each row's best in bold."""
    table = sequence_table(result)
    k = len(table["headers"])
    group = [rf"\multicolumn{{{k}}}{{c}}{{{_tex(n)}"
             + (r"$^{*}$" if tracker_label(result, n) != n else "") + "}"
             for n in table["trackers"]]
    rules = " ".join(rf"\cmidrule(lr){{{2 + i * k}-{1 + (i + 1) * k}}}"
                     for i in range(len(table["trackers"])))
    head = [_tex(h) for h in table["headers"]]
    body = []
    for seq, cells in table["rows"]:
        texts = [(rf"\textbf{{{text}}}" if best else text).replace("–", "--")
                 for _, text, best in cells]
        body.append(" & ".join([_tex(seq), *texts]) + r" \\")
    what = "One-pass evaluation" if result.experiment == "OPE" else _tex(result.experiment)
    cap = (f"Per-sequence scores: {what} on {_tex(result.dataset)}, preset "
           f"{_tex(result.preset)}, AUC and precision at {_thr(result)} px in \\%; the best "
           "of each row in bold.")
    if any(tracker_label(result, n) != n for n in table["trackers"]):
        cap += r" $^{*}$Scored over fewer sequences than the dataset has."
    return "\n".join([
        r"\begin{table}[t]", r"\centering", r"\caption{" + cap + "}",
        r"\begin{tabular}{l" + "r" * (k * len(table["trackers"])) + "}", r"\toprule",
        " & ".join(["", *group]) + r" \\", rules,
        " & ".join(["Sequence", *head * len(table["trackers"])]) + r" \\", r"\midrule",
        *body, r"\bottomrule", r"\end{tabular}", r"\end{table}", "",
    ])


def format_sequence_table(result: EvaluationResult, fmt: str) -> str:
    """The per-sequence table as text in ``fmt`` (md, latex/tex; json: the main table's
    document, which holds every sequence's scores)."""
    if fmt == "md":
        return table_sequences_markdown(result)
    if fmt in ("latex", "tex"):
        return table_sequences_latex(result)
    if fmt == "json":
        return format_table(result, "json")
    raise ValueError(f"unknown per-sequence table format {fmt!r} (md, latex, json)")
