"""Procedural textures: determinism, tiling, strength, and that they really show up in a pybullet render."""

import math

import numpy as np
import pybullet as p
import pytest

from simnav.config import WorldConfig
from simnav.sim.meshes import box_mesh, cylinder_mesh, sphere_mesh
from simnav.sim.textures import make_texture, random_surface, spectral_noise
from simnav.sim.world_builder import build_world
from simnav.sim.world_spec import PATTERNS, SurfaceSpec, WorldSpec, wall_obstacle
from simnav.types import Pose2D


@pytest.mark.parametrize("pattern", PATTERNS)
def test_textures_are_seeded_tileable_images(pattern: str) -> None:
    surface = SurfaceSpec(pattern=pattern, colors=((0.6, 0.4, 0.3), (0.3, 0.3, 0.35)), strength=1.0)
    a = make_texture(surface, 64, np.random.default_rng(1))
    b = make_texture(surface, 64, np.random.default_rng(1))
    c = make_texture(surface, 64, np.random.default_rng(2))
    assert a.shape == (64, 64, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    # Tileable: the jump across the wrap-around seam is no larger than between ordinary neighbouring columns.
    g = a.astype(float).mean(axis=2)
    seam = np.abs(g[:, 0] - g[:, -1]).mean()
    inner = np.abs(np.diff(g, axis=1)).mean()
    assert seam < 3.0 * inner + 2.0


def test_strength_scales_contrast() -> None:
    surface = SurfaceSpec(pattern="noise", colors=((0.7, 0.7, 0.7), (0.2, 0.2, 0.2)))
    stds = [make_texture(surface, 128, np.random.default_rng(0), strength=s).std() for s in (1.0, 0.3, 0.05)]
    assert stds[0] > 3 * stds[1] > 3 * 2 * stds[2] > 0


def test_spectral_noise_is_normalised() -> None:
    n = spectral_noise(128, np.random.default_rng(0))
    assert abs(n.mean()) < 1e-6 and n.std() == pytest.approx(1.0)


def test_random_surfaces_mix_weak_and_rich_texture() -> None:
    rng = np.random.default_rng(0)
    strengths = np.array([random_surface(rng).strength for _ in range(200)])
    assert 0.15 < (strengths < 0.35).mean() < 0.6


def test_primitive_uvs_are_metric() -> None:
    # One UV unit per metre along every face, whatever the object's size: a 4 m x 2 m wall gets 4 x 2 copies.
    box = box_mesh((4.0, 0.1, 2.0))
    assert np.ptp(box.uv[:, 0]) == pytest.approx(4.0) and np.ptp(box.uv[:, 1]) == pytest.approx(2.0)
    cyl = cylinder_mesh(0.5, 1.0)
    assert np.ptp(cyl.uv[:, 0]) == pytest.approx(2 * math.pi * 0.5)
    sph = sphere_mesh(0.3)
    assert np.ptp(sph.uv[:, 1]) == pytest.approx(math.pi * 0.3)


def _render_wall(strength: float) -> np.ndarray:
    """A 4 m wall 1.5 m in front of a camera at 0.3 m height; returns the grey image (rows, cols)."""
    surface = SurfaceSpec(pattern="noise", colors=((0.7, 0.6, 0.5), (0.3, 0.3, 0.35)), strength=strength,
                          scale_m=1.0)
    spec = WorldSpec(name="wall", obstacles=(wall_obstacle("wall", (1.5, -2.0), (1.5, 2.0), 0.1, 2.0, surface),),
                     ground=surface, start=Pose2D(0.0, 0.0), goal_xy=(1.0, 0.0), goal_tolerance_m=0.5, timeout_s=10,
                     bounds_xy=(-1.0, -2.0, 1.5, 2.0))
    client = p.connect(p.DIRECT)
    try:
        world = build_world(spec, client, WorldConfig(texture_px=128), np.random.default_rng(0))
        view = p.computeViewMatrix([0.0, 0.0, 0.6], [1.0, 0.0, 0.6], [0.0, 0.0, 1.0])
        proj = p.computeProjectionMatrixFOV(40.0, 1.0, 0.05, 10.0)
        light = world.lighting
        _, _, rgb, _, seg = p.getCameraImage(64, 64, view, proj, lightDirection=light.direction,
                                             lightAmbientCoeff=light.ambient, lightDiffuseCoeff=light.diffuse,
                                             renderer=p.ER_TINY_RENDERER, physicsClientId=client)
        rgb = np.asarray(rgb, np.uint8).reshape(64, 64, 4)[:, :, :3].astype(float)
        seg = np.asarray(seg).reshape(64, 64)
        wall_id = next(iter(world.body_names))
        assert (seg == wall_id).mean() > 0.9, "the camera should see the wall only"
        return rgb.mean(axis=2)[seg == wall_id]
    finally:
        p.disconnect(client)


def test_textures_appear_in_a_render_with_the_asked_contrast() -> None:
    rich, weak = _render_wall(1.0), _render_wall(0.05)
    assert rich.std() > 10.0
    assert weak.std() < 3.0
    assert abs(rich.mean() - weak.mean()) < 25.0  # same paint, different contrast
