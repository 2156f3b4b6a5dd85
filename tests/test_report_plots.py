"""Plots, the qualitative strip and index.html: files written, titles, legends, many trackers,
and which figures a second report into the same folder redraws."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from stt_bench.datasets.base import Dataset, Sequence
from stt_bench.evaluation import evaluate
from stt_bench.reports import run_report
from stt_bench.reports.plots import precision_plot, success_plot, tracker_styles
from stt_bench.results.store import ResultStore

cv2 = pytest.importorskip("cv2")


def _dataset(tmp_path: Path, with_images: bool) -> Dataset:
    seqs = []
    for i in range(3):
        n = 8
        gt = np.column_stack([np.arange(n) * 3.0 + 10, np.full(n, 15.0), np.full(n, 24.0),
                              np.full(n, 18.0)])
        frames = []
        if with_images:
            for f in range(n):
                img = np.full((80, 120, 3), 40 * i, np.uint8)
                p = tmp_path / "img" / f"s{i}_{f:04d}.png"
                p.parent.mkdir(parents=True, exist_ok=True)
                cv2.imwrite(str(p), img)
                frames.append(p)
        seqs.append(Sequence(f"S{i}", frames, gt, attributes=("IV", "OCC")[: 1 + i % 2]))
    return Dataset("toy", seqs, attribute_names={"IV": "Illumination Variation",
                                                 "OCC": "Occlusion"},
                   subsets={"pair": ["S0", "S1"]})


def _two_trackers(tmp_path: Path, dy: float) -> tuple[Dataset, ResultStore]:
    """The toy dataset with images, and results of A (the ground truth shifted by ``dy``
    down) and B (also 2 px right)."""
    ds = _dataset(tmp_path, with_images=True)
    store = ResultStore(tmp_path / "results")
    for k, name in enumerate(("A", "B")):
        for s in ds:
            store.write_sequence("toy", name, s.name, s.ground_truth + [2.0 * k, dy, 0, 0],
                                 np.full(len(s), 0.01))
    return ds, store


def test_report_writes_every_plot_as_png_and_pdf(tmp_path: Path) -> None:
    ds, store = _two_trackers(tmp_path, dy=1.0)
    out = tmp_path / "report"
    assert run_report(ds, store.root, out=out, stream=io.StringIO(), log=io.StringIO()) == 0
    for stem in ("success", "precision", "attributes_success", "attributes_precision",
                 "subset_pair", "qualitative"):
        for ext in ("png", "pdf"):
            path = out / f"{stem}.{ext}"
            assert path.is_file() and path.stat().st_size > 1000, path
    html = (out / "index.html").read_text()
    for stem in ("success", "precision", "attributes_success", "subset_pair", "qualitative"):
        assert f'src="{stem}.png"' in html
    assert 'href="success.pdf"' in html and 'href="table.csv"' in html


def test_titles_and_sorted_legends_with_many_trackers(tmp_path: Path) -> None:
    ds = _dataset(tmp_path, with_images=False)
    boxes = {f"T{k:02d}": {s.name: s.ground_truth + [k * 0.7, 0, 0, 0] for s in ds}
             for k in range(25)}
    r = evaluate(ds, boxes)
    ax = success_plot(r)
    assert ax.get_title() == "Success plots of OPE"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == 25 and labels[0].startswith("T00 [")
    scores = [float(lab.split("[")[1].rstrip("]")) for lab in labels]
    assert scores == sorted(scores, reverse=True)
    ax = precision_plot(r, group=("attributes", "OCC"))
    assert ax.get_title() == "Precision plots of OPE - Occlusion (1)"
    ax = success_plot(r, group=("attributes", "IV"))
    assert ax.get_title() == "Success plots of OPE - Illumination Variation (3)"
    styles = tracker_styles(r.ranking())
    pairs = {(tuple(v["color"]), v["linestyle"]) for v in styles.values()}
    assert len(pairs) == 25  # every tracker distinguishable
    assert not any(ax.figure.get_axes()[0].texts)  # no LaTeX-dependent text objects


def test_annotation_only_dataset_has_no_qualitative_strip(tmp_path: Path) -> None:
    ds = _dataset(tmp_path, with_images=False)
    store = ResultStore(tmp_path / "results")
    for s in ds:
        store.write_sequence("toy", "A", s.name, s.ground_truth, np.full(len(s), 0.01))
    out = tmp_path / "report"
    run_report(ds, store.root, out=out, stream=io.StringIO(), log=io.StringIO())
    assert (out / "success.png").is_file() and not (out / "qualitative.png").exists()


def test_qualitative_figure_of_chosen_sequences_and_frames_and_its_video(tmp_path: Path) -> None:
    from stt_bench.datasets.base import DatasetError
    from stt_bench.reports.qualitative import qualitative_strip

    ds = _dataset(tmp_path, with_images=True)
    store = ResultStore(tmp_path / "results")
    for s in ds:
        store.write_sequence("toy", "A", s.name, s.ground_truth + 1.0, np.full(len(s), 0.01))
    out = tmp_path / "report"
    opts = {"sequences": ["S2"], "frames": [2, 5, 7], "video": True}
    assert run_report(ds, store.root, out=out, stream=io.StringIO(), log=io.StringIO(),
                      qualitative=opts) == 0
    assert (out / "qualitative.png").is_file()
    video = cv2.VideoCapture(str(out / "qualitative_S2.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 8
    before = _stats(out)
    assert run_report(ds, store.root, out=out, stream=io.StringIO(), log=io.StringIO(),
                      qualitative=opts) == 0
    assert _stats(out) == before  # the video too is not encoded again
    result = evaluate(ds, {"A": {s.name: s.ground_truth for s in ds}})
    fig = qualitative_strip(result, ds, {"A": {}}, ["S2"], frames=[2, 5, 7])
    assert fig is not None and len(fig.axes) == 3  # one row, the three frames asked for
    with pytest.raises(DatasetError, match="no sequence Nope"):
        qualitative_strip(result, ds, {"A": {}}, ["Nope"])


def _stats(out: Path) -> dict[str, tuple[int, int]]:
    """Each figure file's (mtime, inode): a redrawn file is a new file (renamed onto it)."""
    return {p.name: (p.stat().st_mtime_ns, p.stat().st_ino)
            for p in sorted(out.iterdir()) if p.suffix in (".png", ".pdf", ".mp4")}


