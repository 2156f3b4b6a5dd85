"""ECO-HC: Efficient Convolution Operators with hand-crafted features (Danelljan, Bhat, Khan,
Felsberg, CVPR 2017), our numpy implementation, with the settings of the authors'
``runfiles/testing_ECO_HC.m`` as defaults.

Per frame:

1. **Detection.** A square image sample (4 x the target's area, resized to 150^2 .. 200^2
   pixels, the size chosen so that every feature block has an odd number of cells) is cut at the
   rounded position, FHOG (31 channels, 6-pixel cells) and a colour block (4-pixel cells) are
   computed, each normalised to unit mean square, compressed by the learned projection matrix
   (31 -> 10, colour -> 3), windowed (Hann), transformed (DFT) and interpolated to the
   continuous domain by multiplying with the Fourier coefficients of the cubic kernel
   (``fourier``). The score's Fourier series is the sum over blocks of filter x sample; its
   maximum is found on the grid and refined by 5 Newton steps on the series.
2. **Scale.** ECO-HC's fDSST scale filter (``scale_filter``): 17 scales, interpolated to 33, and
   a parabola through the peak.
3. **Model update.** The detection sample, shifted in the Fourier domain so that the target
   sits at its centre, enters the Gaussian-mixture sample space (``sample_space``; 30
   components, learning rate 0.009). The filter is re-optimised (5 CG iterations,
   ``optimize.train_filter``) on every frame before the 10th and then only every 6th frame
   (train_gap 5), which is ECO's sparse update. The scale filter is updated every frame.

On the first frame the projection matrix is initialised by PCA of the sample's channels and
then optimised with the filter jointly: 10 Gauss-Newton iterations of 15 CG steps each
(``optimize.train_joint``); it stays fixed afterwards.

Deviations from the authors' ECO-HC (see docs/trackers.md, section ``eco-hc``):

* colour: the Colour Names table (CNnorm) is not available, the default colour block is CIE
  Lab (3 channels); the original or any other 32768-row table can be given as ``cn_table``.
  Grey sequences use an intensity channel where the authors use a 6-channel intensity table;
* FHOG is ours (``stt_dsst.features.fhog``: hard spatial binning into cells, where Piotr
  Dollar's toolbox interpolates bilinearly between cells);
* image samples come from our anti-aliased sub-pixel Sampler (a pyramid level, then bilinear)
  instead of pixel-skipping downsampling plus mexResize (the scale patches likewise, not
  integer crops); the sample's corner, not its centre, is rounded to whole pixels;
* the regularisation kernel's DFT is computed with the phase origin at the window's centre
  (exactly real) instead of the real part of the DFT at an index offset by half a pixel
  (differences below 1e-3 relative, see ``fourier.reg_kernel``);
* Gram and distance matrices of the sample space in float64 (theirs float32); the sample
  space always holds 30 components (theirs is capped by the sequence length, unknown here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from stt_dsst.dsst import as_unit, frame_sampler
from stt_dsst.fdsst import top_eigenvectors
from stt_dsst.features import RegionSampler, fhog, hann

from stt_bench.contract import Tracker, initial_box
from stt_eco import fourier
from stt_eco.features import colour_block, is_grey, load_cn_table, normalise
from stt_eco.optimize import (
    CGState,
    Geometry,
    filter_precond,
    project,
    train_filter,
    train_joint,
)
from stt_eco.sample_space import SampleSpace
from stt_eco.scale_filter import ScaleFilter

__all__ = ["ECOParams", "ECOTracker"]


@dataclass(frozen=True)
class ECOParams:
    """ECO-HC settings; defaults are the authors' testing_ECO_HC.m (OTB settings)."""

    # features
    hog_cell_size: int = 6
    hog_compressed_dim: int = 10
    #: colour block: CIE Lab (default; the authors use Colour Names, see cn_table), RGB, grey
    #: intensity, or none (FHOG only)
    colour_feature: Literal["lab", "rgb", "gray", "none"] = "lab"
    colour_cell_size: int = 4
    colour_compressed_dim: int = 3
    #: a 32768 x K colour lookup table (.npy, or whitespace text), row r//8 + 32 (g//8) +
    #: 1024 (b//8), e.g. the authors' CNnorm; replaces colour_feature on colour sequences
    cn_table: str | None = None
    # image sample
    search_area_shape: Literal["square", "proportional"] = "square"
    search_area_scale: float = 4.0
    min_image_sample_size: float = 150.0**2
    max_image_sample_size: float = 200.0**2
    # detection
    refinement_iterations: int = 1
    newton_iterations: int = 5
    clamp_position: bool = False
    # learning
    output_sigma_factor: float = 1.0 / 16.0
    learning_rate: float = 0.009
    n_samples: int = 30
    train_gap: int = 5
    skip_after_frame: int = 10
    # factorized convolution
    projection_reg: float = 1e-7
    # conjugate gradient
    cg_iter: int = 5
    init_cg_iter: int = 150
    init_gn_iter: int = 10
    cg_use_fr: bool = False
    cg_forgetting_rate: float = 50.0
    precond_data_param: float = 0.75
    precond_reg_param: float = 0.25
    precond_proj_param: float = 40.0
    # spatial regularisation
    reg_window_min: float = 1e-4
    reg_window_edge: float = 10e-3
    reg_window_power: float = 2.0
    reg_sparsity_threshold: float = 0.05
    # interpolation
    interpolation_bicubic_a: float = -0.75
    interpolation_centering: bool = True
    interpolation_windowing: bool = False
    # scale filter
    scale_sigma_factor: float = 1.0 / 16.0
    scale_learning_rate: float = 0.025
    number_of_scales_filter: int = 17
    number_of_interp_scales: int = 33
    scale_model_factor: float = 1.0
    scale_step_filter: float = 1.02
    scale_model_max_area: float = 32.0 * 16.0
    scale_lambda: float = 1e-2
    do_poly_interp: bool = True

    def __post_init__(self) -> None:
        problems = []

        def need(ok: bool, text: str) -> None:
            if not ok:
                problems.append(text)

        for name in ("hog_cell_size", "colour_cell_size"):
            need(1 <= getattr(self, name) <= 32, f"{name} must be in 1..32")
        need(1 <= self.hog_compressed_dim <= 31, "hog_compressed_dim must be in 1..31")
        need(self.colour_compressed_dim >= 1, "colour_compressed_dim must be >= 1")
        need(self.colour_feature in ("lab", "rgb", "gray", "none"),
             "colour_feature must be one of lab, rgb, gray, none")
        if self.cn_table is not None:
            if not isinstance(self.cn_table, str) or not self.cn_table:
                problems.append("cn_table must be a file path or None")
            else:
                try:
                    load_cn_table(self.cn_table)  # the message names the file
                except ValueError as exc:
                    problems.append(str(exc))
        need(self.search_area_shape in ("square", "proportional"),
             "search_area_shape must be square or proportional")
        need(self.search_area_scale > 1.0, "search_area_scale must be > 1")
        need(16.0 <= self.min_image_sample_size <= self.max_image_sample_size,
             "need 16 <= min_image_sample_size <= max_image_sample_size")
        need(self.refinement_iterations >= 1, "refinement_iterations must be >= 1")
        need(self.newton_iterations >= 0, "newton_iterations must be >= 0")
        need(self.output_sigma_factor > 0, "output_sigma_factor must be > 0")
        need(0.0 < self.learning_rate < 1.0, "learning_rate must be in (0, 1)")
        need(self.n_samples >= 1, "n_samples must be >= 1")
        need(self.train_gap >= 0, "train_gap must be >= 0")
        need(self.skip_after_frame >= 1, "skip_after_frame must be >= 1")
        need(self.projection_reg >= 0, "projection_reg must be >= 0")
        need(self.cg_iter >= 1, "cg_iter must be >= 1")
        need(self.init_gn_iter >= 1, "init_gn_iter must be >= 1")
        need(self.init_cg_iter >= self.init_gn_iter, "init_cg_iter must be >= init_gn_iter")
        need(self.cg_forgetting_rate >= 0, "cg_forgetting_rate must be >= 0 (inf: no memory)")
        need(0.0 <= self.precond_data_param <= 1.0, "precond_data_param must be in [0, 1]")
        need(0.0 <= self.precond_reg_param <= 1.0, "precond_reg_param must be in [0, 1]")
        need(self.precond_proj_param > 0, "precond_proj_param must be > 0")
        need(0.0 < self.reg_window_min <= self.reg_window_edge,
             "need 0 < reg_window_min <= reg_window_edge")
        need(self.reg_window_power > 0, "reg_window_power must be > 0")
        need(0.0 <= self.reg_sparsity_threshold < 1.0, "reg_sparsity_threshold must be in [0, 1)")
        need(self.number_of_scales_filter >= 1, "number_of_scales_filter must be >= 1")
        need(self.number_of_interp_scales >= self.number_of_scales_filter,
             "number_of_interp_scales must be >= number_of_scales_filter")
        need(self.scale_step_filter > 1.0, "scale_step_filter must be > 1")
        need(0.0 < self.scale_learning_rate <= 1.0, "scale_learning_rate must be in (0, 1]")
        need(self.scale_model_factor > 0, "scale_model_factor must be > 0")
        need(self.scale_model_max_area >= 64, "scale_model_max_area must be >= 64")
        need(self.scale_lambda > 0, "scale_lambda must be > 0")
        if problems:
            raise ValueError("; ".join(problems))


