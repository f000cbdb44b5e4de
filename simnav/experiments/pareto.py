"""What a tune study shows: its Pareto front (pareto.md, pareto.json, pareto.png) and the chosen preset.yaml."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from simnav.config import SimnavConfig, format_override, load_config, parse_override
from simnav.experiments.objectives import OBJECTIVES
from simnav.experiments.specs import TuneSpec
from simnav.io import atomic_write_bytes


@dataclass(frozen=True)
class FrontPoint:
    """A Pareto-optimal Optuna trial: its number, objective values, parameters and the folder of its trials."""

    number: int
    gmacs_per_sim_s: float
    success: float
    collisions_per_trial: float
    params: dict[str, Any]
    folder: str


@dataclass(frozen=True)
class StudyOutputs:
    """The front as it stands, the chosen point and what was written."""

    front: list[FrontPoint]
    chosen: FrontPoint | None
    markdown: str
    preset: Path | None
    copy_command: str


def front_points(study: Any) -> list[FrontPoint]:
    """The Pareto-optimal trials, by increasing compute."""
    return [FrontPoint(t.number, *t.values, params=dict(t.params), folder=t.user_attrs.get("folder", ""))
            for t in sorted(study.best_trials, key=lambda t: t.values[0])]


def choose(front: list[FrontPoint]) -> FrontPoint | None:
    """The preset's point: highest success, then fewest collisions, then least compute."""
    if not front:
        return None
    return min(front, key=lambda r: (-r.success, r.collisions_per_trial, r.gmacs_per_sim_s))


def front_markdown(spec: TuneSpec, front: list[FrontPoint], complete: int, total: int,
                   chosen: FrontPoint | None) -> str:
    """The Pareto front as a markdown table."""
    keys = list(spec.params)
    lines = [f"# Tuning {spec.name}: Pareto front", "",
             f"{complete} complete of {total} Optuna trials; each over {len(spec.worlds)} worlds x "
             f"{len(spec.seeds)} seeds. Chosen (*): highest success, then fewest collisions, then least compute.", "",
             "| trial | GMAC / sim s | success | collisions / trial | " + " | ".join(keys) + " |",
             "|---" * (4 + len(keys)) + "|"]
    for r in front:
        mark = " *" if chosen is not None and r.number == chosen.number else ""
        params = " | ".join(_fmt_param(r.params.get(k)) for k in keys)
        lines.append(f"| {r.number}{mark} | {r.gmacs_per_sim_s:.3f} | {r.success:.2f} "
                     f"| {r.collisions_per_trial:.2f} | {params} |")
    return "\n".join(lines) + "\n"


def _fmt_param(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def plot_front(study: Any, front: list[FrontPoint], path: Path) -> None:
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
        ordered = sorted(front, key=lambda r: r.gmacs_per_sim_s)
        ax.plot([r.gmacs_per_sim_s for r in ordered], [r.success for r in ordered], "o", mfc="none",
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
    fixed = [o for o in spec.set if o.partition("=")[0].strip().startswith("early_exit.")]
    for text in (*fixed, *(format_override(k, v) for k, v in sorted(params.items()))):
        for section, values in parse_override(text).items():
            merged.setdefault(section, {}).update(values)
    return merged


def write_study_outputs(spec: TuneSpec, study: Any, out_dir: Path) -> StudyOutputs:
    """pareto.md, pareto.json, pareto.png and (once a trial completed) preset.yaml for the study as it stands."""
    front = front_points(study)
    chosen = choose(front)
    complete = sum(1 for t in study.trials if t.values is not None)
    markdown = front_markdown(spec, front, complete, len(study.trials), chosen)
    atomic_write_bytes(out_dir / "pareto.md", markdown.encode())
    atomic_write_bytes(out_dir / "pareto.json", json.dumps([dataclasses.asdict(r) for r in front], indent=2,
                                                           default=_json_default).encode())
    plot_front(study, front, out_dir / "pareto.png")
    if chosen is None:
        return StudyOutputs(front, None, markdown, None, "")
    header = (f"# Early-exit preset from `simnav tune` study {spec.name}, trial {chosen.number}: "
              f"{chosen.gmacs_per_sim_s:.3f} GMAC / sim s, success {chosen.success:.2f}, "
              f"{chosen.collisions_per_trial:.2f} collisions / trial over {len(spec.worlds)} worlds x "
              f"{len(spec.seeds)} seeds.\n")
    path = out_dir / "preset.yaml"
    atomic_write_bytes(path, (header + yaml.safe_dump(preset_mapping(spec, chosen.params), sort_keys=False)).encode())
    load_config(SimnavConfig, [path])  # a preset the loader refuses must not be offered
    return StudyOutputs(front, chosen, markdown, path, f"cp {path} configs/early_exit/{spec.name}.yaml")


def _json_default(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, np.generic):
        return value.item()
    return str(value)
