"""The command line: real renders, and one clear line with exit code 2 for bad render input (the catalogue of bad
inputs across commands, run as subprocesses, is test_bad_inputs.py)."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from simnav.cli import run

SMALL = ["--set", "camera.width_px=160", "--set", "camera.height_px=96", "--set", "camera.fx_px=67",
         "--set", "camera.fy_px=67", "--set", "world.texture_px=64"]


def test_render_writes_every_output(tmp_path: Path, capsys):
    out = tmp_path / "office"
    assert run(["render", "--world", "office", "--out", str(out), *SMALL]) == 0
    names = {"left.png", "right.png", "depth.npy", "occupancy.npz", "preview.png", "config.yaml"}
    assert {p.name for p in out.iterdir()} == names
    left = np.asarray(Image.open(out / "left.png"))
    assert left.shape == (96, 160, 3) and left.dtype == np.uint8 and left.std() > 5
    depth = np.load(out / "depth.npy")
    assert depth.dtype == np.float32 and depth.shape == (96, 160) and np.all(depth > 0)
    occupancy = np.load(out / "occupancy.npz")
    assert [occupancy[f"visible_{g}"].shape[0] for g in (8, 16, 32, 64)] == [8, 16, 32, 64]
    assert occupancy["visible_64"].sum() > 0
    # the top-level grid is the max-pool of the finest
    fine = occupancy["visible_64"].reshape(8, 8, 8, 8, 8, 8).max(axis=(1, 3, 5))
    np.testing.assert_array_equal(occupancy["visible_8"], fine)
    assert "wrote 6 files" in capsys.readouterr().out


def test_render_runs_perception_backends_and_scores_them(tmp_path: Path, capsys):
    out = tmp_path / "office"
    assert run(["render", "--world", "office", "--out", str(out), *SMALL,
                "--perception", "oracle", "--perception", "sgbm"]) == 0
    printed = capsys.readouterr().out
    # the oracle voxelises the true depth, so it scores perfectly against the visible occupancy; SGBM does not
    assert "oracle: IoU 1.00/1.00/1.00/1.00" in printed and "64^3 CD 0.00 m^2" in printed
    sgbm_line = next(line for line in printed.splitlines() if line.startswith("sgbm: IoU"))
    assert "1.00/1.00/1.00/1.00" not in sgbm_line
    occupancy = np.load(out / "occupancy.npz")
    np.testing.assert_array_equal(occupancy["oracle_64"], occupancy["visible_64"])
    assert occupancy["sgbm_64"].shape == (64, 64, 64) and occupancy["sgbm_64"].sum() > 0
    # left, right, depth (160 px wide), the truth from above and one top view per backend (96 px), 4 px gaps
    preview = np.asarray(Image.open(out / "preview.png"))
    assert preview.shape == (96, 3 * 160 + 3 * 96 + 5 * 4, 3)


def test_render_refuses_an_unknown_backend_before_rendering(tmp_path: Path, capsys):
    out = tmp_path / "out"
    assert run(["render", "--out", str(out), *SMALL, "--perception", "lidar"]) == 2
    err = capsys.readouterr().err.strip()
    assert "lidar" in err and "stereovoxelnet" in err and len(err.splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, fragment", [
    (["--world", "no_such_world"], "no_such_world"),
    (["--world", "barn:6"], "barn"),
    (["--world", "barn:9999"], "barn"),
    (["--world", "random:volcano:1"], "volcano"),
    (["--set", "camera.fx_px=0"], "camera.fx_px"),
    (["--set", "camera.fx_px=-5"], "camera.fx_px"),
    (["--set", "camera.near_m=0"], "camera.near_m"),
    (["--pose", "1.0"], "--pose"),
    (["--pose", "3.0,1.7,0"], "inside"),       # the big desk of the office stands there
    (["--pose", "100,100,0"], "outside"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path: Path, capsys, args, fragment):
    out = tmp_path / "out"
    assert run(["render", "--out", str(out), *SMALL, *args]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no staging folder left behind either


def test_malformed_world_file_and_mesh_without_uvs(tmp_path: Path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("obstacles: [ {box: {size: [1, 1]}\n")
    assert run(["render", "--world", str(bad), "--out", str(tmp_path / "a"), *SMALL]) == 2
    assert "bad.yaml" in capsys.readouterr().err
    mesh = tmp_path / "plain.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    scene = tmp_path / "mesh.yaml"
    scene.write_text("start: [0, 0, 0]\ngoal: [3, 0]\ngoal_tolerance_m: 0.5\ntimeout_s: 60\n"
                     "obstacles:\n  - mesh: {file: plain.obj}\n    position: [2, 2]\n")
    assert run(["render", "--world", str(scene), "--out", str(tmp_path / "b"), *SMALL]) == 2
    err = capsys.readouterr().err
    assert "plain.obj" in err and "UV" in err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_trial_rejects_unknown_backend_before_running(tmp_path: Path, capsys):
    assert run(["trial", "--perception", "lidar", "--out", str(tmp_path / "t")]) == 2
    assert "perception.backend" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()