@dataclass
class _Block:
    """One feature block's fixed geometry."""

    kind: Literal["hog", "colour"]
    cell: int
    dim: int  # channels before compression
    cdim: int  # after
    feat_sz: tuple[int, int]  # cells (rows, cols)
    filt_sz: tuple[int, int]  # odd
    window: np.ndarray  # cos window on feat_sz, float32
    interp: np.ndarray  # N x Mh complex64: interpolation kernel coefficients
    ky: np.ndarray
    kx: np.ndarray
    yf: np.ndarray  # N x Mh label coefficients


def _round(x: np.ndarray | float) -> np.ndarray:
    """MATLAB's round (half away from zero) for non-negative values."""
    return np.floor(np.asarray(x, np.float64) + 0.5)


class ECOTracker(Tracker):
    """ECO-HC (Danelljan et al., CVPR 2017), FHOG + colour, numpy: factorized conv., GMM, CG.

    Continuous-domain filters with the sparse update scheme and the fDSST scale filter; see the
    module docstring."""

    name = "eco-hc"
    Params = ECOParams

    def __init__(self, params: Any | None = None, seed: int = 0) -> None:
        super().__init__(params, seed)
        # checked by ECOParams already; cached, so this costs nothing
        self._table = (load_cn_table(self.params.cn_table)
                       if self.params.cn_table is not None else None)
        self.pos = np.zeros(2)  # (y, x), frame pixels
        self.scale = 1.0

    # --- set-up -------------------------------------------------------------------------

    def _setup(self, image: np.ndarray, box: np.ndarray) -> None:
        p = self.params
        self.grey = is_grey(image)
        self.frame_shape = image.shape[:2]
        target_sz = np.array([box[3], box[2]], np.float64)  # (h, w)
        self.init_sz = target_sz
        search_area = float(np.prod(target_sz * p.search_area_scale))
        if search_area > p.max_image_sample_size:
            scale = math.sqrt(search_area / p.max_image_sample_size)
        elif search_area < p.min_image_sample_size:
            scale = math.sqrt(search_area / p.min_image_sample_size)
        else:
            scale = 1.0
        self.scale = scale
        self.base_target_sz = target_sz / scale
        if p.search_area_shape == "square":
            sample_sz = np.full(2, math.sqrt(float(np.prod(self.base_target_sz
                                                           * p.search_area_scale))))
        else:
            sample_sz = np.floor(self.base_target_sz * p.search_area_scale)

        # blocks: (kind, cell, channels, compressed channels)
        specs: list[tuple[Literal["hog", "colour"], int, int, int]] = [
            ("hog", p.hog_cell_size, 31, p.hog_compressed_dim)]
        if self.grey:
            self.colour_kind = "gray"
            self.table = None
            specs.append(("colour", p.colour_cell_size, 1, 1))
        elif self._table is not None or p.colour_feature != "none":
            self.colour_kind = p.colour_feature
            self.table = self._table
            dim = (self._table.shape[1] if self._table is not None
                   else {"lab": 3, "rgb": 3, "gray": 1}[p.colour_feature])
            specs.append(("colour", p.colour_cell_size, dim, min(p.colour_compressed_dim, dim)))
        else:
            self.table = None
        # the authors' 'odd_cells' sizing: a whole odd number of the largest cells, plus the
        # 0 .. cell-1 extra pixels that make the most blocks odd
        cells = np.array([s[1] for s in specs])
        big = int(cells.max())
        base = (1 + 2 * _round(sample_sz / (2 * big))) * big
        odd = [int(np.sum((np.floor((base[:, None] + extra) / cells[None, :]) % 2) == 1))
               for extra in range(big)]
        self.support = (base + int(np.argmax(odd))).astype(int)  # (h, w) pixels
        sh, sw = (int(v) for v in self.support)

        sigma = math.sqrt(float(np.prod(np.floor(self.base_target_sz)))) * p.output_sigma_factor
        self.blocks: list[_Block] = []
        for kind, cell, dim, cdim in specs:
            fs = (sh // cell, sw // cell)
            n, m = (v + (v + 1) % 2 for v in fs)
            ky = np.arange(n, dtype=np.float64) - (n - 1) / 2
            kx = np.arange((m + 1) // 2, dtype=np.float64)
            iy = fourier.interp_coefficients(n, p.interpolation_bicubic_a,
                                             p.interpolation_centering,
                                             p.interpolation_windowing)
            ix = fourier.interp_coefficients(m, p.interpolation_bicubic_a,
                                             p.interpolation_centering,
                                             p.interpolation_windowing)[(m - 1) // 2:]
            window = np.outer(hann(fs[0] + 2)[1:-1], hann(fs[1] + 2)[1:-1]).astype(np.float32)
            self.blocks.append(_Block(
                kind=kind, cell=cell, dim=dim, cdim=cdim, feat_sz=fs, filt_sz=(n, m),
                window=window, interp=np.outer(iy, ix).astype(np.complex64), ky=ky, kx=kx,
                yf=fourier.gaussian_label_fourier(ky, kx, (sigma, sigma), (sh, sw))))
        out_n = max(b.filt_sz[0] for b in self.blocks)
        out_m = max(b.filt_sz[1] for b in self.blocks)
        kernel = fourier.reg_kernel((sh, sw), tuple(self.base_target_sz), p.reg_window_min,
                                    p.reg_window_edge, p.reg_window_power,
                                    p.reg_sparsity_threshold)
        self.geo = Geometry(shapes=[(b.filt_sz[0], (b.filt_sz[1] + 1) // 2)
                                    for b in self.blocks],
                            out_shape=(out_n, (out_m + 1) // 2), reg=[kernel] * len(self.blocks))
        self.out_sz = (out_n, out_m)

        self.scale_filter = ScaleFilter(p, self.init_sz, self.base_target_sz,
                                        colour=not self.grey)
        step = p.scale_step_filter
        self.min_scale = step ** math.ceil(math.log(float(np.max(5.0 / self.support)))
                                           / math.log(step))
        self.max_scale = step ** math.floor(math.log(float(np.min(
            np.array(self.frame_shape, np.float64) / self.base_target_sz))) / math.log(step))
        self.forget = (0.0 if math.isinf(p.cg_forgetting_rate)
                       else (1.0 - p.learning_rate) ** p.cg_forgetting_rate)

    # --- features -----------------------------------------------------------------------

    def _features(self, frame: np.ndarray, pos: np.ndarray, scale: float) -> list[np.ndarray]:
        """Normalised feature blocks (D x rows x cols float32) of the sample at pos, scale
        (``frame``: the RGB frame, or its grey version on grey sequences)."""
        sh, sw = (int(v) for v in self.support)
        region = RegionSampler(frame, pos[1], pos[0], sw * scale / 2, sh * scale / 2, scale)
        patch = region.sample(pos[1], pos[0], sw * scale, sh * scale, sw, sh)
        out = []
        for b in self.blocks:
            if b.kind == "hog":
                x = fhog(as_unit(patch), b.cell, colour=not self.grey)[0]
            else:
                x = colour_block(patch, self.colour_kind, b.cell, self.table)
            out.append(normalise(np.ascontiguousarray(x[:, :b.feat_sz[0], :b.feat_sz[1]])))
        return out

    def _fourier(self, x: np.ndarray, b: _Block) -> np.ndarray:
        """Window, DFT and interpolate one (projected or not) block -> C x N x Mh."""
        return fourier.cfft2(x * b.window) * b.interp

    def _sample_pos(self, scale: float) -> np.ndarray:
        """The position rounded so that (at scale 1) the sample's pixels are the frame's."""
        half = self.support * scale / 2.0
        return _round(self.pos - half) + half

    def _shift(self, xf: list[np.ndarray], pos: np.ndarray, sample_pos: np.ndarray,
               scale: float) -> list[np.ndarray]:
        """Move the target (at ``pos``) of a sample taken at ``sample_pos`` to its centre."""
        shift = 2.0 * np.pi * (pos - sample_pos) / (scale * self.support)
        return [x * fourier.shift_phase(b.ky, b.kx, (shift[0], shift[1]))
                for x, b in zip(xf, self.blocks, strict=True)]

    # --- Tracker API --------------------------------------------------------------------

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        box = initial_box(box, self.name)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"{self.name}: expected an H x W x 3 RGB image, got shape "
                             f"{image.shape}")
        p = self.params
        self._setup(image, box)
        self.pos = np.array([box[1] + box[3] / 2.0, box[0] + box[2] / 2.0])
        frame = frame_sampler(image, not self.grey).levels[0]  # grey converted once
        sample_pos = self._sample_pos(self.scale)
        xl = self._features(frame, sample_pos, self.scale)
        xlf = self._shift([self._fourier(x, b) for x, b in zip(xl, self.blocks, strict=True)],
                          self.pos, sample_pos, self.scale)
        # PCA of the (mean-subtracted) channels initialises the projection
        self.proj = []
        for x, b in zip(xl, self.blocks, strict=True):
            flat = x.reshape(b.dim, -1).astype(np.float64)
            flat = flat - flat.mean(axis=1, keepdims=True)
            self.proj.append(top_eigenvectors(np.einsum("dn,en->de", flat, flat), b.cdim))
        xlf_proj = project(xlf, self.proj)
        shapes = [(b.cdim, *g) for b, g in zip(self.blocks, self.geo.shapes, strict=True)]
        self.space = SampleSpace(p.n_samples, p.learning_rate, shapes)
        self.space.update(xlf_proj)
        self.sample_energy = [(x.real**2 + x.imag**2).astype(np.float32) for x in xlf_proj]
        h = [np.zeros(s, np.complex64) for s in shapes]
        yf = [b.yf for b in self.blocks]
        per_gn = math.ceil(p.init_cg_iter / p.init_gn_iter)
        self.hf, self.proj = train_joint(
            h, self.proj, xlf, yf, self.geo, self.sample_energy, p.init_gn_iter, per_gn,
            p.projection_reg, p.precond_data_param, p.precond_reg_param, p.precond_proj_param)
        self.space.replace_first(project(xlf, self.proj))
        self.cg_state: CGState | None = None
        self.frame = 1
        self.frames_since_train = 0
        self.scale_filter.update(frame, self.pos, self.scale)

    def _detect(self, frame: np.ndarray
                ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, float]:
        """At the current state: the projected sample's spectra, where it was taken, the score
        maximum's position and value."""
        scale = self.scale
        sample_pos = self._sample_pos(scale)
        xt = self._features(frame, sample_pos, scale)
        xtf = []
        score = np.zeros(self.geo.out_shape, np.complex64)
        for k, (x, b) in enumerate(zip(xt, self.blocks, strict=True)):
            # einsum, not BLAS / cv2.gemm: see optimize.re_dot and scale_filter
            xf = self._fourier(np.einsum("dc,dnm->cnm", self.proj[k], x), b)
            xtf.append(xf)
            rows, cols = self.geo.crop(k)
            score[rows, cols] += (self.hf[k] * xf).sum(axis=0)
        row, col, value = fourier.maximise_score(score, self.params.newton_iterations)
        step = self.support / np.array(self.out_sz, np.float64) * scale
        return xtf, sample_pos, sample_pos + np.array([row, col]) * step, value

    def update(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        p = self.params
        self.frame += 1
        frame = frame_sampler(image, not self.grey).levels[0]
        old: np.ndarray | None = None
        for _ in range(p.refinement_iterations):
            if old is not None and np.array_equal(old, self.pos):
                break
            old = self.pos.copy()
            det_scale = self.scale
            xtf, sample_pos, self.pos, value = self._detect(frame)
            if p.clamp_position:
                self.pos = np.clip(self.pos, 0.0, np.array(self.frame_shape, np.float64))
            factor = self.scale_filter.track(frame, self.pos, self.scale)
            self.scale = float(np.clip(self.scale * factor, self.min_scale, self.max_scale))
        # model update: the detection sample, shifted so that the target is at its centre
        xlf = self._shift(xtf, self.pos, sample_pos, det_scale)
        self.space.update(xlf)
        if self.frame < p.skip_after_frame or self.frames_since_train >= p.train_gap:
            lr = p.learning_rate
            self.sample_energy = [(1 - lr) * e + lr * (x.real**2 + x.imag**2)
                                  for e, x in zip(self.sample_energy, xlf, strict=True)]
            n = self.space.count
            precond = filter_precond(self.sample_energy, self.geo.reg_energy,
                                     p.precond_data_param, p.precond_reg_param)
            self.hf, self.cg_state = train_filter(
                self.hf, [s[:n] for s in self.space.samples], self.space.weights[:n],
                [b.yf for b in self.blocks], self.geo, precond, p.cg_iter, p.cg_use_fr,
                self.forget, self.cg_state)
            self.frames_since_train = 0
        else:
            self.frames_since_train += 1
        self.scale_filter.update(frame, self.pos, self.scale)
        return self.box(), float(np.clip(value, 0.0, 1.0))

    def box(self) -> np.ndarray:
        size = self.base_target_sz * self.scale  # (h, w)
        return np.array([self.pos[1] - size[1] / 2.0, self.pos[0] - size[0] / 2.0,
                         size[1], size[0]], np.float64)
