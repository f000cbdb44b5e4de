"""The one interface every perception backend implements."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Protocol

from simnav.types import ComputeRecord, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec


class Perceiver(Protocol):
    """Turns a stereo frame into camera-frame occupancy.

    `infer(frame, max_level)` decodes octree levels 1..max_level (1 = coarsest) and nothing finer, and reports
    what it cost. The pyramid covers the ROI `grid` (see simnav.voxels for axes and bounds).
    """

    name: str
    grid: VoxelGridSpec

    def infer(self, frame: StereoFrame, max_level: int = NUM_LEVELS) -> tuple[OccupancyPyramid, ComputeRecord]:
        """Occupancy of levels 1..max_level and the compute record of this call."""
        ...


def check_level(max_level: int) -> int:
    """Validate an octree level (1..4) and return it."""
    if not 1 <= max_level <= NUM_LEVELS:
        raise ValueError(f"max_level must be in 1..{NUM_LEVELS}, got {max_level}")
    return max_level


def truncate(pyramid: OccupancyPyramid, max_level: int) -> OccupancyPyramid:
    """Keep levels 1..max_level of a full pyramid."""
    return OccupancyPyramid(pyramid.spec, pyramid.probabilities[:max_level])


def active_voxels(pyramid: OccupancyPyramid, threshold: float = 0.5) -> tuple[int, ...]:
    """Occupied voxel count per level, coarse to fine."""
    return tuple(int((p >= threshold).sum()) for p in pyramid.probabilities)


class StageTimer:
    """Collects wall time per named stage in milliseconds."""

    def __init__(self) -> None:
        self.stage_ms: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the enclosed block and add it to stage `name`."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.stage_ms[name] = self.stage_ms.get(name, 0.0) + (time.perf_counter() - start) * 1e3
