"""`simnav render`: one frame through the robot's eyes, its ground truth, optionally scored perception backends.

It lives above sim/ and perception/ because it joins the two: sim renders the frame and its truth, the backends
perceive it, perception.metrics scores them.
"""

from __future__ import annotations

import io
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from PIL import Image

from simnav.config import SimnavConfig, save_config
from simnav.io import check_replaceable, replaced_output_dir
from simnav.perception.base import Perceiver
from simnav.perception.factory import check_backend, make_perceiver
from simnav.perception.metrics import LevelMetrics, evaluate_pyramid
from simnav.sim.occupancy import geometry_occupancy, visible_occupancy
from simnav.sim.preview import comparison_top_view, compose_preview
from simnav.sim.scene import open_scene
from simnav.types import Pose2D, StereoFrame
from simnav.voxels import OccupancyPyramid

#: What a render writes; its folder holds these and nothing else (it is replaced whole).
SNAPSHOT_FILES = ("left.png", "right.png", "depth.npy", "occupancy.npz", "preview.png", "config.yaml")


def save_png(path: Path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 RGB image as PNG."""
    Image.fromarray(rgb).save(path, format="PNG")


def pyramid_arrays(pyramid: OccupancyPyramid, prefix: str, threshold: float = 0.5) -> dict[str, np.ndarray]:
    """Name each level's grid for an npz file: `<prefix>_8` ... `<prefix>_64` (uint8 0/1, indexed [ix, iy, iz])."""
    return {f"{prefix}_{grid.shape[0]}": (grid >= threshold).astype(np.uint8) for grid in pyramid.probabilities}


@dataclass(frozen=True)
class PerceivedFrame:
    """One perception backend's occupancy of the rendered frame, scored against the visible ground truth.

    Attributes:
        backend: the backend's name (a built-in one, or the name a plug-in perceiver gives itself).
        pyramid: its occupancy, every level decoded (camera frame, the config's ROI).
        metrics: IoU and Chamfer distance per level against the visible occupancy, coarse to fine.
        milliseconds: wall time of its one `infer` call (ms), first-call warm-up included (a trial's per-tick
            figures are the ones to quote).
    """

    backend: str
    pyramid: OccupancyPyramid
    metrics: list[LevelMetrics]
    milliseconds: float


def perceive(frame: StereoFrame, visible: OccupancyPyramid, perceiver: Perceiver, threshold: float) -> PerceivedFrame:
    """Run `perceiver` on `frame` (every level) and score it against `visible`, occupied at `threshold`."""
    start = time.perf_counter()
    pyramid, _ = perceiver.infer(frame)
    milliseconds = (time.perf_counter() - start) * 1e3
    return PerceivedFrame(perceiver.name, pyramid, evaluate_pyramid(pyramid, visible, threshold), milliseconds)


def render_snapshot(world: str, out_dir: Path | str, cfg: SimnavConfig, pose: Pose2D | None = None,
                    backends: Sequence[str] = ()) -> tuple[list[Path], list[PerceivedFrame]]:
    """Render one stereo frame with its ground truth, optionally run perception backends on it, write it all.

    Writes `left.png`, `right.png`, `depth.npy` (float32 z-depth of the left eye, m), `occupancy.npz` (the
    visible and geometry pyramids, arrays `visible_8` ... `visible_64` and `geometry_8` ... plus the ROI as
    `roi_min_m`, `voxel_size_m`, and for each backend `<backend>_8` ... `<backend>_64` thresholded at
    `costmap.occupancy_threshold`), `preview.png` (left | right | depth | occupancy from above | one tile per
    backend: found, missed and phantom voxels from above) and `config.yaml`. Nothing is written unless everything
    succeeds: the folder is built aside and replaces `out_dir` whole, so it never mixes two renders.

    Args:
        world: a world source, e.g. "office", "barn:1", "random:corridor:3".
        out_dir: output folder: new, or one an earlier render wrote (replaced whole).
        cfg: resolved configuration.
        pose: robot pose in the world frame; the world's start when None.
        backends: perception backends to run on the frame (e.g. "sgbm", "stereovoxelnet", a plug-in spec).

    Returns:
        The paths written, and what each backend perceived.

    Raises:
        ConfigError: an unknown backend, a plug-in that cannot be built, a network checkpoint that does not fit
            the camera or ROI, or an `out_dir` holding other files (checked before anything is rendered or
            written).
        PluginError: a plug-in's infer failed (nothing is written).
    """
    check_replaceable(out_dir, SNAPSHOT_FILES, "render")
    backends = list(dict.fromkeys(backends))  # a backend named twice runs once
    for backend in backends:
        check_backend(backend)
    perceivers = [make_perceiver(replace(cfg, perception=replace(cfg.perception, backend=b))) for b in backends]
    spec_grid = cfg.occupancy.grid()
    with open_scene(world, cfg, pose) as scene:
        cfg = scene.config  # camera.renderer resolved: the saved config names the renderer that drew the images
        frame = scene.render()
        visible = visible_occupancy(frame, spec_grid)
        geometry = geometry_occupancy(scene.world, frame.world_T_cam, spec_grid)
    perceived = [perceive(frame, visible, perceiver, cfg.costmap.occupancy_threshold) for perceiver in perceivers]
    height = frame.left_rgb.shape[0]
    tiles = [(comparison_top_view(p.pyramid, visible, height, cfg.costmap.occupancy_threshold),
              f"{p.backend}: IoU {p.metrics[-1].iou:.2f}") for p in perceived]
    preview = compose_preview(frame.left_rgb, frame.right_rgb, frame.depth_m, min(frame.camera.far_m, 10.0),
                              visible, geometry, tiles)
    with replaced_output_dir(out_dir) as staging:
        save_png(staging / "left.png", frame.left_rgb)
        save_png(staging / "right.png", frame.right_rgb)
        np.save(staging / "depth.npy", frame.depth_m.astype(np.float32))
        buffer = io.BytesIO()
        backend_arrays = {}
        for p in perceived:
            backend_arrays.update(pyramid_arrays(p.pyramid, p.backend, cfg.costmap.occupancy_threshold))
        np.savez_compressed(buffer, **pyramid_arrays(visible, "visible"), **pyramid_arrays(geometry, "geometry"),
                            **backend_arrays, roi_min_m=spec_grid.min_m,
                            voxel_size_m=np.float64(spec_grid.voxel_size_m))
        (staging / "occupancy.npz").write_bytes(buffer.getvalue())
        save_png(staging / "preview.png", preview)
        save_config(cfg, staging / "config.yaml")
    return [Path(out_dir) / name for name in SNAPSHOT_FILES], perceived
