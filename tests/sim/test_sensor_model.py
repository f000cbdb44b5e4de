"""The photometric sensor model: identity when off, seeded and of the configured strength when on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from simnav.config import SensorConfig, load_config
from simnav.errors import SimnavError
from simnav.resources import configs_dir
from simnav.sim.sensor_model import SensorModel

OFF = SensorConfig(noise_std=0.0, shot_noise=0.0, exposure_mismatch=0.0, brightness_offset_std=0.0,
                   blur_sigma_px=0.0, vignetting=0.0)


def only(**effects: float) -> SensorConfig:
    """A config with just the named effects on."""
    return dataclasses.replace(OFF, **effects)


def pair(seed: int = 0, shape: tuple[int, int] = (60, 80)) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    left = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    return left, np.roll(left, -3, axis=1)


def grey(level: int, shape: tuple[int, int] = (200, 200)) -> np.ndarray:
    return np.full((*shape, 3), level, np.uint8)


def test_presets_load():
    ideal = load_config(files=[configs_dir() / "sensor" / "ideal.yaml"]).sensor
    zed2 = load_config(files=[configs_dir() / "sensor" / "zed2.yaml"]).sensor
    assert ideal == OFF
    assert zed2 == SensorConfig()          # the preset restates the defaults
    assert zed2.noise_std > 0 and zed2.exposure_mismatch > 0 and zed2.blur_sigma_px > 0


def test_ideal_is_identity():
    left, right = pair()
    model = SensorModel(OFF, np.random.default_rng(0))
    assert model.is_identity
    out_l, out_r = model.apply(left, right)
    assert out_l is left and out_r is right


def test_zed2_changes_images_and_is_seeded():
    left, right = pair()
    a = SensorModel(SensorConfig(), np.random.default_rng(7)).apply(left, right)
    b = SensorModel(SensorConfig(), np.random.default_rng(7)).apply(left, right)
    c = SensorModel(SensorConfig(), np.random.default_rng(8)).apply(left, right)
    for img, src in zip(a, (left, right), strict=True):
        assert img.dtype == np.uint8 and img.shape == src.shape
        assert np.abs(img.astype(int) - src).mean() > 1.0
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    # The inputs are left untouched.
    np.testing.assert_array_equal(left, pair()[0])


def test_successive_frames_draw_new_noise():
    left, right = pair()
    model = SensorModel(SensorConfig(), np.random.default_rng(0))
    first = model.apply(left, right)
    second = model.apply(left, right)
    assert not np.array_equal(first[0], second[0])


@pytest.mark.parametrize("level", [30, 128, 220])
def test_noise_std_follows_read_plus_shot_model(level):
    cfg = only(noise_std=2.0, shot_noise=0.02)
    left, right = SensorModel(cfg, np.random.default_rng(1)).apply(grey(level), grey(level))
    expected = np.sqrt(2.0 ** 2 + 0.02 ** 2 * 255 * level)
    # Rounding to integers adds 1/12 of a level squared.
    for img in (left, right):
        assert img.astype(float).std() == pytest.approx(np.sqrt(expected ** 2 + 1 / 12), rel=0.05)
        assert img.astype(float).mean() == pytest.approx(level, abs=0.2)


def test_exposure_mismatch_only_affects_the_right_eye():
    cfg = only(exposure_mismatch=0.05, brightness_offset_std=3.0)
    model = SensorModel(cfg, np.random.default_rng(2))
    ratios = []
    for _ in range(40):
        left, right = model.apply(grey(128), grey(128))
        assert np.all(left == 128)
        assert np.all(right == right[0, 0])         # gain and offset are global per frame
        ratios.append(right[0, 0] / 128.0)
    ratios = np.array(ratios)
    expected_std = np.sqrt(0.05 ** 2 + (3.0 / 128) ** 2)
    assert ratios.std() == pytest.approx(expected_std, rel=0.35)
    assert abs(ratios.mean() - 1.0) < 0.03


def test_vignetting_darkens_the_corners():
    cfg = only(vignetting=0.3)
    left, _ = SensorModel(cfg, np.random.default_rng(0)).apply(grey(200, (61, 81)), grey(200, (61, 81)))
    assert left[30, 40, 0] == 200
    assert left[0, 0, 0] == pytest.approx(200 * 0.7, abs=1)
    assert left[30, 0, 0] > left[0, 0, 0]


def test_blur_smooths_edges():
    cfg = only(blur_sigma_px=1.0)
    img = np.zeros((20, 20, 3), np.uint8)
    img[:, 10:] = 200
    left, _ = SensorModel(cfg, np.random.default_rng(0)).apply(img, img)
    assert 0 < left[5, 9, 0] < 100 < left[5, 10, 0] < 200
    assert left[5, 0, 0] == 0 and left[5, 19, 0] == 200


def test_rejects_bad_images():
    model = SensorModel(SensorConfig(), np.random.default_rng(0))
    with pytest.raises(SimnavError):
        model.apply(np.zeros((4, 4, 3), np.float32), np.zeros((4, 4, 3), np.float32))
    with pytest.raises(SimnavError):
        model.apply(np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5, 3), np.uint8))
