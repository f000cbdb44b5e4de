"""camera.parallel_eyes: the right eye drawn by a copy of the world in a second process gives the same frames."""

from __future__ import annotations

import numpy as np
import pytest

from simnav.config import load_config, replace
from simnav.errors import SimnavError
from simnav.sim.scene import open_scene
from simnav.types import Twist

SMALL = {"width_px": 112, "height_px": 64, "fx_px": 47.0, "fy_px": 47.0}


def test_parallel_eyes_render_the_same_frames_as_one_process() -> None:
    cfg = replace(load_config(), camera=SMALL)
    with open_scene("barn:1", replace(cfg, camera={"parallel_eyes": True})) as parallel, \
            open_scene("barn:1", cfg) as serial:
        assert parallel.rig.right_eye is not None and serial.rig.right_eye is None
        for scene in (parallel, serial):
            scene.rig.sensor = None  # its noise draws would differ between the scenes' renders
        for _ in range(3):
            # Drive both robots alike: the copy must follow the robot's pose and its wheels.
            for scene in (parallel, serial):
                scene.robot.set_command(Twist(0.6, 0.8))
                for _ in range(48):
                    scene.step()
            a, b = parallel.render(), serial.render()
            assert np.array_equal(a.left_rgb, b.left_rgb)
            assert np.array_equal(a.right_rgb, b.right_rgb)
            assert np.array_equal(a.depth_m, b.depth_m)
        process = parallel.rig.right_eye._process
    assert process.poll() is not None  # closing the scene stopped the copy


def test_a_dead_right_eye_process_is_a_clear_error() -> None:
    cfg = replace(load_config(), camera={**SMALL, "parallel_eyes": True})
    with open_scene("barn:1", cfg) as scene:
        scene.rig.right_eye._process.kill()
        scene.rig.right_eye._process.wait()
        with pytest.raises(SimnavError, match="parallel_eyes false"):
            scene.render()
