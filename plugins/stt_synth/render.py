"""Procedural endoscopic scenes with exact instrument-head boxes and per-frame challenge labels.

Everything is drawn at an internal resolution (``render_scale`` of the output size) with numpy
and OpenCV and upscaled once at the end. A sequence is fully decided by its
:class:`SceneConfig` and seed: all random draws come from one ``numpy.random.Generator`` in a
fixed order, and the hot path uses only element-wise IEEE arithmetic, integer compositing and
OpenCV's fixed-point 8-bit filters, so a given seed renders the same pixels on every run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from stt_synth.tools import (
    JAWED,
    LAPAROSCOPIC,
    MATERIALS,
    ROBOTIC,
    SPECULAR,
    TOOL_NAMES,
    head_parts,
)

__all__ = [
    "ATTRIBUTE_NAMES",
    "CHALLENGES",
    "SUBSETS",
    "RenderedSequence",
    "SceneConfig",
    "encode_jpeg",
    "render_sequence",
    "render_sequence_detailed",
]

CHALLENGES = ("IV", "BC", "DEF", "OCC", "IPR", "SV", "OPR", "MB")
ATTRIBUTE_NAMES = {
    "IV": "illumination variation", "BC": "background clutter", "DEF": "deformation",
    "OCC": "occlusion", "IPR": "in-plane rotation", "SV": "scale variation",
    "OPR": "out-of-plane rotation", "MB": "motion blur",
}
SUBSETS = {"m2cai-tool-tracking": LAPAROSCOPIC, "robot-assisted-tracking": ROBOTIC}
JPEG_QUALITY = 90

# Per-frame label thresholds, relative to the first frame (what the tracker was given).
IV_GAIN_CHANGE = 0.2  # |gain / gain_0 - 1|
IPR_ANGLE = np.deg2rad(20.0)
SV_RATIO = 1.5
OPR_ASPECT = 1.25
DEF_ANGLE = np.deg2rad(12.0)
OCC_COVER = 0.1  # fraction of the head mask under an occluder with alpha > 1/2
MB_LENGTH = 0.0085  # blur length as a fraction of the frame width (16 px at 1920)
BC_DISTANCE = 2.5  # distractor centre within this many target-box diagonals

HEAD_STRETCH = 1.7  # head lengths in tools.py are in radii; real jaws are ~3 diameters long
HEAD_LENGTH = 4.3 * HEAD_STRETCH  # nominal head length in shaft radii
_EXPOSURE = 0.5  # blur length = exposure x displacement per frame
_SHAFT_STRIPS = 12
_SHIFT = 4  # fixed-point bits for cv2.fillPoly: sub-pixel polygon vertices
# Dark metallic shafts (gunmetal, anodised) under bright steel heads, as on real instruments:
# the head, not the shaft, is what stands out.
_SHAFT_RGB = {"m2cai-tool-tracking": (92.0, 96.0, 104.0),
              "robot-assisted-tracking": (62.0, 64.0, 72.0)}


@dataclass(frozen=True)
class SceneConfig:
    """What one synthetic sequence shows (the seed decides everything else)."""

    tool: str = "grasper"
    challenges: tuple[str, ...] = ()
    n_frames: int = 90
    width: int = 1920
    height: int = 1080
    render_scale: float = 0.5
    subset: str = "m2cai-tool-tracking"
    extra_instrument: bool | None = None  # a third, unrelated tool; None: the seed decides
    occluder: str | None = None  # "instrument", "flap" or "smoke"; None: the seed decides
    speed: float = 1.0  # scales the target's ordinary (non-burst) speed

    def __post_init__(self) -> None:
        bad = [c for c in self.challenges if c not in CHALLENGES]
        if bad:
            raise ValueError(f"unknown challenge code(s) {bad}; expected some of {CHALLENGES}")
        if self.tool not in TOOL_NAMES:
            raise ValueError(f"unknown tool type {self.tool!r}; expected one of {TOOL_NAMES}")
        if self.subset not in SUBSETS:
            raise ValueError(f"unknown subset {self.subset!r}; expected one of {list(SUBSETS)}")
        if self.tool not in SUBSETS[self.subset]:
            raise ValueError(f"tool {self.tool!r} is not in subset {self.subset!r} "
                             f"({', '.join(SUBSETS[self.subset])})")
        if "DEF" in self.challenges and self.tool not in JAWED:
            raise ValueError(f"DEF (jaws opening) needs a jawed tool, not {self.tool!r}; "
                             f"jawed: {', '.join(sorted(JAWED))}")
        if self.occluder not in (None, "instrument", "flap", "smoke"):
            raise ValueError(f"occluder must be instrument, flap or smoke, not {self.occluder!r}")
        if self.n_frames < 2 or self.width < 64 or self.height < 48:
            raise ValueError("a scene needs at least 2 frames of at least 64 x 48 pixels")
        if not 0.05 <= self.render_scale <= 1.0:
            raise ValueError(f"render_scale must be in [0.05, 1], got {self.render_scale}")

    @property
    def internal_size(self) -> tuple[int, int]:
        return (max(32, round(self.width * self.render_scale)),
                max(24, round(self.height * self.render_scale)))


@dataclass
class RenderedSequence:
    """Frames (RGB, output size), 1-based OTB boxes, per-frame labels and what made them."""

    frames: list[np.ndarray]
    ground_truth: np.ndarray  # N x 4 [x, y, w, h], 1-based (x_otb = x_pixel0 + 1)
    frame_attributes: dict[str, np.ndarray]
    head_masks: list[tuple[tuple[int, int], np.ndarray]] = field(default_factory=list)
    # ^ per frame: ((x0, y0), bool mask) of the target head at internal resolution
    coverage: np.ndarray | None = None  # fraction of the head under an occluder, per frame
    scale: np.ndarray | None = None  # target depth scale per frame
    meta: dict = field(default_factory=dict)


# --- random tracks -------------------------------------------------------------------------


def _ease(times: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Piecewise smoothstep through knots (times increasing from 0 to n - 1): stop-and-go."""
    values = np.asarray(values, dtype=np.float64)
    flat = values.reshape(len(times), -1)
    t = np.arange(n, dtype=np.float64)
    seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    t0, t1 = times[seg], times[seg + 1]
    f = np.clip((t - t0) / np.maximum(t1 - t0, 1e-9), 0.0, 1.0)
    w = (f * f * (3.0 - 2.0 * f))[:, None]
    out = flat[seg] + (flat[seg + 1] - flat[seg]) * w
    return out.reshape((n,) + values.shape[1:])


