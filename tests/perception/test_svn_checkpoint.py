import dataclasses

import pytest
import torch
from svn_helpers import images, tiny_config

from simnav.config import CameraConfig
from simnav.errors import SimnavError
from simnav.perception.stereovoxelnet import build_model
from simnav.perception.stereovoxelnet.checkpoint import CheckpointError, load_checkpoint, save_checkpoint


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
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_checkpoint(junk)
    with pytest.raises(CheckpointError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")
