"""StereoVoxelNet (Li et al., IROS 2023): stereo pair -> octree occupancy voxels with early exit.

Modules: `model_config` (StereoVoxelNetConfig, presets), `disparities` (D_vox), `blocks` (MobileStereoNet
feature extractor), `cost_volume` (interlace voxel cost volume), `encoder`, `decoder` (octree decoder: straight,
dense, sparse), `sparse_conv` (gather-GEMM sparse 3D convolutions), `network` (StereoVoxelNet, NetworkOutput),
`macs` (executed-MAC counting), `checkpoint`, `model_info`.
"""

from simnav.perception.stereovoxelnet.checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint
from simnav.perception.stereovoxelnet.disparities import plane_disparities, voxel_disparities
from simnav.perception.stereovoxelnet.model_config import StereoVoxelNetConfig, input_scale, load_model_config
from simnav.perception.stereovoxelnet.model_info import format_model_info, model_info
from simnav.perception.stereovoxelnet.network import (
    NetworkOutput,
    StereoVoxelNet,
    build_model,
    normalize_images,
    prepare_images,
    prepare_pair,
)

__all__ = [
    "Checkpoint",
    "CheckpointError",
    "NetworkOutput",
    "StereoVoxelNet",
    "StereoVoxelNetConfig",
    "build_model",
    "format_model_info",
    "input_scale",
    "load_checkpoint",
    "load_model_config",
    "model_info",
    "normalize_images",
    "plane_disparities",
    "prepare_images",
    "prepare_pair",
    "save_checkpoint",
    "voxel_disparities",
]
