import copy

import pytest
import torch
import torch.nn.functional as F
from svn_helpers import images, randomise_batchnorm, tiny_config

from simnav.perception.stereovoxelnet import build_model
from simnav.perception.stereovoxelnet.blocks import init_weights
from simnav.perception.stereovoxelnet.decoder import OctreeDecoder
from simnav.perception.stereovoxelnet.macs import MacSink
from simnav.perception.stereovoxelnet.sparse_conv import (
    SparseVoxels,
    children_neighbour_table,
    children_sites,
    neighbour_table,
    submanifold_conv3,
    upconv_children,
)


def _surface_masks(batch: int, seed: int) -> list[torch.Tensor]:
    """Ground-truth pyramids of a few thin random walls (surface-like, ~2-4% of 64^3), max-pooled upwards."""
    gen = torch.Generator().manual_seed(seed)
    fine = torch.zeros(batch, 64, 64, 64, dtype=torch.bool)
    for b in range(batch):
        for _ in range(4):
            x0, z0, y0 = (int(v) for v in torch.randint(0, 48, (3,), generator=gen))
            fine[b, x0:x0 + 14, y0:y0 + 12, z0] = True  # a wall facing the camera
            fine[b, x0, y0:y0 + 12, z0:z0 + 10] = True  # and a side wall
    return [F.max_pool3d(fine.float().unsqueeze(1), k).squeeze(1).bool() for k in (8, 4, 2)]


def _decoder(seed: int = 0) -> OctreeDecoder:
    torch.manual_seed(seed)
    dec = OctreeDecoder("sparse")
    init_weights(dec)
    randomise_batchnorm(dec, seed)
    return dec


@pytest.mark.parametrize("training", [True, False])
def test_sparse_decoder_equals_dense_with_masks_forward_and_backward(training):
    # float64 separates "same function" from float32 summation-order noise; float32 is checked below.
    dec = _decoder().double().train(training)
    ref = copy.deepcopy(dec)
    masks = _surface_masks(2, seed=3)
    latent = torch.rand(2, 128, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    ls, lr = latent.clone().requires_grad_(), latent.clone().requires_grad_()
    sparse, active = dec(ls, 4, masks)
    dense = ref.decode_masked_dense(lr, 4, masks)
    assert active[1] == 8 * int(masks[0].sum())
    for a, b in zip(sparse, dense, strict=True):
        assert (a - b).abs().max().item() < 1e-9
    gen = torch.Generator().manual_seed(2)
    weights = [torch.randn(p.shape, generator=gen, dtype=torch.float64) for p in dense]
    sum((p * w).sum() for p, w in zip(sparse, weights, strict=True)).backward()
    sum((p * w).sum() for p, w in zip(dense, weights, strict=True)).backward()
    assert (ls.grad - lr.grad).abs().max().item() < 1e-9 * max(1.0, lr.grad.abs().max().item())
    for (name, a), (_, b) in zip(dec.named_parameters(), ref.named_parameters(), strict=True):
        assert a.grad is not None and b.grad is not None, name
        assert (a.grad - b.grad).abs().max().item() < 1e-9 * max(1.0, b.grad.abs().max().item()), name
    if training:
        for a, b in zip(dec.buffers(), ref.buffers(), strict=True):
            torch.testing.assert_close(a, b)


def test_sparse_decoder_float32_within_1e5_of_dense_with_masks():
    dec = _decoder(1).eval()
    masks = _surface_masks(1, seed=5)
    latent = torch.rand(1, 128, generator=torch.Generator().manual_seed(4))
    with torch.no_grad():
        sparse, _ = dec(latent, 4, masks)
        dense = dec.decode_masked_dense(latent, 4, masks)
        own, _ = dec(latent, 4)  # own predictions as masks
        own_dense = dec.decode_masked_dense(latent, 4)
    for a, b in zip((*sparse, *own), (*dense, *own_dense), strict=True):
        assert (a - b).abs().max().item() < 1e-5


def test_sparse_layers_equal_dense_convolutions():
    gen = torch.Generator().manual_seed(0)
    mask = torch.rand(2, 8, 8, 8, generator=gen) < 0.2
    dense_in = torch.randn(2, 5, 8, 8, 8, generator=gen) * mask.unsqueeze(1)
    sv = SparseVoxels.from_dense(dense_in, mask)
    up = torch.nn.ConvTranspose3d(5, 3, 6, 2, 2)
    out = upconv_children(sv, up.weight, up.bias)
    want = up(dense_in).permute(0, 2, 3, 4, 1)
    s = out.sites
    torch.testing.assert_close(out.features, want[s[:, 0], s[:, 1], s[:, 2], s[:, 3]], atol=1e-5, rtol=1e-5)
    conv = torch.nn.Conv3d(5, 4, 3, padding=1, bias=False)
    got = submanifold_conv3(sv, conv.weight)
    want = conv(dense_in).permute(0, 2, 3, 4, 1)[mask]
    torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)


