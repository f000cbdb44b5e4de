"""The StereoVoxelNet model config: camera, input size, voxel ROI, cost volume and decoder choices.

Presets live in `configs/models/<name>.yaml`, one top-level key per field below, and load through the strict
loader (`load_model_config("sim")`, or `simnav.config.load_config(StereoVoxelNetConfig, files=[...])`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from simnav.config import load_config, spec
from simnav.perception.stereovoxelnet.lifting import PinholeRig, area_averaged_centre
from simnav.resources import preset_path
from simnav.voxels import VoxelGridSpec


def _conv_out(size: int, kernel: int, stride: int, padding: int) -> int:
    return (size + 2 * padding - kernel) // stride + 1


def encoder_grid(feature_height: int, feature_width: int) -> tuple[int, int]:
    """Spatial size (rows, cols) after the encoder's conv3 for a (feature_height x feature_width) cost volume.

    conv1 k6 s2 padding (2, 10), conv2 and conv3 k4 s4: 100x220 features give 3x7 (flatten 256*21 = 5376).
    """
    h = _conv_out(_conv_out(_conv_out(feature_height, 6, 2, 2), 4, 4, 0), 4, 4, 0)
    w = _conv_out(_conv_out(_conv_out(feature_width, 6, 2, 10), 4, 4, 0), 4, 4, 0)
    return h, w


#: Spatial down-sampling of the feature extractor (two stride-2 stages).
FEATURE_STRIDE = 4


@dataclass(frozen=True)
class StereoVoxelNetConfig:
    """Everything that fixes the network's shapes and its geometric meaning.

    The defaults are the `paper-drivingstereo` preset (the published model). The voxel ROI is given in the left
    camera's optical frame exactly as `simnav.voxels.VoxelGridSpec` (x right, y down, z forward).
    """

    architecture: str = spec("paper", choices=("paper", "lifted"),
                             doc="paper = the published network (cost volume planes, 2D encoder, latent, octree "
                                 "decoder); lifted = simnav's geometric lifting (voxel centres projected into both "
                                 "feature maps, learned matching and 3D heads: stereovoxelnet.lifted)")
    input_height_px: int = spec(400, ge=32, le=2048, doc="network input height (px); divisible by 4")
    input_width_px: int = spec(880, ge=32, le=4096, doc="network input width (px); divisible by 4")
    fx_px: float = spec(1003.556, gt=0.0, doc="focal length along u of the (resized) input images (px)")
    fy_px: float | None = spec(None, doc="focal length along v of the input images (px); None = fx_px")
    cx_px: float | None = spec(None, doc="principal point u of the input images (px); None = (width - 1) / 2")
    cy_px: float | None = spec(None, doc="principal point v of the input images (px); None = (height - 1) / 2")
    baseline_m: float = spec(0.54, gt=0.0, le=2.0, doc="stereo baseline (m)")
    n_voxels: int = spec(64, choices=(64,), doc="voxels per side at the finest level (the decoder makes 64^3)")
    voxel_size_m: float = spec(0.5, gt=0.0, le=5.0, doc="finest voxel edge (m)")
    x_min_m: float = spec(-16.0, doc="ROI left bound (m)")
    y_min_m: float = spec(-31.0, doc="ROI top bound (m, camera y points down)")
    z_min_m: float = spec(0.0, ge=0.0, doc="ROI near bound (m)")
    alpha: int = spec(4, ge=1, le=64, doc="depth step of the voxel cost volume, in voxels (Algorithm 1)")
    max_disparity_px: float = spec(192.0, gt=0.0, doc="full-resolution disparities above this are not sampled (px)")
    drop_smallest: bool = spec(False, doc="drop the smallest voxel disparity (the paper's own-robot variant)")
    cost_volume: str = spec("voxel", choices=("voxel", "subpixel", "full", "even", "eveneven"),
                            doc="disparity planes: voxel = D_vox + 0; subpixel = D_vox in quarter columns + 0; "
                                "full = 0..47; even = 0,2..46; eveneven = 0,4..44")
    decoder: str = spec("dense", choices=("straight", "dense", "sparse"),
                        doc="straight = 64^3 only; dense = all levels unmasked; sparse = masked by the previous level")
    threshold: float = spec(0.5, gt=0.0, lt=1.0, doc="occupancy probability at which a voxel counts as occupied")
    latent: int = spec(128, choices=(128,), doc="latent vector size between encoder and decoder")
    encoder_norm: str = spec("none", choices=("none", "batch"),
                             doc="none = upstream encoder; batch = BatchNorm after its convs and first two linears")
    channels_last: bool = spec(True, doc="run the 2D layers in channels_last memory format (3-4x faster on CPU)")
    lift_samples: int = spec(5, ge=1, le=16, doc="lifted: depth samples per voxel, near face to far face")
    lift_groups: int = spec(8, choices=(1, 2, 4, 8, 16), doc="lifted: group-wise correlation groups")
    lift_min_span_px: float = spec(0.0, ge=0.0, le=8.0,
                                   doc="lifted: the depth samples of a voxel cover at least this many feature px "
                                       "of disparity, centred on its own (0 = the voxel's depth span only): a far "
                                       "voxel's span is a few hundredths of a px, too little to tell a surface "
                                       "in it from one beyond it")
    half_context: bool = spec(False, doc="lifted: add the quarter-resolution features (1x1 conv, upsampled 2x) to "
                                         "the half-resolution maps the 64^3 level matches on, so its matching "
                                         "sees more than the two-layer stem's 7 px")
    level3_half_lift: bool = spec(False, doc="lifted: the 32^3 level's active sites also match on the "
                                             "half-resolution maps (twice the disparity resolution of the quarter "
                                             "maps of its dense lifting), through a branch that starts at zero")
    sgbm_evidence: bool = spec(False, doc="lifted: the network also takes SGBM's disparity map and adds its points "
                                          "per voxel (count and face coverage) to the 32^3 lifting and the 64^3 "
                                          "sites, through branches that start at zero (simnav.perception."
                                          "stereovoxelnet.evidence)")
    sgbm_free_space: bool = spec(False, doc="lifted with sgbm_evidence: each voxel also gets, from SGBM's disparity "
                                            "map, the share of its face where SGBM saw a surface beyond it (free "
                                            "space) and in front of it (hidden), through branches that start at "
                                            "zero (simnav.perception.stereovoxelnet.free_space)")
    separable_features: bool = spec(False, doc="lifted: the 2D feature extractor's same-size 3x3 convs (the stem's "
                                                "second and the residual body's four) are depthwise-separable "
                                                "(stereovoxelnet.lifted.conv3x3_bn); trained by distillation from "
                                                "a network with dense ones (simnav distill-features)")
    quarter_channels: int = spec(32, ge=8, le=64, doc="lifted: channels of the quarter-resolution matching map and of "
                                                      "the residual body before it; the dense 32^3 lifting "
                                                      "samples and correlates them at every voxel in view, so "
                                                      "its cost scales with them (a multiple of lift_groups)")
    sgbm_downsample: int = spec(1, ge=1, le=4, doc="lifted with sgbm_evidence: SGBM runs on the input pair "
                                                   "area-averaged by this factor, with the disparity range divided "
                                                   "by it (2: an eighth of the pixel-disparities)")
    sgbm_row_downsample: int = spec(1, ge=1, le=8, doc="lifted with sgbm_evidence: SGBM's image also has its rows "
                                                       "area-averaged by this factor; columns and the disparity "
                                                       "range stay, so the depth resolution does (4: a quarter "
                                                       "of the pixel-disparities)")

    def __post_init__(self) -> None:
        for name in ("input_height_px", "input_width_px"):
            if getattr(self, name) % FEATURE_STRIDE:
                raise ValueError(f"{name} must be divisible by {FEATURE_STRIDE}, got {getattr(self, name)}")
        if self.sgbm_downsample > 1:
            if not self.sgbm_evidence:
                raise ValueError("sgbm_downsample applies to SGBM's evidence; set sgbm_evidence: true or leave "
                                 "sgbm_downsample at 1")
            if self.input_width_px % self.sgbm_downsample or self.input_height_px % self.sgbm_downsample:
                raise ValueError(f"sgbm_downsample {self.sgbm_downsample} must divide the input size "
                                 f"{self.input_width_px}x{self.input_height_px} px")
        if self.sgbm_free_space and not self.sgbm_evidence:
            raise ValueError("sgbm_free_space reads SGBM's evidence; set sgbm_evidence: true or leave "
                             "sgbm_free_space false")
        if self.sgbm_row_downsample > 1:
            if not self.sgbm_evidence:
                raise ValueError("sgbm_row_downsample applies to SGBM's evidence; set sgbm_evidence: true or leave "
                                 "sgbm_row_downsample at 1")
            if self.input_height_px % (self.sgbm_downsample * self.sgbm_row_downsample):
                raise ValueError(f"sgbm_downsample x sgbm_row_downsample ({self.sgbm_downsample} x "
                                 f"{self.sgbm_row_downsample}) must divide the input height {self.input_height_px} px")
        if self.architecture == "lifted":
            if self.quarter_channels % self.lift_groups:
                raise ValueError(f"quarter_channels {self.quarter_channels} must be a multiple of lift_groups "
                                 f"{self.lift_groups}: each correlation group takes as many channels")
            if self.decoder == "straight":
                raise ValueError("the lifted architecture decodes the octree level by level; use decoder sparse "
                                 "or dense, not straight")
            return
        # The encoder's three strided convs need at least one output row and column.
        if min(encoder_grid(self.feature_height, self.feature_width)) < 1:
            raise ValueError(f"input {self.input_height_px}x{self.input_width_px} px is too small for the encoder "
                             f"(needs at least 128 px high and 64 px wide)")

    @property
    def feature_height(self) -> int:
        """Height of the 1/4-resolution feature maps and cost volume."""
        return self.input_height_px // FEATURE_STRIDE

    @property
    def feature_width(self) -> int:
        """Width of the 1/4-resolution feature maps and cost volume."""
        return self.input_width_px // FEATURE_STRIDE

    @property
    def z_max_m(self) -> float:
        """Far bound of the ROI (m, exclusive)."""
        return self.z_min_m + self.n_voxels * self.voxel_size_m

    def rig(self) -> PinholeRig:
        """The camera at the network input size (principal point at the image centre unless given)."""
        return PinholeRig(self.input_width_px, self.input_height_px, self.fx_px,
                          self.fx_px if self.fy_px is None else self.fy_px,
                          (self.input_width_px - 1) / 2 if self.cx_px is None else self.cx_px,
                          (self.input_height_px - 1) / 2 if self.cy_px is None else self.cy_px, self.baseline_m)

    def sgbm_rig(self) -> PinholeRig:
        """The camera of the images SGBM's evidence is computed on: the input area-averaged (`EvidenceMatcher`).

        Columns are averaged by k = `sgbm_downsample`, rows by k r (r = `sgbm_row_downsample`): the focal length of
        an axis divides by its factor, the principal point moves to the averaged pixel centres
        (`area_averaged_centre`), the baseline stays.
        """
        rig, kx = self.rig(), self.sgbm_downsample
        ky = kx * self.sgbm_row_downsample
        return PinholeRig(rig.width_px // kx, rig.height_px // ky, rig.fx_px / kx, rig.fy_px / ky,
                          area_averaged_centre(rig.cx_px, kx), area_averaged_centre(rig.cy_px, ky), rig.baseline_m)

    def grid(self) -> VoxelGridSpec:
        """The finest voxel grid this model predicts (camera optical frame)."""
        return VoxelGridSpec(self.n_voxels, self.voxel_size_m, self.x_min_m, self.y_min_m, self.z_min_m)


def check_image_pair(config: StereoVoxelNetConfig, left: Any, right: Any) -> None:
    """Refuse a stereo pair that is not two (B, 3, H, W) tensors of the config's input size.

    Raises:
        ValueError: naming the expected and the given shapes.
    """
    expected = (3, config.input_height_px, config.input_width_px)
    if tuple(left.shape[1:]) != expected or left.shape != right.shape:
        raise ValueError(f"expected left and right images of shape (B, {expected[0]}, {expected[1]}, "
                         f"{expected[2]}), got {tuple(left.shape)} and {tuple(right.shape)}")


class _Rig(Protocol):
    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    baseline_m: float


def input_scale(config: StereoVoxelNetConfig, camera: _Rig) -> tuple[int, list[str]]:
    """By what integer factor a camera's images are shrunk to the network input, and why they do not fit.

    A network trained at a fraction of the render size (the `sim` preset takes the 448x256 render at 224x128)
    sees images area-averaged by k, so its focal length is the camera's divided by k.

    Args:
        config: the network's input size, focal length and baseline.
        camera: the rig (a CameraModel or anything with its size, intrinsics and baseline).

    Returns:
        (k, problems): k >= 1, and one phrase per mismatch (empty when the camera fits), "camera vs network".
    """
    k = camera.width_px // config.input_width_px
    if k < 1 or camera.width_px != k * config.input_width_px or camera.height_px != k * config.input_height_px:
        return 1, [f"images {camera.width_px}x{camera.height_px} vs input {config.input_width_px}x"
                   f"{config.input_height_px} px (the images must be the input size times a whole number)"]
    problems = []
    if not math.isclose(camera.fx_px / k, config.fx_px, rel_tol=1e-6):
        problems.append(f"fx {camera.fx_px:g} px / {k} vs {config.fx_px:g} px")
    if not math.isclose(camera.baseline_m, config.baseline_m, rel_tol=1e-6):
        problems.append(f"baseline {camera.baseline_m:g} vs {config.baseline_m:g} m")
    if config.architecture == "lifted":
        # The lifted network projects voxels with the whole pinhole model; the paper's uses fx and b alone.
        rig = config.rig()
        scaled = {"fy": camera.fy_px / k, "cx": (camera.cx_px + 0.5) / k - 0.5, "cy": (camera.cy_px + 0.5) / k - 0.5}
        wanted = {"fy": rig.fy_px, "cx": rig.cx_px, "cy": rig.cy_px}
        problems += [f"{name} {scaled[name]:g} px vs {wanted[name]:g} px" for name in scaled
                     if not math.isclose(scaled[name], wanted[name], rel_tol=1e-6, abs_tol=1e-6)]
    return k, problems


def model_config_path(name_or_path: str | Path) -> Path:
    """Resolve a preset name (`sim`) to `configs/models/sim.yaml`; an existing path is returned as is."""
    return preset_path("models", name_or_path)


def load_model_config(name_or_path: str | Path, overrides: tuple[str, ...] | list[str] = ()) -> StereoVoxelNetConfig:
    """Load a model preset by name (configs/models/NAME.yaml) or path, then apply `key=value` overrides.

    Raises:
        ConfigError: unknown preset, unknown key, wrong type or out-of-range value.
    """
    return load_config(StereoVoxelNetConfig, files=[model_config_path(name_or_path)], overrides=list(overrides))
