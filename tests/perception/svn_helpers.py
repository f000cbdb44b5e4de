"""Small StereoVoxelNet configs and inputs shared by the network tests."""

from __future__ import annotations

import dataclasses

import torch

from simnav.perception.stereovoxelnet import StereoVoxelNetConfig, load_model_config
from simnav.types import CameraModel

TINY_H, TINY_W = 128, 160


def tiny_config(**changes: object) -> StereoVoxelNetConfig:
    """The sim preset at a 128x160 input (focal length scaled with the width)."""
    sim = load_model_config("sim")
    fx = sim.fx_px * TINY_W / sim.input_width_px
    base = dataclasses.replace(sim, input_height_px=TINY_H, input_width_px=TINY_W, fx_px=fx)
    return dataclasses.replace(base, **changes)


def images(batch: int = 1, seed: int = 0, h: int = TINY_H, w: int = TINY_W) -> tuple[torch.Tensor, torch.Tensor]:
    """A deterministic random stereo pair (B, 3, h, w)."""
    gen = torch.Generator().manual_seed(seed)
    return torch.randn(batch, 3, h, w, generator=gen), torch.randn(batch, 3, h, w, generator=gen)


def randomise_batchnorm(module: torch.nn.Module, seed: int = 0) -> None:
    """Non-trivial BN affine parameters and running statistics, so equality tests exercise them."""
    gen = torch.Generator().manual_seed(seed)
    for m in module.modules():
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
            n = m.num_features
            m.weight.data = 0.5 + torch.rand(n, generator=gen)
            m.bias.data = 0.4 * torch.rand(n, generator=gen) - 0.2
            m.running_mean.data = 0.2 * torch.rand(n, generator=gen)
            m.running_var.data = 0.5 + torch.rand(n, generator=gen)


def tiny_lifted(**changes: object) -> StereoVoxelNetConfig:
    """The lifted preset at a 128x160 input (focal length scaled with the width)."""
    cfg = load_model_config("lifted")
    fx = cfg.fx_px * TINY_W / cfg.input_width_px
    return dataclasses.replace(cfg, input_height_px=TINY_H, input_width_px=TINY_W, fx_px=fx, **changes)


def tiny_camera(cfg: StereoVoxelNetConfig) -> CameraModel:
    """The camera of `tiny_lifted()`: its input size and focal length, principal point at the centre."""
    return CameraModel(TINY_W, TINY_H, cfg.fx_px, cfg.fx_px, (TINY_W - 1) / 2, (TINY_H - 1) / 2, 0.12, 0.05, 20.0)


def grown_network(tmp_path, plain_cfg: StereoVoxelNetConfig, grown_cfg: StereoVoxelNetConfig
                  ) -> tuple[torch.nn.Module, torch.nn.Module]:
    """A network of `plain_cfg` and one of `grown_cfg` started from its saved weights (`simnav train --init`).

    Both are in eval mode; the grown one was built with another seed, so only the loaded weights make it match.
    """
    from simnav.perception.stereovoxelnet import build_model, save_checkpoint
    from simnav.training.state import load_initial_weights

    torch.manual_seed(0)
    plain = build_model(plain_cfg, seed=3).eval()
    path = save_checkpoint(tmp_path / "plain.pt", plain, plain_cfg, tiny_camera(plain_cfg))
    grown = build_model(grown_cfg, seed=5)
    grown.load_state_dict(load_initial_weights(path, grown_cfg))
    return plain, grown.eval()


def every_parent_open(batch: int = 1) -> list[torch.Tensor]:
    """Sparse-decoder masks of levels 1-3 that open every child: all four levels are computed everywhere."""
    return [torch.ones(batch, g, g, g, dtype=torch.bool) for g in (8, 16, 32)]


def backward_through_fine_levels(model: torch.nn.Module, left: torch.Tensor, right: torch.Tensor,
                                 masks: list[torch.Tensor], disparity: torch.Tensor) -> None:
    """One training-mode forward pass and a backward pass from the 32^3 and 64^3 probabilities."""
    model.train()
    out = model(left, right, masks=masks, disparity=disparity)
    (out.probabilities[2].sum() + out.probabilities[3].sum()).backward()
