"""Model size and cost of a model config: parameters and MACs per stage and per decoder level, and D_vox.

`model_info(config)` runs one forward pass at the preset's input size (random weights, batch 1) with the decoder
decoding every level densely, and counts MACs two ways: ours (executed conv/linear MACs, see
simnav.perception.stereovoxelnet.macs) and thop's (adds BN/ReLU, counts transposed convs on the output side;
thop sees the reference per-plane cost volume). A sparse decoder's executed MACs depend on the occupancy, so
they are not a property of the config; its dense figures here are the no-pruning equivalent.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

import torch

from simnav.config import to_dict
from simnav.perception.stereovoxelnet.disparities import plane_disparities
from simnav.perception.stereovoxelnet.macs import count_parameters
from simnav.perception.stereovoxelnet.model_config import StereoVoxelNetConfig
from simnav.perception.stereovoxelnet.network import STAGES, build_model

log = logging.getLogger(__name__)

_PARAM_STAGES = {"features": ("features", "reduction"), "cost_volume": ("cost_volume",),
                 "encoder": ("encoder",), "decoder": ("decoder",)}
_LIFTED_PARAM_STAGES = {"features": ("features",), "lifting": ("embed3", "sgbm_evidence3"),
                        "decoder": ("level1", "head1", "level2", "head2", "fine_lift3", "level3", "embed4",
                                    "sgbm_evidence4", "level4")}
# thop's per-module report -> our stages; decoder children -> levels.
_THOP_STAGES = {"features": ("features", "reduction"), "cost_volume": ("cost_volume",), "encoder": ("encoder",)}
_THOP_LEVELS = {"decoder_l1": ("deconv1", "deconv2", "heads.0"), "decoder_l2": ("deconv3", "heads.1"),
                "decoder_l3": ("deconv4", "heads.2"), "decoder_l4": ("deconv5",)}


def _thop_breakdown(model: torch.nn.Module, inputs: tuple[torch.Tensor, ...]) -> dict[str, Any] | None:
    try:
        import thop  # noqa: PLC0415 - optional (dev/test) dependency
    except ImportError:
        log.info("thop is not installed; model-info reports our MAC count only")
        return None
    with torch.no_grad():
        total, _, layers = thop.profile(model, inputs=inputs, verbose=False, ret_layer_info=True)
    def ops(name: str, table: dict[str, Any]) -> float:
        head, _, rest = name.partition(".")
        entry = table[head]
        return float(entry[0]) if not rest else ops(rest, entry[2])
    stages = {k: sum(ops(n, layers) for n in names) for k, names in _THOP_STAGES.items()}
    dec = layers["decoder"][2]
    levels = {k: sum(ops(n, dec) for n in names if n.partition(".")[0] in dec) for k, names in _THOP_LEVELS.items()}
    return {"total": float(total), "per_stage": {**stages, **levels}}


def model_info(config: StereoVoxelNetConfig, use_thop: bool = True) -> dict[str, Any]:
    """Parameters, MACs per stage and per decoder level at the config's input size, and the disparity planes.

    Args:
        config: the model config (a preset).
        use_thop: also count with thop (needs the thop package; about as slow as one eager forward).

    Returns:
        A JSON-friendly dict: config, input_shape, planes, d_vox, params {total, per_stage}, macs {convention,
        total, per_stage, decoder_levels}, thop_macs {convention, total, per_stage} or None.
    """
    if config.architecture == "lifted":
        return _lifted_info(config)
    planes = plane_disparities(config)
    dense_cfg = dataclasses.replace(config, decoder="straight" if config.decoder == "straight" else "dense")
    model = build_model(dense_cfg, seed=0).eval()
    shape = (1, 3, config.input_height_px, config.input_width_px)
    image = torch.zeros(shape)
    with torch.inference_mode():
        out = model(image, image)
    params = {k: sum(count_parameters(getattr(model, n)) for n in names) for k, names in _PARAM_STAGES.items()}
    per_stage = {k: int(out.macs[k]) for k in STAGES if k in out.macs}
    thop_info = None
    if use_thop:
        model.cost_volume.impl = "per_plane"
        if dense_cfg.channels_last:
            model = build_model(dataclasses.replace(dense_cfg, channels_last=False), seed=0).eval()
            model.cost_volume.impl = "per_plane"
        thop_info = _thop_breakdown(model, (image, image))
    return {
        "config": to_dict(config),
        "input_shape": list(shape[1:]),
        "planes": list(planes),
        "d_vox": [j for j in planes if j] if config.cost_volume == "voxel" else None,
        "params": {"total": count_parameters(model), "per_stage": params},
        "macs": {
            "convention": "executed conv/linear MACs (transposed conv on the input side; no BN/ReLU); "
                          "batched cost volume incl. its zero padding; decoder dense at every level",
            "total": int(sum(per_stage.values())),
            "per_stage": per_stage,
            "decoder_levels": {k: v for k, v in per_stage.items() if k.startswith("decoder_")},
        },
        "thop_macs": None if thop_info is None else {
            "convention": "thop 0.1.1 profile: conv/linear plus BN and ReLU, transposed conv on the output side, "
                          "per-plane reference cost volume",
            **thop_info,
        },
    }


def _lifted_info(config: StereoVoxelNetConfig) -> dict[str, Any]:
    """`model_info` of the lifted architecture: its dense mode decodes every voxel in view at every level.

    The sparse levels' executed MACs depend on what the network sees, so the dense figures are the no-pruning
    bound (every 32^3 voxel, and every 64^3 voxel below a 32^3 voxel in view). thop does not see the sampling,
    so only our count is given; it includes the bilinear taps and correlation products of the lifting.
    """
    model = build_model(dataclasses.replace(config, decoder="dense"), seed=0).eval()
    shape = (1, 3, config.input_height_px, config.input_width_px)
    image = torch.zeros(shape)
    # With SGBM evidence the binning is charged per pixel whatever the disparities are.
    evidence = config.sgbm_rig()
    disparity = torch.zeros(1, evidence.height_px, evidence.width_px) if config.sgbm_evidence else None
    with torch.inference_mode():
        out = model(image, image, disparity=disparity)
    params = {k: sum(count_parameters(getattr(model, n)) for n in names if getattr(model, n) is not None)
              for k, names in _LIFTED_PARAM_STAGES.items()}
    per_stage = {k: int(v) for k, v in out.macs.items()}
    return {
        "config": to_dict(config),
        "input_shape": list(shape[1:]),
        "planes": [],
        "d_vox": None,
        "lifting": {"voxels_in_view_32": int(model.index3.numel()), "depth_samples": config.lift_samples,
                    "groups": config.lift_groups},
        "params": {"total": count_parameters(model), "per_stage": params},
        "macs": {
            "convention": "executed conv/linear MACs (sparse levels: gathered rows x taps x channels; no BN/ReLU) "
                          "plus 4 per bilinear sample and channel and 1 per correlation product; decoder dense "
                          "over the voxels in view",
            "total": int(sum(per_stage.values())),
            "per_stage": per_stage,
            "decoder_levels": {k: v for k, v in per_stage.items() if k.startswith("decoder_")},
        },
        "thop_macs": None,
    }


def format_model_info(info: dict[str, Any]) -> str:
    """A readable table of `model_info`'s result."""
    cfg = info["config"]
    thop_stage = (info["thop_macs"] or {}).get("per_stage", {})
    roi = (f"camera fx {cfg['fx_px']} px, baseline {cfg['baseline_m']} m; ROI {cfg['n_voxels']}^3 x "
           f"{cfg['voxel_size_m']} m from ({cfg['x_min_m']}, {cfg['y_min_m']}, {cfg['z_min_m']}) m")
    if cfg.get("architecture") == "lifted":
        lift = info["lifting"]
        lines = [f"StereoVoxelNet, lifted (simnav's design)  input {'x'.join(map(str, info['input_shape']))}  "
                 f"decoder {cfg['decoder']}", roi,
                 f"lifting: {lift['voxels_in_view_32']} voxels of 32^3 in view, {lift['depth_samples']} depth "
                 f"samples per voxel, {lift['groups']}-group correlation"]
    else:
        lines = [f"StereoVoxelNet, paper  input {'x'.join(map(str, info['input_shape']))}  cost volume "
                 f"{cfg['cost_volume']} ({len(info['planes'])} planes)  decoder {cfg['decoder']}", roi,
                 f"planes (feature px): {info['planes']}"]
    if info["d_vox"] is not None:
        lines.append(f"D_vox: {info['d_vox']} (+ the 0 plane)")
    lines += ["", f"{'stage':<14}{'params':>12}{'MACs (ours)':>16}{'MACs (thop)':>16}", "-" * 58]
    pstage = info["params"]["per_stage"]
    for stage, macs in info["macs"]["per_stage"].items():
        p = pstage.get(stage)
        p_txt = f"{p:,}" if p is not None else ""
        t = thop_stage.get(stage)
        lines.append(f"{stage:<14}{p_txt:>12}{macs / 1e9:>14.3f} G{(f'{t / 1e9:.3f} G' if t is not None else '-'):>16}")
    lines.append(f"{'decoder (all)':<14}{pstage['decoder']:>12,}")
    lines.append("-" * 58)
    total_thop = info["thop_macs"]["total"] / 1e9 if info["thop_macs"] else None
    lines.append(f"{'total':<14}{info['params']['total']:>12,}{info['macs']['total'] / 1e9:>14.3f} G"
                 f"{(f'{total_thop:.3f} G' if total_thop is not None else '-'):>16}")
    lines += ["", f"ours: {info['macs']['convention']}"]
    if info["thop_macs"]:
        lines.append(f"thop: {info['thop_macs']['convention']}")
    return "\n".join(lines)
