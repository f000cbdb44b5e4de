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

import warnings
from dataclasses import dataclass

import torch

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


def area_averaged_centre(c_px: float, k: int) -> float:
    """A pixel coordinate (principal point) in the image area-averaged by k along that axis.

    Pixel i of the k-fold average covers px k i .. k i + k - 1, so its centre is at k i + (k - 1) / 2.
    """
    return (c_px - (k - 1) / 2) / k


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


def bilinear_taps(coords: torch.Tensor, feature_hw: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """`grid_sample`'s bilinear taps (align_corners=False, zero padding) of M points on an (h, w) map.

    Args:
        coords: (M, 2) `normalized_coords` (x then y).
        feature_hw: (h, w) of the maps they will sample.

    Returns:
        index (M, 4) int64 flat pixel indices y * w + x of each point's four neighbours, and weight (M, 4) float32
        their bilinear weights; a neighbour outside the map has weight 0 (and index 0).
    """
    h, w = feature_hw
    x = ((coords[:, 0] + 1.0) * w - 1.0) / 2.0
    y = ((coords[:, 1] + 1.0) * h - 1.0) / 2.0
    x0, y0 = torch.floor(x), torch.floor(y)
    fx, fy = x - x0, y - y0
    index, weight = [], []
    for dy, wy in ((0.0, 1.0 - fy), (1.0, fy)):
        for dx, wx in ((0.0, 1.0 - fx), (1.0, fx)):
            xi, yi = x0 + dx, y0 + dy
            inside = (xi >= 0) & (xi <= w - 1) & (yi >= 0) & (yi <= h - 1)
            index.append(torch.where(inside, yi * w + xi, torch.zeros_like(xi)).long())
            weight.append(torch.where(inside, wx * wy, torch.zeros_like(wx)))
    return torch.stack(index, 1), torch.stack(weight, 1)


def site_taps(left_coords: torch.Tensor, right_coords: torch.Tensor, feature_hw: tuple[int, int]
              ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The bilinear taps of every voxel of a sparse level, kept so that a call only looks up its sites' rows.

    A sparse level's sites change every call, but each voxel's sampling points do not (one camera and ROI).
    Computing their taps per call (`bilinear_taps`) runs dozens of small tensor ops per map; a lookup runs three.
    Only voxels with a tap inside the map get a row of their own (about a third of the grid in view); the others
    share the last row, all zero weights, which samples zero as their computed taps would.

    Args:
        left_coords: (N, 2) `normalized_coords` of the N voxels in the left map.
        right_coords: (N, K, 2) `normalized_coords` of their K disparity-shifted positions in the right map.
        feature_hw: (h, w) of the maps they will sample.

    Returns:
        row (N,) int64: each voxel's row; index (R + 1, 1 + K, 4) int32 and weight (R + 1, 1 + K, 4) float32:
        `bilinear_taps` of the left point (slot 0) and the K right points (slots 1..K) of each row.
    """
    n, k = right_coords.shape[:2]
    points = torch.cat((left_coords[:, None], right_coords), dim=1).reshape(-1, 2)
    index, weight = bilinear_taps(points, feature_hw)
    index, weight = index.view(n, 1 + k, 4), weight.view(n, 1 + k, 4)
    sampled = (weight != 0).flatten(1).any(dim=1)
    row = torch.full((n,), int(sampled.sum()), dtype=torch.long)
    row[sampled] = torch.arange(int(sampled.sum()))
    zero_index = index.new_zeros(1, 1 + k, 4)
    zero_weight = weight.new_zeros(1, 1 + k, 4)
    return (row, torch.cat((index[sampled], zero_index)).to(torch.int32),
            torch.cat((weight[sampled], zero_weight)))


def taps_matrix(index: torch.Tensor, weight: torch.Tensor, feature_hw: tuple[int, int]) -> torch.Tensor:
    """(M, 4) `bilinear_taps` -> the (M, h*w) sparse CSR sampling matrix, four entries a row.

    The index may be int64 or int32 (`site_taps`); the row pointers take its type, as CSR requires.

    Sampling fixed points (one camera and ROI: the coordinates never change) is then one sparse-dense product,
    about 3x faster on these cores than `grid_sample`, which recomputes the taps and reads an NCHW map channel by
    channel.
    """
    m = index.shape[0]
    rows = torch.arange(0, 4 * m + 1, 4, dtype=index.dtype, device=index.device)
    with warnings.catch_warnings():
        # torch flags CSR support as beta once per process; the product used here is the documented sparse @ dense.
        warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta")
        return torch.sparse_csr_tensor(rows, index.reshape(-1), weight.reshape(-1), (m, feature_hw[0] * feature_hw[1]),
                                       check_invariants=False)


def bilinear_matrix(coords: torch.Tensor, feature_hw: tuple[int, int]) -> torch.Tensor:
    """(M, 2) `normalized_coords` -> (M, h*w) sparse CSR bilinear sampling matrix (`bilinear_taps`, `taps_matrix`)."""
    return taps_matrix(*bilinear_taps(coords, feature_hw), feature_hw)


def sample_features(features: torch.Tensor, matrix: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of B feature maps at the points of one `bilinear_matrix`.

    Args:
        features: (B, C, h, w).
        matrix: (M, h*w) `bilinear_matrix` of the points.

    Returns:
        (M, B, C): the samples, zero outside the maps.
    """
    b, c, h, w = features.shape
    # Row-major (pixel, channel): the sparse product reads each tap's C channels as one contiguous run. A
    # single channels_last map (the features' format) is that already, with no copy.
    pixels = features.permute(2, 3, 0, 1).reshape(h * w, b * c).contiguous()
    return (matrix @ pixels).view(-1, b, c)


def group_correlation(left: torch.Tensor, right: torch.Tensor, groups: int) -> torch.Tensor:
    """Group-wise correlation (GwcNet): the mean product of left and right channels within each group.

    Args:
        left: (N, B, C) left features at the voxels' pixels.
        right: (N, K, B, C) right features at the K disparity-shifted pixels.
        groups: G, dividing C.

    Returns:
        (B, N, G*K), channel g*K + k holding group g at depth sample k.
    """
    n, k, b, c = right.shape
    if c % groups:
        raise ValueError(f"{c} feature channels do not split into {groups} groups")
    per_channel = (left[:, None] * right).view(n, k, b, groups, c // groups)
    # The group sums as explicit adds of strided slices: a reduction over an innermost dimension of 4 runs about
    # 2x slower on these cores.
    corr = per_channel[..., 0]
    for j in range(1, c // groups):
        corr = corr + per_channel[..., j]
    return (corr / (c // groups)).permute(2, 0, 3, 1).reshape(b, n, groups * k)


def matching_features(left: torch.Tensor, right: torch.Tensor, left_matrix: torch.Tensor,
                      right_matrix: torch.Tensor, geometry: torch.Tensor, groups: int, left_channels: int,
                      sink: MacSink | None = None) -> torch.Tensor:
    """The lifted features of N voxels, the same voxels in every batch element.

    Args:
        left: (B, C, h, w) left feature map.
        right: (B, C, h, w) right feature map.
        left_matrix: (N, h*w) `bilinear_matrix` of where each voxel centre is seen in the left map.
        right_matrix: (N*K, h*w) `bilinear_matrix` of the K disparity-shifted positions of each voxel in the right
            map, voxel-major (row n*K + k).
        geometry: (N, 3) the geometry channels (field of view, scaled y, scaled z).
        groups: correlation groups G.
        left_channels: how many left-feature channels to pass on as appearance (the first ones).
        sink: counts the bilinear taps and the correlation products as MACs.

    Returns:
        (B, N, G*K + left_channels + 3) features.
    """
    b, c = left.shape[:2]
    n = left_matrix.shape[0]
    k = right_matrix.shape[0] // max(n, 1)
    lf = sample_features(left, left_matrix)
    rf = sample_features(right, right_matrix).view(n, k, b, c)
    corr = group_correlation(lf, rf, groups)
    if sink is not None:
        sink.add(b * n * c * (k + 1) * BILINEAR_MACS + b * n * c * k)
    return torch.cat((corr, lf[..., :left_channels].transpose(0, 1), geometry.expand(b, n, -1)), dim=2)


def geometry_channels(centres_m: torch.Tensor, in_view: torch.Tensor, y_min_m: float, z_min_m: float,
                      extent_m: float) -> torch.Tensor:
    """(N, 3) field-of-view mask, (y - y_min) / extent and (z - z_min) / extent of N voxel centres."""
    return torch.stack((in_view.to(centres_m.dtype), (centres_m[:, 1] - y_min_m) / extent_m,
                        (centres_m[:, 2] - z_min_m) / extent_m), dim=1)
