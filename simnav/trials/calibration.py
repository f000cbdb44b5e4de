"""`simnav calibrate-device`: measure this machine's cost of each tick stage and write a device profile.

The robot drives the world with the oracle and the default agent for `frames` ticks (no latency). Every tick's
frame is kept, and the agent's planning time with its work (DWA rollouts, A* searches). Then, on those frames:
- each network preset runs at every octree level (its MACs differ by level), `repeats` times;
- SGBM and the oracle run once per frame (their work does not depend on the level);
- SGBM runs once per frame on each image the networks of `models` take their evidence from (`sgbm_evidence`);
- the mapping stage integrates the oracle's occupancy at every level (the obstacle voxels differ by level).
Every stage is timed on a frame before the next frame is taken (round robin), so that a shared host's drifts
reach every stage alike. A least-squares line `ms = fixed_ms + rate * work` per stage, through the medians at
each distinct work, gives the profile (simnav.trials.device). A stage whose work never varies (SGBM, the oracle:
one image size) has its whole time charged per unit of work, so it scales with the image size and disparity
range.

The times are this host's wall times with `perception.threads` threads: calibrate on an idle machine.
"""

from __future__ import annotations

import dataclasses
import datetime
import logging
import os
import platform
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import yaml

from simnav.agents.stereo_dwa import StereoDwaAgent
from simnav.config import SimnavConfig, with_overrides
from simnav.io import atomic_write_bytes
from simnav.mapping.costmap import Costmap
from simnav.mapping.observation import Observation
from simnav.perception.factory import make_perceiver
from simnav.perception.network_backend import SHIPPED_CHECKPOINTS
from simnav.perception.stereovoxelnet import load_model_config
from simnav.perception.stereovoxelnet.evidence_matcher import EvidenceMatcher
from simnav.sim.scene import open_scene
from simnav.trials.device import UNITS, DeviceProfile, StageModel, perception_work
from simnav.trials.loop import TrialLoop
from simnav.types import Odometry, StereoFrame
from simnav.voxels import NUM_LEVELS

log = logging.getLogger(__name__)

#: The network presets a calibration measures by default: those simnav ships checkpoints for.
DEFAULT_MODELS = tuple(sorted(SHIPPED_CHECKPOINTS))


def cpu_model() -> str:
    """This host's CPU model name (from /proc/cpuinfo where it exists) and its logical CPU count."""
    name = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        names = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
                 if line.startswith("model name")]
        name = names[0] if names else name
    return f"{name} ({os.cpu_count()} CPUs)"


def fit_stage(work: Sequence[Mapping[str, float]], ms: Sequence[float], units: Sequence[str]) -> StageModel:
    """A stage model `fixed_ms + sum ms_per[u] * work[u]` fitted to measured calls, every term non-negative.

    The least-absolute-error fit over every call (`_median_regression`), so a call that a page fault or
    another process slowed does not tilt it. Units whose work never varies cannot be told apart from
    the fixed time: with none varying, the whole median time is charged per unit of the first unit, so the model
    scales with the image size or disparity range it was measured at. A unit whose rate comes out negative is
    dropped and the rest refitted: work never makes a call faster.

    Args:
        work: each call's executed work, {counter: count} (simnav.trials.device.UNITS names the counters).
        ms: each call's wall time (ms).
        units: the units to fit, from `UNITS`.
    """
    y = np.asarray(ms, dtype=float)
    columns = {u: np.array([w.get(UNITS[u][0], 0) / UNITS[u][1] for w in work], dtype=float) for u in units}
    varying = [u for u in units if np.ptp(columns[u]) > 0]
    if not varying:
        unit = units[0]
        per_unit = float(np.median(y) / columns[unit][0]) if columns[unit][0] > 0 else 0.0
        fixed = 0.0 if columns[unit][0] > 0 else float(np.median(y))
        return _with_error(StageModel(fixed, {unit: per_unit}), work, y)
    names = list(varying)
    while True:
        a = np.column_stack([np.ones(len(y))] + [columns[u] for u in names])
        coef = _median_regression(a, y)
        if coef[0] < 0:  # no negative fixed time: through the origin instead
            coef = np.concatenate([[0.0], _median_regression(a[:, 1:], y)])
        if not names or not np.any(coef[1:] < 0):
            break
        names.pop(int(np.argmin(coef[1:])))
    return _with_error(StageModel(float(coef[0]), {u: float(c) for u, c in zip(names, coef[1:], strict=True)}),
                       work, y)