@pytest.mark.slow
def test_a_second_report_redraws_only_the_figures_whose_data_changed(tmp_path: Path) -> None:
    import os

    ds, store = _two_trackers(tmp_path, dy=0.0)
    out = tmp_path / "report"

    def report() -> dict[str, tuple[int, int]]:
        assert run_report(ds, store.root, out=out, stream=io.StringIO(),
                          log=io.StringIO()) == 0
        return _stats(out)

    first = report()
    assert len(first) == 12  # success, precision, 2 attribute grids, subset_pair, qualitative
    manifest = json.loads((out / "plots.json").read_text())
    assert set(manifest["figures"]) == {n.rsplit(".", 1)[0] for n in first}
    assert report() == first  # nothing changed: nothing redrawn

    # B worse on S2 only (not in subset "pair"; the ranking stays A, B): every figure that
    # shows S2's scores or boxes is redrawn, the subset's is not
    s2 = ds["S2"]
    store.write_sequence("toy", "B", "S2", s2.ground_truth + [5.0, 0, 0, 0],
                         np.full(len(s2), 0.01))
    third = report()
    redrawn = {n for n in third if third[n] != first[n]}
    assert redrawn == set(first) - {"subset_pair.png", "subset_pair.pdf"}

    # a figure file removed: that figure alone is drawn again
    (out / "subset_pair.pdf").unlink()
    fourth = report()
    assert {n for n in fourth if fourth[n] != third.get(n)} == {"subset_pair.png",
                                                                "subset_pair.pdf"}
    # an image the qualitative strip shows changed on disk (frames 1, 3, 5, 7 are shown)
    frame = tmp_path / "img" / "s0_0003.png"
    cv2.imwrite(str(frame), np.full((80, 120, 3), 200, np.uint8))
    os.utime(frame, ns=(frame.stat().st_atime_ns, frame.stat().st_mtime_ns + 10**9))
    fifth = report()
    assert {n for n in fifth if fifth[n] != fourth[n]} == {"qualitative.png",
                                                           "qualitative.pdf"}


def test_figure_cache_draws_when_the_digest_changes_or_a_file_or_manifest_is_bad(
        tmp_path: Path) -> None:
    from stt_bench.reports.plots import FigureCache, new_figure

    calls: list[dict[str, object]] = []

    def render(data: dict[str, object]):
        calls.append(data)
        fig, ax = new_figure(figsize=(1, 1))
        ax.set_title(str(data["title"]))
        return fig

    def draw(data: dict[str, object]) -> None:
        cache = FigureCache(tmp_path)
        assert cache.draw("fig", data, render) == [tmp_path / "fig.png", tmp_path / "fig.pdf"]
        cache.save()

    data = {"title": "a", "y": np.array([0.1, np.nan])}
    draw(data)
    draw({"title": "a", "y": np.array([0.1, np.nan])})  # equal data (NaN too): not drawn
    assert len(calls) == 1
    draw({"title": "a", "y": np.array([0.1, 0.2])})
    draw({"title": "b", "y": np.array([0.1, 0.2])})
    assert len(calls) == 3
    (tmp_path / "plots.json").write_text("{not json")
    draw({"title": "b", "y": np.array([0.1, 0.2])})  # unreadable manifest: drawn again
    assert len(calls) == 4
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind
