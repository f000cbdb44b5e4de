"""What narrower lifted networks would cost: the forward pass of model-config variants on the same sites.

Before training a variant it helps to know what it would save. This times `LiftedStereoNet.forward` of each
variant of the default network (`--variant KEY=VALUE[,KEY=VALUE...]`, model-config fields, repeatable) on frames
along a drive, every variant on a frame before the next frame is taken. The variants run with random weights, so
their own predictions would open almost no sparse sites: every variant is gated instead by the shipped network's
own occupancy of that frame (levels 1-3 as masks), so each decodes the sites the trained network decodes, and the
sparse levels cost what they will. SGBM's evidence is computed once per frame and given to every variant; the
input preprocessing and SGBM itself are the same for all and are not timed. Prints the median ms of the forward
and of each stage, with the machine and its load.

    python benchmarks/lifted_variants.py --variant quarter_channels=16 --variant lift_samples=3 \\
        --variant quarter_channels=16,lift_samples=3 --variant level3_half_lift=false
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

import torch
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load, machine, markdown_table  # noqa: E402
from perception import frames_along_a_drive, network  # noqa: E402

from simnav.config import load_config  # noqa: E402
from simnav.perception.network_backend import prepare_pair  # noqa: E402
from simnav.perception.stereovoxelnet import build_model  # noqa: E402
from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher  # noqa: E402

PRESET = "lifted-sgbm-rows"
STAGES = ("features", "lifting", "decoder_l1", "decoder_l2", "decoder_l3", "decoder_l4")


def parse_variant(text: str) -> dict[str, object]:
    """"k=v,k=v" -> {k: v} with YAML scalars (16, false, 0.5)."""
    pairs = [item.split("=", 1) for item in text.split(",")]
    if any(len(p) != 2 or not p[0] for p in pairs):
        raise ValueError(f"a variant is KEY=VALUE[,KEY=VALUE...], got {text!r}")
    return {k.strip(): yaml.safe_load(v) for k, v in pairs}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", action="append", default=[], help="model-config changes, e.g. quarter_channels=16")
    parser.add_argument("--frames", type=int, default=10, help="frames along the drive (default 10)")
    parser.add_argument("--repeats", type=int, default=4, help="passes over the frames (default 4)")
    parser.add_argument("--world", default="random:cluttered:1")
    args = parser.parse_args()
    try:
        changes = [parse_variant(v) for v in args.variant]
    except ValueError as exc:
        parser.error(str(exc))
    cfg = load_config()
    torch.set_num_threads(cfg.perception.threads)
    perceiver, weights = network(PRESET, "sparse", cfg)
    shipped = perceiver.model
    fields = {f.name for f in dataclasses.fields(shipped.config)}
    unknown = sorted({k for c in changes for k in c} - fields)
    if unknown:
        parser.error(f"unknown model-config fields {', '.join(unknown)}")
    variants = {f"{PRESET} ({weights})": shipped}
    for change in changes:
        try:
            config = dataclasses.replace(shipped.config, **change)
        except (TypeError, ValueError) as exc:
            parser.error(f"variant {change}: {exc}")
        variants[", ".join(f"{k}={v}" for k, v in change.items())] = build_model(config).eval().optimize_for_inference()
    evidence = EvidenceMatcher(shipped.config, cfg.perception.sgbm)
    inputs = []
    with torch.inference_mode():
        for frame in frames_along_a_drive(args.world, args.frames):
            left, right = prepare_pair(frame.left_rgb, frame.right_rgb, shipped.config)
            disparity = torch.from_numpy(evidence(frame.left_rgb, frame.right_rgb))[None]
            out = shipped.infer(left, right, disparity=disparity)
            masks = [p > shipped.config.threshold for p in out.probabilities[:3]]
            inputs.append((left, right, disparity, masks, out.active_voxels))
        for model in variants.values():  # first calls allocate and pick kernels: untimed
            model(*inputs[0][:2], masks=inputs[0][3], disparity=inputs[0][2])
        times: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        for _ in range(args.repeats):
            for left, right, disparity, masks, _active in inputs:
                for name, model in variants.items():
                    t0 = time.perf_counter()
                    out = model(left, right, masks=masks, disparity=disparity)
                    times[name]["forward"].append((time.perf_counter() - t0) * 1e3)
                    for stage, ms in out.stage_ms.items():
                        times[name][stage].append(ms)
    active = [statistics.median(a[4][level] for a in inputs) for level in range(4)]
    print(machine())
    print(load())
    print(f"\nworld {args.world}, {args.frames} frames x {args.repeats}; sites of the shipped network per level "
          f"(median): {', '.join(str(int(a)) for a in active)}; variants with random weights, gated by those sites\n")
    base = times[next(iter(variants))]["forward"]
    # The median of each call's ratio to the shipped network's call on the same frame, timed beside it.
    rows = [(name, *(f"{statistics.median(times[name][c]):.1f}" for c in ("forward", *STAGES)),
             f"{statistics.median(t / b for t, b in zip(times[name]['forward'], base, strict=True)):.2f}")
            for name in variants]
    print(markdown_table(("variant", "forward ms", *STAGES, "forward / shipped"), rows))


if __name__ == "__main__":
    main()
