"""Multi-objective tuning of an early-exit policy's parameters with Optuna (the `tune` extra).

The tune file is a `simnav.experiments.specs.TuneSpec` (its format is described there). Objectives, each over
the fixed world x seed set: minimise perception GMAC per simulated second, maximise the success rate, minimise
collisions per trial (simnav.experiments.objectives). One Optuna trial is a sweep with a single grid point (the
sampled parameters) run by `simnav.experiments.sweep.run_sweep`, so its simulation trials are written, resumed and
summarised as a sweep's are, under `<out>/points/<params id>/`; a parameter set sampled twice reuses its results.

The study lives in an Optuna storage, by default `sqlite:///<out>/study.db`: running the command again adds trials
to the same study, and several `simnav tune` processes (or machines, with a database URL) can share one.
Each run writes `pareto.md` (the Pareto front as a table), `pareto.png` and `preset.yaml`, the chosen parameters
(the front's point with the highest success, then fewest collisions, then least compute) as a config preset
(simnav.experiments.pareto).
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from simnav.config import SimnavConfig, format_override, load_config
from simnav.errors import ConfigError, MissingExtraError
from simnav.experiments.jobs import sweep_jobs, validate_sweep
from simnav.experiments.objectives import OBJECTIVES, PointFailedError, point_objectives
from simnav.experiments.pareto import FrontPoint, write_study_outputs
from simnav.experiments.specs import ParamSpec, TuneSpec, point_id, read_tune
from simnav.experiments.sweep import run_sweep

log = logging.getLogger(__name__)

OPTUNA_MISSING = "install the tune extra: pip install 'simnav[tune]'"


def load_tune(path: Path | str) -> TuneSpec:
    """Read and check a tune file; every parameter's bounds and every world are checked against the config.

    Raises:
        ConfigError: unknown key, empty search space or world list, a parameter that is not a config key or whose
            bounds the config refuses.
        WorldError: an unknown world.
    """
    spec = read_tune(path)
    validate_tune(spec)
    return spec


def validate_tune(spec: TuneSpec) -> None:
    """Resolve the config at each parameter's extremes and every world, so that bad input fails before a trial."""
    for key, param in spec.params.items():
        for value in param.extremes():
            try:
                load_config(SimnavConfig, spec.configs, (*spec.set, format_override(key, value)))
            except ConfigError as exc:
                raise ConfigError(f"tune {spec.name}: params.{key} = {value!r}: {exc}") from None
    point = spec.point({k: p.extremes()[0] for k, p in spec.params.items()})
    validate_sweep(point, sweep_jobs(point, Path(".")))


def import_optuna() -> ModuleType:
    """The `optuna` module, or MissingExtraError naming the extra to install."""
    try:
        import optuna  # noqa: PLC0415 - optional dependency
    except ImportError:
        raise MissingExtraError(OPTUNA_MISSING) from None
    return optuna


def suggest(trial: Any, params: Mapping[str, ParamSpec]) -> dict[str, Any]:
    """Draw every parameter of the search space from an Optuna trial."""
    values: dict[str, Any] = {}
    for key, p in params.items():
        if p.type == "categorical":
            values[key] = trial.suggest_categorical(key, list(p.choices))
        elif p.type == "int":
            values[key] = trial.suggest_int(key, int(p.low), int(p.high), step=int(p.step or 1), log=p.log)
        else:
            step = None if p.step is None else float(p.step)
            values[key] = trial.suggest_float(key, float(p.low), float(p.high), step=step, log=p.log)
    return values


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
    front: list[FrontPoint] = field(default_factory=list)
    chosen: FrontPoint | None = None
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
    outputs = write_study_outputs(spec, study, out_dir)
    return TuneResult(out_dir=out_dir, ran=len(study.trials) - before, total=len(study.trials), front=outputs.front,
                      chosen=outputs.chosen, markdown=outputs.markdown, preset=outputs.preset,
                      copy_command=outputs.copy_command)
