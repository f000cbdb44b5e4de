"""`simnav/StereoNav-v0`: point-goal navigation from a stereo camera, as a gymnasium environment.

The environment is a thin shell over `simnav.trials.loop.TrialLoop`, the loop the trial runner uses: one
`step(action)` is one control tick (the command is scheduled through the latency model, physics runs to the next
tick, contacts become collision events, the trial's outcome rules end the episode), so a policy trained here sees
exactly the dynamics, timing and metrics of `simnav trial`.

Observation (what the robot has; a `gymnasium.spaces.Dict`):
    left, right: (H, W, 3) uint8 rectified stereo images after the sensor model (H, W = camera.height_px,
        camera.width_px).
    goal: (2,) float32 [distance (m), bearing (rad)] of the goal in the robot frame (x forward, y left; bearing
        counter-clockwise from the heading, in [-pi, pi]).
    velocity: (2,) float32 measured [v (m/s), w (rad/s)] in the robot frame (odometry).

Action: (2,) float32 [v (m/s), w (rad/s)], within +-robot.max_v_mps and +-robot.max_w_radps; values outside are
clipped. The command takes effect after the latency model's delay (`trial.latency`), as in a trial.

Reward of one tick (weights in `RewardWeights`)::

    r = progress * (d_before - d_after)        # metres gained towards the goal
        - collision * new_collision_events     # contacts begun during the tick
        - time * tick_duration_s               # every simulated second costs
        + goal * reached_goal                  # once, on arrival

Episode end: `terminated` on reaching the goal, and on the first collision when `trial.end_on_collision` is set;
`truncated` on `timeout` (the world's or `trial.timeout_s`) and on `stuck` (no progress for `trial.stuck_time_s`).
`info["outcome"]` names it, and `info["metrics"]` then holds the trial's metrics, a
`simnav.trials.metrics.TrialMetrics` (its `to_json()` is what a trial's metrics.json holds).

`reset` adds `world`, `scene_seed`, `start` (Pose2D) and `goal_xy` (world frame) to `info`, which with
`agent_inputs()` is what an agent (simnav.agents) needs. Ground truth is only in `info`: `pose` [x (m), y (m),
yaw (rad)] in the world frame, `clearance_m` (footprint to the nearest obstacle), `collisions` (events begun
during the step), `in_contact`, `sim_time_s`, and, unless `ground_truth=False`, `depth_m` (H, W) float32
left-eye z-depth and `occupancy` (n, n, n) bool visible occupancy
at the finest level (camera optical frame, indexed [ix, iy, iz], see simnav.voxels).

Determinism: `reset(seed=s)` rebuilds the world in a fresh pybullet client with a scene seed drawn from `s`
(textures, lighting and sensor noise follow it), so the same seed and actions give the same rollout. The
`measured` and `scaled` latency models would feed wall-clock time into the dynamics; the environment does so
only with `measure_latency=True` (the delay is then the caller's time between an observation and its action).
The default `device` model charges a step the work its agent step reports; a policy's action reports none, so
each step costs the profile's planning stage at no work (simnav.trials.device): set `trial.latency: fixed` to
model a policy's own compute time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from simnav.agents.base import AgentStep
from simnav.config import SimnavConfig, load_config, replace
from simnav.sim.occupancy import visible_occupancy
from simnav.sim.scene import Scene, open_scene
from simnav.sim.world_sources import resolve_world
from simnav.sim.world_spec import WorldSpec
from simnav.trials.loop import TrialLoop, transform_xy
from simnav.trials.metrics import trial_metrics
from simnav.types import ComputeRecord, Odometry, StereoFrame, Twist

TERMINAL_OUTCOMES = ("goal", "collision")
TRUNCATING_OUTCOMES = ("timeout", "stuck")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (see the module docstring).

    Attributes:
        progress: reward per metre of progress towards the goal (1/m).
        collision: penalty per collision event begun during a tick.
        time: penalty per simulated second (1/s).
        goal: bonus on reaching the goal.
    """

    progress: float = 1.0
    collision: float = 10.0
    time: float = 0.1
    goal: float = 10.0


def goal_in_robot_frame(goal_xy: np.ndarray, odometry: Odometry) -> np.ndarray:
    """(2,) float32 [distance (m), bearing (rad, in [-pi, pi])] of a world-frame goal seen from the robot."""
    pose = odometry.pose
    dx, dy = float(goal_xy[0] - pose.x_m), float(goal_xy[1] - pose.y_m)
    bearing = math.atan2(dy, dx) - pose.yaw_rad
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    return np.array([math.hypot(dx, dy), bearing], dtype=np.float32)