def _knot_times(rng: np.random.Generator, n: int, lo: int, hi: int) -> np.ndarray:
    times = [0]
    while times[-1] < n - 1:
        times.append(min(n - 1, times[-1] + int(rng.integers(lo, hi + 1))))
    return np.asarray(times, dtype=np.float64)


def _wander(rng: np.random.Generator, n: int, lo: float, hi: float, seg: tuple[int, int],
            start: float | None = None) -> np.ndarray:
    times = _knot_times(rng, n, *seg)
    vals = rng.uniform(lo, hi, len(times))
    if start is not None:
        vals[0] = start
    return _ease(times, vals, n)


def _windows(rng: np.random.Generator, n: int, count: int, frac: tuple[float, float]
             ) -> list[tuple[int, int]]:
    """Non-overlapping event windows after the first 15% of the sequence.

    ``frac`` is a fraction of the sequence up to 150 frames: an event lasts as long in a long
    video as in a short one (long videos get more events instead).
    """
    out: list[tuple[int, int]] = []
    slot = (n - int(0.15 * n)) / count
    for k in range(count):
        length = max(6, int(rng.uniform(*frac) * min(n, 150)))
        length = min(length, max(4, int(slot) - 2))
        lo = int(0.15 * n + k * slot)
        start = lo + int(rng.integers(0, max(1, int(slot) - length)))
        out.append((start, min(n - 1, start + length)))
    return out


def _pulse(n: int, windows: list[tuple[int, int]], ramp: float = 0.3) -> np.ndarray:
    """0 outside the windows, rising smoothly to 1 inside each (ramp: fraction of the window)."""
    w = np.zeros(n)
    t = np.arange(n, dtype=np.float64)
    for a, b in windows:
        r = max(1.0, ramp * (b - a))
        up = np.clip((t - a) / r, 0, 1)
        down = np.clip((b - t) / r, 0, 1)
        f = np.minimum(up, down)
        w = np.maximum(w, f * f * (3 - 2 * f))
    return w


# --- textures ------------------------------------------------------------------------------


def _fbm(rng: np.random.Generator, h: int, w: int, cells: tuple[int, ...],
         gain: float = 0.5) -> np.ndarray:
    """Fractal value noise in [0, 1]: random grids upsampled and summed (float32, h x w)."""
    out = np.zeros((h, w), np.float32)
    amp = 1.0
    for c in cells:
        gh, gw = max(2, int(round(c * h / max(h, w)))) + 1, c + 1
        grid = rng.random((gh, gw), dtype=np.float32)
        out += amp * cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
        amp *= gain
    lo, hi = float(out.min()), float(out.max())
    return (out - lo) / max(hi - lo, 1e-6)


