"""Small, fast worlds and configs for closed-loop tests."""

from simnav.sim.world_spec import ObstacleSpec, SurfaceSpec, WorldSpec
from simnav.types import Pose2D

# A small camera keeps each render to a few milliseconds; the shipped network is made for the full-size camera,
# so these configs perceive with SGBM unless a test says otherwise.
FAST = ["camera.width_px=160", "camera.height_px=96", "camera.fx_px=67", "camera.fy_px=67",
        "occupancy.n_voxels=32", "occupancy.voxel_size_m=0.2", "occupancy.y_min_m=-6.2", "occupancy.x_min_m=-3.2",
        "world.texture_px=64", "trial.progress=false", "sensor.noise_std=0", "perception.backend=sgbm"]


def wall_world(wall_x_m: float = 2.0, goal_x_m: float = 5.0, timeout_s: float = 20.0) -> WorldSpec:
    """The robot at the origin facing +x, a wall across the way at `wall_x_m`, the goal behind it."""
    wall = ObstacleSpec(name="wall", shape="box", position_m=(wall_x_m + 0.1, 0.0, 0.5), size_m=(0.2, 4.0, 1.0),
                        surface=SurfaceSpec(pattern="brick", colors=((0.6, 0.3, 0.2), (0.8, 0.8, 0.75))))
    return WorldSpec(name="wall", obstacles=(wall,), ground=SurfaceSpec(), start=Pose2D(0.0, 0.0, 0.0),
                     goal_xy=(goal_x_m, 0.0), goal_tolerance_m=0.5, timeout_s=timeout_s,
                     bounds_xy=(-2.0, -3.0, goal_x_m + 1.0, 3.0))


def open_world(goal_x_m: float = 3.0, timeout_s: float = 20.0) -> WorldSpec:
    """Nothing but a post off to the side; the goal straight ahead."""
    post = ObstacleSpec(name="post", shape="cylinder", position_m=(1.5, 2.0, 0.5), radius_m=0.2, height_m=1.0)
    return WorldSpec(name="open", obstacles=(post,), ground=SurfaceSpec(), start=Pose2D(0.0, 0.0, 0.0),
                     goal_xy=(goal_x_m, 0.0), goal_tolerance_m=0.4, timeout_s=timeout_s,
                     bounds_xy=(-2.0, -3.0, goal_x_m + 1.0, 3.0))
