"""The robot's body is stated once (simnav.body) and every reader sees the same outline."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from simnav.body import JACKAL
from simnav.config import CostmapConfig, load_config
from simnav.mapping import Costmap
from simnav.sim.robot import JACKAL_URDF, jackal_urdf
from simnav.trials.loop import safety_outline


def _visual_extent(urdf: str) -> tuple[float, float]:
    """Largest |x| and |y| (m) any box visual of the base link reaches."""
    link = next(lk for lk in ET.fromstring(urdf).iter("link") if lk.get("name") == "base_link")
    xs, ys = [], []
    for visual in link.iter("visual"):
        box = visual.find("geometry/box")
        if box is None:
            continue
        size = [float(v) for v in box.get("size").split()]
        xyz = [float(v) for v in visual.find("origin").get("xyz").split()]
        xs.append(abs(xyz[0]) + size[0] / 2)
        ys.append(abs(xyz[1]) + size[1] / 2)
    return max(xs), max(ys)


def test_the_robot_model_is_built_from_the_body():
    assert JACKAL_URDF.read_text() == jackal_urdf()
    assert _visual_extent(jackal_urdf()) == pytest.approx((JACKAL.length_m / 2, JACKAL.width_m / 2))
    assert (JACKAL.length_m, JACKAL.width_m) == pytest.approx((0.51, 0.43))


def test_the_planners_footprint_is_the_body_plus_their_own_padding():
    for padding in (0.0, 0.03, 0.2):
        footprint = Costmap.local(CostmapConfig(footprint_padding_m=padding)).footprint
        assert (footprint.length_m, footprint.width_m) == pytest.approx((JACKAL.length_m + 2 * padding,
                                                                         JACKAL.width_m + 2 * padding))


def test_the_safety_metric_uses_the_true_outline_whatever_the_planner_pads():
    outline = safety_outline()
    assert np.abs(outline).max(axis=0) == pytest.approx([JACKAL.length_m / 2, JACKAL.width_m / 2])
    # The planner's default footprint is wider by its padding; the metric does not follow it.
    planner = Costmap.local(CostmapConfig()).footprint
    assert planner.length_m / 2 > np.abs(outline[:, 0]).max() + 0.02


def test_the_config_bounds_are_the_hardware_limits():
    limits = JACKAL.limits
    cfg = load_config(overrides=[f"robot.max_v_mps={limits.max_v_mps}", f"dwa.max_v_mps={limits.max_v_mps}",
                                 f"dwa.max_w_radps={limits.max_w_radps}",
                                 f"robot.max_acc_mps2={limits.max_acc_mps2}"])
    assert cfg.dwa.max_v_mps == cfg.robot.max_v_mps == limits.max_v_mps
