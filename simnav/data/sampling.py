"""What each world and each sample of a dataset is: world sources, splits, robot poses and randomisation draws.

Everything is a pure function of (dataset seed, index): world `w` draws from `SeedSequence([seed, 0, w])` and
sample `i` from `SeedSequence([seed, 1, i])`, so a sample's content depends neither on the number of workers nor
on which samples were generated before it (a resumed run reproduces the samples an uninterrupted one makes).
World `w` owns the samples `w * samples_per_world ... (w + 1) * samples_per_world - 1`.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from simnav.body import JACKAL
from simnav.config import CameraMountConfig, DataConfig, SensorConfig
from simnav.types import Pose2D

if TYPE_CHECKING:  # only for annotations: importing simnav.sim loads pybullet
    from simnav.sim.doorways import Doorway

# Keeps the footprint inside the navigable bounds (half the diagonal, rounded up).
_BOUNDS_MARGIN_M = 0.35
_CANDIDATES_PER_ROUND = 32
_ROUNDS = 40
_GRADIENT_STEP_M = 0.05
_DOORWAY_ROUNDS = 4
_WORLD_TAG, _SAMPLE_TAG = 0, 1
_SOURCES = ("cluttered", "corridor", "office", "mesh", "barn")


@dataclass(frozen=True)
class WorldPlan:
    """One world of a dataset.

    Attributes:
        index: world index.
        source: world source string (`random:cluttered:123`, `office`, `barn:7`).
        split: "train", "val" or "test".
        scene_seed: seed of the scene built for it (texture draws).
        texture_strength: strength override of every surface; None keeps the world's own.
        randomize_textures: whether surfaces get new patterns and colours.
    """

    index: int
    source: str
    split: str
    scene_seed: int
    texture_strength: float | None
    randomize_textures: bool


def world_rng(seed: int, world_index: int) -> np.random.Generator:
    """The generator of world `world_index` of a dataset with seed `seed`."""
    return np.random.default_rng(np.random.SeedSequence([seed, _WORLD_TAG, world_index]))


def sample_rngs(seed: int, index: int, n: int) -> list[np.random.Generator]:
    """`n` independent generators of sample `index` (one per consumer, so consumers never shift each other)."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence([seed, _SAMPLE_TAG, index]).spawn(n)]


def split_of(source: str, cfg: DataConfig) -> str:
    """The split a world belongs to: forced by name, else by a hash of its source string (stable across seeds)."""
    for split, names in (("train", cfg.train_worlds), ("val", cfg.val_worlds), ("test", cfg.test_worlds)):
        if source in names:
            return split
    u = int.from_bytes(hashlib.sha256(source.encode()).digest()[:8], "big") / 2.0**64
    if u < cfg.test_fraction:
        return "test"
    if u < cfg.test_fraction + cfg.val_fraction:
        return "val"
    return "train"


def plan_world(seed: int, world_index: int, cfg: DataConfig) -> WorldPlan:
    """Draw world `world_index`: its source (by the config's weights), split and appearance settings."""
    rng = world_rng(seed, world_index)
    weights = np.array([cfg.weight_cluttered, cfg.weight_corridor, cfg.weight_office, cfg.weight_mesh,
                        cfg.weight_barn], dtype=np.float64)
    kind = _SOURCES[int(rng.choice(len(_SOURCES), p=weights / weights.sum()))]
    procedural_seed = int(rng.integers(0, 2**31 - 1))
    if kind == "mesh":
        source = cfg.mesh_worlds[int(rng.integers(len(cfg.mesh_worlds)))]
    elif kind == "barn":
        source = f"barn:{cfg.barn_worlds[int(rng.integers(len(cfg.barn_worlds)))]}"
    else:
        source = f"random:{kind}:{procedural_seed}"
    keep = rng.random() < cfg.keep_texture_strength_prob
    strength = None if keep else float(rng.uniform(*cfg.texture_strength))
    randomize = bool(rng.random() < cfg.randomize_textures_prob)
    return WorldPlan(index=world_index, source=source, split=split_of(source, cfg),
                     scene_seed=int(rng.integers(0, 2**31 - 1)), texture_strength=strength,
                     randomize_textures=randomize)


def world_sample_range(world_index: int, cfg: DataConfig, num_samples: int) -> range:
    """Sample indices world `world_index` owns among the first `num_samples`."""
    start = world_index * cfg.samples_per_world
    return range(start, min(start + cfg.samples_per_world, num_samples))


def num_worlds(cfg: DataConfig, num_samples: int) -> int:
    """Worlds needed for `num_samples` samples."""
    return math.ceil(num_samples / cfg.samples_per_world)


# ---------------------------------------------------------------------------------------------------------------
# Per-sample draws
# ---------------------------------------------------------------------------------------------------------------


