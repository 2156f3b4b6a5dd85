"""index.html: the table, the notes, the per-sequence table (folded) and every plot of a
report, in one self-contained page."""

from __future__ import annotations

import html
from pathlib import Path

from stt_bench.evaluation import EvaluationResult
from stt_bench.reports.tables import (
    INCOMPLETE_MARK,
    caption,
    display_value,
    footnotes,
    sequence_table,
    table_headers,
    table_rows,
    tracker_label,
)
from stt_bench.results.store import atomic_write_text

__all__ = ["experiment_links", "write_index"]

_CSS = """
body { font-family: -apple-system, 'Segoe UI', Roboto, 'DejaVu Sans', sans-serif; margin: 2em auto;
       max-width: 1200px; color: #222; line-height: 1.45; padding: 0 1em; }
h1 { font-size: 1.5em; margin-bottom: 0.2em; } h2 { font-size: 1.15em; margin-top: 2em; }
.meta { color: #555; margin-top: 0; }
table { border-collapse: collapse; font-size: 0.92em; margin: 1em 0; }
th, td { padding: 0.35em 0.7em; border-bottom: 1px solid #ddd; }
th { background: #f3f3f3; text-align: right; } th:first-child, td:first-child { text-align: left; }
td { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.incomplete td:first-child { color: #a33; }
.notes { font-size: 0.9em; color: #444; } .notes li { margin: 0.2em 0; }
figure { margin: 1em 0; display: inline-block; vertical-align: top; }
figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.85em; color: #555; }
details { margin: 1em 0; } summary { cursor: pointer; }
th.group { text-align: center; } thead tr + tr th:first-child { text-align: right; }
"""

_FIGURE_TITLES = {
    "success": "Success plot (overall)",
    "precision": "Precision plot (overall)",
    "attributes_success": "Success per attribute",
    "attributes_precision": "Precision per attribute",
    "qualitative": "Qualitative results (sample frames)",
}


def _figure_title(stem: str) -> str:
    if stem.startswith("subset_"):
        return f"Subset {stem[len('subset_'):]}: success and precision"
    return _FIGURE_TITLES.get(stem, stem)


def experiment_links(pages: list[tuple[str, str]], here: str) -> str:
    """"Experiments: OPE · TRE · ..." with links relative to this page's folder."""
    if len(pages) < 2:
        return ""
    up = "../" if here else ""
    items = []
    for title, folder in pages:
        if folder == here:
            items.append(f"<strong>{html.escape(title)}</strong>")
        else:
            target = f"{up}{folder}/index.html" if folder else f"{up}index.html"
            items.append(f'<a href="{html.escape(target)}">{html.escape(title)}</a>')
    return f'<p class="meta">Experiments: {" · ".join(items)}</p>'


def _sequence_section(result: EvaluationResult) -> str:
    """The per-sequence table in a folded <details> (it can be long): rows = sequences, a
    column group per tracker, each row's best in bold."""
    e = html.escape
    table = sequence_table(result)
    if not table["rows"]:
        return ""
    k = len(table["headers"])
    groups = "".join(f'<th class="group" colspan="{k}">{e(tracker_label(result, n))}</th>'
                     for n in table["trackers"])
    heads = "".join(f"<th>{e(h)}</th>" for h in table["headers"]) * len(table["trackers"])
    body = "".join(
        f"<tr><td>{e(seq)}</td>" + "".join(
            f"<td><strong>{e(text)}</strong></td>" if best else f"<td>{e(text)}</td>"
            for _, text, best in cells) + "</tr>"
        for seq, cells in table["rows"])
    return (f"<details><summary>Per-sequence scores ({len(table['rows'])} sequences; the best "
            "of each row in bold)</summary>"
            f'<table><thead><tr><th rowspan="2">Sequence</th>{groups}</tr><tr>{heads}</tr>'
            f"</thead><tbody>{body}</tbody></table></details>")


def write_index(result: EvaluationResult, out: Path, figures: list[Path],
                pages: list[tuple[str, str]] | None = None, here: str = "") -> Path:
    """Write ``out/index.html`` linking the tables and showing every PNG in ``figures``;
    ``pages`` (title, folder) are the report's experiments, ``here`` this page's folder."""
    e = html.escape
    rows = table_rows(result)
    head = "".join(f"<th>{e(h)}</th>" for h in table_headers(result))
    body = []
    for row in rows:
        cls = ' class="incomplete"' if row["incomplete"] else ""
        cells = "".join(f"<td>{e(c)}</td>" for c in display_value(result, row))
        body.append(f"<tr{cls}>{cells}</tr>")
    notes = "".join(f"<li>{e(n)}</li>" for n in footnotes(result))
    warn = "".join(f"<li>{e(w)}</li>" for w in result.warnings)
    pngs = [p for p in figures if p.suffix == ".png"]
    figs = []
    for p in pngs:
        pdf = p.with_suffix(".pdf")
        link = f' (<a href="{e(pdf.name)}">PDF</a>)' if pdf in figures else ""
        figs.append(f'<figure><img src="{e(p.name)}" alt="{e(_figure_title(p.stem))}">'
                    f"<figcaption>{e(_figure_title(p.stem))}{link}</figcaption></figure>")
    downloads = " · ".join(f'<a href="{x}">{x}</a>' for x in (
        "table.md", "table.csv", "table.tex", "table.json", "table_sequences.md",
        "table_sequences.tex"))
    details = (f'<details><summary>{len(result.warnings)} warning(s)</summary>'
               f'<ul class="notes">{warn}</ul></details>') if warn else ""
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>stt-bench report: {e(result.dataset)}</title>
<style>{_CSS}</style></head>
<body>
<h1>stt-bench report: {e(result.dataset)} ({e(result.experiment)})</h1>
{experiment_links(pages or [], here)}
<p class="meta">{e(caption(result).replace('`', ''))}. Preset: {e(result.preset_description)}.
Success AUC = mean of the success curve over {len(result.success_thresholds)} overlap
thresholds; precision = fraction of frames with centre error &le;
{result.precision_threshold:g} px. {INCOMPLETE_MARK} = scored over fewer sequences than the
dataset has.</p>
<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>
<ul class="notes">{notes}</ul>
{_sequence_section(result)}
<p>Tables: {downloads}</p>
{details}
<h2>Plots</h2>
{''.join(figs) if figs else '<p>No plots (run without --no-plots).</p>'}
</body></html>
"""
    path = Path(out) / "index.html"
    atomic_write_text(path, page)
    return path
