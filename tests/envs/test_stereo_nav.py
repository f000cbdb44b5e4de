"""The gymnasium environment with real pybullet at a small camera resolution."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from trial_worlds import FAST, open_world, wall_world

from simnav.envs import ENV_ID
from simnav.envs.stereo_nav import StereoNavEnv, goal_in_robot_frame
from simnav.types import Odometry, Pose2D, Twist

# Sensor noise stays on (seeded), so determinism covers the sensor model's streams too.
ENV_OVERRIDES = [*FAST, "sensor.noise_std=2", "trial.latency=none", "trial.timeout_s=4"]


def make_env(**kwargs):
    kwargs.setdefault("world", open_world())
    kwargs.setdefault("overrides", ENV_OVERRIDES)
    return StereoNavEnv(**kwargs)


def rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    frames, rewards, poses = [obs["left"].copy()], [], [info["pose"]]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(obs["left"].copy())
        rewards.append(reward)
        poses.append(info["pose"])
        if terminated or truncated:
            break
    return np.stack(frames), np.array(rewards), np.stack(poses)


def test_check_env_passes():
    env = make_env()
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_registered_id_makes_the_env():
    env = gym.make(ENV_ID, world=open_world(), overrides=ENV_OVERRIDES)
    try:
        obs, _ = env.reset(seed=0)
        assert obs["left"].shape == (96, 160, 3) and obs["left"].dtype == np.uint8
        assert env.action_space.high.tolist() == pytest.approx([2.0, 4.0])
    finally:
        env.close()


def test_same_seed_gives_the_same_rollout_and_another_seed_does_not():
    env = make_env()
    actions = [np.array([0.8, 0.3 * np.sin(i / 3)], dtype=np.float32) for i in range(15)]
    try:
        a = rollout(env, 7, actions)
        b = rollout(env, 7, actions)
        c = rollout(env, 8, actions)
    finally:
        env.close()
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0][0], c[0][0])  # another scene seed draws other sensor noise


def test_driving_to_the_goal_terminates_with_the_goal_bonus_and_metrics():
    env = make_env(overrides=[*ENV_OVERRIDES, "trial.timeout_s=10"])
    try:
        obs, info = env.reset(seed=0)
        assert obs["goal"][0] == pytest.approx(3.0, abs=0.05) and abs(obs["goal"][1]) < 0.05
        assert "depth_m" in info and info["occupancy"].dtype == bool
        total, terminated, truncated = 0.0, False, False
        while not (terminated or truncated):
            obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
            total += reward
        assert terminated and not truncated and info["outcome"] == "goal"
        assert info["metrics"].success and info["metrics"].collisions == 0
        # progress ~ 3 m - tolerance, plus the bonus, minus the time penalty of a few seconds
        assert 10.0 + 2.0 < total < 10.0 + 3.0
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(2, dtype=np.float32))
    finally:
        env.close()


def test_collision_terminates_with_its_penalty_where_configured():
    env = make_env(world=wall_world(wall_x_m=1.0), overrides=[*ENV_OVERRIDES, "trial.end_on_collision=true"])
    try:
        env.reset(seed=0)
        terminated, truncated = False, False
        while not (terminated or truncated):
            _, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        assert terminated and info["outcome"] == "collision"
        assert info["collisions"] and info["collisions"][0]["body"] == "wall"
        assert reward < -5.0
        assert info["metrics"].collisions == 1
    finally:
        env.close()


def test_standing_still_is_truncated_as_stuck_or_timeout():
    env = make_env(overrides=[*ENV_OVERRIDES, "trial.timeout_s=1.0"])
    try:
        env.reset(seed=0)
        truncated = terminated = False
        while not (terminated or truncated):
            _, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        assert truncated and not terminated and info["outcome"] == "timeout"
        assert reward == pytest.approx(-0.1 * 0.1, abs=1e-3)  # only the time penalty of one 10 Hz tick
    finally:
        env.close()


def test_close_frees_the_pybullet_client():
    import pybullet as p

    env = make_env()
    env.reset(seed=0)
    client = env.scene.client
    assert p.isConnected(physicsClientId=client)
    env.close()
    assert not p.isConnected(physicsClientId=client)


def test_async_vector_env_with_two_envs_steps():
    envs = gym.vector.AsyncVectorEnv([lambda: make_env(), lambda: make_env(world=wall_world())])
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs["left"].shape == (2, 96, 160, 3)
        for _ in range(3):
            obs, rewards, terminated, truncated, _ = envs.step(np.tile(np.array([0.5, 0.0], np.float32), (2, 1)))
        assert rewards.shape == (2,) and obs["goal"].shape == (2, 2)
        assert not terminated.any() and not truncated.any()
    finally:
        envs.close()


def test_goal_bearing_is_in_the_robot_frame():
    odometry = Odometry(Pose2D(1.0, 1.0, np.pi / 2), Twist(), 0.0)
    distance, bearing = goal_in_robot_frame(np.array([1.0, 3.0]), odometry)
    assert distance == pytest.approx(2.0) and bearing == pytest.approx(0.0, abs=1e-6)
    _, bearing = goal_in_robot_frame(np.array([0.0, 1.0]), odometry)
    assert bearing == pytest.approx(np.pi / 2)


def test_unknown_world_fails_at_construction():
    from simnav.errors import WorldError

    with pytest.raises(WorldError):
        StereoNavEnv(world="no-such-world", overrides=ENV_OVERRIDES)


def test_the_stereo_dwa_agent_drives_the_env():
    from simnav.agents.stereo_dwa import StereoDwaAgent

    env = gym.make(ENV_ID, world=open_world(), overrides=[*ENV_OVERRIDES, "perception.backend=oracle",
                                                           "trial.timeout_s=15"])
    try:
        agent = StereoDwaAgent(env.unwrapped.cfg)
        obs, info = env.reset(seed=0)
        agent.reset(info["start"], info["goal_xy"])
        done, steps = False, 0
        while not done:
            frame, odometry = env.unwrapped.agent_inputs()
            twist = agent.act(frame, odometry).twist
            obs, reward, terminated, truncated, info = env.step(np.array([twist.v_mps, twist.w_radps], np.float32))
            done, steps = terminated or truncated, steps + 1
        assert info["outcome"] == "goal", info["outcome"]
    finally:
        env.close()


def test_the_gymnasium_entry_point_registers_the_env():
    from importlib.metadata import entry_points

    points = [e for e in entry_points(group="gymnasium.envs") if e.value == "simnav.envs:register_envs"]
    if not points:
        pytest.skip("simnav is not installed with its entry points (pip install -e .)")
    points[0].load()()
    assert ENV_ID in gym.registry


def test_a_perception_plugin_drives_the_env_through_agent_inputs():
    """docs/gym-env.md: a simnav agent with a plug-in perception, and the plug-in called directly."""
    from pathlib import Path

    from simnav.agents.stereo_dwa import StereoDwaAgent
    from simnav.perception.factory import make_perceiver

    stereo_bm = Path(__file__).resolve().parents[2] / "examples" / "stereo_bm.py"
    env = make_env(overrides=[*ENV_OVERRIDES, f"perception.backend={stereo_bm}:build",
                              "perception.options.num_disparities=32"])
    try:
        agent = StereoDwaAgent(env.cfg)
        perceiver = make_perceiver(env.cfg)
        obs, info = env.reset(seed=0)
        assert set(obs) == {"left", "right", "goal", "velocity"} and "depth_m" in info
        agent.reset(info["start"], info["goal_xy"])
        frame, odometry = env.agent_inputs()
        occupancy, record = perceiver.infer(frame, 4)
        assert occupancy.max_level == 4 and record.level == 4 and perceiver.name == "stereo_bm"
        step = agent.act(frame, odometry)
        assert step.perception.level == 4 and set(step.perception.stage_ms) == {"disparity", "voxelize"}
        env.step(np.array([step.twist.v_mps, step.twist.w_radps], np.float32))
    finally:
        env.close()
