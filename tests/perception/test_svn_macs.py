import dataclasses
import json

import pytest
import torch
from svn_helpers import images, tiny_config

thop = pytest.importorskip("thop")

from simnav.perception.stereovoxelnet import build_model, load_model_config  # noqa: E402
from simnav.perception.stereovoxelnet.macs import count_parameters, module_macs  # noqa: E402
from simnav.perception.stereovoxelnet.model_info import format_model_info, model_info  # noqa: E402


def _zero(m, x, y):
    m.total_ops += 0


def test_executed_mac_counter_matches_thop_on_dense_conv_and_linear_layers():
    model = build_model(tiny_config(decoder="dense"), seed=0).eval()
    model.cost_volume.impl = "per_plane"  # thop only sees module calls
    left, right = images()
    with torch.no_grad():
        ours = model(left, right)
    # thop with BN, activations and transposed convs zeroed = plain conv + linear MACs, its own formula.
    ignore = {t: _zero for t in (torch.nn.BatchNorm2d, torch.nn.BatchNorm3d, torch.nn.ReLU, torch.nn.ReLU6,
                                 torch.nn.ConvTranspose3d)}
    with torch.no_grad():
        thop_conv_linear, _ = thop.profile(model, inputs=(left, right), custom_ops=ignore, verbose=False)
    convt = sum(_convt_macs(model, left, right))
    assert ours.total_macs - convt == pytest.approx(thop_conv_linear, rel=1e-9)


def _convt_macs(model, left, right):
    seen: list[int] = []
    handles = [m.register_forward_hook(lambda m, i, o: seen.append(module_macs(m, i[0], o)))
               for m in model.modules() if isinstance(m, torch.nn.ConvTranspose3d)]
    with torch.no_grad():
        model(left, right)
    for h in handles:
        h.remove()
    return seen


def test_transposed_conv_is_counted_on_the_input_side():
    up = torch.nn.ConvTranspose3d(16, 8, 6, 2, 1, bias=False)
    x = torch.zeros(1, 16, 16, 16, 16)
    y = up(x)
    assert module_macs(up, x, y) == 16 ** 3 * 16 * 8 * 6 ** 3  # each input voxel x out channel x tap
    assert y.shape[-1] == 34


def test_paper_preset_reproduces_published_size_and_thop_macs():
    cfg = load_model_config("paper-drivingstereo")
    info = model_info(cfg)
    # Upstream's 5,407,891 includes an unused Conv2d(64, 64, 1) (4,160 parameters) that we do not build.
    assert info["params"]["total"] == pytest.approx(5.408e6, rel=0.01)
    assert info["params"]["total"] == 5_407_891 - 4_160
    assert info["thop_macs"]["total"] == pytest.approx(17.9e9, rel=0.05)
    # conv/linear only (the per-plane reference would give 14.24 G; the batched cost volume adds its padding).
    assert info["macs"]["total"] == pytest.approx(14.24e9, rel=0.03)
    assert info["d_vox"] == [4, 5, 6, 7, 8, 9, 11, 13, 16, 21, 30]
    assert set(info["macs"]["decoder_levels"]) == {"decoder_l1", "decoder_l2", "decoder_l3", "decoder_l4"}
    json.dumps(info)  # JSON-friendly for `simnav model-info --json`
    text = format_model_info(info)
    assert "D_vox: [4, 5, 6, 7, 8, 9, 11, 13, 16, 21, 30]" in text and "5,403,731" in text
    straight = build_model(dataclasses.replace(cfg, decoder="straight"))
    assert count_parameters(straight) == 5_407_835 - 4_160
