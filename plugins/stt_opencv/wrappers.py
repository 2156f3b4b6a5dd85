"""Wrappers around the trackers of opencv-contrib: one Tracker subclass per algorithm.

Each algorithm is taken from OpenCV's main API (``cv2.TrackerKCF`` ...) where the installed
build has it, else from ``cv2.legacy``; which one is decided once, at import. Parameters go to
the main API through its ``*_Params`` object and to legacy trackers through ``read()`` of an
in-memory YAML FileStorage (the only way the legacy Python bindings accept them).

Giving up: several OpenCV trackers report "lost" and then return (0, 0, 0, 0) without moving or
adapting. We always return the last good box (confidence 0.0) so that a lost frame does not
count as a jump to the origin, and where OpenCV has a threshold for giving up we expose it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, ClassVar, Literal

import cv2
import numpy as np

from stt_bench.contract import Tracker, initial_box

__all__ = ["AVAILABLE", "BACKEND", "ModelFileTracker", "OpenCVTracker", "TRACKER_CLASSES"]


def _find(name: str) -> tuple[str, Callable[[], Any] | None, type | None]:
    """("main" | "legacy" | "", factory, main-API params class) for cv2's tracker ``name``."""
    main = getattr(cv2, f"Tracker{name}", None)
    if main is not None and hasattr(main, "create"):
        return "main", main.create, getattr(cv2, f"Tracker{name}_Params", None)
    legacy = getattr(getattr(cv2, "legacy", None), f"Tracker{name}_create", None)
    if legacy is not None:
        return "legacy", legacy, None
    return "", None, None


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple | list):
        return "[ " + ", ".join(_yaml_value(v) for v in value) + " ]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


class OpenCVTracker(Tracker):
    """Common code: RGB->BGR once per frame, float boxes, last box + zero confidence when lost.

    Subclasses set ``cv_name`` (the OpenCV class name without ``Tracker``) and ``cv_fields``:
    our parameter name -> OpenCV's name (``None``: not passed to OpenCV, used by the wrapper).
    """

    cv_name: ClassVar[str] = ""
    cv_fields: ClassVar[dict[str, str | None]] = {}
    #: Trackers whose OpenCV implementation may draw random numbers: OpenCV's RNG is seeded
    #: from ``seed`` before they start.
    uses_rng: ClassVar[bool] = False
    #: False where reruns differ even so (OpenCV's MIL and TLD samplers do not take their
    #: randomness from cv2.setRNGSeed; nothing in the Python API reaches it).
    deterministic: ClassVar[bool] = True
    backend: ClassVar[str] = ""

    def __init__(self, params: Any | None = None, seed: int = 0) -> None:
        super().__init__(params, seed)
        self._cv: Any = None
        self._box = np.zeros(4, dtype=np.float64)
        self.lost_frames = 0

    # --- parameters ---------------------------------------------------------------------

    def _cv_values(self) -> dict[str, Any]:
        """OpenCV name -> value for every parameter that OpenCV itself takes."""
        out = {}
        for f in fields(self.params):
            cv_key = self.cv_fields.get(f.name, f.name)
            if cv_key is not None:
                out[cv_key] = getattr(self.params, f.name)
        return out

    def _create(self) -> Any:
        backend, factory, params_cls = _find(self.cv_name)
        if factory is None:
            raise RuntimeError(f"OpenCV {cv2.__version__} has no Tracker{self.cv_name} "
                               "(install opencv-contrib-python-headless)")
        values = self._cv_values()
        if backend == "main" and params_cls is not None:
            p = params_cls()
            for key, value in values.items():
                # The main API names Python keywords with a trailing underscore (lambda_).
                attr = key if hasattr(p, key) else f"{key}_"
                setattr(p, attr, value)
            return factory(p)
        tracker = factory()
        if values:
            text = "%YAML:1.0\n" + "".join(f"{k}: {_yaml_value(v)}\n" for k, v in values.items())
            storage = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
            tracker.read(storage.root())
        return tracker

    # --- tracking -----------------------------------------------------------------------

    def _cv_box(self, box: np.ndarray) -> tuple:
        if self.backend == "main":  # the main API takes an integer cv::Rect
            x, y, w, h = (int(round(v)) for v in box)
            return (x, y, max(w, 1), max(h, 1))
        return tuple(float(v) for v in box)

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        box = initial_box(box, self.name)
        if self.uses_rng:
            cv2.setRNGSeed(self.seed)
        self._cv = self._create()
        self._box = box.copy()
        self.lost_frames = 0
        bgr = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)
        ok = self._cv.init(bgr, self._cv_box(box))
        if ok is False:  # the main API returns None, legacy a bool
            raise RuntimeError(f"{self.name}: OpenCV refused to start on box {box.tolist()}")

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        if self._cv is None:
            raise RuntimeError(f"{self.name}: update() called before init()")
        bgr = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)
        ok, box = self._cv.update(bgr)
        box = np.asarray(box, dtype=np.float64)
        if not ok or box[2] <= 0 or box[3] <= 0:
            self.lost_frames += 1
            return self._box.copy(), 0.0
        self._box = box
        return box.copy(), 1.0


