"""`simnav gen-data`: render a synthetic stereo dataset with ground-truth occupancy, in parallel and resumably.

How a dataset is made (the layout is in simnav.data.layout):
- worlds: world index w is drawn by `sampling.plan_world` (procedural generators with fresh seeds, shipped mesh
  worlds, optionally BARN) and owns a fixed range of `samples_per_world` sample indices. A worker builds the world
  once and renders all its samples by moving the robot and the camera, which is much cheaper than a rebuild;
- samples: each draws, from its own RNG (seed, index), a collision-free robot pose (often near an obstacle and
  facing it), a light, a sensor model and a camera height/pitch jitter, then renders the pair and the left depth
  and voxelises the visible occupancy from that depth (the network's training target);
- parallelism: W workers of simnav's process pool (simnav.processes.run_tasks, the one sweeps use too: spawned,
  Ctrl-C for the parent only, a dead worker reported), each with its own pybullet client, render world after
  world and stream each sample's record as soon as its files exist; the parent is the only writer of the
  manifest. Sample content depends only on (config, seed, index), never on W;
- resumability: every file is written through a temporary file and a rename, and a sample counts as done only
  once its manifest line is appended (after its files exist). A rerun with the same config skips recorded samples
  and redoes any sample whose files were written but not recorded, so nothing is half-written or duplicated.
  When the last sample is in, the manifest is rewritten in index order and the list files are written, so the
  finished folder is byte-identical whatever the worker count or the interruptions.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import logging
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from simnav.config import RENDER_PARITY, SimnavConfig, first_difference, save_config, to_dict
from simnav.data.layout import (
    CALIB,
    CONFIG,
    DATASET_INFO,
    DEPTH_SCALE_PER_M,
    DISPARITY_SCALE,
    FORMAT,
    MANIFEST,
    SAMPLE_DIRS,
    SPLITS,
    DatasetError,
    SampleRecord,
    depth_to_png_values,
    disparity_to_png_values,
    encode_pyramid_npz,
    encode_rgb_png,
    encode_u16_png,
    list_line,
    read_dataset_info,
    read_manifest,
    sample_id,
    sample_paths,
    sha256_bytes,
    sha256_file,
    write_json,
)
from simnav.data.sampling import (
    WorldPlan,
    draw_mount,
    draw_sensor,
    num_worlds,
    plan_world,
    sample_poses,
    sample_rngs,
    world_sample_range,
)
from simnav.io import atomic_write_bytes
from simnav.processes import TaskError, WorkerDiedError, run_tasks

log = logging.getLogger(__name__)

# Config sections whose values change what gen-data writes; the others (planner, trial...) do not, so adding or
# changing them never locks a dataset folder. data.num_samples is left out too: growing a dataset is a resume.
_DATA_SECTIONS = ("seed", "camera", "mount", "sensor", "occupancy", "world", "data")
# Contact checks per sample before giving up on a world (the distance probes reject nearly all bad poses first).
_MAX_CONTACT_CHECKS = 64
# The height band (m) of the footprint probes (BuiltWorld.distance_xy's default): what the robot would touch.
_ROBOT_BAND_M = (0.0, 0.5)
# The depth where nothing was hit reads the far plane; anything this close to it is invalid (as visible_occupancy).
_FAR_FRACTION = 0.999


@dataclass(frozen=True)
class GenerationReport:
    """What one `generate_dataset` call did.

    Attributes:
        out_dir: the dataset folder.
        num_samples: samples in the dataset now.
        generated: samples rendered by this call.
        already_done: samples found recorded from an earlier run (skipped).
        wall_s: wall time of the rendering (s).
        samples_per_s: generated / wall_s.
        splits: samples per split.
        complete: whether all requested samples are recorded (lists written).
    """

    out_dir: Path
    num_samples: int
    generated: int
    already_done: int
    wall_s: float
    samples_per_s: float
    splits: dict[str, int] = field(default_factory=dict)
    complete: bool = True


@dataclass(frozen=True)
class VerifyReport:
    """A dataset that passed `verify_dataset`.

    Attributes:
        out_dir: the dataset folder.
        num_samples: samples checked.
        num_files: files whose checksum matched.
        splits: samples per split.
        worlds: distinct worlds per split.
    """

    out_dir: Path
    num_samples: int
    num_files: int
    splits: dict[str, int]
    worlds: dict[str, int]


# ---------------------------------------------------------------------------------------------------------------
# Config identity and calibration
# ---------------------------------------------------------------------------------------------------------------


def generation_settings(cfg: SimnavConfig) -> dict[str, Any]:
    """The config values that determine a dataset's content (data.num_samples excluded), as plain data."""
    full = to_dict(cfg)
    settings = {k: full[k] for k in _DATA_SECTIONS}
    settings["data"] = {k: v for k, v in settings["data"].items() if k != "num_samples"}
    if not cfg.data.doorway_prob:
        # Without doorway poses their settings make no difference: datasets made before they existed resume.
        settings["data"] = {k: v for k, v in settings["data"].items() if not k.startswith("doorway_")}
    return settings


