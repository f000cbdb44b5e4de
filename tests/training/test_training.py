"""simnav train / eval end to end on a tiny generated dataset and the tiny model preset (CPU, seeded)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import torch

from simnav.cli import run
from simnav.config import SgbmConfig, SimnavConfig, load_config
from simnav.data import DatasetError, generate_dataset
from simnav.errors import ConfigError
from simnav.perception.stereovoxelnet import CheckpointError, build_model, load_checkpoint, load_model_config
from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher
from simnav.resources import configs_dir
from simnav.training import (
    TrainingConfig,
    export_weights,
    load_training_state,
    octree_iou_loss,
    plane_loss,
    plane_targets,
    soft_iou,
    train,
    train_step,
)
from simnav.training.data import JoinedDataset
from simnav.training.evaluate import MethodTally, evaluate, shared_frames_cd
from simnav.training.sim_dataset import SimStereoDataset
from simnav.training.volume_cache import CachedVolumeDataset

TINY_DATA = configs_dir() / "data" / "tiny.yaml"
# The tiny data config at the tiny model's input (the encoder needs 128 rows) and the network's 64^3 ROI.
NETWORK_SIZED = ("camera.height_px=128", "occupancy.n_voxels=64", "occupancy.voxel_size_m=0.1")


def fast_config(**changes: object) -> TrainingConfig:
    """Two samples a step, no workers or progress bar, validation on the test split (the tiny val split is empty)."""
    base = TrainingConfig(batch_size=2, epochs=50, val_split="test", val_every_steps=0, val_batch_size=2,
                          num_workers=0, progress=False, threads=2, checkpoint_every_steps=0,
                          keep_epoch_checkpoints=False, plot_every_steps=0)
    return dataclasses.replace(base, **changes)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("data") / "tiny"
    generate_dataset(load_config(SimnavConfig, [TINY_DATA], list(NETWORK_SIZED)), root)
    return root


@pytest.fixture(scope="module")
def trained(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run of 3 steps straight (crossing an epoch end, with its validation)."""
    out = tmp_path_factory.mktemp("runs") / "straight"
    train(dataset, "tiny", out, fast_config(max_steps=3))
    return out


def test_soft_iou_and_weighted_loss() -> None:
    g = torch.zeros(2, 8, 8, 8)
    g[:, 2:4, 2:4, 2:4] = 1
    assert float(soft_iou(g, g)) == 1.0
    assert float(soft_iou(torch.zeros_like(g), torch.zeros_like(g))) == 1.0  # +1 smoothing: empty vs empty
    assert float(soft_iou(torch.zeros_like(g), g)) == pytest.approx(1 / 17)  # 16 voxels missed, summed over batch
    grids = [g, torch.zeros(2, 16, 16, 16)]
    out = octree_iou_loss([torch.zeros_like(g), torch.zeros(2, 16, 16, 16)], grids, (0.30, 0.27, 0.23, 0.20))
    assert float(out.total) == pytest.approx(0.30 * (1 - 1 / 17))
    assert out.level_iou == pytest.approx((1 / 17, 1.0))


def test_per_sample_iou_counts_a_frame_with_few_obstacles_fully() -> None:
    # Frame 0: a wall of 64 voxels, found. Frame 1: a single voxel, missed.
    g = torch.zeros(2, 8, 8, 8)
    g[0, :, :, 0] = 1
    g[1, 4, 7, 4] = 1
    pred = g.clone()
    pred[1] = 0
    assert float(soft_iou(pred, g)) == pytest.approx(65 / 66)  # summed over the batch: the miss barely shows
    assert float(soft_iou(pred, g, per_sample=True)) == pytest.approx((1.0 + 1 / 2) / 2)


