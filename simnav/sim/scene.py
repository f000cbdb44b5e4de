"""A simulated scene: one pybullet client with a world, the robot, its stereo rig and its collision monitor."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from simnav.config import SimnavConfig, replace
from simnav.errors import PoseError
from simnav.sim.client import connect, disconnect, resolve_renderer
from simnav.sim.contacts import CollisionMonitor, bodies_touching
from simnav.sim.eye_process import RightEyeProcess
from simnav.sim.robot import JackalRobot
from simnav.sim.sensor_model import SensorModel
from simnav.sim.stereo import StereoRig
from simnav.sim.world_builder import BuiltWorld, build_world
from simnav.sim.world_sources import resolve_world
from simnav.sim.world_spec import WorldSpec
from simnav.types import Pose2D, StereoFrame

# Independent random streams of one scene, split from its seed so that changing one consumer does not shift
# the numbers another one draws.
_STREAMS = ("world", "sensor", "spare")


@dataclass
class Scene:
    """Everything that lives in one physics client. Close it (or use it as a context manager) when done.

    `config` is the configuration the scene was opened with, `camera.renderer` resolved ("auto" replaced by the
    renderer it picked): save this one, so a rerun renders exactly the same way.
    """

    client: int
    config: SimnavConfig
    world: BuiltWorld
    robot: JackalRobot
    rig: StereoRig
    collisions: CollisionMonitor
    time_s: float = 0.0

    def render(self) -> StereoFrame:
        """Render the stereo pair from the robot's current pose at the current simulated time."""
        return self.rig.render(self.robot.world_T_robot(), self.time_s)

    def step(self) -> None:
        """Advance physics by one fixed timestep (1 / physics.rate_hz s): the robot's drive control, then the solver.

        Contacts are read afterwards with `collisions.update`, so a caller can time the physics on its own.
        """
        self.robot.apply_control()
        p.stepSimulation(physicsClientId=self.client)

    def close(self) -> None:
        """Stop the right-eye process, if any, and disconnect the physics client."""
        self.rig.close()
        disconnect(self.client)

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_pose_in_bounds(spec: WorldSpec, pose: Pose2D) -> None:
    """Raise PoseError when `pose` lies outside the world's navigable bounds."""
    xmin, ymin, xmax, ymax = spec.bounds_xy
    if not (xmin <= pose.x_m <= xmax and ymin <= pose.y_m <= ymax) or not math.isfinite(pose.yaw_rad):
        raise PoseError(f"pose ({pose.x_m:g}, {pose.y_m:g}) is outside world '{spec.name}' bounds "
                        f"x in [{xmin:g}, {xmax:g}], y in [{ymin:g}, {ymax:g}]; pick a pose inside")


def resolved_renderer_config(cfg: SimnavConfig) -> SimnavConfig:
    """`cfg` with `camera.renderer` "auto" replaced by the renderer it picks on this machine (else unchanged)."""
    renderer = resolve_renderer(cfg.camera.renderer)
    return cfg if renderer == cfg.camera.renderer else replace(cfg, camera={"renderer": renderer})


def open_scene(world: str | WorldSpec, cfg: SimnavConfig, pose: Pose2D | None = None) -> Scene:
    """Build a world, place the robot and mount the stereo rig in a new pybullet client.

    Args:
        world: a world source ("office", "barn:3", "random:cluttered:7", a path) or a resolved WorldSpec.
        cfg: the resolved configuration; `cfg.seed` seeds texture randomisation and the sensor model. A
            `camera.renderer` of "auto" is resolved here; `Scene.config` holds the resolved configuration.
        pose: where to place the robot; the world's start pose when None.

    Raises:
        WorldError: the world cannot be resolved or built.
        PoseError: the pose is outside the world or the robot would overlap an obstacle there.
    """
    cfg = resolved_renderer_config(cfg)
    spec = resolve_world(world) if isinstance(world, str) else world
    pose = spec.start if pose is None else pose
    check_pose_in_bounds(spec, pose)
    camera = cfg.camera.model()
    world_rng, sensor_rng, _ = (np.random.default_rng(s) for s in np.random.SeedSequence(cfg.seed).spawn(len(_STREAMS)))
    client = connect(cfg.camera.renderer, cfg.physics.gravity_mps2, cfg.physics.rate_hz, cfg.physics.solver_iterations)
    try:
        built = build_world(spec, client, cfg.world, world_rng)
        robot = JackalRobot(client, cfg.robot, cfg.physics.rate_hz, pose)
        touching = bodies_touching(client, robot.body_id, [built.ground_id])
        if touching:
            names = ", ".join(sorted({built.body_names.get(b, str(b)) for b in touching}))
            raise PoseError(f"pose ({pose.x_m:g}, {pose.y_m:g}, {pose.yaw_rad:g}) puts the robot inside {names} "
                            f"in world '{spec.name}'; pick a free pose")
        rig = StereoRig(client, camera, cfg.mount, SensorModel(cfg.sensor, sensor_rng), cfg.camera.renderer,
                        built.lighting, static_bodies=list(built.body_names))
        monitor = CollisionMonitor(client, robot.body_id, [built.ground_id], built.body_names)
        if cfg.camera.parallel_eyes and cfg.camera.renderer == "tiny":
            rig.right_eye = RightEyeProcess(spec, cfg, pose, client, robot.body_id)
    except BaseException:
        disconnect(client)
        raise
    return Scene(client=client, config=cfg, world=built, robot=robot, rig=rig, collisions=monitor)
