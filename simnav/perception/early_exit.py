"""Early-exit policies: choose the next tick's octree level from what this tick saw.

Levels: 1 = coarsest (8^3) ... 4 = finest (64^3); level 0 means "skip perception on the next tick" (the agent
keeps its map and plans on). A policy is a small object with its parameters from `EarlyExitConfig`;
`next_level` is called once per control tick with the pyramid just decoded, or None on a skipped tick.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from simnav.config import EarlyExitConfig
from simnav.errors import ConfigError
from simnav.types import Pose2D
from simnav.voxels import OccupancyPyramid, VoxelGridSpec


@dataclass(frozen=True)
class Region:
    """A box in the camera frame (x right, y down, z forward; metres); None spans the whole ROI."""

    x_half_width_m: float | None = None
    y_min_m: float | None = None
    y_max_m: float | None = None
    z_max_m: float | None = None

    def mask(self, spec: VoxelGridSpec, level: int) -> np.ndarray:
        """(g, g, g) bool, read-only: voxels of `level` whose centre lies in the region.

        Built once per region, grid and level and then shared: policies ask on every tick, and building the mask
        costs more than the rest of a policy's tick.
        """
        return _region_mask(self, spec, level)


@functools.lru_cache(maxsize=64)
def _region_mask(region: Region, spec: VoxelGridSpec, level: int) -> np.ndarray:
    """`Region.mask`, computed (read-only, as the cache shares it)."""
    centres = spec.centres(level)
    inside = np.ones(centres.shape[:3], dtype=bool)
    x, y, z = centres[..., 0], centres[..., 1], centres[..., 2]
    if region.x_half_width_m is not None:
        inside &= np.abs(x) <= region.x_half_width_m
    if region.y_min_m is not None:
        inside &= y >= region.y_min_m
    if region.y_max_m is not None:
        inside &= y <= region.y_max_m
    z_max = spec.min_m[2] + spec.n_voxels * spec.voxel_size_m / 2 if region.z_max_m is None else region.z_max_m
    inside &= z <= z_max
    inside.flags.writeable = False
    return inside


def occupied_in_region(pyramid: OccupancyPyramid, level: int, region: Region, threshold: float) -> bool:
    """True when any voxel of `level` inside `region` has probability >= threshold."""
    return bool((pyramid.probability(level)[region.mask(pyramid.spec, level)] >= threshold).any())


class EarlyExitPolicy(Protocol):
    """Chooses the octree level of the next perception tick."""

    name: str

    def reset(self) -> int:
        """Forget history; return the level of the first tick."""
        ...

    def next_level(self, pyramid: OccupancyPyramid | None, level: int, speed_mps: float = 0.0,
                   pose: Pose2D | None = None) -> int:
        """The level for the next tick (0 = skip it).

        Args:
            pyramid: this tick's result, decoded to `level`; None (and level 0) on a skipped tick.
            level: the level this tick decoded.
            speed_mps: the robot's forward speed.
            pose: the robot's pose at this tick (world frame); policies that gate on motion need it.
        """
        ...


class AlwaysFull:
    """Decode every level on every tick (no early exit)."""

    name = "always-full"

    def __init__(self, cfg: EarlyExitConfig) -> None:
        self.level = cfg.max_level

    def reset(self) -> int:
        """The first tick decodes everything."""
        return self.level

    def next_level(self, pyramid: OccupancyPyramid, level: int, speed_mps: float = 0.0,
                   pose: Pose2D | None = None) -> int:
        """Always the finest level allowed."""
        return self.level


class Fixed:
    """Decode a fixed number of levels every tick."""

    name = "fixed"

    def __init__(self, cfg: EarlyExitConfig) -> None:
        self.level = cfg.fixed_level

    def reset(self) -> int:
        """The fixed level."""
        return self.level

    def next_level(self, pyramid: OccupancyPyramid, level: int, speed_mps: float = 0.0,
                   pose: Pose2D | None = None) -> int:
        """The fixed level."""
        return self.level


class PaperPolicy:
    """The paper's rule: one level coarser when the region p' ahead is clear, one level finer otherwise.

    The published node looks at the near half of the depth axis over the whole width and height; that is the
    default region here. Bounded to [min_level, max_level].
    """

    name = "paper"

    def __init__(self, cfg: EarlyExitConfig) -> None:
        self.cfg = cfg
        self.region = Region(cfg.region_x_half_width_m, cfg.region_y_min_m, cfg.region_y_max_m, cfg.region_z_max_m)

    def reset(self) -> int:
        """Start at the configured level."""
        return min(max(self.cfg.start_level, self.cfg.min_level), self.cfg.max_level)

    def next_level(self, pyramid: OccupancyPyramid, level: int, speed_mps: float = 0.0,
                   pose: Pose2D | None = None) -> int:
        """Coarser by one if nothing is occupied in p', finer by one otherwise."""
        clear = not occupied_in_region(pyramid, level, self.region, self.cfg.threshold)
        step = -1 if clear else 1
        return min(max(level + step, self.cfg.min_level), self.cfg.max_level)


