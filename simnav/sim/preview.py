"""Preview images: what the robot sees, side by side, for a user to check a world at a glance."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from simnav.voxels import OccupancyPyramid


def colorize_depth(depth_m: np.ndarray, max_depth_m: float) -> np.ndarray:
    """Map a z-depth image (H, W) in metres to an RGB uint8 image; near is bright, far and empty are dark."""
    scaled = np.clip(depth_m / max_depth_m, 0.0, 1.0)
    grey = (255 * (1.0 - scaled)).astype(np.uint8)
    rgb = cv2.applyColorMap(grey, cv2.COLORMAP_INFERNO)[:, :, ::-1]
    return np.ascontiguousarray(rgb)


def occupancy_top_view(visible: OccupancyPyramid, geometry: OccupancyPyramid | None, size_px: int) -> np.ndarray:
    """A bird's-eye view of the finest occupancy grid, (size_px, size_px, 3) uint8.

    The camera looks up the image: forward (camera z) is up, camera x is right, the camera sits at the bottom
    centre. Each cell is occupied if any voxel of its column (all camera y) is. Visible occupancy is white;
    geometry occupancy the camera cannot see is dim red.
    """
    image = np.full((visible.spec.n_voxels, visible.spec.n_voxels, 3), 24, dtype=np.uint8)
    if geometry is not None:
        image[geometry.finest_binary().any(axis=1)] = (110, 30, 30)
    image[visible.finest_binary().any(axis=1)] = (255, 255, 255)
    return _to_picture(image, size_px)


def comparison_top_view(predicted: OccupancyPyramid, truth: OccupancyPyramid, size_px: int,
                        threshold: float = 0.5) -> np.ndarray:
    """A bird's-eye view of a prediction against the truth on the finest grid, (size_px, size_px, 3) uint8.

    Same orientation as `occupancy_top_view`, columns collapsed over camera y the same way: white where both are
    occupied (found), red where only the truth is (missed), cyan where only the prediction is (phantom). A predicted
    voxel is occupied at or above `threshold`.
    """
    pred = predicted.binary(predicted.max_level, threshold).any(axis=1)
    true = truth.finest_binary().any(axis=1)
    image = np.full((truth.spec.n_voxels, truth.spec.n_voxels, 3), 24, dtype=np.uint8)
    image[true & ~pred] = (230, 40, 40)
    image[pred & ~true] = (40, 200, 230)
    image[pred & true] = (255, 255, 255)
    return _to_picture(image, size_px)


def _to_picture(image: np.ndarray, size_px: int) -> np.ndarray:
    """Grid-indexed [ix, iz] colours to a picture with forward up, scaled to size_px, the camera marked."""
    # grid rows are [ix, iz]; the picture wants rows = forward (far at the top), columns = x.
    image = np.ascontiguousarray(np.transpose(image, (1, 0, 2))[::-1])
    image = cv2.resize(image, (size_px, size_px), interpolation=cv2.INTER_NEAREST)
    centre = size_px // 2
    cv2.drawMarker(image, (centre, size_px - 4), (80, 200, 255), cv2.MARKER_TRIANGLE_UP, 10, 2)
    return image


def compose_preview(left: np.ndarray, right: np.ndarray, depth_m: np.ndarray, max_depth_m: float,
                    visible: OccupancyPyramid, geometry: OccupancyPyramid | None,
                    extra: Sequence[tuple[np.ndarray, str]] = ()) -> np.ndarray:
    """Tile left | right | depth | occupancy from above | any extra (tile, caption) pairs into one RGB uint8 image.

    Extra tiles must be as tall as the images (e.g. `comparison_top_view` at that size).
    """
    h = left.shape[0]
    tiles = [left, right, colorize_depth(depth_m, max_depth_m), occupancy_top_view(visible, geometry, h)]
    captions = ["left", "right", f"depth (0-{max_depth_m:g} m)", "occupancy, top view"]
    tiles += [tile for tile, _ in extra]
    captions += [caption for _, caption in extra]
    labelled = []
    for tile, caption in zip(tiles, captions, strict=True):
        tile = np.ascontiguousarray(tile.copy())
        cv2.putText(tile, caption, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(tile, caption, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
        labelled.append(tile)
    gap = np.full((h, 4, 3), 255, dtype=np.uint8)
    parts: list[np.ndarray] = []
    for tile in labelled:
        parts.extend([tile, gap])
    return np.concatenate(parts[:-1], axis=1)
