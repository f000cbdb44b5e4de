"""The lifted StereoVoxelNet: the geometry is computed, only the matching and the occupancy decision are learned.

simnav's own design (the `lifted` presets), not the paper's. The paper's network maps a perspective cost volume to
the Cartesian voxel grid through a 2D encoder and a 128-number latent, so the projective geometry, which is known
exactly, has to be learned. Here each voxel centre is projected into both feature maps with the model's camera,
and only the matching score and the occupancy decision are learned. The octree stays: coarse to fine levels, a
sparse decoder that computes only below occupied voxels, and early exit through `max_level`.

    left, right (B, 3, H, W) -> MatchingFeatures (shared) -> half (B, 16, H/2, W/2), quarter (B, Q, H/4, W/4)
        (Q = `quarter_channels`, 32; the `lifted-sgbm-narrow` preset's 16 halve the dense lifting's sampling)
        (with `half_context`, half += up2(conv1x1(the quarter body)): context for the 64^3 level's matching)
    lifting (32^3, every voxel in view; coordinates fixed per camera and ROI, buffers):
        quarter maps -> matching_features (8-group correlation x K depth samples, 8 left channels, 3 geometry)
        -> Linear + BN + ReLU -> E3 (B, 16, 32, 32, 32), 0 outside the field of view
    level 1 (8^3, dense):   maxpool4(E3) -> 2 x Conv3d k3 (16) -> head -> p1
    level 2 (16^3, dense):  [maxpool2(E3), up2(x1)] -> 2 x Conv3d k3 (16) -> head -> p2, gated by the children of
                            occupied level-1 voxels
    level 3 (32^3, sparse): the children of occupied level-2 voxels: [E3, x2 of the parent] -> 2 submanifold
                            Conv3d k3 (16) -> head -> p3
                            (with `level3_half_lift`, E3 += Linear(embedded matching of the sites on the
                            half-resolution maps), the Linear starting at zero)
    level 4 (64^3, sparse): the children of occupied level-3 voxels, lifted from the half-resolution maps
                            (twice the disparity resolution): matching_features -> Linear + BN + ReLU,
                            [that, x3 of the parent] -> 2 submanifold Conv3d k3 (16) -> head -> p4
    (with `sgbm_evidence`, the network also takes SGBM's disparity map (B, H/(k r), W/k) of the pair area-averaged
    by k = `sgbm_downsample` (1 or 2), its rows by k r (r = `sgbm_row_downsample`; simnav.perception.stereovoxelnet.
    evidence_matcher): its points per 64^3 voxel, and per 32^3 voxel their sums, become two channels
    (simnav.perception.stereovoxelnet.evidence) that a branch starting at zero adds to E3 in view and to each 64^3
    site's embedding; with `sgbm_free_space` too, the shares of each voxel's face where that map saw a surface
    beyond the voxel and in front of it, two channels through branches of their own: simnav.perception.
    stereovoxelnet.free_space)

Why these choices (each measured or forced by these cores):
- Features: a 2-stage CNN of 46k parameters (0.78 GMAC for both images at 448x256; `simnav model-info`). The
  paper's MobileNet extractor costs about 60 ms for the pair at 448x256 on two cores, more than the whole SGBM pipeline.
- Correlation at every voxel's own depth span: K = 5 depth samples from the voxel's near face to its far face along
  the ray through its centre, so a surface inside the voxel peaks at one of them; no plane rounding.
- The coarse levels pool the 32^3 lifting (a coarse voxel is occupied iff one of its 32^3 children is), so an
  obstacle inside a 0.8 m voxel is seen wherever it lies, not only at the voxel centre.
- 3D convolutions run densely only at 8^3 and 16^3, each as one Conv2d over the grid's z slices (PyTorch's batch-1
  Conv3d is 4-5x slower; simnav.perception.stereovoxelnet.slice_conv); 32^3 and 64^3 run on active sites
  (gather-GEMM, simnav.perception.stereovoxelnet.sparse_conv).
- The 32^3 lifting samples the same points every frame: their bilinear taps are kept as a sparse matrix, one
  sparse-dense product per map (simnav.perception.stereovoxelnet.lifting.taps_matrix). The sparse levels' sites
  change, their voxels' points do not: every voxel's taps are kept and a call looks up its sites' rows
  (simnav.perception.stereovoxelnet.lifting.site_taps).

Grids are indexed [b, ix, iy, iz] in the left camera optical frame (simnav.voxels); frames and units of the
lifting are in simnav.perception.stereovoxelnet.lifting.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from simnav.perception.stereovoxelnet.blocks import conv_bn, fuse_conv_bn, init_weights
from simnav.perception.stereovoxelnet.decoder import children_mask, gate_mask, sparse_bn_relu
from simnav.perception.stereovoxelnet.evidence import (
    EVIDENCE_CHANNELS,
    evidence_features,
    face_pixels,
    point_voxels,
)
from simnav.perception.stereovoxelnet.free_space import (
    FREE_SPACE_CHANNELS,
    face_disparities,
    face_taps,
    free_space_features,
)
from simnav.perception.stereovoxelnet.lifting import (
    GEOMETRY_CHANNELS,
    bilinear_taps,
    geometry_channels,
    matching_features,
    normalized_coords,
    site_taps,
    taps_matrix,
    voxel_rays,
)
from simnav.perception.stereovoxelnet.macs import MacHooks, MacSink
from simnav.perception.stereovoxelnet.model_config import StereoVoxelNetConfig, check_image_pair
from simnav.perception.stereovoxelnet.output import NetworkOutput
from simnav.perception.stereovoxelnet.slice_conv import SliceConv3d
from simnav.perception.stereovoxelnet.sparse_conv import (
    SparseVoxels,
    children_neighbour_table,
    children_sites,
    submanifold_conv3,
)
from simnav.voxels import NUM_LEVELS

#: Channels of the half-resolution matching features (the quarter map's are `quarter_channels`, 32 by default).
HALF_CHANNELS = 16
#: Left-feature channels passed on as appearance.
LEFT_CHANNELS = 8
#: Channels of the 3D heads.
HIDDEN = 16
#: Initial bias of every occupancy head: sigmoid(-2) = 0.12, near the share of occupied voxels below an occupied
#: parent. A fresh network then opens few children of its own, so the first training steps stay cheap.
PRIOR_LOGIT = -2.0
#: Integer disparities (quarter-resolution px) of the matching volume that training supervises with the dataset's
#: disparity maps: 0 ... 23 covers every depth from 0.25 m at the default rig (fx 188 px, b 0.12 m).
MATCH_PLANES = 24
#: Stage names in execution order.
LIFTED_STAGES = ("features", "lifting", "decoder_l1", "decoder_l2", "decoder_l3", "decoder_l4")


def conv3x3_bn(in_ch: int, out_ch: int, dilation: int = 1, separable: bool = False) -> nn.Sequential:
    """A same-size 3x3 conv + BN: dense, or depthwise-separable (3x3 depthwise + BN, then 1x1 pointwise + BN).

    The separable form has no ReLU between its two convs (MobileNetV2's linear bottleneck): it stands in for one
    dense conv. At 32 channels it costs 9 C + C^2 MACs per pixel instead of 9 C^2 (7x fewer), but the depthwise
    conv is bound by memory, not arithmetic: the whole separable extractor takes 0.56-0.69x the dense one's time
    for 0.29x its MACs (docs/results/lifted-network.md, stages F and P).
    """
    if not separable:
        return conv_bn(in_ch, out_ch, 3, 1, dilation, dilation)
    return nn.Sequential(*conv_bn(in_ch, in_ch, 3, 1, dilation, dilation, groups=in_ch), *conv_bn(in_ch, out_ch, 1))


class ResidualBlock2d(nn.Module):
    """Two 3x3 conv + BN layers (`conv3x3_bn`) with a skip and ReLUs; (B, C, H, W) -> same."""

    def __init__(self, channels: int, dilation: int = 1, separable: bool = False) -> None:
        super().__init__()
        self.conv1 = conv3x3_bn(channels, channels, dilation, separable)
        self.conv2 = conv3x3_bn(channels, channels, dilation, separable)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, C, H, W)."""
        return F.relu(x + self.conv2(F.relu(self.conv1(x))))


class MatchingFeatures(nn.Module):
    """Shared 2D feature extractor: (B, 3, H, W) -> (B, 16, H/2, W/2) and (B, Q, H/4, W/4), Q = `quarter_channels`.

    The last layer of each output is a plain (biased) 1x1 conv: correlation needs signed features.

    Args:
        half_context: also add the quarter-resolution body's features to the half-resolution output (a 1x1 conv,
            then bilinear 2x upsampling). Without it a half-resolution feature sees only the stem's 7x7 input px,
            too little to match on textureless or repetitive surfaces. The upsampling puts half-resolution pixel i
            at quarter-resolution i / 2 - 1/4 instead of i / 2 (one input px); the offset is the same in both
            eyes, so it moves no disparity. The conv starts at zero: a network grown from weights without the
            branch starts as the same function (`simnav train --init`).
        separable: the same-size 3x3 convs are depthwise-separable (`conv3x3_bn`).
        quarter_channels: Q, the width of the quarter-resolution body and map.
    """

    def __init__(self, half_context: bool = False, separable: bool = False, quarter_channels: int = 32) -> None:
        super().__init__()
        quarter = quarter_channels
        self.stem = nn.Sequential(conv_bn(3, 16, 3, 2, 1), nn.ReLU(inplace=True),
                                  conv3x3_bn(16, 16, separable=separable), nn.ReLU(inplace=True))
        self.half_out = nn.Conv2d(16, HALF_CHANNELS, 1)
        self.down = nn.Sequential(conv_bn(16, quarter, 3, 2, 1), nn.ReLU(inplace=True))
        self.body = nn.Sequential(ResidualBlock2d(quarter, separable=separable),
                                  ResidualBlock2d(quarter, 2, separable=separable))
        self.quarter_out = nn.Conv2d(quarter, quarter, 1)
        self.half_context = (nn.Sequential(nn.Conv2d(quarter, HALF_CHANNELS, 1),
                                           nn.Upsample(scale_factor=2.0, mode="bilinear", align_corners=False))
                             if half_context else None)
        self.zero_half_context()

    def zero_half_context(self) -> None:
        """Set the context branch's conv to zero (after any re-initialisation of the whole model)."""
        if self.half_context is not None:
            nn.init.zeros_(self.half_context[0].weight)
            nn.init.zeros_(self.half_context[0].bias)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, 3, H, W) normalised images -> (half, quarter) feature maps."""
        x = self.stem(images)
        body = self.body(self.down(x))
        half = self.half_out(x)
        if self.half_context is not None:
            half = half + self.half_context(body)
        return half, self.quarter_out(body)


def matching_volume(left: torch.Tensor, right: torch.Tensor, planes: int) -> torch.Tensor:
    """Correlation of the quarter maps at the integer disparities 0 .. planes-1 (feature px).

    Training only: a softmax over it is fitted to the dataset's dense disparity maps (the trainer's plane loss),
    which teaches the features to match at every pixel, not only where the occupancy loss reaches them.

    Args:
        left: (B, C, h, w) left features.
        right: (B, C, h, w) right features.
        planes: number of disparities D.

    Returns:
        (B, D, h, w): plane d holds mean_c left(u) * right(u - d), 0 where u - d leaves the image.
    """
    b, _, h, w = left.shape
    volume = left.new_zeros(b, planes, h, w)
    for d in range(planes):
        if d == 0:
            volume[:, 0] = (left * right).mean(dim=1)
        else:
            volume[:, d, :, d:] = (left[..., d:] * right[..., :-d]).mean(dim=1)
    return volume


def conv3_bn_relu(in_ch: int, out_ch: int) -> nn.Sequential:
    """Dense 3x3x3 Conv3d (same size, computed slice by slice: `SliceConv3d`) + BN + ReLU."""
    return nn.Sequential(SliceConv3d(in_ch, out_ch), nn.BatchNorm3d(out_ch),
                         nn.ReLU(inplace=True))


class Embedding(nn.Module):
    """Per-voxel Linear + BN + ReLU: (N, C_in) -> (N, HIDDEN)."""

    def __init__(self, in_ch: int) -> None:
        super().__init__()
        self.linear = nn.Linear(in_ch, HIDDEN, bias=False)
        self.bn = nn.BatchNorm1d(HIDDEN)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, C_in) -> (N, HIDDEN)."""
        return sparse_bn_relu(self.linear(x), self.bn)


