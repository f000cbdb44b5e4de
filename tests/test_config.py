from pathlib import Path

import numpy as np
import pytest
import yaml

from simnav.config import (
    REMOVED_KEYS,
    RENAMED_KEYS,
    CameraConfig,
    SimnavConfig,
    format_override,
    load_config,
    parse_override,
    save_config,
    to_dict,
)
from simnav.errors import ConfigError
from simnav.resources import configs_dir


def test_defaults_are_valid_and_resolve_camera():
    cfg = load_config()
    cam = cfg.camera.model()
    assert cam.cx_px == pytest.approx((cfg.camera.width_px - 1) / 2)
    assert cfg.camera.baseline_m == pytest.approx(0.12)


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("camera.fx_px=-1", "camera.fx_px: must be > 0"),
        ("camera.fx_px=0", "camera.fx_px: must be > 0"),
        ("camera.near_m=0", "camera.near_m: must be > 0"),
        ("camera.bogus=1", "camera.bogus: unknown key; allowed keys are"),
        ("camera.renderer=opengl", "camera.renderer: must be one of auto, tiny, egl"),
        ("camera.width_px=3.5", "camera.width_px: expected an integer"),
        ("robot.max_v_mps=3", "robot.max_v_mps: must be <= 2.0"),
        ("occupancy.n_voxels=48", "occupancy.n_voxels: must be one of"),
        ("physics.rate_hz=fast", "physics.rate_hz: expected an integer"),
        ("nosection.key=1", "nosection: unknown key"),
    ],
)
def test_bad_values_name_the_key(override, fragment):
    with pytest.raises(ConfigError) as err:
        load_config(overrides=[override])
    assert fragment in str(err.value)
    assert "\n" not in str(err.value)


def test_files_then_overrides_stack(tmp_path: Path):
    a = tmp_path / "a.yaml"
    a.write_text("camera:\n  width_px: 320\n  height_px: 200\n")
    b = tmp_path / "b.yaml"
    b.write_text("camera:\n  width_px: 400\n")
    cfg = load_config(SimnavConfig, [a, b], ["camera.fx_px=100"])
    assert (cfg.camera.width_px, cfg.camera.height_px, cfg.camera.fx_px) == (400, 200, 100.0)


def test_override_values_are_yaml_typed():
    assert parse_override("world.light_direction=[1, 2, 3]") == {"world": {"light_direction": [1, 2, 3]}}
    cfg = load_config(overrides=["world.light_direction=[1, 2, 3]", "world.randomize_textures=true"])
    assert cfg.world.light_direction == (1.0, 2.0, 3.0)
    assert cfg.world.randomize_textures is True
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        parse_override("camera.width_px")


def test_far_must_exceed_near():
    with pytest.raises(ConfigError, match="camera.far_m"):
        CameraConfig(near_m=5.0, far_m=1.0).model()


