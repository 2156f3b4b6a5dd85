"""Cross-check stt_bench.evaluation.vot against vot-toolkit 0.9.0's own supervised analysis.

vot-toolkit depends on opencv-python, which must never go into the project's venv (it would
replace our opencv-contrib cv2), so it lives in a side venv inside the checkout (git-ignored),
pinned by .ci/vot-toolkit-requirements.txt:

    make vot-venv      # builds .venv-vot

What it does (deterministic: everything comes from ``--seed``, default 13):

1. generates a few sequences (ground truth with partly-outside and NaN frames, half-pixel
   coordinates) and simulates supervised runs on them (failure when vot_overlap is 0,
   re-initialisation 5 frames later, some sequences with 3 repetitions, a failure too close
   to the end to re-initialise, a run with no failure);
2. writes a minimal vot-toolkit workspace in a temporary folder: ``config.yaml``, a stack
   file with the supervised analyses (several burn-in / unknown / bounds / EAO interval
   settings), ``trackers.ini``, ``sequences/<seq>/{sequence,groundtruth.txt}`` and the runs,
   written the way the runner writes a VOT run (``ResultStore.write_run`` with
   ``format_vot_trajectory`` / ``format_vot_times``), so the toolkit also reads our files;
3. runs ``vot analysis`` with the side venv's python and reads its JSON output, and also
   has the toolkit's ``calculate_overlap`` score a set of awkward box pairs and its
   ``Trajectory.write`` write the same runs (compared with our files byte for byte);
4. computes the same numbers with stt_bench.evaluation.vot (from the files read back) and
   prints both and the largest absolute difference per measure as JSON.

Run (about 20-40 s, most of it the toolkit's numba compilation):

    .venv/bin/python benchmarks/vot_crosscheck.py

Regenerate the test fixture (inputs as file text + the toolkit's numbers):

    .venv/bin/python benchmarks/vot_crosscheck.py \\
        --write-fixture tests/data/vot_reference.json

The same file, run by the side venv's python with ``--vot-side-overlaps IN OUT``, is the
small helper that scores box pairs (or writes runs) with the toolkit; that mode imports only
the standard library and vot.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

try:
    from stt_bench.results import vot_files as vf
except ImportError:  # the side venv runs this file in its --vot-side-overlaps mode only
    vf = None  # type: ignore[assignment]

#: The side venv ``make vot-venv`` builds, relative to this checkout.
DEFAULT_VOT_PYTHON = Path(__file__).resolve().parents[1] / ".venv-vot" / "bin" / "python"
TRACKER = "simulated"
EXPERIMENT = "baseline"
SKIP = 5

# (name, length, width, height, repetitions) of the generated sequences.
SEQUENCES = [
    ("alpha", 70, 320, 240, 1),
    ("bravo", 120, 320, 240, 3),
    ("charlie", 45, 160, 120, 1),
    ("delta", 160, 640, 360, 2),
    ("echo", 60, 200, 150, 1),
]

# (name, length, width, height, repetitions) of the sequences with polygon ground truth:
# rotated rectangles (VOT2015-2019's kind) that turn, shrink and leave the image partly.
POLYGON_SEQUENCES = [
    ("hotel", 90, 320, 240, 2),
    ("india", 75, 160, 120, 1),
]

# Analyses in the stack, in order; each entry: (key, vot analysis entry).
ANALYSES: list[tuple[str, dict[str, Any]]] = [
    ("ar", {"type": "supervised_ar"}),
    ("ar_burnin0", {"type": "supervised_ar", "burnin": 0}),
    ("ar_unknown_burnin3", {"type": "supervised_ar", "burnin": 3, "ignore_unknown": False}),
    ("ar_unbounded", {"type": "supervised_ar", "bounded": False}),
    ("average_ar", {"type": "supervised_average_ar", "sensitivity": 30}),
    ("average_ar_s100", {"type": "supervised_average_ar", "sensitivity": 100,
                         "burnin": 5}),
    ("cumulative_failures", {"type": "cumulative_failures"}),
    ("eao_curve", {"type": "supervised_eao_curve"}),
    ("eao_curve_unbounded", {"type": "supervised_eao_curve", "bounded": False}),
    ("eao_1_50", {"type": "supervised_eao_score", "low": 1, "high": 50}),
    ("eao_10_120", {"type": "supervised_eao_score", "low": 10, "high": 120}),
    ("eao_100_356", {"type": "supervised_eao_score", "low": 100, "high": 356}),
]


# --------------------------------------------------------------------------- side venv helper

def _vot_side_overlaps(src: str, dst: str) -> None:
    """Score box pairs with vot-toolkit (run by the side venv's python)."""
    import os

    # The toolkit writes binary .bin results unless told otherwise; it reads both.
    os.environ["VOT_RESULTS_BINARY"] = "false"
    from vot.region import Rectangle, Special, calculate_overlap
    from vot.region.shapes import Polygon

    def region(box: list[float | None] | None) -> Any:
        if box is None or any(v is None or math.isnan(v) for v in box):
            return Special(0)
        if len(box) > 4:
            return Polygon(list(zip(box[0::2], box[1::2], strict=True)))
        return Rectangle(*box)

    data = json.loads(Path(src).read_text())
    if "runs" in data:  # write the runs with the toolkit's own Trajectory, return the texts
        from vot.tracker.results import Results, Trajectory
        from vot.workspace.storage import LocalStorage

        texts = []
        with tempfile.TemporaryDirectory() as tmp:
            results = Results(LocalStorage(tmp))
            for k, run in enumerate(data["runs"]):
                traj = Trajectory(len(run["entries"]))
                for frame, (e, t) in enumerate(zip(run["entries"], run["times"], strict=True)):
                    reg = Special(e) if isinstance(e, int) else region(e)
                    traj.set(frame, reg, None if t is None else {"time": t})
                traj.write(results, f"run{k}_001")
                texts.append([(Path(tmp) / f"run{k}_001{suffix}").read_text()
                              for suffix in (".txt", "_time.value")])
        Path(dst).write_text(json.dumps(texts))
        return
    out = [calculate_overlap(region(a), region(b), tuple(bd) if bd else None)
           for a, b, bd in zip(data["a"], data["b"], data["bounds"], strict=True)]
    Path(dst).write_text(json.dumps(out))


# --------------------------------------------------------------------------- generation

def _grid(v: np.ndarray, step: float) -> np.ndarray:
    """Snap to a binary grid: float32-exact values with short text, half-pixels included."""
    return np.round(v / step) * step


def generate(seed: int = 13) -> dict[str, Any]:
    """Deterministic sequences and supervised runs; returns plain lists (JSON-ready)."""
    from stt_bench.evaluation.vot import vot_overlap
    from stt_bench.results.vot_files import TrajectoryCodes

    rng = np.random.default_rng(seed)
    sequences = []
    for s_index, (name, n, width, height, reps) in enumerate(SEQUENCES):
        # Ground truth: a smooth random walk that may leave the image a little.
        size = rng.uniform(0.12, 0.3) * np.array([width, height])
        centre = np.array([width, height]) * rng.uniform(0.3, 0.7, 2)
        steps = rng.normal(0, 0.012, (n, 2)) * np.array([width, height])
        centres = np.clip(centre + np.cumsum(steps, axis=0),
                          [-0.05 * width, -0.05 * height], [1.05 * width, 1.05 * height])
        sizes = size * np.exp(np.cumsum(rng.normal(0, 0.01, (n, 2)), axis=0))
        gt = _grid(np.concatenate([centres - sizes / 2, sizes], axis=1), 0.5)
        if s_index in (1, 4):  # a few unknown ground-truth frames
            gt[rng.choice(np.arange(20, n - 10), 2, replace=False)] = np.nan
        runs = []
        for rep in range(reps):
            drift_p = [0.03, 0.05, 0.08, 0.0, 0.04][s_index] * (1 + 0.3 * rep)
            forced = {n - 3} if (s_index == 2 and rep == 0) else set()
            entries: list[Any] = []
            frame = 0
            while frame < n:
                entries.append(int(TrajectoryCodes.INITIALIZATION))
                frame += 1
                while frame < n:
                    box = gt[frame] if np.isfinite(gt[frame]).all() else gt[frame - 1]
                    if not np.isfinite(box).all():
                        box = np.array([10.0, 10.0, 20.0, 20.0])
                    noise = rng.normal(0, 0.08, 4) * np.r_[box[2:], box[2:]]
                    pred = box + noise
                    pred[2:] = np.maximum(pred[2:], 0.6)  # sub-pixel boxes now and then
                    if rng.random() < drift_p or frame in forced:
                        pred[:2] += np.array([width, height]) * rng.uniform(0.5, 0.9) * \
                            rng.choice([-1.0, 1.0], 2)
                    pred = _grid(pred, 0.125)
                    overlap = vot_overlap(pred[None], gt[frame][None], (width, height))[0]
                    if overlap <= 0:  # vot's failure rule: overlap <= failure_overlap (0)
                        entries.append(int(TrajectoryCodes.FAILURE))
                        skipped = min(SKIP - 1, n - frame - 1)
                        entries.extend([int(TrajectoryCodes.UNKNOWN)] * skipped)
                        frame += SKIP
                        break
                    entries.append([float(v) for v in pred])
                    frame += 1
            times: list[float | None] = _grid(rng.uniform(0.001, 0.02, n), 2.0 ** -16).tolist()
            for frame, e in enumerate(entries):  # the toolkit has no time for skipped frames
                if e == TrajectoryCodes.UNKNOWN:
                    times[frame] = None
            runs.append({"entries": entries, "times": times})
        sequences.append({"name": name, "width": width, "height": height,
                          "gt": [[None if math.isnan(v) else float(v) for v in row]
                                 for row in gt], "runs": runs})
    pairs = _overlap_pairs(rng)
    # Polygons come from their own generator, so the rectangle data above stay what they were.
    prng = np.random.default_rng(seed + 1000)
    sequences += _polygon_sequences(prng)
    for key, values in _polygon_pairs(prng).items():
        pairs[key] += values
    return {"seed": seed, "sequences": sequences, "overlap_pairs": pairs}


def _rotated(cx: float, cy: float, w: float, h: float, angle: float) -> np.ndarray:
    """The 8 corner coordinates of a w x h rectangle centred on (cx, cy), turned by angle."""
    c, s = math.cos(angle), math.sin(angle)
    local = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
    return (local @ np.array([[c, s], [-s, c]]) + [cx, cy]).reshape(-1)


def _polygon_sequences(rng: np.random.Generator) -> list[dict[str, Any]]:
    """Sequences with rotated-rectangle ground truth and supervised runs whose failures are
    decided with the rasterised polygon overlap; one run answers with polygons."""
    from stt_bench.boxes import polygon_to_box
    from stt_bench.regions import region_overlap
    from stt_bench.results.vot_files import TrajectoryCodes

    out = []
    for s_index, (name, n, width, height, reps) in enumerate(POLYGON_SEQUENCES):
        t = np.arange(n)
        cx = width * (0.5 + 0.55 * np.sin(t / n * 2 * np.pi + s_index))  # leaves the image
        cy = height * (0.5 + 0.3 * np.cos(t / n * 3 * np.pi))
        w = width * (0.25 - 0.1 * t / n) * (1 + 0.1 * np.sin(t / 7))
        h = height * (0.2 + 0.05 * np.cos(t / 5))
        angle = 0.6 * np.sin(t / 11 + s_index) + 0.02 * t
        gt = np.array([_grid(_rotated(*row), 0.25) for row in zip(cx, cy, w, h, angle,
                                                                  strict=True)])
        if s_index == 1:
            gt[rng.choice(np.arange(15, n - 10), 2, replace=False)] = np.nan
        runs = []
        for rep in range(reps):
            polygons = rep == 1 or s_index == 1
            drift_p = [0.04, 0.06][s_index] * (1 + 0.5 * rep)
            entries: list[Any] = []
            frame = 0
            while frame < n:
                entries.append(int(TrajectoryCodes.INITIALIZATION))
                frame += 1
                while frame < n:
                    known = np.isfinite(gt[frame]).all()
                    region = gt[frame] if known else gt[frame - 1]
                    if not np.isfinite(region).all():
                        region = _rotated(20, 20, 10, 10, 0.3)
                    scale = polygon_to_box(region)[0, 2:]
                    if polygons:
                        pred = region + rng.normal(0, 0.06, 8) * np.tile(scale, 4)
                    else:
                        box = polygon_to_box(region)[0]
                        pred = box + rng.normal(0, 0.06, 4) * np.r_[scale, scale]
                        pred[2:] = np.maximum(pred[2:], 0.6)
                    if rng.random() < drift_p:
                        shift = np.array([width, height]) * rng.uniform(0.5, 0.9) * \
                            rng.choice([-1.0, 1.0], 2)
                        pred = pred + np.tile(shift, pred.size // 2)
                    pred = _grid(pred, 0.125)
                    truth = gt[frame] if known else None
                    if region_overlap(pred, truth, (width, height)) <= 0:
                        entries.append(int(TrajectoryCodes.FAILURE))
                        entries.extend([int(TrajectoryCodes.UNKNOWN)] *
                                       min(SKIP - 1, n - frame - 1))
                        frame += SKIP
                        break
                    entries.append([float(v) for v in pred])
                    frame += 1
            times: list[float | None] = _grid(rng.uniform(0.001, 0.02, n), 2.0 ** -16).tolist()
            for frame, e in enumerate(entries):
                if e == TrajectoryCodes.UNKNOWN:
                    times[frame] = None
            runs.append({"entries": entries, "times": times})
        out.append({"name": name, "width": width, "height": height,
                    "gt": [[None if math.isnan(v) else float(v) for v in row] for row in gt],
                    "runs": runs})
    return out


def _polygon_pairs(rng: np.random.Generator, count: int = 300) -> dict[str, list]:
    """Polygon / rectangle pairs: rotated, partly outside, tiny, concave, sharing corners."""
    a: list[Any] = []
    b: list[Any] = []
    bounds: list[Any] = []
    for i in range(count):
        cx, cy = rng.uniform(-20, 120, 2)
        w, h = rng.uniform(0.5, 50, 2)
        first = _grid(_rotated(cx, cy, w, h, rng.uniform(0, np.pi)), rng.choice([0.5, 0.25]))
        if i % 5 == 0:  # a concave polygon of 5 - 8 corners
            k = int(rng.integers(5, 9))
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
            rad = rng.uniform(2, 30) * rng.uniform(0.2, 1, k)
            first = _grid(np.c_[cx + rad * np.cos(ang), cy + rad * np.sin(ang)].reshape(-1),
                          0.5)
        if i % 3 == 0:
            second = _grid(np.r_[cx - w / 2, cy - h / 2, w, h] + rng.normal(0, 3, 4), 0.25)
            second[2:] = np.abs(second[2:])
        else:
            second = _grid(first + rng.normal(0, 3, first.size), 0.25)
        a.append([float(v) for v in first])
        b.append(None if i % 47 == 0 else [float(v) for v in second])
        bounds.append(None if i % 4 == 0 else [int(v) for v in rng.integers(20, 160, 2)])
    # A corner exactly on a row, a horizontal edge, a polygon wholly outside, in both orders.
    hand = [([2, 0, 6, 4, 2, 8, -2, 4], [0, 0, 5, 5], None),
            ([0, 3, 10, 3, 10, 9, 0, 9], [1, 2, 8, 2, 8, 10, 1, 10], [12, 12]),
            ([-30, -30, -10, -30, -20, -5], [0, 0, 10, 10], [50, 50]),
            ([3, 3, 3, 3, 3, 3], [3, 3, 1, 1], None)]
    a += [list(map(float, x)) for x, _, _ in hand] + [list(map(float, y)) for _, y, _ in hand]
    b += [list(map(float, y)) for _, y, _ in hand] + [list(map(float, x)) for x, _, _ in hand]
    bounds += [bd for _, _, bd in hand] * 2
    return {"a": a, "b": b, "bounds": bounds}


def _overlap_pairs(rng: np.random.Generator, count: int = 400) -> dict[str, list]:
    """Box pairs that probe rounding, clipping, tiny/empty and negative boxes."""
    a = _grid(np.c_[rng.uniform(-40, 120, (count, 2)), rng.uniform(0, 60, (count, 2))], 0.25)
    b = a + _grid(rng.normal(0, 6, (count, 4)), 0.25)
    b[:, 2:] = np.abs(b[:, 2:])
    a[::37] = np.nan  # empty regions (the toolkit's Special)
    b[::53] = np.nan
    a[5::41, 2:] = rng.choice([0.0, 0.25, 0.5, 1.0, 1.5], (len(a[5::41]), 2))  # tiny boxes
    bounds = [None if i % 3 == 0 else [int(w), int(h)] for i, (w, h) in
              enumerate(rng.integers(20, 160, (count, 2)))]
    hand = [  # the edge cases found reading the rasteriser, in both orders
        ([2.5, 0, 3.5, 4], [2, 0, 4, 4], None),
        ([-10, -5, 20, 10], [-8, -4, 5, 5], None),
        ([-10, -5, 20, 10], [-8, -4, 5, 5], [100, 100]),
        ([None] * 4, [0, 0, 1, 5], None),
        ([None] * 4, [None] * 4, None),
        ([95, 10, 20, 10], [90, 10, 20, 10], [100, 50]),
        ([-30, -30, 10, 10], [-28, -29, 10, 10], None),
        ([3.5, 4.5, 10.5, 11.5], [4.5, 3.5, 9.5, 12.5], [12, 14]),
    ]

    def row(v: np.ndarray) -> list[float | None]:
        return [None if math.isnan(x) else float(x) for x in v]

    pa = [row(x) for x in a] + [h[0] for h in hand] + [h[1] for h in hand]
    pb = [row(x) for x in b] + [h[1] for h in hand] + [h[0] for h in hand]
    pbounds = bounds + [h[2] for h in hand] * 2
    return {"a": pa, "b": pb, "bounds": pbounds}


# --------------------------------------------------------------------------- workspace

def _gt_lines(gt: list[list[float | None]]) -> list[str]:
    return [",".join("nan" for _ in row) if any(v is None for v in row)
            else ",".join(str(v) for v in row) for row in gt]


def _run_files(run: dict[str, Any]) -> dict[str, str]:
    """The files of one supervised run, as the VOT experiment's runs return them."""
    return {"": vf.format_vot_trajectory(run["entries"]),
            "_time.value": vf.format_vot_times(run["times"], frames=len(run["entries"]))}


def build_workspace(data: dict[str, Any], root: Path) -> None:
    """A minimal vot-toolkit workspace for ``data`` under ``root``."""
    from stt_bench.results.store import ResultStore

    reps = max(len(s["runs"]) for s in data["sequences"])
    stack = {"title": "stt-bench cross-check", "experiments": {EXPERIMENT: {
        "type": "supervised", "repetitions": reps, "skip_initialize": SKIP,
        "analyses": [entry for _, entry in ANALYSES]}}}
    (root / "stack.yaml").write_text(json.dumps(stack, indent=1))  # JSON is YAML
    (root / "config.yaml").write_text("stack: stack.yaml\nregistry:\n- ./trackers.ini\n")
    (root / "trackers.ini").write_text(f"[{TRACKER}]\nlabel = {TRACKER}\nprotocol = trax\n"
                                       "command = none\n")
    seq_root = root / "sequences"
    seq_root.mkdir()
    (seq_root / "list.txt").write_text("".join(s["name"] + "\n" for s in data["sequences"]))
    # vot-toolkit's workspace has no dataset level: its results/ folder takes that place
    store = ResultStore(root)
    for s in data["sequences"]:
        folder = seq_root / s["name"]
        folder.mkdir()
        (folder / "sequence").write_text(
            f"width={s['width']}\nheight={s['height']}\nlength={len(s['gt'])}\n"
            "channels.color=color/%08d.jpg\nfps=30\n")
        (folder / "groundtruth.txt").write_text("".join(x + "\n" for x in _gt_lines(s["gt"])))
        for rep, run in enumerate(s["runs"], start=1):
            store.write_run("results", TRACKER, s["name"], EXPERIMENT, rep, _run_files(run))


def run_vot(data: dict[str, Any], vot_python: str) -> dict[str, Any]:
    """The toolkit's numbers for ``data``: its analyses, its overlaps of the box pairs, and
    how many of our result files (trajectory, times) differ from the toolkit's own."""
    with tempfile.TemporaryDirectory(prefix="vot-crosscheck-") as tmp:
        root = Path(tmp) / "workspace"
        root.mkdir()
        build_workspace(data, root)
        cmd = [vot_python, "-c", "from vot.utilities.cli import main; main()", "analysis",
               "--workspace", str(root), "--name", "reference", "--format", "json", TRACKER]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp)
        out = root / "analysis" / "reference.json"
        if proc.returncode != 0 or not out.is_file():
            raise RuntimeError(f"vot analysis failed ({proc.returncode}):\n{proc.stdout}\n"
                               f"{proc.stderr}")
        report = json.loads(out.read_text())
        version = report["toolkit"]
        grids = report["results"][EXPERIMENT]["results"]
        pairs_in, pairs_out = Path(tmp) / "pairs.json", Path(tmp) / "overlaps.json"
        pairs_in.write_text(json.dumps(data["overlap_pairs"]))
        proc = subprocess.run([vot_python, __file__, "--vot-side-overlaps", str(pairs_in),
                               str(pairs_out)], capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0:
            raise RuntimeError(f"vot overlap helper failed:\n{proc.stdout}\n{proc.stderr}")
        overlaps = json.loads(pairs_out.read_text())
        runs = [run for seq in data["sequences"] for run in seq["runs"]]
        runs_in, runs_out = Path(tmp) / "runs.json", Path(tmp) / "texts.json"
        runs_in.write_text(json.dumps({"runs": runs}))
        proc = subprocess.run([vot_python, __file__, "--vot-side-overlaps", str(runs_in),
                               str(runs_out)], capture_output=True, text=True, cwd=tmp)
        if proc.returncode != 0:
            raise RuntimeError(f"vot writer helper failed:\n{proc.stdout}\n{proc.stderr}")
        vot_texts = json.loads(runs_out.read_text())
        ours_texts = [[vf.vot_trajectory_path(root / "results", TRACKER, EXPERIMENT,
                                              seq["name"], rep).read_text(),
                       vf.vot_time_path(root / "results", TRACKER, EXPERIMENT, seq["name"],
                                        rep).read_text()]
                      for seq in data["sequences"] for rep in range(1, len(seq["runs"]) + 1)]
        differing = sum(a != b for va, oa in zip(vot_texts, ours_texts, strict=True)
                        for a, b in zip(va, oa, strict=True))
    names = [s["name"] for s in data["sequences"]]
    ref: dict[str, Any] = {"toolkit": version, "overlaps": overlaps,
                           "files_differing_from_toolkit": differing}
    for (key, entry), grid in zip(ANALYSES, grids, strict=True):
        kind = entry["type"]
        # One tracker: a per-sequence analysis gives one cell per sequence, the others one
        # cell; a cell is the analysis' tuple (accuracy, failures, AR point, length) etc.
        if kind == "supervised_ar":
            ref[key] = {n: {"accuracy": c[0], "failures": c[1], "robustness": c[2][0],
                            "length": c[3]} for n, c in zip(names, grid, strict=True)}
        elif kind == "supervised_average_ar":
            c = grid[0]
            ref[key] = {"accuracy": c[0], "failures": c[1], "robustness": c[2][0],
                        "length": c[3]}
        else:  # cumulative failures, EAO curve, EAO score: a 1-tuple
            ref[key] = grid[0][0]
    return ref


# --------------------------------------------------------------------------- ours

def fixture_inputs(data: dict[str, Any]) -> dict[str, Any]:
    """The inputs as the text of the files the toolkit read (what the fixture stores)."""
    seqs = [{"name": s["name"], "width": s["width"], "height": s["height"],
             "groundtruth": _gt_lines(s["gt"]),
             "runs": [vf.format_vot_trajectory(run["entries"]).splitlines()
                      for run in s["runs"]]}
            for s in data["sequences"]]
    return {"sequences": seqs, "overlap_pairs": data["overlap_pairs"]}


def compute_ours(inputs: dict[str, Any]) -> dict[str, Any]:
    """Our numbers for fixture-style ``inputs`` (file text), keyed like :func:`run_vot`."""
    from stt_bench.evaluation import vot as va

    def nan_box(row: list[float | None] | None) -> list[float] | None:
        return None if row is None else [math.nan if v is None else float(v) for v in row]

    seqs = []
    with tempfile.TemporaryDirectory() as tmp:
        for s in inputs["sequences"]:
            gt_path = Path(tmp) / f"{s['name']}_gt.txt"
            gt_path.write_text("".join(x + "\n" for x in s["groundtruth"]))
            gt_traj = vf.read_vot_trajectory(gt_path)  # NaN lines read as code 0: empty
            runs = []
            for rep, lines in enumerate(s["runs"], start=1):
                path = vf.vot_trajectory_path(tmp, TRACKER, EXPERIMENT, s["name"], rep)
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text("".join(x + "\n" for x in lines))
                runs.append(vf.read_vot_trajectory(path))
            seqs.append((s, gt_traj.regions(), runs, (s["width"], s["height"])))

    out: dict[str, Any] = {}
    pairs = inputs["overlap_pairs"]
    out["overlaps"] = [float(va.vot_overlap([nan_box(a)], [nan_box(b)],
                                            tuple(bd) if bd else None)[0])
                       for a, b, bd in zip(pairs["a"], pairs["b"], pairs["bounds"], strict=True)]
    curves: dict[bool, np.ndarray] = {}
    for bounded in (True, False):
        trajs = [r for _, _, runs, _ in seqs for r in runs]
        gts = [g for _, g, runs, _ in seqs for _ in runs]
        bds = [b if bounded else None for _, _, runs, b in seqs for _ in runs]
        curves[bounded] = va.eao_curve(trajs, gts, bds)
    for key, entry in ANALYSES:
        kind = entry["type"]
        burnin = entry.get("burnin", va.DEFAULT_BURNIN)
        unknown = entry.get("ignore_unknown", True)
        sens = float(entry.get("sensitivity", va.DEFAULT_SENSITIVITY))
        per_seq = {s["name"]: va.sequence_ar(runs, gt, burnin, unknown,
                                             b if entry.get("bounded", True) else None, sens)
                   for s, gt, runs, b in seqs}
        if kind == "supervised_ar":
            out[key] = {n: vars(r) for n, r in per_seq.items()}
        elif kind == "supervised_average_ar":
            out[key] = vars(va.average_ar(list(per_seq.values()), sens))
        elif kind == "cumulative_failures":
            out[key] = va.cumulative_failures(list(per_seq.values()))
        elif kind == "supervised_eao_curve":
            out[key] = curves[entry.get("bounded", True)].tolist()
        elif kind == "supervised_eao_score":
            out[key] = va.eao_score(curves[True], entry["low"], entry["high"])
    return out


def _flatten(value: Any, prefix: str = "") -> dict[str, float]:
    if isinstance(value, dict):
        return {k2: v2 for k, v in value.items() for k2, v2 in _flatten(v, f"{prefix}{k}.").items()}
    if isinstance(value, list):
        return {k2: v2 for i, v in enumerate(value)
                for k2, v2 in _flatten(v, f"{prefix}{i}.").items()}
    return {prefix.rstrip("."): float(value)}


def differences(ours: dict[str, Any], ref: dict[str, Any]) -> dict[str, float]:
    """Largest absolute difference per measure (top-level key); inf where shapes differ."""
    out = {}
    for key in ours:
        if key not in ref:
            continue
        a, b = _flatten(ours[key]), _flatten(ref[key])
        if a.keys() != b.keys():
            out[key] = math.inf
            continue
        out[key] = max((abs(a[k] - b[k]) for k in a), default=0.0)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vot-python", default=str(DEFAULT_VOT_PYTHON),
                        help="python of the venv that has vot-toolkit 0.9.0 "
                             "(default: the checkout's .venv-vot)")
    parser.add_argument("--seed", type=int, default=13)
    parser.add_argument("--write-fixture", type=Path, help="write inputs + reference here")
    parser.add_argument("--json-out", type=Path, help="write the comparison here too")
    parser.add_argument("--vot-side-overlaps", nargs=2, metavar=("IN", "OUT"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.vot_side_overlaps:
        _vot_side_overlaps(*args.vot_side_overlaps)
        return 0

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    data = generate(args.seed)
    ref = run_vot(data, args.vot_python)
    inputs = fixture_inputs(data)
    ours = compute_ours(inputs)
    diff = differences(ours, ref)
    diff["files_differing_from_toolkit"] = float(ref["files_differing_from_toolkit"])
    result = {"toolkit": ref["toolkit"], "seed": args.seed, "max_abs_difference": diff,
              "max_abs_difference_overall": max(diff.values()),
              "reference": {k: v for k, v in ref.items() if k != "overlaps"},
              "ours": {k: v for k, v in ours.items() if k != "overlaps"}}
    text = json.dumps(result, indent=1)
    print(text)
    if args.json_out:
        args.json_out.write_text(text)
    if args.write_fixture:
        fixture = {"about": "vot-toolkit's own numbers for these inputs; regenerate with "
                            "benchmarks/vot_crosscheck.py --write-fixture (see its docstring)",
                   "toolkit": ref["toolkit"], "seed": args.seed, "skip_initialize": SKIP,
                   "analyses": [[k, e] for k, e in ANALYSES], "inputs": inputs,
                   "reference": ref}
        args.write_fixture.parent.mkdir(parents=True, exist_ok=True)
        args.write_fixture.write_text(json.dumps(fixture, separators=(",", ":")) + "\n")
    return 0 if max(diff.values()) <= 1e-6 else 1


if __name__ == "__main__":
    sys.exit(main())
