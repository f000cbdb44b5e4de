import dataclasses

import numpy as np
import pytest
import torch
from svn_helpers import images, tiny_config

from simnav.config import CameraConfig, load_config
from simnav.errors import ConfigError, SimnavError
from simnav.perception.network_backend import StereoVoxelNetPerceiver, check_geometry
from simnav.perception.stereovoxelnet import build_model, prepare_images, prepare_pair
from simnav.perception.stereovoxelnet.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from simnav.types import StereoFrame


@pytest.fixture
def saved(tmp_path):
    cfg = tiny_config(decoder="dense")
    model = build_model(cfg, seed=3).eval()
    camera = CameraConfig().model()
    path = save_checkpoint(tmp_path / "ckpt" / "model.pt", model, cfg, camera, {"epoch": 7, "iou": 0.5})
    return path, model, cfg, camera


def test_round_trip_restores_weights_config_camera_and_extra(saved):
    path, model, cfg, camera = saved
    assert not list(path.parent.glob(".tmp-*"))
    ckpt = load_checkpoint(path, expected_camera=camera, expected_config=cfg)
    assert ckpt.config == cfg and ckpt.camera == camera and ckpt.extra == {"epoch": 7, "iou": 0.5}
    left, right = images()
    want = model.infer(left, right).probabilities
    got = ckpt.model.infer(left, right).probabilities
    for a, b in zip(got, want, strict=True):
        assert torch.equal(a, b)
    # The same weights run in sparse mode.
    sparse = load_checkpoint(path, camera, dataclasses.replace(cfg, decoder="sparse"))
    assert sparse.model.decoder_mode == "sparse"


def test_normalised_encoder_round_trips_and_keeps_upstream_keys_otherwise(tmp_path):
    plain = build_model(tiny_config(), seed=0)
    assert not any(".bn_" in k for k in plain.state_dict())  # upstream checkpoints keep loading
    cfg = tiny_config(encoder_norm="batch")
    model = build_model(cfg, seed=1).eval()
    path = save_checkpoint(tmp_path / "bn.pt", model, cfg, CameraConfig().model())
    ckpt = load_checkpoint(path, expected_config=cfg)
    assert ckpt.config.encoder_norm == "batch"
    left, right = images()
    assert torch.equal(ckpt.model.infer(left, right).probabilities[-1], model.infer(left, right).probabilities[-1])


def test_perceiver_runs_a_network_on_a_render_twice_its_input_size(saved):
    _, model, cfg, camera = saved
    big = dataclasses.replace(camera, width_px=2 * cfg.input_width_px, height_px=2 * cfg.input_height_px,
                              fx_px=2 * cfg.fx_px, fy_px=2 * cfg.fx_px)
    check_geometry(cfg, big, cfg.grid())  # a whole-number multiple of the input fits
    with pytest.raises(ConfigError, match="times a whole number"):
        check_geometry(cfg, dataclasses.replace(big, width_px=3 * cfg.input_width_px // 2), cfg.grid())
    with pytest.raises(ConfigError, match="fx"):
        check_geometry(cfg, dataclasses.replace(big, fx_px=cfg.fx_px), cfg.grid())
    rng = np.random.default_rng(0)
    left = rng.integers(0, 256, (big.height_px, big.width_px, 3), dtype=np.uint8)
    right = np.roll(left, -4, axis=1)
    frame = StereoFrame(left, right, np.ones(left.shape[:2], np.float32), np.zeros(left.shape[:2], np.int32), big,
                        np.eye(4), np.eye(4))
    pyramid, record = StereoVoxelNetPerceiver(model, cfg.grid()).infer(frame)
    shrunk = [prepare_images(img, cfg) for img in (left, right)]
    assert shrunk[0].shape == (1, 3, cfg.input_height_px, cfg.input_width_px)
    # The perceiver prepares both eyes in one pass (prepare_pair): the same inputs, bit for bit.
    assert all(torch.equal(a, b) for a, b in zip(prepare_pair(left, right, cfg), shrunk, strict=True))
    want = model.infer(*shrunk).probabilities
    assert np.allclose(pyramid.probabilities[-1], want[-1][0].numpy(), atol=1e-5)
    assert record.level == 4 and record.macs > 0


def test_mismatches_fail_with_a_one_line_error(saved, tmp_path):
    path, _, cfg, camera = saved
    with pytest.raises(CheckpointError, match="another camera.*fx_px") as err:
        load_checkpoint(path, expected_camera=dataclasses.replace(camera, fx_px=200.0))
    assert "\n" not in str(err.value) and isinstance(err.value, SimnavError)
    with pytest.raises(CheckpointError, match="y_min_m"):
        load_checkpoint(path, expected_config=dataclasses.replace(cfg, y_min_m=-6.3))
    with pytest.raises(CheckpointError, match="input_width_px"):
        load_checkpoint(path, expected_config=tiny_config(input_width_px=192))
    with pytest.raises(CheckpointError, match="straight"):
        load_checkpoint(path, expected_config=dataclasses.replace(cfg, decoder="straight"))
    with pytest.raises(CheckpointError, match="encoder_norm"):
        load_checkpoint(path, expected_config=dataclasses.replace(cfg, encoder_norm="batch"))
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_checkpoint(junk)
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")


def test_the_default_network_on_another_camera_names_the_other_backends():
    cfg = load_config(overrides=["camera.width_px=320", "perception.backend=stereovoxelnet"])
    with pytest.raises(CheckpointError, match="another camera.*--perception sgbm") as err:
        StereoVoxelNetPerceiver.from_config(cfg)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("missing", ["camera"])  # model_config, state_dict: test_bad_inputs.py
def test_a_checkpoint_missing_an_entry_names_it(saved, tmp_path, missing):
    path = saved[0]
    payload = torch.load(path, weights_only=True)
    del payload[missing]
    broken = tmp_path / "broken.pt"
    torch.save(payload, broken)
    with pytest.raises(CheckpointError, match=f"has no '{missing}' entry"):
        load_checkpoint(broken)


@pytest.mark.parametrize("missing", ["optimizer", "state_dict"])  # training_config: test_bad_inputs.py
def test_a_training_checkpoint_missing_an_entry_names_it(tmp_path, missing):
    from simnav.training.state import FORMAT, load_initial_weights, load_training_state

    cfg = tiny_config()
    payload = {"format": FORMAT, "model_config": dataclasses.asdict(cfg), "camera": {}, "state_dict": {},
               "optimizer": {}, "scheduler": {}, "epoch": 0, "batch_in_epoch": 0, "step": 0, "samples_seen": 0,
               "rng": {}, "training_config": {}}
    del payload[missing]
    path = tmp_path / "state.pt"
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match=f"has no '{missing}' entry"):
        load_training_state(path)
    if missing == "state_dict":
        with pytest.raises(CheckpointError, match="has no 'state_dict' entry"):
            load_initial_weights(path, cfg)
