"""The `device` latency model: a profile's cost of each tick's work, the same on a slow host as on a fast one."""

import time

import pytest
import yaml
from trial_worlds import open_world, wall_world

from simnav.agents.base import AgentStep
from simnav.agents.stereo_dwa import StereoDwaAgent
from simnav.cli import run
from simnav.errors import ConfigError
from simnav.trials.calibration import (
    StageMeasurer,
    calibrate_device,
    calibrate_evidence,
    drive_and_collect,
    fit_stage,
    measure_round_robin,
    write_profile,
)
from simnav.trials.device import load_device_profile, perception_stages
from simnav.trials.records import read_steps
from simnav.trials.runner import run_trial
from simnav.types import ComputeRecord, Twist

#: A profile with round numbers, so the expected delays can be worked out by hand.
PROFILE = {
    "name": "round-numbers", "description": "test computer", "source": "this test",
    "stages": {
        "planning": {"fixed_ms": 10.0, "ms_per": {"trajectories": 0.01, "replans": 20.0}},
        "mapping": {"fixed_ms": 5.0, "ms_per": {"kvoxels": 2.0}},
        "sgbm": {"fixed_ms": 1.0, "ms_per": {"mega_pixel_disparities": 100.0}},
        "oracle": {"fixed_ms": 0.0, "ms_per": {"megapixels": 50.0}},
        "stereovoxelnet/lifted": {"fixed_ms": 3.0, "ms_per": {"gmacs": 100.0}},
    },
}

#: steps.csv columns that are this host's wall time: everything else must not depend on the host.
WALL_COLUMNS = {"perception_ms", "mapping_ms", "planner_ms", "render_ms", "physics_ms"}


@pytest.fixture
def profile_path(tmp_path):
    path = tmp_path / "round-numbers.yaml"
    path.write_text(yaml.safe_dump(PROFILE))
    return path


def test_a_ticks_delay_is_the_profiles_cost_of_its_work(profile_path):
    profile = load_device_profile(profile_path)
    perceived = AgentStep(Twist(), ComputeRecord(macs=2 * 10**9, level=4), mapped_voxels=3000, trajectories=200,
                          replans=1)
    # planning 10 + 0.01 * 200 + 20, network 3 + 100 * 2, mapping 5 + 2 * 3
    assert profile.tick_ms("stereovoxelnet/lifted", perceived) == pytest.approx(32.0 + 203.0 + 11.0)
    skipped = AgentStep(Twist(), ComputeRecord(level=0), trajectories=200)
    assert profile.tick_ms("stereovoxelnet/lifted", skipped) == pytest.approx(12.0)  # planning only
    sgbm = AgentStep(Twist(), ComputeRecord(level=4, pixels=10**6, pixel_disparities=64 * 10**6))
    assert profile.tick_ms("sgbm", sgbm) == pytest.approx(10.0 + 1.0 + 6400.0 + 5.0)


def test_a_network_preset_without_its_own_stage_is_charged_as_its_architecture_plus_its_sgbm(profile_path,
                                                                                             fast_config):
    profile = load_device_profile(profile_path)
    cfg = fast_config("perception.backend=stereovoxelnet", "perception.model=lifted-sgbm")
    stage = profile.resolve(perception_stages(cfg))
    assert stage == "stereovoxelnet/lifted"  # the profile has no lifted-sgbm stage: the lifted layers' cost
    step = AgentStep(Twist(), ComputeRecord(macs=10**9, level=4, pixel_disparities=2 * 10**6))
    # planning 10, network 3 + 100 * 1, SGBM inside it 1 + 100 * 2, mapping 5
    assert profile.tick_ms(stage, step) == pytest.approx(10.0 + 103.0 + 201.0 + 5.0)
    with pytest.raises(ConfigError, match=r"no cost model for stage 'stereovoxelnet/sim'.*calibrate-device"):
        profile.resolve(perception_stages(fast_config("perception.backend=stereovoxelnet",
                                                      "perception.model=sim")))


