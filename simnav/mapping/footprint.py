"""The robot's rectangular footprint as sample points, and its placement at many poses at once.

The footprint is centred on the robot origin (robot frame: x forward, y left). Collision and cost checks look the
cost grid up at these points: a dense ring on the outline (spacing no more than a cell, so an obstacle cell cannot
slip between two outline samples) plus a sparse interior lattice (so an obstacle that appears inside the footprint,
e.g. one first seen at close range, is noticed too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Footprint:
    """A padded rectangle sampled as points in the robot frame.

    Attributes:
        length_m: extent along robot x, padding included (m).
        width_m: extent along robot y, padding included (m).
        points: (P, 2) float64 sample points in the robot frame (m); the outline ring first, then the interior.
        n_outline: how many of `points` lie on the outline.
    """

    length_m: float
    width_m: float
    points: np.ndarray
    n_outline: int

    @classmethod
    def rectangle(cls, length_m: float, width_m: float, padding_m: float = 0.0, spacing_m: float = 0.05,
                  interior_spacing_m: float = 0.1) -> Footprint:
        """Sample a rectangle centred on the robot origin.

        Args:
            length_m: unpadded extent along robot x (m).
            width_m: unpadded extent along robot y (m).
            padding_m: margin added on every side (m), like costmap_2d's footprint_padding.
            spacing_m: largest gap between outline samples (m); use at most the cost grid's resolution.
            interior_spacing_m: largest gap of the interior lattice (m).

        Returns:
            The sampled footprint.
        """
        if length_m <= 0 or width_m <= 0 or spacing_m <= 0 or interior_spacing_m <= 0:
            raise ValueError("footprint sizes and spacings must be positive")
        length = length_m + 2 * padding_m
        width = width_m + 2 * padding_m
        hx, hy = length / 2, width / 2
        nx = max(1, math.ceil(length / spacing_m))
        ny = max(1, math.ceil(width / spacing_m))
        # Walk the four edges counter-clockwise; each edge excludes its end corner so corners appear once.
        tx = np.arange(nx) / nx
        ty = np.arange(ny) / ny
        bottom = np.stack([-hx + length * tx, np.full(nx, -hy)], axis=1)
        right = np.stack([np.full(ny, hx), -hy + width * ty], axis=1)
        top = np.stack([hx - length * tx, np.full(nx, hy)], axis=1)
        left = np.stack([np.full(ny, -hx), hy - width * ty], axis=1)
        outline = np.concatenate([bottom, right, top, left])
        ix = max(1, math.ceil(length / interior_spacing_m))
        iy = max(1, math.ceil(width / interior_spacing_m))
        # Interior lattice strictly inside the outline (cell centres of an ix x iy subdivision).
        gx = -hx + (np.arange(ix) + 0.5) * length / ix
        gy = -hy + (np.arange(iy) + 0.5) * width / iy
        inner = np.stack(np.meshgrid(gx, gy, indexing="ij"), axis=-1).reshape(-1, 2)
        return cls(length_m=length, width_m=width, points=np.concatenate([outline, inner]), n_outline=len(outline))

    @property
    def inscribed_radius_m(self) -> float:
        """Radius of the largest circle inside the footprint about its centre (m)."""
        return min(self.length_m, self.width_m) / 2

    @property
    def circumscribed_radius_m(self) -> float:
        """Radius of the smallest circle about the centre that holds the footprint (m)."""
        return math.hypot(self.length_m, self.width_m) / 2

    def place(self, poses: np.ndarray) -> np.ndarray:
        """Footprint sample points at many poses.

        Args:
            poses: (..., 3) poses (x_m, y_m, yaw_rad) in the world frame.

        Returns:
            (..., P, 2) float32 world-frame points (m); float32 halves the memory traffic of the batched lookup.
        """
        poses = np.asarray(poses)
        c = np.cos(poses[..., 2]).astype(np.float32)[..., None]
        s = np.sin(poses[..., 2]).astype(np.float32)[..., None]
        px = self.points[:, 0].astype(np.float32)
        py = self.points[:, 1].astype(np.float32)
        x = poses[..., 0].astype(np.float32)[..., None] + c * px - s * py
        y = poses[..., 1].astype(np.float32)[..., None] + s * px + c * py
        return np.stack([x, y], axis=-1)
