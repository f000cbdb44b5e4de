"""Perception backends on real renders: the oracle is exact, SGBM is sensible on a textured scene."""

import numpy as np
import pytest

from simnav.config import load_config
from simnav.perception.factory import make_perceiver
from simnav.perception.metrics import evaluate_pyramid
from simnav.perception.network_backend import SHIPPED_CHECKPOINTS
from simnav.sim.occupancy import visible_occupancy
from simnav.sim.scene import open_scene


@pytest.fixture(scope="module")
def frame_and_truth():
    # A wall-bounded corridor with every surface richly textured (stereo's easy case), 1-6 m away.
    cfg = load_config(overrides=["sensor.noise_std=1.0", "world.texture_strength=1.0"])
    with open_scene("random:corridor:2", cfg) as scene:
        frame = scene.render()
    return cfg, frame, visible_occupancy(frame, cfg.occupancy.grid())


def test_oracle_matches_visible_ground_truth_exactly(frame_and_truth):
    cfg, frame, truth = frame_and_truth
    pyramid, record = make_perceiver(load_config(overrides=["perception.backend=oracle"])).infer(frame, 4)
    assert truth.binary(4).sum() > 100
    for level in evaluate_pyramid(pyramid, truth):
        assert level.iou == 1.0 and level.chamfer.value_m2 == 0.0
    assert record.level == 4 and record.macs == 0 and len(record.active_voxels) == 4


def test_oracle_early_exit_returns_only_the_asked_levels(frame_and_truth):
    cfg, frame, _ = frame_and_truth
    pyramid, record = make_perceiver(load_config(overrides=["perception.backend=oracle"])).infer(frame, 2)
    assert pyramid.max_level == 2 and record.level == 2
    assert [p.shape[0] for p in pyramid.probabilities] == [8, 16]
    with pytest.raises(ValueError):
        make_perceiver(cfg).infer(frame, 5)


def test_sgbm_gives_sensible_occupancy_on_a_textured_scene(frame_and_truth):
    cfg, frame, truth = frame_and_truth
    pyramid, record = make_perceiver(load_config(overrides=["perception.backend=sgbm"])).infer(frame, 4)
    metrics = evaluate_pyramid(pyramid, truth)
    # At 64^3 one voxel is 10 cm while SGBM's depth error grows with z^2 (0.25 px is 0.3 m at 5 m), so surfaces
    # smear over several voxels in depth; a broken matcher (wrong baseline sign, swapped eyes) scores near 0.
    assert metrics[0].iou > 0.4
    assert metrics[3].iou > 0.2
    assert metrics[3].chamfer.defined and metrics[3].chamfer.value_m2 < 0.5
    assert record.stage_ms["disparity"] > 0
    # most occupied voxels SGBM reports are near true ones
    assert np.isfinite(metrics[3].chamfer.value_m2)


def test_the_shipped_network_with_sgbm_evidence_sees_more_than_sgbm_alone(frame_and_truth):
    # lifted-sgbm runs SGBM inside its call and decides from its points and its own matching: on this corridor
    # it is ahead of SGBM's own voxels at every level (0.44 against 0.36 at 64^3 when written). Without the
    # points (a broken hand-over) it scores below SGBM here.
    cfg, frame, truth = frame_and_truth
    sgbm = evaluate_pyramid(make_perceiver(load_config(overrides=["perception.backend=sgbm"])).infer(frame, 4)[0],
                            truth)
    perceiver = make_perceiver(load_config(overrides=["perception.model=lifted-sgbm"]))
    pyramid, record = perceiver.infer(frame, 4)
    network = evaluate_pyramid(pyramid, truth)
    assert all(n.iou > s.iou + 0.03 for n, s in zip(network, sgbm, strict=True))
    assert record.stage_ms["sgbm"] > 0 and record.pixel_disparities == frame.left_rgb.shape[0] * \
        frame.left_rgb.shape[1] * cfg.perception.sgbm.num_disparities


@pytest.mark.parametrize("preset", sorted(SHIPPED_CHECKPOINTS))
def test_every_shipped_checkpoint_runs_under_its_preset_on_the_default_rig(frame_and_truth, preset):
    cfg, frame, truth = frame_and_truth
    pyramid, record = make_perceiver(load_config(overrides=[f"perception.model={preset}"])).infer(frame, 4)
    assert record.level == 4 and record.macs > 0
    assert evaluate_pyramid(pyramid, truth)[0].iou > 0.2  # 8^3 of a corridor a few metres wide: walls found
    if preset in ("lifted-sgbm-half", "lifted-sgbm-fast"):  # SGBM on the pair averaged 2x2, half the range
        h, w = frame.left_rgb.shape[:2]
        assert record.pixel_disparities == (h // 2) * (w // 2) * cfg.perception.sgbm.num_disparities // 2
