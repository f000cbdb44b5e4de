"""Sweep and tune files through the strict config loader: what they mean, and one clear line for every mistake."""

import pytest
import yaml

from simnav import cli
from simnav.errors import ConfigError
from simnav.experiments.specs import ParamSpec, SweepSpec, TuneSpec, load_sweep, read_tune
from simnav.resources import configs_dir

SWEEP = {"name": "s", "set": ["trial.progress=false"], "grid": {"early_exit.policy": ["always-full", "paper"]},
         "worlds": ["random:cluttered:2"], "seeds": [0, 1]}
TUNE = {"name": "t", "params": {"early_exit.lookahead_s": {"type": "float", "low": 0.0, "high": 3.0}},
        "worlds": ["random:cluttered:2"]}


def write(tmp_path, data, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data) if isinstance(data, dict) else data)
    return path


def test_the_tiny_sweep_means_what_it_says():
    spec = load_sweep(configs_dir() / "sweeps" / "tiny.yaml")
    assert spec.name == "tiny" and spec.configs == () and spec.worlds == ("random:cluttered:2",)
    assert spec.seeds == (0, 1) and "perception.backend=oracle" in spec.set
    assert spec.variants() == [("policy-always-full", ("early_exit.policy=always-full",)),
                               ("policy-hysteresis", ("early_exit.policy=hysteresis",))]


def test_cases_run_with_every_grid_point_in_file_order(tmp_path):
    cases = {"sgbm": ["perception.backend=sgbm"],
             "narrow": ["perception.backend=stereovoxelnet", "perception.model=lifted-sgbm-narrow"]}
    spec = load_sweep(write(tmp_path, yaml.safe_dump({**SWEEP, "cases": cases}, sort_keys=False)))
    assert spec.variants() == [
        ("sgbm__policy-always-full", ("perception.backend=sgbm", "early_exit.policy=always-full")),
        ("sgbm__policy-paper", ("perception.backend=sgbm", "early_exit.policy=paper")),
        ("narrow__policy-always-full", (*cases["narrow"], "early_exit.policy=always-full")),
        ("narrow__policy-paper", (*cases["narrow"], "early_exit.policy=paper"))]
    alone = load_sweep(write(tmp_path, yaml.safe_dump({**SWEEP, "cases": cases, "grid": None}, sort_keys=False)))
    assert alone.variants() == [("sgbm", ("perception.backend=sgbm",)), ("narrow", tuple(cases["narrow"]))]