def draw_sensor(cfg: DataConfig, base: SensorConfig, rng: np.random.Generator) -> SensorConfig:
    """The sensor model of one sample: uniform draws from the config's ranges (or `base` when not randomised)."""
    if not cfg.randomize_sensor:
        return base
    names = ("noise_std", "shot_noise", "exposure_mismatch", "brightness_offset_std", "blur_sigma_px", "vignetting")
    return SensorConfig(**{name: float(rng.uniform(*getattr(cfg, name))) for name in names})


def draw_mount(cfg: DataConfig, base: CameraMountConfig, rng: np.random.Generator) -> CameraMountConfig:
    """The camera mount of one sample: the nominal height and pitch jittered uniformly by the config's amounts."""
    dz = float(rng.uniform(-1.0, 1.0)) * cfg.camera_height_jitter_m
    dpitch = float(rng.uniform(-1.0, 1.0)) * cfg.camera_pitch_jitter_rad
    return CameraMountConfig(x_m=base.x_m, y_m=base.y_m, z_m=base.z_m + dz, pitch_rad=base.pitch_rad + dpitch)


class DistanceField(Protocol):
    """Planar obstacle distance queries (a BuiltWorld)."""

    def distance_xy(self, points_xy: np.ndarray, z_min_m: float = 0.0, z_max_m: float = 0.5) -> np.ndarray:
        """(N, 2) world points -> (N,) distance to the nearest obstacle footprint (m)."""
        ...


def footprint_outline(points_per_side: int = 5) -> np.ndarray:
    """(P, 2) points on the robot's footprint rectangle (robot frame, m), corners and edge points, plus the centre.

    Probing the outline (0.1 m apart) and the centre finds every obstacle wider than that spacing; the contact
    check after placing the robot catches the rest.
    """
    # The robot's outline with bumpers and fenders; poses keep this rectangle clear of obstacles.
    hx, hy = JACKAL.length_m / 2, JACKAL.width_m / 2
    t = np.linspace(-1.0, 1.0, points_per_side)
    edges = [np.column_stack([t * hx, np.full_like(t, s * hy)]) for s in (-1, 1)]
    edges += [np.column_stack([np.full_like(t, s * hx), t * hy]) for s in (-1, 1)]
    return np.unique(np.vstack(edges + [np.zeros((1, 2))]), axis=0)


