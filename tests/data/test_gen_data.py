"""gen-data end to end on a tiny config: real pybullet renders, real files, resume, workers, verify, readers."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from simnav.cli import run
from simnav.config import SimnavConfig, load_config
from simnav.data import DatasetError, generate_dataset, verify_dataset
from simnav.data.layout import read_manifest, read_png, read_pyramid_npz
from simnav.perception.stereovoxelnet.network import normalize_images
from simnav.resources import configs_dir
from simnav.training.sim_dataset import SimStereoDataset
from simnav.voxels import max_pool

TINY = configs_dir() / "data" / "tiny.yaml"


def tiny_config(*overrides: str) -> SimnavConfig:
    return load_config(SimnavConfig, [TINY], list(overrides))


def digests(root: Path) -> dict[str, str]:
    """Every file of a dataset folder -> sha256 (the whole folder, metadata included)."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def reference(tiny_dataset: Path) -> Path:
    return tiny_dataset


def test_tiny_dataset_verifies_and_reads_back(reference: Path) -> None:
    report = verify_dataset(reference)
    assert report.num_samples == 8 and report.num_files == 8 * 5 + 6
    worlds = {s: {r.world for r in read_manifest(reference).values() if r.split == s} for s in report.splits}
    assert report.worlds == {s: len(w) for s, w in worlds.items()} and sum(report.worlds.values()) == 4
    for name in ("calib.json", "config.yaml", "manifest.jsonl", "dataset.json", "train.txt", "val.txt", "test.txt"):
        assert (reference / name).is_file()
    calib = json.loads((reference / "calib.json").read_text())
    assert calib["roi"]["n_voxels"] == 16 and calib["image_size_px"] == [160, 96]
    saved = load_config(SimnavConfig, [reference / "config.yaml"])
    assert saved == tiny_config()

    data = SimStereoDataset(reference, split="all", load_depth=True)
    assert len(data) == 8
    occupied = 0
    for k in range(len(data)):
        item = data[k]
        assert item["left"].shape == (3, 96, 160) and item["left"].dtype == torch.float32
        assert item["right"].shape == (3, 96, 160)
        left = read_png(reference / "left" / f"{item['id']}.png", "rgb")
        assert torch.equal(item["left"], normalize_images(left)[0])
        grids = item["voxel_grid"]
        assert [tuple(g.shape) for g in grids] == [(2, 2, 2), (4, 4, 4), (8, 8, 8), (16, 16, 16)]
        assert all(g.dtype == torch.float32 and set(g.unique().tolist()) <= {0.0, 1.0} for g in grids)
        fine = grids[-1].numpy() > 0.5
        for g, coarse in zip((8, 4, 2), grids[2::-1], strict=True):
            assert np.array_equal(max_pool(fine, 16 // g), coarse.numpy() > 0.5)
        occupied += int(fine.any())
        assert item["depth"].shape == (96, 160) and item["disparity"].shape == (96, 160)
    assert occupied >= 6  # poses are drawn near obstacles


def test_reader_area_averages_images_to_a_network_input_half_the_size(reference: Path) -> None:
    half = SimStereoDataset(reference, split="all", input_size=(80, 48))
    item = half[0]
    assert item["left"].shape == item["right"].shape == (3, 48, 80)
    left = read_png(reference / "left" / f"{item['id']}.png", "rgb").astype(np.float64)
    blocks = left.reshape(48, 2, 80, 2, 3).mean(axis=(1, 3))  # each input pixel is the mean of a 2x2 block
    expected = normalize_images(np.round(blocks).astype(np.uint8))[0]
    assert torch.allclose(item["left"], expected, atol=1.01 / 255 / 0.224)  # uint8 rounding, over ImageNet std
    assert [tuple(g.shape) for g in item["voxel_grid"]] == [(2, 2, 2), (4, 4, 4), (8, 8, 8), (16, 16, 16)]


def test_disparity_png_agrees_with_depth_png(reference: Path) -> None:
    calib = json.loads((reference / "calib.json").read_text())
    fx, baseline = calib["camera"]["fx_px"], calib["baseline_m"]
    checked = 0
    for record in read_manifest(reference).values():
        disparity = read_png(reference / "disparity" / f"{record.id}.png", "u16").astype(np.float64) / 256.0
        depth = read_png(reference / "depth" / f"{record.id}.png", "u16").astype(np.float64) / 1000.0
        both = (disparity > 0) & (depth > 0)
        # Invalid in one is invalid in the other, except disparities too large for the encoding (d >= 256 px).
        assert np.all((disparity > 0) == (depth > 0) | ((depth > 0) & (depth < fx * baseline / 255.0)))
        expected = fx * baseline / depth[both]
        # Depth is rounded to 1 mm, disparity to 1/256 px.
        tolerance = expected * 0.0005 / depth[both] + 1.0 / 512 + 1e-9
        assert np.all(np.abs(disparity[both] - expected) <= tolerance)
        checked += int(both.sum())
    assert checked > 10000


def test_splits_share_no_world(reference: Path) -> None:
    records = read_manifest(reference)
    world_splits: dict[str, set[str]] = {}
    for r in records.values():
        world_splits.setdefault(r.world, set()).add(r.split)
    assert all(len(s) == 1 for s in world_splits.values())
    listed = {}
    for split in ("train", "val", "test"):
        for line in (reference / f"{split}.txt").read_text().splitlines():
            left, right, disparity = line.split()
            sid = Path(left).stem
            assert sid not in listed and (reference / right).is_file() and (reference / disparity).is_file()
            listed[sid] = split
            assert records[int(sid)].split == split
    assert len(listed) == 8
    # The warehouse is held out by the default config wherever it is drawn.
    assert all(r.split == "test" for r in records.values() if r.world == "warehouse")


def test_resume_after_a_crash_and_extension_give_the_same_dataset(reference: Path, tmp_path: Path) -> None:
    crashed = tmp_path / "crashed"
    with pytest.raises(DatasetError, match="rerun the same command to resume"):
        generate_dataset(tiny_config(), crashed, workers=1, fail_at=5)
    recorded = read_manifest(crashed)
    assert sorted(recorded) == [0, 1, 2, 3, 4]  # sample 5 wrote its images but was never recorded
    assert (crashed / "left" / "000005.png").is_file()
    with pytest.raises(DatasetError, match="incomplete"):
        verify_dataset(crashed)
    report = generate_dataset(tiny_config(), crashed, workers=1)
    assert report.generated == 3 and report.already_done == 5
    assert digests(crashed) == digests(reference)

    grown = tmp_path / "grown"
    assert generate_dataset(tiny_config("data.num_samples=4"), grown).num_samples == 4
    assert generate_dataset(tiny_config(), grown).generated == 4
    assert digests(grown) == digests(reference)


def test_two_workers_and_a_worker_crash_give_the_same_dataset(reference: Path, tmp_path: Path) -> None:
    root = tmp_path / "w2"
    with pytest.raises(DatasetError, match="failed: RuntimeError: injected failure"):
        generate_dataset(tiny_config(), root, workers=2, fail_at=6)
    assert 6 not in read_manifest(root)
    report = generate_dataset(tiny_config(), root, workers=2)
    assert report.num_samples == 8
    assert digests(root) == digests(reference)


def test_verify_and_reader_name_the_bad_file(reference: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    root = tmp_path / "ds"
    shutil.copytree(reference, root)
    target = root / "left" / "000003.png"
    data = bytearray(target.read_bytes())
    data[len(data) // 2] ^= 0xFF
    target.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="left/000003.png: checksum mismatch"):
        verify_dataset(root)
    assert run(["gen-data", "--out", str(root), "--verify"]) == 2
    assert "left/000003.png" in capsys.readouterr().err

    (root / "occupancy" / "000001.npz").write_bytes(b"not a zip")
    with pytest.raises(DatasetError, match="occupancy/000001.npz: not a readable"):
        read_pyramid_npz(root / "occupancy" / "000001.npz", 16)
    strict = SimStereoDataset(root, split="all")
    with pytest.raises(DatasetError, match="000001.npz"):
        strict[strict.ids.index("000001")]
    lenient = SimStereoDataset(root, split="all", on_error="skip")
    bad = lenient.check()
    assert set(bad) == {"000001", "000003"} and len(lenient) == 6
    (root / "depth" / "000002.png").unlink()
    with pytest.raises(DatasetError, match="depth/000002.png: missing"):
        SimStereoDataset(root, split="all", load_depth=True).load("000002")


def test_refuses_a_folder_made_with_another_config(reference: Path, tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(reference, root)
    before = digests(root)
    with pytest.raises(DatasetError, match=r"another config \(first difference: seed .*--config .*config.yaml"):
        generate_dataset(tiny_config("seed=3"), root)
    with pytest.raises(DatasetError, match="data.noise_std"):
        generate_dataset(tiny_config("data.noise_std=[0.0, 1.0]"), root)
    assert digests(root) == before
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(DatasetError, match="not a simnav dataset"):
        generate_dataset(tiny_config(), other)


def test_cli_gen_data_and_verify(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "cli"
    assert run(["gen-data", "--config", str(TINY), "--out", str(out), "--num", "2", "--no-progress"]) == 0
    assert "2 samples" in capsys.readouterr().out
    assert run(["gen-data", "--out", str(out), "--verify"]) == 0
    assert "OK, 2 samples" in capsys.readouterr().out
    assert run(["gen-data", "--config", str(TINY), "--out", str(out), "--seed", "5", "--no-progress"]) == 2
    assert "another config" in capsys.readouterr().err


def test_doorway_poses_look_through_a_free_opening(tmp_path: Path) -> None:
    from simnav.sim.doorways import Doorway, free_doorways
    from simnav.sim.scene import open_scene

    cfg = load_config(SimnavConfig, [TINY, configs_dir() / "data" / "doorways.yaml"],
                      ["data.num_samples=4", "data.samples_per_world=2", "data.doorway_prob=1.0"])
    root = tmp_path / "doors"
    generate_dataset(cfg, root, workers=1)
    calib = json.loads((root / "calib.json").read_text())
    fx, cx, width = calib["camera"]["fx_px"], calib["camera"]["cx_px"], calib["image_size_px"][0]
    seen_through = 0
    for record in read_manifest(root).values():
        meta = record.meta
        assert meta["doorway"] is not None and meta["facing_obstacle"]
        assert meta["clearance_m"] >= cfg.data.min_clearance_m
        door = meta["doorway"]
        with open_scene(record.world, cfg) as scene:
            doors = free_doorways(scene.world, *cfg.data.doorway_width_m, (0.0, 0.5))
        assert Doorway(tuple(door["centre_xy"]), tuple(door["along_xy"]), door["width_m"]) in doors
        assert cfg.data.doorway_width_m[0] <= door["width_m"] <= cfg.data.doorway_width_m[1]
        world_T_cam = np.array(meta["world_T_cam"]).reshape(4, 4)
        # The opening's centre at camera height, in the optical frame (z forward, x right).
        cam = np.linalg.inv(world_T_cam) @ np.array([*door["centre_xy"], world_T_cam[2, 3], 1.0])
        column = int(round(fx * cam[0] / cam[2] + cx)) if cam[2] > 0 else -1
        if not 0 <= column < width:
            continue  # the heading's jitter turned the opening out of view
        depth = read_png(root / "depth" / f"{record.id}.png", "u16").astype(np.float64) / 1000.0
        row = depth[:, column]
        # At camera height the opening's column sees past the wall line: the room behind the doorway.
        middle = row[len(row) // 2 - 2: len(row) // 2 + 3]
        assert np.median(middle) > cam[2] + 0.3, (record.id, record.world, middle, cam)
        seen_through += 1
    assert seen_through >= 2


def test_doorway_settings_change_nothing_while_doorway_poses_are_off() -> None:
    from simnav.data.generate import config_fingerprint

    base = config_fingerprint(tiny_config())
    # Datasets made before doorway poses existed keep their fingerprint, so they resume and extend.
    assert config_fingerprint(tiny_config("data.doorway_distance_m=[0.5,1.0]")) == base
    assert config_fingerprint(tiny_config("data.doorway_prob=0.5")) != base
