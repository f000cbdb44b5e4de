"""Classical stereo evidence for the lifted network: SGBM's disparity map binned into per-voxel point counts.

The lifted network matches learned features on the quarter- and half-resolution maps, where a 0.1 m depth step at
3 m is 0.13 px of disparity; beyond 2 m SGBM's 64^3 voxels are better than the network's (docs/results/
lifted-network.md, by depth band), because SGBM refines its disparity to 1/16 px at full resolution. SGBM also
imagines obstacles on weak texture, which the network does not. With `sgbm_evidence` the network gets SGBM's
points as an input of its occupancy decision and learns where to trust them: the geometry stays computed, the
matching comes from both, and only the decision is learned.

Frames and units: the disparity map is (B, H, W) of the left image SGBM matched (the network input, or the input
area-averaged by `sgbm_downsample`: the camera is `StereoVoxelNetConfig.sgbm_rig`), in px of that image,
<= 0 (or not finite) where SGBM found no match; a valid pixel (u, v) with disparity d lies at depth z = fx b / d
and is back-projected with the model's pinhole rig into the left camera optical frame (x right, y down, z forward,
metres), then binned into the finest voxel grid (simnav.voxels: indices [ix, iy, iz], flattened as
(ix * g + iy) * g + iz). Coarser levels sum their children's counts.

Channels per voxel (`EVIDENCE_CHANNELS`):
    log1p(n)   n = SGBM points inside the voxel
    coverage   n / (fx s / z)^2, clipped to `COVERAGE_CLIP`: the share of the voxel's face (edge s at the depth z of
               its centre, seen from the camera) that the points cover; a surface facing the camera fills about 1
               at any depth, so this channel does not fade with distance as the raw count does
"""

from __future__ import annotations

import dataclasses
import functools

import torch

from simnav.perception.stereovoxelnet.lifting import MIN_DEPTH_M, PinholeRig
from simnav.perception.stereovoxelnet.macs import MacSink
from simnav.voxels import VoxelGridSpec

#: Channels of the evidence per voxel: log1p(count) and coverage.
EVIDENCE_CHANNELS = 2
#: Coverage above this carries no more information (several pixels' points in one voxel face).
COVERAGE_CLIP = 4.0
#: Multiply-accumulates charged per pixel for the back-projection and the binning (the MAC counter's convention
#: for work that is not a layer: what a MAC-priced device would do for it).
MACS_PER_PIXEL = 8


@dataclasses.dataclass(frozen=True)
class VoxelPoints:
    """Points binned into the finest voxel grid: per point its batch element and indices (P,) int64 each."""

    batch: torch.Tensor
    ix: torch.Tensor
    iy: torch.Tensor
    iz: torch.Tensor
    batch_size: int
    grid_size: int

    def counts(self, coarsen: int) -> torch.Tensor:
        """(B, g'^3) float32 points per voxel of the level `coarsen` levels above the finest, g' = g / 2^coarsen.

        Binning the points once more is exact (the same whole numbers as summing each voxel's children) and
        much cheaper than pooling the finest grid: a frame has a few thousand points in the ROI against 64^3 voxels.
        """
        g = self.grid_size >> coarsen
        flat = ((self.batch * g + (self.ix >> coarsen)) * g + (self.iy >> coarsen)) * g + (self.iz >> coarsen)
        counts = self.ix.new_zeros(self.batch_size * g ** 3, dtype=torch.float32)
        return counts.index_put_((flat,), counts.new_ones(()), accumulate=True).view(self.batch_size, g ** 3)