def _tissue(rng: np.random.Generator, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """The scene's tissue canvas: RGB uint8 and (nx, ny, wetness) uint8 for the speculars."""
    base = _fbm(rng, h, w, (3, 6, 12, 24))
    mottle = _fbm(rng, h, w, (20, 48, 96), 0.6)
    height = _fbm(rng, h, w, (4, 9, 20, 60), 0.55)
    crease_n = _fbm(rng, h, w, (5, 11), 0.5)
    fat_n = _fbm(rng, h, w, (3, 7, 16), 0.5)
    dark = np.array([110.0, 28.0, 34.0]) * rng.uniform(0.9, 1.1, 3)
    light = np.array([222.0, 118.0, 112.0]) * rng.uniform(0.92, 1.05, 3)
    t = (0.25 + 0.75 * base)[..., None]
    rgb = dark + (light - dark) * t
    rgb *= (0.88 + 0.24 * mottle)[..., None]
    # creases: thin dark valleys along a level set of smooth noise
    d = (crease_n - 0.5) / 0.035
    crease = np.clip(1.0 - d * d, 0.0, 1.0) ** 2
    rgb *= (1.0 - 0.45 * crease)[..., None]
    # fat: yellow islands where another noise field is high
    fat_level = rng.uniform(0.62, 0.8)
    fat = np.clip((fat_n - fat_level) / 0.08, 0.0, 1.0)
    fat = fat * fat * (3 - 2 * fat)
    fat_rgb = np.array([232.0, 196.0, 122.0]) * (0.9 + 0.15 * mottle)[..., None]
    rgb = rgb * (1 - 0.85 * fat[..., None]) + fat_rgb * (0.85 * fat[..., None])
    # vessels: tapering random walks, a few branches each
    vmask = np.zeros((h, w), np.uint8)
    scale = max(h, w) / 960.0
    for _ in range(int(rng.integers(8, 18))):
        pts = [rng.uniform((0, 0), (w, h))]
        ang = rng.uniform(0, 2 * np.pi)
        steps = int(rng.integers(40, 160))
        turns = rng.normal(0.0, 0.22, steps)
        for k in range(steps):
            ang += turns[k]
            pts.append(pts[-1] + 4.0 * scale * np.array([np.cos(ang), np.sin(ang)]))
        arr = np.asarray(pts)
        thick = float(rng.uniform(1.5, 4.5)) * scale
        for part in range(3):
            seg = arr[part * steps // 3: (part + 1) * steps // 3 + 1]
            width = max(1, int(round(thick * (1.0 - 0.3 * part))))
            cv2.polylines(vmask, [np.round(seg * 16).astype(np.int32)], False, 255, width,
                          cv2.LINE_AA, _SHIFT)
    vmask = cv2.GaussianBlur(vmask, (3, 3), 0)
    va = (vmask.astype(np.float32) / 255.0 * 0.42)[..., None]
    rgb = rgb * (1 - va) + np.array([128.0, 26.0, 48.0]) * va
    # diffuse relief from the height field
    gy, gx = np.gradient(height * 40.0)
    lam = np.clip(0.82 + 0.5 * (-0.6 * gx - 0.8 * gy), 0.55, 1.15)
    rgb *= lam[..., None]
    rgb8 = np.clip(rgb + 0.5, 0, 255).astype(np.uint8)
    bumps = height + 0.3 * _fbm(rng, h, w, (30, 60), 0.5)
    ny, nx = np.gradient(bumps * (60.0 / scale) * scale)
    wet = np.clip(0.45 + 0.7 * base - 0.5 * fat, 0.0, 1.0) * (1 - 0.6 * crease)
    aux = np.stack([np.clip(nx, -1, 1) * 127 + 128, np.clip(ny, -1, 1) * 127 + 128, wet * 255],
                   axis=-1)
    return rgb8, np.clip(aux + 0.5, 0, 255).astype(np.uint8)


# --- instruments ---------------------------------------------------------------------------


@dataclass
class _Instrument:
    tool: str
    role: str  # target, distractor, occluder, other
    shaft_rgb: tuple[float, float, float]
    pos: np.ndarray  # n x 2, head base (where the shaft meets the head), internal px
    theta: np.ndarray  # n, axis direction (towards the tip)
    scale: np.ndarray  # n, depth scale (1 = nominal size)
    pitch: np.ndarray  # n, foreshortening along the axis (1 = in the image plane)
    width: np.ndarray  # n, foreshortening across the axis
    jaw: np.ndarray  # n, jaw opening (radians)


def _fill(img: np.ndarray, polys: list[np.ndarray], offset: np.ndarray, color: float | tuple,
          aa: bool = True) -> None:
    pts = [np.round((p - offset) * (1 << _SHIFT)).astype(np.int32) for p in polys]
    cv2.fillPoly(img, pts, color, cv2.LINE_AA if aa else cv2.LINE_8, _SHIFT)


def _shade(material: str, v: np.ndarray, gain: float) -> np.ndarray:
    """Cylindrical metal shading across the axis (v in shaft radii), RGB float32."""
    vc = np.clip(v, -1.0, 1.0)
    nz = np.sqrt(1.0 - vc * vc)
    d = (vc - 0.35) / 0.25
    spec = np.clip(1.0 - d * d, 0.0, 1.0) ** 3
    base = np.asarray(MATERIALS[material], np.float32)
    out = base * (0.32 + 0.68 * nz)[..., None] + (255.0 * SPECULAR[material]) * spec[..., None]
    return out * np.float32(gain)


def _line_kernel(vec: np.ndarray) -> np.ndarray:
    length = float(np.hypot(*vec))
    k = 2 * int(np.ceil(length / 2.0)) + 1
    ker = np.zeros((k, k), np.float32)
    c = k // 2
    a = np.round((c - vec / 2.0) * 16).astype(np.int32)
    b = np.round((c + vec / 2.0) * 16).astype(np.int32)
    cv2.line(ker, tuple(int(x) for x in a), tuple(int(x) for x in b), 1.0, 1, cv2.LINE_AA, 4)
    return ker / max(float(ker.sum()), 1e-6)


class _Layer:
    """An instrument drawn on black: premultiplied RGB and alpha (uint8) over a frame ROI."""

    def __init__(self, x0: int, y0: int, x1: int, y1: int) -> None:
        self.x0, self.y0, self.x1, self.y1 = x0, y0, x1, y1
        self.rgb = np.zeros((y1 - y0, x1 - x0, 3), np.uint8)
        self.alpha = np.zeros((y1 - y0, x1 - x0), np.uint8)

    def blur(self, vec: np.ndarray, box: tuple[int, int, int, int] | None = None) -> None:
        """Motion-blur the layer, or only ``box`` (x0, y0, x1, y1 in frame pixels)."""
        ker = _line_kernel(vec)
        if box is None:
            box = (self.x0, self.y0, self.x1, self.y1)
        bx0, by0 = max(box[0], self.x0) - self.x0, max(box[1], self.y0) - self.y0
        bx1, by1 = min(box[2], self.x1) - self.x0, min(box[3], self.y1) - self.y0
        if bx1 <= bx0 or by1 <= by0:
            return
        for arr in (self.rgb, self.alpha):
            arr[by0:by1, bx0:bx1] = cv2.filter2D(arr[by0:by1, bx0:bx1], -1, ker,
                                                 borderType=cv2.BORDER_REPLICATE)

    def composite(self, frame: np.ndarray) -> None:
        # OpenCV's saturating 8-bit arithmetic: one SIMD pass per step
        roi = frame[self.y0:self.y1, self.x0:self.x1]
        inv = cv2.merge([255 - self.alpha] * 3)
        under = cv2.multiply(roi, inv, scale=1.0 / 255.0)
        roi[...] = cv2.add(under, self.rgb)


def _draw_instrument(inst: _Instrument, i: int, r0: float, gain: float, size: tuple[int, int],
                     blur: np.ndarray | None, want_mask: bool
                     ) -> tuple[_Layer | None, tuple[int, int, np.ndarray] | None]:
    """The instrument's layer for frame i and, if asked, its head mask (x0, y0, bool mask)."""
    w, h = size
    th = float(inst.theta[i])
    r = r0 * float(inst.scale[i])
    e = np.array([np.cos(th), np.sin(th)]) * r * float(inst.pitch[i])
    nv = np.array([-np.sin(th), np.cos(th)]) * r * float(inst.width[i])
    p = inst.pos[i]

    def to_img(poly: np.ndarray) -> np.ndarray:
        return p + poly[:, :1] * e + poly[:, 1:2] * nv

    parts = head_parts(inst.tool, float(inst.jaw[i]))
    head_polys = [to_img(pt.poly * (HEAD_STRETCH, 1.0)) for pt in parts]
    far = 3.0 * (w + h) / max(r * float(inst.pitch[i]), 1e-3)
    shaft = to_img(np.array([[-far, -1.0], [0.3, -1.0], [0.3, 1.0], [-far, 1.0]]))
    pad = 3 + (int(np.ceil(np.hypot(*blur))) if blur is not None else 0)
    allp = np.concatenate(head_polys)
    hx0, hy0 = np.floor(allp.min(axis=0)).astype(int) - pad
    hx1, hy1 = np.ceil(allp.max(axis=0)).astype(int) + pad + 1
    # the layer covers the shaft's and the head's extent, clipped to the frame
    sx = np.concatenate([shaft[:, 0], [hx0, hx1]])
    sy = np.concatenate([shaft[:, 1], [hy0, hy1]])
    x0, y0 = max(0, int(np.floor(sx.min())) - pad), max(0, int(np.floor(sy.min())) - pad)
    x1, y1 = min(w, int(np.ceil(sx.max())) + pad + 1), min(h, int(np.ceil(sy.max())) + pad + 1)
    if x1 <= x0 or y1 <= y0:
        return None, None
    layer = _Layer(x0, y0, x1, y1)
    off = np.array([x0, y0], np.float64)
    # shaft: an anti-aliased dark rim, then flat-shaded strips across the cylinder
    mat = "steel"
    base = np.asarray(inst.shaft_rgb, np.float32)
    _fill(layer.alpha, [shaft], off, 255)
    _fill(layer.rgb, [shaft], off, tuple(float(c) * 0.35 * gain for c in base))
    edges = np.linspace(-0.92, 0.92, _SHAFT_STRIPS + 1)
    mids = (edges[:-1] + edges[1:]) / 2
    shades = _shade(mat, mids, gain) * (base / np.asarray(MATERIALS[mat], np.float32))
    for k in range(_SHAFT_STRIPS):
        strip = to_img(np.array([[-far, edges[k]], [0.3, edges[k]], [0.3, edges[k + 1]],
                                 [-far, edges[k + 1]]]))
        _fill(layer.rgb, [strip], off, tuple(float(np.clip(c, 0, 255)) for c in shades[k]),
              aa=False)
    # head: per-pixel shading on the head's own (small) ROI
    bx0, by0 = max(hx0, x0), max(hy0, y0)
    bx1, by1 = min(hx1, x1), min(hy1, y1)
    head_mask = None
    if bx1 > bx0 and by1 > by0:
        hoff = np.array([bx0, by0], np.float64)
        ys, xs = np.mgrid[by0:by1, bx0:bx1].astype(np.float32)
        nn = nv / max(float(np.hypot(*nv)) ** 2, 1e-9)
        v = (xs - np.float32(p[0])) * np.float32(nn[0]) + (ys - np.float32(p[1])) * np.float32(
            nn[1])
        sub_rgb = layer.rgb[by0 - y0:by1 - y0, bx0 - x0:bx1 - x0].astype(np.float32)
        sub_a = layer.alpha[by0 - y0:by1 - y0, bx0 - x0:bx1 - x0].astype(np.float32) / 255
        union = np.zeros((by1 - by0, bx1 - bx0), np.uint8)
        m8 = np.zeros_like(union)
        shaded: dict[str, np.ndarray] = {}  # parts of one material share their shading
        for part, poly in zip(parts, head_polys, strict=True):
            m8[...] = 0
            _fill(m8, [poly], hoff, 255)
            np.maximum(union, m8, out=union)
            m = (m8.astype(np.float32) / 255)[..., None]
            if part.material not in shaded:
                shaded[part.material] = _shade(part.material, v / 1.15, gain)
            col = shaded[part.material]
            sub_rgb = sub_rgb * (1 - m) + col * m
            sub_a = sub_a + m[..., 0] * (1 - sub_a)
        layer.rgb[by0 - y0:by1 - y0, bx0 - x0:bx1 - x0] = np.clip(sub_rgb + 0.5, 0, 255).astype(
            np.uint8)
        layer.alpha[by0 - y0:by1 - y0, bx0 - x0:bx1 - x0] = np.clip(sub_a * 255 + 0.5, 0, 255
                                                                      ).astype(np.uint8)
        if want_mask:
            head_mask = (bx0, by0, union > 0)
    if blur is not None:
        # Blur along the shaft axis changes nothing but the head end, so a shaft sliding
        # along itself only needs its head region blurred (a large saving on big layers).
        across = abs(float(blur[0] * -np.sin(th) + blur[1] * np.cos(th)))
        reach = int(np.ceil(np.hypot(*blur))) + int(HEAD_LENGTH * r * 0.5)
        layer.blur(blur, None if across >= 2.0 else (hx0 - reach, hy0 - reach, hx1 + reach,
                                                      hy1 + reach))
    return layer, head_mask


# --- the scene plan ------------------------------------------------------------------------


def _fit(rng: np.random.Generator, p: np.ndarray, dist: float, centre: np.ndarray,
         half: np.ndarray) -> np.ndarray:
    """A point about ``dist`` from p inside the ellipse (centre, half axes), else the nearest."""
    best, best_d = p, -1.0
    for _ in range(24):
        ang = rng.uniform(0, 2 * np.pi)
        q = p + dist * np.array([np.cos(ang), np.sin(ang)])
        if (((q - centre) / half) ** 2).sum() <= 1.0:
            return q
        q = centre + (q - centre) / max(1.0, float(np.sqrt((((q - centre) / half) ** 2).sum())))
        qd = float(np.hypot(*(q - p)))
        if qd > best_d:
            best, best_d = q, qd
    return best


def _target_path(rng: np.random.Generator, cfg: SceneConfig, n: int, w: int, centre: np.ndarray,
                 half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Head-base track: calm stop-and-go segments, plus fast bursts for MB."""
    cap = 0.0095 * w * cfg.speed
    bursts: set[int] = set()
    if "MB" in cfg.challenges:
        for a, _ in _windows(rng, n, int(rng.integers(2, 4)), (0.05, 0.07)):
            bursts.add(a)
    times = [0.0]
    pts = [centre + rng.uniform(-0.6, 0.6, 2) * half]
    while times[-1] < n - 1:
        t = int(times[-1])
        if t in bursts:
            nxt = min(n - 1, t + int(rng.integers(4, 7)))
            speed = rng.uniform(0.042, 0.06) * w
        else:
            nxt = min(n - 1, t + int(rng.integers(12, 23)))
            # stop where a burst begins (segments before it are calm)
            nxt = min([nxt] + [b for b in bursts if t < b < nxt])
            speed = rng.uniform(0.45, 1.0) * cap
        pts.append(_fit(rng, pts[-1], speed * (nxt - t) / 1.5, centre, half))
        times.append(float(nxt))
    return _ease(np.asarray(times), np.asarray(pts), n), np.asarray(times)


def _plan(cfg: SceneConfig, rng: np.random.Generator) -> dict:
    n = cfg.n_frames
    w, h = cfg.internal_size
    ch = set(cfg.challenges)
    centre = np.array([w / 2.0, h / 2.0]) + rng.uniform(-0.04, 0.04, 2) * (w, h)
    half = np.array([0.31 * w, 0.28 * h])
    r0 = 0.03 * h
    pool = SUBSETS[cfg.subset]
    shaft_rgb = _SHAFT_RGB[cfg.subset]

    pos, _ = _target_path(rng, cfg, n, w, centre, half)
    theta0 = rng.uniform(0, 2 * np.pi)
    if "IPR" in ch:
        tt = _knot_times(rng, n, 14, 26)
        vals = rng.uniform(-1.1, 1.1, len(tt))
        vals[0] = 0.0
        k = int(rng.integers(1, len(tt)))
        vals[k] = np.sign(vals[k] or 1.0) * rng.uniform(0.9, 1.2)  # at least ~50 degrees
        theta = theta0 + _ease(tt, vals, n)
    else:
        theta = theta0 + _wander(rng, n, -0.09, 0.09, (15, 30), start=0.0)
    if "SV" in ch:
        lo = rng.uniform(0.7, 0.9)
        hi_ = lo * rng.uniform(2.2, 2.5)
        a, b = (lo, hi_) if rng.random() < 0.5 else (hi_, lo)
        t1, t2 = sorted(rng.uniform(0.1, 0.9, 2) * (n - 1))
        t2 = max(t2, t1 + 0.25 * (n - 1))
        times = np.array([0.0, t1, min(t2, n - 1.0), n - 1.0])
        scale = _ease(np.unique(times), [a, a, b, b][: len(np.unique(times))], n)
    else:
        s0 = rng.uniform(0.85, 1.25)
        scale = s0 * _wander(rng, n, 0.92, 1.08, (15, 30), start=1.0)
    if "OPR" in ch:
        tt = _knot_times(rng, n, 12, 24)
        pv = rng.uniform(0.35, 1.0, len(tt))
        pv[0] = 1.0
        pv[int(rng.integers(1, len(tt)))] = rng.uniform(0.35, 0.45)
        pitch = _ease(tt, pv, n)
        width = _wander(rng, n, 0.6, 1.0, (12, 24), start=1.0)
    else:
        pitch = _wander(rng, n, 0.94, 1.0, (15, 30), start=1.0)
        width = np.ones(n)
    if "DEF" in ch:
        tt = _knot_times(rng, n, 7, 16)
        jv = np.where(np.arange(len(tt)) % 2 == 0, rng.uniform(0.0, 0.12, len(tt)),
                      rng.uniform(0.75, 1.05, len(tt)))
        jaw = _ease(tt, jv, n)
    else:
        jaw = np.full(n, rng.uniform(0.0, 0.15) if cfg.tool in JAWED else 0.0)
    target = _Instrument(cfg.tool, "target", shaft_rgb, pos, theta, scale, pitch, width, jaw)
    below: list[_Instrument] = []
    above: list[_Instrument] = []
    head_len = HEAD_LENGTH * r0 * scale * pitch
    tip_mid = pos + np.stack([np.cos(theta), np.sin(theta)], 1) * (head_len / 2)[:, None]

    if "BC" in ch:  # a twin of the target, close by, moving with it
        # beside or a little behind the target, so the twin's shaft is never under it
        ang = theta + _wander(rng, n, 1.2, 2.4, (15, 30)) * rng.choice([-1.0, 1.0])
        k = _wander(rng, n, 1.1, 1.8, (12, 24))
        far = _pulse(n, _windows(rng, n, 1, (0.1, 0.2))) if rng.random() < 0.5 else 0.0
        k = k + 2.5 * far
        off = np.stack([np.cos(ang), np.sin(ang)], 1) * (k * head_len)[:, None]
        dpos = np.clip(pos + off, [0.08 * w, 0.08 * h], [0.92 * w, 0.92 * h])
        below.append(_Instrument(
            cfg.tool, "distractor", shaft_rgb, dpos,
            theta + _wander(rng, n, -0.35, 0.35, (15, 30)),
            scale * rng.uniform(0.88, 1.12), pitch * rng.uniform(0.9, 1.0), width.copy(),
            _wander(rng, n, 0.0, 0.6, (10, 20)) if cfg.tool in JAWED else np.zeros(n)))
    occluder = cfg.occluder or str(rng.choice(["instrument", "flap", "smoke"]))
    occ: dict = {}
    if "OCC" in ch:
        wins = _windows(rng, n, int(rng.integers(1, 3)) + n // 300, (0.16, 0.26))
        near = _pulse(n, wins, ramp=0.35)
        occ = {"kind": occluder, "windows": wins, "near": near}
        side = rng.uniform(0, 2 * np.pi)
        occ_dir = np.array([np.cos(side), np.sin(side)])
        if occluder == "instrument":
            tool = str(rng.choice([t for t in pool if t != cfg.tool]))
            th_o = theta + rng.choice([-1.0, 1.0]) * rng.uniform(0.7, 2.2)
            # inserted along its own axis across the target, then pulled back: the shaft
            # covers the target only while the head is past it
            reach = rng.uniform(1.4, 2.2)
            lam = ((1.0 - near) * -2.6 + near * reach) * head_len
            lateral = np.full(n, rng.uniform(-0.3, 0.3))  # in head lengths
            ax = np.stack([np.cos(th_o), np.sin(th_o)], 1)
            nrm = np.stack([-np.sin(th_o), np.cos(th_o)], 1)
            opos = tip_mid + ax * lam[:, None] + nrm * (lateral * head_len)[:, None]
            above.append(_Instrument(tool, "occluder", shaft_rgb, opos, th_o,
                                     scale * rng.uniform(0.9, 1.2), np.ones(n), np.ones(n),
                                     np.full(n, 0.3 if tool in JAWED else 0.0)))
        elif occluder == "flap":
            depth = rng.uniform(0.05, 0.45)
            dist = (1.0 - near) * 2.2 + near * depth
            occ["centre"] = tip_mid + occ_dir * (dist * head_len)[:, None]
            occ["radius"] = 0.75 * head_len * rng.uniform(0.9, 1.2)
            k = 18
            occ["shape"] = 1.0 + 0.22 * np.convolve(rng.normal(0, 1, k + 4), np.ones(3) / 3,
                                                    "valid")[:k]
            occ["tex_offset"] = rng.uniform(0.1, 0.6, 2) * (w, h)
        else:
            occ["centre"] = tip_mid + occ_dir * (rng.uniform(0.0, 0.4) * head_len)[:, None]
            occ["radius"] = 1.1 * head_len * rng.uniform(0.9, 1.3)
            occ["peak"] = rng.uniform(0.75, 0.95)
    extra = cfg.extra_instrument if cfg.extra_instrument is not None else rng.random() < 0.5
    if extra and len(below) + len(above) < 2:
        tool = str(rng.choice([t for t in pool if t != cfg.tool]))
        side = np.sign(centre - pos.mean(axis=0)) * half * 0.9 + centre
        epos = side + np.stack([_wander(rng, n, -0.15, 0.15, (20, 40)) * w,
                                _wander(rng, n, -0.15, 0.15, (20, 40)) * h], 1)
        # keep it at least three head lengths from the target (below it, so never an occluder)
        d = epos - tip_mid
        dist = np.hypot(d[:, 0], d[:, 1])[:, None]
        need = (3.0 * head_len)[:, None]
        epos = np.where(dist < need, tip_mid + d / np.maximum(dist, 1e-6) * need, epos)
        # it points roughly at the target, so its shaft runs away from the target and never
        # lies under the target's head (a shaft under the first frame's box ruins any template)
        d = tip_mid - epos
        aim = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        below.insert(0, _Instrument(tool, "other", shaft_rgb, epos,
                                    aim + rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.6),
                                    np.full(n, rng.uniform(0.8, 1.2)), np.ones(n), np.ones(n),
                                    _wander(rng, n, 0.0, 0.5, (10, 20)) if tool in JAWED
                                    else np.zeros(n)))
    if "IV" in ch:
        gain = _wander(rng, n, 0.5, 1.4, (8, 20), start=1.0)
        flick = np.zeros(n, bool)
        for _ in range(int(rng.integers(2, 5))):
            a = int(rng.integers(int(0.1 * n), n - 1))
            flick[a:a + int(rng.integers(1, 4))] = True
        gain = np.where(flick, gain * np.where(rng.random(n) < 0.5, 0.5, 1.45), gain)
        lamp = 0.32
    else:
        gain = _wander(rng, n, 0.96, 1.04, (15, 30), start=1.0)
        flick = np.zeros(n, bool)
        lamp = 0.1
    light = np.stack([_wander(rng, n, -lamp, lamp, (10, 25)),
                      _wander(rng, n, -lamp, lamp, (10, 25))], 1)
    cam = {
        "tx": _wander(rng, n, -0.1, 0.1, (20, 45)) * w,
        "ty": _wander(rng, n, -0.1, 0.1, (20, 45)) * h,
        "zoom": _wander(rng, n, 0.92, 1.12, (20, 45)),
        "rot": _wander(rng, n, -0.05, 0.05, (20, 45)),
    }
    return {"target": target, "below": below, "above": above, "occ": occ, "gain": gain,
            "flicker": flick, "light": light, "cam": cam, "r0": r0, "centre": centre,
            "field_stop": bool(rng.random() < 0.6), "fs_radius": rng.uniform(0.5, 0.58) * w,
            "fs_centre": centre + rng.uniform(-0.02, 0.02, 2) * (w, h)}


# --- rendering -----------------------------------------------------------------------------


def _smoke_tex(rng: np.random.Generator) -> np.ndarray:
    return 0.35 + 0.65 * _fbm(rng, 96, 96, (3, 6, 12), 0.6)


def _flap_polygon(centre: np.ndarray, radius: float, shape: np.ndarray, rot: float
                  ) -> np.ndarray:
    ang = np.linspace(0, 2 * np.pi, len(shape), endpoint=False) + rot
    return centre + np.stack([np.cos(ang), np.sin(ang)], 1) * (radius * shape)[:, None]


def render_sequence_detailed(config: SceneConfig, seed: int,
                             sink: Callable[[int, np.ndarray], None] | None = None
                             ) -> RenderedSequence:
    """Render a whole sequence (frames RGB uint8 at the output size).

    With ``sink``, each frame is handed to ``sink(index, frame)`` and not kept (long
    sequences at 1920x1080 would not fit in memory); ``frames`` is then empty.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x57745]))
    n = config.n_frames
    w, h = config.internal_size
    fx, fy = config.width / w, config.height / h
    cw, chh = int(w * 1.45), int(h * 1.45)
    canvas, aux = _tissue(rng, chh, cw)
    plan = _plan(config, rng)
    smoke = _smoke_tex(rng)
    noise = rng.normal(0.0, 2.2, (h + 16, w + 16, 3)).round().astype(np.int16)
    noise_off = rng.integers(0, 16, (n, 2))

    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    xn = (xs - w / 2) / (w / 2)
    yn = (ys - h / 2) / (w / 2)
    w2, h2 = max(16, w // 2), max(12, h // 2)
    ys2, xs2 = np.mgrid[0:h2, 0:w2].astype(np.float32)
    xn2 = (xs2 * (w / w2) - w / 2) / (w / 2)
    yn2 = (ys2 * (h / h2) - h / 2) / (w / 2)
    xg = (np.arange(w, dtype=np.float32) - w / 2) / (w / 2)
    yg = (np.arange(h, dtype=np.float32) - h / 2) / (w / 2)
    if plan["field_stop"]:
        c = plan["fs_centre"]
        rr = np.sqrt((xs - c[0]) ** 2 + (ys - c[1]) ** 2)
        soft = 0.025 * w
        stop = np.clip((plan["fs_radius"] - rr) / soft, 0.0, 1.0)
        stop = stop * (1.0 - 0.35 * (rr / plan["fs_radius"]) ** 2)
    else:
        stop = 1.0 - 0.55 * (xn * xn + yn * yn) / float(1.0 + (h / w) ** 2)
    stop8 = cv2.merge([np.clip(stop * 255 + 0.5, 0, 255).astype(np.uint8)] * 3)

    target: _Instrument = plan["target"]
    insts_below: list[_Instrument] = plan["below"]
    insts_above: list[_Instrument] = plan["above"]
    occ = plan["occ"]
    vel = np.gradient(target.pos, axis=0)
    frames: list[np.ndarray] = []
    masks: list[tuple[tuple[int, int], np.ndarray]] = []
    cover_frac = np.zeros(n)
    boxes = np.zeros((n, 4))
    cam = plan["cam"]
    for i in range(n):
        g = float(plan["gain"][i])
        # camera: view pixel -> canvas pixel (drift, zoom, roll)
        z, a = float(cam["zoom"][i]), float(cam["rot"][i])
        c, s = np.cos(a) / z, np.sin(a) / z
        cx, cy = cw / 2 + cam["tx"][i], chh / 2 + cam["ty"][i]
        m = np.array([[c, -s, cx - c * w / 2 + s * h / 2], [s, c, cy - s * w / 2 - c * h / 2]])
        tissue = cv2.warpAffine(canvas, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_REFLECT)
        # wet speculars, where the surface normal points back at the scope's light; at half
        # the internal resolution (they are smooth blobs), then upsampled
        m2 = m * np.array([[w / w2, h / h2, 1.0]])
        nrm = cv2.warpAffine(aux, m2, (w2, h2), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                             borderMode=cv2.BORDER_REFLECT)
        lx, ly = (float(v) for v in plan["light"][i])  # python floats keep arrays float32
        dx = (nrm[..., 0].astype(np.float32) - 128) / 127 - np.float32(0.9) * (xn2 - lx)
        dy = (nrm[..., 1].astype(np.float32) - 128) / 127 - np.float32(0.9) * (yn2 - ly)
        e = np.clip(1.0 - (dx * dx + dy * dy) / np.float32(0.009), 0.0, 1.0)
        e = e * e
        spec = cv2.resize(e * e * (nrm[..., 2].astype(np.float32) / 255), (w, h),
                          interpolation=cv2.INTER_LINEAR)
        fall = np.maximum(1.0 - 0.3 * ((xg - lx) ** 2)[None, :] - 0.3 * ((yg - ly) ** 2)[:, None],
                          0.3) * np.float32(g)
        img = cv2.multiply(tissue, cv2.merge([fall] * 3), dtype=cv2.CV_32F)
        img = cv2.scaleAdd(cv2.merge([spec] * 3), 215.0 * min(g, 1.2), img)
        frame = cv2.convertScaleAbs(img)  # rounds and saturates to uint8
        ref_tissue = frame
        # instruments below the target, the target, then whatever covers it
        for inst in insts_below:
            v = np.gradient(inst.pos, axis=0)[i] * _EXPOSURE
            layer, _ = _draw_instrument(inst, i, plan["r0"], g, (w, h),
                                        v if np.hypot(*v) >= 3.0 else None, False)
            if layer is not None:
                layer.composite(frame)
        tv = vel[i] * _EXPOSURE
        layer, hm = _draw_instrument(target, i, plan["r0"], g, (w, h),
                                     tv if np.hypot(*tv) >= 3.0 else None, True)
        if layer is not None:
            layer.composite(frame)
        if hm is None or not hm[2].any():
            raise RuntimeError(f"seed {seed}: target head left the frame at frame {i + 1}")
        hx, hy, hmask = hm
        cover = np.zeros(hmask.shape, np.uint8)
        hh, hw = hmask.shape

        def add_cover(alpha: np.ndarray, ax0: int, ay0: int, cover: np.ndarray = cover,
                      hx: int = hx, hy: int = hy, hh: int = hh, hw: int = hw) -> None:
            ix0, iy0 = max(hx, ax0), max(hy, ay0)
            ix1, iy1 = min(hx + hw, ax0 + alpha.shape[1]), min(hy + hh, ay0 + alpha.shape[0])
            if ix1 > ix0 and iy1 > iy0:
                sub = cover[iy0 - hy:iy1 - hy, ix0 - hx:ix1 - hx]
                np.maximum(sub, alpha[iy0 - ay0:iy1 - ay0, ix0 - ax0:ix1 - ax0], out=sub)

        for inst in insts_above:
            v = np.gradient(inst.pos, axis=0)[i] * _EXPOSURE
            layer, _ = _draw_instrument(inst, i, plan["r0"], g, (w, h),
                                        v if np.hypot(*v) >= 3.0 else None, False)
            if layer is not None:
                layer.composite(frame)
                add_cover(layer.alpha, layer.x0, layer.y0)
        if occ.get("kind") == "flap" and occ["near"][i] > 0.02:
            poly = _flap_polygon(occ["centre"][i], float(occ["radius"][i]), occ["shape"],
                                 0.3 * i / n)
            x0, y0 = np.maximum(np.floor(poly.min(0)).astype(int) - 2, 0)
            x1, y1 = np.minimum(np.ceil(poly.max(0)).astype(int) + 3, (w, h))
            if x1 > x0 and y1 > y0:
                fl = _Layer(x0, y0, x1, y1)
                _fill(fl.alpha, [poly], np.array([x0, y0], float), 255)
                # the flap is tissue from elsewhere in the view, darker towards its rim
                ox, oy = occ["tex_offset"].astype(int)
                src = np.take(np.take(ref_tissue, (np.arange(y0, y1) + oy) % h, axis=0),
                              (np.arange(x0, x1) + ox) % w, axis=1).astype(np.float32)
                rim = cv2.GaussianBlur(fl.alpha, (0, 0), max(1.0, 0.12 * float(
                    occ["radius"][i]))).astype(np.float32) / 255
                a = fl.alpha.astype(np.float32)[..., None] / 255
                fl.rgb = np.clip(src * (0.55 + 0.5 * rim[..., None]) * a + 0.5, 0, 255
                                 ).astype(np.uint8)
                fl.composite(frame)
                add_cover(fl.alpha, x0, y0)
        if occ.get("kind") == "smoke" and occ["near"][i] > 0.02:
            rad = float(occ["radius"][i])
            cxy = occ["centre"][i]
            x0, y0 = np.maximum(np.floor(cxy - rad).astype(int), 0)
            x1, y1 = np.minimum(np.ceil(cxy + rad).astype(int) + 1, (w, h))
            if x1 > x0 and y1 > y0:
                sy, sx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
                d2 = ((sx - cxy[0]) ** 2 + (sy - cxy[1]) ** 2) / np.float32(rad * rad)
                fall = np.clip(1.0 - d2, 0.0, 1.0)
                tex = cv2.resize(smoke, (x1 - x0, y1 - y0), interpolation=cv2.INTER_LINEAR)
                alpha = np.clip(fall * 1.6, 0, 1) * tex * np.float32(
                    occ["peak"] * occ["near"][i])
                sl = _Layer(x0, y0, x1, y1)
                sl.alpha = np.clip(alpha * 255 + 0.5, 0, 255).astype(np.uint8)
                sl.rgb = np.clip(alpha[..., None] * (np.array([208.0, 206.0, 210.0]) * min(
                    g, 1.15)) + 0.5, 0, 255).astype(np.uint8)
                sl.composite(frame)
                add_cover(sl.alpha, x0, y0)
        cover_frac[i] = float((cover[hmask] > 127).mean())
        # optics and sensor: field stop / vignette, then noise
        oy, ox = noise_off[i]
        frame = cv2.add(cv2.multiply(frame, stop8, scale=1.0 / 255.0),
                        noise[oy:oy + h, ox:ox + w], dtype=cv2.CV_8U)
        if (w, h) != (config.width, config.height):
            frame = cv2.resize(frame, (config.width, config.height),
                               interpolation=cv2.INTER_LINEAR)
        if sink is not None:
            sink(i, frame)
        else:
            frames.append(frame)
        masks.append(((hx, hy), hmask))
        rows = np.flatnonzero(hmask.any(axis=1))
        cols = np.flatnonzero(hmask.any(axis=0))
        bx0, bx1 = hx + cols[0], hx + cols[-1] + 1
        by0, by1 = hy + rows[0], hy + rows[-1] + 1
        boxes[i] = [bx0 * fx + 1.0, by0 * fy + 1.0, (bx1 - bx0) * fx, (by1 - by0) * fy]
    attrs = _labels(config, plan, boxes, cover_frac, vel, fx)
    return RenderedSequence(frames=frames, ground_truth=boxes, frame_attributes=attrs,
                            head_masks=masks, coverage=cover_frac, scale=target.scale.copy(),
                            meta={"tool": config.tool, "subset": config.subset,
                                  "occluder": occ.get("kind"),
                                  "instruments": 1 + len(insts_below) + len(insts_above),
                                  "field_stop": plan["field_stop"]})


def _labels(cfg: SceneConfig, plan: dict, boxes: np.ndarray, cover: np.ndarray, vel: np.ndarray,
            fx: float) -> dict[str, np.ndarray]:
    t: _Instrument = plan["target"]
    gain = plan["gain"]
    aspect = t.pitch / t.width
    ctr = boxes[:, :2] + boxes[:, 2:] / 2
    diag = np.hypot(boxes[:, 2], boxes[:, 3])
    bc = np.zeros(len(boxes), bool)
    for inst in plan["below"]:
        if inst.role == "distractor":
            hl = HEAD_LENGTH * plan["r0"] * inst.scale * inst.pitch / 2
            dc = (inst.pos + np.stack([np.cos(inst.theta), np.sin(inst.theta)], 1) * hl[:, None])
            dc = dc * fx + 1.0
            bc |= np.hypot(*(dc - ctr).T) < BC_DISTANCE * diag
    blur = np.hypot(vel[:, 0], vel[:, 1]) * _EXPOSURE * fx
    ratio = t.scale / t.scale[0]
    labels = {
        "IV": (np.abs(gain / gain[0] - 1.0) > IV_GAIN_CHANGE) | plan["flicker"],
        "BC": bc,
        "DEF": np.abs(t.jaw - t.jaw[0]) > DEF_ANGLE,
        "OCC": cover >= OCC_COVER,
        "IPR": np.abs(t.theta - t.theta[0]) > IPR_ANGLE,
        "SV": np.maximum(ratio, 1.0 / ratio) > SV_RATIO,
        "OPR": np.maximum(aspect / aspect[0], aspect[0] / aspect) > OPR_ASPECT,
        "MB": blur >= MB_LENGTH * cfg.width,
    }
    return {k: np.asarray(v, bool) for k, v in labels.items()}


def render_sequence(config: SceneConfig, seed: int
                    ) -> tuple[list[np.ndarray], np.ndarray, dict[str, np.ndarray]]:
    """(frames RGB uint8, N x 4 1-based OTB boxes, {code: N bool}) for one seeded scene."""
    r = render_sequence_detailed(config, seed)
    return r.frames, r.ground_truth, r.frame_attributes


def encode_jpeg(frame_rgb: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    """Baseline JPEG bytes with fixed settings (no optimisation passes, no progressive)."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(frame_rgb, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_JPEG_QUALITY, int(quality),
                            cv2.IMWRITE_JPEG_OPTIMIZE, 0, cv2.IMWRITE_JPEG_PROGRESSIVE, 0])
    if not ok:
        raise RuntimeError("OpenCV could not encode a JPEG frame")
    return buf.tobytes()
