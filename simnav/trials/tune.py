"""Multi-objective tuning of an early-exit policy's parameters with Optuna (the `tune` extra).

A tune file (YAML)::

    name: hysteresis                     # study name; names the default output folder
    configs: [../trials/barn.yaml]       # presets over the defaults, in order
    set: [perception.backend=stereovoxelnet, early_exit.policy=hysteresis]   # fixed overrides
    params:                              # the search space: config key -> distribution
      early_exit.clear_ticks_to_coarsen: {type: int, low: 1, high: 10}
      early_exit.lookahead_s: {type: float, low: 0.0, high: 4.0}          # `log: true` for a log scale
      early_exit.min_level: {type: categorical, choices: [1, 2]}
    worlds: [barn:1, barn:14]            # every Optuna trial runs every world x seed
    seeds: [0, 1]
    trials: 20                           # Optuna trials one run adds (--trials overrides)
    sampler: tpe                         # tpe (default), nsga2 or random
    seed: 0                              # seeds the sampler

Objectives, each over the fixed world x seed set: minimise perception GMAC per simulated second, maximise the
success rate, minimise collisions per trial. One Optuna trial is a sweep with a single grid point (the sampled
parameters) run by `simnav.trials.sweep.run_sweep`, so its simulation trials are written, resumed and summarised
as a sweep's are, under `<out>/points/<params id>/`; a parameter set sampled twice reuses its results.

The study lives in an Optuna storage, by default `sqlite:///<out>/study.db`: running the command again adds trials
to the same study, and several `simnav tune` processes (or machines, with a database URL) can share one.
Each run writes `pareto.md` (the Pareto front as a table), `pareto.png` and `preset.yaml`, the chosen parameters
(the front's point with the highest success, then fewest collisions, then least compute) as a config preset.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import yaml

from simnav.config import SimnavConfig, load_config, parse_override, read_yaml_mapping
from simnav.errors import ConfigError
from simnav.io import atomic_write_bytes
from simnav.trials.ray_executor import MissingExtraError
from simnav.trials.sweep import (
    SweepSpec,
    folder_name,
    parse_worlds_and_seeds,
    run_sweep,
    sweep_jobs,
    validate_sweep,
)

log = logging.getLogger(__name__)

OPTUNA_MISSING = "install the tune extra: pip install 'simnav[tune]'"
_TUNE_KEYS = {"name", "configs", "set", "params", "worlds", "seeds", "trials", "sampler", "seed"}
_PARAM_KEYS = {"int": {"type", "low", "high", "step", "log"}, "float": {"type", "low", "high", "step", "log"},
               "categorical": {"type", "choices"}}
SAMPLERS = ("tpe", "nsga2", "random")
# (name, direction): the order of the study's objective values.
OBJECTIVES = (("gmacs_per_sim_s", "minimize"), ("success", "maximize"), ("collisions_per_trial", "minimize"))


@dataclass(frozen=True)
class ParamSpec:
    """One dimension of the search space.

    Attributes:
        key: the dotted config key, e.g. `early_exit.lookahead_s`.
        kind: int, float or categorical.
        low, high: bounds (inclusive) of int and float parameters.
        step: grid step of int and float parameters (None: 1 for int, continuous for float).
        log: sample on a log scale.
        choices: the values of a categorical parameter.
    """

    key: str
    kind: str
    low: float | None = None
    high: float | None = None
    step: float | None = None
    log: bool = False
    choices: tuple[Any, ...] = ()

    def extremes(self) -> tuple[Any, ...]:
        """Values that together exercise the config checks: the bounds, or every choice."""
        if self.kind == "categorical":
            return self.choices
        cast = int if self.kind == "int" else float
        return (cast(self.low), cast(self.high))


@dataclass(frozen=True)
class TuneSpec:
    """A parsed tune file."""

    name: str
    configs: tuple[str, ...]
    overrides: tuple[str, ...]
    params: tuple[ParamSpec, ...]
    worlds: tuple[str, ...]
    seeds: tuple[int, ...]
    trials: int = 20
    sampler: str = "tpe"
    seed: int = 0

    def point(self, values: dict[str, Any]) -> SweepSpec:
        """The sweep one Optuna trial runs: the fixed overrides plus `values` (config key -> value)."""
        overrides = tuple(f"{k}={_yaml_value(values[k])}" for k in sorted(values))
        return SweepSpec(name=f"{self.name}:{point_id(values)}", configs=self.configs,
                         overrides=(*self.overrides, *overrides), grid={}, worlds=self.worlds, seeds=self.seeds)


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value) if isinstance(value, (list, dict, str)) else repr(value)


def point_id(values: dict[str, Any]) -> str:
    """A short stable folder name for a parameter set (the same values, the same folder)."""
    text = json.dumps({k: values[k] for k in sorted(values)}, sort_keys=True)
    return "p-" + hashlib.sha1(text.encode()).hexdigest()[:10]


def _parse_param(path: Path, key: str, data: Any) -> ParamSpec:
    where = f"tune {path}: params.{key}"
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping like {{type: int, low: 1, high: 10}}")
    kind = data.get("type")
    if kind not in _PARAM_KEYS:
        raise ConfigError(f"{where}.type: {kind!r}; choose one of {', '.join(_PARAM_KEYS)}")
    unknown = sorted(set(data) - _PARAM_KEYS[kind])
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r} for a {kind} parameter; allowed: "
                          f"{', '.join(sorted(_PARAM_KEYS[kind]))}")
    if kind == "categorical":
        choices = data.get("choices")
        if not isinstance(choices, list) or not choices:
            raise ConfigError(f"{where}.choices: give a non-empty list of values")
        return ParamSpec(key, kind, choices=tuple(choices))
    low, high = data.get("low"), data.get("high")
    number = int if kind == "int" else (int, float)
    for name, value in (("low", low), ("high", high)):
        if isinstance(value, bool) or not isinstance(value, number):
            raise ConfigError(f"{where}.{name}: expected a{'n int' if kind == 'int' else ' number'}, got {value!r}")
    if low > high:
        raise ConfigError(f"{where}: low {low} is above high {high}")
    log_scale = bool(data.get("log", False))
    if log_scale and low <= 0:
        raise ConfigError(f"{where}: a log scale needs low > 0")
    step = data.get("step")
    if step is not None and (isinstance(step, bool) or not isinstance(step, number) or step <= 0):
        raise ConfigError(f"{where}.step: expected a positive number")
    return ParamSpec(key, kind, float(low), float(high), None if step is None else float(step), log_scale)


def load_tune(path: Path | str) -> TuneSpec:
    """Read and check a tune file; every parameter's bounds and every world are checked against the config.

    Raises:
        ConfigError: unknown key, empty search space or world list, a parameter that is not a config key or whose
            bounds the config refuses.
        WorldError: an unknown world.
    """
    path = Path(path)
    data = read_yaml_mapping(path)
    unknown = sorted(set(data) - _TUNE_KEYS)
    if unknown:
        raise ConfigError(f"tune {path}: unknown key {unknown[0]!r}; allowed keys are {', '.join(sorted(_TUNE_KEYS))}")
    params = data.get("params") or {}
    if not isinstance(params, dict) or not params:
        raise ConfigError(f"tune {path}: params must map config keys to distributions; the search space is empty")
    worlds, seeds = parse_worlds_and_seeds(data, f"tune {path}")
    trials = data.get("trials", 20)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"tune {path}: trials must be a positive integer")
    sampler = data.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise ConfigError(f"tune {path}: sampler {sampler!r}; choose one of {', '.join(SAMPLERS)}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"tune {path}: seed must be a non-negative integer")
    configs = []
    for c in data.get("configs") or []:
        candidate = Path(c)
        configs.append(str(candidate if candidate.is_file() or candidate.is_absolute() else path.parent / candidate))
    spec = TuneSpec(name=folder_name(data.get("name", path.stem), f"tune file {path}"), configs=tuple(configs),
                    overrides=tuple(str(o) for o in data.get("set") or []),
                    params=tuple(_parse_param(path, str(k), v) for k, v in params.items()), worlds=tuple(worlds),
                    seeds=tuple(seeds), trials=trials, sampler=sampler, seed=seed)
    validate_tune(spec)
    return spec


def validate_tune(spec: TuneSpec) -> None:
    """Resolve the config at each parameter's extremes and every world, so that bad input fails before a trial."""
    for param in spec.params:
        for value in param.extremes():
            try:
                load_config(SimnavConfig, spec.configs, (*spec.overrides, f"{param.key}={_yaml_value(value)}"))
            except ConfigError as exc:
                raise ConfigError(f"tune {spec.name}: params.{param.key} = {value!r}: {exc}") from None
    point = spec.point({p.key: p.extremes()[0] for p in spec.params})
    validate_sweep(point, sweep_jobs(point, Path(".")))


