import dataclasses

import pytest
import torch
from svn_helpers import TINY_H, TINY_W, images, randomise_batchnorm, tiny_camera, tiny_config, tiny_lifted

from simnav.errors import ConfigError
from simnav.perception.network_backend import StereoVoxelNetPerceiver
from simnav.perception.stereovoxelnet import (
    CheckpointError,
    build_model,
    input_scale,
    load_checkpoint,
    save_checkpoint,
)
from simnav.perception.stereovoxelnet.lifting import (
    PinholeRig,
    bilinear_matrix,
    matching_features,
    normalized_coords,
    sample_features,
    site_taps,
    taps_matrix,
    voxel_rays,
)
from simnav.types import CameraModel


def test_a_voxel_narrower_than_the_minimum_span_spreads_its_depth_samples_over_it():
    rig = PinholeRig(448, 256, 188.0, 188.0, 223.5, 127.5, 0.12)
    fb = 188.0 * 0.12
    centres = torch.tensor([[0.0, 0.0, 6.0], [0.0, 0.0, 0.5]])
    own = voxel_rays(centres, 0.2, rig, samples=5)
    wide = voxel_rays(centres, 0.2, rig, samples=5, min_span_px=4.0)
    # At 6 m the voxel spans fb/5.9 - fb/6.1 = 0.13 px: its samples spread to 4 px around its centre's disparity,
    # nearest (largest disparity) first.
    assert wide.disparity_px[0].tolist() == pytest.approx([fb / 6.0 + d for d in (2.0, 1.0, 0.0, -1.0, -2.0)])
    # At 0.5 m it spans fb/0.4 - fb/0.6 = 18.8 px, more than the minimum: its own depth span is kept.
    assert torch.equal(wide.disparity_px[1], own.disparity_px[1])
    assert torch.equal(wide.u_px, own.u_px) and torch.equal(wide.in_view, own.in_view)


def test_matching_score_peaks_exactly_at_the_voxels_at_the_known_disparity():
    # Right features = left features shifted by d0 px, so every pixel matches at depth f*b/d0 and nowhere else.
    rig = PinholeRig(64, 32, 40.0, 40.0, 31.5, 15.5, 0.12)
    d0 = 4
    z0 = rig.fx_px * rig.baseline_m / d0  # 1.2 m
    gen = torch.Generator().manual_seed(0)
    left = torch.randn(1, 16, rig.height_px, rig.width_px, generator=gen)
    right = torch.zeros_like(left)
    right[..., :-d0] = left[..., d0:]
    depths = torch.arange(6, 31) * 0.1  # voxel centres 0.6 ... 3.0 m along each ray, one of them at z0
    us = torch.arange(20, 40, 3).float()  # pixels far enough from the border for every depth's disparity
    vs = torch.arange(4, 28, 5).float()
    u, v, z = torch.meshgrid(us, vs, depths, indexing="ij")
    centres = torch.stack(((u - rig.cx_px) * z / rig.fx_px, (v - rig.cy_px) * z / rig.fy_px, z), -1).reshape(-1, 3)
    rays = voxel_rays(centres, 0.1, rig, samples=5)
    assert rays.in_view.all()
    hw = (rig.height_px, rig.width_px)
    lc = bilinear_matrix(normalized_coords(rays.u_px, rays.v_px, 1, hw), hw)
    rc = bilinear_matrix(normalized_coords(rays.u_px[:, None] - rays.disparity_px, rays.v_px[:, None].expand(-1, 5),
                                           1, hw).reshape(-1, 2), hw)
    geometry = torch.zeros(centres.shape[0], 3)
    feats = matching_features(left, right, lc, rc, geometry, groups=4, left_channels=2)
    # Correlation channels are (group, sample); the centre sample (k = 2) of every group, summed over groups.
    corr = feats[0, :, :20].t().reshape(4, 5, -1)
    centre_score = corr[:, 2].sum(0).reshape(len(us), len(vs), len(depths))
    best = centre_score.argmax(dim=-1)
    assert torch.all(depths[best].sub(z0).abs() < 1e-6)
    # Within the matching voxel the peak is its centre sample, the one at exactly d0.
    at_z0 = (depths - z0).abs().argmin()
    samples = corr.sum(0).reshape(5, len(us), len(vs), len(depths))[..., at_z0]
    assert torch.all(samples.argmax(dim=0) == 2)