def test_band_weights_weigh_the_rows_the_robot_can_hit() -> None:
    from simnav.training.loss import band_weights
    from simnav.voxels import VoxelGridSpec

    # The default ROI: y in [-6.2, 0.2) m, 0.1 m voxels; the band y in [-0.15, 0.25) is the bottom four 64^3 rows
    # (the row [-0.2, -0.1) overlaps it) and the bottom 8^3 row.
    weights = band_weights(VoxelGridSpec(64, 0.1, -3.2, -6.2, 0.0), -0.15, 0.25, 3.0)
    assert [w.shape for w in weights] == [(1, 1, g, 1) for g in (8, 16, 32, 64)]
    assert weights[3].flatten().tolist() == [1.0] * 60 + [3.0] * 4
    assert weights[0].flatten().tolist() == [1.0] * 7 + [3.0]
    g = torch.zeros(1, 64, 64, 64)
    g[0, 10, 62, 10] = 1  # in the band
    g[0, 20, 10, 20] = 1  # far above it
    missed_band, missed_high = g.clone(), g.clone()
    missed_band[0, 10, 62, 10] = 0
    missed_high[0, 20, 10, 20] = 0
    assert float(soft_iou(missed_band, g, weight=weights[3])) < float(soft_iou(missed_high, g, weight=weights[3]))


def test_near_weights_make_a_phantom_in_the_near_range_cost_more_than_a_far_one() -> None:
    import dataclasses

    from simnav.training.config import TrainingConfig
    from simnav.training.loss import near_weights
    from simnav.training.trainer import loss_options
    from simnav.voxels import VoxelGridSpec

    grid = VoxelGridSpec(64, 0.1, -3.2, -6.2, 0.0)
    weights = near_weights(grid, 2.0, 4.0)
    assert [w.shape for w in weights] == [(1, 1, 1, g) for g in (8, 16, 32, 64)]
    assert weights[3].flatten().tolist() == [4.0] * 20 + [1.0] * 44  # 64^3 slabs [0, 0.1) .. [1.9, 2.0)
    assert weights[0].flatten().tolist() == [4.0] * 3 + [1.0] * 5  # [1.6, 2.4) starts inside the range
    # With the band weight too, a voxel's weight is the product: near and in the band counts 4 x 2.
    cfg = dataclasses.replace(TrainingConfig(), band_weight=2.0, near_weight=4.0)
    combined = loss_options(cfg, grid)["voxel_weights"]
    assert combined[3].shape == (1, 1, 64, 64)
    assert combined[3][0, 0, 63, 5] == 8.0 and combined[3][0, 0, 63, 40] == 2.0 and combined[3][0, 0, 0, 5] == 4.0
    g = torch.zeros(1, 64, 64, 64)
    g[0, 10:20, 60:64, 30] = 1  # a wall 3 m ahead, in the band
    near_phantom, far_phantom = g.clone(), g.clone()
    near_phantom[0, 30, 62, 9] = 1  # an imagined voxel 0.9 m ahead (a doorway closed)
    far_phantom[0, 30, 62, 50] = 1  # the same 5 m ahead
    assert float(soft_iou(near_phantom, g, weight=combined[3])) < float(soft_iou(far_phantom, g, weight=combined[3]))


def test_two_steps_and_resume_for_one_equal_three_steps(dataset: Path, trained: Path, tmp_path: Path) -> None:
    first = tmp_path / "resumed"
    train(dataset, "tiny", first, fast_config(max_steps=2))
    mid = load_training_state(first / "checkpoints" / "last.pt")
    assert (mid["step"], mid["epoch"], mid["batch_in_epoch"]) == (2, 1, 0)  # 4 train samples: 2 batches/epoch
    result = train(dataset, "tiny", first, fast_config(max_steps=3), resume=first / "checkpoints" / "last.pt")
    assert result.step == 3 and result.steps_this_call == 1
    a = load_training_state(trained / "checkpoints" / "last.pt")
    b = load_training_state(first / "checkpoints" / "last.pt")
    assert a["step"] == b["step"] == 3
    assert a["state_dict"].keys() == b["state_dict"].keys()
    for key, value in a["state_dict"].items():
        assert torch.equal(value, b["state_dict"][key]), key
    sa, sb = a["optimizer"]["state"], b["optimizer"]["state"]
    assert sa.keys() == sb.keys() and len(sa) > 0
    for pid in sa:
        for name, value in sa[pid].items():
            assert torch.equal(value, sb[pid][name]), (pid, name)
    assert a["scheduler"] == b["scheduler"]
    assert torch.equal(a["rng"]["torch"], b["rng"]["torch"])
    # The resumed run's log holds each step once.
    steps = [line.split(",")[0] for line in (first / "train_log.csv").read_text().splitlines()[1:]]
    assert steps == ["1", "2", "3"]


