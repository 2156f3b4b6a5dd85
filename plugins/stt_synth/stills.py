"""stt-stills: training sequences made of real photographs (scikit-image's bundled images).

A crop of one photo (the target) moves, scales and rotates smoothly over another photo (the
background, itself drifting and zooming like a camera), with an exact box. The crop is blended,
never pasted: a feathered alpha with a smooth, irregular rim, the patch's colour statistics
pulled towards the background's, a Poisson-like smooth colour offset that matches the patch's
border to the background under it, then the same blur and sensor noise over the whole frame,
so that hard paste edges cannot become a shortcut for a learned tracker.

scikit-image is in the optional ``train`` extra and imported only when photos are needed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from stt_bench.contract import Dataset, DatasetError
from stt_synth.store import (
    SequenceJob,
    cache_root,
    ensure_generated,
    load_generated,
    source_digest,
    write_dataset,
)

__all__ = ["STILLS_VERSION", "StillsConfig", "available_photos", "ensure_stills", "load_stills",
           "render_still_sequence", "stills_key", "write_stills"]

STILLS_VERSION = "1"
SUBSET = "stills"
CODES = ("SV", "IPR")  # the two challenges a moving photo crop can be said to pose

# Only images shipped inside the scikit-image wheel (never the ones it downloads on demand).
_COLOUR = ("astronaut", "chelsea", "coffee", "rocket", "hubble_deep_field",
           "immunohistochemistry", "retina", "colorwheel", "stereo_motorcycle")
_GREY = ("camera", "brick", "grass", "gravel", "moon", "coins", "cell", "clock", "page", "text")


@dataclass(frozen=True)
class StillsConfig:
    """How many sequences, how long and how large; everything else follows from ``seed``."""

    n_sequences: int = 300
    n_frames: int = 20
    width: int = 480
    height: int = 360
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_sequences < 1 or self.n_frames < 2:
            raise ValueError("stt-stills needs at least 1 sequence of at least 2 frames")
        if self.width < 64 or self.height < 48:
            raise ValueError("stt-stills frames must be at least 64 x 48 pixels")


def _skimage_data():  # noqa: ANN202 - the skimage.data module
    try:
        import skimage.data as data
    except ImportError as exc:
        raise DatasetError("stt-stills needs scikit-image: pip install 'stt-bench[train]' "
                           "(or pip install scikit-image)") from exc
    return data


_PHOTOS: dict[str, np.ndarray] | None = None


def available_photos() -> dict[str, np.ndarray]:
    """name -> RGB uint8 for every bundled scikit-image photo that loads offline."""
    global _PHOTOS
    if _PHOTOS is None:
        data = _skimage_data()
        photos: dict[str, np.ndarray] = {}
        for name in _COLOUR + _GREY:
            loader = getattr(data, name, None)
            if loader is None:
                continue
            try:
                img = loader()
            except Exception:  # noqa: BLE001 - a missing or undecodable file: skip it
                continue
            if isinstance(img, tuple):  # stereo_motorcycle: (left, right, disparity)
                img = img[0]
            img = np.asarray(img)
            if img.dtype != np.uint8:
                continue
            if img.ndim == 2:
                img = np.repeat(img[..., None], 3, axis=2)
            if img.ndim != 3 or img.shape[2] < 3 or min(img.shape[:2]) < 96:
                continue
            photos[name] = np.ascontiguousarray(img[..., :3])
        if len(photos) < 2:
            raise DatasetError("stt-stills: fewer than two scikit-image sample photos load "
                               "offline; reinstall scikit-image")
        _PHOTOS = photos
    return _PHOTOS


def _ease(n: int, rng: np.random.Generator, lo: float, hi: float, dims: int = 1) -> np.ndarray:
    """A smooth random track (cosine-eased knots every 5-10 frames)."""
    times = [0]
    while times[-1] < n - 1:
        times.append(min(n - 1, times[-1] + int(rng.integers(5, 11))))
    vals = rng.uniform(lo, hi, (len(times), dims))
    t = np.arange(n, dtype=np.float64)
    tk = np.asarray(times, np.float64)
    seg = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    f = (t - tk[seg]) / np.maximum(tk[seg + 1] - tk[seg], 1e-9)
    f = (f * f * (3 - 2 * f))[:, None]
    return vals[seg] + (vals[seg + 1] - vals[seg]) * f


def _soft_mask(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Float32 alpha of an h x w patch: 1 inside, a wide feathered, irregular rim to 0."""
    feather = max(2.0, 0.12 * min(h, w))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    # distance to the nearest patch edge, roughened by smooth noise so the rim is not a rectangle
    d = np.minimum(np.minimum(xx + 0.5, w - 0.5 - xx), np.minimum(yy + 0.5, h - 0.5 - yy))
    grid = rng.random((5, 5), dtype=np.float32)
    wobble = cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC) * (0.6 * feather)
    a = np.clip((d - wobble) / feather, 0.0, 1.0)
    return a * a * (3 - 2 * a)


