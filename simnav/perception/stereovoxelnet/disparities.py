"""Disparity planes of the cost volume: D_vox (Algorithm 1 of the paper, as the released code computes it).

All disparities here are integers at the feature resolution (1/4 of the input), i.e. shifts in feature columns.
"""

from __future__ import annotations

import numpy as np

from simnav.perception.stereovoxelnet.model_config import FEATURE_STRIDE, StereoVoxelNetConfig

#: Planes of the ablation cost volumes: every disparity 0..47 (`full`), every 2nd (`even`), every 4th (`eveneven`).
_ABLATION_STEP = {"full": 1, "even": 2, "eveneven": 4}
_ABLATION_PLANES = 48


def voxel_disparities(fx_px: float, baseline_m: float, voxel_size_m: float, alpha: int, z_min_m: float,
                      z_max_m: float, max_disparity_px: float = 192.0, drop_smallest: bool = False) -> list[int]:
    """D_vox: integer feature-resolution disparities of depth slabs every `alpha` voxels through the ROI.

    Depths z = z_min + l_v, z_min + l_v + alpha*l_v, ... < z_max (the code starts one voxel in because z = 0
    would divide by zero). Each gives d = f*b/z full-resolution pixels; depths with d > max_disparity_px are not
    sampled; the rest keep round(d / 4) (Python rounding, no sub-pixel shifts), de-duplicated and sorted. A
    disparity that rounds to 0 is dropped because plane 0 is always added by the cost volume.

    Args:
        fx_px: focal length of the network input (px).
        baseline_m: stereo baseline (m).
        voxel_size_m: finest voxel edge l_v (m).
        alpha: depth step in voxels.
        z_min_m: near bound of the ROI (m).
        z_max_m: far bound of the ROI (m, exclusive).
        max_disparity_px: largest full-resolution disparity sampled (px).
        drop_smallest: drop the smallest entry (the paper's own-robot variant does).

    Returns:
        Sorted distinct positive disparities (feature columns); DrivingStereo gives
        [4, 5, 6, 7, 8, 9, 11, 13, 16, 21, 30].
    """
    c = fx_px * baseline_m
    depths = np.arange(z_min_m + voxel_size_m, z_max_m, alpha * voxel_size_m)
    found: set[int] = set()
    for z in depths:
        d = c / float(z)
        if d > max_disparity_px:
            continue
        q = round(d / FEATURE_STRIDE)
        if q > 0:
            found.add(int(q))
    result = sorted(found)
    if drop_smallest and result:
        result = result[1:]
    return result


def plane_disparities(config: StereoVoxelNetConfig) -> tuple[int, ...]:
    """The shift (feature columns) of every cost-volume plane, in channel order.

    `voxel`: 0 followed by D_vox; `full` / `even` / `eveneven`: 0, s, 2s, ... for s = 1 / 2 / 4, 48 / 24 / 12 planes.

    Raises:
        ValueError: when a shift leaves no overlap between the left and right feature maps.
    """
    if config.cost_volume == "voxel":
        planes = (0, *voxel_disparities(config.fx_px, config.baseline_m, config.voxel_size_m, config.alpha,
                                        config.z_min_m, config.z_max_m, config.max_disparity_px,
                                        config.drop_smallest))
    else:
        step = _ABLATION_STEP[config.cost_volume]
        planes = tuple(range(0, _ABLATION_PLANES, step))
    if max(planes) >= config.feature_width:
        raise ValueError(f"disparity {max(planes)} (feature columns) is not below the feature width "
                         f"{config.feature_width}; use a wider input or a farther ROI")
    return planes
