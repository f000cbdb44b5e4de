"""Stereo render and physics step timing: prints a markdown table.

For each resolution and renderer it times `StereoRig.render` (two getCameraImage calls plus the post-processing:
RGB slicing, metric depth, segmentation, optionally the sensor model) against two bare getCameraImage calls from the
same poses, and reports the overhead; then the physics step time with the robot driving.

The scene is `random:cluttered:0` built by simnav's world builder when that is available, else a stand-in made
here from pybullet primitives with a numpy noise texture. The robot drives an arc through it so every frame
differs.

    python benchmarks/render.py            # full run
    python benchmarks/render.py --quick    # a few frames per configuration

`--parity` instead compares the renderers on one world: EGL (its raw plugin images, and reshaded to TinyRenderer's
look, the default) against TinyRenderer at 448x256, the same poses interleaved, sensor model off: ms per stereo
pair (`StereoRig.render`) and the mean absolute difference to TinyRenderer's images (left and right eye, 8-bit grey
levels), with the machine and its load. `--figure PATH` also writes the first pose side by side (TinyRenderer,
EGL, their absolute difference x4) as a PNG.

    python benchmarks/render.py --parity --world barn:1 --figure docs/figures/renderer-parity.png

`--culling` times TinyRenderer pairs with and without view-frustum culling (`simnav.sim.culling`) at 448x256 on
several worlds, from the same random poses interleaved, sensor model off: ms per stereo pair, bodies hidden, and
whether every image, depth map and segmentation is bit-identical.

    python benchmarks/render.py --culling --worlds barn:1 barn:101 barn:201 office warehouse
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pybullet as p

from simnav.config import (
    RENDER_PARITY_TOLERANCE_GREY,
    CameraConfig,
    CameraMountConfig,
    RobotConfig,
    SensorConfig,
    SimnavConfig,
    replace,
)
from simnav.errors import SimnavError
from simnav.sim.client import connect, disconnect
from simnav.sim.robot import JackalRobot
from simnav.sim.scene import Scene, open_scene
from simnav.sim.sensor_model import SensorModel
from simnav.sim.stereo import StereoRig
from simnav.types import Lighting, Pose2D, StereoFrame, Twist

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load, machine, markdown_table  # noqa: E402

# (width, height, fx): ZED2 VGA scaled, fx chosen for the same ~100 degree horizontal field of view.
RESOLUTIONS = ((320, 180, 134.0), (448, 256, 188.0), (672, 376, 266.0), (880, 400, 369.0))
WORLD = "random:cluttered:0"


def build_scene(client: int, rng: np.random.Generator, scene: str) -> tuple[Pose2D, int, Lighting, str]:
    """Populate `client` with `scene` ("world" or "standin"); returns (start, ground id, lighting, description)."""
    if scene == "standin":
        return (*_standin_scene(client, rng), "stand-in: textured ground + 30 boxes and cylinders")
    try:
        from simnav.config import WorldConfig
        from simnav.sim.world_builder import build_world
        from simnav.sim.world_sources import resolve_world
    except ImportError:
        pass
    else:
        try:
            spec = resolve_world(WORLD)
            world = build_world(spec, client, WorldConfig(), rng)
        except SimnavError as exc:
            print(f"world builder failed ({exc}); using the stand-in scene", file=sys.stderr)
        else:
            return spec.start, world.ground_id, world.lighting, f"{WORLD} ({len(world.body_names)} obstacles)"
    return (*_standin_scene(client, rng), "stand-in: textured ground + 30 boxes and cylinders")


def _standin_scene(client: int, rng: np.random.Generator) -> tuple[Pose2D, int, Lighting]:
    """A textured ground plus 30 textured boxes and cylinders scattered in front of the start pose."""
    img = np.zeros((256, 256), np.float32)
    for s in (8, 16, 32, 64, 128):
        img += cv2.resize(rng.standard_normal((s, s)).astype(np.float32), (256, 256),
                          interpolation=cv2.INTER_CUBIC) * s ** -0.3
    img = ((img - img.min()) / np.ptp(img) * 255).astype(np.uint8)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "noise.png"
        cv2.imwrite(str(path), cv2.merge([img, img, img]))
        texture = p.loadTexture(str(path), physicsClientId=client)
    ground_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=(25, 25, 0.05), physicsClientId=client)
    ground_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=(25, 25, 0.05), physicsClientId=client)
    ground = p.createMultiBody(0, ground_col, ground_vis, basePosition=(0, 0, -0.05), physicsClientId=client)
    p.changeDynamics(ground, -1, lateralFriction=1.0, physicsClientId=client)
    p.changeVisualShape(ground, -1, textureUniqueId=texture, physicsClientId=client)
    for _ in range(30):
        x, y = rng.uniform(1.5, 12.0), rng.uniform(-5.0, 5.0)
        if rng.random() < 0.5:
            half = rng.uniform(0.15, 0.6, 3)
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
            z = half[2]
        else:
            r, h = rng.uniform(0.1, 0.4), rng.uniform(0.4, 1.5)
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=h, physicsClientId=client)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=r, length=h, physicsClientId=client)
            z = h / 2
        body = p.createMultiBody(0, col, vis, basePosition=(x, y, z), physicsClientId=client)
        p.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=(*rng.uniform(0.5, 1.0, 3), 1),
                            physicsClientId=client)
    return Pose2D(0.0, 0.0, 0.0), ground, Lighting()


def poses(start: Pose2D, n: int) -> list[np.ndarray]:
    """`n` robot poses along a gentle arc from the start, so consecutive frames differ."""
    return [Pose2D(start.x_m + 0.05 * k, start.y_m + 0.01 * k, start.yaw_rad + 0.02 * k).matrix() for k in range(n)]


def time_render(client: int, renderer: str, width: int, height: int, fx: float, lighting: Lighting,
                start: Pose2D, frames: int, sensor: SensorModel | None) -> tuple[float, float]:
    """Median ms of (render(), two bare getCameraImage calls), interleaved per pose to share any drift."""
    cam = CameraConfig(width_px=width, height_px=height, fx_px=fx, fy_px=fx).model()
    rig = StereoRig(client, cam, CameraMountConfig(), sensor=sensor, renderer=renderer, lighting=lighting)
    seq = poses(start, frames + 1)
    rig.render(seq[0])                       # warm-up: texture upload, first-call allocations
    full, bare = [], []
    for T in seq[1:]:
        bare.append(rig.render_bare_pair_for_benchmark(T))
        t0 = time.perf_counter()
        rig.render(T)
        full.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(full), 1e3 * statistics.median(bare)


def time_physics(client: int, start: Pose2D, steps: int) -> float:
    """Median ms per physics step (apply_control + stepSimulation) with the robot driving an arc."""
    robot = JackalRobot(client, RobotConfig(), 240, start)
    robot.set_command(Twist(0.5, 0.3))
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        robot.apply_control()
        p.stepSimulation(physicsClientId=client)
        times.append(time.perf_counter() - t0)
    robot.reset(start)
    return 1e3 * statistics.median(times)


def _abs_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 |a - b| of two uint8 images."""
    return cv2.absdiff(a, b)