def config_fingerprint(cfg: SimnavConfig) -> str:
    """sha256 of `generation_settings(cfg)`: equal for configs that make the same dataset."""
    return sha256_bytes(yaml.safe_dump(generation_settings(cfg), sort_keys=True).encode())


def calibration(cfg: SimnavConfig) -> dict[str, Any]:
    """The calib.json contents: intrinsics, baseline, encodings, ROI, renderer, sensor and jitter settings."""
    camera = cfg.camera.model()
    grid = cfg.occupancy.grid()
    d = cfg.data
    return {
        "format": FORMAT,
        "camera": camera.as_dict(),
        "K": camera.K.tolist(),
        "baseline_m": camera.baseline_m,
        "image_size_px": [camera.width_px, camera.height_px],
        "renderer": cfg.camera.renderer,
        "renderer_parity": RENDER_PARITY,
        "frames": "camera: OpenCV optical of the left eye (x right, y down, z forward); the right eye is the left "
                  "moved baseline_m along +x; world/robot: x forward, y left, z up",
        "disparity": {"dtype": "uint16", "scale": DISPARITY_SCALE, "invalid": 0,
                      "definition": "fx_px * baseline_m / z of the left depth; 0 where nothing was hit or d >= 256"},
        "depth": {"dtype": "uint16", "unit": "mm", "scale_per_m": DEPTH_SCALE_PER_M, "invalid": 0,
                  "definition": "left z-depth; 0 where nothing was hit (far plane) or z > 65.535 m"},
        "roi": {"frame": "left camera optical", "n_voxels": grid.n_voxels, "voxel_size_m": grid.voxel_size_m,
                "min_m": grid.min_m.tolist(), "max_m": grid.max_m.tolist(),
                "levels": [grid.level_size(lv) for lv in range(1, 5)], "index_order": "[ix, iy, iz]",
                "target": "visible: voxels holding a back-projected left-depth point (coarser levels max-pooled)",
                "arrays": [f"visible_{g}" for g in (grid.level_size(lv) for lv in range(1, 5))]
                + ([f"geometry_{grid.level_size(lv)}" for lv in range(1, 5)] if d.geometry else [])},
        "mount": to_dict(cfg.mount),
        "camera_jitter": {"height_m": d.camera_height_jitter_m, "pitch_rad": d.camera_pitch_jitter_rad,
                          "distribution": "uniform in +- the amount, per sample"},
        "sensor": ({"randomized": True, **{k: list(getattr(d, k)) for k in
                                            ("noise_std", "shot_noise", "exposure_mismatch",
                                             "brightness_offset_std", "blur_sigma_px", "vignetting")}}
                   if d.randomize_sensor else {"randomized": False, **to_dict(cfg.sensor)}),
    }


# ---------------------------------------------------------------------------------------------------------------
# One world in one process
# ---------------------------------------------------------------------------------------------------------------


