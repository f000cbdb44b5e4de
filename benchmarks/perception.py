"""Perception cost per backend and octree level: prints markdown tables.

For each backend (oracle, sgbm, and for each network preset of `--models` (default: the paper's `sim` and simnav's
`lifted`) the dense and the sparse decoder) and each max level it
renders frames along a drive through a world and times `Perceiver.infer`: median wall ms and the executed MACs.
Every backend runs on a frame before the next frame is taken, and the network's ms are also given as a multiple of
the SGBM pipeline's: the median over frames of the two backends' ms on the same frame, measured back to back, so
that the load of a shared host cancels. Then the decoder alone, dense against sparse, the median ms of each stage
of the sparse networks at full depth, and the peak resident memory of the process.

The network runs with the checkpoint `--checkpoint PRESET=PATH` gives it, else the shipped checkpoint when one
exists (its weights decide the sparse decoder's occupancy, hence its cost), else with random weights (stated in
the output). A network with `sgbm_evidence` runs SGBM inside its call (the `perception.sgbm` settings): its ms
include it.

    python benchmarks/perception.py            # 12 frames per configuration
    python benchmarks/perception.py --quick    # 4 frames
    python benchmarks/perception.py --models lifted-sgbm-rows --frames 40 --levels 4   # more frames, full depth
    python benchmarks/perception.py --models lifted-sgbm-rows --frames 40 --levels 4 --feature-precision bfloat16
    python benchmarks/perception.py --models lifted
    python benchmarks/perception.py --models lifted lifted-sgbm --checkpoint lifted-sgbm=RUN/cand.pt
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load, machine, markdown_table  # noqa: E402

from simnav.config import format_override, load_config  # noqa: E402
from simnav.perception.network_backend import SHIPPED_CHECKPOINTS, StereoVoxelNetPerceiver, shipped_checkpoint  # noqa: E402
from simnav.perception.oracle import OraclePerceiver  # noqa: E402
from simnav.perception.sgbm import SgbmPerceiver  # noqa: E402
from simnav.perception.stereovoxelnet import build_model, load_checkpoint, load_model_config  # noqa: E402
from simnav.sim.scene import open_scene  # noqa: E402
from simnav.types import Pose2D  # noqa: E402


def frames_along_a_drive(world: str, n: int) -> list:
    """Render `n` frames from poses spread between the world's start and goal."""
    cfg = load_config()
    frames = []
    with open_scene(world, cfg) as scene:
        spec = scene.world.spec
        start, goal = np.array([spec.start.x_m, spec.start.y_m]), np.array(spec.goal_xy)
        for t in np.linspace(0.0, 0.35, n):
            xy = start + t * (goal - start)
            yaw = float(np.arctan2(*(goal - start)[::-1]))
            scene.robot.reset(Pose2D(float(xy[0]), float(xy[1]), yaw))
            frames.append(scene.render())
    return frames


def network(preset: str, decoder: str, cfg, checkpoint: Path | None = None,
            feature_precision: str = "float32") -> tuple[StereoVoxelNetPerceiver, str]:
    """The preset's perceiver with `checkpoint`, else its shipped one, else random weights; and what it runs."""
    model_cfg = load_model_config(preset, [format_override("decoder", decoder)])
    path = checkpoint or (shipped_checkpoint(preset) if preset in SHIPPED_CHECKPOINTS else None)
    if path is not None and path.is_file():
        model = load_checkpoint(path, cfg.camera.model(), model_cfg).model
        weights = f"checkpoint {path.name}" if checkpoint else f"shipped checkpoint {path.name}"
    else:
        model = build_model(model_cfg)
        weights = "random weights (no shipped checkpoint yet)"
    # The paper network runs in float32 only.
    precision = feature_precision if model_cfg.architecture == "lifted" else "float32"
    return StereoVoxelNetPerceiver(model, cfg.occupancy.grid(), cfg.perception.sgbm, precision), weights


def add_network_arguments(parser: argparse.ArgumentParser, default_models: list[str]) -> None:
    """--models (presets, each with its shipped checkpoint) and --checkpoints PRESET=CKPT (weights of your own)."""
    parser.add_argument("--models", nargs="+", default=default_models,
                        help="network presets (each runs its shipped checkpoint)")
    parser.add_argument("--checkpoints", nargs="+", default=[], metavar="PRESET=CKPT",
                        help="networks of a preset with a checkpoint of your own, beside the shipped ones")


def scored_backends(parser: argparse.ArgumentParser, args: argparse.Namespace, cfg) -> dict:
    """The oracle, SGBM and the networks `add_network_arguments` named, by label (sparse decoders).

    A network with a checkpoint of its own is labelled by the checkpoint's folder and file name, so two candidates
    named cand.pt stay apart. A --checkpoints item that is not PRESET=CKPT with an existing file is a usage error.
    """
    grid = cfg.occupancy.grid()
    backends = {"oracle": OraclePerceiver(grid), "sgbm": SgbmPerceiver(grid, cfg.perception.sgbm)}
    for preset in args.models:
        backends[f"stereovoxelnet {preset}"] = network(preset, "sparse", cfg)[0]
    for item in args.checkpoints:
        preset, sep, path = item.partition("=")
        if not sep or not Path(path).is_file():
            parser.error(f"--checkpoints {item!r}: expected PRESET=CKPT with an existing checkpoint file")
        label = f"stereovoxelnet {preset} ({Path(path).resolve().parent.name}/{Path(path).name})"
        backends[label] = network(preset, "sparse", cfg, Path(path))[0]
    return backends


