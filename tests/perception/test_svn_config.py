import dataclasses

import pytest
import torch

from simnav.config import CameraConfig, OccupancyConfig
from simnav.errors import ConfigError
from simnav.perception.stereovoxelnet import input_scale, load_model_config, plane_disparities, voxel_disparities
from simnav.perception.stereovoxelnet.model_config import StereoVoxelNetConfig, encoder_grid

DS_DVOX = [4, 5, 6, 7, 8, 9, 11, 13, 16, 21, 30]


def test_dvox_drivingstereo_matches_paper_code():
    cfg = load_model_config("paper-drivingstereo")
    assert voxel_disparities(1003.556, 0.54, 0.5, 4, 0.0, 32.0) == DS_DVOX
    assert plane_disparities(cfg) == (0, *DS_DVOX)


def test_dvox_own_robot_variant_drops_smallest():
    # The paper's ZED2 dataset (docs/references.md): f 365.68, b 0.12, 0.1 m voxels, alpha 2, smallest dropped.
    assert voxel_disparities(365.68, 0.12, 0.1, 2, 0.0, 6.4, drop_smallest=True) == [3, 4, 5, 6, 7, 8, 10, 12, 16,
                                                                                     22, 37]


def test_subpixel_planes_keep_a_plane_near_every_depth_slab_of_the_roi():
    sim = load_model_config("sim")
    sub = dataclasses.replace(sim, cost_volume="subpixel")
    planes = plane_disparities(sub)
    assert planes[0] == 0 and list(planes) == sorted(set(planes))
    assert all(float(4 * d).is_integer() for d in planes)  # quarter columns
    # Every slab depth of Algorithm 1 has a plane within half a quarter column of its disparity (2.82 / z).
    c = sim.fx_px / 4 * sim.baseline_m
    for z in [0.1 + 0.2 * i for i in range(32)]:
        if c / z >= 0.125:
            assert min(abs(c / z - d) for d in planes) <= 0.125 + 1e-9, z
    # Whole columns give only planes 0..2 for the 1.3-6.4 m where most obstacles are; quarter columns many more.
    def between(ps, near, far):
        return sum(1 for d in ps if c / far <= d <= c / near)
    assert between(plane_disparities(sim), 1.3, 6.4) == 2
    assert between(planes, 1.3, 6.4) >= 7
    assert len(planes) == len(set(planes)) == 15


def test_ablation_plane_sets():
    cfg = load_model_config("paper-drivingstereo")
    for kind, n, step in (("full", 48, 1), ("even", 24, 2), ("eveneven", 12, 4)):
        planes = plane_disparities(StereoVoxelNetConfig(cost_volume=kind))
        assert len(planes) == n and planes[1] == step and planes[0] == 0
    assert len(plane_disparities(cfg)) == 12


def test_presets_load_and_describe_their_grid():
    ds = load_model_config("paper-drivingstereo")
    assert (ds.input_height_px, ds.input_width_px, ds.fx_px, ds.baseline_m) == (400, 880, 1003.556, 0.54)
    grid = ds.grid()
    assert list(grid.min_m) == [-16.0, -31.0, 0.0] and list(grid.max_m) == [16.0, 1.0, 32.0]
    assert encoder_grid(ds.feature_height, ds.feature_width) == (3, 7)  # upstream's 5376 = 256 * 3 * 7
    cam = CameraConfig()
    full = load_model_config("sim-full")
    assert (full.input_width_px, full.input_height_px, full.fx_px, full.baseline_m) == (
        cam.width_px, cam.height_px, cam.fx_px, cam.baseline_m)
    assert plane_disparities(full) == (0, 1, 2, 3, 4, 5, 6, 8, 11, 19)
    sim = load_model_config("sim")  # the shipped network takes the default render at half size
    assert input_scale(sim, cam.model()) == (2, [])
    assert sim.grid() == full.grid() == OccupancyConfig().grid()
    assert sim.grid().max_m[1] == pytest.approx(0.2)  # 10 cm above the ground of a camera 0.30 m up
    assert plane_disparities(sim) == (0, 1, 2, 3, 4, 6, 9, 28)


def test_input_scale_names_what_does_not_fit():
    sim = load_model_config("sim")
    cam = CameraConfig().model()
    assert input_scale(sim, dataclasses.replace(cam, width_px=400)) == (
        1, ["images 400x256 vs input 224x128 px (the images must be the input size times a whole number)"])
    k, problems = input_scale(sim, dataclasses.replace(cam, fx_px=200.0, baseline_m=0.2))
    assert k == 2 and problems == ["fx 200 px / 2 vs 94 px", "baseline 0.2 vs 0.12 m"]


def test_prepare_images_area_averages_a_render_to_the_input_size():
    import numpy as np

    from simnav.perception.stereovoxelnet import normalize_images, prepare_images

    sim = load_model_config("sim")
    rgb = np.zeros((256, 448, 3), np.uint8)
    rgb[:, 1::2] = 200  # alternate columns: each 2x2 block averages to 100
    x = prepare_images(rgb, sim)
    assert x.shape == (1, 3, 128, 224)
    assert torch.allclose(x, normalize_images(np.full((128, 224, 3), 100, np.uint8)))


def test_bad_presets_and_values_raise_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_model_config("no-such-preset")
    with pytest.raises(ConfigError, match="decoder"):
        load_model_config("sim", overrides=["decoder=octree"])
    bad = tmp_path / "bad.yaml"
    bad.write_text("input_height_px: 250\n")
    with pytest.raises(ConfigError, match="divisible by 4"):
        load_model_config(bad)
    with pytest.raises(ConfigError, match="unknown key"):
        load_model_config("sim", overrides=["max_disp=10"])


def test_normalize_images_accepts_uint8_arrays():
    import numpy as np

    from simnav.perception.stereovoxelnet import normalize_images

    img = np.full((4, 6, 3), 255, dtype=np.uint8)
    x = normalize_images(img)
    assert x.shape == (1, 3, 4, 6)
    assert abs(float(x[0, 0, 0, 0]) - (1 - 0.485) / 0.229) < 1e-5
