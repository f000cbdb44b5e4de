"""Start a lifted network with a narrower quarter-resolution map from a wider one's weights (`simnav train --init`).

The quarter map's width (`quarter_channels`, Q) sets what the dense 32^3 lifting samples and correlates at every
voxel in view. A network with fewer channels starts from a trained wider one by keeping a subset of them:
- the residual stream (the strided `down` conv's outputs, the body's convs and BatchNorms, the inputs of
  `quarter_out` and of the context branch) keeps its first Q channels: the skips add channel by channel, so one
  subset runs through the whole body;
- the quarter map itself (`quarter_out`'s outputs) keeps the first Q / G channels of each of the G correlation
  groups, so each group's correlation is a partial sum of the one the wider network's lifting was trained on and
  the layers after it (which keep their shapes: G x K correlations) start close to what they knew.
Everything else loads unchanged. The narrower network is not the same function; the run fine-tunes it.
"""

from __future__ import annotations

import torch

#: The weights whose channel dimensions are the quarter map's width.
QUARTER_PREFIXES = ("features.down.", "features.body.", "features.quarter_out.", "features.half_context.0.")


def quarter_channel_subsets(wide: int, narrow: int, groups: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(stream, output) channel indices kept: the first `narrow`, and the first narrow/G of each of G groups."""
    if narrow > wide:
        raise ValueError(f"weights with {wide} quarter channels cannot start a network with {narrow}; only fewer")
    if wide % groups or narrow % groups:
        raise ValueError(f"quarter channels {wide} and {narrow} must both be multiples of lift_groups {groups}")
    per_wide, per_narrow = wide // groups, narrow // groups
    output = torch.cat([torch.arange(g * per_wide, g * per_wide + per_narrow) for g in range(groups)])
    return torch.arange(narrow), output


def narrow_quarter_weights(weights: dict[str, torch.Tensor], wide: int, narrow: int, groups: int
                           ) -> dict[str, torch.Tensor]:
    """A wider network's state dict with its quarter-map layers cut to `narrow` channels (module docstring).

    Args:
        weights: state dict of a lifted network with `wide` quarter channels.
        wide: its `quarter_channels`.
        narrow: the new network's `quarter_channels` (at most `wide`).
        groups: `lift_groups` of both.

    Returns:
        A new state dict; tensors outside the quarter-map layers are the same objects.
    """
    if wide == narrow:
        return dict(weights)
    stream, output = quarter_channel_subsets(wide, narrow, groups)
    out = dict(weights)
    for key, tensor in weights.items():
        if not key.startswith(QUARTER_PREFIXES) or tensor.ndim == 0:
            continue
        cut = tensor
        if key.startswith("features.quarter_out."):
            cut = cut.index_select(0, output)  # weight (Q, Q, 1, 1) and bias (Q,): the map's own channels
            if cut.ndim == 4:
                cut = cut.index_select(1, stream)
        elif key.startswith("features.half_context.0."):
            if cut.ndim == 4:  # weight (16, Q, 1, 1); its bias (16,) stays
                cut = cut.index_select(1, stream)
        elif key.startswith("features.down."):
            cut = cut.index_select(0, stream)  # conv (Q, 16, 3, 3) and its BN (Q,)
        else:
            # The body's dense (Q, Q, 3, 3), depthwise (Q, 1, 3, 3) and pointwise (Q, Q, 1, 1) convs and their BNs.
            cut = cut.index_select(0, stream)
            if cut.ndim == 4 and cut.shape[1] == wide:
                cut = cut.index_select(1, stream)
        out[key] = cut.clone()
    return out