def test_a_networks_sgbm_is_charged_at_the_evidence_stage_where_the_profile_has_one(profile_path, fast_config):
    data = yaml.safe_load(profile_path.read_text())
    data["stages"]["sgbm_evidence"] = {"fixed_ms": 2.0, "ms_per": {"mega_pixel_disparities": 10.0, "megapixels": 100.0}}
    profile_path.write_text(yaml.safe_dump(data))
    profile = load_device_profile(profile_path)
    stage = profile.resolve(perception_stages(fast_config("perception.backend=stereovoxelnet",
                                                          "perception.model=lifted-sgbm")))
    step = AgentStep(Twist(), ComputeRecord(macs=10**9, level=4, pixels=250_000, pixel_disparities=2 * 10**6))
    # planning 10, network 3 + 100 * 1, its SGBM 2 + 10 * 2 + 100 * 0.25 (not the sgbm stage's 1 + 100 * 2), mapping 5
    assert profile.tick_ms(stage, step) == pytest.approx(10.0 + 103.0 + 47.0 + 5.0)
    # The SGBM backend itself is still charged at its own stage.
    sgbm = AgentStep(Twist(), ComputeRecord(level=4, pixels=10**6, pixel_disparities=64 * 10**6))
    assert profile.tick_ms("sgbm", sgbm) == pytest.approx(10.0 + 1.0 + 6400.0 + 5.0)


def test_the_evidence_stage_is_fitted_to_sgbm_on_each_networks_image(fast_config):
    cfg = fast_config()
    frames, _, _ = drive_and_collect("office", cfg, 3)
    stage = calibrate_evidence(cfg, frames, ("lifted-sgbm", "lifted-sgbm-half", "lifted-sgbm-rows", "lifted"))
    full, half, rows = ({"pixels": w * h, "pixel_disparities": w * h * d}
                        for w, h, d in ((448, 256, 64), (224, 128, 32), (448, 64, 64)))
    assert stage.ms(full) > stage.ms(rows) > 0 and stage.ms(full) > stage.ms(half) > 0
    assert calibrate_evidence(cfg, frames, ("lifted", "sim")) is None  # no network takes SGBM's evidence


class SlowHostAgent(StereoDwaAgent):
    """The default agent on a host that is `extra_s` slower per tick (another job shares its cores)."""

    def __init__(self, cfg, extra_s: float):
        super().__init__(cfg)
        self.extra_s = extra_s

    def act(self, frame, odometry):
        time.sleep(self.extra_s)
        return super().act(frame, odometry)


def host_independent_columns(folder):
    return [{k: v for k, v in row.items() if k not in WALL_COLUMNS} for row in read_steps(folder / "steps.csv")]


def test_device_latency_gives_the_same_trial_on_a_slower_host(tmp_path, fast_config, profile_path):
    cfg = fast_config("perception.backend=oracle", f"trial.device={profile_path}", "trial.timeout_s=3")
    fast = run_trial(wall_world(), cfg, tmp_path / "fast", agent=StereoDwaAgent(cfg))
    slow = run_trial(wall_world(), cfg, tmp_path / "slow", agent=SlowHostAgent(cfg, extra_s=0.06))
    assert host_independent_columns(fast.out_dir) == host_independent_columns(slow.out_dir)
    delays = {float(r["latency_s"]) for r in read_steps(fast.out_dir / "steps.csv")}
    assert min(delays) >= 0.01  # the profile's planning cost at least: the delay is the model's, not zero

    # With this host's measured time the same slow-down changes what the robot does.
    measured = fast_config("perception.backend=oracle", "trial.latency=measured", "trial.timeout_s=3")
    slow_measured = run_trial(wall_world(), measured, tmp_path / "slow-measured",
                              agent=SlowHostAgent(measured, extra_s=0.06))
    assert all(float(r["latency_s"]) >= 0.06 for r in read_steps(slow_measured.out_dir / "steps.csv"))


def test_the_shipped_profile_models_every_built_in_backend():
    profile = load_device_profile("project-machine")
    for stage in ("planning", "mapping", "oracle", "sgbm", "stereovoxelnet/lifted", "stereovoxelnet/sim", "plugin"):
        assert profile.stage(stage).ms({}) >= 0.0
    network = profile.stage("stereovoxelnet/lifted")
    assert network.ms({"macs": 2 * 10**9}) > network.ms({"macs": 10**9})  # more work costs more