def test_bilinear_matrix_samples_as_grid_sample_does_inside_at_the_border_and_outside():
    gen = torch.Generator().manual_seed(3)
    maps = torch.randn(2, 6, 9, 13, generator=gen)
    # Points over the map and a margin around it: interior, border and fully outside taps.
    coords = torch.rand(500, 2, generator=gen) * 2.6 - 1.3
    coords[:4] = torch.tensor([[-1.0, -1.0], [1.0, 1.0], [0.0, 1.0 + 1.0 / 9], [2.0, 0.0]])
    expected = torch.nn.functional.grid_sample(maps, coords[None, None].expand(2, 1, -1, 2), mode="bilinear",
                                               padding_mode="zeros", align_corners=False)[:, :, 0]
    got = sample_features(maps, bilinear_matrix(coords, (9, 13)))  # (M, B, C)
    assert torch.allclose(got.permute(1, 2, 0), expected, atol=1e-5)
    assert torch.all(got[3] == 0)  # a point beyond the map reads zero padding


def test_a_sparse_levels_kept_taps_sample_exactly_as_taps_computed_for_its_sites():
    gen = torch.Generator().manual_seed(4)
    maps = torch.randn(1, 6, 9, 13, generator=gen)
    # Voxels seen inside the map, across its border, and wholly outside it (these share the zero row).
    left = torch.rand(300, 2, generator=gen) * 3.0 - 1.5
    right = left[:, None] - torch.rand(300, 3, 1, generator=gen) * torch.tensor([0.8, 0.0])
    row, index, weight = site_taps(left, right, (9, 13))
    outside = (left.abs() > 1.2).any(dim=1) & (right.abs() > 1.2).any(dim=2).all(dim=1)
    assert outside.any() and torch.all(row[outside] == index.shape[0] - 1)
    assert index.shape[0] < 300 + 1  # only the voxels the maps can see get a row
    sites = torch.randperm(300, generator=gen)[:120]
    taps_index, taps_weight = index[row[sites]], weight[row[sites]]
    got_left = sample_features(maps, taps_matrix(taps_index[:, 0], taps_weight[:, 0], (9, 13)))
    got_right = sample_features(maps, taps_matrix(taps_index[:, 1:].reshape(-1, 4), taps_weight[:, 1:].reshape(-1, 4),
                                                  (9, 13)))
    assert torch.equal(got_left, sample_features(maps, bilinear_matrix(left[sites], (9, 13))))
    assert torch.equal(got_right, sample_features(maps, bilinear_matrix(right[sites].reshape(-1, 2), (9, 13))))


def test_optimize_for_inference_keeps_the_lifted_networks_outputs_and_macs():
    torch.manual_seed(0)
    model = build_model(tiny_lifted(sgbm_evidence=True, level3_half_lift=True)).eval()
    randomise_batchnorm(model, seed=5)
    left, right = images(2, seed=2)
    disparity = torch.rand(2, TINY_H, TINY_W, generator=torch.Generator().manual_seed(1)) * 20.0
    before = model.infer(left, right, disparity=disparity)
    model.optimize_for_inference()
    after = model.infer(left, right, disparity=disparity)
    assert after.macs == before.macs
    for a, b in zip(after.probabilities, before.probabilities, strict=True):
        assert (a - b).abs().max().item() < 1e-5


