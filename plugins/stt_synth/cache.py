"""Writing presets in STT layout, the checksum manifest, and the generate-on-first-use cache.

Layout of a generated preset (readable by any OTB/STT toolkit)::

    DIR/dataset.json                      name, splits, subsets, attribute names, generator
    DIR/<subset>/<seq>/img/0001.jpg ...   1920x1080 baseline JPEG frames
    DIR/<subset>/<seq>/groundtruth_rect.txt   x,y,w,h per line, 1-based, comma-separated
    DIR/<subset>/<seq>/attrs.txt          the sequence's attribute codes ("IV, SV, MB")
    DIR/<subset>/<seq>/frame_attributes.csv   IV,BC,DEF,OCC,IPR,SV,OPR,MB then a 0/1 row per frame
    DIR/<subset>/<seq>/meta.json          tool, split, seed, scene settings
    DIR/checksums.sha256                  sha256 of every other file; written last, atomically

A directory without a manifest, or whose files do not match it, is never used.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import shutil
import sys
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stt_bench.datasets.base import Dataset, DatasetError, Sequence
from stt_synth.presets import Preset, SequencePlan, get_preset
from stt_synth.render import (
    ATTRIBUTE_NAMES,
    CHALLENGES,
    JPEG_QUALITY,
    encode_jpeg,
    render_sequence_detailed,
)

__all__ = [
    "GENERATOR_VERSION",
    "MANIFEST",
    "SequenceJob",
    "cache_root",
    "ensure_preset",
    "generate_into",
    "generate_preset",
    "load_generated",
    "preset_cache_dir",
    "preset_key",
    "source_digest",
    "verify_manifest",
    "write_dataset",
    "write_preset",
]

# Bump whenever a change to the renderer or the presets changes any output byte. The key also
# hashes the generator's own source files, so an edit regenerates even if nobody bumps this.
GENERATOR_VERSION = "2"
_SOURCES = ("render.py", "tools.py", "presets.py", "stills.py", "cache.py")
MANIFEST = "checksums.sha256"
_STAMP = ".verified"  # not in the manifest: a stat fingerprint of the last full check
ENV_CACHE = "STT_BENCH_CACHE"


def cache_root() -> Path:
    """$STT_BENCH_CACHE, else ~/.cache/stt-bench."""
    env = os.environ.get(ENV_CACHE)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "stt-bench"


def _plan_json(plan: SequencePlan) -> dict:
    return {"name": plan.name, "split": plan.split, "seed": plan.seed,
            "config": dataclasses.asdict(plan.config)}


def source_digest() -> str:
    """sha256 over the generator's source files (any edit changes every cache key)."""
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in _SOURCES:
        h.update(name.encode() + b"\0" + (here / name).read_bytes())
    return h.hexdigest()


def preset_key(preset: Preset) -> str:
    """A digest of everything that decides the bytes: generator version and source, scenes,
    seeds, codec and library versions."""
    import cv2

    blob = json.dumps({"generator": GENERATOR_VERSION, "source": source_digest(),
                       "jpeg_quality": JPEG_QUALITY,
                       "opencv": cv2.__version__, "numpy": np.__version__,
                       "name": preset.name, "sequences": [_plan_json(p) for p in preset.sequences]},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _fmt(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:.3f}"


def _progress(total: int, desc: str, enabled: bool):  # noqa: ANN202 - tqdm or a stand-in
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="frame", leave=False,
                disable=not (enabled and sys.stderr.isatty()))


FrameSink = Callable[[int, np.ndarray], None]


@dataclass(frozen=True)
class SequenceJob:
    """One sequence to write: ``render(sink)`` feeds frames to ``sink`` and returns
    (N x 4 1-based boxes, {code: N bools}, sequence attribute codes, metadata)."""

    name: str
    subset: str
    split: str
    n_frames: int
    render: Callable[[FrameSink], tuple[np.ndarray, dict[str, np.ndarray], tuple[str, ...], dict]]