# --- the trackers --------------------------------------------------------------------------


@dataclass(frozen=True)
class KCFParams:
    """OpenCV KCF (Henriques et al., TPAMI 2015) with gray + Color Names features."""

    #: OpenCV declares the target lost when the response peak is below this and then stops
    #: moving and adapting for good. None (default) = never give up, as the published KCF.
    detect_thresh: float | None = None
    sigma: float = 0.2  # Gaussian kernel bandwidth
    lambda_: float = 1e-4  # ridge regularisation
    interp_factor: float = 0.075  # model learning rate
    output_sigma_factor: float = 1.0 / 16.0  # label sigma relative to the target size
    resize: bool = True  # shrink large patches to max_patch_size pixels
    max_patch_size: int = 80 * 80
    features: Literal["gray", "cn", "gray+cn"] = "gray+cn"  # cn = Color Names
    compress_feature: bool = True  # PCA-compress the colour features
    compressed_size: int = 2
    pca_learning_rate: float = 0.15

    def __post_init__(self) -> None:
        if self.features not in ("gray", "cn", "gray+cn"):
            raise ValueError(f"features must be 'gray', 'cn' or 'gray+cn', got {self.features!r}")


class KCFTracker(OpenCVTracker):
    """KCF (OpenCV), kept tracking when its response is weak (detect_thresh off by default)."""

    name = "kcf"
    Params = KCFParams
    cv_name = "KCF"
    cv_fields: ClassVar[dict[str, str | None]] = {"detect_thresh": None, "lambda_": "lambda",
                                                   "features": None}

    def _cv_values(self) -> dict[str, Any]:
        out = super()._cv_values()
        # -1e30: no response peak is ever that low, so OpenCV never declares the target lost.
        p = self.params
        out["detect_thresh"] = -1e30 if p.detect_thresh is None else float(p.detect_thresh)
        gray, cn = 1, 2  # cv::TrackerKCF::MODE
        # OpenCV splits features into PCA-compressed (desc_pca) and plain (desc_npca) sets.
        wanted = {"gray": gray, "cn": cn, "gray+cn": gray | cn}[p.features]
        compressed = cn & wanted if p.compress_feature else 0
        out["desc_pca"] = compressed
        out["desc_npca"] = wanted & ~compressed
        if compressed == 0:
            out["compress_feature"] = False
        return out


@dataclass(frozen=True)
class CSRTParams:
    """OpenCV CSRT = CSR-DCF (Lukezic et al., CVPR 2017 / IJCV 2018)."""

    #: OpenCV reports the target lost (no move, no model update) on frames whose
    #: peak-to-sidelobe ratio is below this; it retries from the old box on the next frame.
    #: CSR-DCF as published has no such gate: 0 (default) disables it; OpenCV's is 0.035.
    psr_threshold: float = 0.0
    padding: float = 3.0  # search area relative to the target size
    template_size: float = 200.0  # template is resized to about this many pixels per side
    filter_lr: float = 0.02  # filter learning rate
    weights_lr: float = 0.02  # channel-reliability learning rate
    admm_iterations: int = 4
    use_hog: bool = True
    use_color_names: bool = True
    use_gray: bool = True
    use_rgb: bool = False
    use_segmentation: bool = True  # spatial reliability map from colour histograms
    use_channel_weights: bool = True
    histogram_bins: int = 16
    histogram_lr: float = 0.04
    number_of_scales: int = 33  # DSST-style scale filter
    scale_step: float = 1.02
    scale_lr: float = 0.025
    scale_sigma_factor: float = 0.25
    scale_model_max_area: float = 512.0


class CSRTTracker(OpenCVTracker):
    """CSRT (OpenCV's CSR-DCF): discriminative correlation filter with spatial reliability."""

    name = "csrt"
    Params = CSRTParams
    cv_name = "CSRT"