def test_a_case_the_config_refuses_is_named_before_any_trial_runs(tmp_path, capsys):
    path = write(tmp_path, {**SWEEP, "cases": {"typo": ["perception.backnd=sgbm"]}})
    assert cli.run(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "configuration typo__policy-always-full" in err[0] and "perception.backnd" in err[0]
    assert not (tmp_path / "out" / "typo__policy-always-full").exists()


def test_defaults_preset_paths_and_empty_sections(tmp_path):
    (tmp_path / "preset.yaml").write_text("trial:\n  timeout_s: 3\n")
    # Sections whose entries are all commented out read as null; they mean "none", as they always did.
    path = write(tmp_path, "configs: [preset.yaml]\nset:\ngrid:\n  # early_exit.policy: [paper]\nworlds: [office]\n",
                 "my-sweep.yaml")
    spec = load_sweep(path)
    assert spec.name == "my-sweep" and spec.seeds == (0,) and spec.set == () and spec.grid == {}
    assert spec.configs == (str(tmp_path / "preset.yaml"),)
    assert spec.variants() == [("base", ())]


@pytest.mark.parametrize(("changes", "message"), [
    ({"budget": 3}, "budget: unknown key; allowed keys are cases, configs, grid, name, seeds, set, worlds"),
    ({"worlds": []}, "worlds: must not be empty"),
    ({"worlds": None}, "worlds: expected list of str"),
    ({"seeds": [0, -1]}, r"seeds\[1\]: must be >= 0; got -1"),
    ({"seeds": [True]}, r"seeds\[0\]: expected an integer"),
    ({"grid": {"early_exit.policy": []}}, "grid.early_exit.policy: must not be empty"),
    ({"grid": {"early_exit.policy": "paper"}}, "grid.early_exit.policy: expected list of Any"),
    ({"set": "trial.progress=false"}, "set: expected list of str"),
    ({"name": "a/b"}, "name: 'a/b' must be a plain folder name"),
    ({"cases": {"sgbm": "perception.backend=sgbm"}}, "cases.sgbm: expected list of str"),
    ({"cases": {"../up": ["perception.backend=sgbm"]}}, r"cases.../up: a case name is a folder name"),
])
def test_bad_sweep_files_are_one_line_naming_the_file_and_key(tmp_path, changes, message):
    data = {**SWEEP, **changes}
    path = write(tmp_path, data)
    with pytest.raises(ConfigError, match=message) as info:
        load_sweep(path)
    assert str(info.value).startswith(f"sweep {path}: ") and "\n" not in str(info.value)


def test_a_sweep_without_worlds_is_refused_by_the_command_in_one_line(tmp_path, capsys):
    path = write(tmp_path, {k: v for k, v in SWEEP.items() if k != "worlds"})
    assert cli.run(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"simnav sweep: error: sweep {path}: worlds: missing; this key is required"]


@pytest.mark.parametrize(("param", "message"), [
    ({"type": "integer", "low": 1, "high": 2}, r"type: must be one of int, float, categorical"),
    ({"low": 1, "high": 2}, r"\.type: missing"),
    ({"type": "int", "low": 1.5, "high": 2}, r"low: expected an integer for an int parameter"),
    ({"type": "float", "low": 1.0}, r"high: missing; a float parameter needs low and high"),
    ({"type": "float", "low": 2.0, "high": 1.0}, "low 2.0 is above high 1.0"),
    ({"type": "float", "low": 0.0, "high": 1.0, "log": True}, "a log scale needs low > 0"),
    ({"type": "float", "low": 0.0, "high": 1.0, "step": 0}, r"step: must be > 0"),
    ({"type": "float", "low": 0.0, "high": 1.0, "choices": [1]}, "choices: unknown key for a float parameter"),
    ({"type": "categorical", "choices": [1], "low": 0}, "low: unknown key for a categorical parameter"),
    ({"type": "categorical", "choices": []}, "choices: give a non-empty list"),
    ({"type": "float", "low": 0.0, "high": 1.0, "mean": 0.5}, r"\.mean: unknown key"),
    ("0..1", "expected a mapping of"),
])
def test_bad_parameters_are_one_line_naming_the_parameter(tmp_path, param, message):
    path = write(tmp_path, {**TUNE, "params": {"early_exit.lookahead_s": param}})
    with pytest.raises(ConfigError, match=message) as info:
        read_tune(path)
    text = str(info.value)
    assert text.startswith(f"tune {path}: params.early_exit.lookahead_s") and "\n" not in text


@pytest.mark.parametrize(("changes", "message"), [
    ({"trials": 0}, "trials: must be >= 1; got 0"),
    ({"sampler": "grid"}, "sampler: must be one of tpe, nsga2, random"),
    ({"seed": -1}, "seed: must be >= 0"),
    ({"params": {}}, "params: the search space is empty"),
])
def test_bad_tune_settings_are_one_line_naming_the_key(tmp_path, changes, message):
    with pytest.raises(ConfigError, match=message):
        read_tune(write(tmp_path, {**TUNE, **changes}))


def test_a_tune_file_keeps_its_parameter_types_and_its_point_is_a_sweep(tmp_path):
    path = write(tmp_path, {**TUNE, "set": ["early_exit.policy=hysteresis"], "params": {
        "early_exit.clear_ticks_to_coarsen": {"type": "int", "low": 1, "high": 10},
        "early_exit.lookahead_s": {"type": "float", "low": 0, "high": 3, "log": False},
        "early_exit.min_level": {"type": "categorical", "choices": [1, 2]}}})
    spec = read_tune(path)
    assert isinstance(spec, TuneSpec) and (spec.trials, spec.sampler, spec.seed, spec.seeds) == (20, "tpe", 0, (0,))
    assert spec.params["early_exit.clear_ticks_to_coarsen"] == ParamSpec(type="int", low=1, high=10)
    assert spec.params["early_exit.lookahead_s"].extremes() == (0.0, 3.0)
    assert spec.params["early_exit.min_level"].extremes() == (1, 2)
    point = spec.point({"early_exit.min_level": 2, "early_exit.lookahead_s": 0.5})
    assert isinstance(point, SweepSpec) and point.grid == {} and point.name.startswith("t:p-")
    assert point.set == ("early_exit.policy=hysteresis", "early_exit.lookahead_s=0.5", "early_exit.min_level=2")


def test_every_shipped_tune_file_reads():
    for path in sorted((configs_dir() / "tune").glob("*.yaml")):
        spec = read_tune(path)
        assert spec.name == path.stem and spec.params and spec.worlds