def write_dataset(out: Path, info: dict, jobs: list[SequenceJob], codes: tuple[str, ...],
                  progress: bool = True) -> Path:
    """Write ``jobs`` in STT layout under ``out`` plus dataset.json (``info`` + splits,
    subsets, sequence list); the checksum manifest is written last, atomically."""
    import cv2

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}

    def put(rel: str, data: bytes) -> None:
        path = out / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        files[rel] = hashlib.sha256(data).hexdigest()

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # one code path, no scheduling effects on the bytes
    bar = _progress(sum(j.n_frames for j in jobs), f"generating {info['name']}", progress)
    try:
        for job in jobs:
            base = f"{job.subset}/{job.name}"

            def sink(i: int, frame: np.ndarray, base: str = base) -> None:
                put(f"{base}/img/{i + 1:04d}.jpg", encode_jpeg(frame))
                bar.update(1)

            gt_arr, frame_attrs, attrs, meta = job.render(sink)
            gt = "".join(",".join(_fmt(v) for v in row) + "\n" for row in gt_arr)
            put(f"{base}/groundtruth_rect.txt", gt.encode())
            put(f"{base}/attrs.txt", (", ".join(attrs) + "\n").encode())
            # header of codes, then one 0/1 row per frame (the format the OTB/STT loaders read)
            lines = [",".join(codes)]
            for i in range(len(gt_arr)):
                lines.append(",".join(str(int(frame_attrs[c][i])) for c in codes))
            put(f"{base}/frame_attributes.csv", ("\n".join(lines) + "\n").encode())
            put(f"{base}/meta.json", json.dumps(meta, indent=1, sort_keys=True).encode())
    finally:
        bar.close()
        cv2.setNumThreads(threads)
    splits: dict[str, list[str]] = {}
    subsets: dict[str, list[str]] = {}
    for job in jobs:
        splits.setdefault(job.split, []).append(job.name)
        subsets.setdefault(job.subset, []).append(job.name)
    info = dict(info) | {"splits": splits, "subsets": subsets,
                         "sequences": [{"name": j.name, "subset": j.subset, "split": j.split}
                                       for j in jobs]}
    put("dataset.json", json.dumps(info, indent=1).encode())
    manifest = "".join(f"{digest}  {rel}\n" for rel, digest in sorted(files.items()))
    _write_atomic(out / MANIFEST, manifest.encode())
    return out


def _preset_job(plan: SequencePlan) -> SequenceJob:
    def render(sink: FrameSink) -> tuple[np.ndarray, dict[str, np.ndarray], tuple[str, ...],
                                         dict]:
        r = render_sequence_detailed(plan.config, plan.seed, sink=sink)
        meta = _plan_json(plan) | {"subset": plan.config.subset, "tool": plan.config.tool,
                                   "render": r.meta, "generator": GENERATOR_VERSION}
        return r.ground_truth, r.frame_attributes, plan.config.challenges, meta

    return SequenceJob(plan.name, plan.config.subset, plan.split, plan.config.n_frames, render)


def write_preset(preset: Preset, out: Path, progress: bool = True) -> Path:
    """Render ``preset`` into the empty or absent folder ``out``; the manifest comes last."""
    info = {"name": preset.name, "description": preset.description,
            "generator": GENERATOR_VERSION, "key": preset_key(preset),
            "precision_threshold": preset.precision_threshold,
            "attribute_names": ATTRIBUTE_NAMES}
    return write_dataset(out, info, [_preset_job(p) for p in preset.sequences], CHALLENGES,
                         progress)


