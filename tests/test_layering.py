"""The layers of simnav, read from the import statements of every module (ast, nothing is imported).

Rules, each failure names the file, the imported module and the rule:
- pybullet is imported only under simnav/sim/;
- torch is imported only under simnav/perception/ and simnav/training/;
- a layer imports only the layers below it (LAYERS, bottom first);
- the packages of one layer sit side by side and do not import each other, except the edges in SIDEWAYS.

Every import counts: module level, inside functions (the lazy imports of cli.py), under TYPE_CHECKING, and the
literal names given to importlib.import_module / __import__.
"""

from __future__ import annotations

import ast
import runpy
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "simnav"

#: Bottom first; a unit is a top-level module or package of simnav (`simnav/<unit>.py`, `simnav/<unit>/`).
#: The foundation (the first entry) is the shared vocabulary: its modules may import each other.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("__init__", "types", "body", "config", "voxels", "io", "errors", "resources", "processes", "plugins",
     "allocator"),
    ("sim", "perception", "mapping", "planning"),
    # The agents compose perception, mapping and planning; the trial loop and the env drive them through the
    # Agent protocol, so they sit between the parts and the trials.
    ("agents",),
    ("trials", "data", "training"),
    ("envs", "experiments"),
    ("cli",),
    ("__main__",),  # `python -m simnav` runs the command line
)

#: Imports allowed between side-by-side packages, (importer, imported) -> why.
SIDEWAYS: dict[tuple[str, str], str] = {
    # The planners read the costmap through its own queries (cost_at, footprint_check, world_to_cell, the cost
    # constants); recasting those as plain arrays in types.py is a bigger change than the layering needs.
    # The edge is one way: mapping never imports planning.
    ("planning", "mapping"): "planning reads mapping's Costmap",
    # The torch Datasets wrap data's on-disk layout and readers (architecture: training sits on data).
    ("training", "data"): "training's Datasets read data's layout",
}

RULE_PYBULLET = "pybullet is imported only under simnav/sim/"
RULE_TORCH = "torch is imported only under simnav/perception/ and simnav/training/"
RULE_UPWARD = "a layer imports only the layers below it"
RULE_SIDEWAYS = "side-by-side packages of one layer do not import each other"

_LAYER_OF = {unit: index for index, layer in enumerate(LAYERS) for unit in layer}


def unit_of(rel: Path) -> str:
    """The unit of a file given relative to simnav/: `sim/robot.py` -> `sim`, `config.py` -> `config`."""
    return rel.parts[0].removesuffix(".py")