def import_optuna() -> ModuleType:
    """The `optuna` module, or MissingExtraError naming the extra to install."""
    try:
        import optuna  # noqa: PLC0415 - optional dependency
    except ImportError:
        raise MissingExtraError(OPTUNA_MISSING) from None
    return optuna


def suggest(trial: Any, params: tuple[ParamSpec, ...]) -> dict[str, Any]:
    """Draw every parameter of the search space from an Optuna trial."""
    values: dict[str, Any] = {}
    for p in params:
        if p.kind == "categorical":
            values[p.key] = trial.suggest_categorical(p.key, list(p.choices))
        elif p.kind == "int":
            values[p.key] = trial.suggest_int(p.key, int(p.low), int(p.high), step=int(p.step or 1), log=p.log)
        else:
            values[p.key] = trial.suggest_float(p.key, p.low, p.high, step=p.step, log=p.log)
    return values


class PointFailedError(RuntimeError):
    """Some simulation trials of an Optuna trial failed to run, so its objectives are not measured."""


def point_objectives(rows: list[dict[str, Any]]) -> tuple[float, float, float]:
    """(GMAC per simulated second, success rate, collisions per trial), means over the point's trials."""
    failed = [r for r in rows if r["outcome"] == "failed"]
    if failed or not rows:
        first = failed[0] if failed else {"world": "-", "seed": "-", "message": "no trials"}
        raise PointFailedError(f"{len(failed)} of {len(rows)} simulation trials failed, e.g. {first['world']} "
                               f"seed {first['seed']}: {first['message']}")
    gmacs = float(np.mean([float(r["macs_per_sim_s"]) / 1e9 for r in rows]))
    success = float(np.mean([1.0 if r["success"] else 0.0 for r in rows]))
    collisions = float(np.mean([float(r["collisions"]) for r in rows]))
    return gmacs, success, collisions


