"""The `simnav` command line. Each command is a thin wrapper over a library function that tests call directly.

Errors a user can fix (bad config, missing world, pose in an obstacle...) print one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from simnav.config import SimnavConfig, format_override, load_config
from simnav.errors import SimnavError
from simnav.io import check_output_dir
from simnav.types import Pose2D


class UsageError(SimnavError):
    """A command-line argument is malformed."""


def parse_pose(text: str) -> Pose2D:
    """Parse `x,y,yaw` (metres, metres, radians) into a Pose2D; yaw may be left out."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (2, 3):
        raise UsageError(f"--pose {text!r}: expected x,y or x,y,yaw in metres and radians, e.g. --pose 1.0,2.0,0.5")
    return Pose2D(*values)


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """The options every command shares: presets, overrides and the seed."""
    parser.add_argument("--config", action="append", default=[], metavar="YAML",
                        help="a YAML preset over the defaults; repeat to stack (later ones win)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                        help="override one config value, e.g. --set camera.width_px=320; repeatable")
    parser.add_argument("--seed", type=int, default=None, help="seed of every random stream (default: config seed)")


def resolve_config(args: argparse.Namespace) -> SimnavConfig:
    """Defaults, then --config files, then --set overrides, then --seed."""
    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(format_override("seed", args.seed))
    return load_config(SimnavConfig, [Path(p) for p in args.config], overrides)


def check_workers(workers: int) -> None:
    """Refuse a worker count below one."""
    if workers < 1:
        raise UsageError(f"--workers {workers}: use at least 1 worker process")


def cmd_render(args: argparse.Namespace) -> int:
    """Render a world through the robot's eyes."""
    from simnav.trials.snapshot import render_snapshot

    cfg = resolve_config(args)
    check_output_dir(args.out)
    pose = parse_pose(args.pose) if args.pose else None
    paths, perceived = render_snapshot(args.world, Path(args.out), cfg, pose, args.perception)
    for p in perceived:
        finest = p.metrics[-1]
        cd = f"{finest.chamfer.value_m2:.2f} m^2" if finest.chamfer.defined else "undefined (an empty cloud)"
        print(f"{p.backend}: IoU " + "/".join(f"{m.iou:.2f}" for m in p.metrics) + f" (8^3..64^3), 64^3 CD {cd}, "
              f"{finest.pred_occupied} of {finest.gt_occupied} voxels, {p.milliseconds:.0f} ms (first call)")
    print(f"wrote {len(paths)} files to {args.out}: " + ", ".join(p.name for p in paths))
    return 0


def default_trial_dir(world: str, backend: str, seed: int) -> Path:
    """results/trials/<world>_<backend>_seed<N>, with characters unsafe in folder names replaced."""
    def safe(text: str) -> str:
        return "".join(c if c.isalnum() or c in "-_." else "-" for c in text.replace(":", "-"))

    return Path("results") / "trials" / f"{safe(world)}_{safe(backend)}_seed{seed}"


def cmd_trial(args: argparse.Namespace) -> int:
    """Run one closed-loop trial and print its summary."""
    from simnav.trials.runner import run_trial

    if args.perception:
        args.overrides.append(format_override("perception.backend", args.perception))
    if args.early_exit:
        args.overrides.append(format_override("early_exit.policy", args.early_exit))
    cfg = resolve_config(args)
    out = Path(args.out) if args.out else default_trial_dir(args.world, cfg.perception.backend, cfg.seed)
    result = run_trial(args.world, cfg, out, video=args.video)
    m = result.metrics
    mean_ms = m.perception_ms.mean
    print(f"{m.labels.world}: {m.outcome} after {m.sim_time_s:.1f} s sim "
          f"(path {m.path_length_m:.1f} m, SPL {m.spl:.2f}), {m.collisions} collisions, "
          f"min clearance {m.min_clearance_m:.2f} m; perception {m.labels.perception} "
          f"{mean_ms if mean_ms is None else round(mean_ms, 1)} ms/tick, "
          f"{m.macs_per_tick / 1e9:.2f} GMAC/tick; real-time factor {m.real_time_factor:.2f}")
    if m.barn is not None:
        print(f"BARN score {m.barn.score:.3f}")
    if m.scores is not None:
        recall = m.scores.near_recall_mean
        print(f"perception against the truth over {m.scores.ticks} ticks: IoU {m.scores.iou_mean:.2f}, "
              f"near recall {'n/a (no near obstacle)' if recall is None else f'{recall:.2f}'}")
    print(f"outputs in {result.out_dir}")
    return 0


def cmd_calibrate_device(args: argparse.Namespace) -> int:
    """Measure this machine's cost of each tick stage and write a device profile."""
    from simnav.trials.calibration import DEFAULT_MODELS, calibrate_device, write_profile
    from simnav.trials.device import load_device_profile

    if args.frames < 2:
        raise UsageError(f"--frames {args.frames}: measure at least 2 frames")
    out = Path(args.out)
    if out.suffix not in (".yaml", ".yml") or out.is_dir():
        raise UsageError(f"--out {args.out}: expected a .yaml file path, e.g. configs/devices/my-robot.yaml")
    cfg = resolve_config(args)
    argv = sys.argv[1:]
    command = shlex.join(["simnav", *argv[argv.index(args.command):]]) if args.command in argv else ""
    profile = calibrate_device(cfg, args.name or out.stem, args.world, args.frames, args.repeats,
                               tuple(args.model) or DEFAULT_MODELS, args.description, command)
    write_profile(profile, out)
    load_device_profile(out)  # it reads back
    for stage, model in profile.stages.items():
        rates = ", ".join(f"{rate:.4g} ms / {unit}" for unit, rate in model.ms_per.items())
        print(f"{stage}: {model.fixed_ms:.2f} ms + {rates or 'nothing per unit'}")
    print(f"wrote {out}; use it with --set trial.device={out}")
    return 0


def cmd_model_info(args: argparse.Namespace) -> int:
    """Print a network preset's parameters, MACs per stage and level, and D_vox."""
    import json

    from simnav.perception.stereovoxelnet import format_model_info, load_model_config, model_info

    info = model_info(load_model_config(args.model, args.overrides), use_thop=not args.no_thop)
    print(json.dumps(info, indent=2) if args.json else format_model_info(info))
    return 0


def cmd_gen_data(args: argparse.Namespace) -> int:
    """Generate (or resume, or verify) a synthetic stereo dataset."""
    from simnav.data import generate_dataset, verify_dataset

    if args.verify:
        report = verify_dataset(Path(args.out))
        print(f"{report.out_dir}: OK, {report.num_samples} samples, {report.num_files} files match the manifest "
              f"(" + ", ".join(f"{k} {v} in {report.worlds[k]} worlds" for k, v in report.splits.items()) + ")")
        return 0
    if not args.config:
        from simnav.resources import configs_dir

        args.config = [str(configs_dir() / "data" / "sim.yaml")]
    if args.num is not None:
        args.overrides.append(format_override("data.num_samples", args.num))
    cfg = resolve_config(args)
    check_output_dir(args.out)
    check_workers(args.workers)
    result = generate_dataset(cfg, Path(args.out), workers=args.workers, progress=not args.no_progress)
    print(f"{result.out_dir}: {result.num_samples} samples (" + ", ".join(f"{k} {v}" for k, v in
          result.splits.items()) + f"); rendered {result.generated} now at {result.samples_per_s:.2f} samples/s, "
          f"{result.already_done} were already done")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run a sweep of trials and print its summary table."""
    from simnav.experiments.jobs import sweep_jobs
    from simnav.experiments.specs import load_sweep
    from simnav.experiments.sweep import run_sweep

    spec = load_sweep(Path(args.sweep))
    out = check_output_dir(args.out if args.out else Path("results") / "sweeps" / spec.name)
    check_workers(args.workers)
    result = run_sweep(spec, out, workers=args.workers, progress=not args.no_progress, executor=args.executor,
                       address=args.address, summary_only=args.summary_only)
    print((out / "summary.md").read_text())
    if args.summary_only:
        print(f"{len(result.rows)} of {len(sweep_jobs(spec, out))} trials finished; nothing run; outputs in {out}")
    else:
        print(f"{result.ran} trials run, {result.skipped} already done; outputs in {out}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """Run (or resume) an early-exit tuning study and print its Pareto front."""
    from simnav.experiments.tune import load_tune, run_tune

    spec = load_tune(Path(args.tune))
    out = check_output_dir(args.out if args.out else Path("results") / "tune" / spec.name)
    check_workers(args.workers)
    result = run_tune(spec, out, n_trials=args.trials, storage=args.storage, workers=args.workers,
                      progress=not args.no_progress)
    print(result.markdown)
    print(f"{result.ran} trials run now, {result.total} in the study; preset {result.preset}")
    if result.copy_command:
        print(f"to use it: {result.copy_command}")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    """Train (or resume, or export) StereoVoxelNet on a dataset."""
    import shlex

    if args.export_from and not args.export:
        raise UsageError("--export-from CKPT needs --export PATH (the weights-only file to write)")
    if not args.export_from and (not args.data or not args.out):
        raise UsageError("simnav train needs --data DIR and --out DIR (or --export-from CKPT --export PATH)")
    if args.decision_threshold is not None and not 0.0 < args.decision_threshold < 1.0:
        raise UsageError(f"--decision-threshold must be a probability in (0, 1), got {args.decision_threshold}")
    if args.decision_threshold is not None and not args.export:
        raise UsageError("--decision-threshold applies to the exported weights: give --export PATH too")
    if not args.export_from:
        check_output_dir(args.out)  # before torch is imported: a bad --out is refused at once
    from simnav.training import export_weights, load_training_config, load_training_state, train
    from simnav.training.config import config_from_dict

    if args.export_from:
        report = export_weights(args.export_from, args.export, decision_threshold=args.decision_threshold)
        print(f"wrote {report.path} ({report.size_bytes / 1e6:.1f} MB, step {report.step}, epoch {report.epoch})")
        return 0
    base = config_from_dict(load_training_state(args.resume)["training_config"]) if args.resume else None
    overrides = list(args.overrides)
    if args.epochs is not None:
        overrides.append(format_override("epochs", args.epochs))
    if args.seed is not None:
        overrides.append(format_override("seed", args.seed))
    cfg = load_training_config(args.config, overrides, base)
    result = train(args.data, args.model, args.out, cfg, resume=args.resume,
                   command=shlex.join(["simnav", *sys.argv[1:]]), init=args.init)
    val = result.last_val
    print(f"{result.out_dir}: {result.step} steps, {result.epoch} epochs done ({result.steps_this_call} now at "
          f"{result.samples_per_s:.2f} samples/s)"
          + (f"; last validation loss {val.loss:.4f}, IoU per level " + ", ".join(f"{v:.3f}" for v in val.iou)
             if val else "") + f"; checkpoint {result.last_checkpoint}")
    if result.interrupted:
        print(f"stopped; continue with --resume {result.last_checkpoint}")
    if args.export:
        source = result.best_checkpoint or result.last_checkpoint
        report = export_weights(source, args.export, decision_threshold=args.decision_threshold)
        print(f"exported {source} to {report.path} ({report.size_bytes / 1e6:.1f} MB)")
    return 130 if result.interrupted else 0


def cmd_distill_features(args: argparse.Namespace) -> int:
    """Teach a lighter feature extractor a trained lifted network's features (simnav.training.distill)."""
    check_output_dir(args.out)
    for name in ("steps", "batch_pairs"):
        if getattr(args, name) < 1:
            raise UsageError(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if not args.lr > 0:
        raise UsageError(f"--lr must be positive, got {args.lr}")
    from simnav.training.distill import DistillSettings, distill_features

    settings = DistillSettings(steps=args.steps, batch_pairs=args.batch_pairs, lr=args.lr, seed=args.seed)
    result = distill_features(args.data, args.model, args.teacher, args.out, settings, resume=args.resume)
    print(f"{args.out}: {result.step} steps, relative feature error {result.loss:.4f} (mean of the last 50), "
          f"{result.images_per_s:.1f} images/s; student weights {result.student_path} (fine-tune them with "
          f"simnav train --model {args.model} --init {result.student_path})")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    """Compare SGBM, the network (dense, sparse) and any --perception backends on a dataset split; write the table."""
    cfg = resolve_config(args)
    check_output_dir(args.out)
    if args.num is not None and args.num < 1:
        raise UsageError(f"--num {args.num}: evaluate at least one frame (leave --num out for the whole split)")
    from simnav.training.evaluate import evaluate  # after the checks: torch takes seconds to import

    report = evaluate(args.data, args.out, split=args.split, checkpoint=args.checkpoint, num=args.num,
                      skip_bad=args.skip_bad, sgbm=cfg.perception.sgbm, threads=cfg.perception.threads,
                      allow_incomplete=args.allow_incomplete, progress=not args.no_progress,
                      perception=args.perception, cfg=cfg, decoders=args.decoders)
    print((report.out_dir / "results.md").read_text())
    print(f"wrote {report.out_dir / 'results.md'} and {report.out_dir / 'results.json'}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="simnav", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress at INFO level")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    render = sub.add_parser("render", help="render a world from the robot's camera: images, depth, occupancy")
    render.add_argument("--world", default="office",
                        help="world source: a name under worlds/, a YAML path, barn:N, random:KIND:SEED")
    render.add_argument("--out", required=True,
                        help="output folder: new, or one an earlier render wrote (replaced whole when done)")
    render.add_argument("--pose", default=None, help="robot pose x,y[,yaw] in the world frame (default: start)")
    render.add_argument("--perception", action="append", default=[],
                        help="also run this backend (oracle | sgbm | stereovoxelnet | a plug-in "
                             "package.module:callable or path/to/file.py[:callable]) on the frame and show what it "
                             "found, missed and imagined from above; repeatable")
    add_config_options(render)
    render.set_defaults(func=cmd_render)

    trial = sub.add_parser("trial", help="run one closed-loop navigation trial (the main job)")
    trial.add_argument("--world", default="office", help="world source (default: office)")
    trial.add_argument("--perception", default=None,
                       help="oracle | sgbm | stereovoxelnet | a plug-in package.module:callable or "
                            "path/to/file.py[:callable]")
    trial.add_argument("--early-exit", default=None, help="paper | always-full | fixed | hysteresis | motion")
    trial.add_argument("--out", default=None, help="output folder (default: results/trials/<world>_<backend>_seed<N>)")
    trial.add_argument("--video", action="store_true", help="also write trial.mp4")
    add_config_options(trial)
    trial.set_defaults(func=cmd_trial)

    cal = sub.add_parser("calibrate-device",
                         help="measure this machine's time per tick stage and write a device latency profile")
    cal.add_argument("--out", required=True, help="profile YAML to write (e.g. configs/devices/NAME.yaml)")
    cal.add_argument("--name", default=None, help="profile name (default: the file's stem)")
    cal.add_argument("--description", default="", help="what computer this is (default: its CPU and threads)")
    cal.add_argument("--world", default="office", help="world driven for frames (default: office)")
    cal.add_argument("--frames", type=int, default=20, help="ticks driven and measured (default: 20)")
    cal.add_argument("--repeats", type=int, default=2, help="network calls per frame and level (default: 2)")
    cal.add_argument("--model", action="append", default=[],
                     help="network preset to measure; repeatable (default: every preset with a shipped checkpoint)")
    add_config_options(cal)
    cal.set_defaults(func=cmd_calibrate_device)

    sweep = sub.add_parser("sweep", help="run a grid of configs x worlds x seeds, resumable, and summarise it")
    sweep.add_argument("sweep", help="sweep file, e.g. configs/sweeps/barn-perception.yaml")
    sweep.add_argument("--workers", type=int, default=1, help="trials run at once, each in its own process")
    sweep.add_argument("--out", default=None, help="output folder (default: results/sweeps/<name>)")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_argument("--summary-only", action="store_true",
                       help="run nothing: summarise the trials finished so far (also of a sweep still running)")
    sweep.add_argument("--executor", choices=("local", "ray"), default="local",
                       help="local process pool (default) or one Ray task per trial (the ray extra)")
    sweep.add_argument("--address", default=None,
                       help="with --executor ray: the cluster to join, auto or host:port (default: start Ray here)")
    sweep.set_defaults(func=cmd_sweep)

    tune = sub.add_parser("tune", help="multi-objective Optuna search over early-exit parameters (the tune extra)")
    tune.add_argument("tune", help="tune file, e.g. configs/tune/hysteresis.yaml")
    tune.add_argument("--trials", type=int, default=None, help="Optuna trials this run adds (default: the file's)")
    tune.add_argument("--storage", default=None,
                      help="Optuna storage URL (default: sqlite:///<out>/study.db, so a study resumes)")
    tune.add_argument("--workers", type=int, default=1, help="simulation trials at once inside one Optuna trial")
    tune.add_argument("--out", default=None, help="output folder (default: results/tune/<name>)")
    tune.add_argument("--no-progress", action="store_true", help="no progress bar")
    tune.set_defaults(func=cmd_tune)

    info = sub.add_parser("model-info", help="parameters, MACs per stage and level, and D_vox of a network preset")
    info.add_argument("--model", default="sim", help="preset under configs/models/ or a YAML path (default: sim)")
    info.add_argument("--json", action="store_true", help="print JSON instead of a table")
    info.add_argument("--no-thop", action="store_true", help="skip the independent thop count")
    info.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                      help="override a model config field, e.g. --set cost_volume=full")
    info.set_defaults(func=cmd_model_info)

    gen = sub.add_parser("gen-data", help="generate a synthetic stereo dataset with occupancy ground truth")
    gen.add_argument("--out", required=True, help="dataset folder (new, or one to resume / extend / verify)")
    gen.add_argument("--num", type=int, default=None, help="number of samples (default: data.num_samples)")
    gen.add_argument("--workers", type=int, default=1, help="worker processes (default: 1)")
    gen.add_argument("--verify", action="store_true", help="check every file of --out against its manifest")
    gen.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_config_options(gen)
    gen.set_defaults(func=cmd_gen_data)

    tr = sub.add_parser("train", help="train StereoVoxelNet on a dataset (resumable), or export its weights")
    tr.add_argument("--data", action="append", default=None, metavar="DIR",
                    help="dataset folder (simnav gen-data); must fit the model preset; repeat to train on the "
                         "samples of several datasets together")
    tr.add_argument("--model", default="sim", help="model preset under configs/models/ or a YAML path (default: sim)")
    tr.add_argument("--out", default=None, help="run folder: logs, curves.png, checkpoints/")
    tr.add_argument("--epochs", type=int, default=None, help="epochs in total (default: the config's)")
    tr.add_argument("--resume", default=None, metavar="CKPT", help="continue a run from its checkpoints/last.pt")
    tr.add_argument("--init", default=None, metavar="CKPT",
                    help="start a new run from these weights (weights-only or training checkpoint of the preset); "
                         "--set freeze_front_end=true then trains the encoder and decoder alone")
    tr.add_argument("--export", default=None, metavar="PATH",
                    help="afterwards write the weights-only checkpoint (best, else last) to PATH")
    tr.add_argument("--export-from", default=None, metavar="CKPT",
                    help="only export this training checkpoint to --export PATH (no training)")
    tr.add_argument("--decision-threshold", type=float, default=None, metavar="P",
                    help="fold this occupancy threshold into the exported lifted network, so its 0.5 means what "
                         "P meant (choose P on validation frames: benchmarks/threshold.py)")
    tr.add_argument("--config", action="append", default=[], metavar="YAML",
                    help="a training preset (configs/training/NAME.yaml or a path); repeat to stack")
    tr.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                    help="override a training setting, e.g. --set batch_size=4; repeatable")
    tr.add_argument("--seed", type=int, default=None, help="training seed (default: the config's)")
    tr.set_defaults(func=cmd_train)

    dist = sub.add_parser("distill-features",
                          help="teach a lifted preset's lighter feature extractor a trained network's features")
    dist.add_argument("--teacher", required=True, metavar="CKPT", help="weights-only checkpoint of a lifted network")
    dist.add_argument("--model", required=True,
                      help="the student's model preset: the teacher's config with separable_features: true")
    dist.add_argument("--data", action="append", required=True, metavar="DIR",
                      help="dataset folder of the teacher's camera (its train split's images); repeatable")
    dist.add_argument("--out", required=True, help="run folder: distill-state.pt, distill_log.csv, student.pt")
    dist.add_argument("--steps", type=int, default=2000, help="optimizer steps in total (default: 2000)")
    dist.add_argument("--batch-pairs", type=int, default=4, help="stereo pairs per step (default: 4)")
    dist.add_argument("--lr", type=float, default=2e-3, help="Adam learning rate (default: 0.002)")
    dist.add_argument("--seed", type=int, default=0, help="batch order seed (default: 0)")
    dist.add_argument("--resume", action="store_true", help="continue the run in --out")
    dist.set_defaults(func=cmd_distill_features)

    ev = sub.add_parser("eval", help="SGBM vs StereoVoxelNet (dense, sparse) on a dataset split: results table")
    ev.add_argument("--data", required=True, help="dataset folder")
    ev.add_argument("--split", default="test", choices=("train", "val", "test", "all"), help="default: test")
    ev.add_argument("--checkpoint", default=None,
                    help="weights-only checkpoint (default: the shipped checkpoint of the default perception.model)")
    ev.add_argument("--num", type=int, default=None, help="frames, spread evenly over the split (default: all)")
    ev.add_argument("--out", required=True,
                    help="folder for results.md and results.json: new, or an earlier eval's (replaced whole when done)")
    ev.add_argument("--skip-bad", action="store_true", help="skip (and list) missing or corrupted samples")
    ev.add_argument("--allow-incomplete", action="store_true", help="read a dataset still being generated")
    ev.add_argument("--no-progress", action="store_true", help="no progress bar")
    ev.add_argument("--decoders", nargs="+", default=["dense", "sparse"], metavar="MODE",
                    help="network decoders to score: dense and/or sparse (default both; sparse is what trials run, "
                         "dense costs several times more)")
    ev.add_argument("--perception", action="append", default=[], metavar="SPEC",
                    help="also score this backend: a plug-in package.module:callable or path/to/file.py[:callable] "
                         "(its perception.options and perception.checkpoint from --set), or oracle; repeatable")
    add_config_options(ev)
    ev.set_defaults(func=cmd_eval)
    return parser


def run(argv: Sequence[str] | None = None) -> int:
    """Parse `argv` and run the command; user errors become one line on stderr and exit code 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(message)s")
    try:
        return int(args.func(args))
    except SimnavError as exc:
        print(f"simnav {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"simnav {args.command}: interrupted", file=sys.stderr)
        return 130


def main() -> None:
    """Console-script entry point."""
    sys.exit(run())