def _median_regression(a: np.ndarray, y: np.ndarray, iterations: int = 100) -> np.ndarray:
    """Coefficients minimising the sum of absolute errors |a @ coef - y| (iteratively reweighted least squares).

    The least-absolute-error line goes through the typical call, where least squares is pulled by the few calls
    another process or a page fault slowed.
    """
    weights = np.ones(len(y))
    coef = np.zeros(a.shape[1])
    for _ in range(iterations):
        root = np.sqrt(weights)[:, None]
        coef = np.linalg.lstsq(a * root, y * root[:, 0], rcond=None)[0]
        weights = 1.0 / np.maximum(np.abs(a @ coef - y), 1e-4)
    return coef


def _with_error(model: StageModel, work: Sequence[Mapping[str, float]], ms: np.ndarray) -> StageModel:
    """`model` with its median absolute error (ms) against the measured calls."""
    error = float(np.median(np.abs(np.array([model.ms(w) for w in work]) - ms)))
    return dataclasses.replace(model, error_ms=round(error, 3))


def drive_and_collect(world: str, cfg: SimnavConfig, frames: int) -> tuple[list[StereoFrame], list[Odometry],
                                                                              StageModel]:
    """Drive `world` with the oracle for up to `frames` ticks; return the frames, odometries and planning model.

    The planning model is fitted on every tick's (rollouts, searches) -> planner_ms.
    """
    cfg = with_overrides(cfg, "perception.backend=oracle", "trial.latency=none", "trial.progress=false")
    agent = StereoDwaAgent(cfg)
    kept_frames, kept_odometry = [], []
    work: list[dict[str, float]] = []
    planner_ms: list[float] = []
    with open_scene(world, cfg) as scene:
        loop = TrialLoop(scene, cfg)
        agent.reset(loop.start, scene.world.spec.goal_xy)
        for _ in range(frames):
            frame, odometry, render_ms = loop.observe()
            step = agent.act(frame, odometry)
            kept_frames.append(frame)
            kept_odometry.append(odometry)
            work.append({"trajectories": step.trajectories, "replans": step.replans})
            planner_ms.append(step.planner_ms)
            if loop.apply(frame, odometry, step, 0.0, render_ms) is not None:
                break
    return kept_frames, kept_odometry, fit_stage(work, planner_ms, ("trajectories", "replans"))


#: One timed call of a stage: its work (`perception_work` keys, or voxels) and its wall ms.
Sample = tuple[dict[str, float], float]


@dataclasses.dataclass
class StageMeasurer:
    """How one stage is timed on the calibration frames.

    Attributes:
        units: the work units its cost model is fitted on (simnav.trials.device.UNITS).
        measure: frame index -> the samples of that frame (calls are made in frame order).
        warm_up: one untimed call, so that first-call allocations are not a tick's cost.
    """

    units: tuple[str, ...]
    measure: Callable[[int], list[Sample]]
    warm_up: Callable[[], None]


def perception_measurer(cfg: SimnavConfig, frames: Sequence[StereoFrame], levels: Sequence[int], repeats: int,
                        units: Sequence[str]) -> StageMeasurer:
    """The perception backend `cfg` names: each frame at every level in `levels`, `repeats` times."""
    perceiver = make_perceiver(cfg)
    network = cfg.perception.backend == "stereovoxelnet"

    def measure(i: int) -> list[Sample]:
        samples = []
        for level in levels:
            for _ in range(repeats):
                t0 = time.perf_counter()
                _, record = perceiver.infer(frames[i], level)
                # A network's SGBM evidence is charged at the `sgbm` stage (DeviceProfile.perception_ms): its
                # own model fits the time without it.
                inner_sgbm_ms = record.stage_ms.get("sgbm", 0.0) if network else 0.0
                samples.append((perception_work(record), (time.perf_counter() - t0) * 1e3 - inner_sgbm_ms))
        return samples

    def warm_up() -> None:
        perceiver.infer(frames[0], NUM_LEVELS)

    return StageMeasurer(tuple(units), measure, warm_up)


