"""OTB-style success and precision plots with matplotlib (no LaTeX, any number of trackers).

Legends are sorted by the plotted score and show it in brackets (``MDNet [0.678]``), as the OTB
toolkit does. Each tracker keeps one colour and line style in every figure of a report
(:func:`tracker_styles`), also used by the qualitative strip.

Each figure is first reduced to the plain data it draws (curves, labels, styles, titles), then
drawn from that data alone. A report folder keeps the digest of each figure's data in
``plots.json`` (:class:`FigureCache`), so a second report into the same folder redraws only
the figures whose data changed or whose files are gone.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np

from stt_bench.evaluation import EvaluationResult, Scores
from stt_bench.results.store import atomic_write_text

if TYPE_CHECKING:  # imported when drawing: a report whose figures are up to date needs none
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "FIGURES_FORMAT",
    "MANIFEST",
    "FigureCache",
    "attribute_grid",
    "eao_plot",
    "figure_digest",
    "precision_plot",
    "success_plot",
    "tracker_styles",
    "write_plots",
]

PLOT_STYLE = {"text.usetex": False, "font.family": "DejaVu Sans", "font.size": 9,
       "axes.titlesize": 10, "legend.fontsize": 7.5, "pdf.fonttype": 42}
_LINESTYLES = ("-", "--", "-.", ":")

#: Bump when the drawing changes in a way the figures' data cannot show (a new layout).
FIGURES_FORMAT = 1
#: The file in a report folder that maps each figure's stem to the digest of its data.
MANIFEST = "plots.json"
IMAGE_EXTS = ("png", "pdf")


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float],
               **kwargs: Any) -> tuple[Figure, Any]:
    """A figure and its axes without pyplot: report files are drawn on matplotlib's Agg
    canvas directly, so importing or running a report never switches a notebook's backend
    or keeps figures alive in pyplot's registry."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def tracker_styles(names: list[str]) -> dict[str, dict[str, Any]]:
    """A distinct colour (and, past 10 trackers, line style) per tracker, in ``names`` order."""
    n = len(names)
    if n <= 10 * len(_LINESTYLES):
        # tab10 colours, then the same colours dashed, dash-dotted, dotted: no two trackers
        # look alike and neighbours in the ranking never share a hue
        cmap = matplotlib.colormaps["tab10"]
        styles = [(cmap(i % 10), _LINESTYLES[i // 10]) for i in range(n)]
    else:
        cmap = matplotlib.colormaps["turbo"]
        styles = [(cmap(x), _LINESTYLES[i % 4])
                  for i, x in enumerate(np.linspace(0.05, 0.95, n))]
    return {name: {"color": tuple(float(c) for c in styles[i][0]),
                   "linestyle": styles[i][1], "linewidth": 1.8 if i < 3 else 1.3}
            for i, name in enumerate(names)}


# ----------------------------------------------------------------------------- digests

def _canon(obj: Any) -> Any:
    """``obj`` as JSON-able data that two equal figures' inputs map to identically: arrays by
    dtype, shape and a hash of their bytes, floats by their exact repr (NaN included)."""
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return {"ndarray": [a.dtype.str, list(a.shape), hashlib.sha256(a.tobytes()).hexdigest()]}
    if isinstance(obj, dict):
        return {str(k): _canon(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canon(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return repr(float(obj))
    if obj is None or isinstance(obj, str):
        return obj
    raise TypeError(f"figure data of type {type(obj).__name__} cannot be digested")


_CODE_DIGEST: list[str] = []


def _code_digest() -> str:
    """A hash of the drawing modules' source: editing how figures are drawn redraws them."""
    if not _CODE_DIGEST:
        h = hashlib.sha256()
        for name in ("plots.py", "qualitative.py"):
            try:
                h.update((Path(__file__).parent / name).read_bytes())
            except OSError:  # a zipped install: the format constant still guards
                h.update(name.encode())
        _CODE_DIGEST.append(h.hexdigest())
    return _CODE_DIGEST[0]


def figure_digest(data: Any) -> str:
    """The digest of a figure's data, with what else decides its pixels: the format
    constant, the drawing code, matplotlib's version and the rc settings."""
    doc = [FIGURES_FORMAT, _code_digest(), matplotlib.__version__, PLOT_STYLE, _canon(data)]
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


class FigureCache:
    """The figures of one report folder and the digests of the data each was drawn from
    (``plots.json``); :meth:`draw` redraws a figure only when its digest changed or one of
    its files is missing. Call :meth:`save` after drawing."""

    def __init__(self, out: Path) -> None:
        self.out = Path(out)
        self.path = self.out / MANIFEST
        self.digests = self._load()
        self.drawn: list[str] = []  # stems drawn by this cache (the rest were up to date)
        self._changed = False

    def _load(self) -> dict[str, str]:
        try:
            doc = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):  # none yet, or unreadable: draw everything
            return {}
        figures = doc.get("figures") if isinstance(doc, dict) else None
        if not isinstance(figures, dict) or doc.get("format") != FIGURES_FORMAT:
            return {}
        return {k: v for k, v in figures.items() if isinstance(v, str)}

    def paths(self, stem: str, exts: tuple[str, ...] = IMAGE_EXTS) -> list[Path]:
        return [self.out / f"{stem}.{ext}" for ext in exts]

    def fresh(self, stem: str, digest: str, exts: tuple[str, ...] = IMAGE_EXTS) -> bool:
        return (self.digests.get(stem) == digest
                and all(p.is_file() for p in self.paths(stem, exts)))

    def record(self, stem: str, digest: str) -> None:
        self.digests[stem] = digest
        self.drawn.append(stem)
        self._changed = True

    def draw(self, stem: str, data: Any, render: Callable[[Any], Figure | None]
             ) -> list[Path]:
        """The PNG and PDF of ``stem``, drawn by ``render(data)`` unless up to date."""
        digest = figure_digest(data)
        if self.fresh(stem, digest):
            return self.paths(stem)
        fig = render(data)
        if fig is None:
            return []
        paths = _save(fig, self.out, stem)
        self.record(stem, digest)
        return paths

    def save(self) -> None:
        if self._changed:
            self.out.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.path, json.dumps(
                {"format": FIGURES_FORMAT, "figures": dict(sorted(self.digests.items()))},
                indent=1) + "\n")
            self._changed = False


def replace_into(path: Path, write: Callable[[Path], None]) -> None:
    """``write`` a temporary file beside ``path`` (same extension), then rename it onto
    ``path``: a reader, or the next report, never sees half a figure."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _save(fig: Figure, out: Path, stem: str) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in IMAGE_EXTS:
        path = out / f"{stem}.{ext}"
        replace_into(path, lambda tmp, ext=ext: fig.savefig(
            tmp, format=ext, dpi=150 if ext == "png" else None, bbox_inches="tight"))
        paths.append(path)
    return paths


# ----------------------------------------------------------------------------- curve plots

def _scores(result: EvaluationResult, group: tuple[str, str] | None
            ) -> dict[str, Scores]:
    out = {}
    for name, t in result.trackers.items():
        s = t.overall if group is None else getattr(t, group[0]).get(group[1])
        if s is not None and s.n_sequences > 0:
            out[name] = s
    return out


def _title(kind: str, result: EvaluationResult, group: tuple[str, str] | None) -> str:
    base = f"{kind} plots of {result.experiment}"
    if group is None:
        return base
    which, key = group
    if which == "attributes":
        label = result.attribute_names.get(key, key)
        size = result.attribute_sizes.get(key, 0)
    else:
        label = key
        size = result.subset_sizes.get(key, 0)
    return f"{base} - {label} ({size})"


def _legend(ax: Axes, n: int) -> None:
    if n <= 12:
        ax.legend(loc="lower left" if ax.get_xlabel().startswith("Overlap") else "lower right",
                  frameon=True, framealpha=0.85, handlelength=2.2)
    else:  # many trackers: outside, in as many columns as needed
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
                  ncol=int(math.ceil(n / 30)), handlelength=2.2)


def _curve_data(result: EvaluationResult, group: tuple[str, str] | None,
                styles: dict[str, dict[str, Any]] | None, kind: str) -> dict[str, Any]:
    """Everything one success / precision panel draws: its lines (best first), x, title."""
    success = kind == "Success"
    scores = _scores(result, group)
    styles = styles or tracker_styles(result.ranking())

    def score(name: str) -> float:
        return scores[name].success_auc if success else scores[name].precision

    order = sorted(scores, key=lambda n: (-score(n), n))
    lines = [{"label": f"{name} [{score(name):.3f}]", "style": styles[name],
              "y": scores[name].success_curve if success else scores[name].precision_curve}
             for name in order]
    return {"kind": kind, "title": _title(kind, result, group), "lines": lines,
            "x": result.success_thresholds if success else result.precision_thresholds,
            "threshold": None if success else float(result.precision_threshold)}


def _draw_curves(ax: Axes, data: dict[str, Any], legend: bool) -> Axes:
    """Draw a panel from :func:`_curve_data`'s dict (inside an rc context)."""
    x = data["x"]
    for line in data["lines"]:
        ax.plot(x, line["y"], label=line["label"], **line["style"])
    if data["threshold"] is None:
        ax.set(xlim=(0, 1), xlabel="Overlap threshold", ylabel="Success rate")
    else:
        ax.axvline(data["threshold"], color="0.5", linewidth=0.8, linestyle=":")
        ax.set(xlim=(0, x[-1]), xlabel="Location error threshold (px)", ylabel="Precision")
    ax.set(ylim=(0, 1), title=data["title"])
    ax.grid(True, alpha=0.35)
    if legend and data["lines"]:
        _legend(ax, len(data["lines"]))
    return ax


def _curve_plot(result: EvaluationResult, ax: Axes | None, group: tuple[str, str] | None,
                styles: dict[str, dict[str, Any]] | None, legend: bool, kind: str) -> Axes:
    """The body shared by the success and precision plots; ``kind`` picks the curve."""
    with matplotlib.rc_context(PLOT_STYLE):
        if ax is None:  # a caller's own plot (a notebook): pyplot, in the caller's backend
            import matplotlib.pyplot as plt

            _, ax = plt.subplots(figsize=(5.2, 4.2))
        return _draw_curves(ax, _curve_data(result, group, styles, kind), legend)


def success_plot(result: EvaluationResult, ax: Axes | None = None,
                 group: tuple[str, str] | None = None,
                 styles: dict[str, dict[str, Any]] | None = None, legend: bool = True
                 ) -> Axes:
    """Success rate vs overlap threshold; ``group`` = ("attributes", "IV") or ("subsets", k)."""
    return _curve_plot(result, ax, group, styles, legend, "Success")


def precision_plot(result: EvaluationResult, ax: Axes | None = None,
                   group: tuple[str, str] | None = None,
                   styles: dict[str, dict[str, Any]] | None = None, legend: bool = True
                   ) -> Axes:
    """Precision vs location error threshold (px); legend scores at the ranking threshold."""
    return _curve_plot(result, ax, group, styles, legend, "Precision")


def _render_panels(data: dict[str, Any]) -> Figure:
    """One row of full-size panels (the overall plots, a subset's pair)."""
    with matplotlib.rc_context(PLOT_STYLE):
        fig, axes = new_figure(1, len(data["panels"]), figsize=data["figsize"], squeeze=False)
        for ax, panel in zip(axes.flat, data["panels"], strict=True):
            _draw_curves(ax, panel, legend=True)
        if data["tight"]:
            fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------- attribute grid

def _grid_data(result: EvaluationResult, kind: str, groups: list[tuple[str, str]] | None
               ) -> dict[str, Any] | None:
    if groups is None:
        groups = [("attributes", a) for a in result.attribute_names
                  if result.attribute_sizes.get(a, 0) > 0]
    if not groups:
        return None
    ranked = result.ranking()
    styles = tracker_styles(ranked)
    curve = "Success" if kind == "success" else "Precision"
    many = len(result.trackers) > 12
    return {"layout": "grid", "kind": kind, "n_trackers": len(result.trackers),
            "panels": [_curve_data(result, g, styles, curve) for g in groups],
            # too many trackers for in-panel legends: one shared legend, in ranking order
            "shared": [{"name": n, "style": styles[n]} for n in ranked] if many else [],
            "suptitle": f"{result.dataset}: {kind} per attribute (preset {result.preset}"
                        + (f", precision at {result.precision_threshold:g} px"
                           if kind != "success" else "") + ")"}


def _render_grid(data: dict[str, Any]) -> Figure:
    panels = data["panels"]
    kind = data["kind"]
    cols = min(4, len(panels))
    rows = int(math.ceil(len(panels) / cols))
    with matplotlib.rc_context(PLOT_STYLE):
        n_trk = data["n_trackers"]
        legend_h = (0.17 * math.ceil(n_trk / 6) + 0.2) if n_trk > 12 else 0.0
        fig, axes = new_figure(rows, cols, figsize=(3.6 * cols, 3.2 * rows + legend_h),
                               squeeze=False)
        for ax, panel in zip(axes.flat, panels, strict=False):
            _draw_curves(ax, panel, legend=False)
            # each panel ranks its own trackers: a compact in-panel legend with its scores
            handles, labels = ax.get_legend_handles_labels()
            if handles and len(handles) <= 12:
                ax.legend(handles, labels, fontsize=6, loc="lower left" if kind == "success"
                          else "lower right", framealpha=0.8, handlelength=1.6)
            ax.title.set_fontsize(8.5)
            ax.xaxis.label.set_fontsize(8)
            ax.yaxis.label.set_fontsize(8)
        for ax in list(axes.flat)[len(panels):]:
            ax.axis("off")
        bottom = 0.0
        if data["shared"]:
            from matplotlib.lines import Line2D

            handles = [Line2D([], [], **s["style"]) for s in data["shared"]]
            ncol = min(6, len(handles))
            legend_rows = int(math.ceil(len(handles) / ncol))
            bottom = (0.17 * legend_rows + 0.2) / fig.get_figheight()
            fig.legend(handles, [s["name"] for s in data["shared"]], loc="lower center",
                       ncol=ncol, fontsize=7, frameon=False, bbox_to_anchor=(0.5, 0.0))
        fig.suptitle(data["suptitle"], fontsize=10)
        fig.tight_layout(rect=(0, bottom, 1, 1))
    return fig


def attribute_grid(result: EvaluationResult, kind: str = "success",
                   groups: list[tuple[str, str]] | None = None) -> Figure | None:
    """A grid of per-attribute (or per-subset) plots with one shared legend (paper Fig. 4)."""
    data = _grid_data(result, kind, groups)
    return None if data is None else _render_grid(data)


# ----------------------------------------------------------------------------- a report's plots

def _render(data: dict[str, Any]) -> Figure:
    return _render_grid(data) if data["layout"] == "grid" else _render_panels(data)


def plot_specs(result: EvaluationResult) -> list[tuple[str, dict[str, Any]]]:
    """(file stem, data) of every plot of a report, in the order the page shows them."""
    if not any(t.sequences for t in result.trackers.values()):
        return []
    styles = tracker_styles(result.ranking())
    specs: list[tuple[str, dict[str, Any]]] = [
        (kind.lower(), {"layout": "panels", "figsize": (5.2, 4.2), "tight": False,
                        "panels": [_curve_data(result, None, styles, kind)]})
        for kind in ("Success", "Precision")]
    for kind in ("success", "precision"):
        grid = _grid_data(result, kind, None)
        if grid is not None:
            specs.append((f"attributes_{kind}", grid))
    for subset, size in result.subset_sizes.items():
        if size == 0:
            continue
        group = ("subsets", subset)
        specs.append((f"subset_{_safe(subset)}", {
            "layout": "panels", "figsize": (10.4, 4.2), "tight": True,
            "panels": [_curve_data(result, group, styles, k) for k in ("Success", "Precision")]}))
    return specs


def write_plots(result: EvaluationResult, out: Path, cache: FigureCache | None = None
                ) -> list[Path]:
    """All plots of a report as PNG and PDF; returns the paths (PNG first of each pair).

    Figures whose data is unchanged since the last report into ``out`` are kept as they are
    (see :class:`FigureCache`; pass one to share it with the other figures of a report)."""
    out = Path(out)
    own = cache is None
    cache = FigureCache(out) if cache is None else cache
    written: list[Path] = []
    for stem, data in plot_specs(result):
        written += cache.draw(stem, data, _render)
    if own:
        cache.save()
    return written


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


# ----------------------------------------------------------------------------- VOT

def _eao_data(result: Any) -> dict[str, Any]:
    names = result.ranking()
    styles = tracker_styles(names)
    e = result.experiment
    return {"span": (float(e.eao_low), float(e.eao_high)),
            "title": f"EAO curves of VOT supervised - {result.dataset}",
            "lines": [{"label": f"{n} [{result.trackers[n].eao:.3f}]", "style": styles[n],
                       "y": np.asarray(result.trackers[n].eao_curve)} for n in names]}


def _render_eao(data: dict[str, Any]) -> Figure:
    with matplotlib.rc_context(PLOT_STYLE):
        fig, ax = new_figure(figsize=(4.6, 3.4))
        ax.axvspan(*data["span"], color="0.92", zorder=0)
        for line in data["lines"]:
            ax.plot(np.arange(line["y"].size), line["y"], label=line["label"], **line["style"])
        ax.set_xlabel("Sequence length (frames)")
        ax.set_ylabel("Expected average overlap")
        ax.set_ylim(0, 1)
        ax.set_title(data["title"])
        ax.grid(True, alpha=0.3)
        _legend(ax, len(data["lines"]))
    return fig


def eao_plot(result: Any, out: Path) -> list[Path]:
    """VOT's expected-average-overlap curve per tracker, the EAO interval shaded; legend
    ``name [eao]`` sorted by EAO (``result``: a
    :class:`stt_bench.evaluation.vot_scoring.VotEvaluation`). Kept as it is when its data is
    unchanged since the last report into ``out``."""
    cache = FigureCache(Path(out))
    paths = cache.draw("eao", _eao_data(result), _render_eao)
    cache.save()
    return paths