def parity(world: str, frames: int, figure: Path | None, width: int = 448, height: int = 256,
           fx: float = 188.0) -> None:
    """Print the EGL-against-TinyRenderer table for `world` (see the module docstring); write the figure."""
    cfg = replace(SimnavConfig(), camera={"width_px": width, "height_px": height, "fx_px": fx, "fy_px": fx})
    print(f"machine: {machine()}")
    print(f"before: {load()}")
    scenes: dict[str, Scene] = {}
    try:
        for renderer in ("tiny", "egl"):
            scenes[renderer] = open_scene(world, replace(cfg, camera={"renderer": renderer}))
            scenes[renderer].rig.sensor = None
        start = scenes["tiny"].world.spec.start
        variants = (("tiny", "tiny", True), ("egl (raw plugin images)", "egl", False),
                    ("egl (matched to tiny, default)", "egl", True))
        times: dict[str, list[float]] = {label: [] for label, _, _ in variants}
        diffs: dict[str, list[tuple[float, float]]] = {label: [] for label, _, _ in variants}
        depth_err: list[float] = []
        shown: dict[str, StereoFrame] = {}
        for k, T in enumerate(poses(start, frames + 1)):
            got: dict[str, StereoFrame] = {}
            for label, renderer, match in variants:
                rig = scenes[renderer].rig
                rig.match_tiny_renderer = match and renderer == "egl"
                t0 = time.perf_counter()
                got[label] = rig.render(T)
                if k:  # the first pose warms up (texture upload, first allocations)
                    times[label].append(time.perf_counter() - t0)
            ref = got["tiny"]
            for label, frame in got.items():
                diffs[label].append((float(_abs_diff(frame.left_rgb, ref.left_rgb).mean()),
                                     float(_abs_diff(frame.right_rgb, ref.right_rgb).mean())))
            hit = (ref.segmentation >= 0) & (got["egl (matched to tiny, default)"].segmentation >= 0)
            depth_err.append(float(np.median(np.abs(ref.depth_m - got["egl (raw plugin images)"].depth_m)[hit])))
            if k == 0:
                shown = got
    finally:
        for scene in scenes.values():
            scene.close()
    print(f"after: {load()}")
    print(f"world {world} from its start pose along an arc, {width}x{height} px, {frames} poses (+1 warm-up), "
          f"sensor model off; ms: median of StereoRig.render (both eyes, with segmentation and metric depth); "
          f"diff: mean over poses of the mean absolute difference to TinyRenderer's image, 8-bit grey levels "
          f"(parity tolerance {RENDER_PARITY_TOLERANCE_GREY:g})\n")
    rows = []
    for label, _, _ in variants:
        left, right = np.mean(diffs[label], axis=0)
        rows.append((label, f"{1e3 * statistics.median(times[label]):.1f}", f"{left:.2f}", f"{right:.2f}"))
    print(markdown_table(("renderer", "ms per stereo pair", "left: mean abs diff to tiny",
                          "right: mean abs diff to tiny"), rows))
    print(f"\ndepth: median |tiny - egl| over hit pixels {statistics.median(depth_err):.1e} m")
    if figure is not None:
        write_figure(figure, shown["tiny"].left_rgb, shown["egl (matched to tiny, default)"].left_rgb)
        print(f"wrote {figure}")