class _WorldSession:
    """A built world in this process's own pybullet client, rendering the samples it owns."""

    def __init__(self, cfg: SimnavConfig, plan: WorldPlan) -> None:
        from simnav.sim.doorways import free_doorways
        from simnav.sim.scene import open_scene

        self.cfg = cfg
        self.plan = plan
        # Values drawn inside the config's validated ranges, so a plain dataclasses.replace is safe.
        world_cfg = dataclasses.replace(cfg.world, texture_strength=plan.texture_strength,
                                        randomize_textures=plan.randomize_textures, randomize_lighting=False)
        self.scene = open_scene(plan.source, dataclasses.replace(cfg, seed=plan.scene_seed, world=world_cfg))
        self.grid = cfg.occupancy.grid()
        d = cfg.data
        # Doorways with furniture in them are left out: a pose aimed at one would not show a free gap.
        self.doors = free_doorways(self.scene.world, *d.doorway_width_m, _ROBOT_BAND_M) if d.doorway_prob > 0 else []

    def close(self) -> None:
        self.scene.close()

    def _free_pose(self, rng: np.random.Generator) -> Any:
        from simnav.sim.contacts import bodies_touching

        scene = self.scene
        checks = 0
        for draw in sample_poses(scene.world, scene.world.spec.bounds_xy, self.doors, self.cfg.data, rng):
            scene.robot.reset(draw.pose)
            if not bodies_touching(scene.client, scene.robot.body_id, [scene.world.ground_id]):
                return draw
            checks += 1
            if checks >= _MAX_CONTACT_CHECKS:
                break
        raise DatasetError(f"world {self.plan.source}: no collision-free robot pose found; lower "
                           "data.min_clearance_m or give this world a weight of 0")

    def render(self, index: int) -> tuple[Any, Any, Any, dict[str, Any]]:
        """Render sample `index`: (frame, visible pyramid, geometry pyramid or None, metadata)."""
        from simnav.sim.occupancy import geometry_occupancy, visible_occupancy
        from simnav.sim.sensor_model import SensorModel
        from simnav.sim.stereo import mount_transform
        from simnav.sim.world_builder import random_lighting

        cfg, d, scene = self.cfg, self.cfg.data, self.scene
        pose_rng, light_rng, sensor_rng, noise_rng, mount_rng = sample_rngs(cfg.seed, index, 5)
        draw = self._free_pose(pose_rng)
        lighting = random_lighting(light_rng) if d.randomize_lighting else scene.world.lighting
        scene.rig.set_lighting(lighting)
        sensor = draw_sensor(d, cfg.sensor, sensor_rng)
        # A fresh model per sample: its noise banks and exposure draws then come from this sample's RNG alone.
        scene.rig.sensor = SensorModel(sensor, noise_rng)
        mount = draw_mount(d, cfg.mount, mount_rng)
        world_T_cam = draw.pose.matrix() @ mount_transform(scene.rig.camera, mount)
        frame = scene.rig.render_world(world_T_cam)
        visible = visible_occupancy(frame, self.grid)
        geometry = geometry_occupancy(scene.world, world_T_cam, self.grid) if d.geometry else None
        meta = {
            "world_index": self.plan.index,
            "pose": [draw.pose.x_m, draw.pose.y_m, draw.pose.yaw_rad],
            "clearance_m": draw.clearance_m if np.isfinite(draw.clearance_m) else None,
            "near_obstacle": draw.near, "facing_obstacle": draw.facing,
            "doorway": None if draw.doorway is None else asdict(draw.doorway),
            "mount": {"z_m": mount.z_m, "pitch_rad": mount.pitch_rad},
            "world_T_cam": [float(v) for v in world_T_cam.ravel()],
            "lighting": asdict(lighting), "sensor": asdict(sensor),
            "texture_strength": self.plan.texture_strength, "randomized_textures": self.plan.randomize_textures,
            "occupied_voxels": [int((g >= 0.5).sum()) for g in visible.probabilities],
        }
        return frame, visible, geometry, meta