def make_sampler(optuna: ModuleType, name: str, seed: int) -> Any:
    """An Optuna sampler by name, seeded."""
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, warn_independent_sampling=False)


@dataclass
class TuneResult:
    """What a tuning run did and wrote."""

    out_dir: Path
    ran: int
    total: int
    front: list[dict[str, Any]] = field(default_factory=list)
    chosen: dict[str, Any] | None = None
    markdown: str = ""
    preset: Path | None = None
    copy_command: str = ""


def run_tune(spec: TuneSpec, out_dir: Path | str, n_trials: int | None = None, storage: str | None = None,
             workers: int = 1, progress: bool = True) -> TuneResult:
    """Add `n_trials` Optuna trials to the study (created or resumed), then write the front and the preset.

    Args:
        spec: the tune file.
        out_dir: the study's folder: points/, study.db (default storage), pareto.md, pareto.png, preset.yaml.
        n_trials: Optuna trials this run adds (default: the file's `trials`); 0 only rewrites the outputs.
        storage: an Optuna storage URL (default: a SQLite file in `out_dir`).
        workers: simulation trials at once inside one Optuna trial (local process pool).
        progress: show Optuna's progress bar.

    Raises:
        MissingExtraError: optuna is not installed.
        ConfigError: the stored study has other objectives.
    """
    optuna = import_optuna()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    storage = storage or f"sqlite:///{(out_dir / 'study.db').resolve()}"
    if not progress:
        optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name=spec.name, storage=storage, load_if_exists=True,
                                directions=[d for _, d in OBJECTIVES])
    if len(study.directions) != len(OBJECTIVES):
        raise ConfigError(f"study {spec.name!r} in {storage} has {len(study.directions)} objectives, not "
                          f"{len(OBJECTIVES)}; give another --storage or study name")
    # A resumed study must not replay the first run's draws: the sampler's seed also depends on how many
    # trials the study already holds.
    before = len(study.trials)
    sampler_seed = int(np.random.SeedSequence([spec.seed, before]).generate_state(1)[0])
    study.sampler = make_sampler(optuna, spec.sampler, sampler_seed)
    with warnings.catch_warnings():  # metric names are "experimental" in Optuna; they only label the dashboard
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        study.set_metric_names([name for name, _ in OBJECTIVES])

    def objective(trial: Any) -> tuple[float, float, float]:
        values = suggest(trial, spec.params)
        folder = out_dir / "points" / point_id(values)
        trial.set_user_attr("folder", str(folder))
        result = run_sweep(spec.point(values), folder, workers=workers, progress=False)
        return point_objectives(result.rows)

    count = spec.trials if n_trials is None else n_trials
    if count > 0:
        study.optimize(objective, n_trials=count, catch=(PointFailedError,), show_progress_bar=progress)
    return write_outputs(spec, study, out_dir, ran=len(study.trials) - before)


def front_rows(study: Any) -> list[dict[str, Any]]:
    """The Pareto-optimal trials as rows: number, objective values and parameters."""
    rows = []
    for t in sorted(study.best_trials, key=lambda t: t.values[0]):
        rows.append({"number": t.number, **{name: v for (name, _), v in zip(OBJECTIVES, t.values, strict=True)},
                     "params": dict(t.params), "folder": t.user_attrs.get("folder", "")})
    return rows


