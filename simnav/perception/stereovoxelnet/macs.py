"""Executed multiply-accumulate (MAC) counting, analytic per layer type.

Convention (ours): only convolutions and linear layers are counted, one MAC per multiply of an input by a
weight that the kernel actually executes; BatchNorm, activations, additions and the bias are not counted.
- Conv2d / Conv3d: output elements x (in_channels / groups) x kernel taps (the same as thop).
- ConvTranspose3d: input elements x (out_channels / groups) x kernel taps, i.e. counted on the input side, which
  is what its GEMM executes. thop counts it on the output side (output elements x in_channels x taps), 8x more
  for a stride-2 layer.
- Linear: batch x in_features x out_features (the same as thop).
- Sparse (gather-GEMM) layers: gathered rows x gathered kernel taps x in_channels x out_channels, i.e. for active
  sites only (taps that found an inactive neighbour gather a zero row and are still counted: the GEMM does them).
thop's total additionally counts BatchNorm (2 or 4 per element) and ReLU (0 or 1), so it is larger than ours.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from torch import nn


def conv_macs(output_elements: int, in_per_group: int, taps: int) -> int:
    """MACs of a (dense) convolution: output elements (incl. batch and out channels) x in_ch/groups x taps."""
    return int(output_elements) * int(in_per_group) * int(taps)


def conv_transpose_macs(input_elements: int, out_per_group: int, taps: int) -> int:
    """MACs of a transposed convolution, input side: input elements x out_ch/groups x taps."""
    return int(input_elements) * int(out_per_group) * int(taps)


def linear_macs(rows: int, in_features: int, out_features: int) -> int:
    """MACs of a linear layer / GEMM: rows x in x out."""
    return int(rows) * int(in_features) * int(out_features)


#: MACs of one bilinear sample of one channel (four taps).
BILINEAR_MACS = 4


def module_macs(module: nn.Module, inp: torch.Tensor, out: torch.Tensor) -> int:
    """Executed MACs of one call of a counted module (conv, linear, bilinear upsampling); 0 for anything else."""
    if isinstance(module, nn.Upsample):
        return out.numel() * BILINEAR_MACS if module.mode == "bilinear" else 0
    if isinstance(module, (nn.ConvTranspose2d, nn.ConvTranspose3d)):
        return conv_transpose_macs(inp.numel(), module.out_channels // module.groups, math.prod(module.kernel_size))
    if isinstance(module, (nn.Conv2d, nn.Conv3d)):
        return conv_macs(out.numel(), module.in_channels // module.groups, math.prod(module.kernel_size))
    if isinstance(module, nn.Linear):
        return linear_macs(out.numel() // module.out_features, module.in_features, module.out_features)
    return 0


class MacSink:
    """Accumulates executed MACs per named stage (e.g. "features", "decoder_l3")."""

    def __init__(self) -> None:
        self.stage = "other"
        self.macs: dict[str, int] = defaultdict(int)

    def add(self, macs: int) -> None:
        """Add `macs` to the current stage."""
        self.macs[self.stage] += int(macs)

    @contextmanager
    def in_stage(self, name: str) -> Iterator[None]:
        """Attribute everything counted inside the block to stage `name` (creating it with 0)."""
        previous, self.stage = self.stage, name
        self.macs[name] += 0
        try:
            yield
        finally:
            self.stage = previous

    @property
    def total(self) -> int:
        """All MACs counted so far."""
        return int(sum(self.macs.values()))


_COUNTED = (nn.Conv2d, nn.Conv3d, nn.ConvTranspose2d, nn.ConvTranspose3d, nn.Linear, nn.Upsample)


class MacHooks:
    """Forward hooks on every dense conv/linear/upsampling module of a model that add their MACs to the active sink.

    The hooks cost a few microseconds per call and do nothing while no sink is attached.
    """

    def __init__(self, model: nn.Module) -> None:
        self.sink: MacSink | None = None
        self._handles = [m.register_forward_hook(self._hook) for m in model.modules() if isinstance(m, _COUNTED)]

    def _hook(self, module: nn.Module, inputs: tuple[torch.Tensor, ...], output: torch.Tensor) -> None:
        if self.sink is not None:
            self.sink.add(module_macs(module, inputs[0], output))

    @contextmanager
    def attached(self, sink: MacSink) -> Iterator[MacSink]:
        """Count into `sink` inside the block."""
        previous, self.sink = self.sink, sink
        try:
            yield sink
        finally:
            self.sink = previous

    def remove(self) -> None:
        """Remove the hooks."""
        for handle in self._handles:
            handle.remove()
        self._handles = []


def count_parameters(module: nn.Module) -> int:
    """Number of learnable parameters."""
    return int(sum(p.numel() for p in module.parameters()))


def thop_macs(model: nn.Module, inputs: tuple[torch.Tensor, ...]) -> float:
    """The thop MAC figure for one forward of `model(*inputs)`.

    Its convention includes BN/ReLU and counts ConvTranspose on the output side. Requires thop (dev/test extra).
    """
    import thop  # noqa: PLC0415 - optional dependency, only for cross-checks and model-info

    with torch.no_grad():
        macs, _ = thop.profile(model, inputs=inputs, verbose=False)
    return float(macs)
