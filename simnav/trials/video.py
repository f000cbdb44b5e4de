"""`trial.mp4`: left image | the agent's costmap | a top-down view of the ground truth with the robot."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from simnav.types import Pose2D


class TrialVideo:
    """Writes one video frame per control tick."""

    def __init__(self, path: Path, fps: float, obstacles: np.ndarray,
                 extent: tuple[float, float, float, float], panel_px: int = 256) -> None:
        self.path = Path(path)
        self.fps = fps
        self.panel_px = panel_px
        self.extent = extent
        base = np.where(obstacles, 40, 235).astype(np.uint8)[::-1]  # image rows go down, world y goes up
        self.map_rgb = np.repeat(base[:, :, None], 3, axis=2)
        self.trail: list[tuple[float, float]] = []
        self._writer: cv2.VideoWriter | None = None
        self._size = (0, 0)

    def _map_pixel(self, x: float, y: float) -> tuple[int, int]:
        xmin, xmax, ymin, ymax = self.extent
        h, w = self.map_rgb.shape[:2]
        return int((x - xmin) / (xmax - xmin) * w), int((ymax - y) / (ymax - ymin) * h)

    def _top_view(self, pose: Pose2D) -> np.ndarray:
        view = self.map_rgb.copy()
        self.trail.append((pose.x_m, pose.y_m))
        points = np.array([self._map_pixel(x, y) for x, y in self.trail], dtype=np.int32)
        cv2.polylines(view, [points], False, (30, 110, 220), 1)
        u, v = self._map_pixel(pose.x_m, pose.y_m)
        tip = self._map_pixel(pose.x_m + 0.5 * np.cos(pose.yaw_rad), pose.y_m + 0.5 * np.sin(pose.yaw_rad))
        cv2.circle(view, (u, v), 3, (220, 40, 40), -1)
        cv2.line(view, (u, v), tip, (220, 40, 40), 1)
        return view

    def _fit(self, image: np.ndarray) -> np.ndarray:
        h, w = image.shape[:2]
        scale = self.panel_px / h
        return cv2.resize(image, (max(1, int(round(w * scale))), self.panel_px), interpolation=cv2.INTER_NEAREST)

    def add(self, left_rgb: np.ndarray, costmap_rgb: np.ndarray | None, pose: Pose2D) -> None:
        """Append the panels of one tick."""
        panels = [self._fit(left_rgb)]
        if costmap_rgb is not None:
            panels.append(self._fit(costmap_rgb))
        panels.append(self._fit(self._top_view(pose)))
        frame = np.concatenate(panels, axis=1)
        if self._writer is None:
            self._size = (frame.shape[1], frame.shape[0])
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, self._size)
        elif (frame.shape[1], frame.shape[0]) != self._size:
            frame = cv2.resize(frame, self._size)
        self._writer.write(np.ascontiguousarray(frame[:, :, ::-1]))

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.release()