class HysteresisPolicy:
    """Finer at once when something is in the way, coarser only after a run of clear ticks; optionally skip ticks.

    The paper's rule flips a level on every tick and looks at a fixed region; here the region's depth grows
    with speed (`min_lookahead_m + speed * lookahead_s`, i.e. how far the robot travels before it could
    react), an obstacle jumps straight to the finest level (a level-by-level climb costs one tick per
    level while the robot closes in), and the decoder coarsens by one level only after
    `clear_ticks_to_coarsen` clear ticks in a row, which removes the paper rule's oscillation.

    Coarser levels save little: the 2D feature extractor, which every level needs, costs most of the network.
    So once the region has stayed clear at `min_level` for another `clear_ticks_to_coarsen` ticks, the policy
    skips the next `skip_ticks_when_clear` perception ticks entirely (0 disables it); the robot plans on its
    map meanwhile. Keep skip_ticks x control period well below `lookahead_s`, so the robot cannot reach the
    far edge of a region it last saw clear.
    """

    name = "hysteresis"

    def __init__(self, cfg: EarlyExitConfig) -> None:
        self.cfg = cfg
        self._clear_ticks = 0
        self._skips_left = 0

    def reset(self) -> int:
        """Start at the configured level with no clear history."""
        self._clear_ticks = 0
        self._skips_left = 0
        return min(max(self.cfg.start_level, self.cfg.min_level), self.cfg.max_level)

    def region(self, speed_mps: float) -> Region:
        """The region p' for the current speed."""
        depth = self.cfg.min_lookahead_m + max(speed_mps, 0.0) * self.cfg.lookahead_s
        return Region(self.cfg.region_x_half_width_m, self.cfg.region_y_min_m, self.cfg.region_y_max_m, depth)

    def next_level(self, pyramid: OccupancyPyramid | None, level: int, speed_mps: float = 0.0,
                   pose: Pose2D | None = None) -> int:
        """Finest level on an obstacle; one coarser after enough clear ticks; skip ticks when long clear."""
        if pyramid is None:  # this tick was skipped
            self._skips_left -= 1
            return 0 if self._skips_left > 0 else self.cfg.min_level
        near = occupied_in_region(pyramid, level, self.region(speed_mps), self.cfg.threshold)
        level, long_clear = self._coarsen_or_hold(near, level)
        if long_clear and self.cfg.skip_ticks_when_clear > 0:
            self._skips_left = self.cfg.skip_ticks_when_clear
            return 0
        return level

    def _coarsen_or_hold(self, near: bool, level: int) -> tuple[int, bool]:
        """The next level, and whether a full run of clear ticks at `min_level` has just ended."""
        if near:
            self._clear_ticks = 0
            return self.cfg.max_level, False
        self._clear_ticks += 1
        if self._clear_ticks < self.cfg.clear_ticks_to_coarsen:
            return level, False
        self._clear_ticks = 0
        if level > self.cfg.min_level:
            return level - 1, False
        return level, True


class MotionPolicy(HysteresisPolicy):
    """The hysteresis levels, and a new perception tick only once the camera has moved enough to see anew.

    In a static world two images from the same viewpoint show the same scene, so decoding the second one buys
    nothing: the costmap already holds it. This policy keeps the pose of the last perceived tick and skips the
    ticks after it (the planner runs on the map meanwhile) until the robot has driven `refresh_distance_m` from
    there (`refresh_distance_near_m` while the speed-dependent region of `HysteresisPolicy` holds an obstacle),
    or turned `refresh_yaw_rad`, or `max_skip_ticks` ticks in a row were skipped: a floor on the perception
    rate for anything that moves by itself. The check runs at each tick for the next one and adds the last
    tick's motion, so the next view comes at the tick the robot is expected to reach the refresh distance.
    A robot that creeps past an obstacle or waits in a recovery therefore perceives rarely, one that drives
    or turns perceives at every tick it needs. Without a pose (`pose=None`) every tick is perceived.
    """

    name = "motion"

    def __init__(self, cfg: EarlyExitConfig) -> None:
        super().__init__(cfg)
        self._anchor: Pose2D | None = None
        self._previous: Pose2D | None = None
        self._near = True
        self._skipped = 0
        self._level = cfg.max_level

    def reset(self) -> int:
        """No anchor pose: the first tick is perceived at the configured level."""
        self._anchor = self._previous = None
        self._near = True
        self._skipped = 0
        self._level = super().reset()
        return self._level

    def next_level(self, pyramid: OccupancyPyramid | None, level: int, speed_mps: float = 0.0,
                   pose: Pose2D | None = None) -> int:
        """The hysteresis level once the view has changed enough, else 0 (skip)."""
        if pyramid is not None:
            self._anchor, self._skipped = pose, 0
            self._near = occupied_in_region(pyramid, level, self.region(speed_mps), self.cfg.threshold)
            self._level, _ = self._coarsen_or_hold(self._near, level)
        else:
            self._skipped += 1
        previous, self._previous = self._previous, pose
        if pose is None or self._anchor is None or self._skipped >= self.cfg.max_skip_ticks:
            return self._level
        # Where the robot will be at the next tick: here plus the last tick's motion.
        step_m, step_rad = _motion(previous, pose) if previous is not None else (0.0, 0.0)
        moved_m, turned_rad = _motion(self._anchor, pose)
        refresh_m = self.cfg.refresh_distance_near_m if self._near else self.cfg.refresh_distance_m
        if moved_m + step_m >= refresh_m or turned_rad + step_rad >= self.cfg.refresh_yaw_rad:
            return self._level
        return 0


def _motion(start: Pose2D, end: Pose2D) -> tuple[float, float]:
    """Distance (m) and absolute heading change (rad) from `start` to `end`."""
    return (math.hypot(end.x_m - start.x_m, end.y_m - start.y_m),
            abs(math.remainder(end.yaw_rad - start.yaw_rad, math.tau)))


POLICIES: dict[str, type] = {p.name: p for p in (PaperPolicy, AlwaysFull, Fixed, HysteresisPolicy, MotionPolicy)}


def make_policy(cfg: EarlyExitConfig) -> EarlyExitPolicy:
    """Build the policy named by `cfg.policy`."""
    try:
        return POLICIES[cfg.policy](cfg)
    except KeyError:
        raise ConfigError(f"early_exit.policy: unknown policy {cfg.policy!r}; choose one of "
                          f"{', '.join(POLICIES)}") from None