def write_sample(root: Path, index: int, cfg: SimnavConfig, frame: Any, visible: Any, geometry: Any,
                 fail_after_images: bool = False) -> dict[str, str]:
    """Encode and write one sample's files atomically; returns relative path -> sha256.

    Args:
        root: dataset folder.
        index: sample index.
        cfg: resolved config (camera, ROI, PNG compression).
        frame: the rendered StereoFrame.
        visible: its visible-occupancy pyramid.
        geometry: its geometry pyramid, or None.
        fail_after_images: testing hook: raise after the images are written, as a crash mid-sample would.
    """
    camera = frame.camera
    level = cfg.data.png_compression
    far = camera.far_m * _FAR_FRACTION
    grid = visible.spec
    pyramids = {"visible": visible.probabilities}
    if geometry is not None:
        pyramids["geometry"] = geometry.probabilities
    payloads = {
        "left": encode_rgb_png(frame.left_rgb, level),
        "right": encode_rgb_png(frame.right_rgb, level),
        "disparity": encode_u16_png(disparity_to_png_values(frame.depth_m, camera.fx_px, camera.baseline_m, far),
                                    level),
        "depth": encode_u16_png(depth_to_png_values(frame.depth_m, far), level),
        "occupancy": encode_pyramid_npz(pyramids, grid.min_m, grid.voxel_size_m),
    }
    paths = sample_paths(sample_id(index))
    checksums = {}
    for kind in SAMPLE_DIRS:
        atomic_write_bytes(root / paths[kind], payloads[kind])
        checksums[paths[kind]] = sha256_bytes(payloads[kind])
        if fail_after_images and kind == "right":
            raise RuntimeError(f"injected failure while writing sample {index}")
    return checksums


def _world_records(cfg: SimnavConfig, root: Path, fail_at: int | None,
                   task: tuple[int, Sequence[int]]) -> Iterator[SampleRecord]:
    """One pool task: build world `task[0]`, render and write its samples `task[1]` in order, yield their records.

    A generator, so the pool streams each record to the parent as soon as the sample's files exist (a rerun
    resumes at the sample, not the world). Rendered with one OpenCV thread: W workers on W cores must not
    oversubscribe them (with one worker, in the caller's process, its setting is restored afterwards).
    """
    world_index, indices = task
    plan = plan_world(cfg.seed, world_index, cfg.data)
    with _single_threaded():
        session = _WorldSession(cfg, plan)
        try:
            for index in indices:
                frame, visible, geometry, meta = session.render(index)
                files = write_sample(root, index, cfg, frame, visible, geometry, fail_after_images=index == fail_at)
                yield SampleRecord(index=index, world=plan.source, split=plan.split, files=files, meta=meta)
        finally:
            session.close()


@contextlib.contextmanager
def _single_threaded() -> Iterator[None]:
    """One OpenCV thread while the block runs; the previous count is restored after it."""
    before = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(before)


def _worker_logging() -> None:
    """Pool initializer: a spawned worker has no logging set up; its warnings go to stderr as the CLI's do."""
    logging.basicConfig(level=logging.WARNING)


def _world_failure(cfg: SimnavConfig, world_index: int, text: str) -> DatasetError:
    plan = plan_world(cfg.seed, world_index, cfg.data)
    return DatasetError(f"world {world_index} ({plan.source}) failed: {text}; the samples recorded so far are "
                        "kept: rerun the same command to resume")


def _records(cfg: SimnavConfig, root: Path, tasks: list[tuple[int, list[int]]], workers: int,
             fail_at: int | None) -> Iterator[SampleRecord]:
    """The records of the tasks' samples as they are written, on `workers` processes of the pool (1: this one).

    Raises:
        DatasetError: a world failed (a crash's traceback is logged first) or a worker died.
    """
    try:
        yield from run_tasks(functools.partial(_world_records, cfg, root, fail_at), tasks, workers,
                             initializer=_worker_logging, name="simnav-gen-data")
    except TaskError as exc:
        if not exc.user_error:
            log.error("world %d crashed:\n%s", tasks[exc.task][0], exc.traceback)
        raise _world_failure(cfg, tasks[exc.task][0], str(exc)) from exc
    except WorkerDiedError as exc:
        raise DatasetError(f"{exc}; the samples recorded so far are kept: rerun the same command to resume") from None


