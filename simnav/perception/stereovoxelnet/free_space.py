"""SGBM's free space for the lifted network: where, across a voxel's face, SGBM saw a surface beyond the voxel.

SGBM's points per voxel (simnav.perception.stereovoxelnet.evidence) say where SGBM saw surfaces, not where it saw
through them: the opening of a doorway holds no points, and neither does a voxel SGBM could not match. With
`sgbm_free_space` each voxel also gets, from the same disparity map, the share of its face's sample pixels where
SGBM matched a surface beyond the voxel's far face (the voxel was seen through: free space) and the share where it
matched one in front of its near face (the voxel was hidden: no information). Both are lookups at pixels fixed
per camera and ROI, so they cost a gather, not a second matcher.

Frames and units: as in evidence.py. The disparity map is (B, H, W) of the image SGBM matched
(`StereoVoxelNetConfig.sgbm_rig`), in px, <= 0 (or not finite) where SGBM found no match. A voxel of edge s with
centre (x, y, z) in the left camera optical frame (metres) is sampled at `FACE_SAMPLES` x `FACE_SAMPLES` points
spread evenly over its face at depth z, projected with that rig to the nearest pixel; its near and far faces lie
at z - s/2 and z + s/2, at disparities fx b / (z -+ s/2) (px of that image).

Channels per voxel (`FREE_SPACE_CHANNELS`):
    seen_through  share of the sample pixels whose SGBM disparity is below the far face's
    hidden        share of the sample pixels whose SGBM disparity is above the near face's
A sample outside the image or without a match counts in neither.
"""

from __future__ import annotations

import torch

from simnav.perception.stereovoxelnet.lifting import MIN_DEPTH_M, PinholeRig
from simnav.perception.stereovoxelnet.macs import MacSink

#: Channels of the free-space evidence per voxel: seen through, hidden.
FREE_SPACE_CHANNELS = 2
#: Sample points per axis of a voxel's face (FACE_SAMPLES^2 per voxel).
FACE_SAMPLES = 3
#: Multiply-accumulates charged per sample (the lookup and two comparisons; the MAC counter's convention for work
#: that is not a layer).
MACS_PER_SAMPLE = 2


def face_taps(centres_m: torch.Tensor, voxel_size_m: float, rig: PinholeRig, samples: int = FACE_SAMPLES
              ) -> torch.Tensor:
    """Flat pixel indices of the sample points over each voxel's face.

    Args:
        centres_m: (N, 3) voxel centres, left camera optical frame (m).
        voxel_size_m: the voxels' edge (m).
        rig: the camera of the image SGBM matched.
        samples: points per axis of the face.

    Returns:
        (N, samples^2) int32 indices v * W + u into that image (nearest pixel), -1 where a point falls outside the
        image or the voxel's centre is nearer than `MIN_DEPTH_M`.
    """
    steps = (torch.arange(samples, dtype=torch.float32) + 0.5) / samples - 0.5
    oy, ox = torch.meshgrid(steps * voxel_size_m, steps * voxel_size_m, indexing="ij")
    x = centres_m[:, :1] + ox.reshape(1, -1)
    y = centres_m[:, 1:2] + oy.reshape(1, -1)
    z = centres_m[:, 2:3]
    safe_z = z.clamp(min=MIN_DEPTH_M)
    u = torch.round(rig.fx_px * x / safe_z + rig.cx_px)
    v = torch.round(rig.fy_px * y / safe_z + rig.cy_px)
    inside = (u >= 0) & (u < rig.width_px) & (v >= 0) & (v < rig.height_px) & (z >= MIN_DEPTH_M)
    return torch.where(inside, v * rig.width_px + u, torch.full_like(u, -1.0)).to(torch.int32)


def face_disparities(centres_z_m: torch.Tensor, voxel_size_m: float, rig: PinholeRig
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """(N,) disparities (px of the rig's image) of each voxel's near face and far face, fx b / (z -+ s/2)."""
    near = (centres_z_m - voxel_size_m / 2).clamp(min=MIN_DEPTH_M)
    far = (centres_z_m + voxel_size_m / 2).clamp(min=MIN_DEPTH_M)
    return rig.fx_px * rig.baseline_m / near, rig.fx_px * rig.baseline_m / far


def free_space_features(disparity_px: torch.Tensor, batch: torch.Tensor, taps: torch.Tensor,
                        near_disparity: torch.Tensor, far_disparity: torch.Tensor, sink: MacSink | None = None
                        ) -> torch.Tensor:
    """The free-space channels of M voxels.

    Args:
        disparity_px: (B, H, W) SGBM's left disparity (px), <= 0 or not finite where it found no match.
        batch: (M,) int64 the batch element of each voxel.
        taps: (M, S) `face_taps` rows of the voxels.
        near_disparity: (M,) their near faces' disparity (`face_disparities`).
        far_disparity: (M,) their far faces' disparity.
        sink: charged `MACS_PER_SAMPLE` per sample, if given.

    Returns:
        (M, FREE_SPACE_CHANNELS) float32: seen through, hidden.
    """
    flat = disparity_px.reshape(disparity_px.shape[0], -1).float()
    d = flat[batch[:, None], taps.clamp(min=0).long()]
    matched = (taps >= 0) & torch.isfinite(d) & (d > 0)
    through = matched & (d < far_disparity[:, None])
    hidden = matched & (d > near_disparity[:, None])
    if sink is not None:
        sink.add(taps.numel() * MACS_PER_SAMPLE)
    return torch.stack((through.float().mean(dim=1), hidden.float().mean(dim=1)), dim=1)