class ZeroStartBranch(nn.Module):
    """Per-voxel features added to an embedding, through a branch whose output starts at zero.

    (N, C_in) features -> Linear + BN + ReLU -> Linear (HIDDEN -> HIDDEN, starting at zero) -> (N, HIDDEN).
    The zero Linear comes after the ReLU, so the branch adds nothing at the start and still gets gradients (a zero
    layer before a ReLU would pass none): weights without it start a network with it as the same function.
    Used for the 32^3 sites' matching on the half-resolution maps (`level3_half_lift`) and for SGBM's evidence
    (`sgbm_evidence`).
    """

    def __init__(self, in_ch: int) -> None:
        super().__init__()
        self.embed = Embedding(in_ch)
        self.out = nn.Linear(HIDDEN, HIDDEN)
        self.zero_output()

    def zero_output(self) -> None:
        """Set the output layer to zero (after any re-initialisation of the whole model)."""
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, C_in) -> (N, HIDDEN)."""
        return self.out(self.embed(x))


class SparseLevel(nn.Module):
    """A pointwise reduction, two submanifold 3x3x3 convs (BN + ReLU each) on active sites, a linear head.

    The reduction to HIDDEN channels comes first because the gather of 27 neighbours per site is the cost of a
    sparse level (memory and time grow with the gathered width).
    """

    def __init__(self, in_ch: int) -> None:
        super().__init__()
        self.reduce = Embedding(in_ch)
        # Conv3d modules hold the weights; they are applied by gather-GEMM (their MACs go to the sink directly).
        self.conv1 = nn.Conv3d(HIDDEN, HIDDEN, 3, bias=False)
        self.bn1 = nn.BatchNorm1d(HIDDEN)
        self.conv2 = nn.Conv3d(HIDDEN, HIDDEN, 3, bias=False)
        self.bn2 = nn.BatchNorm1d(HIDDEN)
        self.head = nn.Linear(HIDDEN, 1)

    def forward(self, x: SparseVoxels, sink: MacSink, table: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """N sites with (N, in_ch) features and their (N, 27) `neighbour_table` -> ((N, HIDDEN), (N,) logits)."""
        x = SparseVoxels(x.sites, self.reduce(x.features), x.batch_size, x.grid_size)
        h = sparse_bn_relu(submanifold_conv3(x, self.conv1.weight, table, sink), self.bn1)
        h = sparse_bn_relu(submanifold_conv3(SparseVoxels(x.sites, h, x.batch_size, x.grid_size),
                                             self.conv2.weight, table, sink), self.bn2)
        return h, self.head(h)[:, 0]


class OctreeGate(nn.Module):
    """How the octree opens the next level; holds no weights (the trainer sets `union_with_predictions`)."""

    def __init__(self, mode: str, threshold: float) -> None:
        super().__init__()
        self.mode = mode
        self.threshold = threshold
        self.union_with_predictions = False

    def mask(self, p: torch.Tensor, level: int, masks: Sequence[torch.Tensor] | None) -> torch.Tensor:
        """(B, g, g, g) bool: the voxels of `level` whose children are computed (all of them when dense)."""
        if self.mode == "dense":
            return torch.ones_like(p, dtype=torch.bool)
        return gate_mask(p, level, masks, self.threshold, self.union_with_predictions)


class LiftedStereoNet(nn.Module):
    """The lifted network for one model config (`architecture: lifted`).

    Args:
        config: input size, camera (fx, fy, cx, cy, baseline at the input size), ROI, depth samples, groups,
            decoder mode (sparse: gated by the level above; dense: every voxel in view at every level).
    """

    def __init__(self, config: StereoVoxelNetConfig) -> None:
        super().__init__()
        if config.architecture != "lifted":
            raise ValueError(f"LiftedStereoNet needs architecture lifted, got {config.architecture}")
        self.config = config
        self.features = MatchingFeatures(config.half_context, config.separable_features, config.quarter_channels)
        lifted_in = config.lift_groups * config.lift_samples + LEFT_CHANNELS + GEOMETRY_CHANNELS
        self.embed3 = Embedding(lifted_in)
        self.embed4 = Embedding(lifted_in)
        self.fine_lift3 = ZeroStartBranch(lifted_in) if config.level3_half_lift else None
        self.sgbm_evidence3 = ZeroStartBranch(EVIDENCE_CHANNELS) if config.sgbm_evidence else None
        self.sgbm_evidence4 = ZeroStartBranch(EVIDENCE_CHANNELS) if config.sgbm_evidence else None
        self.sgbm_free3 = ZeroStartBranch(FREE_SPACE_CHANNELS) if config.sgbm_free_space else None
        self.sgbm_free4 = ZeroStartBranch(FREE_SPACE_CHANNELS) if config.sgbm_free_space else None
        self.level1 = nn.Sequential(conv3_bn_relu(HIDDEN, HIDDEN), conv3_bn_relu(HIDDEN, HIDDEN))
        self.head1 = nn.Conv3d(HIDDEN, 1, 1)
        self.level2 = nn.Sequential(conv3_bn_relu(2 * HIDDEN, HIDDEN), conv3_bn_relu(HIDDEN, HIDDEN))
        self.head2 = nn.Conv3d(HIDDEN, 1, 1)
        self.level3 = SparseLevel(2 * HIDDEN)
        self.level4 = SparseLevel(2 * HIDDEN)
        self.decoder = OctreeGate(config.decoder, config.threshold)
        self.planes = tuple(range(MATCH_PLANES))
        init_weights(self)
        self.features.zero_half_context()
        for branch in (self.fine_lift3, self.sgbm_evidence3, self.sgbm_evidence4, self.sgbm_free3, self.sgbm_free4):
            if branch is not None:
                branch.zero_output()
        for head in (self.head1, self.head2, self.level3.head, self.level4.head):
            nn.init.constant_(head.bias, PRIOR_LOGIT)
        self._register_projections()
        if config.channels_last:
            self._weights_channels_last()
        self._mac_hooks = MacHooks(self)
        self.inference_optimized = False
        self.feature_dtype = torch.float32

    def occupancy_heads(self) -> tuple[nn.Module, ...]:
        """The last layer of each level, coarse to fine: its output is the level's occupancy logit."""
        return (self.head1, self.head2, self.level3.head, self.level4.head)

    def move_decision_threshold(self, threshold: float) -> float:
        """Fold a decision threshold into the heads, so that probability 0.5 now means what `threshold` meant.

        sigmoid(z - logit(t)) >= 0.5 exactly where sigmoid(z) >= t, so every level's occupied voxels, the sparse
        decoder's gating and every consumer that thresholds at 0.5 (costmap, early exit, metrics) then see the
        occupancy the network gives at threshold t. A network trained with a soft IoU loss from a low prior
        stays under-confident; the threshold that serves it best is chosen on validation frames
        (benchmarks/threshold.py) and folded in at export.

        Args:
            threshold: the probability, in (0, 1), that should count as occupied.

        Returns:
            The logit shift added to every head's bias, -logit(threshold).
        """
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"a decision threshold must be in (0, 1), got {threshold}")
        shift = -math.log(threshold / (1.0 - threshold))
        with torch.no_grad():
            for head in self.occupancy_heads():
                head.bias.add_(shift)
        return shift

    def _register_projections(self) -> None:
        """Sampling coordinates of every 32^3 and 64^3 voxel: fixed for a camera and ROI, so computed once."""
        cfg = self.config
        grid = cfg.grid()
        rig = cfg.rig()
        extent = grid.n_voxels * grid.voxel_size_m
        # (level, feature stride, buffer suffix): the dense 32^3 lifting on the quarter maps, the 64^3 sites on the
        # half maps, and with level3_half_lift the 32^3 sites on the half maps too.
        projections = [(3, 4, "3"), (4, 2, "4")] + ([(3, 2, "3h")] if cfg.level3_half_lift else [])
        for level, stride, suffix in projections:
            centres = torch.from_numpy(grid.centres(level)).reshape(-1, 3).float()
            rays = voxel_rays(centres, grid.level_voxel_size_m(level), rig, cfg.lift_samples,
                              cfg.lift_min_span_px * stride)
            hw = (cfg.input_height_px // stride, cfg.input_width_px // stride)
            left = normalized_coords(rays.u_px, rays.v_px, stride, hw)
            right = normalized_coords(rays.u_px[:, None] - rays.disparity_px, rays.v_px[:, None].expand_as(
                rays.disparity_px), stride, hw)
            geometry = geometry_channels(centres, rays.in_view, grid.y_min_m, grid.z_min_m, extent)
            if suffix == "3":
                # The dense level keeps only the voxels in view: outside it there is nothing to match. Its points
                # never change, so their bilinear taps are kept (the sparse levels' sites change every call).
                index = rays.in_view.nonzero()[:, 0]
                left, right, geometry = left[index], right[index], geometry[index]
                self.register_buffer("index3", index, persistent=False)
                g = grid.level_size(level)
                self.register_buffer("in_view3", rays.in_view.reshape(g, g, g), persistent=False)
                for side, coords in (("left", left), ("right", right.reshape(-1, 2))):
                    taps_index, taps_weight = bilinear_taps(coords, hw)
                    self.register_buffer(f"{side}_taps_index3", taps_index, persistent=False)
                    self.register_buffer(f"{side}_taps_weight3", taps_weight, persistent=False)
            else:
                for name, table in zip(("row", "index", "weight"), site_taps(left, right, hw), strict=True):
                    self.register_buffer(f"taps_{name}{suffix}", table, persistent=False)
            self.register_buffer(f"geometry{suffix}", geometry, persistent=False)
        if cfg.sgbm_evidence:
            # Pixels of a voxel face at its centre's depth: the evidence's coverage divides by them. 32^3: the voxels
            # in view (the order of index3); 64^3: every voxel (sites are looked up by flat index).
            z3 = torch.from_numpy(grid.centres(3)[..., 2]).reshape(-1).float()[self.index3]
            z4 = torch.from_numpy(grid.centres(4)[..., 2]).reshape(-1).float()
            # In px of the image SGBM matched (sgbm_rig: the input area-averaged), as its points are.
            fx, fy = cfg.sgbm_rig().fx_px, cfg.sgbm_rig().fy_px
            self.register_buffer("face_px3", face_pixels(z3, grid.level_voxel_size_m(3), fx, fy), persistent=False)
            self.register_buffer("face_px4", face_pixels(z4, grid.level_voxel_size_m(4), fx, fy), persistent=False)
        if cfg.sgbm_free_space:
            # The sample pixels of every voxel's face in SGBM's image, and its faces' disparities: 32^3 in the order
            # of index3, 64^3 every voxel (sites are looked up by flat index).
            for level, suffix, pick in ((3, "3", self.index3), (4, "4", None)):
                centres = torch.from_numpy(grid.centres(level)).reshape(-1, 3).float()
                centres = centres if pick is None else centres[pick]
                size = grid.level_voxel_size_m(level)
                near, far = face_disparities(centres[:, 2], size, cfg.sgbm_rig())
                self.register_buffer(f"free_taps{suffix}", face_taps(centres, size, cfg.sgbm_rig()), persistent=False)
                self.register_buffer(f"free_near{suffix}", near, persistent=False)
                self.register_buffer(f"free_far{suffix}", far, persistent=False)

    def _weights_channels_last(self) -> None:
        for m in self.features.modules():
            if isinstance(m, nn.Conv2d):
                m.weight.data = m.weight.data.contiguous(memory_format=torch.channels_last)

    @property
    def decoder_mode(self) -> str:
        """Sparse or dense."""
        return self.decoder.mode

    def set_decoder_mode(self, mode: str) -> None:
        """Switch between sparse (gated) and dense (every voxel in view) decoding; same weights."""
        if mode not in ("sparse", "dense"):
            raise ValueError(f"the lifted network decodes sparse or dense, not {mode}")
        self.decoder.mode = mode

    def optimize_for_inference(self) -> LiftedStereoNet:
        """Eval mode with the BatchNorms of the 2D features and the dense 3D levels folded into their convs.

        In place and one-way; load the weights first.
        """
        self.eval()
        if not self.inference_optimized:
            self._mac_hooks.remove()
            for part in (self.features, self.level1, self.level2):
                fuse_conv_bn(part)
            if self.config.channels_last:
                self._weights_channels_last()
            self._mac_hooks = MacHooks(self)
            self.inference_optimized = True
        return self

    def set_feature_precision(self, precision: str) -> None:
        """Run the 2D feature convs in `precision` ("float32" or "bfloat16"); everything after them stays float32.

        bfloat16 keeps float32's range with an 8-bit mantissa; on this project's AVX512-BF16 host the features
        took 15-20% less time (docs/results/lifted-network.md, "bfloat16 feature convs"). The maps are cast back
        to float32 before the lifting samples them, so the matching, the decoder and the occupancy are computed as
        before, on features that differ by under 2% (relative norm).
        """
        dtypes = {"float32": torch.float32, "bfloat16": torch.bfloat16}
        if precision not in dtypes:
            raise ValueError(f"feature precision must be one of {', '.join(dtypes)}, got {precision!r}")
        self.feature_dtype = dtypes[precision]

    def forward(self, left: torch.Tensor, right: torch.Tensor, max_level: int = NUM_LEVELS,
                masks: Sequence[torch.Tensor] | None = None, keep_cost_volume: bool = False,
                disparity: torch.Tensor | None = None) -> NetworkOutput:
        """Run the network.

        Args:
            left: (B, 3, H, W) normalised left image (H, W = the config's input size).
            right: (B, 3, H, W) normalised right image.
            max_level: decode levels 1..max_level only (early exit).
            masks: sparse mode, training: ground-truth occupancy (B, g, g, g) bool of levels 1..max_level-1 that
                gate the next level (with `decoder.union_with_predictions`, or-ed with the predictions).
            keep_cost_volume: also return the matching volume (`matching_volume`, training's disparity loss).
            disparity: with `sgbm_evidence` (and only then), SGBM's (B, H/(k r), W/k) left disparity of the input
                pair area-averaged by k = `sgbm_downsample` (rows by k r, r = `sgbm_row_downsample`; px of that
                image, <= 0 where it found no match; simnav.perception.stereovoxelnet.evidence_matcher computes it).

        Returns:
            NetworkOutput with the probabilities of levels 1..max_level and the compute record.
        """
        if not 1 <= max_level <= NUM_LEVELS:
            raise ValueError(f"max_level must be in 1..{NUM_LEVELS}, got {max_level}")
        if self.inference_optimized and self.training:
            raise RuntimeError("this network was folded by optimize_for_inference() and cannot train")
        check_image_pair(self.config, left, right)
        if self.config.sgbm_evidence != (disparity is not None):
            raise ValueError("this network was built with sgbm_evidence; pass SGBM's disparity map"
                             if self.config.sgbm_evidence else
                             "a disparity map was given to a network without sgbm_evidence")
        sink = MacSink()
        stage_ms: dict[str, float] = {}
        with self._mac_hooks.attached(sink):
            with sink.in_stage("features"):
                t0 = time.perf_counter()
                images = torch.cat((left, right), dim=0)
                if self.config.channels_last:
                    images = images.contiguous(memory_format=torch.channels_last)
                low_precision = self.feature_dtype != torch.float32
                with torch.autocast(images.device.type, dtype=self.feature_dtype, enabled=low_precision):
                    half, quarter = self.features(images)
                if low_precision:
                    half, quarter = half.float(), quarter.float()
                stage_ms["features"] = (time.perf_counter() - t0) * 1e3
            b = left.shape[0]
            with sink.in_stage("lifting"):
                t0 = time.perf_counter()
                counts3 = counts4 = None
                if disparity is not None:
                    if disparity.shape[0] != b:
                        raise ValueError(f"expected {b} disparity maps, got {disparity.shape[0]}")
                    points = point_voxels(disparity, self.config.sgbm_rig(), self.config.grid(), sink)
                    counts4, counts3 = points.counts(0), points.counts(1)
                volume = self._lift_level3(quarter[:b], quarter[b:], sink, counts3, disparity)
                stage_ms["lifting"] = (time.perf_counter() - t0) * 1e3
            probs, active = self._decode(volume, half[:b], half[b:], max_level, masks, sink, stage_ms, counts4,
                                         disparity)
        matching = matching_volume(quarter[:b], quarter[b:], len(self.planes)) if keep_cost_volume else None
        return NetworkOutput(probs, dict(sink.macs), stage_ms, active, len(probs), matching)

    def _lift_level3(self, left: torch.Tensor, right: torch.Tensor, sink: MacSink,
                     counts3: torch.Tensor | None = None, disparity: torch.Tensor | None = None) -> torch.Tensor:
        """(B, 32, h, w) quarter maps -> E3 (B, HIDDEN, g3, g3, g3), the embedded matching of every voxel in view.

        E3 is 0 outside the field of view, and channels-last in memory (strides of a (B, g3, g3, g3, HIDDEN) array).

        `counts3` (B, g3^3): SGBM points per 32^3 voxel, with `sgbm_evidence`; `disparity`: SGBM's map (`forward`),
        read with `sgbm_free_space`.
        """
        b = left.shape[0]
        n = self.index3.shape[0]
        hw = left.shape[-2:]
        feats = matching_features(left, right, taps_matrix(self.left_taps_index3, self.left_taps_weight3, hw),
                                  taps_matrix(self.right_taps_index3, self.right_taps_weight3, hw), self.geometry3,
                                  self.config.lift_groups, LEFT_CHANNELS, sink)
        emb = self.embed3(feats.reshape(b * n, -1))
        if counts3 is not None:
            evidence = evidence_features(counts3[:, self.index3].reshape(-1), self.face_px3.repeat(b))
            emb = emb + self.sgbm_evidence3(evidence)
        if self.sgbm_free3 is not None and disparity is not None:
            batch = torch.arange(b, device=emb.device).repeat_interleave(n)
            free = free_space_features(disparity, batch, self.free_taps3.repeat(b, 1), self.free_near3.repeat(b),
                                       self.free_far3.repeat(b), sink)
            emb = emb + self.sgbm_free3(free)
        g = self.config.grid().level_size(3)
        # Channels last in memory: the scatter writes whole rows, and the pooling and the 32^3 sites' gather read them
        # (docs/results/lifted-network.md, "Faster decoding").
        volume = emb.new_zeros(b, g * g * g, HIDDEN).index_copy(1, self.index3, emb.reshape(b, n, HIDDEN))
        return volume.view(b, g, g, g, HIDDEN).permute(0, 4, 1, 2, 3)

    def _lift_sites(self, left: torch.Tensor, right: torch.Tensor, sites: torch.Tensor, level: int, suffix: str,
                    sink: MacSink) -> torch.Tensor:
        """Matching features of a level's `sites` (M, 4) [b, ix, iy, iz] on the maps `left`, `right` (B, C, h, w).

        `suffix` names the level's coordinate buffers ("4": 64^3 on the half maps, "3h": 32^3 on the half maps).

        Returns:
            (M, C_in) features, in the order of `sites`.
        """
        g = self.config.grid().level_size(level)
        flat = (sites[:, 1] * g + sites[:, 2]) * g + sites[:, 3]
        rows = getattr(self, f"taps_row{suffix}")
        taps_index, taps_weight = getattr(self, f"taps_index{suffix}"), getattr(self, f"taps_weight{suffix}")
        geometry = getattr(self, f"geometry{suffix}")
        hw = left.shape[-2:]
        parts = []
        # Sites come sorted by batch element (children of nonzero() parents), so each element is one slice.
        counts = torch.bincount(sites[:, 0], minlength=left.shape[0]).tolist()
        for bi, idx in enumerate(torch.split(flat, counts)):
            if idx.numel() == 0:
                continue
            site_rows = rows[idx]
            index, weight = taps_index[site_rows], taps_weight[site_rows]  # (M, 1 + K, 4): left, then K right
            left_matrix = taps_matrix(index[:, 0], weight[:, 0], hw)
            right_matrix = taps_matrix(index[:, 1:].reshape(-1, 4), weight[:, 1:].reshape(-1, 4), hw)
            parts.append(matching_features(left[bi:bi + 1], right[bi:bi + 1], left_matrix, right_matrix, geometry[idx],
                                           self.config.lift_groups, LEFT_CHANNELS, sink)[0])
        return torch.cat(parts) if parts else left.new_zeros(0, self.embed4.linear.in_features)

    def _decode(self, volume: torch.Tensor, half_left: torch.Tensor, half_right: torch.Tensor, max_level: int,
                masks: Sequence[torch.Tensor] | None, sink: MacSink, stage_ms: dict[str, float],
                counts4: torch.Tensor | None = None, disparity: torch.Tensor | None = None
                ) -> tuple[tuple[torch.Tensor, ...], tuple[int, ...]]:
        b = volume.shape[0]
        probs: list[torch.Tensor] = []
        active: list[int] = []
        with sink.in_stage("decoder_l1"):
            t0 = time.perf_counter()
            # The 16^3 pooling first, and the 8^3 one from it: the same maxima for an eighth of the reads.
            pooled2 = F.max_pool3d(volume, 2)
            x1 = self.level1(F.max_pool3d(pooled2, 2))
            p = torch.sigmoid(self.head1(x1))[:, 0]
            stage_ms["decoder_l1"] = (time.perf_counter() - t0) * 1e3
        probs.append(p)
        active.append(p.numel())
        if max_level == 1:
            return tuple(probs), tuple(active)
        with sink.in_stage("decoder_l2"):
            t0 = time.perf_counter()
            area = children_mask(self.decoder.mask(p, 1, masks))
            x2 = self.level2(torch.cat((pooled2, F.interpolate(x1, scale_factor=2.0)), dim=1))
            p = torch.sigmoid(self.head2(x2))[:, 0] * area
            stage_ms["decoder_l2"] = (time.perf_counter() - t0) * 1e3
        probs.append(p)
        active.append(p.numel())
        parents = (self.decoder.mask(p, 2, masks) & area).nonzero()
        # Each level's features at its parents: gathered from the dense 16^3 level, then carried along the sites.
        up = x2.permute(0, 2, 3, 4, 1)[parents[:, 0], parents[:, 1], parents[:, 2], parents[:, 3]]
        for level in range(3, max_level + 1):
            with sink.in_stage(f"decoder_l{level}"):
                t0 = time.perf_counter()
                sites = children_sites(parents)
                g = self.config.grid().level_size(level)
                if level == 3:
                    own = volume.permute(0, 2, 3, 4, 1)[sites[:, 0], sites[:, 1], sites[:, 2], sites[:, 3]]
                    if self.fine_lift3 is not None:
                        own = own + self.fine_lift3(self._lift_sites(half_left, half_right, sites, 3, "3h", sink))
                else:
                    own = self.embed4(self._lift_sites(half_left, half_right, sites, 4, "4", sink))
                    flat = (sites[:, 1] * g + sites[:, 2]) * g + sites[:, 3]
                    if counts4 is not None:
                        own = own + self.sgbm_evidence4(evidence_features(counts4[sites[:, 0], flat],
                                                                          self.face_px4[flat]))
                    if self.sgbm_free4 is not None and disparity is not None:
                        own = own + self.sgbm_free4(free_space_features(
                            disparity, sites[:, 0], self.free_taps4[flat], self.free_near4[flat],
                            self.free_far4[flat], sink))
                feats = torch.cat((own, up.repeat_interleave(8, dim=0)), dim=1)
                block = self.level3 if level == 3 else self.level4
                table = children_neighbour_table(parents, b, g // 2)
                h, logits = block(SparseVoxels(sites, feats, b, g), sink, table)
                site_p = torch.sigmoid(logits)
                p = site_p.new_zeros(b, g, g, g).index_put((sites[:, 0], sites[:, 1], sites[:, 2], sites[:, 3]),
                                                           site_p)
                stage_ms[f"decoder_l{level}"] = (time.perf_counter() - t0) * 1e3
            probs.append(p)
            active.append(int(sites.shape[0]))
            if level < max_level:
                keep = self.decoder.mask(p, level, masks)[sites[:, 0], sites[:, 1], sites[:, 2], sites[:, 3]]
                if self.decoder.mode == "dense":
                    # Dense decodes every 64^3 voxel below a 32^3 voxel in view (a third of the grid).
                    keep &= self.in_view3[sites[:, 1], sites[:, 2], sites[:, 3]]
                parents, up = sites[keep], h[keep]
        return tuple(probs), tuple(active)

    @torch.inference_mode()
    def infer(self, left: torch.Tensor, right: torch.Tensor, max_level: int = NUM_LEVELS,
              disparity: torch.Tensor | None = None) -> NetworkOutput:
        """Inference: eval mode expected, no autograd, own predictions as masks (`disparity`: see `forward`)."""
        return self.forward(left, right, max_level, disparity=disparity)