def culling(worlds: list[str], frames: int, width: int = 448, height: int = 256, fx: float = 188.0) -> None:
    """Print the culled-against-full TinyRenderer table (see the module docstring)."""
    cfg = replace(SimnavConfig(), camera={"width_px": width, "height_px": height, "fx_px": fx, "fy_px": fx,
                                          "renderer": "tiny"})
    print(f"machine: {machine()}")
    print(f"before: {load()}")
    rows = []
    rng = np.random.default_rng(0)
    for world in worlds:
        with open_scene(world, cfg) as scene:
            rig, culler = scene.rig, scene.rig.culler
            rig.sensor = None
            xmin, ymin, xmax, ymax = scene.world.spec.bounds_xy
            culled, full, hidden, identical = [], [], [], True
            for k in range(frames + 1):
                world_T_robot = Pose2D(rng.uniform(xmin, xmax), rng.uniform(ymin, ymax),
                                       rng.uniform(-np.pi, np.pi)).matrix()
                world_T_cam = world_T_robot @ rig.robot_T_cam
                hidden.append(int(culler.outside([world_T_cam, world_T_cam @ rig.left_T_right]).sum()))
                frames_of = []
                for use, times in ((culler, culled), (None, full)):
                    rig.culler = use
                    t0 = time.perf_counter()
                    frames_of.append(rig.render(world_T_robot))
                    if k:  # the first pose warms up (texture upload, first allocations)
                        times.append(time.perf_counter() - t0)
                a, b = frames_of
                identical &= all(np.array_equal(x, y) for x, y in (
                    (a.left_rgb, b.left_rgb), (a.right_rgb, b.right_rgb), (a.depth_m, b.depth_m),
                    (a.segmentation, b.segmentation)))
            rig.culler = culler
            ms_culled, ms_full = 1e3 * statistics.median(culled), 1e3 * statistics.median(full)
            rows.append((world, str(len(culler.body_ids)), f"{statistics.median(hidden):.0f}", f"{ms_full:.1f}",
                         f"{ms_culled:.1f}", f"{ms_full / ms_culled:.2f}x", "yes" if identical else "NO"))
    print(f"after: {load()}")
    print(f"TinyRenderer, {width}x{height} px, {frames} random poses per world (+1 warm-up), sensor model off; "
          f"ms: median of StereoRig.render (both eyes, with segmentation and metric depth)\n")
    print(markdown_table(("world", "static bodies", "hidden (median)", "ms per pair, all drawn", "ms per pair, culled",
                          "speed-up", "bit-identical frames"), rows))


