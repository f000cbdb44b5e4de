"""simnav distill-features: a separable feature extractor learns a trained lifted network's features."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch
import yaml

from simnav.cli import run
from simnav.config import SimnavConfig, load_config, to_dict
from simnav.data import generate_dataset
from simnav.errors import ConfigError
from simnav.perception.stereovoxelnet import build_model, load_checkpoint, load_model_config, save_checkpoint
from simnav.resources import configs_dir
from simnav.training.distill import DistillSettings, distill_features, relative_feature_error
from simnav.types import CameraModel

NETWORK_SIZED = ("camera.height_px=128", "occupancy.n_voxels=64", "occupancy.voxel_size_m=0.1")
SETTINGS = DistillSettings(steps=6, batch_pairs=2, lr=5e-3, warmup_steps=1, save_every=2)


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """(dataset, teacher checkpoint, student preset YAML) at the tiny dataset's 160x128 camera."""
    root = tmp_path_factory.mktemp("distill")
    data = root / "tiny"
    cfg = load_config(SimnavConfig, [configs_dir() / "data" / "tiny.yaml"], list(NETWORK_SIZED))
    generate_dataset(cfg, data)
    teacher_cfg = dataclasses.replace(load_model_config("lifted"), input_height_px=128, input_width_px=160,
                                      fx_px=67.0)
    camera = CameraModel(160, 128, 67.0, 67.0, 79.5, 63.5, 0.12, 0.05, 20.0)
    teacher = build_model(teacher_cfg, seed=1).eval()
    teacher_path = save_checkpoint(root / "teacher.pt", teacher, teacher_cfg, camera)
    student_yaml = root / "student.yaml"
    student_yaml.write_text(yaml.safe_dump({**to_dict(teacher_cfg), "separable_features": True}))
    return data, teacher_path, student_yaml


def test_the_student_learns_the_teachers_features_and_keeps_its_other_weights(setup, tmp_path):
    data, teacher_path, student_yaml = setup
    result = distill_features([data], str(student_yaml), teacher_path, tmp_path / "run", SETTINGS)
    student = load_checkpoint(result.student_path).model
    teacher = load_checkpoint(teacher_path).model
    assert student.config.separable_features and not teacher.config.separable_features
    # Outside the feature extractor, the student is the teacher.
    for key, value in teacher.state_dict().items():
        if not key.startswith("features."):
            assert torch.equal(student.state_dict()[key], value), key
    # On a training pair, the distilled features are closer to the teacher's than the fresh student's are.
    from simnav.training.sim_dataset import SimStereoDataset

    item = SimStereoDataset(data, "train")[0]
    images = torch.stack([item["left"], item["right"]])
    fresh = build_model(student.config, seed=0).eval()
    with torch.no_grad():
        target = teacher.features(images)
        before = relative_feature_error(fresh.features(images), target)
        after = relative_feature_error(student.features(images), target)
    assert after < 0.8 * before
    rows = (tmp_path / "run" / "distill_log.csv").read_text().splitlines()
    assert rows[0].startswith("step,loss") and len(rows) == 1 + SETTINGS.steps


def test_a_killed_run_resumed_ends_where_an_unbroken_one_does(setup, tmp_path, monkeypatch):
    data, teacher_path, student_yaml = setup
    whole = distill_features([data], str(student_yaml), teacher_path, tmp_path / "whole", SETTINGS)
    # Kill the second run in its fifth step: its state file holds step 4 (saved every 2).
    import simnav.training.distill as distill

    calls = {"n": 0}
    real = distill.relative_feature_error

    def dying(*args):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(distill, "relative_feature_error", dying)
    with pytest.raises(KeyboardInterrupt):
        distill_features([data], str(student_yaml), teacher_path, tmp_path / "split", SETTINGS)
    monkeypatch.setattr(distill, "relative_feature_error", real)
    assert torch.load(tmp_path / "split" / "distill-state.pt", weights_only=True)["step"] == 4
    resumed = distill_features([data], str(student_yaml), teacher_path, tmp_path / "split", SETTINGS, resume=True)
    a = load_checkpoint(whole.student_path).model.state_dict()
    b = load_checkpoint(resumed.student_path).model.state_dict()
    assert all(torch.allclose(a[k].float(), b[k].float(), atol=1e-6) for k in a)
    # The log holds every step once, the losses of the unbroken run's (the step times differ).
    logs = [[row.split(",")[:2] for row in (tmp_path / run / "distill_log.csv").read_text().splitlines()]
            for run in ("whole", "split")]
    assert logs[0] == logs[1] and len(logs[0]) == 1 + SETTINGS.steps
    with pytest.raises(ConfigError, match="already holds a distillation run; continue it with --resume"):
        distill_features([data], str(student_yaml), teacher_path, tmp_path / "whole", SETTINGS)


def test_a_student_that_differs_in_more_than_its_features_is_refused_with_one_line(setup, tmp_path, capsys):
    data, teacher_path, student_yaml = setup
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump({**yaml.safe_load(student_yaml.read_text()), "lift_samples": 3}))
    code = run(["distill-features", "--teacher", str(teacher_path), "--model", str(other), "--data", str(data),
                "--out", str(tmp_path / "run"), "--steps", "2"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "lift_samples 5 vs 3" in err[0]
    assert not (tmp_path / "run").exists()