def test_a_stage_fit_recovers_its_costs_and_ignores_a_slowed_call():
    # 10 ms + 2 ms per rollout + 30 ms per search, one call slowed by 40 ms
    work = [{"trajectories": t, "replans": r} for t, r in [(1, 0), (2, 0), (4, 0), (3, 1), (1, 1), (2, 0), (4, 1)]]
    ms = [10 + 2 * w["trajectories"] + 30 * w["replans"] for w in work]
    ms[2] += 40
    model = fit_stage(work, ms, ("trajectories", "replans"))
    assert model.fixed_ms == pytest.approx(10, abs=1e-3) and model.error_ms == pytest.approx(0, abs=1e-3)
    assert model.ms_per == {"trajectories": pytest.approx(2, abs=1e-3), "replans": pytest.approx(30, abs=1e-3)}
    # One work size only: the whole time is charged per unit, so it scales with the image.
    single = fit_stage([{"pixels": 2e6}] * 3, [10, 12, 11], ("megapixels",))
    assert single.fixed_ms == 0 and single.ms_per["megapixels"] == pytest.approx(5.5)


def test_calibration_measures_a_profile_that_a_trial_runs_with(tmp_path, fast_config):
    cfg = fast_config()
    profile = calibrate_device(cfg, "tiny-host", world="office", frames=3, models=())
    assert {"planning", "mapping", "oracle", "sgbm", "plugin"} <= set(profile.stages)
    assert profile.stage("sgbm").ms_per["mega_pixel_disparities"] > 0
    assert profile.stage("oracle").ms_per["megapixels"] > 0
    path = tmp_path / "tiny-host.yaml"
    write_profile(profile, path)
    loaded = load_device_profile(path)  # written to 4 significant digits
    work = {"pixels": 15360, "pixel_disparities": 15360 * 64, "voxels": 500, "trajectories": 300, "replans": 1}
    assert {k: m.ms(work) for k, m in loaded.stages.items()} == \
        {k: pytest.approx(m.ms(work), rel=1e-3) for k, m in profile.stages.items()}
    result = run_trial(open_world(timeout_s=1.0), fast_config(f"trial.device={path}"), tmp_path / "t")
    delays = [float(r["latency_s"]) for r in read_steps(result.out_dir / "steps.csv")]
    assert delays and min(delays) > 0


def test_unknown_or_malformed_profiles_are_refused_in_one_line(tmp_path, fast_config, profile_path):
    with pytest.raises(ConfigError, match=r"trial.device: devices preset 'no-such' not found; known presets: .*"
                                          r"project-machine"):
        load_device_profile("no-such")
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**PROFILE, "stages": {**PROFILE["stages"],
                                                         "mapping": {"fixed_ms": -1.0}}}))
    with pytest.raises(ConfigError, match=r"bad.yaml: mapping.fixed_ms: expected a non-negative number, got -1.0"):
        load_device_profile(bad)
    cfg = fast_config(f"trial.device={profile_path}", "perception.backend=stereovoxelnet", "perception.model=sim")
    with pytest.raises(ConfigError, match=r"no cost model for stage 'stereovoxelnet/sim'.*calibrate-device"):
        run_trial(open_world(), cfg, tmp_path / "t", agent=SlowHostAgent(fast_config(), 0.0))
    assert not (tmp_path / "t").exists()


def test_calibrate_device_cli_refuses_a_folder_as_its_output(tmp_path, capsys):
    assert run(["calibrate-device", "--out", str(tmp_path)]) == 2
    assert "expected a .yaml file path" in capsys.readouterr().err



def test_the_stages_are_timed_frame_by_frame_so_a_host_drift_reaches_them_alike():
    calls = []
    host_ms = [10.0, 20.0, 40.0]  # the host slows down as the calibration goes on: one step per two calls

    def stage(name: str, rate: float) -> StageMeasurer:
        def measure(i: int) -> list:
            host = host_ms[sum(1 for _, frame in calls if frame != "warm-up") // 2]
            calls.append((name, i))
            return [({"voxels": v}, host * rate * (1 + v / 1000)) for v in (0, 1000)]
        return StageMeasurer(("kvoxels",), measure, lambda: calls.append((name, "warm-up")))

    stages = measure_round_robin({"a": stage("a", 1.0), "b": stage("b", 2.0)}, 3)
    assert calls == [("a", "warm-up"), ("b", "warm-up"), ("a", 0), ("b", 0), ("a", 1), ("b", 1), ("a", 2), ("b", 2)]
    # Both stages met the same host on every frame, so their costs keep the ratio of their work, 2x (stage after
    # stage, b would have met only the slower hosts and come out 8x a).
    assert stages["b"].fixed_ms == pytest.approx(2 * stages["a"].fixed_ms)
    assert stages["b"].ms_per["kvoxels"] == pytest.approx(2 * stages["a"].ms_per["kvoxels"])