@dataclass(frozen=True)
class MILParams:
    """OpenCV MIL (Babenko et al., CVPR 2009). It never reports the target lost."""

    sampler_init_in_radius: float = 3.0  # positives on the first frame within this radius
    sampler_init_max_neg_num: int = 65
    sampler_search_win_size: float = 25.0  # search radius per frame, in pixels
    sampler_track_in_radius: float = 4.0
    sampler_track_max_pos_num: int = 100000
    sampler_track_max_neg_num: int = 65
    feature_set_num_features: int = 250  # Haar-like features in the pool


class MILTracker(OpenCVTracker):
    """MIL (OpenCV): online multiple-instance boosting on Haar-like features; not reproducible."""

    name = "mil"
    Params = MILParams
    cv_name = "MIL"
    uses_rng = True
    deterministic = False
    cv_fields: ClassVar[dict[str, str | None]] = {
        "sampler_init_in_radius": "samplerInitInRadius",
        "sampler_init_max_neg_num": "samplerInitMaxNegNum",
        "sampler_search_win_size": "samplerSearchWinSize",
        "sampler_track_in_radius": "samplerTrackInRadius",
        "sampler_track_max_pos_num": "samplerTrackMaxPosNum",
        "sampler_track_max_neg_num": "samplerTrackMaxNegNum",
        "feature_set_num_features": "featureSetNumFeatures",
    }


@dataclass(frozen=True)
class NoCVParams:
    """OpenCV exposes no parameters for this tracker."""


class MOSSETracker(OpenCVTracker):
    """MOSSE (OpenCV legacy; Bolme et al., CVPR 2010). Its PSR gate (5.7) is hard-coded."""

    name = "mosse"
    Params = NoCVParams
    cv_name = "MOSSE"


@dataclass(frozen=True)
class MedianFlowParams:
    """OpenCV MedianFlow (Kalal et al., ICPR 2010): forward-backward Lucas-Kanade."""

    points_in_grid: int = 10  # grid of points tracked inside the box (n x n)
    win_size: int = 3  # Lucas-Kanade window, pixels
    max_level: int = 5  # pyramid levels
    term_max_count: int = 20
    term_epsilon: float = 0.3
    win_size_ncc: int = 30  # patch for the normalised cross-correlation check
    #: Frames whose displacements disagree more than this (pixels) are declared lost.
    max_median_displacement_difference: float = 10.0


class MedianFlowTracker(OpenCVTracker):
    """MedianFlow (OpenCV legacy): median of forward-backward-checked point flows."""

    name = "medianflow"
    Params = MedianFlowParams
    cv_name = "MedianFlow"
    cv_fields: ClassVar[dict[str, str | None]] = {
        "points_in_grid": "pointsInGrid", "win_size": None, "max_level": "maxLevel",
        "term_max_count": "termCriteria_maxCount", "term_epsilon": "termCriteria_epsilon",
        "win_size_ncc": None,
        "max_median_displacement_difference": "maxMedianLengthOfDisplacementDifference",
    }

    def _cv_values(self) -> dict[str, Any]:
        out = super()._cv_values()
        out["winSize"] = (self.params.win_size, self.params.win_size)
        out["winSizeNCC"] = (self.params.win_size_ncc, self.params.win_size_ncc)
        return out


class TLDTracker(OpenCVTracker):
    """TLD (OpenCV legacy): tracking-learning-detection (Kalal et al.); not reproducible."""

    name = "tld"
    Params = NoCVParams
    cv_name = "TLD"
    uses_rng = True
    deterministic = False


@dataclass(frozen=True)
class BoostingParams:
    """OpenCV online Boosting (Grabner et al., BMVC 2006)."""

    num_classifiers: int = 100  # weak classifiers in the strong one
    sampler_overlap: float = 0.99
    sampler_search_factor: float = 1.8  # search region relative to the box
    iteration_init: int = 50  # training iterations on the first frame


class BoostingTracker(OpenCVTracker):
    """Boosting (OpenCV legacy): online AdaBoost on Haar-like features."""

    name = "boosting"
    Params = BoostingParams
    cv_name = "Boosting"
    uses_rng = True
    cv_fields: ClassVar[dict[str, str | None]] = {
        "num_classifiers": "numClassifiers", "sampler_overlap": "overlap",
        "sampler_search_factor": "samplerSearchFactor", "iteration_init": "iterationInit",
    }

    def _cv_values(self) -> dict[str, Any]:
        out = super()._cv_values()
        out["searchFactor"] = self.params.sampler_search_factor
        return out