def test_loss_falls_on_a_fixed_batch(dataset: Path) -> None:
    data = SimStereoDataset(dataset, "train")
    batch = torch.utils.data.default_collate([data[0], data[1]])
    torch.set_num_threads(2)
    model = build_model(load_model_config("tiny"), seed=0).train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = [float(train_step(model, optimizer, batch, (0.30, 0.27, 0.23, 0.20), torch.device("cpu")).total.detach())
              for _ in range(6)]
    assert losses[-1] < losses[0] - 0.03, losses


def test_plane_targets_split_block_medians_between_bracketing_planes() -> None:
    disparity = torch.zeros(1, 4, 8)  # 2x4 feature pixels of 2x2 blocks; feature disparity = stored / 2
    disparity[0, :2, 0:2] = 3.0  # 1.5 feature px: halfway between planes 1 and 2
    disparity[0, :2, 2:4] = 8.0  # 4.0: exactly plane 4
    disparity[0, :2, 4:6] = 100.0  # beyond the largest plane: clipped to it
    disparity[0, 0, 6:8] = 2.0  # half the block invalid: the median (the lower middle value) is 0, infinity
    targets = plane_targets(disparity, (0, 1, 2, 4), (2, 4))
    assert targets.shape == (1, 4, 2, 4) and torch.allclose(targets.sum(1), torch.ones(1, 2, 4))
    assert targets[0, :, 0, 0].tolist() == [0.0, 0.5, 0.5, 0.0]
    assert targets[0, :, 0, 1].tolist() == [0.0, 0.0, 0.0, 1.0]
    assert targets[0, :, 0, 2].tolist() == [0.0, 0.0, 0.0, 1.0]
    assert targets[0, :, 0, 3].tolist() == targets[0, :, 1, 0].tolist() == [1.0, 0.0, 0.0, 0.0]
    # A volume that scores the right planes highest has a lower loss than a flat one.
    assert float(plane_loss(10 * targets, targets)) < float(plane_loss(torch.zeros_like(targets), targets))
    with pytest.raises(ValueError, match="square blocks"):
        plane_targets(torch.zeros(1, 4, 6), (0, 1), (2, 4))


@pytest.mark.parametrize("cost_volume", ["voxel", "subpixel"])
def test_plane_loss_trains_the_cost_volume(dataset: Path, cost_volume: str) -> None:
    data = SimStereoDataset(dataset, "train", load_depth=True)
    batch = torch.utils.data.default_collate([data[0], data[1]])
    torch.set_num_threads(2)
    model = build_model(load_model_config("tiny", [f"cost_volume={cost_volume}"]), seed=0).train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    steps = [train_step(model, optimizer, batch, (0.30, 0.27, 0.23, 0.20), torch.device("cpu"), plane_weight=1.0)
             for _ in range(6)]
    assert all(s.plane is not None and float(s.total.detach()) > sum(w * v for w, v in zip((0.3, 0.27, 0.23, 0.2),
                                                                                  s.level_loss, strict=True))
               for s in steps)
    assert steps[-1].plane < steps[0].plane - 0.02, [s.plane for s in steps]
    with pytest.raises(ValueError, match="disparity"):
        train_step(model, optimizer, {k: v for k, v in batch.items() if k != "disparity"},
                   (0.30, 0.27, 0.23, 0.20), torch.device("cpu"), plane_weight=1.0)


