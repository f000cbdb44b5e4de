"""Perception plug-ins: lookup from perception.backend, the protocol checks, one-line errors, the StereoBM example."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simnav.config import SimnavConfig, load_config
from simnav.errors import ConfigError, PluginError
from simnav.perception.factory import make_perceiver
from simnav.perception.plugin import PluginPerceiver
from simnav.types import CameraModel, ComputeRecord, StereoFrame
from simnav.voxels import depth_to_occupancy

ROOT = Path(__file__).resolve().parents[2]
STEREO_BM = ROOT / "examples" / "stereo_bm.py"
CAMERA = CameraModel(160, 96, 67.0, 67.0, 79.5, 47.5, 0.12, 0.05, 20.0)
GOOD = '''
from simnav.perception.base import truncate
from simnav.types import ComputeRecord
from simnav.voxels import depth_to_occupancy

class Truth:
    name = "truth"

    def __init__(self, grid):
        self.grid = grid
        self.levels_asked = []

    def infer(self, frame, max_level=4):
        self.levels_asked.append(max_level)
        pyramid = depth_to_occupancy(frame.depth_m, frame.camera.K, self.grid, frame.camera.far_m * 0.999)
        return {result}

def build_perceiver(cfg):
    return Truth(cfg.occupancy.grid())
'''


def plane_frame(disparity_px: int = 16, seed: int = 0) -> StereoFrame:
    """A textured fronto-parallel plane filling the view at the depth of `disparity_px`."""
    rng = np.random.default_rng(seed)
    grey = rng.integers(0, 256, size=(CAMERA.height_px // 2, CAMERA.width_px // 2 + disparity_px), dtype=np.uint8)
    wide = np.kron(grey, np.ones((2, 2), np.uint8))  # 2 px blobs: StereoBM matches them well
    left = wide[:, :CAMERA.width_px]
    right = wide[:, disparity_px:disparity_px + CAMERA.width_px]  # left pixel u is right pixel u - d
    depth = np.full((CAMERA.height_px, CAMERA.width_px), CAMERA.fx_px * CAMERA.baseline_m / disparity_px, np.float32)
    rgb = [np.repeat(img[..., None], 3, axis=2) for img in (left, right)]
    return StereoFrame(rgb[0], rgb[1], depth, np.full(depth.shape, -1, np.int32), CAMERA, np.eye(4), np.eye(4))


def config(backend: str, *overrides: str) -> SimnavConfig:
    return load_config(overrides=[f"perception.backend={backend}", *overrides])


def plugin_file(tmp_path: Path, result: str = "pyramid, ComputeRecord()", name: str = "truth.py") -> Path:
    path = tmp_path / name
    path.write_text(GOOD.format(result=result))
    return path


def test_the_config_takes_builtin_names_and_plugin_specs_only():
    assert config("examples.stereo_bm:build").perception.backend == "examples.stereo_bm:build"
    assert config("my/backend.py").perception.backend == "my/backend.py"
    with pytest.raises(ConfigError) as caught:
        config("lidar")
    assert str(caught.value) == ("perception.backend: must be one of oracle, sgbm, stereovoxelnet, "
                                 "package.module:callable, path/to/file.py[:callable]; got 'lidar'")
    assert config("x.py", "perception.options.depth=3").perception.options == {"depth": 3}


def test_a_plugin_is_built_from_the_config_and_gets_max_level(tmp_path):
    perceiver = make_perceiver(config(str(plugin_file(tmp_path))))  # no :callable: build_perceiver
    assert isinstance(perceiver, PluginPerceiver) and perceiver.name == "truth"
    frame = plane_frame()
    for level in (4, 2, 1):
        pyramid, record = perceiver.infer(frame, level)
        assert pyramid.max_level == level and record.level == level
        assert record.active_voxels == tuple(int((g >= 0.5).sum()) for g in pyramid.probabilities)
        assert list(record.stage_ms) == ["infer"] and record.stage_ms["infer"] > 0  # filled in: none were given
    assert perceiver.inner.levels_asked == [4, 2, 1]
    full = depth_to_occupancy(frame.depth_m, CAMERA.K, perceiver.grid)
    assert np.array_equal(perceiver.infer(frame)[0].finest_binary(), full.finest_binary())


def test_extra_levels_are_dropped_and_a_full_record_is_kept(tmp_path):
    perceiver = make_perceiver(config(f"{plugin_file(tmp_path)}:build_perceiver"))
    pyramid, record = perceiver.infer(plane_frame(), 3)  # the plug-in ignores max_level and returns all four
    assert pyramid.max_level == 3 and record.level == 3 and len(record.active_voxels) == 3
    result = "truncate(pyramid, max_level), ComputeRecord({'match': 1.5}, 7, (1, 2, 3), max_level)"
    pyramid, record = make_perceiver(config(str(plugin_file(tmp_path, result, "t2.py")))).infer(plane_frame(), 3)
    assert record == ComputeRecord({"match": 1.5}, 7, (1, 2, 3), 3)


@pytest.mark.parametrize("result, fragment", [
    ("pyramid", "returned a OccupancyPyramid, expected (OccupancyPyramid, ComputeRecord)"),
    ("pyramid.probabilities, ComputeRecord()", "returned a tuple as occupancy, expected an OccupancyPyramid"),
    ("pyramid, {}", "returned a dict as its record, expected a ComputeRecord"),
    ("truncate(pyramid, 2), ComputeRecord()", "returned levels 1..2 when asked for 1..4"),
    ("pyramid, ComputeRecord(level=3)", "reported level 3 when asked for 4"),
    ("type(pyramid)(type(self.grid)(32), pyramid.probabilities), ComputeRecord()", "returned occupancy over"),
    ("type(pyramid)(self.grid, pyramid.probabilities[:3] + (pyramid.probabilities[2],)), ComputeRecord()",
     "returned level 4 of shape (32, 32, 32), expected (64, 64, 64)"),
    ("1 / 0", "infer raised ZeroDivisionError: division by zero"),
])
def test_a_plugin_that_breaks_the_protocol_is_one_line_naming_it(tmp_path, result, fragment):
    spec = str(plugin_file(tmp_path, result))
    perceiver = make_perceiver(config(spec))
    with pytest.raises(PluginError) as caught:
        perceiver.infer(plane_frame())
    message = str(caught.value)
    assert message.startswith(f"perception backend {spec!r}: ") and fragment in message and "\n" not in message


def test_a_plugin_that_cannot_be_found_or_built_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"^perception.backend: cannot import 'no_such_pkg.bm' for backend "
                                          r"'no_such_pkg.bm:build'; pass path/to/file.py:callable"):
        make_perceiver(config("no_such_pkg.bm:build"))
    (tmp_path / "junk.py").write_text("def build(cfg):\n    return 42\n\ndef broken(cfg):\n    raise KeyError('x')\n")
    with pytest.raises(ConfigError, match=r"returned a int, not a Perceiver \(no infer\(frame, max_level\) method\)"):
        make_perceiver(config(f"{tmp_path / 'junk.py'}:build"))
    with pytest.raises(ConfigError, match="has no callable 'build_perceiver'"):
        make_perceiver(config(str(tmp_path / "junk.py")))
    with pytest.raises(PluginError, match="building it raised KeyError: 'x'"):
        make_perceiver(config(f"{tmp_path / 'junk.py'}:broken"))
    with pytest.raises(ConfigError, match="perceives the ROI"):
        PluginPerceiver(make_perceiver(config("oracle", "occupancy.n_voxels=32")), "x.py", config("oracle")
                        .occupancy.grid())


def test_the_stereo_bm_example_finds_a_textured_plane():
    perceiver = make_perceiver(config(f"{STEREO_BM}:build", "perception.options.num_disparities=32",
                                      "perception.options.block_size=9"))
    assert perceiver.name == "stereo_bm" and perceiver.inner.settings.block_size == 9
    frame = plane_frame(15)  # 0.536 m away: mid-voxel, so sub-pixel errors keep it in its slab
    pyramid, record = perceiver.infer(frame, 4)
    assert set(record.stage_ms) == {"disparity", "voxelize"} and record.macs == 0 and record.level == 4
    disparity = perceiver.inner.disparity(frame)
    valid = disparity > 0
    assert valid.mean() > 0.5 and np.median(np.abs(disparity[valid] - 15)) < 0.5
    truth = depth_to_occupancy(frame.depth_m, CAMERA.K, perceiver.grid).finest_binary()
    found = pyramid.finest_binary()
    assert (found & truth).sum() / (found | truth).sum() > 0.5
    with pytest.raises(ConfigError, match=r"^perception.options.block_size: must be <= 51; got 99$"):
        make_perceiver(config(f"{STEREO_BM}:build", "perception.options.block_size=99"))
    with pytest.raises(ConfigError, match=r"^perception.options.blocksize: unknown key"):
        make_perceiver(config(f"{STEREO_BM}:build", "perception.options.blocksize=9"))

