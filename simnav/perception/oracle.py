"""The `oracle` backend: ground-truth depth straight into voxels, the upper bound of any stereo perception."""

from __future__ import annotations

from simnav.perception.base import StageTimer, active_voxels, check_level, truncate
from simnav.types import ComputeRecord, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec, depth_to_occupancy


class OraclePerceiver:
    """Voxelises the renderer's metric depth of the left eye: what a perfect stereo matcher would give.

    Costs no multiply-accumulates of a network; its wall time is the back-projection and voxelisation.
    """

    name = "oracle"

    def __init__(self, grid: VoxelGridSpec) -> None:
        self.grid = grid

    def infer(self, frame: StereoFrame, max_level: int = NUM_LEVELS) -> tuple[OccupancyPyramid, ComputeRecord]:
        """Occupancy of levels 1..max_level from the true depth."""
        check_level(max_level)
        timer = StageTimer()
        with timer.stage("voxelize"):
            pyramid = truncate(depth_to_occupancy(frame.depth_m, frame.camera.K, self.grid,
                                                  max_depth_m=frame.camera.far_m * 0.999), max_level)
        return pyramid, ComputeRecord(timer.stage_ms, 0, active_voxels(pyramid), max_level,
                                      pixels=int(frame.depth_m.size))
