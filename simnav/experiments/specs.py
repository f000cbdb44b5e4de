"""Sweep and tune files: frozen dataclasses read by the strict config loader (simnav.config.build_config).

A sweep file (YAML)::

    name: barn-perception            # optional; names the default output folder (default: the file's stem)
    configs: [../trials/barn.yaml]   # presets over the defaults, in order; relative to the sweep file
    set: [trial.progress=false]      # overrides applied to every trial
    grid:                            # cartesian product of these overrides (key: list of values)
      perception.backend: [oracle, sgbm]
    worlds: [barn:1, barn:14, office]
    seeds: [0, 1]                    # default [0]

Configurations that are no product of values (the oracle, SGBM and two networks; a network's model only means
something with its backend) are named `cases`, each a list of overrides; every case runs with every grid point::

    cases:
      oracle: [perception.backend=oracle]
      narrow: [perception.backend=stereovoxelnet, perception.model=lifted-sgbm-narrow]

A tune file (YAML) has `name`, `configs`, `set`, `worlds` and `seeds` as a sweep file does, and::

    params:                              # the search space: config key -> distribution
      early_exit.clear_ticks_to_coarsen: {type: int, low: 1, high: 10}
      early_exit.lookahead_s: {type: float, low: 0.0, high: 4.0}          # `log: true` for a log scale
      early_exit.min_level: {type: categorical, choices: [1, 2]}
    trials: 20                           # Optuna trials one run adds (--trials overrides)
    sampler: tpe                         # tpe (default), nsga2 or random
    seed: 0                              # seeds the sampler

An unknown key, a missing required one, a value of the wrong type or out of range is one ConfigError that names the
file and the dotted key, as for every other config. These checks cover the files' structure; whether the grid's
and the search space's config keys and values are valid is checked against the trial config before anything runs
(simnav.experiments.jobs.validate_sweep, simnav.experiments.tune.validate_tune).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar

from simnav.config import build_config, format_override, read_yaml_mapping
from simnav.config import spec as setting
from simnav.errors import ConfigError

SAMPLERS = ("tpe", "nsga2", "random")
S = TypeVar("S", "SweepSpec", "TuneSpec")
# Sections the hand-written parsers before these dataclasses took as empty when null: a YAML section whose entries
# are all commented out reads as null, and such files keep loading.
_EMPTY_WHEN_NULL = ("configs", "set", "cases", "grid")


def check_folder_name(name: str) -> None:
    """Refuse a sweep or study `name` that is not one plain path component (it names the results folder).

    Raises:
        ValueError: a name that is empty, holds a path separator, or is `.` or `..` (it would write elsewhere).
    """
    if not name or "/" in name or "\\" in name or name in (".", "..") or "\0" in name:
        raise ValueError(f"name: {name!r} must be a plain folder name (no '/', '\\' or '..'); it names the "
                         f"results folder")


def config_id(overrides: Sequence[str]) -> str:
    """A folder-safe name for one grid point, e.g. `perception.backend=sgbm` -> `backend-sgbm`."""
    if not overrides:
        return "base"
    parts = []
    for item in overrides:
        key, _, value = item.partition("=")
        parts.append(f"{key.split('.')[-1]}-{value}")
    return re.sub(r"[^A-Za-z0-9._-]+", "_", "__".join(parts))


def point_id(values: Mapping[str, Any]) -> str:
    """A short stable folder name for a parameter set of a tune study (the same values, the same folder)."""
    text = json.dumps({k: values[k] for k in sorted(values)}, sort_keys=True)
    return "p-" + hashlib.sha1(text.encode()).hexdigest()[:10]


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """A sweep: presets and overrides, cases, a grid of overrides, worlds and seeds; one trial per combination.

    Attributes:
        name: names the default output folder; one plain folder name.
        configs: preset files over the defaults, in order (paths resolved when the file is read).
        set: `KEY=VALUE` overrides applied to every trial.
        cases: case name -> `KEY=VALUE` overrides; every case is run with every grid point, in file order.
        grid: config key -> the values to try; every combination is one grid point.
        worlds: world sources.
        seeds: seeds of every world and grid point.
    """

    name: str = setting(doc="names the default output folder")
    configs: tuple[str, ...] = setting((), doc="presets over the defaults, in order, relative to the file")
    set: tuple[str, ...] = setting((), doc="KEY=VALUE overrides applied to every trial")
    cases: dict[str, tuple[str, ...]] = field(default_factory=dict, metadata={
        "doc": "case name -> KEY=VALUE overrides; each case runs with every grid point"})
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict,
                                             metadata={"doc": "config key -> values; their cartesian product"})
    worlds: tuple[str, ...] = setting(min_len=1, doc="world sources")
    seeds: tuple[int, ...] = setting((0,), ge=0, min_len=1)

    def __post_init__(self) -> None:
        check_folder_name(self.name)
        for key, values in self.grid.items():
            if not values:
                raise ValueError(f"grid.{key}: must not be empty; give the values to try")
        for case in self.cases:
            if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", case):
                raise ValueError(f"cases.{case}: a case name is a folder name of letters, digits, '.', '_' and "
                                 f"'-' (it names the case's results folder)")

    def variants(self) -> list[tuple[str, tuple[str, ...]]]:
        """(config id, overrides) for every case and grid point, in a stable order: cases in file order, then the grid.

        A case's id is its name (`name__<grid point>` with a grid), a grid point's alone as `config_id` names it.
        """
        keys = sorted(self.grid)
        points = [tuple(format_override(k, v) for k, v in zip(keys, values, strict=True))
                  for values in itertools.product(*(self.grid[k] for k in keys))]
        if not self.cases:
            return [(config_id(point), point) for point in points]  # no grid: one empty point, "base"
        return [(f"{case}__{config_id(point)}" if point else case, (*overrides, *point))
                for case, overrides in self.cases.items() for point in points]


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    """One dimension of a tune study's search space.

    Attributes:
        type: int, float or categorical.
        low, high: bounds (inclusive) of int and float parameters; integers for an int parameter.
        step: grid step of int and float parameters (None: 1 for int, continuous for float).
        log: sample on a log scale (needs low > 0).
        choices: the values of a categorical parameter.
    """

    type: str = setting(choices=("int", "float", "categorical"))
    low: int | float | None = setting(None)
    high: int | float | None = setting(None)
    step: int | float | None = setting(None, gt=0)
    log: bool = setting(False)
    choices: tuple[Any, ...] = setting(())

    def __post_init__(self) -> None:
        if self.type == "categorical":
            extra = [k for k in ("low", "high", "step") if getattr(self, k) is not None] + (["log"] if self.log else [])
            if extra:
                raise ValueError(f"{extra[0]}: unknown key for a categorical parameter; allowed keys are choices, "
                                 f"type")
            if not self.choices:
                raise ValueError("choices: give a non-empty list of values")
            return
        if self.choices:
            raise ValueError(f"choices: unknown key for a {self.type} parameter; allowed keys are high, log, low, "
                             f"step, type")
        for name in ("low", "high"):
            value = getattr(self, name)
            if value is None:
                raise ValueError(f"{name}: missing; a {self.type} parameter needs low and high")
            if self.type == "int" and not isinstance(value, int):
                raise ValueError(f"{name}: expected an integer for an int parameter, got {value!r}")
        if self.type == "int" and self.step is not None and not isinstance(self.step, int):
            raise ValueError(f"step: expected an integer for an int parameter, got {self.step!r}")
        if self.low > self.high:
            raise ValueError(f"low {self.low} is above high {self.high}")
        if self.log and self.low <= 0:
            raise ValueError(f"low: a log scale needs low > 0, got {self.low}")

    def extremes(self) -> tuple[Any, ...]:
        """Values that together exercise the config checks: the bounds, or every choice."""
        if self.type == "categorical":
            return self.choices
        cast = int if self.type == "int" else float
        return (cast(self.low), cast(self.high))


@dataclass(frozen=True, kw_only=True)
class TuneSpec:
    """A tune study: the fixed trial settings, the search space, the world x seed set and the sampler.

    Attributes:
        name: the study's name; names the default output folder.
        configs: preset files over the defaults, in order (paths resolved when the file is read).
        set: fixed `KEY=VALUE` overrides.
        params: config key -> its distribution.
        worlds: world sources; every Optuna trial runs every world x seed.
        seeds: seeds of every world.
        trials: Optuna trials one run adds.
        sampler: tpe, nsga2 or random.
        seed: seeds the sampler.
    """

    name: str = setting(doc="the study's name; names the default output folder")
    configs: tuple[str, ...] = setting((), doc="presets over the defaults, in order, relative to the file")
    set: tuple[str, ...] = setting((), doc="fixed KEY=VALUE overrides")
    params: dict[str, ParamSpec] = setting(doc="the search space: config key -> distribution")
    worlds: tuple[str, ...] = setting(min_len=1, doc="world sources")
    seeds: tuple[int, ...] = setting((0,), ge=0, min_len=1)
    trials: int = setting(20, ge=1, doc="Optuna trials one run adds")
    sampler: str = setting("tpe", choices=SAMPLERS)
    seed: int = setting(0, ge=0, doc="seeds the sampler")

    def __post_init__(self) -> None:
        check_folder_name(self.name)
        if not self.params:
            raise ValueError("params: the search space is empty; map config keys to distributions")

    def point(self, values: Mapping[str, Any]) -> SweepSpec:
        """The sweep one Optuna trial runs: the fixed overrides plus `values` (config key -> value)."""
        overrides = tuple(format_override(k, values[k]) for k in sorted(values))
        return SweepSpec(name=f"{self.name}:{point_id(values)}", configs=self.configs, set=(*self.set, *overrides),
                         worlds=self.worlds, seeds=self.seeds)


def _read_spec(cls: type[S], path: Path, what: str) -> S:
    """Read a sweep or tune file into `cls`: defaults, the file, preset paths resolved against its folder."""
    data = read_yaml_mapping(path)
    data = {k: v for k, v in data.items() if not (k in _EMPTY_WHEN_NULL and v is None)}
    data.setdefault("name", path.stem)
    try:
        parsed = build_config(cls, data)
    except ConfigError as exc:
        raise ConfigError(f"{what} {path}: {exc}") from None
    configs = []
    for c in parsed.configs:
        candidate = Path(c)
        configs.append(str(candidate if candidate.is_file() or candidate.is_absolute() else path.parent / candidate))
    return replace(parsed, configs=tuple(configs))


def load_sweep(path: Path | str) -> SweepSpec:
    """Read and check a sweep file (structure only; `validate_sweep` checks every trial's config and world).

    Raises:
        ConfigError: naming the file and the key: unknown, missing, of the wrong type, or empty.
    """
    return _read_spec(SweepSpec, Path(path), "sweep")


def read_tune(path: Path | str) -> TuneSpec:
    """Read and check a tune file's structure (`simnav.experiments.tune.load_tune` also checks its values).

    Raises:
        ConfigError: naming the file and the key: unknown, missing, of the wrong type, or out of range.
    """
    return _read_spec(TuneSpec, Path(path), "tune")
