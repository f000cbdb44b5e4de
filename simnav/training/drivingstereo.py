"""The public DrivingStereo layout, with occupancy ground truth made from its disparity maps as the paper does.

The paper's recipe (StereoVoxelNet `VoxelDSDataset`, docs/references.md [SVN code]):
1. left/right images (JPG, RGB) and the disparity PNG (uint16 / 256 = px) of each list-file line;
2. crop the bottom-right 880x400 window (w - 880, h - 400, w, h); narrower images are right-padded with zeros to
   880 after normalisation. No resize, and the intrinsics are *not* adjusted for the crop (c_u stays 455.689);
3. depth z = f b / d for every valid (d > 0) pixel;
4. back-projection: x = (u - c_u) z / f_u + b, y = (v - c_v) z / f_v, z (camera optical frame, y down).
   Quirk: the + b (0.54 m) x-shift comes from pseudo-LiDAR code; the paper's visualisation uses 0 instead. It is
   kept by default (`x_shift_m=None` means + baseline) so a model trained here matches the paper's; pass 0.0 for
   a grid centred on the left camera;
5. ROI, inclusive: x in [-16, 16], y in [-31, 1], z in [0, 32] m, no ground removal;
6. per level g in (8, 16, 32, 64): voxel vs = 32 / g, idx = floor(p / vs) + (int(16 / vs), int(31 / vs), 0).

Two voxelisations are offered:
- "paper" (default): step 6 per level, as the paper trains. Quirk: `int(31 / vs)` truncates, so the levels are not
  nested: 64^3 and 32^3 span y in [-31, 1), 16^3 spans [-30, 2) and 8^3 [-28, 4) m. Deviations, both for points
  the paper mishandles: points whose index falls outside [0, g) are dropped here, whereas numpy wraps the paper's
  negative indices to the far side (y < -28 m at 8^3) and an index of g (a point exactly at x = 16 or z = 32 m)
  makes its try/except return fewer levels;
- "maxpool": the 64^3 grid of 0.5 m voxels over x in [-16, 16), y in [-31, 1), z in [0, 32) (the paper's 64^3
  grid), coarser levels max-pooled from it, so the levels nest exactly (the convention of simnav.voxels).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from simnav.data.layout import DISPARITY_SCALE, DatasetError, read_list_file
from simnav.perception.stereovoxelnet.network import normalize_images
from simnav.voxels import OccupancyPyramid, VoxelGridSpec, voxelize_points

log = logging.getLogger(__name__)

CROP_WIDTH_PX = 880
CROP_HEIGHT_PX = 400
LEVEL_SIZES = (8, 16, 32, 64)
GRID_EXTENT_M = 32.0


@dataclass(frozen=True)
class DrivingStereoCamera:
    """DrivingStereo half-size intrinsics (the paper's constants) and its GT region of interest.

    Attributes:
        fx_px: focal length along u (px).
        fy_px: focal length along v (px).
        cx_px: principal point u (px), not adjusted for the crop (as the paper).
        cy_px: principal point v (px).
        baseline_m: stereo baseline (m).
        roi_min_m: (x, y, z) lower ROI bounds, inclusive (m, camera optical frame).
        roi_max_m: (x, y, z) upper ROI bounds, inclusive (m).
    """

    fx_px: float = 1003.556
    fy_px: float = 1003.556
    cx_px: float = 455.689
    cy_px: float = 197.6634
    baseline_m: float = 0.54
    roi_min_m: tuple[float, float, float] = (-16.0, -31.0, 0.0)
    roi_max_m: tuple[float, float, float] = (16.0, 1.0, 32.0)


def crop_bottom_right(array: np.ndarray, width_px: int = CROP_WIDTH_PX, height_px: int = CROP_HEIGHT_PX
                      ) -> tuple[np.ndarray, int, int]:
    """The bottom-right `width_px` x `height_px` window of an (H, W, ...) array.

    Returns:
        (window, right_pad, top_pad): a narrower or shorter input keeps its full extent; the pads say how many
        zero columns (right) and rows (top) the caller adds to reach the crop size.
    """
    h, w = array.shape[:2]
    window = array[max(h - height_px, 0):, max(w - width_px, 0):]
    return window, max(width_px - w, 0), max(height_px - h, 0)


def disparity_to_points(disparity_px: np.ndarray, camera: DrivingStereoCamera = DrivingStereoCamera(),
                        x_shift_m: float | None = None) -> np.ndarray:
    """Back-project a disparity map into camera-frame points, ROI-filtered (paper steps 3-5).

    Args:
        disparity_px: (H, W) disparity (px) of the cropped left image; <= 0 is invalid. Pixel (v, u) of the crop
            uses the uncropped principal point, as the paper does.
        camera: intrinsics, baseline and ROI.
        x_shift_m: added to every x (m); None = + baseline (the paper's quirk).

    Returns:
        (N, 3) float64 points (m) inside the inclusive ROI, optical frame (x right, y down, z forward).
    """
    d = np.asarray(disparity_px, dtype=np.float64)
    v, u = np.nonzero(d > 0)
    z = camera.fx_px * camera.baseline_m / d[v, u]
    shift = camera.baseline_m if x_shift_m is None else x_shift_m
    x = (u - camera.cx_px) * z / camera.fx_px + shift
    y = (v - camera.cy_px) * z / camera.fy_px
    points = np.stack([x, y, z], axis=1)
    lo, hi = np.array(camera.roi_min_m), np.array(camera.roi_max_m)
    return points[np.all((points >= lo) & (points <= hi), axis=1)]


def paper_level_offsets(g: int, camera: DrivingStereoCamera = DrivingStereoCamera()) -> tuple[int, int, int]:
    """The paper's per-level index offsets (int(16 / vs), int(31 / vs), 0) for a g^3 level (vs = 32 / g)."""
    vs = GRID_EXTENT_M / g
    return int(-camera.roi_min_m[0] / vs), int(-camera.roi_min_m[1] / vs), int(-camera.roi_min_m[2] / vs)


def voxelize_paper(points: np.ndarray, camera: DrivingStereoCamera = DrivingStereoCamera(),
                   levels: tuple[int, ...] = LEVEL_SIZES) -> tuple[np.ndarray, ...]:
    """The paper's per-level voxelisation (step 6): one independent (g, g, g) bool grid per level, coarse to fine.

    Points whose index falls outside [0, g) are dropped (see the module docstring for what the paper does).
    """
    grids = []
    for g in levels:
        vs = GRID_EXTENT_M / g
        idx = np.floor(points / vs).astype(np.int64) + np.array(paper_level_offsets(g, camera))
        idx = idx[np.all((idx >= 0) & (idx < g), axis=1)]
        grid = np.zeros((g, g, g), dtype=bool)
        grid[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        grids.append(grid)
    return tuple(grids)


def maxpool_grid_spec(camera: DrivingStereoCamera = DrivingStereoCamera(), n_voxels: int = 64) -> VoxelGridSpec:
    """The nested-pyramid grid: n^3 voxels of 32/n m from the ROI's lower corner (the paper's 64^3 grid)."""
    return VoxelGridSpec(n_voxels, GRID_EXTENT_M / n_voxels, *camera.roi_min_m)


def voxelize_maxpool(points: np.ndarray, camera: DrivingStereoCamera = DrivingStereoCamera(),
                     n_voxels: int = 64) -> tuple[np.ndarray, ...]:
    """The consistent variant: the finest grid voxelised once, coarser levels max-pooled (bool grids)."""
    spec = maxpool_grid_spec(camera, n_voxels)
    pyramid = OccupancyPyramid.from_finest(voxelize_points(points, spec), spec)
    return tuple(g >= 0.5 for g in pyramid.probabilities)


def _read_image(path: Path, flags: int) -> np.ndarray:
    if not path.is_file():
        raise DatasetError(f"{path}: missing")
    data = np.fromfile(path, dtype=np.uint8)
    img = cv2.imdecode(data, flags) if data.size else None
    if img is None:
        raise DatasetError(f"{path}: not a readable image (corrupted or truncated)")
    return img


class DrivingStereoDataset(Dataset):
    """DrivingStereo frames with the paper's occupancy ground truth.

    Items are dicts like SimStereoDataset's: "id" (the left path of the list line), "left"/"right" (3, 400, 880)
    normalised float tensors (zero-padded on the right / top when smaller), "voxel_grid" (4 float32 tensors
    (g, g, g), coarse to fine, [ix, iy, iz]), "disparity" (400, 880) float32 px, "right_pad", "top_pad".
    """

    def __init__(self, root: Path | str, list_file: Path | str, voxelization: str = "paper",
                 x_shift_m: float | None = None, camera: DrivingStereoCamera = DrivingStereoCamera(),
                 on_error: str = "raise") -> None:
        """Open a DrivingStereo folder.

        Args:
            root: the folder the list file's paths are relative to.
            list_file: lines `left right disparity` (relative paths); relative to `root` unless absolute.
            voxelization: "paper" (independent per level) or "maxpool" (nested); see the module docstring.
            x_shift_m: x-shift of the back-projected points (m); None = + baseline, the paper's quirk.
            camera: intrinsics, baseline and ROI.
            on_error: "raise" or "skip" (serve the next good frame, remembered in `bad_samples`).

        Raises:
            DatasetError: missing list file, malformed line, unknown option.
        """
        if voxelization not in ("paper", "maxpool"):
            raise DatasetError(f"voxelization {voxelization!r}: choose paper or maxpool")
        if on_error not in ("raise", "skip"):
            raise DatasetError(f"on_error {on_error!r}: choose raise or skip")
        self.root = Path(root)
        path = Path(list_file)
        path = path if path.is_absolute() or path.is_file() else self.root / path
        rows = read_list_file(path)
        for number, row in enumerate(rows, start=1):
            if len(row) < 3:
                raise DatasetError(f"{path}:{number}: expected `left right disparity` paths, got {' '.join(row)!r}")
        if not rows:
            raise DatasetError(f"{path}: no frames listed")
        self.rows = [tuple(r[:3]) for r in rows]
        self.voxelization = voxelization
        self.x_shift_m = x_shift_m
        self.camera = camera
        self.on_error = on_error
        self.bad_samples: dict[str, str] = {}

    def __len__(self) -> int:
        return len(self.rows)

    def load(self, index: int) -> dict[str, Any]:
        """Read and process frame `index` (no skipping). Raises DatasetError naming the bad file."""
        left_rel, right_rel, disp_rel = self.rows[index]
        left = cv2.cvtColor(_read_image(self.root / left_rel, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        right = cv2.cvtColor(_read_image(self.root / right_rel, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        disp_raw = _read_image(self.root / disp_rel, cv2.IMREAD_UNCHANGED)
        if disp_raw.ndim != 2 or disp_raw.dtype != np.uint16:
            raise DatasetError(f"{self.root / disp_rel}: expected a 16-bit disparity PNG, got {disp_raw.dtype} "
                               f"{disp_raw.shape}")
        if left.shape != right.shape or left.shape[:2] != disp_raw.shape:
            raise DatasetError(f"{self.root / left_rel}: left {left.shape[:2]}, right {right.shape[:2]} and "
                               f"disparity {disp_raw.shape} sizes differ")
        disparity = disp_raw.astype(np.float32) / DISPARITY_SCALE
        left_c, right_pad, top_pad = crop_bottom_right(left)
        right_c, _, _ = crop_bottom_right(right)
        disp_c, _, _ = crop_bottom_right(disparity)
        points = disparity_to_points(disp_c, self.camera, self.x_shift_m)
        grids = (voxelize_paper(points, self.camera) if self.voxelization == "paper"
                 else voxelize_maxpool(points, self.camera))
        pad = (0, right_pad, top_pad, 0)  # torch pad order: last dim (left, right), then rows (top, bottom)
        return {
            "id": left_rel,
            "left": torch.nn.functional.pad(normalize_images(left_c)[0], pad),
            "right": torch.nn.functional.pad(normalize_images(right_c)[0], pad),
            "disparity": torch.nn.functional.pad(torch.from_numpy(np.ascontiguousarray(disp_c)), pad),
            "voxel_grid": [torch.from_numpy(g.astype(np.float32)) for g in grids],
            "right_pad": right_pad,
            "top_pad": top_pad,
        }

    def __getitem__(self, index: int) -> dict[str, Any]:
        if self.on_error == "raise":
            return self.load(index)
        for step in range(len(self.rows)):
            k = (index + step) % len(self.rows)
            key = self.rows[k][0]
            if key in self.bad_samples:
                continue
            try:
                return self.load(k)
            except DatasetError as exc:
                self.bad_samples[key] = str(exc)
                log.warning("skipping bad DrivingStereo frame %s: %s", key, exc)
        raise DatasetError(f"{self.root}: every listed frame is bad; first: {next(iter(self.bad_samples.values()))}")
