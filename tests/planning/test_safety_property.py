"""The planner's safety property, over 10,000 seeded random states and costmaps.

1. Every command is within the velocity limits (forward up to dwa.max_v_mps, backing up to dwa.escape_v_mps,
   turning up to dwa.max_w_radps, all inside the robot's hardware limits), also from a measured velocity beyond
   them.
2. From a state inside the limits, no command changes the velocity by more than the robot's acceleration limits
   (robot.max_acc_mps2, robot.max_alpha_radps2) allow in one control period.
3. When the newest perception is older than the planner's max_perception_age_s, the command brakes toward a stop
   as hard as the acceleration limits allow, and the robot stands still within ceil(speed / (limit x period))
   ticks; never while perception is fresh.

The default age and its source are simnav.planning.safety (dwa.max_perception_age_s).
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from nav_helpers import step_unicycle

from simnav.config import CostmapConfig, DwaConfig, RobotConfig, load_config
from simnav.errors import ConfigError
from simnav.mapping import Costmap
from simnav.planning import DwaPlanner
from simnav.planning.safety import STALE_MARGIN_S, max_perception_age_s
from simnav.types import Pose2D, Twist

N_STATES = 10_000
TICKS = 4  # each random state is followed for a few ticks: turns and recoveries carry state from tick to tick
EPS = 1e-9
# Few samples and short rollouts keep a plan call under a millisecond; the limits are what is under test, and
# they are enforced on the chosen command whatever the sampling. Every 20th episode runs the full default sampling.
FAST = dict(v_samples=3, w_samples=5, max_rollout_steps=20, sim_granularity_m=0.1,
            angular_sim_granularity_rad=0.2)
LIMITS = [  # (planner, robot)
    (DwaConfig(), RobotConfig()),                                                               # Jackal move_base
    (DwaConfig(max_v_mps=2.0, max_w_radps=4.0),
     RobotConfig(max_acc_mps2=20.0, max_alpha_radps2=25.0)),                                    # hardware limits
    (DwaConfig(escape_v_mps=-0.2), RobotConfig(max_acc_mps2=0.5, max_alpha_radps2=1.0)),        # a sluggish base
    (DwaConfig(max_v_mps=1.0, min_v_mps=0.0), RobotConfig(max_acc_mps2=2.5, max_alpha_radps2=3.2)),
]


def random_costmaps(rng: np.random.Generator, n: int) -> list[Costmap]:
    """Rolling 6 m costmaps around the origin: scattered obstacles, walls, cleared patches, some left unknown."""
    maps = []
    for _ in range(n):
        cmap = Costmap.local(CostmapConfig(size_m=6.0), (0.0, 0.0))
        cmap.mark_free_world(rng.uniform(-3.0, 3.0, (int(rng.integers(0, 3000)), 2)))
        cmap.mark_obstacles_world(rng.uniform(-3.0, 3.0, (int(rng.integers(0, 300)), 2)))
        for _ in range(int(rng.integers(0, 3))):
            a, b = rng.uniform(-2.5, 2.5, 2), rng.uniform(-2.5, 2.5, 2)
            cmap.mark_obstacles_world(a + np.linspace(0.0, 1.0, 100)[:, None] * (b - a))
        maps.append(cmap)
    return maps


def random_twist(rng: np.random.Generator, cfg: DwaConfig) -> Twist:
    """A measured velocity: inside the limits, or (one in ten) beyond them."""
    if rng.random() < 0.1:
        return Twist(float(rng.uniform(-1.5, 2.5)), float(rng.uniform(-5.0, 5.0)))
    return Twist(float(rng.uniform(cfg.escape_v_mps, cfg.max_v_mps)),
                 float(rng.uniform(-cfg.max_w_radps, cfg.max_w_radps)))


def inside(twist: Twist, cfg: DwaConfig) -> bool:
    return cfg.escape_v_mps <= twist.v_mps <= cfg.max_v_mps and abs(twist.w_radps) <= cfg.max_w_radps


def braked(value: float, step: float) -> float:
    """`value` brought toward zero by at most `step`."""
    return math.copysign(max(0.0, abs(value) - step), value)


def test_commands_stay_within_the_limits_and_stale_perception_stops_the_robot():
    rng = np.random.default_rng(20261217)
    maps = random_costmaps(rng, 32)
    hardware = RobotConfig()
    states = stale_states = stops = 0
    for episode in range(N_STATES // TICKS):
        limits, robot = LIMITS[episode % len(LIMITS)]
        cfg = limits if episode % 20 == 0 else replace(limits, **FAST)
        max_age = float(rng.uniform(0.2, 2.0))
        planner = DwaPlanner(cfg, robot, max_age)
        cmap = maps[int(rng.integers(len(maps)))]
        pose = Pose2D(*rng.uniform(-1.5, 1.5, 2), float(rng.uniform(-math.pi, math.pi)))
        twist = random_twist(rng, cfg)
        goal = tuple(rng.uniform(-4.0, 4.0, 2))
        path = None if rng.random() < 0.5 else np.vstack([[pose.x_m, pose.y_m], rng.uniform(-3, 3, (2, 2)), goal])
        dt = float(rng.choice([0.05, 0.1, 0.2]))
        # Perception fresh throughout, stale throughout, or going stale after the first ticks.
        stale_from = int(rng.choice([TICKS, 0, int(rng.integers(1, TICKS))]))
        for tick in range(TICKS):
            stale = tick >= stale_from
            age = max_age * float(rng.uniform(1.0 + 1e-6, 5.0)) if stale else max_age * float(rng.uniform(0.0, 1.0))
            res = planner.plan(pose, twist, path, goal, cmap, dt, perception_age_s=age)
            cmd = res.cmd
            where = f"episode {episode} tick {tick}: {twist} -> {cmd} ({res.mode}), dt {dt}, {cfg}"
            # 1. velocity limits, which lie within the robot's hardware limits
            assert cfg.escape_v_mps - EPS <= cmd.v_mps <= cfg.max_v_mps + EPS, where
            assert abs(cmd.w_radps) <= cfg.max_w_radps + EPS, where
            assert abs(cmd.v_mps) <= hardware.max_v_mps and abs(cmd.w_radps) <= hardware.max_w_radps, where
            if inside(twist, cfg):
                # 2. acceleration limits
                assert abs(cmd.v_mps - twist.v_mps) <= robot.max_acc_mps2 * dt + EPS, where
                assert abs(cmd.w_radps - twist.w_radps) <= robot.max_alpha_radps2 * dt + EPS, where
            # 3. stale perception: brake as hard as allowed, and only then
            assert (res.mode == "stale") == stale, where
            if stale:
                stale_states += 1
                if inside(twist, cfg):
                    v_stop = braked(twist.v_mps, robot.max_acc_mps2 * dt)
                    w_stop = braked(twist.w_radps, robot.max_alpha_radps2 * dt)
                    assert cmd.v_mps == pytest.approx(v_stop, abs=EPS), where
                    assert cmd.w_radps == pytest.approx(w_stop, abs=EPS), where
            states += 1
            pose, twist = step_unicycle(pose, twist, cmd, dt, robot.max_acc_mps2, robot.max_alpha_radps2,
                                        substeps=2)
        if stale_from < TICKS and inside(twist, cfg):
            # Still stale: the robot stands still within the braking time at the limits.
            bound = math.ceil(max(abs(twist.v_mps) / (robot.max_acc_mps2 * dt),
                                  abs(twist.w_radps) / (robot.max_alpha_radps2 * dt)) - EPS)
            for _ in range(bound):
                cmd = planner.plan(pose, twist, path, goal, cmap, dt, perception_age_s=2 * max_age).cmd
                pose, twist = step_unicycle(pose, twist, cmd, dt, robot.max_acc_mps2, robot.max_alpha_radps2,
                                        substeps=2)
            assert abs(twist.v_mps) < 1e-6 and abs(twist.w_radps) < 1e-6, f"episode {episode}: {twist}"
            stops += 1
    assert states == N_STATES and stale_states > N_STATES // 4 and stops > N_STATES // 20


def test_the_default_age_is_the_longest_planned_skip_plus_the_margin():
    assert max_perception_age_s(load_config()) == STALE_MARGIN_S == 1.0  # the paper policy perceives every tick
    motion = load_config(overrides=["early_exit.policy=motion"])  # up to 5 ticks skipped at 10 Hz
    assert max_perception_age_s(motion) == pytest.approx(0.5 + STALE_MARGIN_S)
    hysteresis = load_config(overrides=["early_exit.policy=hysteresis", "early_exit.skip_ticks_when_clear=10",
                                        "trial.control_rate_hz=20"])
    assert max_perception_age_s(hysteresis) == pytest.approx(0.5 + STALE_MARGIN_S)
    assert max_perception_age_s(load_config(overrides=["dwa.max_perception_age_s=0.7",
                                                       "early_exit.policy=motion"])) == 0.7


def test_an_age_no_longer_than_a_planned_skip_is_refused():
    cfg = load_config(overrides=["early_exit.policy=motion", "early_exit.max_skip_ticks=10",
                                 "dwa.max_perception_age_s=1.0"])
    with pytest.raises(ConfigError, match=r"dwa.max_perception_age_s 1 s: .*motion skips up to 10 .*\(1 s at 10 Hz\)"):
        max_perception_age_s(cfg)