def test_malformed_and_missing_files(tmp_path: Path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera: [unclosed\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_config(files=[bad])
    with pytest.raises(ConfigError, match="not found"):
        load_config(files=[tmp_path / "missing.yaml"])


def test_saved_config_loads_back_identically(tmp_path: Path):
    cfg = load_config(overrides=["seed=7", "camera.width_px=320", "sensor.noise_std=0"])
    save_config(cfg, tmp_path / "config.yaml")
    assert load_config(files=[tmp_path / "config.yaml"]) == cfg
    assert yaml.safe_load((tmp_path / "config.yaml").read_text()) == to_dict(cfg)


# Preset folders whose files are partial SimnavConfigs; the others have their own schema and loader.
SIMNAV_PRESET_DIRS = {"camera", "data", "occupancy", "sensor", "trials"}


def _presets(dirs: set[str]) -> list[Path]:
    return sorted(p for p in configs_dir().rglob("*.yaml") if p.relative_to(configs_dir()).parts[0] in dirs)


def test_every_preset_folder_has_a_loader():
    known = SIMNAV_PRESET_DIRS | {"devices", "models", "sweeps", "training", "tune"}
    assert {p.name for p in configs_dir().iterdir() if p.is_dir()} <= known


@pytest.mark.parametrize("preset", _presets(SIMNAV_PRESET_DIRS), ids=lambda p: str(p.relative_to(configs_dir())))
def test_every_shipped_preset_loads(preset: Path):
    load_config(files=[preset])


@pytest.mark.parametrize("preset", _presets({"models"}), ids=lambda p: p.stem)
def test_every_model_preset_loads(preset: Path):
    from simnav.perception.stereovoxelnet import load_model_config

    load_model_config(preset)


@pytest.mark.parametrize("preset", _presets({"sweeps"}), ids=lambda p: p.stem)
def test_every_sweep_is_valid(preset: Path, tmp_path: Path):
    from simnav.experiments.jobs import sweep_jobs, validate_sweep
    from simnav.experiments.specs import load_sweep

    spec = load_sweep(preset)
    validate_sweep(spec, sweep_jobs(spec, tmp_path))


@pytest.mark.parametrize("preset", _presets({"training"}), ids=lambda p: p.stem)
def test_every_training_preset_loads(preset: Path):
    from simnav.training.config import load_training_config

    load_training_config([preset])


@pytest.mark.parametrize("preset", _presets({"devices"}), ids=lambda p: p.stem)
def test_every_device_profile_loads(preset: Path):
    from simnav.trials.device import load_device_profile

    assert load_device_profile(preset.stem).name == preset.stem


@pytest.mark.parametrize("preset", _presets({"tune"}), ids=lambda p: p.stem)
def test_every_tune_file_loads(preset: Path):
    from simnav.experiments.tune import load_tune

    load_tune(preset)


@pytest.mark.parametrize("text, value", [("1e-6", 1e-6), ("1.0e12", 1e12), ("-2E3", -2000.0), ("+.5e1", 5.0)])
def test_numbers_with_an_exponent_parse_as_numbers(text, value):
    # YAML 1.1 reads "1e-6" (no dot) as a string; users write numbers like that.
    assert parse_override(f"a.b={text}") == {"a": {"b": value}}


def test_exponent_numbers_reach_the_config_from_overrides_and_files(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text("camera:\n  far_m: 1.5e1\n")
    cfg = load_config(files=[path], overrides=["camera.near_m=1e-2"])
    assert (cfg.camera.near_m, cfg.camera.far_m) == (0.01, 15.0)


def test_a_field_of_view_beyond_170_degrees_is_refused():
    # fx_px=1e-6 and voxels of 1e-9 m through the CLI: test_bad_inputs.py
    with pytest.raises(ConfigError, match="fy_px 10 px gives a"):
        load_config(overrides=["camera.fy_px=10"])


@pytest.mark.parametrize("value", [True, False, None, 0, -3, 10**12, 0.1, -0.4, 1e-6, 1e16, 2.0, "oracle",
                                   "always-full", "barn:1", "", " padded ", "true", "1.0", "null", "a: b", "[1]",
                                   "x # y", "é", [1, 2], [0.4, -0.3, 1.0], ["a", "true"], {"a": [1, "b"]}, (1, 2)])
def test_format_override_is_what_parse_override_reads_back(value):
    expected = list(value) if isinstance(value, tuple) else value
    assert parse_override(format_override("a.b", value)) == {"a": {"b": expected}}


def test_format_override_writes_plain_values_as_a_user_would():
    assert format_override("early_exit.policy", "always-full") == "early_exit.policy=always-full"
    assert format_override("costmap.miss_log_odds", -0.4) == "costmap.miss_log_odds=-0.4"
    assert format_override("trial.progress", False) == "trial.progress=false"
    assert format_override("perception.checkpoint", None) == "perception.checkpoint=null"
    assert format_override("world.light_direction", (0.4, -0.3, 1.0)) == "world.light_direction=[0.4, -0.3, 1.0]"
    assert format_override("perception.model", "true") == 'perception.model="true"'
    assert format_override("seed", np.int64(3)) == "seed=3" and format_override("x", np.float32(0.5)) == "x=0.5"
    with pytest.raises(TypeError, match="cannot write"):
        format_override("a", object())


def test_list_items_are_range_checked_and_required_keys_named():
    from dataclasses import dataclass

    from simnav.config import build_config, spec

    @dataclass(frozen=True)
    class Section:
        name: str = spec(min_len=1)
        levels: tuple[int, ...] = spec((1,), ge=1, le=4, min_len=1)
        weights: dict[str, float] = spec(None)

    assert build_config(Section, {"name": "a", "weights": {"x": 1}}).weights == {"x": 1.0}
    for data, message in [({}, "s.name: missing; this key is required"),
                          ({"name": "a", "levels": [1, 5]}, r"s.levels\[1\]: must be <= 4; got 5"),
                          ({"name": "a", "levels": []}, "s.levels: must not be empty"),
                          ({"name": "a", "weights": {"x": "heavy"}}, "s.weights.x: expected a number")]:
        with pytest.raises(ConfigError, match=message):
            build_config(Section, data, "s.")


def _has_key(dotted: str) -> bool:
    """Whether `dotted` names a field of SimnavConfig."""
    import dataclasses

    cls: object = SimnavConfig
    for part in dotted.split("."):
        fields = {f.name: f for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else {}
        if part not in fields:
            return False
        cls = fields[part].default_factory if callable(fields[part].default_factory) else None
    return True


@pytest.mark.parametrize("old, new", sorted(RENAMED_KEYS.items()))
def test_a_renamed_key_names_its_new_name_in_one_line(old: str, new: str, tmp_path: Path):
    assert _has_key(new) and not _has_key(old)
    section, name = old.split(".")
    preset = tmp_path / "old.yaml"
    preset.write_text(f"{section}:\n  {name}: 1\n")
    for files, overrides in (([preset], []), ([], [f"{old}=1"])):
        with pytest.raises(ConfigError) as err:
            load_config(SimnavConfig, files, overrides)
        assert str(err.value) == f"{old} was renamed {new}; use that"


@pytest.mark.parametrize("old", sorted(REMOVED_KEYS))
def test_a_removed_key_says_what_to_do_instead(old: str):
    assert not _has_key(old)
    with pytest.raises(ConfigError) as err:
        load_config(overrides=[f"{old}=0.6"])
    assert str(err.value).startswith(f"{old} is no longer a setting: ") and "\n" not in str(err.value)
    assert "costmap.footprint_padding_m" in str(err.value)


def test_renamed_keys_are_looked_up_from_the_top_of_simnav_config_only():
    # A mapping nested elsewhere, or another config class, gets the ordinary unknown-key error.
    from simnav.training import TrainingConfig

    with pytest.raises(ConfigError, match="max_vel_x: unknown key"):
        load_config(TrainingConfig, overrides=["max_vel_x=1"])
