"""Mapping and planning time per control tick, in a closed loop on BARN worlds with synthetic perception.

No simulator: the robot is a kinematic unicycle (acceleration-limited, 10 Hz control), and "perception" is the
visible surface of the BARN cylinders voxelised in the camera ROI (a z-buffer over a coarse image keeps only what
the left eye sees), i.e. what the oracle backend would report. Each tick: project the occupancy, update the rolling
local costmap and the fixed global one, replan globally when due, run DWA. Reports the median and p95 of each
stage (ms) as a markdown table, plus each world's outcome.

    python benchmarks/planning.py [--worlds 1 100 200] [--fast] [--level 4]
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import platform
import time
from pathlib import Path

import numpy as np

from simnav.body import JACKAL
from simnav.config import CameraConfig, CostmapConfig, DwaConfig, GlobalPlannerConfig, OccupancyConfig, RobotConfig
from simnav.mapping import Costmap, Observation
from simnav.planning import DwaPlanner, GlobalPlanner
from simnav.resources import worlds_dir
from simnav.types import CameraModel, Pose2D, Twist
from simnav.voxels import OccupancyPyramid, VoxelGridSpec, voxelize_points

log = logging.getLogger("benchmarks.planning")

# The BARN worlds shipped with simnav (worlds/barn/README.md).
BARN = worlds_dir() / "barn"
ROBOT_R_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def cylinder_surface(centres: np.ndarray, radius: float, height: float, step: float = 0.02) -> np.ndarray:
    """(N, 3) world points on the side surfaces of vertical cylinders standing on the ground."""
    n_around = max(8, math.ceil(2 * math.pi * radius / step))
    ang = np.arange(n_around) * 2 * math.pi / n_around
    zs = np.arange(0.0, height + 1e-9, step * 2)
    ring = np.stack([radius * np.cos(ang), radius * np.sin(ang)], axis=1)
    ring = np.repeat(ring, len(zs), axis=0)
    z = np.tile(zs, n_around)
    local = np.column_stack([ring, z])
    base = np.column_stack([centres[:, :2], np.zeros(len(centres))])
    return (base[:, None, :] + local[None]).reshape(-1, 3)


def visible_occupancy(points_world: np.ndarray, world_T_cam: np.ndarray, camera: CameraModel,
                      spec: VoxelGridSpec, zbuf_px: int = 4) -> OccupancyPyramid:
    """Voxelise the points the left eye sees (a z-buffer at 1/zbuf_px resolution removes hidden ones)."""
    c_T_w = np.linalg.inv(world_T_cam)
    cam = points_world @ c_T_w[:3, :3].T + c_T_w[:3, 3]
    cam = cam[cam[:, 2] > camera.near_m]
    u = camera.fx_px * cam[:, 0] / cam[:, 2] + camera.cx_px
    v = camera.fy_px * cam[:, 1] / cam[:, 2] + camera.cy_px
    inside = (u >= 0) & (u < camera.width_px) & (v >= 0) & (v < camera.height_px)
    cam, u, v = cam[inside], u[inside], v[inside]
    w = math.ceil(camera.width_px / zbuf_px)
    pix = (v // zbuf_px).astype(np.int64) * w + (u // zbuf_px).astype(np.int64)
    depth = np.full(w * math.ceil(camera.height_px / zbuf_px), np.inf)
    np.minimum.at(depth, pix, cam[:, 2])
    seen = cam[:, 2] <= depth[pix] + 0.1
    return OccupancyPyramid.from_finest(voxelize_points(cam[seen], spec), spec)


def run_world(index: int, dwa_cfg: DwaConfig, robot_cfg: RobotConfig, level: int, barn_dir: Path = BARN,
              max_time_s: float = 100.0) -> tuple[dict, dict]:
    """Drive one BARN world; return (outcome, per-stage ms lists)."""
    world = json.loads((barn_dir / f"world_{index:03d}.json").read_text())
    centres = np.array(world["cylinder_centres_xyz_m"])
    radius = world["cylinder_radius_m"]
    surface = cylinder_surface(centres, radius, 0.5)
    sx, sy, syaw = world["start_xy_yaw"]
    goal = np.array(world["goal_xy"])
    ccfg = CostmapConfig()
    camera = CameraConfig().model()
    spec = OccupancyConfig().grid()
    robot_T_cam = np.eye(4)
    robot_T_cam[:3, :3] = ROBOT_R_OPTICAL
    robot_T_cam[:3, 3] = (0.2, 0.0, 0.3)
    local = Costmap.local(ccfg, (sx, sy))
    glob = Costmap.covering(ccfg, np.array([[sx, sy], goal]), margin_m=3.0)
    gp = GlobalPlanner(GlobalPlannerConfig())
    dwa = DwaPlanner(dwa_cfg, robot_cfg)
    pose, twist = Pose2D(sx, sy, syaw), Twist()
    dt = 0.1
    ms: dict[str, list[float]] = {k: [] for k in ("project", "local update", "global update", "inflate",
                                                  "global plan", "dwa")}
    collided = False
    outcome = "timeout"
    t_s = 0.0
    for tick in range(int(max_time_s / dt)):
        t_s = tick * dt
        w_T_c = pose.matrix() @ robot_T_cam
        pyr = visible_occupancy(surface, w_T_c, camera, spec)
        t0 = time.perf_counter()
        obs = Observation.from_occupancy(pyr, w_T_c, camera, ccfg, level=level)
        t1 = time.perf_counter()
        local.integrate(obs, (pose.x_m, pose.y_m))
        t2 = time.perf_counter()
        glob.integrate(obs, (pose.x_m, pose.y_m))
        t3 = time.perf_counter()
        _ = local.cost, glob.cost
        t4 = time.perf_counter()
        pr = gp.update((pose.x_m, pose.y_m), goal, glob, t_s)
        t5 = time.perf_counter()
        res = dwa.plan(pose, twist, pr.path, goal, local, dt)
        t6 = time.perf_counter()
        for key, a, b in (("project", t0, t1), ("local update", t1, t2), ("global update", t2, t3),
                          ("inflate", t3, t4), ("dwa", t5, t6)):
            ms[key].append((b - a) * 1e3)
        if pr.replanned:
            ms["global plan"].append((t5 - t4) * 1e3)
        if math.hypot(goal[0] - pose.x_m, goal[1] - pose.y_m) <= world["goal_tolerance_m"]:
            outcome = "goal"
            break
        pose, twist = step(pose, twist, res.cmd, dt, robot_cfg)
        if touches(pose, centres, radius):
            collided = True
    return {"world": index, "outcome": outcome, "time_s": round(t_s, 1), "collision": collided,
            "recoveries": dwa.recoveries}, ms


def step(pose: Pose2D, twist: Twist, cmd: Twist, dt: float, cfg: RobotConfig, substeps: int = 10) -> tuple[Pose2D,
                                                                                                        Twist]:
    x, y, yaw, v, w = pose.x_m, pose.y_m, pose.yaw_rad, twist.v_mps, twist.w_radps
    h = dt / substeps
    for _ in range(substeps):
        v += float(np.clip(cmd.v_mps - v, -cfg.max_acc_mps2 * h, cfg.max_acc_mps2 * h))
        w += float(np.clip(cmd.w_radps - w, -cfg.max_alpha_radps2 * h, cfg.max_alpha_radps2 * h))
        yaw += w * h
        x += v * math.cos(yaw) * h
        y += v * math.sin(yaw) * h
    return Pose2D(x, y, yaw), Twist(v, w)


def touches(pose: Pose2D, centres: np.ndarray, radius: float) -> bool:
    """Whether the robot's outline (no planner padding) overlaps any cylinder."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    d = centres[:, :2] - [pose.x_m, pose.y_m]
    lx, ly = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
    qx = np.maximum(np.abs(lx) - JACKAL.length_m / 2, 0.0)
    qy = np.maximum(np.abs(ly) - JACKAL.width_m / 2, 0.0)
    return bool(np.any(np.hypot(qx, qy) < radius))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, nargs="+", default=[1, 100, 200])
    parser.add_argument("--fast", action="store_true", help="Jackal hardware limits (2 m/s, 4 rad/s, 12 vx samples)")
    parser.add_argument("--level", type=int, default=4, help="octree level the costmap reads (1..4)")
    parser.add_argument("--barn-dir", type=Path, default=BARN, help="folder of world_NNN.json files")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    limits = JACKAL.limits
    dwa_cfg = (DwaConfig(max_v_mps=limits.max_v_mps, max_w_radps=limits.max_w_radps, v_samples=12)
               if args.fast else DwaConfig())
    robot_cfg = (RobotConfig(max_acc_mps2=limits.max_acc_mps2, max_alpha_radps2=limits.max_alpha_radps2)
                 if args.fast else RobotConfig())
    outcomes, all_ms = [], {}
    for index in args.worlds:
        outcome, ms = run_world(index, dwa_cfg, robot_cfg, args.level, args.barn_dir)
        outcomes.append(outcome)
        for key, values in ms.items():
            all_ms.setdefault(key, []).extend(values)
    print(f"Machine: {platform.processor() or platform.machine()}, numpy {np.__version__}; "
          f"DWA max_v_mps {dwa_cfg.max_v_mps} m/s, level {args.level}\n")
    print("| stage | median ms | p95 ms | calls |\n|---|---:|---:|---:|")
    for key, values in all_ms.items():
        if values:
            print(f"| {key} | {np.median(values):.1f} | {np.percentile(values, 95):.1f} | {len(values)} |")
    print("\n| world | outcome | time s | collision | recoveries |\n|---:|---|---:|---|---:|")
    for o in outcomes:
        print(f"| {o['world']} | {o['outcome']} | {o['time_s']} | {o['collision']} | {o['recoveries']} |")


if __name__ == "__main__":
    main()
