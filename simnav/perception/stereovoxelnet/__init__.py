"""StereoVoxelNet (Li et al., IROS 2023): stereo pair -> octree occupancy voxels with early exit.

Public interface: `StereoVoxelNetConfig`, `load_model_config`, `voxel_disparities`, `plane_disparities`,
`StereoVoxelNet`, `NetworkOutput`, `build_model`, `normalize_images`, `save_checkpoint`, `load_checkpoint`,
`CheckpointError`, `model_info`, `format_model_info`.
"""

from simnav.perception.stereovoxelnet.disparities import plane_disparities, voxel_disparities
from simnav.perception.stereovoxelnet.model_config import StereoVoxelNetConfig, load_model_config
from simnav.perception.stereovoxelnet.network import NetworkOutput, StereoVoxelNet, build_model, normalize_images

__all__ = [
    "NetworkOutput",
    "StereoVoxelNet",
    "StereoVoxelNetConfig",
    "build_model",
    "load_model_config",
    "normalize_images",
    "plane_disparities",
    "voxel_disparities",
]