def evidence_measurer(cfg: SimnavConfig, frames: Sequence[StereoFrame], models: Sequence[str]
                      ) -> StageMeasurer | None:
    """`sgbm_evidence`: SGBM on the images each of `models` with `sgbm_evidence` matches, every frame once.

    Different images (the input pair, the half-size pair, the row-averaged pair) vary pixels and pixel-disparities
    apart, so the fit can tell their costs apart; None when no model takes SGBM's evidence.
    """
    matchers = {}
    for model in models:
        model_cfg = load_model_config(model)
        if model_cfg.sgbm_evidence:
            matcher = EvidenceMatcher(model_cfg, cfg.perception.sgbm)
            matchers[(matcher.size, matcher.sgbm)] = matcher
    if not matchers:
        return None

    def measure(i: int) -> list[Sample]:
        samples = []
        for matcher in matchers.values():
            t0 = time.perf_counter()
            matcher(frames[i].left_rgb, frames[i].right_rgb)
            samples.append(({"pixels": matcher.pixels, "pixel_disparities": matcher.pixel_disparities},
                            (time.perf_counter() - t0) * 1e3))
        return samples

    def warm_up() -> None:
        for matcher in matchers.values():
            matcher(frames[0].left_rgb, frames[0].right_rgb)

    return StageMeasurer(("mega_pixel_disparities", "megapixels"), measure, warm_up)


def mapping_measurer(cfg: SimnavConfig, frames: Sequence[StereoFrame], odometry: Sequence[Odometry]
                     ) -> StageMeasurer:
    """`mapping`: the oracle's occupancy of each frame at every level into both costmaps -> ms against voxels.

    The costmaps integrate the frames in order, as a trial's do; the oracle's own call is not timed.
    """
    perceiver = make_perceiver(with_overrides(cfg, "perception.backend=oracle"))
    start = odometry[0].pose
    local = Costmap.local(cfg.costmap, (start.x_m, start.y_m))
    global_map = Costmap.covering(cfg.costmap, np.array([[o.pose.x_m, o.pose.y_m] for o in odometry]))

    def measure(i: int) -> list[Sample]:
        frame, odo = frames[i], odometry[i]
        pyramid, _ = perceiver.infer(frame, NUM_LEVELS)
        robot_xy = np.array([odo.pose.x_m, odo.pose.y_m])
        samples = []
        for level in range(1, NUM_LEVELS + 1):
            t0 = time.perf_counter()
            observation = Observation.from_occupancy(pyramid, frame.world_T_cam, frame.camera, cfg.costmap, level)
            local.recenter(robot_xy)
            local.integrate(observation, robot_xy)
            global_map.integrate(observation)
            samples.append(({"voxels": len(observation.obstacles_world)}, (time.perf_counter() - t0) * 1e3))
        return samples

    return StageMeasurer(("kvoxels",), measure, lambda: None)


def measure_round_robin(measurers: Mapping[str, StageMeasurer], n_frames: int) -> dict[str, StageModel]:
    """Time every stage on each frame before the next frame is taken, then fit each stage's cost model.

    A shared host's speed drifts by tens of percent over minutes; stage after stage, each block would see a
    different host, and the profile's stages would be out of proportion. Interleaved, every stage sees the same
    drifts, so their ratios (what a comparison of backends in closed loop rests on) hold.
    """
    for measurer in measurers.values():
        measurer.warm_up()
    samples: dict[str, list[Sample]] = {name: [] for name in measurers}
    for i in range(n_frames):
        for name, measurer in measurers.items():
            samples[name].extend(measurer.measure(i))
    return {name: fit_stage([w for w, _ in samples[name]], [ms for _, ms in samples[name]], measurers[name].units)
            for name in measurers}


def calibrate_evidence(cfg: SimnavConfig, frames: Sequence[StereoFrame], models: Sequence[str]) -> StageModel | None:
    """Fit `sgbm_evidence` alone (`evidence_measurer`); None when no model takes SGBM's evidence."""
    measurer = evidence_measurer(cfg, frames, models)
    return None if measurer is None else measure_round_robin({"sgbm_evidence": measurer}, len(frames))["sgbm_evidence"]


