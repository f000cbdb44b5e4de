"""examples/torch_depth.py: train the small stereo network on a tiny simnav dataset, then drive a trial with it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from simnav.cli import run
from simnav.config import SimnavConfig, load_config
from simnav.data import generate_dataset
from simnav.plugins import load_file
from simnav.resources import configs_dir
from simnav.trials.records import read_steps

ROOT = Path(__file__).resolve().parents[2]
TINY = ["trial.progress=false", "trial.latency=fixed", "trial.latency_fixed_s=0.05", "trial.timeout_s=3",
        "occupancy.n_voxels=32", "occupancy.voxel_size_m=0.2", "world.texture_px=64", "perception.threads=1"]


def load_example():
    return load_file(ROOT / "examples" / "torch_depth.py", "test", "examples/torch_depth.py")


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    """A checkpoint trained for a few seconds on the tiny dataset (160x96 px), and the dataset."""
    root = tmp_path_factory.mktemp("data") / "tiny"
    generate_dataset(load_config(SimnavConfig, [configs_dir() / "data" / "tiny.yaml"]), root)
    path = tmp_path_factory.mktemp("ckpt") / "tiny_depth.pt"
    report = load_example().train(root, path, steps=80)
    return path, root, report


def sets(*overrides: str) -> list[str]:
    return [arg for o in (*TINY, *overrides) for arg in ("--set", o)]


def test_training_teaches_it_disparity_on_held_out_frames(checkpoint):
    path, root, report = checkpoint
    example = load_example()
    assert report["epe_after_px"] < 0.6 * report["epe_before_px"]
    trained, meta = example.load_checkpoint(path)
    held_out = example.read_split(root, "test")
    untrained = example.TinyStereoNet(meta["max_disparity"])
    assert example.end_point_error(trained, held_out, 2) < 0.7 * example.end_point_error(untrained, held_out, 2)
    preset = load_config(SimnavConfig, [path.with_suffix(".camera.yaml")])
    assert (preset.camera.width_px, preset.camera.height_px, preset.camera.fx_px) == (160, 96, 67.0)


def test_a_short_trial_runs_it_from_its_checkpoint_and_camera(checkpoint, tmp_path, monkeypatch, capsys):
    path, _, _ = checkpoint
    monkeypatch.chdir(ROOT)
    out = tmp_path / "t"
    assert run(["trial", "--world", "random:cluttered:2", "--out", str(out), "--config",
                str(path.with_suffix(".camera.yaml")),
                *sets("perception.backend=examples.torch_depth:build", f"perception.checkpoint={path}")]) == 0
    assert "perception examples.torch_depth:build" in capsys.readouterr().out
    model, meta = load_example().load_checkpoint(path)
    rows = read_steps(out / "steps.csv")
    assert rows and all(int(r["macs"]) == model.macs(48, 80) > 0 for r in rows)
    assert all(float(r["perception_ms"]) > 0 for r in rows)
    assert json.loads((out / "metrics.json").read_text())["macs_per_tick"] == model.macs(48, 80)
    assert (out / "compute.png").is_file()


def test_another_camera_or_no_checkpoint_is_one_line(checkpoint, tmp_path, capsys):
    path, _, _ = checkpoint
    spec = f"perception.backend={ROOT / 'examples' / 'torch_depth.py'}:build"
    assert run(["trial", "--world", "random:cluttered:2", "--out", str(tmp_path / "t"),
                *sets(spec, f"perception.checkpoint={path}")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("simnav trial: error: camera: tiny_depth.pt was trained for another camera: width_px 448 "
                          "(trained 160)") and err.endswith(f"pass --config {path.with_suffix('.camera.yaml')}")
    assert run(["trial", "--world", "random:cluttered:2", "--out", str(tmp_path / "t"), *sets(spec)]) == 2
    assert "perception.checkpoint: examples/torch_depth.py needs one" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()