class StereoNavEnv(gym.Env):
    """Drive the Jackal-like robot to the goal from its stereo camera (see the module docstring).

    Args:
        world: a world source ("office", "barn:3", "random:cluttered:7", a path), a WorldSpec, or a sequence of
            either; with several, each episode picks one with the environment's random generator.
        config: a resolved config; when None it is loaded from `config_files` and `overrides`.
        overrides: `key=value` config overrides (as `--set`), used when `config` is None.
        config_files: YAML presets, used when `config` is None.
        reward: reward weights.
        ground_truth: put the depth map and the occupancy grid into `info` (they cost a copy and, for occupancy,
            a voxelisation per step).
        measure_latency: with `trial.latency` measured or scaled, feed the caller's wall time between an
            observation and its action to the latency model (not deterministic); else that delay is zero.
        render_mode: None or "rgb_array" (the left image).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, world: str | WorldSpec | Sequence[str | WorldSpec] = "office",
                 config: SimnavConfig | None = None, overrides: Sequence[str] = (),
                 config_files: Sequence[str] = (), reward: RewardWeights | None = None,
                 ground_truth: bool = True, measure_latency: bool = False, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: supported modes are {self.metadata['render_modes']}")
        cfg = config if config is not None else load_config(SimnavConfig, config_files, overrides)
        cfg.trial.physics_steps_per_tick(cfg.physics.rate_hz)  # a rate mismatch fails here, not in reset()
        sources = [world] if isinstance(world, (str, WorldSpec)) else list(world)
        if not sources:
            raise ValueError("world: give at least one world source")
        # Resolve now so that an unknown world fails at construction, not on the first reset.
        self.worlds = [resolve_world(w) if isinstance(w, str) else w for w in sources]
        self.cfg = cfg
        self.reward_weights = reward if reward is not None else RewardWeights()
        self.ground_truth = ground_truth
        self.measure_latency = measure_latency
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": cfg.trial.control_rate_hz}
        h, w = cfg.camera.height_px, cfg.camera.width_px
        image = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict({
            "left": image,
            "right": image,
            "goal": spaces.Box(np.array([0.0, -math.pi], dtype=np.float32),
                               np.array([np.inf, math.pi], dtype=np.float32), dtype=np.float32),
            "velocity": spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float32),
        })
        limits = np.array([cfg.robot.max_v_mps, cfg.robot.max_w_radps], dtype=np.float32)
        self.action_space = spaces.Box(-limits, limits, dtype=np.float32)
        self.scene: Scene | None = None
        self.loop: TrialLoop | None = None
        self._frame: StereoFrame | None = None
        self._odometry: Odometry | None = None
        self._render_ms = 0.0
        self._observed_at = 0.0
        self._goal_distance = 0.0
        self._outcome: str | None = None
        self._wall_start = 0.0

    # -- gymnasium API ---------------------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode in a freshly built world.

        Args:
            seed: seeds the environment's generator (gymnasium semantics); the episode's world choice and scene
                seed are drawn from it.
            options: `{"world": source or WorldSpec}` forces this episode's world.

        Returns:
            The first observation and the info dict.
        """
        super().reset(seed=seed)
        self._close_scene()
        if options and "world" in options:
            choice = options["world"]
            spec = resolve_world(choice) if isinstance(choice, str) else choice
        else:
            spec = self.worlds[int(self.np_random.integers(len(self.worlds)))]
        scene_seed = int(self.np_random.integers(0, 2**31 - 1))
        cfg = replace(self.cfg, seed=scene_seed)
        self.scene = open_scene(spec, cfg)
        self.loop = TrialLoop(self.scene, cfg)
        self._outcome = None
        self._wall_start = time.perf_counter()
        self._observe()
        self._goal_distance = self._distance_to_goal()
        info = self._info([])
        info["world"] = spec.name
        info["scene_seed"] = scene_seed
        info["start"] = self.loop.start  # what Agent.reset takes, with the world-frame goal
        info["goal_xy"] = (float(self.loop.goal[0]), float(self.loop.goal[1]))
        return self._observation(), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Command (v, w) for one control tick and advance the simulation to the next tick.

        Args:
            action: (2,) [v (m/s), w (rad/s)], clipped to the action space.

        Returns:
            observation, reward, terminated, truncated, info (see the module docstring).
        """
        loop, frame, odometry = self.loop, self._frame, self._odometry
        if loop is None or frame is None or odometry is None:
            raise RuntimeError("call reset() before step()")
        if self._outcome is not None:
            raise RuntimeError(f"the episode has ended ({self._outcome}); call reset()")
        action = np.clip(np.asarray(action, dtype=np.float32).reshape(2), self.action_space.low,
                         self.action_space.high)
        compute_s = time.perf_counter() - self._observed_at if self.measure_latency else 0.0
        events_before = len(loop.events)
        start_s = loop.now
        outcome = loop.apply(frame, odometry, AgentStep(twist=Twist(float(action[0]), float(action[1])),
                                                         perception=ComputeRecord()),
                             compute_s, self._render_ms)
        self._observe()
        new_events = loop.events[events_before:]
        distance = self._distance_to_goal()
        w = self.reward_weights
        reward = (w.progress * (self._goal_distance - distance) - w.collision * len(new_events)
                  - w.time * (loop.now - start_s) + (w.goal if outcome == "goal" else 0.0))
        self._goal_distance = distance
        info = self._info(new_events)
        terminated = outcome in TERMINAL_OUTCOMES
        truncated = outcome in TRUNCATING_OUTCOMES
        if outcome is not None:
            self._outcome = outcome
            info["outcome"] = outcome
            summary = loop.summary(outcome, "", time.perf_counter() - self._wall_start, None)
            info["metrics"] = trial_metrics(loop.records, summary)
        return self._observation(), float(reward), terminated, truncated, info

    def agent_inputs(self) -> tuple[StereoFrame, Odometry]:
        """This tick's frame and odometry, as a `simnav.agents.base.Agent` receives them in a trial.

        This is how an agent (e.g. simnav.agents.stereo_dwa) drives the environment: its mapping needs
        the camera pose of the frame, which a real robot gets from its odometry.
        """
        if self._frame is None or self._odometry is None:
            raise RuntimeError("call reset() first")
        return self._frame, self._odometry

    def render(self) -> np.ndarray | None:
        """The left image (H, W, 3) uint8 of the current tick, in rgb_array mode."""
        if self.render_mode != "rgb_array" or self._frame is None:
            return None
        return self._frame.left_rgb.copy()

    def close(self) -> None:
        """Disconnect the pybullet client."""
        self._close_scene()
        super().close()

    # -- internals -------------------------------------------------------------------------------------------

    def _close_scene(self) -> None:
        if self.scene is not None:
            self.scene.close()
        self.scene, self.loop, self._frame, self._odometry = None, None, None, None

    def _observe(self) -> None:
        assert self.loop is not None
        self._frame, self._odometry, self._render_ms = self.loop.observe()
        self._observed_at = time.perf_counter()

    def _distance_to_goal(self) -> float:
        assert self.loop is not None and self._odometry is not None
        pose = self._odometry.pose
        return float(np.hypot(self.loop.goal[0] - pose.x_m, self.loop.goal[1] - pose.y_m))

    def _observation(self) -> dict[str, np.ndarray]:
        assert self.loop is not None and self._frame is not None and self._odometry is not None
        twist = self._odometry.twist
        return {
            "left": self._frame.left_rgb,
            "right": self._frame.right_rgb,
            "goal": goal_in_robot_frame(self.loop.goal, self._odometry),
            "velocity": np.array([twist.v_mps, twist.w_radps], dtype=np.float32),
        }

    def _info(self, new_events: Sequence[Any]) -> dict[str, Any]:
        assert self.loop is not None and self.scene is not None and self._frame is not None
        assert self._odometry is not None
        pose = self._odometry.pose
        clearance = float(self.scene.world.distance_xy(transform_xy(self.loop.outline, pose)).min())
        info: dict[str, Any] = {
            "pose": np.array([pose.x_m, pose.y_m, pose.yaw_rad]),
            "sim_time_s": self.loop.now,
            "clearance_m": clearance,
            "collisions": [{"time_s": e.time_s, "body": e.body_name} for e in new_events],
            "in_contact": bool(self.scene.collisions.in_contact),
        }
        if self.ground_truth:
            info["depth_m"] = self._frame.depth_m.copy()
            info["occupancy"] = visible_occupancy(self._frame, self.cfg.occupancy.grid()).finest_binary()
        return info