# ---------------------------------------------------------------------------------------------------------------
# The dataset folder
# ---------------------------------------------------------------------------------------------------------------


def _prepare_folder(root: Path, cfg: SimnavConfig) -> dict[str, Any]:
    """Create or reopen a dataset folder for `cfg`; refuse one made with another config."""
    fingerprint = config_fingerprint(cfg)
    if (root / DATASET_INFO).is_file():
        info = read_dataset_info(root)
        if info.get("config_sha256") != fingerprint:
            diff = first_difference(info.get("generation_settings", {}), generation_settings(cfg))
            raise DatasetError(f"{root} holds a dataset made with another config (first difference: {diff}); "
                               f"to resume it run `simnav gen-data --config {root / CONFIG} --out {root}`, "
                               "or choose another --out folder")
        return info
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise DatasetError(f"{root} exists and is not a simnav dataset; choose an empty or new --out folder")
    root.mkdir(parents=True, exist_ok=True)
    return {}


def _remove_stale_temporaries(root: Path) -> None:
    """Delete temporary files a killed run left behind (atomic writes that never reached their rename)."""
    for folder in (root, *(root / d for d in SAMPLE_DIRS)):
        if folder.is_dir():
            for tmp in folder.glob(".*.tmp-*"):
                tmp.unlink(missing_ok=True)


def _write_info(root: Path, cfg: SimnavConfig, records: dict[int, SampleRecord], target: int,
                complete: bool, files: dict[str, str]) -> None:
    splits = {s: sum(1 for r in records.values() if r.split == s) for s in SPLITS}
    worlds = {s: sorted({r.world for r in records.values() if r.split == s}) for s in SPLITS}
    write_json(root / DATASET_INFO, {
        "format": FORMAT, "config_sha256": config_fingerprint(cfg), "generation_settings": generation_settings(cfg),
        "num_samples": len(records) if complete else target, "recorded_samples": len(records), "complete": complete,
        "splits": splits, "worlds": worlds, "files": files,
    })


def _finalize(root: Path, cfg: SimnavConfig, records: dict[int, SampleRecord]) -> dict[str, int]:
    """Rewrite the manifest in index order, write the list files and the final dataset.json."""
    ordered = [records[i] for i in sorted(records)]
    files: dict[str, str] = {}
    payload = "".join(r.to_json() + "\n" for r in ordered).encode()
    atomic_write_bytes(root / MANIFEST, payload)
    files[MANIFEST] = sha256_bytes(payload)
    for split in SPLITS:
        text = "".join(list_line(r.id) + "\n" for r in ordered if r.split == split).encode()
        atomic_write_bytes(root / f"{split}.txt", text)
        files[f"{split}.txt"] = sha256_bytes(text)
    for name in (CALIB, CONFIG):
        files[name] = sha256_file(root / name)
    _write_info(root, cfg, records, len(records), True, files)
    return {s: sum(1 for r in ordered if r.split == s) for s in SPLITS}