def test_voxel_rays_project_with_the_pinhole_model():
    rig = PinholeRig(448, 256, 188.0, 190.0, 223.5, 127.5, 0.12)
    rays = voxel_rays(torch.tensor([[0.5, -0.2, 2.0], [0.0, 0.0, -1.0]]), 0.1, rig, samples=3)
    assert rays.u_px[0] == pytest.approx(188.0 * 0.25 + 223.5)
    assert rays.v_px[0] == pytest.approx(190.0 * -0.1 + 127.5)
    assert rays.disparity_px[0].tolist() == pytest.approx([188 * 0.12 / z for z in (1.95, 2.0, 2.05)])
    assert rays.in_view.tolist() == [True, False]  # behind the camera


def test_lifted_network_decodes_a_consistent_octree_and_exits_early():
    torch.manual_seed(0)
    model = build_model(tiny_lifted()).eval()
    left, right = images(2)
    macs = []
    for level in range(1, 5):
        out = model.infer(left, right, level)
        assert out.level == level
        assert [tuple(p.shape) for p in out.probabilities] == [(2, g, g, g) for g in (8, 16, 32, 64)[:level]]
        macs.append(out.total_macs)
        # A voxel below an unoccupied parent is never computed: probability exactly 0.
        for coarse, fine in zip(out.probabilities[:-1], out.probabilities[1:], strict=True):
            opened = (coarse >= 0.5).repeat_interleave(2, 1).repeat_interleave(2, 2).repeat_interleave(2, 3)
            assert torch.all(fine[~opened] == 0)
    assert macs == sorted(macs) and macs[0] < macs[-1]
    assert {"features", "lifting", "decoder_l1"} <= set(out.macs)


def test_lifted_network_learns_a_fixed_batch():
    torch.manual_seed(0)
    from simnav.training.loss import band_weights, octree_iou_loss

    cfg = tiny_lifted()
    model = build_model(cfg).train()
    model.decoder.union_with_predictions = True
    left, right = images(2, seed=1)
    fine = torch.zeros(2, 64, 64, 64)
    fine[:, 20:40, 50:64, 30:34] = 1.0
    grids = [torch.nn.functional.max_pool3d(fine[:, None], k)[:, 0] for k in (8, 4, 2, 1)]
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3)
    weights = band_weights(cfg.grid(), -0.15, 0.25, 2.0)
    losses = []
    for _ in range(12):
        out = model(left, right, 4, [g > 0.5 for g in grids[:3]])
        loss = octree_iou_loss(out.probabilities, grids, per_sample=True, voxel_weights=weights)
        optimizer.zero_grad()
        loss.total.backward()
        optimizer.step()
        losses.append(float(loss.total.detach()))
    assert losses[-1] < 0.8 * losses[0]


def test_a_checkpoint_of_one_architecture_is_refused_as_the_other(tmp_path):
    cfg = tiny_lifted()
    camera = tiny_camera(cfg)
    path = save_checkpoint(tmp_path / "lifted.pt", build_model(cfg), cfg, camera)
    assert type(load_checkpoint(path, camera, cfg).model).__name__ == "LiftedStereoNet"
    paper = dataclasses.replace(cfg, architecture="paper")
    with pytest.raises(CheckpointError, match="architecture 'lifted' vs 'paper'"):
        load_checkpoint(path, camera, paper)


def test_a_camera_with_another_principal_point_does_not_fit_the_lifted_network():
    cfg = tiny_lifted()
    centred = CameraModel(2 * TINY_W, 2 * TINY_H, 2 * cfg.fx_px, 2 * cfg.fx_px, TINY_W - 0.5, TINY_H - 0.5, 0.12,
                          0.05, 20.0)
    assert input_scale(cfg, centred) == (2, [])
    shifted = dataclasses.replace(centred, cy_px=TINY_H + 10.0)
    _, problems = input_scale(cfg, shifted)
    assert len(problems) == 1 and problems[0].startswith("cy ")
    # The paper's network uses fx and the baseline alone, so the principal point does not concern it.
    assert input_scale(dataclasses.replace(cfg, architecture="paper"), shifted) == (2, [])