def imported_modules(source: str, rel: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in `source`, the file `rel` under simnav/.

    `from simnav import x` yields `simnav.x`, so a submodule imported that way counts as its own unit.
    """
    package = ("simnav", *rel.parent.parts)  # what `from . import` means in this file, an __init__.py included
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source, filename=str(rel))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1])
                module = f"{base}.{node.module}" if node.module else base
            else:
                module = node.module or ""
            if module == "simnav":
                found += [(node.lineno, f"simnav.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, module))
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
            if name in ("import_module", "__import__"):
                found.append((node.lineno, node.args[0].value))
    return found


def violations(rel: Path, source: str) -> list[str]:
    """Every rule `source` (the file simnav/`rel`) breaks, one message per import."""
    unit = unit_of(rel)
    if unit not in _LAYER_OF:
        return [f"simnav/{rel}: unit {unit!r} is in no layer; add it to LAYERS in tests/test_layering.py"]
    messages = []
    for line, module in imported_modules(source, rel):
        where = f"simnav/{rel}:{line} imports {module}"
        top = module.split(".")[0]
        if top.startswith("pybullet") and unit != "sim":
            messages.append(f"{where}: {RULE_PYBULLET}")
        if top.startswith("torch") and unit not in ("perception", "training"):
            messages.append(f"{where}: {RULE_TORCH}")
        if top != "simnav" or module == "simnav":
            continue
        target = module.split(".")[1]
        if target == unit or target not in _LAYER_OF:
            continue  # within the unit; an unknown name is a missing module, which the import itself reports
        mine, theirs = _LAYER_OF[unit], _LAYER_OF[target]
        if theirs > mine:
            messages.append(f"{where}: {RULE_UPWARD} ({unit} is in layer {mine}, {target} in layer {theirs})")
        elif theirs == mine and mine > 0 and (unit, target) not in SIDEWAYS:
            messages.append(f"{where}: {RULE_SIDEWAYS} ({unit} and {target} are both in layer {mine})")
    return messages


def library_files() -> list[Path]:
    """Every module of the library, relative to simnav/."""
    return sorted(path.relative_to(PACKAGE) for path in PACKAGE.rglob("*.py"))


def test_the_library_keeps_its_layers():
    broken = [message for rel in library_files() for message in violations(rel, (PACKAGE / rel).read_text())]
    assert not broken, "layering rules broken:\n" + "\n".join(broken)


def test_the_library_has_modules_to_check():
    units = {unit_of(rel) for rel in library_files()}
    assert {"sim", "perception", "mapping", "planning", "agents", "trials", "data", "training", "cli"} <= units


@pytest.mark.parametrize(("rel", "source", "rule"), [
    ("trials/loop.py", "import pybullet as p", RULE_PYBULLET),
    ("envs/stereo_nav.py", "def f():\n    import pybullet_data", RULE_PYBULLET),
    ("data/dataset.py", "from torch.utils.data import Dataset", RULE_TORCH),
    ("mapping/costmap.py", "import torch", RULE_TORCH),
    ("sim/snapshot.py", "from simnav.perception.base import Perceiver", RULE_SIDEWAYS),
    ("sim/scene.py", "from simnav.trials.loop import TrialLoop", RULE_UPWARD),
    ("mapping/costmap.py", "from simnav.planning import dwa", RULE_SIDEWAYS),
    ("trials/agent.py", "import importlib\nimportlib.import_module('simnav.envs')", RULE_UPWARD),
    ("data/generate.py", "from simnav.training import train", RULE_SIDEWAYS),
    ("perception/sgbm.py", "from ..trials import runner", RULE_UPWARD),
    ("config.py", "from simnav import sim", RULE_UPWARD),
    ("agents/stereo_dwa.py", "from simnav.trials.agent import AgentStep", RULE_UPWARD),
])
def test_the_checker_catches_a_broken_rule(rel, source, rule):
    messages = violations(Path(rel), source)
    assert len(messages) == 1 and rule in messages[0] and messages[0].startswith(f"simnav/{rel}:")


@pytest.mark.parametrize(("rel", "source"), [
    ("sim/robot.py", "import pybullet as p"),
    ("training/data.py", "import torch\nfrom simnav.data.layout import DatasetError"),
    ("planning/dwa.py", "from simnav.mapping.costmap import Costmap"),
    ("trials/runner.py", "from simnav.sim.scene import open_scene\nfrom .loop import TrialLoop"),
    ("cli.py", "def f():\n    from simnav.trials.runner import run_trial"),
    ("config.py", "from simnav.types import Pose2D"),
])
def test_the_checker_passes_allowed_imports(rel, source):
    assert violations(Path(rel), source) == []


def test_the_install_ships_no_top_level_agents_package(monkeypatch):
    # User agents live in the top-level agents/ folder of a checkout; only simnav itself is installed.
    captured = {}
    monkeypatch.setattr("setuptools.setup", lambda **kwargs: captured.update(kwargs))
    monkeypatch.chdir(ROOT)
    runpy.run_path(str(ROOT / "setup.py"))
    assert captured["packages"] and all(name.split(".")[0] == "simnav" for name in captured["packages"])
    assert not (ROOT / "agents" / "__init__.py").exists()