def point_voxels(disparity_px: torch.Tensor, rig: PinholeRig, grid: VoxelGridSpec, sink: MacSink | None = None
                 ) -> VoxelPoints:
    """SGBM's points inside the ROI, each as its finest-level voxel.

    Args:
        disparity_px: (B, H, W) left-image disparity (px of `rig`'s image); <= 0 or not finite = no match.
        rig: the camera of the image SGBM matched (`StereoVoxelNetConfig.sgbm_rig`).
        grid: the finest voxel grid (left camera optical frame).
        sink: charged `MACS_PER_PIXEL` per pixel, if given.

    Returns:
        The points' batch element and voxel indices, (P,) int64 each.
    """
    b, h, w = disparity_px.shape
    if (w, h) != (rig.width_px, rig.height_px):
        raise ValueError(f"expected a disparity map of {rig.height_px}x{rig.width_px} px (the image SGBM matches "
                         f"for this network: simnav.perception.stereovoxelnet.evidence_matcher), got {h}x{w}")
    g = grid.n_voxels
    d = disparity_px.float().reshape(-1)
    # Only the matched pixels are back-projected (about a third of a frame): every op below runs on them alone,
    # as 1-D gathers by flat pixel index (three-index gathers cost about 3x more on these cores).
    pixel = (torch.isfinite(d) & (d > 0)).nonzero()[:, 0]
    within = pixel % (h * w)
    z = rig.fx_px * rig.baseline_m / d[pixel]
    du, dv = _principal_offsets(rig, d.device)
    xyz = torch.stack((du.reshape(-1)[within] * z / rig.fx_px, dv.reshape(-1)[within] * z / rig.fy_px, z), dim=1)
    # All three axes in one op each: the same float32 arithmetic per axis as one axis at a time.
    lo = torch.tensor([float(v) for v in grid.min_m], dtype=torch.float32, device=d.device)
    index = torch.floor((xyz - lo) / grid.voxel_size_m).long()
    inside = ((index >= 0) & (index < g)).all(dim=1).nonzero()[:, 0]
    index = index[inside]
    if sink is not None:
        sink.add(b * h * w * MACS_PER_PIXEL)
    return VoxelPoints(pixel[inside] // (h * w), index[:, 0], index[:, 1], index[:, 2], b, g)


def point_counts(disparity_px: torch.Tensor, rig: PinholeRig, grid: VoxelGridSpec, sink: MacSink | None = None
                 ) -> torch.Tensor:
    """SGBM points per finest-level voxel (the arguments of `point_voxels`).

    Returns:
        (B, g^3) float32 counts, g = grid.n_voxels, voxels flattened as (ix * g + iy) * g + iz.
    """
    return point_voxels(disparity_px, rig, grid, sink).counts(0)


@functools.lru_cache(maxsize=8)
def _principal_offsets(rig: PinholeRig, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    """(H, W) u - cx and v - cy of every pixel of the rig's image (px): the same for every frame, so made once."""
    v, u = torch.meshgrid(torch.arange(rig.height_px, dtype=torch.float32, device=device),
                          torch.arange(rig.width_px, dtype=torch.float32, device=device), indexing="ij")
    return u - rig.cx_px, v - rig.cy_px


def face_pixels(centres_z_m: torch.Tensor, voxel_size_m: float, fx_px: float, fy_px: float | None = None
                ) -> torch.Tensor:
    """(N,) pixels a voxel face of edge `voxel_size_m` covers at the depth of each centre: (fx s / z) (fy s / z).

    `fy_px` None: square pixels, fy = fx.
    """
    z = centres_z_m.clamp(min=MIN_DEPTH_M)
    width = fx_px * voxel_size_m / z
    if fy_px is None or fy_px == fx_px:
        return width ** 2  # square pixels: the same float ops as the shipped checkpoints were trained with
    return width * (fy_px * voxel_size_m / z)


def evidence_features(counts: torch.Tensor, face_px: torch.Tensor) -> torch.Tensor:
    """(N,) point counts and (N,) face pixels of the same voxels -> (N, EVIDENCE_CHANNELS) features."""
    coverage = (counts / face_px).clamp(max=COVERAGE_CLIP)
    return torch.stack((torch.log1p(counts), coverage), dim=1)