# --- deep trackers that take model files ----------------------------------------------------


class ModelFileTracker(OpenCVTracker):
    """An OpenCV DNN tracker whose networks are files the user supplies as parameters.

    ``model_files`` maps each such parameter to what it must hold. Without them the tracker
    is unavailable (``check`` says which files it needs) and is never started.
    """

    model_files: ClassVar[dict[str, str]] = {}

    @classmethod
    def check(cls, params: Any) -> str:
        """"" when every model file is given and exists, else one line saying what is needed."""
        missing = [f"{cls.name}.{key}=PATH ({what})" for key, what in cls.model_files.items()
                   if not getattr(params, key)]
        if missing:
            return "needs --set " + " --set ".join(missing)
        absent = [f"{cls.name}.{key}={getattr(params, key)}" for key in cls.model_files
                  if not Path(getattr(params, key)).is_file()]
        if absent:
            return "model file not found: " + ", ".join(absent)
        return ""

    def _create(self) -> Any:
        reason = self.check(self.params)
        if reason:
            raise RuntimeError(f"{self.name}: {reason}")
        # OpenCV's DNN warns on every create that its new engine ignores the (default CPU)
        # target: noise on each sequence, so its log is turned down while the nets load.
        log = getattr(getattr(cv2, "utils", None), "logging", None)
        if log is None:
            return super()._create()
        level = log.getLogLevel()
        log.setLogLevel(log.LOG_LEVEL_ERROR)
        try:
            return super()._create()
        finally:
            log.setLogLevel(level)

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        box, confidence = super().update(image)
        if confidence > 0.0:  # OpenCV's own score of the frame, in [0, 1]
            confidence = float(np.clip(self._cv.getTrackingScore(), 0.0, 1.0))
        return box, confidence


@dataclass(frozen=True)
class NanoParams:
    """OpenCV TrackerNano: NanoTrack (a light Siamese tracker, MobileNetV3 backbone)."""

    backbone: str | None = None  # NanoTrack's backbone ONNX (e.g. nanotrack_backbone_sim.onnx)
    neckhead: str | None = None  # NanoTrack's neck + head ONNX (e.g. nanotrack_head_sim.onnx)


class NanoTracker(ModelFileTracker):
    """NanoTrack (OpenCV TrackerNano): light Siamese tracker; needs its two ONNX files."""

    name = "nano"
    Params = NanoParams
    cv_name = "Nano"
    model_files: ClassVar[dict[str, str]] = {
        "backbone": "NanoTrack's backbone ONNX, e.g. nanotrack_backbone_sim.onnx",
        "neckhead": "NanoTrack's neck/head ONNX, e.g. nanotrack_head_sim.onnx",
    }


@dataclass(frozen=True)
class VitParams:
    """OpenCV TrackerVit: a one-stream vision-transformer tracker (OpenCV's vitTracker.onnx)."""

    net: str | None = None  # the model ONNX (OpenCV's vitTracker.onnx)
    #: OpenCV keeps the last box (we report confidence 0) on frames scoring below this.
    tracking_score_threshold: float = 0.2

    def __post_init__(self) -> None:
        if not 0.0 <= self.tracking_score_threshold <= 1.0:
            raise ValueError("tracking_score_threshold must be in [0, 1], got "
                             f"{self.tracking_score_threshold}")


class VitTracker(ModelFileTracker):
    """ViT tracker (OpenCV TrackerVit): transformer tracker; needs its ONNX file."""

    name = "vit"
    Params = VitParams
    cv_name = "Vit"
    model_files: ClassVar[dict[str, str]] = {"net": "OpenCV's vitTracker.onnx"}


_ALL: tuple[type[OpenCVTracker], ...] = (
    KCFTracker, CSRTTracker, MOSSETracker, MILTracker, MedianFlowTracker, TLDTracker,
    BoostingTracker, NanoTracker, VitTracker,
)

#: Tracker name -> "main" or "legacy", for what this OpenCV build offers.
BACKEND: dict[str, str] = {}
for _cls in _ALL:
    _backend = _find(_cls.cv_name)[0]
    if _backend:
        _cls.backend = _backend
        BACKEND[_cls.name] = _backend

TRACKER_CLASSES: dict[str, type[OpenCVTracker]] = {c.name: c for c in _ALL if c.name in BACKEND}
AVAILABLE: tuple[str, ...] = tuple(TRACKER_CLASSES)
