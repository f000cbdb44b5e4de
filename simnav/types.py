"""Small frozen value types shared by every layer of simnav.

Frames (see also `simnav.voxels` for the voxel grid convention):
- world and robot frames: x forward, y left, z up (metres, radians);
- camera frame: OpenCV optical, x right, y down, z forward;
- `a_T_b` is a 4x4 homogeneous matrix that maps points from frame b into frame a.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Pose2D:
    """A planar pose in the world (or odometry) frame.

    Attributes:
        x_m: position along world x (m).
        y_m: position along world y (m).
        yaw_rad: heading about world z, counter-clockwise from +x (rad).
    """

    x_m: float
    y_m: float
    yaw_rad: float = 0.0

    def matrix(self, z_m: float = 0.0) -> np.ndarray:
        """Return world_T_robot as a (4, 4) float64 matrix, with the robot origin at height `z_m`."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array(
            [[c, -s, 0.0, self.x_m], [s, c, 0.0, self.y_m], [0.0, 0.0, 1.0, z_m], [0.0, 0.0, 0.0, 1.0]]
        )


@dataclass(frozen=True)
class Twist:
    """A planar velocity command or measurement in the robot frame.

    Attributes:
        v_mps: forward speed (m/s).
        w_radps: yaw rate, counter-clockwise positive (rad/s).
    """

    v_mps: float = 0.0
    w_radps: float = 0.0


@dataclass(frozen=True)
class CameraModel:
    """A rectified pinhole stereo pair: the right eye is the left eye moved `baseline_m` along camera +x.

    Pixel coordinates follow OpenCV: u to the right, v down, the centre of the top-left pixel at (0, 0).
    Disparity of a point at depth z (m) is `fx_px * baseline_m / z` pixels.
    """

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    baseline_m: float
    near_m: float
    far_m: float

    @property
    def K(self) -> np.ndarray:
        """The (3, 3) intrinsic matrix of the left (and right) eye."""
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])

    @property
    def hfov_rad(self) -> float:
        """Horizontal field of view (rad), edge to edge of the image."""
        return math.atan((self.cx_px + 0.5) / self.fx_px) + math.atan(
            (self.width_px - 0.5 - self.cx_px) / self.fx_px
        )

    def disparity_px(self, depth_m: np.ndarray | float) -> np.ndarray | float:
        """Disparity (px) of points at z-depth `depth_m` (m)."""
        return self.fx_px * self.baseline_m / depth_m

    def as_dict(self) -> dict[str, float | int]:
        """Plain-dict form, e.g. for storing in a checkpoint or a dataset index."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class StereoFrame:
    """One rendered stereo observation.

    Attributes:
        left_rgb: (H, W, 3) uint8 left image after the sensor model.
        right_rgb: (H, W, 3) uint8 right image after the sensor model.
        depth_m: (H, W) float32 metric z-depth of the left eye (m); `far_m` where nothing was hit.
        segmentation: (H, W) int32 pybullet body id per left pixel, -1 for background.
        camera: the intrinsics and baseline.
        world_T_cam: (4, 4) pose of the left optical frame in the world.
        robot_T_cam: (4, 4) pose of the left optical frame on the robot.
        time_s: simulated time of the render (s).
    """

    left_rgb: np.ndarray
    right_rgb: np.ndarray
    depth_m: np.ndarray
    segmentation: np.ndarray
    camera: CameraModel
    world_T_cam: np.ndarray
    robot_T_cam: np.ndarray
    time_s: float = 0.0


@dataclass(frozen=True)
class CollisionEvent:
    """The start of one contact between the robot and a body other than the ground.

    Attributes:
        time_s: simulated time at which the contact began (s).
        body_id: pybullet id of the other body.
        body_name: the other body's name in the world spec.
    """

    time_s: float
    body_id: int
    body_name: str


@dataclass(frozen=True)
class Odometry:
    """Robot state read from the simulator.

    Attributes:
        pose: planar pose in the world frame.
        twist: measured velocity in the robot frame.
        time_s: simulated time (s).
    """

    pose: Pose2D
    twist: Twist
    time_s: float


@dataclass(frozen=True)
class ComputeRecord:
    """What one perception call cost.

    Attributes:
        stage_ms: wall time per named stage (ms).
        macs: multiply-accumulates actually executed.
        active_voxels: active (computed) voxels per decoded level, coarse to fine.
        level: the finest octree level decoded (1 = 8^3 ... 4 = 64^3).
        pixels: image pixels that pixel-wise stages processed (back-projection and voxelisation of a depth map).
        pixel_disparities: cells of a stereo matcher's cost volume (pixels x disparities searched; SGBM).

    `macs`, `pixels` and `pixel_disparities` are the executed work that the `device` latency model turns into a
    simulated compute time (simnav.trials.device), the same on every host.
    """

    stage_ms: dict[str, float] = field(default_factory=dict)
    macs: int = 0
    active_voxels: tuple[int, ...] = ()
    level: int = 0
    pixels: int = 0
    pixel_disparities: int = 0

    @property
    def total_ms(self) -> float:
        """Sum of all stage times (ms)."""
        return float(sum(self.stage_ms.values()))


@dataclass(frozen=True)
class Lighting:
    """Directional lighting passed to pybullet's renderer (TinyRenderer and EGL).

    Attributes:
        direction: (3,) world-frame vector pointing from the scene towards the light.
        color: (3,) RGB light colour in [0, 1].
        ambient: ambient coefficient in [0, 1].
        diffuse: diffuse coefficient in [0, 1].
        specular: specular coefficient in [0, 1].
        shadows: whether the renderer casts shadows.
    """

    direction: tuple[float, float, float] = (0.4, -0.3, 1.0)
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.35
    specular: float = 0.05
    shadows: bool = False
