"""Training and evaluation of StereoVoxelNet on simnav datasets (`simnav train`, `simnav eval`).

Modules: `config` (TrainingConfig and its presets), `loss` (weighted soft-IoU over the octree levels),
`sim_dataset` and `drivingstereo` (the torch Datasets over a simnav dataset folder and the public DrivingStereo
layout), `data` (dataset/model fit checks, seeded epoch sampler), `state` (resumable training checkpoints,
weights-only export), `trainer` (the training loop), `plots` (curves.png), `evaluate` (the Table-III-like
comparison with SGBM).
Importing this package imports torch.
"""

from simnav.training.config import PAPER_LEVEL_WEIGHTS, TrainingConfig, load_training_config
from simnav.training.loss import LossOutput, octree_iou_loss, plane_loss, plane_targets, soft_iou
from simnav.training.state import export_weights, load_training_state
from simnav.training.trainer import TrainResult, ValResult, train, train_step, validate

__all__ = [
    "PAPER_LEVEL_WEIGHTS",
    "LossOutput",
    "TrainResult",
    "TrainingConfig",
    "ValResult",
    "export_weights",
    "load_training_config",
    "load_training_state",
    "octree_iou_loss",
    "plane_loss",
    "plane_targets",
    "soft_iou",
    "train",
    "train_step",
    "validate",
]
