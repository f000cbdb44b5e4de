"""Closed-loop trials with real pybullet, at a small camera resolution."""

import json
import math
from pathlib import Path

import pytest
from trial_worlds import FAST, open_world, wall_world

from simnav.agents.base import AgentStep
from simnav.errors import ConfigError, PoseError
from simnav.sim.world_spec import WorldSpec
from simnav.trials.latency import CommandSchedule
from simnav.trials.records import StepRecord, read_steps
from simnav.trials.runner import release_free_heap, run_trial
from simnav.types import ComputeRecord, Twist


class ConstantAgent:
    """Commands one fixed twist on every tick; can be told to fail at a given tick."""

    name = "constant"

    def __init__(self, twist: Twist, fail_at_tick: int | None = None):
        self.twist, self.fail_at_tick, self.ticks = twist, fail_at_tick, 0

    def reset(self, start, goal_xy):
        self.ticks = 0

    def act(self, frame, odometry):
        if self.fail_at_tick is not None and self.ticks == self.fail_at_tick:
            raise RuntimeError("perception backend crashed")
        self.ticks += 1
        return AgentStep(twist=self.twist, perception=ComputeRecord(level=4))


def test_command_schedule_releases_in_time_order():
    schedule = CommandSchedule()
    schedule.submit(0.3, Twist(1.0, 0.0))
    schedule.submit(0.1, Twist(0.5, 0.0))
    assert schedule.advance(0.05) == Twist()
    assert schedule.advance(0.1) == Twist(0.5, 0.0)
    assert schedule.advance(0.29) == Twist(0.5, 0.0)
    assert schedule.advance(0.3) == Twist(1.0, 0.0)


def test_driving_into_a_wall_records_the_collision_and_its_time(tmp_path, fast_config):
    cfg = fast_config("trial.latency=none", "trial.end_on_collision=true")
    result = run_trial(wall_world(wall_x_m=1.5), cfg, tmp_path / "t", agent=ConstantAgent(Twist(0.8, 0.0)))
    m = result.metrics
    assert m.outcome == "collision" and m.collisions == 1
    event = m.collision_events[0]
    assert event.body == "wall"
    # front of the robot (0.255 m ahead of its centre) reaches the wall 1.5 m away at 0.8 m/s after a short ramp
    assert 1.2 / 0.8 < event.time_s < 1.5 / 0.8 + 0.6
    rows = read_steps(tmp_path / "t" / "steps.csv")
    assert list(rows[0]) == StepRecord.columns()
    for name in ("metrics.json", "config.yaml", "trajectory.png", "compute.png"):
        assert (tmp_path / "t" / name).is_file()


def test_collisions_are_counted_when_the_trial_goes_on(tmp_path, fast_config):
    cfg = fast_config("trial.latency=none", "trial.end_on_collision=false", "trial.stuck_time_s=3")
    m = run_trial(wall_world(wall_x_m=1.0), cfg, tmp_path / "t", agent=ConstantAgent(Twist(0.5, 0.0))).metrics
    assert m.outcome == "stuck"
    assert m.collisions >= 1 and m.time_in_contact_s > 1.0
    rows = read_steps(tmp_path / "t" / "steps.csv")
    assert any(r["contact_bodies"] == "wall" for r in rows)


def test_latency_delays_the_command_by_the_stated_time(tmp_path, fast_config):
    delay = 0.35
    cfg = fast_config("trial.latency=fixed", f"trial.latency_fixed_s={delay}", "trial.timeout_s=1.5")
    run_trial(open_world(), cfg, tmp_path / "t", agent=ConstantAgent(Twist(0.5, 0.0)))
    rows = read_steps(tmp_path / "t" / "steps.csv")
    # the agent is busy for 0.35 s, so ticks fall every 0.4 s (every fourth 10 Hz tick)
    times = [float(r["time_s"]) for r in rows]
    assert times[:3] == pytest.approx([0.0, 0.4, 0.8])
    assert all(float(r["latency_s"]) == pytest.approx(delay) for r in rows)
    # nothing moves before the first command arrives at 0.35 s; after it, the robot accelerates
    assert float(rows[1]["meas_v_mps"]) > 0.0
    assert float(rows[1]["x_m"]) < 0.5 * (0.4 - delay) + 0.01


def test_latency_none_moves_from_the_first_tick(tmp_path, fast_config):
    cfg = fast_config("trial.latency=none", "trial.timeout_s=0.5")
    run_trial(open_world(), cfg, tmp_path / "t", agent=ConstantAgent(Twist(0.5, 0.0)))
    rows = read_steps(tmp_path / "t" / "steps.csv")
    assert [float(r["time_s"]) for r in rows][:3] == pytest.approx([0.0, 0.1, 0.2])
    assert float(rows[1]["meas_v_mps"]) > 0.3


