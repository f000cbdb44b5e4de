"""Train and eval modes of the network's modules while training: which BatchNorm layers update their statistics."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

from simnav.perception.stereovoxelnet import StereoVoxelNet

#: The front end: what `freeze_front_end` keeps fixed and caches the output of (simnav.training.volume_cache).
FRONT_END_MODULES = ("features", "reduction", "cost_volume")


def set_training_mode(model: StereoVoxelNet, freeze_front_end_norm: bool) -> None:
    """Train mode, except the front end's BatchNorm layers when `freeze_front_end_norm` (those stay in eval mode).

    In eval mode a BatchNorm normalises with its running statistics and does not update them, so a front end
    trained on large, varied batches keeps its statistics when a run fine-tunes it four samples at a time.
    """
    model.train()
    if freeze_front_end_norm:
        for name in FRONT_END_MODULES:
            for module in getattr(model, name).modules():
                if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                    module.eval()


@contextmanager
def evaluating(model: torch.nn.Module) -> Iterator[None]:
    """Eval mode inside the block; afterwards every module is back in the mode it had.

    Each module's own flag is restored, not only the top module's: `model.train(was_training)` would also put a
    BatchNorm that was deliberately kept in eval mode (`set_training_mode`) back into train mode.
    """
    modes = [(module, module.training) for module in model.modules()]
    model.eval()
    try:
        yield
    finally:
        for module, training in modes:
            module.training = training