def choose(front: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The preset's point: highest success, then fewest collisions, then least compute."""
    if not front:
        return None
    return min(front, key=lambda r: (-r["success"], r["collisions_per_trial"], r["gmacs_per_sim_s"]))


def front_markdown(spec: TuneSpec, front: list[dict[str, Any]], complete: int, total: int,
                   chosen: dict[str, Any] | None) -> str:
    """The Pareto front as a markdown table."""
    keys = [p.key for p in spec.params]
    lines = [f"# Tuning {spec.name}: Pareto front", "",
             f"{complete} complete of {total} Optuna trials; each over {len(spec.worlds)} worlds x "
             f"{len(spec.seeds)} seeds. Chosen (*): highest success, then fewest collisions, then least compute.", "",
             "| trial | GMAC / sim s | success | collisions / trial | " + " | ".join(keys) + " |",
             "|---" * (4 + len(keys)) + "|"]
    for r in front:
        mark = " *" if chosen is not None and r["number"] == chosen["number"] else ""
        params = " | ".join(_fmt_param(r["params"].get(k)) for k in keys)
        lines.append(f"| {r['number']}{mark} | {r['gmacs_per_sim_s']:.3f} | {r['success']:.2f} "
                     f"| {r['collisions_per_trial']:.2f} | {params} |")
    return "\n".join(lines) + "\n"


def _fmt_param(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def plot_front(study: Any, front: list[dict[str, Any]], path: Path) -> None:
    """Success against compute for every complete trial (colour: collisions per trial), the front marked."""
    import matplotlib  # noqa: PLC0415 - plotting only when writing outputs

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from simnav.trials.plots import save_figure  # noqa: PLC0415

    complete = [t for t in study.trials if t.values is not None and len(t.values) == len(OBJECTIVES)]
    fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
    if complete:
        x = np.array([t.values[0] for t in complete])
        y = np.array([t.values[1] for t in complete])
        c = np.array([t.values[2] for t in complete])
        points = ax.scatter(x, y, c=c, cmap="viridis", s=25, label="trials")
        fig.colorbar(points, ax=ax, label="collisions per trial")
    if front:
        ordered = sorted(front, key=lambda r: r["gmacs_per_sim_s"])
        ax.plot([r["gmacs_per_sim_s"] for r in ordered], [r["success"] for r in ordered], "o", mfc="none",
                mec="tab:red", ms=10, label="Pareto front")
    ax.set_xlabel("perception GMAC per simulated second")
    ax.set_ylabel("success rate")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def preset_mapping(spec: TuneSpec, params: dict[str, Any]) -> dict[str, Any]:
    """The early-exit overrides of the tune file plus the chosen parameters, as a nested config mapping."""
    merged: dict[str, Any] = {}
    fixed = [o for o in spec.overrides if o.partition("=")[0].strip().startswith("early_exit.")]
    for text in (*fixed, *(f"{k}={_yaml_value(v)}" for k, v in sorted(params.items()))):
        for section, values in parse_override(text).items():
            merged.setdefault(section, {}).update(values)
    return merged


def write_outputs(spec: TuneSpec, study: Any, out_dir: Path, ran: int) -> TuneResult:
    """pareto.md, pareto.png and preset.yaml for the study as it stands."""
    front = front_rows(study)
    chosen = choose(front)
    complete = sum(1 for t in study.trials if t.values is not None)
    markdown = front_markdown(spec, front, complete, len(study.trials), chosen)
    atomic_write_bytes(out_dir / "pareto.md", markdown.encode())
    atomic_write_bytes(out_dir / "pareto.json", json.dumps(front, indent=2, default=_json_default).encode())
    plot_front(study, front, out_dir / "pareto.png")
    result = TuneResult(out_dir=out_dir, ran=ran, total=len(study.trials), front=front, chosen=chosen,
                        markdown=markdown)
    if chosen is not None:
        mapping = preset_mapping(spec, chosen["params"])
        header = (f"# Early-exit preset from `simnav tune` study {spec.name}, trial {chosen['number']}: "
                  f"{chosen['gmacs_per_sim_s']:.3f} GMAC / sim s, success {chosen['success']:.2f}, "
                  f"{chosen['collisions_per_trial']:.2f} collisions / trial over {len(spec.worlds)} worlds x "
                  f"{len(spec.seeds)} seeds.\n")
        path = out_dir / "preset.yaml"
        atomic_write_bytes(path, (header + yaml.safe_dump(mapping, sort_keys=False)).encode())
        load_config(SimnavConfig, [path])  # a preset the loader refuses must not be offered
        result.preset = path
        result.copy_command = f"cp {path} configs/early_exit/{spec.name}.yaml"
    return result


def _json_default(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, np.generic):
        return value.item()
    return str(value)