def test_a_decision_threshold_folded_into_the_heads_gives_the_same_octree_at_one_half():
    torch.manual_seed(0)
    trained_at = 0.12  # near the heads' initial prior, so fresh weights give both sides of it
    reference = build_model(tiny_lifted(threshold=trained_at)).eval()
    folded = build_model(tiny_lifted(threshold=0.5)).eval()
    folded.load_state_dict(reference.state_dict())
    shift = folded.move_decision_threshold(trained_at)
    assert shift == pytest.approx(-torch.logit(torch.tensor(trained_at)).item())
    left, right = images(2)
    with torch.no_grad():
        before = reference.infer(left, right).probabilities
        after = folded.infer(left, right).probabilities
    for level, (p_ref, p_fold) in enumerate(zip(before, after, strict=True), start=1):
        occupied = p_ref >= trained_at
        assert 0 < occupied.sum() < occupied.numel() or level > 1
        assert torch.equal(occupied, p_fold >= 0.5), f"level {level}"
    with pytest.raises(ValueError, match="in \\(0, 1\\)"):
        folded.move_decision_threshold(1.0)


def test_an_export_with_a_folded_threshold_starts_a_run_from_its_raw_logits(tmp_path):
    from simnav.training.state import load_initial_weights

    cfg = tiny_lifted()
    raw = build_model(cfg, seed=3).eval()
    folded = build_model(cfg, seed=5).eval()
    folded.load_state_dict(raw.state_dict())
    shift = folded.move_decision_threshold(0.07)
    # What `simnav train --export ... --decision-threshold 0.07` writes: the shifted heads and the shift.
    path = save_checkpoint(tmp_path / "export.pt", folded, cfg, tiny_camera(cfg),
                           {"decision_threshold": {"trained_threshold": 0.07, "logit_shift": shift}})
    initial = load_initial_weights(path, cfg)
    for name, tensor in raw.state_dict().items():
        assert torch.allclose(initial[name], tensor, atol=1e-6), name
    # Without the record the weights are taken as they are (a plain export).
    plain = save_checkpoint(tmp_path / "plain.pt", folded, cfg, tiny_camera(cfg))
    assert torch.equal(load_initial_weights(plain, cfg)["head1.bias"], folded.head1.bias)


def grown_from_plain(tmp_path, **branch: bool):
    """(a plain tiny lifted network, one with `branch` grown from its saved weights by `--init`), both in eval mode."""
    from simnav.training.state import load_initial_weights

    torch.manual_seed(0)
    plain_cfg = tiny_lifted()
    plain = build_model(plain_cfg, seed=3).eval()
    path = save_checkpoint(tmp_path / "plain.pt", plain, plain_cfg, tiny_camera(plain_cfg))
    grown_cfg = tiny_lifted(**branch)
    grown = build_model(grown_cfg, seed=5)
    grown.load_state_dict(load_initial_weights(path, grown_cfg))
    return plain, grown.eval()