def render_still_sequence(config: StillsConfig, index: int
                          ) -> tuple[list[np.ndarray], np.ndarray, dict[str, np.ndarray]]:
    """Sequence ``index`` of ``config``: (frames RGB, N x 4 1-based boxes, {code: N bools}).

    The box is the extent of the target's alpha >= 1/2 (its visible body, not the faint rim).
    """
    photos = available_photos()
    names = sorted(photos)
    rng = np.random.default_rng(np.random.SeedSequence([config.seed, index, 0x5711]))
    n, w, h = config.n_frames, config.width, config.height
    bg_name, fg_name = rng.choice(names, 2, replace=False)
    bg, fg = photos[str(bg_name)], photos[str(fg_name)]
    if rng.random() < 0.5:
        bg = bg[:, ::-1]
    # background: the photo scaled to cover the frame with margin, then drifting and zooming
    cover = max(w / bg.shape[1], h / bg.shape[0]) * rng.uniform(1.2, 1.5)
    bgs = cv2.resize(bg, (int(bg.shape[1] * cover) + 1, int(bg.shape[0] * cover) + 1),
                     interpolation=cv2.INTER_AREA)
    cam = _ease(n, rng, -0.08, 0.08, 2) * (w, h)
    zoom = _ease(n, rng, 0.9, 1.1)[:, 0]
    # target: a crop of the other photo
    fh, fw = fg.shape[:2]
    side = rng.uniform(0.25, 0.55) * min(fh, fw)
    aspect = np.exp(rng.uniform(-0.6, 0.6))
    ph = int(np.clip(side / np.sqrt(aspect), 24, fh - 2))
    pw = int(np.clip(side * np.sqrt(aspect), 24, fw - 2))
    py = int(rng.integers(0, fh - ph))
    px = int(rng.integers(0, fw - pw))
    patch = fg[py:py + ph, px:px + pw].astype(np.float32)
    # pull its colour statistics partway towards the background's
    k = rng.uniform(0.2, 0.5)
    pm, ps = patch.reshape(-1, 3).mean(0), patch.reshape(-1, 3).std(0) + 1.0
    bm, bs = bgs.reshape(-1, 3).mean(0), bgs.reshape(-1, 3).std(0) + 1.0
    patch = (patch - pm) * (1 + k * (bs / ps - 1)) + pm + k * (bm - pm)
    patch = np.clip(patch, 0, 255)
    alpha = _soft_mask(rng, ph, pw)
    base = rng.uniform(0.12, 0.3) * min(w, h) / max(ph, pw)  # display scale of the patch
    scale = base * np.exp(_ease(n, rng, -0.45, 0.45)[:, 0])
    angle = _ease(n, rng, -0.6, 0.6)[:, 0] * (1.0 if rng.random() < 0.6 else 0.2)
    centre = _ease(n, rng, 0.25, 0.75, 2) * (w, h)
    seam = rng.uniform(0.3, 0.7)  # strength of the seam matching
    blur_sigma = rng.uniform(0.0, 1.0)
    noise_sigma = rng.uniform(1.0, 4.0)
    gain = _ease(n, rng, 0.85, 1.15)[:, 0]
    frames: list[np.ndarray] = []
    boxes = np.zeros((n, 4))
    premult = np.concatenate([patch * alpha[..., None], alpha[..., None] * 255.0], axis=2)
    corners = np.array([[0, 0, 1], [pw, 0, 1], [pw, ph, 1], [0, ph, 1]], np.float64)
    noise = rng.normal(0, noise_sigma, (h + 16, w + 16, 3)).astype(np.float32)
    shifts = rng.integers(0, 16, (n, 2))
    for i in range(n):
        z = float(zoom[i])
        ox = (bgs.shape[1] - w / z) / 2 + cam[i, 0]
        oy = (bgs.shape[0] - h / z) / 2 + cam[i, 1]
        mb = np.array([[1 / z, 0, ox], [0, 1 / z, oy]])
        frame = cv2.warpAffine(bgs, mb, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_REFLECT).astype(np.float32)
        # patch -> frame: rotate and scale about the patch centre, then move to centre[i];
        # warped only over the patch's bounding rectangle
        m = cv2.getRotationMatrix2D((pw / 2, ph / 2), float(np.rad2deg(angle[i])),
                                    float(scale[i]))
        m[:, 2] += centre[i] - (pw / 2, ph / 2)
        pts = corners @ m.T
        x0, y0 = np.maximum(np.floor(pts.min(0)).astype(int) - 1, 0)
        x1, y1 = np.minimum(np.ceil(pts.max(0)).astype(int) + 2, (w, h))
        a = np.zeros((h, w, 1), np.float32)
        if x1 > x0 and y1 > y0:
            m[:, 2] -= (x0, y0)
            warped = cv2.warpAffine(premult, m, (int(x1 - x0), int(y1 - y0)),
                                    flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            pa = warped[..., 3:] / 255.0
            a[y0:y1, x0:x1] = pa
            roi = frame[y0:y1, x0:x1]
            col = warped[..., :3] / np.maximum(pa, 1e-3)
            # Poisson-like seam matching: a smooth colour offset, interpolated inwards from
            # the rim, that brings the patch's border to the background's colour there
            rim = (4.0 * pa * (1.0 - pa))[..., 0]
            sigma = 0.2 * float(max(x1 - x0, y1 - y0))
            num = cv2.GaussianBlur((roi - col) * rim[..., None], (0, 0), sigma)
            den = cv2.GaussianBlur(rim, (0, 0), sigma)[..., None] + 1e-3
            col = col + seam * num / den
            roi[...] = roi * (1 - pa) + col * pa
        if blur_sigma > 0.3:
            frame = cv2.GaussianBlur(frame, (0, 0), blur_sigma)
        sy, sx = shifts[i]
        frame = frame * np.float32(gain[i]) + noise[sy:sy + h, sx:sx + w]
        frames.append(np.clip(frame + 0.5, 0, 255).astype(np.uint8))
        body = a[..., 0] >= 0.5
        rows, cols = np.flatnonzero(body.any(1)), np.flatnonzero(body.any(0))
        if len(rows) == 0:
            boxes[i] = np.nan
            continue
        boxes[i] = [cols[0] + 1, rows[0] + 1, cols[-1] - cols[0] + 1, rows[-1] - rows[0] + 1]
    ratio = scale / scale[0]
    attrs = {"SV": np.maximum(ratio, 1 / ratio) > 1.5,
             "IPR": np.abs(angle - angle[0]) > np.deg2rad(20)}
    return frames, boxes, attrs


def stills_key(config: StillsConfig) -> str:
    """The content key of ``config``'s stills (what the cache folder and dataset.json carry)."""
    photos = sorted(available_photos())  # first: a clear error when scikit-image is missing
    import skimage

    blob = json.dumps({"v": STILLS_VERSION, "source": source_digest(),
                       "config": dataclasses.asdict(config),
                       "photos": photos, "skimage": skimage.__version__,
                       "opencv": cv2.__version__, "numpy": np.__version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def write_stills(config: StillsConfig, out: Path, progress: bool = True) -> Path:
    """Render the stills of ``config`` into ``out`` (same layout and manifest as the presets)."""
    def job(k: int) -> SequenceJob:
        def render(sink):  # noqa: ANN001, ANN202 - a SequenceJob renderer
            frames, gt, fa = render_still_sequence(config, k)
            for i, f in enumerate(frames):
                sink(i, f)
            attrs = tuple(c for c in CODES if fa[c].any())
            return gt, fa, attrs, {"index": k, "config": dataclasses.asdict(config),
                                   "generator": STILLS_VERSION}

        return SequenceJob(f"still-{k + 1:04d}", SUBSET, "train", config.n_frames, render)

    info = {"name": "stt-stills", "description": f"{config.n_sequences} real-photo training "
            f"sequences of {config.n_frames} frames at {config.width}x{config.height}",
            "generator": STILLS_VERSION, "key": stills_key(config), "precision_threshold": 20.0,
            "attribute_names": {"SV": "scale variation", "IPR": "in-plane rotation"}}
    return write_dataset(out, info, [job(k) for k in range(config.n_sequences)], CODES,
                         progress)


def ensure_stills(config: StillsConfig | None = None, progress: bool = True) -> Path:
    """The cached folder for ``config`` (default: 300 x 20 frames at 480x360), made if needed."""
    config = config or StillsConfig()
    final = cache_root() / "synthetic" / f"stt-stills-{stills_key(config)}"
    return ensure_generated(lambda d: write_stills(config, d, progress), final, "stt-stills")


def load_stills(config: StillsConfig | None = None, root: Path | None = None,
                progress: bool = True) -> Dataset:
    """stt-stills as a Dataset (split "train"), from ``root`` or the cache."""
    return load_generated(root if root is not None else ensure_stills(config, progress))