def test_frozen_front_end_trains_on_cached_volumes_and_resumes_exactly(dataset: Path, trained: Path,
                                                                        tmp_path: Path) -> None:
    init = trained / "checkpoints" / "last.pt"
    start = load_training_state(init)["state_dict"]
    frozen = fast_config(max_steps=2, freeze_front_end=True)
    straight = tmp_path / "straight"
    train(dataset, "tiny", straight, frozen, init=init)
    end = load_training_state(straight / "checkpoints" / "last.pt")["state_dict"]
    front = [k for k in start if k.split(".")[0] in ("features", "reduction", "cost_volume")]
    assert front and all(torch.equal(start[k], end[k]) for k in front)
    assert not torch.equal(start["encoder.linear1.weight"], end["encoder.linear1.weight"])
    # The cache holds what the front end computes from the images.
    data = SimStereoDataset(dataset, "train", input_size=(160, 128))
    cached = CachedVolumeDataset(straight / "volume_cache", "train",
                                 json.loads((straight / "volume_cache" / "train.json").read_text()))
    assert cached.ids == data.ids
    model = build_model(load_model_config("tiny"), seed=0)
    model.load_state_dict(start)
    with torch.inference_mode():
        volume = model.eval().front_end(data[1]["left"][None], data[1]["right"][None])[0]
    assert torch.allclose(cached[1]["volume"], volume, atol=2e-3 * float(volume.abs().max()))
    assert all(torch.equal(a, b) for a, b in zip(cached[1]["voxel_grid"], data[1]["voxel_grid"], strict=True))
    # One step, a stop, one more: the same weights as two straight, on the cache made the first time.
    resumed = tmp_path / "resumed"
    train(dataset, "tiny", resumed, dataclasses.replace(frozen, max_steps=1), init=init)
    cache_file = resumed / "volume_cache" / "train-volumes.npy"
    made = cache_file.stat().st_mtime_ns
    train(dataset, "tiny", resumed, frozen, resume=resumed / "checkpoints" / "last.pt")
    assert cache_file.stat().st_mtime_ns == made
    again = load_training_state(resumed / "checkpoints" / "last.pt")["state_dict"]
    assert all(torch.equal(end[k], again[k]) for k in end)


def test_frozen_front_end_norm_keeps_its_running_statistics_while_the_weights_train(dataset: Path, trained: Path,
                                                                                     tmp_path: Path) -> None:
    init = trained / "checkpoints" / "last.pt"
    start = load_training_state(init)["state_dict"]
    stats = [k for k in start if k.split(".")[0] == "features" and k.endswith(("running_mean", "running_var"))]
    assert stats
    ends = {}
    for frozen in (True, False):
        out = tmp_path / f"norm-{frozen}"
        train(dataset, "tiny", out, fast_config(max_steps=2, freeze_front_end_norm=frozen), init=init)
        ends[frozen] = load_training_state(out / "checkpoints" / "last.pt")["state_dict"]
    assert all(torch.equal(start[k], ends[True][k]) for k in stats)
    assert not all(torch.equal(start[k], ends[False][k]) for k in stats)
    # the front end's weights still train
    weights = [k for k in start if k.split(".")[0] == "features" and k.endswith("weight") and start[k].dim() == 4]
    assert any(not torch.equal(start[k], ends[True][k]) for k in weights)


