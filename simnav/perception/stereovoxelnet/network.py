"""StereoVoxelNet: stereo pair -> octree occupancy probabilities, with per-stage timing and executed MACs.

    left, right (B, 3, H, W) -> FeatureExtractor (shared) -> ChannelReduction -> (B, 32, H/4, W/4) each
    -> InterlaceCostVolume over the planes [0] + D_vox -> (B, P, H/4, W/4)
    -> Encoder -> (B, 128) -> OctreeDecoder -> levels 1..max_level, (B, g, g, g) each, indexed [b, ix, iy, iz]

Inputs are RGB images normalised with the ImageNet mean and std (as upstream's loaders do); `normalize_images`
turns uint8 (H, W, 3) arrays or (B, 3, H, W) [0, 1] tensors into that.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence

import cv2
import numpy as np
import torch
from torch import nn

from simnav.perception.stereovoxelnet.blocks import ChannelReduction, FeatureExtractor, fuse_conv_bn, init_weights
from simnav.perception.stereovoxelnet.cost_volume import InterlaceCostVolume
from simnav.perception.stereovoxelnet.decoder import OctreeDecoder
from simnav.perception.stereovoxelnet.disparities import plane_disparities
from simnav.perception.stereovoxelnet.encoder import Encoder
from simnav.perception.stereovoxelnet.lifted import LiftedStereoNet
from simnav.perception.stereovoxelnet.macs import MacHooks, MacSink
from simnav.perception.stereovoxelnet.model_config import StereoVoxelNetConfig, check_image_pair
from simnav.perception.stereovoxelnet.output import NetworkOutput

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)

#: Stage names in execution order (decoder levels are "decoder_l1" ... "decoder_l4").
STAGES = ("features", "cost_volume", "encoder", "decoder_l1", "decoder_l2", "decoder_l3", "decoder_l4")


class StereoVoxelNet(nn.Module):
    """The network for one model config (see `StereoVoxelNetConfig`).

    Args:
        config: shapes, camera, ROI, cost volume planes, decoder mode.
    """

    def __init__(self, config: StereoVoxelNetConfig) -> None:
        super().__init__()
        self.config = config
        self.planes = plane_disparities(config)
        self.features = FeatureExtractor()
        self.reduction = ChannelReduction()
        self.cost_volume = InterlaceCostVolume(self.planes)
        self.encoder = Encoder(len(self.planes), config.feature_height, config.feature_width, config.latent,
                               config.encoder_norm)
        self.decoder = OctreeDecoder(config.decoder, config.latent, config.threshold)
        init_weights(self)
        if config.channels_last:
            # Only the 2D conv weights change layout; oneDNN's channels_last kernels are 3-5x faster here.
            for m in self.modules():
                if isinstance(m, nn.Conv2d):
                    m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last)
        self._mac_hooks = MacHooks(self)
        self.inference_optimized = False

    @property
    def decoder_mode(self) -> str:
        """straight, dense or sparse."""
        return self.decoder.mode

    def set_decoder_mode(self, mode: str) -> None:
        """Switch between dense and sparse decoding (same weights). Straight has no heads and cannot switch."""
        if (mode == "straight") != (self.decoder.mode == "straight"):
            raise ValueError(f"cannot switch a {self.decoder.mode} decoder to {mode}: the side heads differ")
        self.decoder.mode = mode

    def optimize_for_inference(self) -> StereoVoxelNet:
        """Switch to eval mode and fold the 2D BatchNorms into their convs (about 1.3x faster features).

        In place and one-way: the folded model cannot train and its state_dict no longer loads into a fresh
        network, so load checkpoints first, then call this. Outputs equal the unfolded model's up to rounding.
        """
        self.eval()
        if not self.inference_optimized:
            self._mac_hooks.remove()
            fuse_conv_bn(self.features)
            fuse_conv_bn(self.reduction)
            if self.config.channels_last:
                for m in self.modules():
                    if isinstance(m, nn.Conv2d):
                        m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last)
            self._mac_hooks = MacHooks(self)
            self.inference_optimized = True
        return self

    def forward(self, left: torch.Tensor, right: torch.Tensor, max_level: int = 4,
                masks: Sequence[torch.Tensor] | None = None, keep_cost_volume: bool = False) -> NetworkOutput:
        """Run the network.

        Args:
            left: (B, 3, H, W) normalised left image (H, W = the config's input size).
            right: (B, 3, H, W) normalised right image.
            max_level: decode levels 1..max_level only (early exit); straight mode needs 4.
            masks: sparse mode, training: ground-truth occupancy (B, g, g, g) bool of levels 1..max_level-1,
                used instead of the predictions to gate the next level (teacher forcing).
            keep_cost_volume: also return the cost volume (NetworkOutput.cost_volume).

        Returns:
            NetworkOutput with the probabilities of levels 1..max_level and the compute record.
        """
        if self.inference_optimized and self.training:
            raise RuntimeError("this network was folded by optimize_for_inference() and cannot train")
        check_image_pair(self.config, left, right)
        sink = MacSink()
        stage_ms: dict[str, float] = {}
        with self._mac_hooks.attached(sink):
            volume = self._cost_volume_of(left, right, sink, stage_ms)
            probs, active = self._decode(volume, max_level, masks, sink, stage_ms)
        return NetworkOutput(probs, dict(sink.macs), stage_ms, active, len(probs),
                             volume if keep_cost_volume else None)

    def front_end(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
        """The cost volume alone: features, channel reduction and the interlaced cost volume.

        Args:
            left: (B, 3, H, W) normalised left image (H, W = the config's input size).
            right: (B, 3, H, W) normalised right image.

        Returns:
            (B, P, H/4, W/4) matching scores per disparity plane (`plane_disparities` order).
        """
        check_image_pair(self.config, left, right)
        return self._cost_volume_of(left, right, MacSink(), {})

    def forward_from_volume(self, volume: torch.Tensor, max_level: int = 4,
                            masks: Sequence[torch.Tensor] | None = None) -> NetworkOutput:
        """Encoder and decoder on a cost volume made by `front_end` (training with a frozen front end).

        Args:
            volume: (B, P, H/4, W/4) cost volume.
            max_level: decode levels 1..max_level only.
            masks: as in `forward`.

        Returns:
            NetworkOutput of the encoder and decoder stages (no "features" or "cost_volume" entries).
        """
        expected = (len(self.planes), self.config.feature_height, self.config.feature_width)
        if tuple(volume.shape[1:]) != expected:
            raise ValueError(f"expected a cost volume of shape (B, {expected[0]}, {expected[1]}, {expected[2]}), "
                             f"got {tuple(volume.shape)}")
        if self.inference_optimized and self.training:
            raise RuntimeError("this network was folded by optimize_for_inference() and cannot train")
        sink = MacSink()
        stage_ms: dict[str, float] = {}
        with self._mac_hooks.attached(sink):
            probs, active = self._decode(volume, max_level, masks, sink, stage_ms)
        return NetworkOutput(probs, dict(sink.macs), stage_ms, active, len(probs))

    def _cost_volume_of(self, left: torch.Tensor, right: torch.Tensor, sink: MacSink,
                        stage_ms: dict[str, float]) -> torch.Tensor:
        batch = left.shape[0]
        with sink.in_stage("features"):
            t0 = time.perf_counter()
            # Both images in one batch: one pass through the shared weights is faster than two.
            images = torch.cat((left, right), dim=0)
            if self.config.channels_last:
                images = images.contiguous(memory_format=torch.channels_last)
            feats = self.reduction(self.features(images))
            stage_ms["features"] = (time.perf_counter() - t0) * 1e3
        with sink.in_stage("cost_volume"):
            t0 = time.perf_counter()
            volume = self.cost_volume(feats[:batch], feats[batch:], sink)
            stage_ms["cost_volume"] = (time.perf_counter() - t0) * 1e3
        return volume

    def _decode(self, volume: torch.Tensor, max_level: int, masks: Sequence[torch.Tensor] | None, sink: MacSink,
                stage_ms: dict[str, float]) -> tuple[tuple[torch.Tensor, ...], tuple[int, ...]]:
        with sink.in_stage("encoder"):
            t0 = time.perf_counter()
            if self.config.channels_last:
                volume = volume.contiguous(memory_format=torch.channels_last)
            latent = self.encoder(volume)
            stage_ms["encoder"] = (time.perf_counter() - t0) * 1e3
        return self.decoder(latent, max_level, masks, sink, stage_ms)

    @torch.inference_mode()
    def infer(self, left: torch.Tensor, right: torch.Tensor, max_level: int = 4) -> NetworkOutput:
        """Inference: eval mode expected, no autograd, own predictions as masks."""
        return self.forward(left, right, max_level)


def fit_to_input(rgb: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-average a uint8 (H, W, 3) image down to size = (width, height) px; unchanged when already that size.

    Used in training and in deployment alike, so both see the same pixels of a render k times the input size
    (see `model_config.input_scale`).
    """
    if (rgb.shape[1], rgb.shape[0]) == tuple(size):
        return rgb
    return cv2.resize(rgb, tuple(size), interpolation=cv2.INTER_AREA)


def prepare_images(rgb: np.ndarray, config: StereoVoxelNetConfig) -> torch.Tensor:
    """A uint8 (H, W, 3) render -> the normalised (1, 3, h, w) network input of `config`'s size."""
    return normalize_images(fit_to_input(rgb, (config.input_width_px, config.input_height_px)))


def prepare_pair(left_rgb: np.ndarray, right_rgb: np.ndarray, config: StereoVoxelNetConfig
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """A uint8 (H, W, 3) stereo render -> the normalised (1, 3, h, w) left and right inputs of `config`'s size.

    The same values as `prepare_images` of each eye, made in one pass over both and channels-last in memory (the
    layout the lifted network's features run in: `normalize_images` of an array keeps it), so the perceiver's call
    copies the images once, not three times.
    """
    size = (config.input_width_px, config.input_height_px)
    pair = normalize_images(np.stack((fit_to_input(left_rgb, size), fit_to_input(right_rgb, size))))
    return pair[:1], pair[1:]


def normalize_images(images: np.ndarray | torch.Tensor) -> torch.Tensor:
    """uint8 (H, W, 3) / (B, H, W, 3) arrays, or float (B, 3, H, W) tensors in [0, 1] -> normalised (B, 3, H, W).

    An array's result keeps its pixel-major order in memory (channels-last strides: a view, not a copy, of the
    permuted array's layout); a tensor's keeps the tensor's.
    """
    if isinstance(images, np.ndarray):
        arr = np.ascontiguousarray(images[None] if images.ndim == 3 else images)
        if arr.dtype != np.uint8:
            raise ValueError(f"expected uint8 images, got {arr.dtype}")
        b, h, w, _ = arr.shape
        # One table lookup per pixel: the values of the float ops below (bit for bit: the table is made by them)
        # in one pass, about half the time of three in-place passes (the perceiver's preprocessing stage).
        out = cv2.LUT(arr.reshape(b * h, w, 3), _normalized_levels())
        return torch.from_numpy(out.reshape(b, h, w, 3)).permute(0, 3, 1, 2)
    x = images.float()
    mean, std = _imagenet_stats(x.dtype)
    return (x - mean) / std


@functools.lru_cache(maxsize=1)
def _normalized_levels() -> np.ndarray:
    """(256, 1, 3) float32: the normalised value of each uint8 level in each channel (a `cv2.LUT` table)."""
    levels = torch.arange(256, dtype=torch.float32)[None, None, :, None].expand(1, 3, 256, 1)
    mean, std = _imagenet_stats(torch.float32)
    table = (levels / 255.0 - mean) / std  # (1, 3, 256, 1)
    return np.ascontiguousarray(table[0, :, :, 0].T.numpy()).reshape(256, 1, 3)


def _imagenet_stats(dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """The normalisation's (1, 3, 1, 1) mean and std."""
    return (torch.tensor(IMAGENET_MEAN, dtype=dtype).view(1, 3, 1, 1),
            torch.tensor(IMAGENET_STD, dtype=dtype).view(1, 3, 1, 1))


#: Either architecture: both take (left, right, max_level, masks) and return a NetworkOutput.
Network = StereoVoxelNet | LiftedStereoNet


def network_class(config: StereoVoxelNetConfig) -> type[StereoVoxelNet] | type[LiftedStereoNet]:
    """The module class of `config.architecture` (paper or lifted)."""
    return LiftedStereoNet if config.architecture == "lifted" else StereoVoxelNet


def build_model(config: StereoVoxelNetConfig, seed: int | None = 0) -> Network:
    """A freshly initialised network of the config's architecture.

    `seed` makes the initial weights reproducible (None: torch's state).
    """
    if seed is None:
        return network_class(config)(config)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return network_class(config)(config)
