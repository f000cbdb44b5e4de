"""`simnav render`: look at a world through the robot's eyes and write what it sees."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

from simnav.config import SimnavConfig, save_config
from simnav.io import atomic_output_dir
from simnav.sim.occupancy import geometry_occupancy, visible_occupancy
from simnav.sim.preview import compose_preview
from simnav.sim.scene import open_scene
from simnav.types import Pose2D
from simnav.voxels import OccupancyPyramid


def save_png(path: Path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 RGB image as PNG."""
    Image.fromarray(rgb).save(path, format="PNG")


def pyramid_arrays(pyramid: OccupancyPyramid, prefix: str) -> dict[str, np.ndarray]:
    """Name each level's grid for an npz file: `<prefix>_8` ... `<prefix>_64` (uint8 0/1, indexed [ix, iy, iz])."""
    return {f"{prefix}_{grid.shape[0]}": (grid >= 0.5).astype(np.uint8) for grid in pyramid.probabilities}


def render_snapshot(world: str, out_dir: Path | str, cfg: SimnavConfig, pose: Pose2D | None = None) -> list[Path]:
    """Render one stereo frame with its ground truth and write it to `out_dir`.

    Writes `left.png`, `right.png`, `depth.npy` (float32 z-depth of the left eye, m), `occupancy.npz` (the
    visible and geometry pyramids, arrays `visible_8` ... `visible_64` and `geometry_8` ... plus the ROI as
    `roi_min_m`, `voxel_size_m`), `preview.png` (left | right | depth | occupancy from above) and `config.yaml`.
    Nothing is written unless everything succeeds.

    Args:
        world: a world source, e.g. "office", "barn:1", "random:corridor:3".
        out_dir: output folder (created; existing files of the same names are replaced).
        cfg: resolved configuration.
        pose: robot pose in the world frame; the world's start when None.

    Returns:
        The paths written.
    """
    spec_grid = cfg.occupancy.grid()
    with open_scene(world, cfg, pose) as scene:
        frame = scene.render()
        visible = visible_occupancy(frame, spec_grid)
        geometry = geometry_occupancy(scene.world, frame.world_T_cam, spec_grid)
    preview = compose_preview(frame.left_rgb, frame.right_rgb, frame.depth_m, min(frame.camera.far_m, 10.0),
                              visible, geometry)
    names = ["left.png", "right.png", "depth.npy", "occupancy.npz", "preview.png", "config.yaml"]
    with atomic_output_dir(out_dir) as staging:
        save_png(staging / "left.png", frame.left_rgb)
        save_png(staging / "right.png", frame.right_rgb)
        np.save(staging / "depth.npy", frame.depth_m.astype(np.float32))
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **pyramid_arrays(visible, "visible"), **pyramid_arrays(geometry, "geometry"),
                            roi_min_m=spec_grid.min_m, voxel_size_m=np.float64(spec_grid.voxel_size_m))
        (staging / "occupancy.npz").write_bytes(buffer.getvalue())
        save_png(staging / "preview.png", preview)
        save_config(cfg, staging / "config.yaml")
    return [Path(out_dir) / name for name in names]
