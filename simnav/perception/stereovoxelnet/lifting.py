"""Geometric lifting: voxel centres -> pixels and exact disparities, and the matching features sampled there.

Frames and units: voxel centres are in the left camera's optical frame (x right, y down, z forward, metres);
pixels are those of the network input (u right, v down, pixel centres at integers, px); disparity is in input
pixels, positive, so a point seen at u in the left image is seen at u - d in the right one.

For a voxel with centre (x, y, z) and depth extent s, the ray through its centre meets the left image at
u = fx x / z + cx, v = fy y / z + cy. Along that ray the voxel spans depths z - s/2 ... z + s/2; K depth
samples z_k spread evenly over that span (near face, ..., far face) give the disparities d_k = fx b / z_k. No
rounding to planes: the right feature map is sampled bilinearly at (u - d_k, v).

The matching features of a voxel (`matching_features`) are the group-wise correlation of the left feature at
(u, v) with the right feature at each (u - d_k, v) (G groups x K samples: a surface inside the voxel peaks at its
own depth sample), a few left-feature channels (appearance: sky, wall, floor), and three geometry channels: the
field-of-view mask (1 where the centre projects into the image) and the centre's y and z scaled to [0, 1] over
the ROI (the 3D convolutions are translation invariant and cannot know how high or how far a voxel is).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from simnav.perception.stereovoxelnet.macs import BILINEAR_MACS, MacSink

#: Geometry channels appended to the matching features: field-of-view mask, scaled y, scaled z.
GEOMETRY_CHANNELS = 3
#: Depths nearer than this are clamped before dividing (m); the nearest voxels' near faces lie at z = 0.
MIN_DEPTH_M = 0.05


@dataclass(frozen=True)
class PinholeRig:
    """The rectified stereo pair at the network input size.

    Attributes:
        width_px, height_px: input image size (px).
        fx_px, fy_px: focal lengths (px).
        cx_px, cy_px: principal point of the left image (px, pixel centres at integers).
        baseline_m: distance between the optical centres (m).
    """

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    baseline_m: float


@dataclass
class VoxelRays:
    """Where voxel centres are seen.

    Attributes:
        u_px, v_px: (N,) left-image pixel of each centre (input px).
        disparity_px: (N, K) disparity of each depth sample (input px), near face first.
        in_view: (N,) bool, the centre lies in front of the camera and projects into the image.
    """

    u_px: torch.Tensor
    v_px: torch.Tensor
    disparity_px: torch.Tensor
    in_view: torch.Tensor


def depth_fractions(samples: int) -> torch.Tensor:
    """(K,) depth-sample positions across a voxel as fractions of its edge, -0.5 (near face) ... 0.5 (far face)."""
    if samples < 1:
        raise ValueError(f"need at least one depth sample, got {samples}")
    if samples == 1:
        return torch.zeros(1)
    return torch.linspace(-0.5, 0.5, samples)


def voxel_rays(centres_m: torch.Tensor, voxel_size_m: float, rig: PinholeRig, samples: int,
               min_span_px: float = 0.0) -> VoxelRays:
    """Project voxel centres into the left image and sample their depth span as disparities.

    Args:
        centres_m: (N, 3) voxel centres in the left camera optical frame (m).
        voxel_size_m: voxel edge (m): the depth span sampled along each ray.
        rig: the camera at the network input size.
        samples: K depth samples per voxel.
        min_span_px: the samples of a voxel whose disparity span (near face to far face) is narrower than this
            (input px) are spread evenly over this span instead, centred on the centre's disparity. A far voxel
            spans a few hundredths of a feature px, so its samples all read the same correlation, whether the
            surface lies in it or well beyond; spread wider, they show which side of the voxel the peak is on.
            0 samples the voxel's own span only.

    Returns:
        VoxelRays of the N centres.
    """
    x, y, z = centres_m.unbind(-1)
    zc = z.clamp(min=MIN_DEPTH_M)
    u = rig.fx_px * x / zc + rig.cx_px
    v = rig.fy_px * y / zc + rig.cy_px
    fractions = depth_fractions(samples).to(centres_m)
    zk = (z[:, None] + voxel_size_m * fractions[None]).clamp(min=MIN_DEPTH_M)
    disparity = rig.fx_px * rig.baseline_m / zk
    if min_span_px > 0 and samples > 1:
        centre = rig.fx_px * rig.baseline_m / zc
        widened = centre[:, None] - min_span_px * fractions[None]  # near (larger disparity) first, as zk
        narrow = (disparity[:, 0] - disparity[:, -1]) < min_span_px
        disparity = torch.where(narrow[:, None], widened, disparity)
    in_view = (z > 0) & (u >= 0) & (u <= rig.width_px - 1) & (v >= 0) & (v <= rig.height_px - 1)
    return VoxelRays(u, v, disparity, in_view)


def normalized_coords(u_px: torch.Tensor, v_px: torch.Tensor, stride: int, feature_hw: tuple[int, int]
                      ) -> torch.Tensor:
    """Input pixels -> `grid_sample` coordinates (align_corners=False) of a feature map at `stride`.

    Feature pixel j of a map made by stride-2 convolutions (padding 1) is centred on input pixel j * stride, so
    input u lies at feature column u / stride.

    Args:
        u_px: input pixel column (any shape).
        v_px: input pixel row (the shape of u_px).
        stride: input pixels per feature pixel.
        feature_hw: (h, w) of the feature map.

    Returns:
        (..., 2) coordinates in [-1, 1] inside the map (x then y).
    """
    h, w = feature_hw
    xn = (2.0 * (u_px / stride) + 1.0) / w - 1.0
    yn = (2.0 * (v_px / stride) + 1.0) / h - 1.0
    return torch.stack((xn, yn), dim=-1)


def sample_features(features: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of a feature map (zero outside it).

    Args:
        features: (B, C, h, w).
        coords: (B, M, 2) `normalized_coords`.

    Returns:
        (B, C, M).
    """
    # grid_sample reads an NCHW map faster than a channels_last one (about 1.4x on these cores).
    out = F.grid_sample(features.contiguous(), coords[:, None], mode="bilinear", padding_mode="zeros",
                        align_corners=False)
    return out[:, :, 0]