def test_an_exception_in_perception_ends_the_trial_as_error_with_logs_kept(tmp_path, fast_config):
    cfg = fast_config("trial.latency=none")
    result = run_trial(open_world(), cfg, tmp_path / "t", agent=ConstantAgent(Twist(0.2, 0.0), fail_at_tick=5))
    assert result.metrics.outcome == "error"
    assert "perception backend crashed" in result.metrics.message
    assert len(read_steps(tmp_path / "t" / "steps.csv")) == 5
    assert "RuntimeError" in (tmp_path / "t" / "error.txt").read_text()
    assert json.loads((tmp_path / "t" / "metrics.json").read_text())["outcome"] == "error"


WALL_CLOCK_COLUMNS = {"perception_ms", "mapping_ms", "planner_ms", "render_ms", "physics_ms"}


def test_same_seed_same_config_same_steps(tmp_path, fast_config):
    cfg = fast_config("perception.backend=oracle", "trial.latency=none", "trial.timeout_s=3", "seed=3")
    for run in ("a", "b"):
        run_trial(open_world(), cfg, tmp_path / run)
    a, b = read_steps(tmp_path / "a" / "steps.csv"), read_steps(tmp_path / "b" / "steps.csv")
    assert len(a) == len(b) == 30
    for row_a, row_b in zip(a, b, strict=True):
        assert {k: v for k, v in row_a.items() if k not in WALL_CLOCK_COLUMNS} == \
               {k: v for k, v in row_b.items() if k not in WALL_CLOCK_COLUMNS}
    assert max(float(r["x_m"]) for r in a) > 0.5  # it did drive


def test_oracle_agent_reaches_an_open_goal(tmp_path, fast_config):
    cfg = fast_config("perception.backend=oracle", "trial.latency=none")
    m = run_trial(open_world(goal_x_m=3.0), cfg, tmp_path / "t").metrics
    assert m.outcome == "goal" and m.collisions == 0
    assert 0.5 < m.spl <= 1.0
    assert m.time_to_goal_s < 15


class PerceptionStops:
    """An early-exit policy wrapper whose perception stops delivering after `after` ticks (a hung backend)."""

    def __init__(self, policy, after: int):
        self.policy, self.after, self.ticks = policy, after, 0

    def reset(self) -> int:
        self.ticks = 0
        return self.policy.reset()

    def next_level(self, pyramid, level, speed_mps=0.0, pose=None) -> int:
        self.ticks += 1
        return 0 if self.ticks >= self.after else self.policy.next_level(pyramid, level, speed_mps, pose)