def calibrate_device(cfg: SimnavConfig, name: str, world: str = "office", frames: int = 20, repeats: int = 2,
                     models: Sequence[str] = DEFAULT_MODELS, description: str = "",
                     command: str = "") -> DeviceProfile:
    """Measure every stage on this host and return the profile (see the module docstring).

    Args:
        cfg: the configuration whose camera, ROI, SGBM, costmap and planner settings are measured.
        name: the profile's name.
        world: the world driven for frames.
        frames: ticks driven (frames measured).
        repeats: calls per frame and level for the networks.
        models: network presets to measure (each needs its shipped or configured checkpoint).
        description: what computer this is; default: this host's CPU and thread count.
        command: the command line, recorded in the profile's source.
    """
    frame_list, odometry, planning = drive_and_collect(world, cfg, frames)
    measurers = {
        "mapping": mapping_measurer(cfg, frame_list, odometry),
        "oracle": perception_measurer(with_overrides(cfg, "perception.backend=oracle"), frame_list, [NUM_LEVELS],
                                      1, ("megapixels",)),
        "sgbm": perception_measurer(with_overrides(cfg, "perception.backend=sgbm"), frame_list, [NUM_LEVELS], 1,
                                    ("mega_pixel_disparities",)),
    }
    evidence = evidence_measurer(cfg, frame_list, models)
    if evidence is not None:
        measurers["sgbm_evidence"] = evidence
    for model in models:
        # The paper network runs in float32 whatever `perception.feature_precision` asks of the lifted ones.
        lifted = load_model_config(model).architecture == "lifted"
        precision = [] if lifted else ["perception.feature_precision=float32"]
        network_cfg = with_overrides(cfg, "perception.backend=stereovoxelnet", f"perception.model={model}",
                                     "perception.checkpoint=null", *precision)
        measurers[f"stereovoxelnet/{model}"] = perception_measurer(network_cfg, frame_list, range(1, NUM_LEVELS + 1),
                                                                   repeats, ("gmacs", "kactive_voxels"))
    log.info("timing %d stages on %d frames, round robin", len(measurers), len(frame_list))
    stages: dict[str, StageModel] = {"planning": planning, **measure_round_robin(measurers, len(frame_list))}
    # A plug-in reports MACs or pixels, if anything: charge them at the first network's and SGBM's / the
    # oracle's rates, with no fixed time.
    plugin_rates = {"mega_pixel_disparities": stages["sgbm"].ms_per["mega_pixel_disparities"],
                    "megapixels": stages["oracle"].ms_per["megapixels"]}
    networks = [stages[f"stereovoxelnet/{m}"] for m in models]
    if networks and "gmacs" in networks[0].ms_per:
        plugin_rates["gmacs"] = networks[0].ms_per["gmacs"]
    stages["plugin"] = StageModel(0.0, plugin_rates)
    host = f"{cpu_model()}, {cfg.perception.threads} thread(s), {platform.python_implementation()} " \
           f"{platform.python_version()}"
    today = datetime.date.today().isoformat()
    source = f"`{command or 'simnav calibrate-device'}` on {host}, {today}; {len(frame_list)} frames of {world}, " \
             f"camera {cfg.camera.width_px}x{cfg.camera.height_px}, stages timed round robin"
    return DeviceProfile(name=name, description=description or host, source=source, stages=stages)


def _rounded(value: object) -> object:
    """Floats to 4 significant digits, for a profile a person can read (the fits are not more precise)."""
    if isinstance(value, float):
        return float(f"{value:.4g}")
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value


def write_profile(profile: DeviceProfile, path: Path, written_by: str = "simnav calibrate-device") -> None:
    """Write `profile` as YAML (through a temporary file and a rename); `written_by` names the command."""
    header = (f"# Device profile {profile.name}: the simulated compute time of each tick stage "
              f"(simnav.trials.device).\n# Written by {written_by}; rerun it to refresh.\n")
    body = yaml.safe_dump(_rounded(profile.to_json()), sort_keys=False, width=110)
    atomic_write_bytes(path, (header + body).encode())
