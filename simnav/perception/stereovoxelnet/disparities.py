"""Disparity planes of the cost volume: D_vox (Algorithm 1 of the paper, as the released code computes it).

All disparities here are shifts in feature columns (1/4 of the input resolution): integers, as upstream, except
for the `subpixel` cost volume, whose planes fall on quarter columns.

Why `subpixel`: Algorithm 1 rounds each depth slab's disparity to a whole feature column. For DrivingStereo
(f*b = 542 px m) that keeps 11 distinct planes over the ROI; for a small-baseline rig at a low input resolution
most slabs round to the same few columns. The `sim` preset (94 px x 0.12 m at 224 px wide: 2.82 / z columns)
keeps planes 1 and 2 for everything from 1.3 m to the ROI's far end at 6.4 m (beyond 5.6 m even those round to
0), and five planes (3 to 28 columns) for the first metre. Quarter-column steps keep one plane per depth slab down
to a quarter column of difference: 15 planes for `sim`, nine of them between 1.1 and 5.7 m.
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


#: Resolution of the `subpixel` planes (feature columns).
SUBPIXEL_STEP = 0.25


def subpixel_disparities(fx_px: float, baseline_m: float, voxel_size_m: float, alpha: int, z_min_m: float,
                         z_max_m: float, max_disparity_px: float = 192.0,
                         step: float = SUBPIXEL_STEP) -> list[float]:
    """D_vox at sub-column resolution: the depth slabs of `voxel_disparities`, rounded to multiples of `step`.

    Same depths and the same `max_disparity_px` cut as Algorithm 1; each disparity d = f*b/z / 4 (feature
    columns) is rounded to the nearest multiple of `step` instead of to a whole column, de-duplicated and
    sorted; one that rounds to 0 is dropped (plane 0 is always added).

    Returns:
        Sorted distinct positive disparities (feature columns, multiples of `step`); the `sim` preset gives
        [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 3.25, 4.0, 5.75, 9.5, 28.25].
    """
    c = fx_px * baseline_m
    found: set[float] = set()
    for z in np.arange(z_min_m + voxel_size_m, z_max_m, alpha * voxel_size_m):
        d = c / float(z)
        if d > max_disparity_px:
            continue
        q = round(d / FEATURE_STRIDE / step) * step
        if q > 0:
            found.add(float(q))
    return sorted(found)


def plane_disparities(config: StereoVoxelNetConfig) -> tuple[float, ...]:
    """The shift (feature columns) of every cost-volume plane, in channel order.

    `voxel`: 0 followed by D_vox (whole columns); `subpixel`: 0 followed by `subpixel_disparities` (quarter
    columns); `full` / `even` / `eveneven`: 0, s, 2s, ... for s = 1 / 2 / 4, 48 / 24 / 12 planes.

    Raises:
        ValueError: when a shift leaves no overlap between the left and right feature maps.
    """
    if config.cost_volume == "voxel":
        planes = (0, *voxel_disparities(config.fx_px, config.baseline_m, config.voxel_size_m, config.alpha,
                                        config.z_min_m, config.z_max_m, config.max_disparity_px,
                                        config.drop_smallest))
    elif config.cost_volume == "subpixel":
        found = subpixel_disparities(config.fx_px, config.baseline_m, config.voxel_size_m, config.alpha,
                                     config.z_min_m, config.z_max_m, config.max_disparity_px)
        planes = (0, *(found[1:] if config.drop_smallest else found))
    else:
        step = _ABLATION_STEP[config.cost_volume]
        planes = tuple(range(0, _ABLATION_PLANES, step))
    if max(planes) >= config.feature_width:
        raise ValueError(f"disparity {max(planes)} (feature columns) is not below the feature width "
                         f"{config.feature_width}; use a wider input or a farther ROI")
    return planes
