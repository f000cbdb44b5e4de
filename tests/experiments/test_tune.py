"""`simnav tune`: a few Optuna trials of tiny simulation trials on SQLite; resume; bad input."""

import sys

import pytest
import yaml

from simnav import cli
from simnav.config import SimnavConfig, load_config
from simnav.errors import ConfigError
from simnav.experiments.objectives import point_objectives
from simnav.experiments.rows import TrialRow
from simnav.experiments.tune import load_tune, run_tune

optuna = pytest.importorskip("optuna", reason="the tune extra is not installed")

# The tiny sweep's trial settings, with the hysteresis policy's parameters searched.
TINY_SET = ["trial.progress=false", "perception.backend=oracle", "trial.latency=fixed", "trial.latency_fixed_s=0.05",
            "trial.timeout_s=1.5", "camera.width_px=160", "camera.height_px=96", "camera.fx_px=67",
            "camera.fy_px=67", "occupancy.n_voxels=32", "occupancy.voxel_size_m=0.2", "world.texture_px=64",
            "early_exit.policy=hysteresis"]


def write_tune(tmp_path, **changes):
    data = {"name": "tiny-tune", "set": TINY_SET,
            "params": {"early_exit.clear_ticks_to_coarsen": {"type": "int", "low": 1, "high": 10},
                       "early_exit.lookahead_s": {"type": "float", "low": 0.0, "high": 3.0},
                       "early_exit.min_level": {"type": "categorical", "choices": [1, 2]}},
            "worlds": ["random:cluttered:2"], "seeds": [0], "trials": 2, "sampler": "random", "seed": 3}
    data.update(changes)
    path = tmp_path / "tune.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_tune_run_on_sqlite_resumes_and_the_study_holds_the_union(tmp_path):
    spec = load_tune(write_tune(tmp_path))
    out = tmp_path / "study"
    first = run_tune(spec, out, n_trials=2, progress=False)
    assert first.ran == 2 and first.total == 2 and (out / "study.db").is_file()
    second = run_tune(spec, out, n_trials=1, progress=False)
    assert second.ran == 1 and second.total == 3
    study = optuna.load_study(study_name="tiny-tune", storage=f"sqlite:///{out / 'study.db'}")
    assert len(study.trials) == 3
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    assert len({tuple(sorted(t.params.items())) for t in study.trials}) == 3  # the resumed run drew new points
    for t in study.trials:
        gmacs, success, collisions = t.values
        assert gmacs == 0.0 and 0.0 <= success <= 1.0 and collisions >= 0  # the oracle costs no MACs
        assert (out / "points").is_dir()
    assert (out / "pareto.md").read_text().startswith("# Tuning tiny-tune: Pareto front")
    assert (out / "pareto.png").stat().st_size > 0
    preset = load_config(SimnavConfig, [second.preset])
    chosen = second.chosen.params
    assert preset.early_exit.policy == "hysteresis"
    assert preset.early_exit.clear_ticks_to_coarsen == chosen["early_exit.clear_ticks_to_coarsen"]
    assert preset.early_exit.lookahead_s == pytest.approx(chosen["early_exit.lookahead_s"])
    assert "cp " in second.copy_command and "configs/" in second.copy_command


def test_objectives_are_means_over_the_point_and_failures_fail_the_point():
    rows = [TrialRow(config_id="p", world="a", seed=0, outcome="goal", success=True, collisions=0,
                     macs_per_sim_s=3e9),
            TrialRow(config_id="p", world="b", seed=0, outcome="collision", success=False, collisions=2,
                     macs_per_sim_s=1e9)]
    assert point_objectives(rows) == pytest.approx((2.0, 0.5, 1.0))
    with pytest.raises(RuntimeError, match="1 of 3 simulation trials failed, e.g. c seed 1: boom"):
        point_objectives([*rows, TrialRow.failed("p", "c", 1, "boom")])


@pytest.mark.parametrize(("changes", "message"), [
    ({"params": {"early_exit.no_such_key": {"type": "int", "low": 1, "high": 2}}}, "no_such_key"),
    ({"params": {}}, "params: the search space is empty"),
    ({"params": {"early_exit.clear_ticks_to_coarsen": {"type": "int", "low": 0, "high": 5}}},
     "clear_ticks_to_coarsen"),
    ({"params": {"early_exit.lookahead_s": {"type": "float", "low": 2.0, "high": 1.0}}}, "above high"),
    ({"worlds": []}, "worlds: must not be empty"),
    ({"budget": 3}, "budget: unknown key"),
])
def test_bad_tune_files_are_refused_naming_the_key(tmp_path, changes, message):
    with pytest.raises(ConfigError, match=message):
        load_tune(write_tune(tmp_path, **changes))


def test_an_unknown_world_is_refused(tmp_path):
    from simnav.errors import WorldError

    with pytest.raises(WorldError):
        load_tune(write_tune(tmp_path, worlds=["no-such-world"]))


def test_tune_without_optuna_says_which_extra_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "optuna", None)
    code = cli.run(["tune", str(write_tune(tmp_path)), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "pip install 'simnav[tune]'" in err


def test_the_shipped_tune_file_loads():
    from simnav.resources import configs_dir

    spec = load_tune(configs_dir() / "tune" / "hysteresis.yaml")
    assert set(spec.params) >= {"early_exit.clear_ticks_to_coarsen", "early_exit.lookahead_s",
                                            "early_exit.skip_ticks_when_clear"}
