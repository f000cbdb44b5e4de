"""What one forward pass of either architecture returns: probabilities per level and the compute record."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from simnav.voxels import OccupancyPyramid, VoxelGridSpec


@dataclass
class NetworkOutput:
    """What one forward pass produced and what it cost.

    Attributes:
        probabilities: occupancy probability per decoded level, coarse to fine; level l is (B, g, g, g) with
            g = 8 * 2**(l-1), indexed [b, ix, iy, iz] (simnav.voxels). Sparse mode: 0 outside the active sites.
        macs: executed MACs per stage (see `STAGES`; convention in simnav.perception.stereovoxelnet.macs); a
            stage that did not run is absent, a sparse level with an empty mask has 0.
        stage_ms: wall time per stage (ms).
        active_voxels: computed voxels per decoded level, summed over the batch.
        level: the finest decoded level.
        cost_volume: (B, P, h, w) matching scores per disparity plane (`plane_disparities` order) at 1/4 of the
            input size, when the forward pass was asked to keep it (training's plane loss), else None.
    """

    probabilities: tuple[torch.Tensor, ...]
    macs: dict[str, int] = field(default_factory=dict)
    stage_ms: dict[str, float] = field(default_factory=dict)
    active_voxels: tuple[int, ...] = ()
    level: int = 0
    cost_volume: torch.Tensor | None = None

    @property
    def total_macs(self) -> int:
        """All executed MACs."""
        return int(sum(self.macs.values()))

    @property
    def total_ms(self) -> float:
        """Sum of the stage times (ms)."""
        return float(sum(self.stage_ms.values()))

    def pyramid(self, spec: VoxelGridSpec, index: int = 0) -> OccupancyPyramid:
        """Batch element `index` as an OccupancyPyramid of float32 numpy grids (levels 1..level)."""
        return OccupancyPyramid(spec, tuple(p[index].detach().float().cpu().numpy() for p in self.probabilities))