def test_the_robot_brakes_to_a_stop_once_perception_is_older_than_the_stated_age(tmp_path, fast_config):
    from simnav.agents.loading import load_agent

    cfg = fast_config("perception.backend=oracle", "trial.latency=none", "trial.timeout_s=4",
                      "dwa.max_perception_age_s=0.5")
    agent = load_agent(cfg.trial.agent, cfg)
    agent.policy = PerceptionStops(agent.policy, after=10)  # ticks 0..9 perceived (t = 0.0 .. 0.9 s)
    run_trial(open_world(goal_x_m=3.5), cfg, tmp_path / "t", agent=agent)
    rows = [{k: float(v) for k, v in r.items() if k in ("time_s", "cmd_v_mps", "cmd_w_radps", "meas_v_mps", "x_m",
                                                       "level")} for r in read_steps(tmp_path / "t" / "steps.csv")]
    assert [r["level"] > 0 for r in rows[:11]] == [True] * 10 + [False]
    # Within the age (0.9 s + 0.5 s) the planner drives on the map; past it, it commands a stop at once (the
    # acceleration limit allows it in one tick) and the robot stands still.
    assert max(r["cmd_v_mps"] for r in rows if 0.9 < r["time_s"] <= 1.4 + 1e-9) > 0.2
    stale = [r for r in rows if r["time_s"] > 1.4 + 1e-9]
    assert stale and all(r["cmd_v_mps"] == 0.0 and r["cmd_w_radps"] == 0.0 for r in stale)
    assert abs(stale[-1]["meas_v_mps"]) < 0.02 and stale[-1]["x_m"] - stale[len(stale) // 2]["x_m"] < 0.01


@pytest.mark.parametrize("override, error", [
    ("perception.backend=lidar", ConfigError),
    ("early_exit.policy=random", ConfigError),
    ("trial.agent=no_such_agent", ConfigError),
    ("trial.control_rate_hz=7", ConfigError),
])
def test_bad_input_fails_before_anything_is_written(tmp_path, override, error):
    from simnav.config import load_config

    with pytest.raises(error):
        cfg = load_config(overrides=FAST + [override])
        run_trial(open_world(), cfg, tmp_path / "t")
    assert not (tmp_path / "t").exists()


def test_trial_agent_may_name_a_user_agent_by_its_file(tmp_path):
    from simnav.config import load_config

    example = Path(__file__).resolve().parents[2] / "agents" / "straight_to_goal.py"
    cfg = load_config(overrides=FAST + [f"trial.agent={example}:build_agent", "trial.latency=none"])
    m = run_trial(open_world(), cfg, tmp_path / "t").metrics
    assert m.outcome == "goal" and m.collisions == 0 and m.macs_per_tick == 0


def test_goal_inside_an_obstacle_or_outside_the_world_is_refused(tmp_path, fast_config):
    world = wall_world()
    inside = WorldSpec(**{**world.__dict__, "goal_xy": (2.1, 0.0)})
    with pytest.raises(PoseError, match="inside an obstacle"):
        run_trial(inside, fast_config(), tmp_path / "a", agent=ConstantAgent(Twist()))
    outside = WorldSpec(**{**world.__dict__, "goal_xy": (50.0, 0.0)})
    with pytest.raises(PoseError, match="outside"):
        run_trial(outside, fast_config(), tmp_path / "b", agent=ConstantAgent(Twist()))
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    assert math.isfinite(world.timeout_s)


class InterruptedAgent(ConstantAgent):
    """Drives, then is stopped as by Ctrl-C at a given tick."""

    def act(self, frame, odometry):
        if self.ticks == self.fail_at_tick:
            raise KeyboardInterrupt
        return super().act(frame, odometry)


def test_an_interrupted_trial_leaves_the_previous_run_in_its_folder_whole(tmp_path, fast_config):
    out = tmp_path / "t"
    first = run_trial(open_world(), fast_config("trial.latency=none", "trial.timeout_s=2", "seed=0"), out,
                      agent=ConstantAgent(Twist(0.3, 0.0)))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(KeyboardInterrupt):
        run_trial(open_world(), fast_config("trial.latency=none", "trial.timeout_s=2", "seed=7"), out,
                  agent=InterruptedAgent(Twist(0.3, 0.0), fail_at_tick=5))
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert first.metrics.labels.seed == 0 and json.loads((out / "metrics.json").read_text())["seed"] == 0
    assert [p.name for p in tmp_path.iterdir()] == ["t"]  # no staging folder left behind
    # A complete second run replaces the first as a whole.
    run_trial(open_world(), fast_config("trial.latency=none", "trial.timeout_s=2", "seed=7"), out,
              agent=ConstantAgent(Twist(0.3, 0.0)))
    assert json.loads((out / "metrics.json").read_text())["seed"] == 7


def test_a_lifted_network_drives_a_trial_with_early_exit(tmp_path, fast_config):
    import yaml

    from simnav.perception.stereovoxelnet import build_model, load_model_config, save_checkpoint

    preset = tmp_path / "lifted-small.yaml"
    preset.write_text(yaml.safe_dump({"architecture": "lifted", "input_height_px": 96, "input_width_px": 160,
                                      "fx_px": 67.0, "baseline_m": 0.12, "n_voxels": 64, "voxel_size_m": 0.1,
                                      "x_min_m": -3.2, "y_min_m": -6.2, "z_min_m": 0.0, "decoder": "sparse"}))
    cfg = fast_config("occupancy.n_voxels=64", "occupancy.voxel_size_m=0.1", "perception.backend=stereovoxelnet",
                      f"perception.model={preset}", f"perception.checkpoint={tmp_path / 'net.pt'}",
                      "early_exit.policy=paper", "trial.latency=none", "trial.timeout_s=1.5")
    model_cfg = load_model_config(preset)
    save_checkpoint(tmp_path / "net.pt", build_model(model_cfg, seed=0), model_cfg, cfg.camera.model())
    result = run_trial(open_world(), cfg, tmp_path / "t")
    rows = read_steps(tmp_path / "t" / "steps.csv")
    levels = {int(r["level"]) for r in rows}
    assert result.metrics.outcome == "timeout" and levels <= {1, 2, 3, 4} and len(levels) > 1
    assert all(float(r["macs"]) > 0 for r in rows)


def test_release_free_heap_is_a_no_op_where_the_c_library_has_no_malloc_trim(monkeypatch):
    # Every trial ends with it, so on macOS, musl or Windows (no glibc) it must decline, not raise.
    import ctypes

    class NoTrim:
        def __init__(self, name):
            pass

    monkeypatch.setattr(ctypes, "CDLL", NoTrim)
    assert release_free_heap() is False