def write_figure(path: Path, tiny: np.ndarray, egl: np.ndarray) -> None:
    """TinyRenderer | EGL | 4 x |difference| side by side, labelled, as a PNG (RGB inputs, uint8).

    To keep the file small, the panels show the middle two thirds of the columns and leave out the top third of
    the rows (sky, white in both); the difference panel is grey (the mean over the channels).
    """
    mean_diff = _abs_diff(tiny, egl).mean()
    h, w = tiny.shape[:2]
    rows, cols = slice(h // 3, h), slice(w // 6, w - w // 6)
    tiny, egl = tiny[rows, cols], egl[rows, cols]
    diff = cv2.convertScaleAbs(_abs_diff(tiny, egl).mean(axis=2), alpha=4.0)
    diff = cv2.cvtColor(diff, cv2.COLOR_GRAY2RGB)
    panels = []
    for image, text in ((tiny, "TinyRenderer"), (egl, "EGL (matched)"),
                        (diff, f"|difference| x4 (frame mean {mean_diff:.1f})")):
        panel = np.ascontiguousarray(image[:, :, ::-1])
        cv2.putText(panel, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(panel, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        panels.append(panel)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.concatenate(panels, axis=1), [cv2.IMWRITE_PNG_COMPRESSION, 9])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few frames per configuration")
    parser.add_argument("--parity", action="store_true", help="compare EGL against TinyRenderer instead")
    parser.add_argument("--world", default="barn:1", help="world of --parity (default barn:1)")
    parser.add_argument("--figure", type=Path, default=None, help="--parity: write the side-by-side PNG here")
    parser.add_argument("--culling", action="store_true", help="time view-frustum culling instead")
    parser.add_argument("--worlds", nargs="+", default=["barn:1", "barn:101", "barn:201", "office", "warehouse"],
                        help="worlds of --culling")
    parser.add_argument("--frames", type=int, default=None, help="frames per configuration (default 30, quick 5)")
    parser.add_argument("--renderers", default="tiny,egl", help="comma-separated: tiny, egl")
    parser.add_argument("--scene", choices=("world", "standin"), default="world",
                        help=f"world: {WORLD} from the world builder (stand-in if unavailable); standin: primitives")
    args = parser.parse_args(argv)
    frames = args.frames or (5 if args.quick else 30)
    if args.parity:
        parity(args.world, args.frames or (5 if args.quick else 20), args.figure)
        return
    if args.culling:
        culling(args.worlds, args.frames or (5 if args.quick else 20))
        return
    resolutions = RESOLUTIONS[:2] if args.quick else RESOLUTIONS

    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}, pybullet {p.getAPIVersion()}")
    rows = []
    physics_ms = None
    scene = ""
    for renderer in args.renderers.split(","):
        try:
            client = connect(renderer=renderer)
        except SimnavError as exc:
            print(f"renderer {renderer}: skipped ({exc})")
            continue
        try:
            start, _, lighting, scene = build_scene(client, np.random.default_rng(0), args.scene)
            # Render-only timings come first so the robot body does not move between render configs.
            robot = JackalRobot(client, RobotConfig(), 240, start)
            for width, height, fx in resolutions:
                for label, sensor in (("off", None), ("zed2", SensorModel(SensorConfig(), np.random.default_rng(0)))):
                    full, bare = time_render(client, renderer, width, height, fx, lighting, start, frames, sensor)
                    rows.append((renderer, f"{width}x{height}", label, full, bare))
            p.removeBody(robot.body_id, physicsClientId=client)
            if physics_ms is None:
                physics_ms = time_physics(client, start, 240 if args.quick else 2400)
        finally:
            disconnect(client)

    print(f"scene: {scene}; {frames} frames per row, median; overhead = render() / two bare getCameraImage - 1\n")
    print("| renderer | resolution | sensor model | StereoFrame render (ms) | 2x bare getCameraImage (ms) | overhead |")
    print("|---|---|---|---|---|---|")
    for renderer, res, label, full, bare in rows:
        print(f"| {renderer} | {res} | {label} | {full:.1f} | {bare:.1f} | {100 * (full / bare - 1):+.1f}% |")
    if physics_ms is not None:
        print(f"\nphysics step with the robot (apply_control + stepSimulation, 240 Hz): {physics_ms:.3f} ms")


if __name__ == "__main__":
    main()