def group_correlation(left: torch.Tensor, right: torch.Tensor, groups: int) -> torch.Tensor:
    """Group-wise correlation (GwcNet): the mean product of left and right channels within each group.

    Args:
        left: (B, C, N) left features at the voxels' pixels.
        right: (B, C, N, K) right features at the K disparity-shifted pixels.
        groups: G, dividing C.

    Returns:
        (B, G, K, N).
    """
    b, c, n, k = right.shape
    if c % groups:
        raise ValueError(f"{c} feature channels do not split into {groups} groups")
    lg = left.reshape(b, groups, c // groups, n, 1)
    rg = right.reshape(b, groups, c // groups, n, k)
    return (lg * rg).mean(dim=2).permute(0, 1, 3, 2)


def matching_features(left: torch.Tensor, right: torch.Tensor, left_coords: torch.Tensor,
                      right_coords: torch.Tensor, geometry: torch.Tensor, groups: int, left_channels: int,
                      sink: MacSink | None = None) -> torch.Tensor:
    """The lifted features of N voxels per batch element.

    Args:
        left: (B, C, h, w) left feature map.
        right: (B, C, h, w) right feature map.
        left_coords: (B, N, 2) where each voxel centre is seen in the left map (`normalized_coords`).
        right_coords: (B, N, K, 2) the disparity-shifted positions in the right map.
        geometry: (B, 3, N) the geometry channels (field of view, scaled y, scaled z).
        groups: correlation groups G.
        left_channels: how many left-feature channels to pass on as appearance (the first ones).
        sink: counts the bilinear taps and the correlation products as MACs.

    Returns:
        (B, G*K + left_channels + 3, N) features.
    """
    b, n, k, _ = right_coords.shape
    c = left.shape[1]
    lf = sample_features(left, left_coords)
    rf = sample_features(right, right_coords.reshape(b, n * k, 2)).reshape(b, c, n, k)
    corr = group_correlation(lf, rf, groups).reshape(b, groups * k, n)
    if sink is not None:
        sink.add(b * n * c * (k + 1) * BILINEAR_MACS + b * n * c * k)
    return torch.cat((corr, lf[:, :left_channels], geometry), dim=1)


def geometry_channels(centres_m: torch.Tensor, in_view: torch.Tensor, y_min_m: float, z_min_m: float,
                      extent_m: float) -> torch.Tensor:
    """(3, N) field-of-view mask, (y - y_min) / extent and (z - z_min) / extent of N voxel centres."""
    return torch.stack((in_view.to(centres_m.dtype), (centres_m[:, 1] - y_min_m) / extent_m,
                        (centres_m[:, 2] - z_min_m) / extent_m))