def generate_dataset(cfg: SimnavConfig, out_dir: Path | str, workers: int = 1, progress: bool = False,
                     fail_at: int | None = None) -> GenerationReport:
    """Generate (or resume, or extend) the dataset `cfg` describes in `out_dir`.

    Args:
        cfg: resolved config; `cfg.data` sets the size, world mix and randomisation, `cfg.seed` the content.
        out_dir: dataset folder: new, empty, or holding a dataset made with the same config (resumed).
        workers: worker processes (1 renders in this process). The content does not depend on it.
        progress: show a tqdm progress bar on stderr.
        fail_at: testing hook: the worker rendering this sample index raises after writing its images.

    Returns:
        A GenerationReport (samples/s counts only the samples this call rendered).

    Raises:
        DatasetError: the folder holds another config's dataset or is not a dataset; a worker failed (the
            samples recorded so far are kept and a rerun resumes).
    """
    if workers < 1:
        raise DatasetError(f"--workers must be >= 1, got {workers}")
    from simnav.sim.scene import resolved_renderer_config

    # "auto" becomes the renderer it picks here, before the folder check, config.yaml and calib.json: the dataset
    # records the renderer that drew it, and a resume with "auto" on the same machine matches it.
    cfg = resolved_renderer_config(cfg)
    root = Path(out_dir)
    target = cfg.data.num_samples
    _prepare_folder(root, cfg)
    records = read_manifest(root, truncated_tail="repair")
    recorded = max(records, default=-1) + 1
    if recorded > target:
        raise DatasetError(f"{root} already holds {recorded} samples, more than data.num_samples={target}; a "
                           f"dataset only grows: pass --num {recorded} or more, or a new --out folder for a "
                           f"smaller one")
    cfg = dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, num_samples=target))
    save_config(cfg, root / CONFIG)
    write_json(root / CALIB, calibration(cfg))
    _write_info(root, cfg, records, target, False, {})
    _remove_stale_temporaries(root)
    for kind in SAMPLE_DIRS:
        (root / kind).mkdir(exist_ok=True)
    tasks = []
    for world_index in range(num_worlds(cfg.data, target)):
        todo = [i for i in world_sample_range(world_index, cfg.data, target) if i not in records]
        if todo:
            tasks.append((world_index, todo))
    todo_count = sum(len(t) for _, t in tasks)
    already = len(records)
    log.info("gen-data %s: %d samples, %d recorded, %d to render in %d worlds with %d worker(s)", root, target,
             already, todo_count, len(tasks), workers)
    t0 = time.perf_counter()
    generated = 0
    if todo_count:
        from tqdm import tqdm

        stream = _records(cfg, root, tasks, min(workers, len(tasks)), fail_at)
        with open(root / MANIFEST, "a") as manifest, tqdm(total=target, initial=already, unit="sample",
                                                          disable=not progress, desc="gen-data") as bar, \
                contextlib.closing(stream):  # stops the workers first, however the loop ends
            for record in stream:
                # The manifest line comes after the sample's files exist: a sample without one is redone.
                manifest.write(record.to_json() + "\n")
                manifest.flush()
                records[record.index] = record
                generated += 1
                bar.update()
    wall = time.perf_counter() - t0
    splits = _finalize(root, cfg, records)
    return GenerationReport(out_dir=root, num_samples=len(records), generated=generated, already_done=already,
                            wall_s=wall, samples_per_s=generated / wall if wall > 0 else 0.0, splits=splits)


def verify_dataset(out_dir: Path | str) -> VerifyReport:
    """Check every file of a finished dataset against its checksums.

    Raises:
        DatasetError: naming the first missing or corrupted file, or saying the dataset is incomplete.
    """
    root = Path(out_dir)
    info = read_dataset_info(root)
    records = read_manifest(root)
    if not info.get("complete"):
        raise DatasetError(f"{root}: incomplete dataset ({len(records)} of {info.get('num_samples')} samples); "
                           f"resume it with `simnav gen-data --config {root / CONFIG} --out {root}`")
    checked = 0
    for name, digest in sorted(info.get("files", {}).items()):
        _check_file(root / name, digest)
        checked += 1
    if sorted(records) != list(range(int(info["num_samples"]))):
        raise DatasetError(f"{root / MANIFEST}: records {len(records)} samples, dataset.json says "
                           f"{info['num_samples']}; the dataset is damaged")
    for index in sorted(records):
        for rel, digest in records[index].files.items():
            _check_file(root / rel, digest)
            checked += 1
    splits = {s: sum(1 for r in records.values() if r.split == s) for s in SPLITS}
    worlds = {s: len({r.world for r in records.values() if r.split == s}) for s in SPLITS}
    return VerifyReport(out_dir=root, num_samples=len(records), num_files=checked, splits=splits, worlds=worlds)


def _check_file(path: Path, digest: str) -> None:
    if not path.is_file():
        raise DatasetError(f"{path}: missing")
    if sha256_file(path) != digest:
        raise DatasetError(f"{path}: checksum mismatch (corrupted or modified)")