def _network(decoder: str):
    model = build_model(tiny_config(decoder=decoder), seed=0).eval()
    return model


@pytest.mark.parametrize(("batch", "grid", "parents"), [(1, 32, 188), (2, 16, 900), (1, 4, 64)])
def test_children_neighbours_found_on_the_parent_grid_equal_those_found_on_their_own(batch, grid, parents):
    # Random unique parents (a full grid at 4^3: every neighbour present), sorted as nonzero() gives them.
    torch.manual_seed(grid)
    flat = torch.randperm(batch * grid ** 3)[:parents].sort().values
    sites = torch.stack((flat // grid ** 3, flat // grid ** 2 % grid, flat // grid % grid, flat % grid), dim=1)
    expected = neighbour_table(children_sites(sites), batch, 2 * grid)
    assert torch.equal(children_neighbour_table(sites, batch, grid), expected)
    # Some children lack a neighbour (the zero row) and some have one, unless the grid is full.
    assert (expected == 8 * parents).any() and (expected < 8 * parents).any()


def test_empty_coarse_prediction_costs_nothing_deeper():
    model = _network("sparse")
    # Force every level-1 feature to exactly 1 and the head to a negative weight: p = sigmoid(-32) everywhere.
    model.decoder.deconv2.conv_bn.weight.data.zero_()
    model.decoder.deconv2.conv_bn.bias.data.fill_(1.0)
    model.decoder.heads[0].weight.data.fill_(-1.0)
    left, right = images()
    out = model.infer(left, right, max_level=4)
    assert out.active_voxels == (512, 0, 0, 0)
    assert out.macs["decoder_l1"] > 0
    assert out.macs["decoder_l2"] == out.macs["decoder_l3"] == out.macs["decoder_l4"] == 0
    assert all(torch.all(p == 0) for p in out.probabilities[1:])
    dense = _network("dense").infer(left, right)
    assert dense.macs["decoder_l4"] > 0 and dense.active_voxels[3] == 64 ** 3


@pytest.mark.parametrize("decoder", ["dense", "sparse"])
def test_max_level_stops_the_decoder(decoder):
    model = _network(decoder)
    calls: list[str] = []
    for name in ("deconv3", "deconv4", "deconv5", "heads"):
        for sub_name, sub in getattr(model.decoder, name).named_modules():
            sub.register_forward_hook(lambda m, i, o, n=f"{name}.{sub_name}": calls.append(n))
    left, right = images()
    out = model.infer(left, right, max_level=2)
    assert [p.shape[-1] for p in out.probabilities] == [8, 16]
    assert out.level == 2 and len(out.active_voxels) == 2
    assert "decoder_l3" not in out.macs and "decoder_l4" not in out.macs
    assert "decoder_l3" not in out.stage_ms and "decoder_l4" not in out.stage_ms
    assert not any(c.startswith(("deconv4", "deconv5", "heads.2")) for c in calls)
    full = model.infer(left, right, max_level=4)
    assert full.total_macs > out.total_macs
    torch.testing.assert_close(full.probabilities[1], out.probabilities[1])


def test_straight_decoder_only_has_the_finest_level():
    model = _network("straight")
    left, right = images()
    out = model.infer(left, right)
    assert len(out.probabilities) == 1 and out.probabilities[0].shape == (1, 64, 64, 64)
    with pytest.raises(ValueError, match="max_level=4"):
        model.infer(left, right, max_level=2)


def test_sparse_network_with_ground_truth_masks_backpropagates():
    model = build_model(tiny_config(decoder="sparse"), seed=0).train()
    left, right = images(batch=2)
    masks = _surface_masks(2, seed=7)
    out = model(left, right, masks=masks)
    sum(p.sum() for p in out.probabilities).backward()
    assert model.decoder.deconv5.weight.grad is not None
    assert model.features.firstconv[0].conv[0].weight.grad.abs().sum() > 0
    assert out.active_voxels[1:] == tuple(8 * int(m.sum()) for m in masks)
    sink_total = MacSink()
    sink_total.macs.update(out.macs)
    assert sink_total.total == out.total_macs


def test_optimize_for_inference_keeps_outputs_and_macs():
    model = _network("dense")
    randomise_batchnorm(model, seed=4)
    left, right = images()
    before = model.infer(left, right)
    model.optimize_for_inference()
    after = model.infer(left, right)
    assert after.macs == before.macs
    for a, b in zip(after.probabilities, before.probabilities, strict=True):
        assert (a - b).abs().max().item() < 1e-5
    model.train()
    with pytest.raises(RuntimeError, match="cannot train"):
        model(left, right)


def test_sparse_macs_count_active_sites_times_gathered_taps():
    dec = _decoder(2).eval()
    masks = _surface_masks(1, seed=9)
    sink = MacSink()
    with torch.no_grad():
        _, active = dec(torch.rand(1, 128), 4, masks, sink=sink)
    n1, n2, n3 = (int(m.sum()) for m in masks)
    # level l+1: transposed conv over the N_l parents (27 neighbour taps -> 8 children), 3x3x3 conv and 1x1 head
    # at the 8 N_l children.
    assert sink.macs["decoder_l2"] == n1 * 27 * 32 * 8 * 16 + 8 * n1 * (27 * 16 * 16 + 16)
    assert sink.macs["decoder_l3"] == n2 * 27 * 16 * 8 * 8 + 8 * n2 * (27 * 8 * 8 + 8)
    assert sink.macs["decoder_l4"] == n3 * 27 * 8 * 8 * 1
    assert active == (512, 8 * n1, 8 * n2, 8 * n3)


def test_network_output_converts_to_an_occupancy_pyramid():
    model = _network("dense")
    left, right = images()
    out = model.infer(left, right, max_level=3)
    pyr = out.pyramid(model.config.grid())
    assert pyr.max_level == 3 and pyr.probability(3).shape == (32, 32, 32)
    assert pyr.spec == model.config.grid()


def test_union_gating_also_decodes_below_falsely_predicted_voxels():
    dec = _decoder(2).eval()
    masks = _surface_masks(1, seed=6)
    latent = torch.rand(1, 128, generator=torch.Generator().manual_seed(7))
    with torch.no_grad():
        gt_only, _ = dec(latent, 4, masks)
        dec.threshold = float(gt_only[0].median())  # an untrained decoder: call half of level 1 occupied
        dec.union_with_predictions = True
        union, _ = dec(latent, 4, masks)
        union_dense = dec.decode_masked_dense(latent, 4, masks)
    own = gt_only[0][0] >= dec.threshold
    false_parents = own & ~masks[0][0]
    assert false_parents.any(), "the random decoder should predict some voxel the ground truth leaves empty"
    children = false_parents.repeat_interleave(2, 0).repeat_interleave(2, 1).repeat_interleave(2, 2)
    assert (gt_only[1][0][children] == 0).all()  # ground-truth gating never computes them
    assert (union[1][0][children] > 0).all()  # union gating does, so training can push them to empty
    for a, b in zip(union, union_dense, strict=True):
        assert (a - b).abs().max().item() < 1e-5


def test_front_end_then_forward_from_volume_equals_forward():
    # Training with a frozen front end decodes cached cost volumes; they must give what the whole network gives.
    model = build_model(tiny_config(decoder="sparse"), seed=0).eval()
    randomise_batchnorm(model)
    left, right = images(2)
    with torch.inference_mode():
        whole = model(left, right)
        split = model.forward_from_volume(model.front_end(left, right))
    for a, b in zip(whole.probabilities, split.probabilities, strict=True):
        assert torch.equal(a, b)
    assert split.macs.keys() == {"encoder", "decoder_l1", "decoder_l2", "decoder_l3", "decoder_l4"}
    assert all(split.macs[k] == whole.macs[k] for k in split.macs)
    with pytest.raises(ValueError, match="cost volume of shape"):
        model.forward_from_volume(torch.zeros(1, 3, 8, 8))
