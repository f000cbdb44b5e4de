"""SGBM evidence in the lifted network: points binned per voxel, and a branch that grows from weights without it."""

import numpy as np
import pytest
import torch
from svn_helpers import (
    TINY_H,
    TINY_W,
    backward_through_fine_levels,
    every_parent_open,
    grown_network,
    images,
    tiny_lifted,
)

from simnav.perception.stereovoxelnet import build_model
from simnav.perception.stereovoxelnet.evidence import (
    MACS_PER_PIXEL,
    evidence_features,
    face_pixels,
    point_counts,
    point_voxels,
)
from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher
from simnav.perception.stereovoxelnet.macs import MacSink


def plane_disparity(cfg, depth_m: float, batch: int = 1) -> torch.Tensor:
    """(B, H, W) disparity of a fronto-parallel plane at `depth_m` filling the view."""
    return torch.full((batch, TINY_H, TINY_W), cfg.fx_px * cfg.baseline_m / depth_m)


def test_a_plane_lands_in_the_slab_at_its_depth_and_covers_the_faces_it_fills():
    cfg = tiny_lifted()
    rig, grid = cfg.rig(), cfg.grid()
    g, s = grid.n_voxels, grid.voxel_size_m
    depth = 2.03  # inside slab iz = 20 (2.0-2.1 m)
    disparity = plane_disparity(cfg, depth)
    disparity[0, :10] = 0.0  # no match: skipped
    disparity[0, 10:20] = float("nan")
    sink = MacSink()
    counts = point_counts(disparity, rig, grid, sink).view(g, g, g)
    per_slab = counts.sum(dim=(0, 1))
    assert per_slab.nonzero().flatten().tolist() == [20]
    # Every valid pixel whose ray stays inside the ROI's lateral extent is counted once.
    u = torch.arange(TINY_W, dtype=torch.float32)
    v = torch.arange(20, TINY_H, dtype=torch.float32)
    x = (u - rig.cx_px) * depth / rig.fx_px
    y = (v - rig.cy_px) * depth / rig.fy_px
    inside_x = ((x >= grid.x_min_m) & (x < grid.x_min_m + g * s)).sum()
    inside_y = ((y >= grid.y_min_m) & (y < grid.y_min_m + g * s)).sum()
    assert per_slab[20] == inside_x * inside_y
    assert sink.total == TINY_H * TINY_W * MACS_PER_PIXEL
    # A voxel face the plane fills has about its own pixel area of points: coverage near 1 at any depth.
    z_centre = torch.tensor([grid.z_min_m + 20.5 * s])
    filled = counts[:, :, 20][counts[:, :, 20] > 0]
    interior = filled[filled >= filled.median()]
    coverage = evidence_features(interior, face_pixels(z_centre, s, rig.fx_px).expand_as(interior))[:, 1]
    assert 0.7 < float(coverage.median()) < 1.4
    # The 32^3 level's counts are its children's sums.
    coarse = point_voxels(disparity, rig, grid).counts(1).view(g // 2, g // 2, g // 2)
    children = counts.view(g // 2, 2, g // 2, 2, g // 2, 2).sum(dim=(1, 3, 5))
    assert torch.equal(coarse, children) and coarse.sum(dim=(0, 1)).nonzero().flatten().tolist() == [10]


def test_the_evidence_branch_grows_from_weights_without_it_and_trains(tmp_path):
    plain, grown = grown_network(tmp_path, tiny_lifted(), tiny_lifted(sgbm_evidence=True))
    left, right = images(1)
    disparity = plane_disparity(grown.config, 1.5)
    masks = every_parent_open()
    with torch.no_grad():
        a = plain(left, right, masks=masks)
        b = grown(left, right, masks=masks, disparity=disparity)
    for pa, pb in zip(a.probabilities, b.probabilities, strict=True):
        assert torch.equal(pa, pb)
    # The binning and the two branches are counted in the stages they run in.
    assert b.macs["lifting"] - a.macs["lifting"] >= TINY_H * TINY_W * MACS_PER_PIXEL
    assert b.macs["decoder_l4"] > a.macs["decoder_l4"]
    backward_through_fine_levels(grown, left, right, masks, disparity)
    assert grown.sgbm_evidence3.out.weight.grad.abs().sum() > 0
    assert grown.sgbm_evidence4.out.weight.grad.abs().sum() > 0


def test_the_disparity_map_is_required_exactly_when_the_network_uses_it():
    left, right = images(1)
    with_evidence = build_model(tiny_lifted(sgbm_evidence=True)).eval()
    without = build_model(tiny_lifted()).eval()
    with pytest.raises(ValueError, match="built with sgbm_evidence; pass SGBM's disparity map"):
        with_evidence.infer(left, right)
    with pytest.raises(ValueError, match="without sgbm_evidence"):
        without.infer(left, right, disparity=torch.zeros(1, TINY_H, TINY_W))
    with pytest.raises(ValueError, match="disparity map of 128x160 px"):
        with_evidence.infer(left, right, disparity=torch.zeros(1, TINY_H // 2, TINY_W))


def textured_pair(shift_px: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A uint8 (TINY_H, TINY_W, 3) pair of a fronto-parallel textured plane at `shift_px` disparity (input px).

    The texture has 4 px blobs, so it survives a 2x2 average.
    """
    rng = np.random.default_rng(seed)
    blobs = rng.integers(0, 256, (TINY_H // 4, TINY_W // 4 + shift_px), dtype=np.uint8)
    texture = np.repeat(np.repeat(blobs, 4, axis=0), 4, axis=1)
    left = texture[:, :TINY_W]
    right = texture[:, shift_px:shift_px + TINY_W]  # the plane's point at left u is at right u - shift
    return (np.ascontiguousarray(np.stack([left] * 3, axis=-1)), np.ascontiguousarray(np.stack([right] * 3, axis=-1)))


@pytest.mark.parametrize(("k", "r"), [(2, 1), (1, 4)], ids=["half-size pair", "rows averaged 4x"])
def test_sgbm_on_an_averaged_pair_puts_the_points_where_the_input_size_pair_does(k, r):
    shift = 6  # 6 px at fx 67 px, b 0.12 m: z = 1.34 m, inside slab 13 (1.3-1.4 m)
    left, right = textured_pair(shift)
    profiles = {}
    for variant in ((1, 1), (k, r)):
        cfg = tiny_lifted(sgbm_evidence=True, sgbm_downsample=variant[0], sgbm_row_downsample=variant[1])
        matcher = EvidenceMatcher(cfg)
        disparity = matcher(left, right)
        rig = cfg.sgbm_rig()
        assert disparity.shape == (TINY_H // (variant[0] * variant[1]), TINY_W // variant[0])
        assert matcher.sgbm.num_disparities == 64 // variant[0]  # the columns carry the depth: rows keep the range
        g = cfg.grid().n_voxels
        counts = point_counts(torch.from_numpy(disparity)[None], rig, cfg.grid()).view(g, g, g)
        profiles[variant] = counts
        assert counts.sum(dim=(0, 1))[13] >= 0.9 * counts.sum()
    # A quarter of the pixels, the same voxels: the columns (x) and rows (y) of the plane's points agree.
    full, averaged = profiles[(1, 1)], profiles[(k, r)]
    assert 0.15 < float(averaged.sum() / full.sum()) < 0.35
    for dims in ((1, 2), (0, 2)):
        mean = [float((p * torch.arange(len(p))).sum() / p.sum()) for p in (full.sum(dim=dims), averaged.sum(dim=dims))]
        assert abs(mean[0] - mean[1]) < 0.5
    # The network takes the averaged map and refuses the input-size one.
    net = build_model(tiny_lifted(sgbm_evidence=True, sgbm_downsample=k, sgbm_row_downsample=r)).eval()
    l_in, r_in = images(1)
    net.infer(l_in, r_in, disparity=torch.from_numpy(EvidenceMatcher(net.config)(left, right))[None])
    with pytest.raises(ValueError, match=f"disparity map of {TINY_H // (k * r)}x{TINY_W // k} px"):
        net.infer(l_in, r_in, disparity=torch.zeros(1, TINY_H, TINY_W))


def test_a_plane_covers_the_faces_it_fills_on_a_row_averaged_image_too():
    cfg = tiny_lifted(sgbm_evidence=True, sgbm_row_downsample=4)
    rig, grid = cfg.sgbm_rig(), cfg.grid()
    g, s = grid.n_voxels, grid.voxel_size_m
    assert rig.fy_px == cfg.rig().fy_px / 4
    depth = 2.03  # inside slab iz = 20
    disparity = torch.full((1, rig.height_px, rig.width_px), rig.fx_px * rig.baseline_m / depth)
    counts = point_counts(disparity, rig, grid).view(g, g, g)
    assert counts.sum(dim=(0, 1)).nonzero().flatten().tolist() == [20]
    filled = counts[:, :, 20][counts[:, :, 20] > 0]
    interior = filled[filled >= filled.median()]
    z_centre = torch.tensor([grid.z_min_m + 20.5 * s])
    # A quarter of the points per face, and a face a quarter as many px high: coverage still near 1.
    coverage = evidence_features(interior, face_pixels(z_centre, s, rig.fx_px, rig.fy_px).expand_as(interior))[:, 1]
    assert 0.7 < float(coverage.median()) < 1.4
    assert float(face_pixels(z_centre, s, rig.fx_px, rig.fy_px)) == pytest.approx(
        float(face_pixels(z_centre, s, rig.fx_px)) / 4)


def test_sgbm_downsample_needs_the_evidence_and_a_whole_number_fraction_of_the_input():
    with pytest.raises(ValueError, match="set sgbm_evidence: true"):
        tiny_lifted(sgbm_downsample=2)
    with pytest.raises(ValueError, match="must divide the input size"):
        tiny_lifted(sgbm_evidence=True, sgbm_downsample=3)
    with pytest.raises(ValueError, match="set sgbm_evidence: true"):
        tiny_lifted(sgbm_row_downsample=2)
    with pytest.raises(ValueError, match="must divide the input height"):
        tiny_lifted(sgbm_evidence=True, sgbm_downsample=2, sgbm_row_downsample=3)