def _fingerprint(root: Path, rels: list[str]) -> str:
    h = hashlib.sha256()
    for rel in rels:
        st = (root / rel).stat()
        h.update(f"{rel}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def verify_manifest(root: Path, full: bool = False) -> str | None:
    """None when ``root`` matches its manifest, else why not (one line).

    A full check hashes every file; afterwards a stamp records each file's size and mtime so
    later checks only re-hash when something was touched. ``full`` forces the hashing.
    """
    root = Path(root)
    mpath = root / MANIFEST
    if not mpath.is_file():
        return f"{mpath}: missing (generation never finished)"
    entries: dict[str, str] = {}
    for lineno, line in enumerate(mpath.read_text().splitlines(), 1):
        digest, sep, rel = line.partition("  ")
        if not sep or len(digest) != 64 or not rel:
            return f"{mpath}, line {lineno}: expected '<sha256>  <path>'"
        entries[rel] = digest
    rels = sorted(entries)
    for rel in rels:
        if not (root / rel).is_file():
            return f"{root / rel}: listed in {MANIFEST} but missing"
    stamp = root / _STAMP
    manifest_digest = _sha256(mpath)
    fp = _fingerprint(root, rels)
    if not full and stamp.is_file() and stamp.read_text() == f"{manifest_digest} {fp}":
        return None
    for rel in rels:
        if _sha256(root / rel) != entries[rel]:
            return f"{root / rel}: checksum does not match {MANIFEST} (corrupt file)"
    # a read-only copy is still valid, just checked in full each time
    with contextlib.suppress(OSError):
        _write_atomic(stamp, f"{manifest_digest} {fp}".encode())
    return None


def _read_sequence(root: Path, entry: dict) -> Sequence:
    folder = root / entry["subset"] / entry["name"]
    gt_path = folder / "groundtruth_rect.txt"
    rows = []
    for lineno, line in enumerate(gt_path.read_text().splitlines(), 1):
        parts = line.strip().split(",")
        if len(parts) != 4:
            raise DatasetError(f"{gt_path}, line {lineno}: expected 4 comma-separated numbers")
        rows.append([float(p) for p in parts])
    gt = np.asarray(rows, dtype=np.float64)
    n = len(gt)
    frames = [folder / "img" / f"{i:04d}.jpg" for i in range(1, n + 1)]
    attrs = tuple(a.strip() for a in (folder / "attrs.txt").read_text().split(",") if a.strip())
    fa_path = folder / "frame_attributes.csv"
    lines = fa_path.read_text().splitlines()
    header = [c for c in lines[0].split(",") if c]
    table = np.array([[int(v) for v in ln.split(",") if v] for ln in lines[1:]],
                     dtype=bool).reshape(len(lines) - 1, len(header))
    if table.shape != (n, len(header)):
        raise DatasetError(f"{fa_path}: expected {n} rows of {len(header)} flags")
    meta = json.loads((folder / "meta.json").read_text())
    cfg = meta.get("config", {})
    return Sequence(name=entry["name"], frames=frames, ground_truth=gt, attributes=attrs,
                    frame_attributes={c: table[:, k] for k, c in enumerate(header)},
                    image_size=(int(cfg.get("width", 1920)), int(cfg.get("height", 1080))),
                    subset=entry["subset"], meta=meta)


def load_generated(root: Path, full_check: bool = False) -> Dataset:
    """Read a generated preset folder (the cache or ``dataset generate --out``), verified."""
    root = Path(root)
    problem = verify_manifest(root, full=full_check)
    if problem:
        raise DatasetError(f"{root} is not a complete synthetic preset: {problem}")
    info = json.loads((root / "dataset.json").read_text())
    seqs = [_read_sequence(root, e) for e in info["sequences"]]
    return Dataset(name=info["name"], sequences=seqs,
                   precision_threshold=float(info["precision_threshold"]),
                   attribute_names=dict(info["attribute_names"]),
                   subsets={k: list(v) for k, v in info["subsets"].items()},
                   splits={k: list(v) for k, v in info["splits"].items()},
                   root=root, description=info.get("description", ""))


def generate_into(write: Callable[[Path], Path], final: Path) -> Path:
    """Run ``write(tmp)`` on a private sibling folder, then rename it into place in one step."""
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f".{final.name}.{os.getpid()}.{uuid.uuid4().hex[:6]}.partial")
    try:
        write(tmp)
        try:
            os.rename(tmp, final)
        except OSError:
            # someone else finished first (or left an empty folder): keep a valid copy only
            if final.is_dir() and verify_manifest(final) is None:
                shutil.rmtree(tmp, ignore_errors=True)
                return final
            shutil.rmtree(final, ignore_errors=True)
            os.rename(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final


def _resolve(preset: str | Preset) -> Preset:
    if isinstance(preset, Preset):
        return preset
    try:
        return get_preset(preset)
    except ValueError as exc:
        raise DatasetError(f"{exc} (or stt-stills)") from None


def preset_cache_dir(preset: str | Preset) -> Path:
    """Where the cache keeps ``preset`` (the folder name carries the content key)."""
    p = _resolve(preset)
    return cache_root() / "synthetic" / f"{p.name}-{preset_key(p)}"


def ensure_preset(preset: str | Preset, progress: bool = True) -> Path:
    """The cached folder of ``preset`` (a name or a Preset), generated or regenerated as needed.

    A folder that fails its manifest check (missing, half-written, corrupt) is deleted and
    rendered again; it is never used.
    """
    p = _resolve(preset)
    final = preset_cache_dir(p)
    if final.is_dir():
        problem = verify_manifest(final)
        if problem is None:
            return final
        print(f"stt-bench: regenerating {p.name}: {problem}", file=sys.stderr)
        shutil.rmtree(final, ignore_errors=True)
    return generate_into(lambda d: write_preset(p, d, progress), final)


def generate_preset(name: str | Preset, out: Path, progress: bool = True) -> Path:
    """Write preset ``name`` (stt-synth, stt-synth-full, stt-stills) in STT layout to ``out``.

    ``out`` must be absent or empty; returns it. Copies the cache when that holds a valid
    copy, else renders. A folder already holding a valid copy of the same preset version is
    left as it is.
    """
    out = Path(out).expanduser()
    if name == "stt-stills":
        from stt_synth.stills import StillsConfig, _stills_key, write_stills

        key, cached = _stills_key(StillsConfig()), None

        def write(d: Path) -> Path:
            return write_stills(StillsConfig(), d, progress)
    else:
        p = _resolve(name)
        key, cached = preset_key(p), preset_cache_dir(p)

        def write(d: Path) -> Path:
            return write_preset(p, d, progress)
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out}: exists and is not a folder")
    if out.exists() and any(out.iterdir()):
        if (out / MANIFEST).is_file() and verify_manifest(out) is None:
            info = json.loads((out / "dataset.json").read_text())
            if info.get("key") == key:
                return out
        raise DatasetError(f"{out}: folder is not empty; give a new or empty folder")
    if out.exists():
        out.rmdir()
    if cached is not None and cached.is_dir() and verify_manifest(cached) is None:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.{uuid.uuid4().hex[:6]}.partial")
        shutil.copytree(cached, tmp, ignore=shutil.ignore_patterns(_STAMP))
        os.rename(tmp, out)
        return out
    return generate_into(write, out)