def test_frozen_front_end_needs_initial_weights_of_the_preset(dataset: Path, trained: Path, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--init"):
        train(dataset, "tiny", tmp_path / "a", fast_config(max_steps=1, freeze_front_end=True))
    with pytest.raises(CheckpointError, match="another model config") as info:
        train(dataset, "tiny", tmp_path / "b", fast_config(max_steps=1), init=trained / "checkpoints" / "last.pt",
              model_overrides=["encoder_norm=batch"])
    assert "encoder_norm 'none' vs 'batch'" in str(info.value)
    with pytest.raises(ValueError, match="plane_loss_weight"):
        fast_config(freeze_front_end=True, plane_loss_weight=0.3)
    # A whole-network run cannot be resumed as a head-only one (its optimizer holds every tensor).
    last = trained / "checkpoints" / "last.pt"
    before = last.stat().st_mtime_ns
    with pytest.raises(ConfigError, match="freeze_front_end=false.*--init"):
        train(dataset, "tiny", trained, fast_config(max_steps=4, freeze_front_end=True), resume=last)
    assert last.stat().st_mtime_ns == before
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_training_on_two_datasets_joins_their_samples(dataset: Path, trained: Path, tmp_path: Path) -> None:
    other = tmp_path / "other"
    generate_dataset(load_config(SimnavConfig, [TINY_DATA], [*NETWORK_SIZED, "seed=7"]), other)
    parts = [SimStereoDataset(root, "train", input_size=(160, 128)) for root in (dataset, other)]
    joined = JoinedDataset(parts)
    assert len(joined) == len(parts[0]) + len(parts[1]) and len(parts[1]) > 0
    assert joined[len(parts[0])]["id"] == parts[1].ids[0]
    assert joined.ids == [f"0:{i}" for i in parts[0].ids] + [f"1:{i}" for i in parts[1].ids]
    # A head-only run on both: one volume cache per dataset, the samples of both in the run's fingerprint.
    out = tmp_path / "joined"
    train([dataset, other], "tiny", out, fast_config(max_steps=2, freeze_front_end=True),
          init=trained / "checkpoints" / "last.pt")
    info = json.loads((out / "run.json").read_text())
    assert info["train_samples"] == len(joined) == info["dataset"]["num_samples"]
    assert [d["root"] for d in info["dataset"]["datasets"]] == [str(dataset.resolve()), str(other.resolve())]
    for k, part in enumerate(parts):
        assert json.loads((out / "volume_cache" / f"train-{k}.json").read_text())["ids"] == part.ids
    with pytest.raises(ConfigError, match="twice"):
        train([dataset, dataset], "tiny", tmp_path / "twice", fast_config(max_steps=1))
    assert not (tmp_path / "twice").exists()


def test_cli_names_missing_initial_weights(dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run"
    assert run(["train", "--data", str(dataset), "--model", "tiny", "--out", str(out),
                "--init", str(tmp_path / "nope.pt"), "--set", "freeze_front_end=true"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope.pt not found" in err[0]
    assert not out.exists()


def test_a_network_with_sgbm_evidence_trains_on_sgbm_disparities_of_the_pairs(dataset: Path, tmp_path: Path) -> None:
    # The lifted-sgbm preset at the tiny dataset's 160x128 camera, its SGBM run on the pair averaged 2x2.
    tiny_rig = ["input_height_px=128", "input_width_px=160", "fx_px=67.0"]
    for k, shape in ((1, (128, 160)), (2, (64, 80))):
        cfg = dataclasses.replace(load_model_config("lifted-sgbm"), input_height_px=128, input_width_px=160,
                                  fx_px=67.0, sgbm_downsample=k)
        item = SimStereoDataset(dataset, "train", evidence=EvidenceMatcher(cfg, SgbmConfig()))[0]
        assert item["sgbm_disparity"].shape == shape and (item["sgbm_disparity"] > 0).any()
    result = train(dataset, "lifted-sgbm", tmp_path / "run", fast_config(max_steps=2, plane_loss_weight=0.0),
                   model_overrides=[*tiny_rig, "sgbm_downsample=2"])
    weights = torch.load(result.last_checkpoint, weights_only=True)["state_dict"]
    # The branches start at zero and the two steps moved them: they were fed and trained.
    assert weights["sgbm_evidence4.out.weight"].abs().sum() > 0
    assert weights["sgbm_evidence3.out.weight"].abs().sum() > 0
    # Its export is scored by simnav eval, SGBM run inside the network's call as in trials.
    exported = export_weights(result.last_checkpoint, tmp_path / "w.pt").path
    evaluate(dataset, tmp_path / "eval", split="test", checkpoint=exported, num=2, decoders=("sparse",))
    network = json.loads((tmp_path / "eval" / "results.json").read_text())["methods"]["network_sparse"]
    assert [lv["level"] for lv in network["levels"]] == [1, 2, 3, 4]
    assert all(0.0 <= lv["iou"] <= 1.0 for lv in network["levels"])


def test_run_outputs_and_export(trained: Path, tmp_path: Path) -> None:
    for name in ("training.yaml", "model.yaml", "run.json", "train_log.csv", "val_log.csv", "curves.png"):
        assert (trained / name).is_file(), name
    header = (trained / "train_log.csv").read_text().splitlines()[0].split(",")
    assert {"step", "epoch", "loss", "loss_l1", "loss_l4", "lr", "samples_per_s"} <= set(header)
    val = (trained / "val_log.csv").read_text().splitlines()
    assert len(val) == 2 and ",epoch," in val[1]  # one end-of-epoch validation after step 2
    assert (trained / "checkpoints" / "best.pt").is_file()
    report = export_weights(trained / "checkpoints" / "last.pt", tmp_path / "w.pt")
    ckpt = load_checkpoint(report.path, expected_config=load_model_config("tiny"))
    assert ckpt.extra["step"] == 3 and ckpt.extra["dataset"]["num_samples"] == 4
    assert report.size_bytes < 25e6
    # The paper architecture's heads carry no bias to fold a threshold into: refused, naming the preset setting.
    with pytest.raises(CheckpointError, match="lifted architecture.*`threshold`"):
        export_weights(trained / "checkpoints" / "last.pt", tmp_path / "w2.pt", decision_threshold=0.2)
    assert not (tmp_path / "w2.pt").exists()


def test_eval_writes_the_table(dataset: Path, trained: Path, tmp_path: Path) -> None:
    weights = export_weights(trained / "checkpoints" / "last.pt", tmp_path / "w.pt").path
    out = tmp_path / "eval"
    evaluate(dataset, out, split="test", checkpoint=weights, num=2)
    results = json.loads((out / "results.json").read_text())
    assert set(results["methods"]) == {"sgbm", "network_dense", "network_sparse", "prior"}
    assert results["methods"]["prior"]["fit"]["train_samples"] == len(SimStereoDataset(dataset, "train"))
    assert results["frames"] == 2
    for name, m in results["methods"].items():
        assert [lv["level"] for lv in m["levels"]] == [1, 2, 3, 4]
        assert all(0.0 <= lv["iou"] <= 1.0 for lv in m["levels"])
        assert all(lv["cd_samples"] + lv["cd_undefined"] == 2 for lv in m["levels"])
        assert m["ms_per_frame"]["median"] > 0
        assert (m["macs_per_frame"] is None) == (name in ("sgbm", "prior"))
    assert results["methods"]["network_dense"]["parameters"] > 1e6
    shared = results["cd_shared_frames"]
    assert len(shared) == 4 and all(0 <= n <= 2 for n in shared)
    for name in ("sgbm", "network_dense", "network_sparse"):
        assert [lv["cd_shared_m2"] is None for lv in results["methods"][name]["levels"]] == [n == 0 for n in shared]
    md = (out / "results.md").read_text()
    assert "SGBM" in md and "dense decoder" in md and "sparse decoder" in md and "| 4 | 64^3 |" in md
    assert "Constant prior" in md and "CD, shared frames" in md
    # The sparse decoder alone (what trials run): the same sparse figures, no dense row.
    evaluate(dataset, out, split="test", checkpoint=weights, num=2, decoders=("sparse",))
    sparse_only = json.loads((out / "results.json").read_text())
    assert set(sparse_only["methods"]) == {"sgbm", "network_sparse", "prior"}
    assert [lv["iou"] for lv in sparse_only["methods"]["network_sparse"]["levels"]] == \
        [lv["iou"] for lv in results["methods"]["network_sparse"]["levels"]]
    with pytest.raises(ConfigError, match="--decoders octree: choose one or both of dense, sparse"):
        evaluate(dataset, tmp_path / "e2", split="test", checkpoint=weights, num=2, decoders=("octree",))


def test_shared_frames_cd_compares_methods_on_the_same_frames() -> None:
    # Frame CDs of level 1 (None: a cloud was empty); the other levels have no frames.
    a, b, prior = MethodTally(), MethodTally(), MethodTally()
    a.frame_cd[0], b.frame_cd[0], prior.frame_cd[0] = [1.0, None, 3.0, 4.0], [2.0, 5.0, None, 6.0], [None, 1, 1, 1]
    counts, means = shared_frames_cd({"a": a, "b": b, "prior": prior}, ("a", "b"))
    assert counts == [2, 0, 0, 0]  # frames 0 and 3
    assert means["a"][0] == pytest.approx(2.5) and means["b"][0] == pytest.approx(4.0)
    assert means["prior"][0] is None  # its cloud is empty on frame 0
    assert means["a"][1:] == [None, None, None]


def test_eval_names_a_bad_sample_and_can_skip_it(dataset: Path, trained: Path, tmp_path: Path) -> None:
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(dataset, broken)
    sid = SimStereoDataset(broken, "test").ids[0]
    (broken / "left" / f"{sid}.png").write_bytes(b"not a png")
    weights = export_weights(trained / "checkpoints" / "last.pt", tmp_path / "w.pt").path
    with pytest.raises(DatasetError, match=f"left/{sid}.png"):
        evaluate(broken, tmp_path / "e1", checkpoint=weights, num=2)
    assert not (tmp_path / "e1").exists()
    report = evaluate(broken, tmp_path / "e2", checkpoint=weights, num=2, skip_bad=True)  # frames 0 and 3
    assert report.results["frames"] == 1 and report.results["skipped"][0]["id"] == sid


def test_mismatched_dataset_is_refused_in_one_line(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    with pytest.raises(ConfigError, match="does not fit model preset sim") as info:
        train(dataset, "sim", out, fast_config(max_steps=1))
    assert "\n" not in str(info.value) and "images 160x128 vs input 224x128" in str(info.value)
    assert not out.exists()


def test_a_run_folder_is_not_overwritten(dataset: Path, trained: Path) -> None:
    with pytest.raises(ConfigError, match="--resume"):
        train(dataset, "tiny", trained, fast_config(max_steps=1))


def test_cli_refuses_a_folder_that_is_not_a_dataset(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    out = tmp_path / "run"
    assert run(["train", "--data", str(tmp_path), "--model", "tiny", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a simnav dataset" in err[0]
    assert not out.exists()
    assert run(["eval", "--data", str(tmp_path), "--out", str(out), "--checkpoint", "x.pt"]) == 2
    assert "not a simnav dataset" in capsys.readouterr().err


def test_eval_puts_perception_plugins_in_the_table(dataset: Path, trained: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    weights = export_weights(trained / "checkpoints" / "last.pt", tmp_path / "w.pt").path
    stereo_bm = Path(__file__).resolve().parents[2] / "examples" / "stereo_bm.py"
    out = tmp_path / "eval"
    assert run(["eval", "--data", str(dataset), "--out", str(out), "--checkpoint", str(weights), "--num", "2",
                "--perception", f"{stereo_bm}:build", "--perception", "oracle",
                "--set", "perception.options.num_disparities=32", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert f"| stereo_bm (plug-in {stereo_bm}:build) | 1 |" in printed and "| Oracle (the stored true depth" in printed
    results = json.loads((out / "results.json").read_text())
    assert list(results["methods"]) == ["sgbm", "network_dense", "network_sparse", "stereo_bm", "oracle", "prior"]
    assert results["perception"]["stereo_bm"] == {"backend": f"{stereo_bm}:build",
                                                  "options": {"num_disparities": 32}}
    bm, oracle = results["methods"]["stereo_bm"], results["methods"]["oracle"]
    assert bm["frames"] == 2 and bm["macs_per_frame"] is None and bm["parameters"] is None
    assert all(0.0 <= lv["iou"] <= 1.0 for lv in bm["levels"])
    assert oracle["levels"][-1]["iou"] > 0.9  # the stored depth gives back the stored occupancy
    assert run(["eval", "--data", str(dataset), "--out", str(tmp_path / "e2"), "--checkpoint", str(weights),
                "--perception", "sgbm"]) == 2
    assert "--perception sgbm: already a row of the table" in capsys.readouterr().err