def footprint_clearance(world: DistanceField, xy: np.ndarray, yaw: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """(N,) least distance (m) from the footprint outline at poses (xy (N, 2), yaw (N,)) to any obstacle.

    The distance of an outline point is a lower bound on the clearance of the rectangle near it, so the result
    is the clearance up to the outline's point spacing; 0 means an obstacle touches or enters the footprint.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    px = xy[:, None, 0] + c[:, None] * outline[None, :, 0] - s[:, None] * outline[None, :, 1]
    py = xy[:, None, 1] + s[:, None] * outline[None, :, 0] + c[:, None] * outline[None, :, 1]
    d = world.distance_xy(np.column_stack([px.ravel(), py.ravel()]))
    return d.reshape(len(xy), len(outline)).min(axis=1)


def _obstacle_heading(world: DistanceField, xy: np.ndarray) -> np.ndarray:
    """(N,) heading (rad) towards the nearest obstacle: down the gradient of the distance field."""
    h = _GRADIENT_STEP_M
    probes = np.concatenate([xy + [h, 0.0], xy - [h, 0.0], xy + [0.0, h], xy - [0.0, h]])
    d = world.distance_xy(probes).reshape(4, len(xy))
    d = np.where(np.isfinite(d), d, 1e6)
    gx, gy = d[0] - d[1], d[2] - d[3]
    return np.arctan2(-gy, -gx)


@dataclass(frozen=True)
class PoseDraw:
    """A candidate robot pose with what it was drawn for.

    Attributes:
        pose: the pose in the world frame.
        clearance_m: footprint clearance to the nearest obstacle (m, from the outline probes).
        near: whether it satisfies the near-obstacle band.
        facing: whether its heading was aimed at the nearest obstacle (or at a doorway).
        doorway: the doorway it was placed before and aimed at, or None.
    """

    pose: Pose2D
    clearance_m: float
    near: bool
    facing: bool
    doorway: Doorway | None = None


def candidate_poses(world: DistanceField, bounds_xy: tuple[float, float, float, float], cfg: DataConfig,
                    rng: np.random.Generator) -> Iterator[PoseDraw]:
    """Collision-free candidate poses, best first, for one sample.

    With probability `near_obstacle_prob` the sample wants a footprint clearance in [near_min_m, near_max_m]
    (the paper's robot drove near static obstacles), else any clearance >= min_clearance_m; with probability
    `face_obstacle_prob` the heading points at the nearest obstacle (jittered by face_jitter_rad), else it is
    uniform. Candidates come in rounds of uniform positions inside the bounds; when no round yields a near pose,
    free poses without the near condition follow. The caller confirms each with a contact check and takes the
    first that passes, so the sequence (and the sample) is a pure function of `rng`.
    """
    want_near = bool(rng.random() < cfg.near_obstacle_prob)
    want_face = bool(rng.random() < cfg.face_obstacle_prob)
    outline = footprint_outline()
    xmin, ymin, xmax, ymax = bounds_xy
    lo = np.array([xmin + _BOUNDS_MARGIN_M, ymin + _BOUNDS_MARGIN_M])
    hi = np.array([max(xmax - _BOUNDS_MARGIN_M, lo[0]), max(ymax - _BOUNDS_MARGIN_M, lo[1])])
    fallback: list[PoseDraw] = []
    for _ in range(_ROUNDS):
        xy = rng.uniform(lo, hi, size=(_CANDIDATES_PER_ROUND, 2))
        yaw = rng.uniform(-math.pi, math.pi, _CANDIDATES_PER_ROUND)
        if want_face:
            aimed = _obstacle_heading(world, xy) + rng.normal(0.0, cfg.face_jitter_rad, _CANDIDATES_PER_ROUND)
            yaw = np.angle(np.exp(1j * aimed))
        clearance = footprint_clearance(world, xy, yaw, outline)
        free = clearance >= cfg.min_clearance_m
        near = free & (clearance >= cfg.near_min_m) & (clearance <= cfg.near_max_m)
        for k in range(_CANDIDATES_PER_ROUND):
            draw = PoseDraw(Pose2D(float(xy[k, 0]), float(xy[k, 1]), float(yaw[k])), float(clearance[k]),
                            bool(near[k]), want_face)
            if near[k] or (free[k] and not want_near):
                yield draw
            elif free[k] and len(fallback) < _CANDIDATES_PER_ROUND:
                fallback.append(draw)
    yield from fallback


def doorway_poses(world: DistanceField, doors: Sequence[Doorway], cfg: DataConfig,
                  rng: np.random.Generator) -> Iterator[PoseDraw]:
    """Collision-free poses before the doorways `doors`, aimed at their openings, for one sample.

    Each candidate picks a doorway and a side uniformly, stands `doorway_distance_m` (uniform) before its wall
    line, offset along the wall by up to `doorway_offset_m`, and heads at the opening's centre (jittered by
    face_jitter_rad): the frames where a network must see the gap as free. Candidates come in rounds like
    `candidate_poses`; those with a footprint clearance below min_clearance_m are dropped.
    """
    outline = footprint_outline()
    centres = np.array([d.centre_xy for d in doors])
    alongs = np.array([d.along_xy for d in doors])
    normals = np.array([d.normal_xy for d in doors])
    for _ in range(_DOORWAY_ROUNDS):
        k = rng.integers(len(doors), size=_CANDIDATES_PER_ROUND)
        side = rng.choice([-1.0, 1.0], size=_CANDIDATES_PER_ROUND)
        distance = rng.uniform(*cfg.doorway_distance_m, _CANDIDATES_PER_ROUND)
        offset = rng.uniform(-cfg.doorway_offset_m, cfg.doorway_offset_m, _CANDIDATES_PER_ROUND)
        jitter = rng.normal(0.0, cfg.face_jitter_rad, _CANDIDATES_PER_ROUND)
        xy = centres[k] + (side * distance)[:, None] * normals[k] + offset[:, None] * alongs[k]
        to_door = centres[k] - xy
        yaw = np.angle(np.exp(1j * (np.arctan2(to_door[:, 1], to_door[:, 0]) + jitter)))
        clearance = footprint_clearance(world, xy, yaw, outline)
        for j in np.flatnonzero(clearance >= cfg.min_clearance_m):
            near = bool(cfg.near_min_m <= clearance[j] <= cfg.near_max_m)
            yield PoseDraw(Pose2D(float(xy[j, 0]), float(xy[j, 1]), float(yaw[j])), float(clearance[j]), near,
                           facing=True, doorway=doors[int(k[j])])


def sample_poses(world: DistanceField, bounds_xy: tuple[float, float, float, float], doors: Sequence[Doorway],
                 cfg: DataConfig, rng: np.random.Generator) -> Iterator[PoseDraw]:
    """The candidate poses of one sample: before a doorway with probability doorway_prob, else `candidate_poses`.

    With doorway_prob 0 nothing extra is drawn from `rng`, so datasets made before doorway poses existed are
    reproduced exactly; a world without doorways (`doors` empty) always takes the usual draw. The usual candidates
    follow the doorway ones, for a doorway whose every pose is blocked.
    """
    if cfg.doorway_prob > 0 and doors and rng.random() < cfg.doorway_prob:
        yield from doorway_poses(world, doors, cfg, rng)
    yield from candidate_poses(world, bounds_xy, cfg, rng)