def test_a_network_grown_with_half_context_starts_as_the_same_function_and_counts_its_macs(tmp_path):
    plain, grown = grown_from_plain(tmp_path, half_context=True)
    left, right = images(1)
    a, b = plain.infer(left, right), grown.infer(left, right)
    for pa, pb in zip(a.probabilities, b.probabilities, strict=True):
        assert torch.equal(pa, pb)
    # The branch is a 1x1 conv (32 -> 16 channels) at 1/4 resolution, then a bilinear 2x upsampling of its
    # output (four taps per half-resolution element), on both images.
    quarter_elements = 2 * 16 * (TINY_H // 4) * (TINY_W // 4)
    half_elements = 2 * 16 * (TINY_H // 2) * (TINY_W // 2)
    assert b.macs["features"] - a.macs["features"] == quarter_elements * 32 + half_elements * 4
    # The branch trains: its weights get a gradient once the 64^3 level is decoded.
    grown.train()
    out = grown(left, right)
    out.probabilities[-1].sum().backward()
    assert grown.features.half_context[0].weight.grad.abs().sum() > 0


def test_a_network_grown_with_the_half_resolution_32_lift_starts_as_the_same_function_and_trains_it(tmp_path):
    plain, grown = grown_from_plain(tmp_path, level3_half_lift=True)
    left, right = images(1)
    # Open every voxel, so the 32^3 level has sites to lift (a fresh network calls few voxels occupied).
    masks = [torch.ones(1, g, g, g, dtype=torch.bool) for g in (8, 16, 32)]
    with torch.no_grad():
        a, b = plain(left, right, masks=masks), grown(left, right, masks=masks)
    for pa, pb in zip(a.probabilities, b.probabilities, strict=True):
        assert torch.equal(pa, pb)
    # The sites' sampling on the half maps and the branch's two linear layers are counted in the 32^3 stage.
    assert b.macs["decoder_l3"] > a.macs["decoder_l3"]
    assert b.macs["features"] == a.macs["features"]
    grown.train()
    grown(left, right, masks=masks).probabilities[2].sum().backward()
    assert grown.fine_lift3.out.weight.grad.abs().sum() > 0


def test_weights_of_one_sampling_span_start_a_run_with_another_but_do_not_resume_it(tmp_path):
    from simnav.training.state import check_same_model, load_initial_weights

    cfg = tiny_lifted()
    path = save_checkpoint(tmp_path / "own-span.pt", build_model(cfg), cfg, tiny_camera(cfg))
    wider = tiny_lifted(lift_min_span_px=1.0)
    assert build_model(wider).state_dict().keys() == load_initial_weights(path, wider).keys()
    with pytest.raises(CheckpointError, match="lift_min_span_px 0.0 vs 1.0"):
        check_same_model(cfg, wider, path)


def test_weights_with_half_context_do_not_start_a_network_without_it(tmp_path):
    from simnav.training.state import load_initial_weights

    cfg = tiny_lifted(half_context=True)
    path = save_checkpoint(tmp_path / "context.pt", build_model(cfg), cfg, tiny_camera(cfg))
    with pytest.raises(CheckpointError, match="half_context True vs False"):
        load_initial_weights(path, tiny_lifted())
    # The checkpoint itself carries the branch: it loads and runs with its own config.
    assert load_checkpoint(path).config.half_context


def test_bfloat16_feature_convs_give_float32_occupancy_close_to_the_float32_network():
    torch.manual_seed(0)
    model = build_model(tiny_lifted(sgbm_evidence=True)).eval()
    randomise_batchnorm(model, seed=5)
    left, right = images(1, seed=2)
    disparity = torch.rand(1, TINY_H, TINY_W, generator=torch.Generator().manual_seed(1)) * 20.0
    before = model.infer(left, right, disparity=disparity)
    model.set_feature_precision("bfloat16")
    after = model.infer(left, right, disparity=disparity)
    assert after.macs == before.macs and after.active_voxels[:2] == before.active_voxels[:2]
    for a, b in zip(after.probabilities, before.probabilities, strict=True):
        assert a.dtype == torch.float32
        # 8 mantissa bits in the features only: the occupancy moves by little, and not at all in most voxels.
        assert (a - b).abs().max().item() < 0.05 and (a - b).abs().median().item() < 1e-3
    assert not torch.equal(after.probabilities[0], before.probabilities[0])  # it did run in bfloat16
    with pytest.raises(ValueError, match="float32, bfloat16"):
        model.set_feature_precision("float16")


def test_the_paper_network_refuses_bfloat16_features_with_a_one_line_error():
    with pytest.raises(ConfigError, match="needs a lifted network.*leave it float32"):
        StereoVoxelNetPerceiver(build_model(tiny_config()), tiny_config().grid(), feature_precision="bfloat16")
