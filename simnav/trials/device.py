"""The `device` latency model: a named compute profile turns each tick's executed work into a simulated delay.

With `trial.latency: measured` a command waits for the wall time its compute took on the host that runs the
trial, so the same sweep is a different experiment on a loaded, an idle or a slower machine. A device profile
describes the robot's computer instead. Each stage of a tick has a linear cost model,

    ms = fixed_ms + sum over units u of ms_per[u] * work[u],

in the work that stage executed this tick (simnav.types.ComputeRecord and simnav.agents.base.AgentStep):

| stage | runs when | units |
|---|---|---|
| `stereovoxelnet/<model>` (e.g. `stereovoxelnet/lifted`) | the network perceives the tick | `gmacs`, `kactive_voxels` |
| `sgbm` | the tick is perceived by SGBM | `mega_pixel_disparities`, `megapixels` |
| `sgbm_evidence` (optional) | a network with `sgbm_evidence` perceives | `mega_pixel_disparities`, `megapixels` |
| `oracle` | the tick is perceived by the oracle | `megapixels` |
| `plugin` | the tick is perceived by a plug-in backend | `gmacs`, `mega_pixel_disparities`, `megapixels` |
| `mapping` | the tick is perceived | `kvoxels` (obstacle voxels integrated) |
| `planning` | every tick | `trajectories` (DWA rollouts), `replans` (A* searches) |

(`UNITS` says what each unit counts and its scale.)

A network preset the profile does not model is charged at its architecture's stage (`stereovoxelnet/lifted` for
`lifted-sgbm`): the cost per GMAC and per active voxel is a property of the layers, and a preset's extra branches
count their MACs. That holds for layers of the same kind only: depthwise convs (`separable_features`, presets
`lifted-sgbm-fast`, `lifted-sgbm-separable`) take more time per MAC than dense ones, so a profile should give such a
preset a stage of its own (`simnav calibrate-device` measures every shipped preset). A network that runs SGBM for
its evidence (`sgbm_evidence`) is charged SGBM's time on this computer on top of its own stage, which models the
network's work alone (calibration fits it to the time without the SGBM call): the `sgbm_evidence` stage's model of
that SGBM's pixel-disparities and pixels where the profile has one, else the `sgbm` stage's model of its
pixel-disparities. `sgbm_evidence` is fitted to SGBM on the images the shipped networks match (the input pair, the
half-size pair, the row-averaged pair), so it separates the cost per pixel from the cost per pixel-disparity; the
`sgbm` stage, measured at one image size, charges all of its time per pixel-disparity and understates the smaller
images (a quarter of the pixel-disparities took 0.35-0.37x the time on the project machine,
benchmarks/sgbm_images.py).

The tick's delay is the sum over the stages that ran. It depends only on what the simulation did, so two runs
of a trial give the same outcome on any host under any load. Profiles are YAML files in `configs/devices/`
(a name) or anywhere (a path); `simnav calibrate-device` measures one on the machine it runs on
(simnav.trials.calibration).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simnav.agents.base import AgentStep
from simnav.config import SimnavConfig, read_yaml_mapping
from simnav.errors import ConfigError
from simnav.perception.stereovoxelnet.model_config import load_model_config
from simnav.plugins import is_plugin_spec
from simnav.resources import preset_path
from simnav.types import ComputeRecord

#: The units a stage model may charge: {unit: (work counter it reads, counts per unit, what it counts)}.
UNITS: dict[str, tuple[str, float, str]] = {
    "gmacs": ("macs", 1e9, "billions of network multiply-accumulates executed"),
    "kactive_voxels": ("active_voxels", 1e3, "thousands of octree voxels a network decoded (its sparse levels "
                                             "compute only these)"),
    "megapixels": ("pixels", 1e6, "millions of image pixels processed by pixel-wise stages (back-projection, "
                                  "voxelisation)"),
    "mega_pixel_disparities": ("pixel_disparities", 1e6, "millions of stereo cost-volume cells (pixels x "
                                                         "disparities)"),
    "kvoxels": ("voxels", 1e3, "thousands of obstacle voxels integrated into the costmaps"),
    "trajectories": ("trajectories", 1.0, "local-planner rollouts scored"),
    "replans": ("replans", 1.0, "global-planner searches"),
}


@dataclass(frozen=True)
class StageModel:
    """One stage's cost: a fixed time per call plus a time per unit of work.

    Attributes:
        fixed_ms: cost of one call with no work (ms).
        ms_per: {unit: ms per unit}; units from `UNITS` (e.g. ms per GMAC).
        error_ms: the calibration's median absolute error of this model over the calls it measured (ms; None
            for a model not fitted to measurements). It is a record of fit quality; it changes no delay.
    """

    fixed_ms: float = 0.0
    ms_per: Mapping[str, float] = field(default_factory=dict)
    error_ms: float | None = None

    def ms(self, work: Mapping[str, float]) -> float:
        """Simulated time (ms) of one call that executed `work` ({counter: count}; missing counters count 0)."""
        total = self.fixed_ms
        for unit, rate in self.ms_per.items():
            counter, scale, _ = UNITS[unit]
            total += rate * work.get(counter, 0) / scale
        return total

    def to_json(self) -> dict[str, Any]:
        """A plain mapping, as in the profile files."""
        data: dict[str, Any] = {"fixed_ms": self.fixed_ms, "ms_per": dict(self.ms_per)}
        if self.error_ms is not None:
            data["error_ms"] = self.error_ms
        return data


@dataclass(frozen=True)
class DeviceProfile:
    """A named computer: the cost model of every stage of a control tick.

    Attributes:
        name: the profile's name (`trial.device`).
        description: what computer it describes.
        source: where its numbers come from (a calibration command and host, or a published table).
        stages: {stage: model}; stage names as in the module docstring.
    """

    name: str
    description: str
    source: str
    stages: Mapping[str, StageModel]

    def stage(self, name: str) -> StageModel:
        """The model of stage `name`.

        Raises:
            ConfigError: the profile has none (the message names the profile's stages and the way out).
        """
        if name not in self.stages:
            raise self._no_model(name)
        return self.stages[name]

    def tick_ms(self, perception_stage: str, step: AgentStep) -> float:
        """Simulated compute time (ms) of one control tick's agent step.

        Args:
            perception_stage: the stage that models this run's perception (`perception_stage(cfg)`).
            step: the agent's answer with its executed work; a tick it did not perceive (level 0) costs
                planning only.
        """
        ms = self.stage("planning").ms({"trajectories": step.trajectories, "replans": step.replans})
        record = step.perception
        if record.level > 0:
            ms += self.perception_ms(perception_stage, record)
            ms += self.stage("mapping").ms({"voxels": step.mapped_voxels})
        return ms

    def perception_ms(self, perception_stage: str, record: ComputeRecord) -> float:
        """Simulated time (ms) of one perception call of `perception_stage` that executed `record`'s work.

        Pixel-disparities that the stage's own model has no rate for (the SGBM run inside a network with
        `sgbm_evidence`) are charged at the `sgbm_evidence` stage (its pixel-disparities and pixels) where the
        profile has one, else at the `sgbm` stage (its pixel-disparities).
        """
        model = self.stage(perception_stage)
        ms = model.ms(perception_work(record))
        if record.pixel_disparities and "mega_pixel_disparities" not in model.ms_per:
            if "sgbm_evidence" in self.stages:
                ms += self.stage("sgbm_evidence").ms({"pixel_disparities": record.pixel_disparities,
                                                      "pixels": record.pixels})
            else:
                ms += self.stage("sgbm").ms({"pixel_disparities": record.pixel_disparities})
        return ms

    def resolve(self, candidates: Sequence[str]) -> str:
        """The first of `candidates` (`perception_stages(cfg)`) that this profile models.

        Raises:
            ConfigError: it models none of them (the message names the first and the way out).
        """
        for name in candidates:
            if name in self.stages:
                return name
        raise self._no_model(candidates[0])

    def _no_model(self, name: str) -> ConfigError:
        """The one-line error for a stage this profile has no model of, naming what it models and the way out."""
        return ConfigError(f"device profile {self.name!r} has no cost model for stage {name!r} (it models "
                           f"{', '.join(sorted(self.stages))}); calibrate one with `simnav calibrate-device` "
                           f"or use --set trial.latency=measured")

    def to_json(self) -> dict[str, Any]:
        """The profile as a plain mapping, in the file format (`load_device_profile` reads it back)."""
        return {"name": self.name, "description": self.description, "source": self.source,
                "stages": {k: v.to_json() for k, v in self.stages.items()}}


def perception_work(record: ComputeRecord) -> dict[str, float]:
    """The work counters of one perception call, by the names `UNITS` reads them under."""
    return {"macs": record.macs, "active_voxels": sum(record.active_voxels), "pixels": record.pixels,
            "pixel_disparities": record.pixel_disparities}


def perception_stage(cfg: SimnavConfig) -> str:
    """The profile stage named for `cfg.perception`: `stereovoxelnet/<model>`, `sgbm`, `oracle` or `plugin`."""
    backend = cfg.perception.backend
    if backend == "stereovoxelnet":
        return f"stereovoxelnet/{cfg.perception.model}"
    return "plugin" if is_plugin_spec(backend) else backend


def perception_stages(cfg: SimnavConfig) -> tuple[str, ...]:
    """The stages that may model `cfg.perception`, best first: a network preset's own, then its architecture's.

    Raises:
        ConfigError: the network's model preset cannot be loaded.
    """
    own = perception_stage(cfg)
    if cfg.perception.backend != "stereovoxelnet":
        return (own,)
    family = f"stereovoxelnet/{load_model_config(cfg.perception.model).architecture}"
    return (own,) if family == own else (own, family)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ConfigError(f"{where}: expected a non-negative number, got {value!r}")
    return float(value)


def parse_device_profile(data: Mapping[str, Any], where: str) -> DeviceProfile:
    """A profile from its file mapping; `where` names the file in errors.

    Raises:
        ConfigError: a missing or unknown key, an unknown unit or a negative cost (one line, naming it).
    """
    unknown = set(data) - {"name", "description", "source", "stages"}
    if unknown:
        raise ConfigError(f"device profile {where}: unknown key(s) {', '.join(sorted(unknown))}; "
                          f"expected name, description, source, stages")
    stages_data = data.get("stages")
    if not isinstance(stages_data, Mapping) or not stages_data:
        raise ConfigError(f"device profile {where}: 'stages' must map stage names to cost models")
    stages = {}
    for stage, model in stages_data.items():
        if not isinstance(model, Mapping) or set(model) - {"fixed_ms", "ms_per", "error_ms"}:
            raise ConfigError(f"device profile {where}: stage {stage!r} must hold fixed_ms, ms_per and optionally "
                              f"error_ms")
        rates = model.get("ms_per") or {}
        if not isinstance(rates, Mapping):
            raise ConfigError(f"device profile {where}: stage {stage!r}: ms_per must map units to numbers")
        bad = set(rates) - set(UNITS)
        if bad:
            raise ConfigError(f"device profile {where}: stage {stage!r}: unknown unit(s) {', '.join(sorted(bad))}; "
                              f"known: {', '.join(UNITS)}")
        stages[str(stage)] = StageModel(
            fixed_ms=_number(model.get("fixed_ms", 0.0), f"device profile {where}: {stage}.fixed_ms"),
            ms_per={u: _number(r, f"device profile {where}: {stage}.ms_per.{u}")
                            for u, r in rates.items()},
            error_ms=None if model.get("error_ms") is None else _number(model["error_ms"],
                                                                         f"device profile {where}: {stage}.error_ms"))
    for required in ("planning", "mapping"):
        if required not in stages:
            raise ConfigError(f"device profile {where}: no '{required}' stage; every profile models it")
    return DeviceProfile(name=str(data.get("name", Path(where).stem)), description=str(data.get("description", "")),
                         source=str(data.get("source", "")), stages=stages)


def load_device_profile(name_or_path: str | Path) -> DeviceProfile:
    """The profile `configs/devices/<name>.yaml`, or a profile YAML file at a path.

    Raises:
        ConfigError: no such profile (the message lists the shipped ones), or a malformed one.
    """
    try:
        path = preset_path("devices", name_or_path)
    except ConfigError as exc:
        raise ConfigError(f"trial.device: {exc}; or write one with `simnav calibrate-device --out FILE`") from None
    return parse_device_profile(read_yaml_mapping(path), str(path.name if path.parent.name == "devices" else path))