def time_round_robin(backends: dict, frames: list, level: int) -> dict[str, tuple[list, list, list]]:
    """Per backend: wall ms, MACs and stage ms of each frame, every backend run on a frame before the next frame.

    Back-to-back runs on the same frame see the same host load, so a per-frame ratio of two backends cancels the
    load drifts of a shared machine that a ratio of separately measured medians keeps.
    """
    for perceiver in backends.values():
        perceiver.infer(frames[0], level)  # warm-up: first calls allocate and pick kernels
    out: dict[str, tuple[list[float], list[float], list[float]]] = {name: ([], [], []) for name in backends}
    for frame in frames:
        for name, perceiver in backends.items():
            t0 = time.perf_counter()
            _, record = perceiver.infer(frame, level)
            times, macs, stages = out[name]
            times.append((time.perf_counter() - t0) * 1e3)
            macs.append(record.macs)
            stages.append(dict(record.stage_ms))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4 frames per configuration")
    parser.add_argument("--frames", type=int, default=12, help="frames per configuration (default 12)")
    parser.add_argument("--levels", type=int, nargs="+", default=[1, 2, 3, 4], choices=[1, 2, 3, 4],
                        help="max levels to time (default all)")
    parser.add_argument("--world", default="random:cluttered:1")
    parser.add_argument("--models", nargs="+", default=["sim", "lifted"],
                        help="network presets, each with its shipped checkpoint (configs/models/NAME.yaml)")
    parser.add_argument("--feature-precision", choices=["float32", "bfloat16"], default="float32",
                        help="precision of the lifted networks' feature convs (perception.feature_precision)")
    parser.add_argument("--checkpoint", action="append", default=[], metavar="PRESET=PATH",
                        help="weights for a preset (repeatable), e.g. one that ships no checkpoint")
    args = parser.parse_args()
    checkpoints = dict(item.split("=", 1) for item in args.checkpoint if "=" in item)
    if len(checkpoints) != len(args.checkpoint) or any(not Path(p).is_file() for p in checkpoints.values()):
        parser.error("--checkpoint takes PRESET=PATH with an existing checkpoint file")
    if args.frames < 1:
        parser.error(f"--frames must be at least 1, got {args.frames}")
    n = 4 if args.quick else args.frames
    cfg = load_config()
    torch.set_num_threads(cfg.perception.threads)
    frames = frames_along_a_drive(args.world, n)
    grid = cfg.occupancy.grid()
    backends = {"oracle": OraclePerceiver(grid), "sgbm": SgbmPerceiver(grid, cfg.perception.sgbm)}
    weights = []
    for preset in args.models:
        for decoder in ("dense", "sparse"):
            path = Path(checkpoints[preset]) if preset in checkpoints else None
            perceiver, what = network(preset, decoder, cfg, path, args.feature_precision)
            backends[f"stereovoxelnet {preset} ({decoder})"] = perceiver
        weights.append(f"{preset}: {what}")

    rows, decoder_rows, stage_rows = [], [], []
    for level in sorted(set(args.levels)):
        measured = time_round_robin(backends, frames, level)
        sgbm_times = measured["sgbm"][0]
        for name, (times, macs, stages) in measured.items():
            ratio = ""
            if name.startswith("stereo"):
                ratio = f"{statistics.median(t / s for t, s in zip(times, sgbm_times, strict=True)):.2f}x"
                decoder_ms = [sum(v for k, v in st.items() if k.startswith("decoder")) for st in stages]
                decoder_rows.append((name, level, f"{statistics.median(decoder_ms):.2f}"))
                if level == max(args.levels) and name.endswith("(sparse)"):
                    stage_rows.append((name, {k: statistics.median(st[k] for st in stages) for k in stages[0]}))
            rows.append((name, level, f"{statistics.median(times):.1f}", f"{np.mean(macs) / 1e9:.3f}", ratio))
    order = list(backends)
    rows.sort(key=lambda row: (order.index(row[0]), row[1]))
    decoder_rows.sort(key=lambda row: (order.index(row[0]), row[1]))
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    print(f"machine: {machine()}; {load()}")
    print(f"camera {cfg.camera.width_px}x{cfg.camera.height_px}, ROI {grid.n_voxels}^3 x {grid.voxel_size_m} m, "
          f"world {args.world}, {n} frames per row; torch threads {torch.get_num_threads()}; feature convs in "
          f"{args.feature_precision}; network weights: "
          f"{'; '.join(weights)}\n")
    print(markdown_table(("backend", "max level", "median ms", "GMACs", "network / SGBM ms"), rows))
    print()
    print(markdown_table(("decoder", "max level", "decoder median ms"), decoder_rows))
    # Columns: the stages of every network (`ComputeRecord.stage_ms`) as first met, blank where a network has none.
    columns = list(dict.fromkeys(k for _, medians in stage_rows for k in medians))
    print(f"\nWhere the sparse networks' time goes at max level {max(args.levels)}, median ms per stage:\n")
    print(markdown_table(("network", *columns), [(name, *(f"{medians[k]:.1f}" if k in medians else ""
                                                            for k in columns)) for name, medians in stage_rows]))
    print(f"\npeak resident memory of this process: {peak_mb:.0f} MB")


if __name__ == "__main__":
    main()
