"""Configuration: one frozen dataclass per component, YAML presets over the defaults, a strict loader.

Every field states its unit in its name or its comment. Fields may carry validation metadata made with
`spec(...)`: `ge` / `gt` / `le` / `lt` bounds and `choices` (checked on each item of a list), and `min_len`. The
loader rejects unknown keys, missing required keys, wrong types and out-of-range values with a ConfigError that
names the dotted key and what is allowed. The same loader reads the sweep and tune files (simnav.experiments.specs).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import numbers
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml

from simnav.body import JACKAL
from simnav.errors import ConfigError
from simnav.io import atomic_write_bytes
from simnav.plugins import is_plugin_spec
from simnav.types import CameraModel
from simnav.voxels import VoxelGridSpec

T = TypeVar("T")


def spec(default: Any = dataclasses.MISSING, *, ge: float | None = None, gt: float | None = None,
         le: float | None = None, lt: float | None = None, choices: tuple[Any, ...] | None = None,
         min_len: int | None = None, doc: str = "") -> Any:
    """A dataclass field with a default and validation metadata (bounds, allowed values, a description).

    Bounds and choices apply to each item of a list value; `min_len` is the fewest items a list or mapping holds.
    Leaving `default` out makes the key required.
    """
    meta = {"ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices, "min_len": min_len, "doc": doc}
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for sequence defaults so configs stay immutable")
    return field(default=default, metadata=meta)


# ---------------------------------------------------------------------------------------------------------------
# Simulation components
# ---------------------------------------------------------------------------------------------------------------


#: Widest field of view a camera may have (degrees, along either image axis).
MAX_FOV_DEG = 170.0


#: The renderer-parity contract images are made under (docs/results/renderers.md). TinyRenderer's look is the
#: reference; the EGL renderer's images are reshaded to it (simnav.sim.parity). Under one version, images of the
#: same world, pose and lighting from the two renderers differ by at most RENDER_PARITY_TOLERANCE_GREY (mean
#: absolute difference over the image, 8-bit grey levels; tests/sim/test_parity.py measures it). A change to
#: either renderer's look that breaks that gets a new version.
RENDER_PARITY = "tiny-look/1"
#: Mean absolute image difference (8-bit grey levels) the two renderers stay within under RENDER_PARITY. Most of
#: what remains is texture filtering: EGL samples textures trilinearly, TinyRenderer takes the nearest texel.
RENDER_PARITY_TOLERANCE_GREY = 8.0


def renderer_parity(renderer: str, parity: str | None = None) -> str | None:
    """The parity contract images of `renderer` were made under, given what their record says (`parity`).

    Records written before the contract existed say nothing: TinyRenderer's images were the reference look
    already, EGL's were the plugin's raw images (no contract).
    """
    if parity:
        return parity
    return RENDER_PARITY if renderer == "tiny" else None


def renderers_agree(renderer_a: str, parity_a: str | None, renderer_b: str, parity_b: str | None) -> bool:
    """Whether images from two records may stand in for each other: the same renderer, or parity holds.

    Parity holds when both records were made under today's contract (RENDER_PARITY): then the two renderers'
    images differ by at most RENDER_PARITY_TOLERANCE_GREY on the same scene.
    """
    if renderer_a == renderer_b:
        return True
    return renderer_parity(renderer_a, parity_a) == renderer_parity(renderer_b, parity_b) == RENDER_PARITY


@dataclass(frozen=True)
class CameraConfig:
    """Intrinsics of the ZED2-like rectified stereo pair and its renderer.

    The default is ZED2 VGA (672x376, fx 266 px) scaled by 2/3 to 448x256 with fx = fy = 188 px, which gives a
    100 degree horizontal field of view: TinyRenderer draws a pair in about 40 ms at this size on 2 cores,
    against about 90 ms at full VGA, which leaves room for perception at 10 Hz.
    """

    width_px: int = spec(448, ge=16, le=4096)
    height_px: int = spec(256, ge=16, le=4096)
    fx_px: float = spec(188.0, gt=0.0, doc="focal length along u (px)")
    fy_px: float = spec(188.0, gt=0.0, doc="focal length along v (px)")
    cx_px: float | None = spec(None, doc="principal point u (px); None = image centre (width-1)/2")
    cy_px: float | None = spec(None, doc="principal point v (px); None = image centre (height-1)/2")
    baseline_m: float = spec(0.12, gt=0.0, le=2.0)
    near_m: float = spec(0.05, gt=0.0, doc="near clip plane (m); 0 gives NaN depth in pybullet")
    far_m: float = spec(20.0, gt=0.0, le=1000.0, doc="far clip plane (m); depth is far_m where nothing is hit")
    renderer: str = spec("tiny", choices=("auto", "tiny", "egl"),
                         doc="tiny: TinyRenderer (CPU, one thread); egl: pybullet's EGL plugin, its images matched "
                             "to TinyRenderer's (docs/results/renderers.md); auto: egl where its plugin loads, "
                             "else tiny. A run records the renderer it used, never auto")
    parallel_eyes: bool = spec(False, doc="tiny: render the right eye in a second process that holds a copy of the "
                                          "world, in parallel with the left (the same images; the pair in about "
                                          "one eye's time when a core is free). Leave off for sweeps that already "
                                          "run a trial per core")

    def __post_init__(self) -> None:
        # A pinhole camera sees less than 180 degrees; past 170 the renderer's images are meaningless.
        for name, size in (("fx_px", self.width_px), ("fy_px", self.height_px)):
            fov_deg = 2 * math.degrees(math.atan(size / (2 * getattr(self, name))))
            if fov_deg > MAX_FOV_DEG:
                raise ValueError(f"{name} {getattr(self, name):g} px gives a {fov_deg:.1f} degree field of "
                                 f"view over {size} px (at most {MAX_FOV_DEG:g}); use a focal length of at least "
                                 f"{size / (2 * math.tan(math.radians(MAX_FOV_DEG / 2))):.1f} px")

    def model(self) -> CameraModel:
        """The CameraModel these settings describe (principal point resolved)."""
        if self.far_m <= self.near_m:
            raise ConfigError(f"camera.far_m: must be greater than camera.near_m ({self.near_m}), got {self.far_m}")
        cx = (self.width_px - 1) / 2 if self.cx_px is None else self.cx_px
        cy = (self.height_px - 1) / 2 if self.cy_px is None else self.cy_px
        return CameraModel(self.width_px, self.height_px, self.fx_px, self.fy_px, float(cx), float(cy),
                           self.baseline_m, self.near_m, self.far_m)


@dataclass(frozen=True)
class CameraMountConfig:
    """Where the stereo pair sits on the robot (robot frame: x forward, y left, z up; origin on the ground).

    The position is the midpoint between the two optical centres; the eyes sit at +-baseline/2 along robot y.
    The default puts them 0.30 m above the ground, in front of and above every link so TinyRenderer never
    renders from inside the robot.
    """

    x_m: float = spec(0.20, ge=-1.0, le=1.0)
    y_m: float = spec(0.0, ge=-1.0, le=1.0)
    z_m: float = spec(0.30, gt=0.0, le=3.0)
    pitch_rad: float = spec(0.0, ge=-1.2, le=1.2, doc="downward tilt is positive (rad)")


@dataclass(frozen=True)
class SensorConfig:
    """Photometric sensor model applied to rendered images; the default has ZED2-like strength.

    `configs/sensor/ideal.yaml` turns every effect off; `configs/sensor/zed2.yaml` restates the defaults.
    """

    noise_std: float = spec(2.0, ge=0.0, le=50.0, doc="additive Gaussian noise, std in 8-bit grey levels")
    shot_noise: float = spec(0.02, ge=0.0, le=1.0, doc="signal-dependent noise: std = shot_noise*sqrt(I*255)")
    exposure_mismatch: float = spec(0.03, ge=0.0, le=0.5, doc="std of the right eye's relative gain vs the left")
    brightness_offset_std: float = spec(2.0, ge=0.0, le=50.0, doc="std of the right eye's offset (grey levels)")
    blur_sigma_px: float = spec(0.5, ge=0.0, le=5.0, doc="Gaussian optical blur (px); 0 disables it")
    vignetting: float = spec(0.1, ge=0.0, le=0.9, doc="relative darkening at the image corners")


@dataclass(frozen=True)
class RobotConfig:
    """The simulated Jackal's drive: command limits and wheel parameters.

    The body itself (outline, wheels, masses) is `simnav.body.JACKAL`, not a setting. The velocity and acceleration
    limits are those of the simulated drive, at most the hardware's (`JACKAL.limits`: 2.0 m/s, 4.0 rad/s,
    20 m/s^2); the DWA planner's dynamic window uses these same accelerations.
    """

    max_v_mps: float = spec(2.0, gt=0.0, le=JACKAL.limits.max_v_mps)
    max_w_radps: float = spec(4.0, gt=0.0, le=JACKAL.limits.max_w_radps)
    max_acc_mps2: float = spec(10.0, gt=0.0, le=JACKAL.limits.max_acc_mps2, doc="linear acceleration limit (m/s^2)")
    max_alpha_radps2: float = spec(20.0, gt=0.0, le=80.0, doc="angular acceleration limit (rad/s^2)")
    wheel_friction: float = spec(1.0, gt=0.0, le=10.0, doc="lateral/longitudinal friction coefficient")
    wheel_axial_friction_ratio: float = spec(0.2, gt=0.0, le=1.0,
                                             doc="wheel friction along the axle / along the rolling direction; "
                                                 "<1 lets four fixed wheels skid-turn evenly at every heading")
    motor_force_n: float = spec(40.0, gt=0.0, doc="max wheel motor torque (N m)")
    skid_factor: float = spec(1.0, ge=1.0, le=3.0,
                              doc="effective track / geometric track; >1 when wheel slip resists turning")


@dataclass(frozen=True)
class PhysicsConfig:
    """Physics stepping."""

    rate_hz: int = spec(240, ge=30, le=2000)
    gravity_mps2: float = spec(9.81, ge=0.0, le=30.0)
    solver_iterations: int = spec(50, ge=1, le=500)


@dataclass(frozen=True)
class OccupancyConfig:
    """The camera-frame voxel ROI of ground truth and perception (see simnav.voxels for the convention).

    Defaults: 64^3 voxels of 0.1 m, x in [-3.2, 3.2), y in [-6.2, 0.2), z in [0, 6.4) m. That is the paper's
    own-robot grid shifted 0.1 m down for our camera 0.30 m above the ground: the lowest voxel row spans
    0.10-0.20 m above the floor, so 10 cm obstacles are in the grid and the floor is not. The paper's own
    preset (y in [-6.3, 0.1)) is configs/occupancy/paper-own-robot.yaml. It must match the network's
    model config (configs/models/sim.yaml); checkpoints refuse another ROI.
    """

    n_voxels: int = spec(64, choices=(8, 16, 32, 64, 128))
    voxel_size_m: float = spec(0.1, ge=0.01, le=5.0, doc="finest voxel edge (m); below 1 cm the 64^3 grid spans "
                                                            "less than the robot")
    x_min_m: float = spec(-3.2)
    y_min_m: float = spec(-6.2)
    z_min_m: float = spec(0.0, ge=0.0)

    def grid(self) -> VoxelGridSpec:
        """The VoxelGridSpec these settings describe."""
        return VoxelGridSpec(self.n_voxels, self.voxel_size_m, self.x_min_m, self.y_min_m, self.z_min_m)


@dataclass(frozen=True)
class WorldConfig:
    """How worlds are dressed when built: texture strength and randomisation."""

    texture_strength: float | None = spec(None, ge=0.0, le=1.0,
                                          doc="overrides every surface's texture contrast; None keeps the world's")
    texture_px: int = spec(256, choices=(64, 128, 256, 512, 1024), doc="texture image size (px)")
    randomize_textures: bool = spec(False, doc="draw new texture patterns and colours from the seed")
    randomize_lighting: bool = spec(False, doc="draw the light direction and shading from the seed")
    light_direction: tuple[float, float, float] = spec((0.4, -0.3, 1.0), doc="direction towards the light")


@dataclass(frozen=True)
class SgbmConfig:
    """OpenCV StereoSGBM settings of the classical `sgbm` perception backend (the paper's standard pipeline).

    P1 and P2 are `p1_factor * block_size^2` and `p2_factor * block_size^2` on the grey image, OpenCV's
    recommended smoothness penalties. 64 disparities at the default camera (fx 188 px, b 0.12 m) reach down
    to 0.35 m.
    """

    num_disparities: int = spec(64, ge=16, le=512, doc="search range (px), a multiple of 16")
    block_size: int = spec(5, ge=1, le=21, doc="matching block edge (px), odd")
    p1_factor: int = spec(8, ge=0, le=64)
    p2_factor: int = spec(32, ge=0, le=256)
    uniqueness_ratio: int = spec(10, ge=0, le=100, doc="margin (%) by which the best match must win")
    speckle_window_size: int = spec(100, ge=0, le=1000, doc="max size (px) of a disparity blob treated as noise")
    speckle_range: int = spec(2, ge=0, le=64)
    disp12_max_diff: int = spec(1, ge=-1, le=64, doc="left-right consistency tolerance (px); -1 disables it")
    pre_filter_cap: int = spec(63, ge=1, le=63)
    mode: str = spec("sgbm3way", choices=("sgbm", "sgbm3way", "hh", "hh4"))
    max_depth_m: float = spec(20.0, gt=0.0, doc="points farther than this are dropped (m)")
    # Blank sky under the zed2 sensor model has a 5x5 grey-level std of about 2.7 (median) and 4-6 (90th
    # percentile); textured surfaces 3-8 (median), painted walls 3-4. 4.0 drops most blank-surface matches.
    texture_threshold: float = spec(4.0, ge=0.0, le=100.0,
                                    doc="pixels whose block has a grey-level std below this are invalid; 0 keeps all")

    def __post_init__(self) -> None:
        if self.num_disparities % 16:
            raise ValueError(f"num_disparities must be a multiple of 16, got {self.num_disparities}")
        if self.block_size % 2 == 0:
            raise ValueError(f"block_size must be odd, got {self.block_size}")


#: The perception backends simnav ships (simnav.perception.factory builds them).
BUILTIN_BACKENDS = ("oracle", "sgbm", "stereovoxelnet")


class BackendChoices(tuple):
    """The allowed values of `perception.backend`: the built-in names, and any plug-in spec.

    A tuple, so the loader's `choices` check and its message (which lists the items) work unchanged; `in` also
    accepts every `package.module:callable` and `path/to/file.py[:callable]` (simnav.plugins.is_plugin_spec).
    """

    def __contains__(self, value: object) -> bool:
        return tuple.__contains__(self, value) or (isinstance(value, str) and is_plugin_spec(value))


@dataclass(frozen=True)
class PerceptionConfig:
    """Which perception backend turns stereo pairs into occupancy, and its settings.

    `backend` is a built-in name or a plug-in: `package.module:callable` or `path/to/file.py[:callable]`
    (default callable `build_perceiver`), called with the resolved SimnavConfig; it returns a Perceiver
    (simnav.perception.base, docs/perception-plugins.md). A plug-in reads its own settings from `options`.
    """

    backend: str = spec("stereovoxelnet",
                        choices=BackendChoices((*BUILTIN_BACKENDS, "package.module:callable",
                                                "path/to/file.py[:callable]")),
                        doc="stereovoxelnet: the shipped network (needs the default 448x256 camera); sgbm: the "
                            "classical pipeline; oracle: the renderer's true depth; or a plug-in")
    checkpoint: str | None = spec(None, doc="StereoVoxelNet checkpoint path (or a plug-in's, if it reads one); "
                                            "None = the shipped one")
    model: str = spec("lifted-sgbm-narrow", doc="StereoVoxelNet model preset (configs/models/NAME.yaml): the "
                      "checkpoint must fit it; with no checkpoint given, the preset's shipped one runs (sim: the "
                      "paper's architecture; lifted: simnav's geometric lifting; lifted-sgbm: that network also "
                      "given SGBM's points, which it runs inside its call; lifted-sgbm-rows: that with separable "
                      "feature convs and SGBM on the pair's rows averaged 4x; lifted-sgbm-narrow: that with a "
                      "16-channel quarter map)")
    feature_precision: str = spec("float32", choices=("float32", "bfloat16"),
                                  doc="the lifted network's 2D feature convs in this precision (bfloat16: "
                                      "about a fifth less of their time on CPUs with AVX512-BF16, the rest stays "
                                      "float32); the device profiles were calibrated in float32")
    threads: int = spec(2, ge=1, le=256, doc="threads of the backend (torch intra-op, OpenCV); a sweep with "
                        "several workers sets cores // workers unless its `set` or grid names this key")
    sgbm: SgbmConfig = field(default_factory=SgbmConfig)
    options: dict[str, Any] = field(default_factory=dict, metadata={
        "doc": "a plug-in backend's own settings, which it reads and checks itself, e.g. --set "
               "perception.options.num_disparities=48; the built-in backends ignore them"})


@dataclass(frozen=True)
class EarlyExitConfig:
    """How deep the octree decoder goes on the next tick (levels 1 = 8^3 ... 4 = 64^3).

    The region p' is a box in the camera frame (x right, y down, z forward, metres); a bound left as None spans
    the whole ROI, and `region_z_max_m` None is the near half of the ROI depth, as in the paper's code.
    """

    policy: str = spec("paper", choices=("paper", "always-full", "fixed", "hysteresis", "motion"))
    min_level: int = spec(1, ge=1, le=4)
    max_level: int = spec(4, ge=1, le=4)
    start_level: int = spec(4, ge=1, le=4, doc="level of the first tick")
    fixed_level: int = spec(4, ge=1, le=4, doc="the level of the `fixed` policy")
    threshold: float = spec(0.5, gt=0.0, lt=1.0, doc="occupancy probability that counts as occupied")
    region_x_half_width_m: float | None = spec(None, gt=0.0)
    region_y_min_m: float | None = spec(None)
    region_y_max_m: float | None = spec(None)
    region_z_max_m: float | None = spec(None, gt=0.0)
    clear_ticks_to_coarsen: int = spec(3, ge=1, le=100, doc="hysteresis: clear ticks in a row before going coarser")
    lookahead_s: float = spec(1.5, ge=0.0, le=20.0, doc="hysteresis: region depth grows by speed x this (s)")
    min_lookahead_m: float = spec(1.5, gt=0.0, doc="hysteresis: region depth at standstill (m)")
    skip_ticks_when_clear: int = spec(0, ge=0, le=50, doc="hysteresis: perception ticks skipped (the map and "
                                      "planner run on) once the region has stayed clear at min_level; 0 never")
    refresh_distance_m: float = spec(0.3, gt=0.0, doc="motion: distance driven since the last perceived tick "
                                     "before the next one, while the region is clear (m)")
    refresh_distance_near_m: float = spec(0.05, gt=0.0, doc="motion: the same while the region holds an obstacle (m)")
    refresh_yaw_rad: float = spec(0.05, gt=0.0, doc="motion: turn since the last perceived tick that forces a new "
                                  "one (rad)")
    max_skip_ticks: int = spec(5, ge=0, le=100, doc="motion: most perception ticks skipped in a row (0 never skips)")

    def __post_init__(self) -> None:
        if self.min_level > self.max_level:
            raise ValueError(f"min_level ({self.min_level}) exceeds max_level ({self.max_level})")

    def longest_skip_ticks(self) -> int:
        """The most perception ticks in a row the configured policy skips on purpose (0: it perceives every one).

        `hysteresis` skips `skip_ticks_when_clear` ticks at a time, `motion` at most `max_skip_ticks` in a row
        (simnav.perception.early_exit); the other policies never skip.
        """
        return {"hysteresis": self.skip_ticks_when_clear, "motion": self.max_skip_ticks}.get(self.policy, 0)


@dataclass(frozen=True)
class TrialConfig:
    """One closed-loop trial: rates, latency model, ending rules and what is logged."""

    control_rate_hz: float = spec(10.0, gt=0.0, le=240.0, doc="perception + planning ticks per simulated second")
    latency: str = spec("device", choices=("device", "none", "measured", "fixed", "scaled"),
                        doc="delay from image to wheels: the tick's executed work on the computer `device` "
                            "(the same on every host), none, this host's measured compute time, a fixed time, "
                            "or the measured time x latency_scale")
    device: str = spec("project-machine-epyc-4", doc="compute profile of `latency: device`: a name in "
                       "configs/devices/ or a profile YAML path (simnav.trials.device); project-machine-epyc-4 "
                       "has a stage for every shipped network preset")
    latency_fixed_s: float = spec(0.1, ge=0.0, le=10.0)
    latency_scale: float = spec(1.0, gt=0.0, le=100.0)
    end_on_collision: bool = spec(False, doc="end the trial at the first collision (BARN); else count and go on")
    timeout_s: float | None = spec(None, gt=0.0, doc="simulated-time limit (s); None = the world's")
    goal_tolerance_m: float | None = spec(None, gt=0.0, doc="success radius (m); None = the world's")
    stuck_time_s: float = spec(15.0, gt=0.0, doc="no progress for this long (s) ends the trial as stuck")
    stuck_progress_m: float = spec(0.25, gt=0.0, doc="progress towards the goal that resets the stuck timer (m)")
    stuck_progress: str = spec("geodesic", choices=("geodesic", "euclidean"),
                               doc="how that progress is measured: geodesic = along the shortest path the robot "
                                   "fits on the true map (driving round a wall towards a door is progress); "
                                   "euclidean = the straight-line distance to the goal (simnav's rule until "
                                   "2026-12-21, which ends such a detour as stuck)")
    motion_start_m: float = spec(0.1, ge=0.0, doc="BARN timer starts once the robot has moved this far (m)")
    agent: str = spec("stereo_dwa", doc="a built-in agent (stereo_dwa), a simnav.agents entry point, agents/NAME.py, "
                                        "path/to/file.py[:callable] or module:callable (simnav.agents.loading)")
    progress: bool = spec(True, doc="show a progress bar on long trials")
    score_perception: bool = spec(False, doc="score every perceived tick against the true depth: IoU and the "
                                             "recall of near obstacles (simnav.trials.perception_score)")
    score_range_m: float = spec(2.0, gt=0.0, le=20.0, doc="obstacles this near the camera count for near_recall (m)")
    score_tolerance_m: float = spec(0.1, ge=0.0, le=1.0,
                                    doc="a predicted obstacle this close to a true one counts as finding it (m)")

    def physics_steps_per_tick(self, physics_rate_hz: int) -> int:
        """Physics steps per control tick; the rates must divide exactly."""
        ratio = physics_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(f"physics.rate_hz ({physics_rate_hz}) must be an integer multiple of "
                              f"trial.control_rate_hz ({self.control_rate_hz:g}); e.g. 240 and 10")
        return int(round(ratio))


@dataclass(frozen=True)
class CostmapConfig:
    """2D costmaps built from camera-frame occupancy (defaults: the Jackal's move_base, docs/references.md).

    The footprint is the robot's outline (`simnav.body.JACKAL`, 0.51 x 0.43 m) grown by `footprint_padding_m` on
    every side, the planners' own safety margin. Cost values follow costmap_2d: 0 free, 1..252 inflated,
    253 inscribed, 254 lethal, 255 unknown. Each cell keeps a log-odds occupancy: a hit adds `hit_log_odds`, a
    miss (free space seen in the field of view) adds `miss_log_odds`; the cell is an obstacle at or above
    `occupied_log_odds`. With the defaults one frame marks an obstacle in unknown space, a well-established
    obstacle needs seven clear frames to go, and space that was seen free many times needs two hits.
    """

    resolution_m: float = spec(0.05, gt=0.0, le=1.0, doc="local (rolling) costmap cell edge (m)")
    size_m: float = spec(10.0, gt=0.0, le=200.0, doc="local rolling window edge, centred on the robot (m)")
    global_resolution_m: float = spec(0.1, gt=0.0, le=1.0, doc="global (fixed) costmap cell edge (m)")
    global_size_m: float = spec(40.0, gt=0.0, le=1000.0, doc="global costmap edge, centred on the start (m)")
    obstacle_min_height_m: float = spec(0.05, ge=0.0, doc="voxels lower than this are ground (m, world z)")
    obstacle_max_height_m: float = spec(0.45, gt=0.0, doc="voxels higher than this pass over the robot (m)")
    occupancy_threshold: float = spec(0.5, gt=0.0, lt=1.0, doc="voxel probability that counts as occupied")
    obstacle_range_m: float = spec(5.0, gt=0.0, doc="obstacles farther from the camera are not marked (m)")
    raytrace_range_m: float = spec(5.0, gt=0.0, doc="free space is cleared out to this range (m)")
    clearing: bool = spec(True, doc="clear cells seen free inside the field of view")
    bearing_bin_rad: float = spec(0.0087, gt=0.0, le=0.2, doc="angular bin of the polar clearing scan (rad)")
    clear_to: str = spec("first", choices=("first", "farthest"),
                         doc="along each bearing, clear the cells not hit this frame in front of the first obstacle "
                             "(first: what is behind it is occluded) or of the farthest one (farthest: a phantom in "
                             "front of a surface seen behind it is cleared, and so is what it hides)")
    hit_log_odds: float = spec(0.85, gt=0.0, le=10.0)
    miss_log_odds: float = spec(-0.4, ge=-10.0, lt=0.0)
    occupied_log_odds: float = spec(0.5, gt=0.0, le=10.0, doc="a cell at or above this is an obstacle")
    min_log_odds: float = spec(-1.0, ge=-20.0, lt=0.0, doc="clamp: how free a cell can get")
    max_log_odds: float = spec(3.0, gt=0.0, le=20.0, doc="clamp: how sure an obstacle can get")
    inflation_radius_m: float = spec(0.30, ge=0.0, le=5.0)
    inflation_decay_per_m: float = spec(10.0, gt=0.0, le=100.0,
                                        doc="exponential decay rate of inflated cost (1/m; costmap_2d's "
                                            "cost_scaling_factor)")
    footprint_padding_m: float = spec(0.03, ge=0.0, le=0.5, doc="margin the planners add to the robot's outline "
                                                               "on every side (m)")

    def __post_init__(self) -> None:
        if self.obstacle_max_height_m <= self.obstacle_min_height_m:
            raise ValueError(f"obstacle_max_height_m ({self.obstacle_max_height_m}) must exceed "
                             f"obstacle_min_height_m ({self.obstacle_min_height_m})")
        if self.max_log_odds < self.occupied_log_odds:
            raise ValueError(f"max_log_odds ({self.max_log_odds}) must be at least occupied_log_odds "
                             f"({self.occupied_log_odds})")


@dataclass(frozen=True)
class GlobalPlannerConfig:
    """A* over the global costmap, giving DWA its path (the role of move_base's navfn)."""

    cost_factor: float = spec(3.0, ge=0.0, le=100.0,
                              doc="step cost = length x (1 + cost_factor x cell cost / 252), like navfn")
    replan_period_s: float = spec(1.0, gt=0.0, le=60.0, doc="replan at least this often (s)")
    max_deviation_m: float = spec(0.5, gt=0.0, doc="replan when the robot is farther than this from the path (m)")
    goal_search_radius_m: float = spec(0.5, ge=0.0, doc="a blocked goal moves to the nearest free cell this near (m)")
    max_expansions: int = spec(400_000, ge=1, doc="A* gives up (no path) after this many cell expansions")


@dataclass(frozen=True)
class DwaConfig:
    """Dynamic Window Approach local planner (base_local_planner TrajectoryPlannerROS with dwa: true).

    Defaults are the Jackal's move_base parameters (docs/references.md [Jackal]; the ROS name of each is in its
    description); the speed limits may go up to the Jackal's hardware limits of 2.0 m/s and 4.0 rad/s. The dynamic
    window uses the robot's own acceleration limits, `robot.max_acc_mps2` and `robot.max_alpha_radps2`. A rollout
    costs metres (meter_scoring): `path_weight` x path distance + `align_weight` x heading point's path distance
    + `goal_weight` x distance to go + `obstacle_weight_m` x the 0..254 footprint cost
    + `speed_weight_s` x (max_v_mps - v).
    """

    sim_time_s: float = spec(2.0, gt=0.0, le=10.0, doc="rollout horizon (s; sim_time)")
    sim_granularity_m: float = spec(0.05, gt=0.0, le=1.0,
                                    doc="largest step between rollout poses (m); at most the local cell size, so "
                                        "no footprint sample can step over a cell")
    angular_sim_granularity_rad: float = spec(0.1, gt=0.0, le=1.0, doc="largest turn between rollout poses (rad)")
    max_rollout_steps: int = spec(120, ge=2, le=2000, doc="cap on rollout poses per sample")
    v_samples: int = spec(8, ge=1, le=100, doc="forward speeds sampled over the window (vx_samples)")
    w_samples: int = spec(20, ge=1, le=200, doc="yaw rates sampled over the window (vtheta_samples)")
    max_v_mps: float = spec(0.5, gt=0.0, le=JACKAL.limits.max_v_mps, doc="fastest forward sample (m/s; max_vel_x)")
    min_v_mps: float = spec(0.1, ge=0.0, le=JACKAL.limits.max_v_mps,
                            doc="slowest forward sample besides stopping (m/s; min_vel_x)")
    max_w_radps: float = spec(1.57, gt=0.0, le=JACKAL.limits.max_w_radps, doc="fastest yaw rate (rad/s; max_vel_theta)")
    min_in_place_w_radps: float = spec(0.314, ge=0.0, le=JACKAL.limits.max_w_radps,
                                       doc="slowest in-place rotation (rad/s; min_in_place_vel_theta)")
    brake_acc_mps2: float | None = spec(None, gt=0.0, le=JACKAL.limits.max_acc_mps2,
                                        doc="deceleration for admissibility (m/s^2); None = robot.max_acc_mps2")
    escape_v_mps: float = spec(-0.5, ge=-JACKAL.limits.max_v_mps, lt=0.0,
                               doc="backing-up speed of the recovery (m/s; escape_vel)")
    path_weight: float = spec(0.75, ge=0.0, le=100.0, doc="weight of the end point's distance to the path "
                                                          "(pdist_scale)")
    goal_weight: float = spec(1.0, ge=0.0, le=100.0, doc="weight of the end point's distance to go along the path "
                                                         "(gdist_scale)")
    obstacle_weight_m: float = spec(0.1, ge=0.0, le=100.0, doc="metres of cost per unit of the max footprint cost "
                                                               "(0..254; occdist_scale)")
    align_weight: float = spec(0.75, ge=0.0, le=100.0, doc="weight of the heading point's distance to the path")
    speed_weight_s: float = spec(0.1, ge=0.0, le=100.0, doc="metres of cost per m/s below max_v_mps (s)")
    heading_lookahead_m: float = spec(0.325, ge=0.0, le=5.0, doc="heading point ahead of the end pose (m)")
    rotate_to_path_rad: float = spec(1.0, gt=0.0, le=3.2, doc="turn in place first when the path direction is "
                                                             "farther off the heading than this (rad)")
    turn_target_m: float = spec(0.5, ge=0.0, le=5.0, doc="a turn in place aims at the first path point this far "
                                                        "away (m): about a body length, so it turns along the path, "
                                                        "not toward the waypoint underfoot")
    xy_goal_tolerance_m: float = spec(0.25, gt=0.0, le=10.0)
    reject_any_collision: bool = spec(True, doc="reject a rollout that collides anywhere within sim_time "
                                                "(move_base); false keeps only the braking test (Fox et al.)")
    unknown_is_obstacle: bool = spec(False, doc="treat unknown cells as lethal in the local planner")
    stuck_timeout_s: float = spec(3.0, gt=0.0, le=120.0, doc="no progress this long starts the recovery (s)")
    progress_dist_m: float = spec(0.05, gt=0.0, le=5.0, doc="distance driven that counts as progress (m); turning "
                                                           "alone is none")
    recovery_heading_tolerance_rad: float = spec(0.3, gt=0.0, le=3.2, doc="rotate-in-place ends this close")
    recovery_rotate_max_s: float = spec(5.0, gt=0.0, le=60.0, doc="longest rotate-in-place phase (s)")
    recovery_backup_dist_m: float = spec(0.2, ge=0.0, le=5.0, doc="how far the recovery backs up (m)")
    max_perception_age_s: float | None = spec(None, gt=0.0, le=60.0,
                                              doc="newest perception older than this (s): brake to a stop at the "
                                                  "acceleration limits; None = the early-exit policy's longest "
                                                  "planned skip + 1 s (simnav.planning.safety)")

    def __post_init__(self) -> None:
        if self.min_v_mps > self.max_v_mps:
            raise ValueError(f"min_v_mps ({self.min_v_mps}) exceeds max_v_mps ({self.max_v_mps})")
        if self.min_in_place_w_radps > self.max_w_radps:
            raise ValueError(f"min_in_place_w_radps ({self.min_in_place_w_radps}) exceeds max_w_radps "
                             f"({self.max_w_radps})")
        if -self.escape_v_mps > self.max_v_mps:
            raise ValueError(f"|escape_v_mps| ({-self.escape_v_mps}) exceeds max_v_mps ({self.max_v_mps})")


@dataclass(frozen=True)
class DataConfig:
    """Synthetic stereo dataset generation (`simnav gen-data`): world mix, pose sampling, domain randomisation.

    Worlds are drawn per world index from the source weights (normalised; 0 turns a source off); each world gives
    `samples_per_world` consecutive samples. The split is decided per world (its source string), so no world is in
    two splits. Ranges are (low, high) and drawn uniformly per sample (sensor, camera jitter) or per world
    (texture strength). `num_samples` is the dataset's size; growing it extends the dataset (same config).
    """

    num_samples: int = spec(8000, ge=1, doc="samples in the dataset")
    samples_per_world: int = spec(16, ge=1, le=100000, doc="consecutive samples rendered in one built world")
    weight_cluttered: float = spec(0.35, ge=0.0, doc="share of procedural random:cluttered worlds")
    weight_corridor: float = spec(0.2, ge=0.0, doc="share of procedural random:corridor worlds")
    weight_office: float = spec(0.2, ge=0.0, doc="share of procedural random:office worlds")
    weight_mesh: float = spec(0.25, ge=0.0, doc="share of the shipped mesh worlds (mesh_worlds, uniformly)")
    weight_barn: float = spec(0.0, ge=0.0, doc="share of BARN worlds (barn_worlds, uniformly)")
    mesh_worlds: tuple[str, ...] = spec(("office", "warehouse", "yard"), doc="shipped world names")
    barn_worlds: tuple[int, ...] = spec((), doc="BARN indices drawn from when weight_barn > 0")
    val_fraction: float = spec(0.1, ge=0.0, le=1.0, doc="share of worlds (by a hash of their name) in val")
    test_fraction: float = spec(0.1, ge=0.0, le=1.0, doc="share of worlds (by a hash of their name) in test")
    train_worlds: tuple[str, ...] = spec(("office", "yard"), doc="world sources forced into the train split")
    val_worlds: tuple[str, ...] = spec((), doc="world sources forced into the val split")
    test_worlds: tuple[str, ...] = spec(("warehouse",), doc="world sources forced into the test split")
    near_obstacle_prob: float = spec(0.8, ge=0.0, le=1.0, doc="share of poses with an obstacle near_min..max away")
    near_min_m: float = spec(0.3, ge=0.0, doc="footprint clearance of a near pose, lower bound (m)")
    near_max_m: float = spec(3.0, gt=0.0, doc="footprint clearance of a near pose, upper bound (m)")
    face_obstacle_prob: float = spec(0.5, ge=0.0, le=1.0, doc="share of poses heading at the nearest obstacle")
    face_jitter_rad: float = spec(0.35, ge=0.0, le=3.2, doc="std of the heading around the obstacle direction")
    min_clearance_m: float = spec(0.05, ge=0.0, doc="least footprint clearance of any pose (m)")
    doorway_prob: float = spec(0.0, ge=0.0, le=1.0,
                               doc="share of poses before a doorway, aimed at it (worlds without one: the usual draw)")
    doorway_width_m: tuple[float, float] = spec((0.6, 1.5), doc="widths of the doorways poses are placed before (m)")
    doorway_distance_m: tuple[float, float] = spec((0.4, 2.5), doc="distance of such a pose before the wall line (m)")
    doorway_offset_m: float = spec(0.2, ge=0.0, le=2.0, doc="its offset along the wall, uniform in +- this (m)")
    texture_strength: tuple[float, float] = spec((0.15, 1.0), doc="per-world texture strength range (0..1)")
    keep_texture_strength_prob: float = spec(0.25, ge=0.0, le=1.0, doc="share of worlds keeping their strengths")
    randomize_textures_prob: float = spec(0.75, ge=0.0, le=1.0, doc="share of worlds with new patterns/colours")
    randomize_lighting: bool = spec(True, doc="draw a new light per sample")
    randomize_sensor: bool = spec(True, doc="draw the sensor model per sample from the ranges; else `sensor`")
    noise_std: tuple[float, float] = spec((0.5, 4.0), doc="sensor.noise_std range (grey levels)")
    shot_noise: tuple[float, float] = spec((0.0, 0.04), doc="sensor.shot_noise range")
    exposure_mismatch: tuple[float, float] = spec((0.0, 0.06), doc="sensor.exposure_mismatch range")
    brightness_offset_std: tuple[float, float] = spec((0.0, 4.0), doc="sensor.brightness_offset_std range")
    blur_sigma_px: tuple[float, float] = spec((0.0, 0.8), doc="sensor.blur_sigma_px range (px)")
    vignetting: tuple[float, float] = spec((0.0, 0.2), doc="sensor.vignetting range")
    camera_height_jitter_m: float = spec(0.02, ge=0.0, le=0.2, doc="camera height drawn in mount.z_m +- this (m)")
    camera_pitch_jitter_rad: float = spec(0.015, ge=0.0, le=0.3, doc="pitch drawn in mount.pitch_rad +- this")
    geometry: bool = spec(False, doc="also store the geometry occupancy pyramid (slower: 27 probes per voxel)")
    png_compression: int = spec(3, ge=0, le=9, doc="PNG zlib level: lower is faster, higher is smaller")

    def __post_init__(self) -> None:
        for name in ("texture_strength", "noise_std", "shot_noise", "exposure_mismatch", "brightness_offset_std",
                     "blur_sigma_px", "vignetting"):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi:
                raise ValueError(f"{name}: expected 0 <= low <= high, got [{lo}, {hi}]")
        for name in ("doorway_width_m", "doorway_distance_m"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f"{name}: expected 0 < low <= high, got [{lo}, {hi}]")
        if self.texture_strength[1] > 1.0:
            raise ValueError(f"texture_strength: must lie in 0..1, got {list(self.texture_strength)}")
        if self.near_min_m > self.near_max_m:
            raise ValueError(f"near_min_m ({self.near_min_m}) exceeds near_max_m ({self.near_max_m})")
        if self.val_fraction + self.test_fraction > 1.0:
            raise ValueError("val_fraction + test_fraction must not exceed 1")
        weights = (self.weight_cluttered, self.weight_corridor, self.weight_office, self.weight_mesh,
                   self.weight_barn)
        if sum(weights) <= 0:
            raise ValueError("every world source weight is 0; give at least one a positive weight")
        if self.weight_mesh > 0 and not self.mesh_worlds:
            raise ValueError("weight_mesh > 0 needs at least one name in mesh_worlds")
        if self.weight_barn > 0 and not self.barn_worlds:
            raise ValueError("weight_barn > 0 needs at least one BARN index in barn_worlds")
        named = [set(self.train_worlds), set(self.val_worlds), set(self.test_worlds)]
        shared = (named[0] & named[1]) | (named[0] & named[2]) | (named[1] & named[2])
        if shared:
            raise ValueError(f"world(s) {', '.join(sorted(shared))} forced into two splits")


@dataclass(frozen=True)
class SimnavConfig:
    """Everything one run needs. Later components add their sections here."""

    seed: int = spec(0, ge=0)
    camera: CameraConfig = field(default_factory=CameraConfig)
    mount: CameraMountConfig = field(default_factory=CameraMountConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    early_exit: EarlyExitConfig = field(default_factory=EarlyExitConfig)
    costmap: CostmapConfig = field(default_factory=CostmapConfig)
    global_planner: GlobalPlannerConfig = field(default_factory=GlobalPlannerConfig)
    dwa: DwaConfig = field(default_factory=DwaConfig)
    trial: TrialConfig = field(default_factory=TrialConfig)
    data: DataConfig = field(default_factory=DataConfig)


# ---------------------------------------------------------------------------------------------------------------
# Renamed and removed keys
# ---------------------------------------------------------------------------------------------------------------

#: Keys of SimnavConfig that were renamed or moved (dotted, from the top): old -> new. A YAML file, a `--set`
#: override or a sweep naming the old key is refused in one line that names the new one.
RENAMED_KEYS: typing.Mapping[str, str] = types.MappingProxyType({
    # DWA settings in simnav's v/w vocabulary with units (the ROS name stays in each description).
    "dwa.vx_samples": "dwa.v_samples",
    "dwa.vtheta_samples": "dwa.w_samples",
    "dwa.max_vel_x": "dwa.max_v_mps",
    "dwa.min_vel_x": "dwa.min_v_mps",
    "dwa.max_vel_theta": "dwa.max_w_radps",
    "dwa.min_in_place_vel_theta": "dwa.min_in_place_w_radps",
    "dwa.escape_vel": "dwa.escape_v_mps",
    "dwa.pdist_scale": "dwa.path_weight",
    "dwa.gdist_scale": "dwa.goal_weight",
    "dwa.occdist_scale": "dwa.obstacle_weight_m",
    "dwa.align_scale": "dwa.align_weight",
    "dwa.speed_scale": "dwa.speed_weight_s",
    # The dynamic window uses the robot's own acceleration limits: one setting for one physical fact.
    "dwa.acc_lim_x": "robot.max_acc_mps2",
    "dwa.acc_lim_theta": "robot.max_alpha_radps2",
    "costmap.cost_scaling_factor": "costmap.inflation_decay_per_m",
})

_OUTLINE_HINT = ("the footprint is the robot's outline (simnav.body.JACKAL, 0.51 x 0.43 m); widen the planners' "
                 "margin with costmap.footprint_padding_m")
#: Keys of SimnavConfig that are no longer settings: old -> what to do instead.
REMOVED_KEYS: typing.Mapping[str, str] = types.MappingProxyType({
    "costmap.footprint_length_m": _OUTLINE_HINT,
    "costmap.footprint_width_m": _OUTLINE_HINT,
})


#: The values the removed keys always had: a saved config holding exactly these upgrades without a change.
_REMOVED_KEY_VALUES: typing.Mapping[str, float] = types.MappingProxyType({
    "costmap.footprint_length_m": JACKAL.length_m,
    "costmap.footprint_width_m": JACKAL.width_m,
})


def upgrade_saved_config(data: dict[str, Any]) -> dict[str, Any]:
    """A resolved config saved by an older simnav (a trial's config.yaml), in today's key names.

    Renamed keys move to their new names; a removed key is dropped where it held the value that is now fixed
    (the robot's outline). A resumed sweep compares finished trials through this, so a sweep started before a
    key was renamed resumes instead of calling every finished trial stale.

    Args:
        data: the nested mapping read from the YAML file (not modified).

    Raises:
        ConfigError: a renamed key whose new name is also present with another value, or a removed key that
            held another value than the fixed one: the saved run's configuration cannot be expressed today.
    """
    out = copy.deepcopy(data)
    for old, new in RENAMED_KEYS.items():
        found, value = _pop_dotted(out, old)
        if not found:
            continue
        present, current = _pop_dotted(out, new)
        if present and current != value:
            raise ConfigError(f"{old} ({value!r}) was renamed {new}, which the same file sets to {current!r}")
        _set_dotted(out, new, value)
    for old, fixed in _REMOVED_KEY_VALUES.items():
        found, value = _pop_dotted(out, old)
        if found and not (isinstance(value, (int, float)) and math.isclose(value, fixed, abs_tol=1e-9)):
            raise ConfigError(f"{old} is no longer a setting ({value!r} here): {REMOVED_KEYS[old]}")
    return out


def _pop_dotted(data: dict[str, Any], dotted: str) -> tuple[bool, Any]:
    """Remove `a.b.c` from nested `data`: (whether it was there, its value)."""
    *path, last = dotted.split(".")
    node = data
    for part in path:
        node = node.get(part)
        if not isinstance(node, dict):
            return False, None
    if last not in node:
        return False, None
    return True, node.pop(last)


def _set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    *path, last = dotted.split(".")
    node = data
    for part in path:
        node = node.setdefault(part, {})
    node[last] = value


def _retired_key_error(key: str) -> ConfigError | None:
    """The one-line error for a renamed or removed SimnavConfig key, or None when `key` was never one."""
    if key in RENAMED_KEYS:
        return ConfigError(f"{key} was renamed {RENAMED_KEYS[key]}; use that")
    if key in REMOVED_KEYS:
        return ConfigError(f"{key} is no longer a setting: {REMOVED_KEYS[key]}")
    return None


# ---------------------------------------------------------------------------------------------------------------
# Strict loading
# ---------------------------------------------------------------------------------------------------------------


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is tuple:
        return "list of " + _type_name(typing.get_args(tp)[0])
    if origin is dict:
        return "mapping of " + _type_name(typing.get_args(tp)[1])
    if tp is type(None):
        return "null"
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, key: str, retired: bool = False) -> Any:
    """Check `value` against the annotation `tp` and convert it (ints to floats, lists to tuples).

    `retired`: name the new key when a nested mapping holds a renamed or removed SimnavConfig key.
    """
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, key, retired)
            except ConfigError:
                continue
        raise ConfigError(f"{key}: expected {_type_name(tp)}, got {value!r}")
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected {_type_name(tp)}, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{key}: expected a list of {len(args)} values, got {value!r}")
        return tuple(_coerce(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin is dict:
        key_type, value_type = typing.get_args(tp)
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a {_type_name(tp)}, got {value!r}")
        return {_coerce(k, key_type, f"{key} key {k!r}"): _coerce(v, value_type, f"{key}.{k}")
                for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{key}: expected a mapping of {sorted(f.name for f in dataclasses.fields(tp))}")
        return build_config(tp, value, key + ".", retired)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{key}: expected a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    if tp is Any:
        return value
    raise ConfigError(f"{key}: unsupported config type {tp!r}")


def _check_range(value: Any, meta: typing.Mapping[str, Any], key: str) -> None:
    if value is None:
        return
    min_len = meta.get("min_len")
    if min_len is not None and isinstance(value, (tuple, dict)) and len(value) < min_len:
        raise ConfigError(f"{key}: must not be empty; got {to_dict(value)!r}" if min_len == 1 else
                          f"{key}: must hold at least {min_len} values; got {to_dict(value)!r}")
    if isinstance(value, tuple):
        for i, item in enumerate(value):
            _check_range(item, {**meta, "min_len": None}, f"{key}[{i}]")
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{key}: must be one of {', '.join(map(str, choices))}; got {value!r}")
    for bound, ok, word in (("ge", lambda v, b: v >= b, ">="), ("gt", lambda v, b: v > b, ">"),
                            ("le", lambda v, b: v <= b, "<="), ("lt", lambda v, b: v < b, "<")):
        b = meta.get(bound)
        if b is not None and isinstance(value, (int, float)) and not ok(value, b):
            raise ConfigError(f"{key}: must be {word} {b}; got {value!r}")


def build_config(cls: type[T], data: dict[str, Any], prefix: str = "", retired: bool | None = None) -> T:
    """Construct dataclass `cls` from a mapping, validating every key.

    Args:
        cls: a config dataclass (fields made with `spec`, or plain fields with defaults).
        data: its values, as read from YAML; missing keys take their defaults.
        prefix: the dotted path of `data` in the whole config, for error messages (e.g. `camera.`).
        retired: look unknown keys up in RENAMED_KEYS and REMOVED_KEYS (default: whether `cls` is
            SimnavConfig), so an old key names its successor.

    Raises:
        ConfigError: naming the first unknown, missing, mistyped or out-of-range key.
    """
    if retired is None:
        retired = cls is SimnavConfig
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if retired:
        for name in unknown:
            error = _retired_key_error(prefix + name)
            if error is not None:
                raise error
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}: unknown key; allowed keys are {', '.join(sorted(fields))}")
    missing = [name for name, f in fields.items() if name not in data and f.init and
               f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ConfigError(f"{prefix}{missing[0]}: missing; this key is required")
    kwargs = {}
    for name, value in data.items():
        key = prefix + name
        coerced = _coerce(value, hints[name], key, retired)
        _check_range(coerced, fields[name].metadata, key)
        kwargs[name] = coerced
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        # A check across fields (__post_init__) names its keys; the prefix says where the section sits.
        raise ConfigError(f"{prefix.rstrip('.')}: {exc}" if prefix else str(exc)) from None


def to_dict(cfg: Any) -> Any:
    """A config dataclass as plain YAML-friendly data (tuples become lists)."""
    if dataclasses.is_dataclass(cfg):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, tuple):
        return [to_dict(v) for v in cfg]
    if isinstance(cfg, dict):
        return {k: to_dict(v) for k, v in cfg.items()}
    return cfg


def deep_merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """Merge `update` into a copy of `base`; nested mappings merge key by key."""
    merged = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


class NumberLoader(yaml.SafeLoader):
    """The safe loader with YAML 1.2 floats: `1e-6` and `1.0e12` are numbers (YAML 1.1 reads them as strings)."""


NumberLoader.yaml_implicit_resolvers = {k: list(v) for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
NumberLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def safe_load_yaml(text: str) -> Any:
    """`yaml.safe_load` that also reads exponent-only floats (`1e-6`) as numbers."""
    return yaml.load(text, Loader=NumberLoader)  # noqa: S506 - a subclass of SafeLoader


def parse_override(text: str) -> dict[str, Any]:
    """Turn one `a.b.c=value` override into a nested mapping; the value is read as YAML (numbers, lists...)."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE, e.g. --set camera.width_px=320")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ConfigError(f"--set {text!r}: the key must be dotted names, e.g. robot.max_v_mps")
    try:
        value = safe_load_yaml(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    nested: dict[str, Any] = value
    for part in reversed(key.split(".")):
        nested = {part: nested}
    return nested


def format_value(value: Any) -> str:
    """The text of `value` that `parse_override` reads back as the same value (lists read back as lists).

    Strings stay plain where YAML reads them back unchanged (`oracle`, `always-full`), so the override reads as
    a user would type it; others (`"true"`, `"1.0"`, `""`) are quoted. Lists and mappings are JSON, which YAML reads.

    Raises:
        TypeError: a value a YAML config cannot hold.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        number = float(value)
        if math.isnan(number):
            return ".nan"
        return repr(number) if math.isfinite(number) else (".inf" if number > 0 else "-.inf")
    if isinstance(value, str):
        try:
            plain = value.strip() == value and safe_load_yaml(value) == value
        except yaml.YAMLError:
            plain = False
        return value if plain else json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(to_dict(value), ensure_ascii=False)
    raise TypeError(f"cannot write a {type(value).__name__} ({value!r}) as a config value")


def format_override(key: str, value: Any) -> str:
    """The `--set` text `key=value` that sets dotted config key `key` to `value` (the inverse of parse_override).

    Every override simnav builds itself (sweep grid points, tune parameters, command-line shortcuts such as
    `--seed`) is made here, so that a value reaches the config as it was written in the sweep or tune file.
    """
    return f"{key}={format_value(value)}"


def read_yaml_mapping(path: Path) -> dict[str, Any]:
    """Read a YAML file that must hold a mapping (or be empty)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} not found; pass an existing YAML file")
    try:
        data = safe_load_yaml(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"config file {path}: not UTF-8 text; save it as UTF-8") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(f"config file {path}: malformed YAML{where}; fix the syntax") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path}: expected a mapping of sections at the top level")
    return data


def load_config(cls: type[T] = SimnavConfig, files: typing.Sequence[Path | str] = (),
                overrides: typing.Sequence[str] = ()) -> T:
    """Resolve a config: dataclass defaults, then each YAML file in order, then `--set` overrides.

    Args:
        cls: the top-level config dataclass.
        files: YAML presets, later ones win.
        overrides: `a.b=value` strings, applied last.

    Raises:
        ConfigError: naming the first bad key.
    """
    data: dict[str, Any] = {}
    for f in files:
        data = deep_merge(data, read_yaml_mapping(Path(f)))
    for text in overrides:
        data = deep_merge(data, parse_override(text))
    return build_config(cls, data)


def replace(cfg: T, **changes: Any) -> T:
    """`dataclasses.replace` that validates the new values like the loader does."""
    merged = deep_merge(to_dict(cfg), to_dict(changes))
    return build_config(type(cfg), merged)


def with_overrides(cfg: T, *overrides: str) -> T:
    """`cfg` with `section.key=value` overrides applied (the `--set` syntax), validated like the loader does."""
    data = to_dict(cfg)
    for text in overrides:
        data = deep_merge(data, parse_override(text))
    return build_config(type(cfg), data)


def first_difference(a: Any, b: Any, prefix: str = "") -> str | None:
    """The dotted key of the first value that differs between two nested mappings, with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            diff = first_difference(a.get(key), b.get(key), f"{prefix}{key}.")
            if diff:
                return diff
        return None
    return None if a == b else f"{prefix.rstrip('.')} ({a!r} there, {b!r} now)"


def save_config(cfg: Any, path: Path | str) -> None:
    """Write a resolved config as YAML atomically (temporary file, then rename)."""
    atomic_write_bytes(path, yaml.safe_dump(to_dict(cfg), sort_keys=False).encode())
