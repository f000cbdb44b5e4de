"""Locate the shipped worlds, configs and weights in a source checkout or an installed wheel."""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def _shared_dir(name: str) -> Path:
    """Return the directory of shipped data `name` ("worlds" or "configs").

    A source checkout or editable install keeps them at the repository root, next to the
    package; a regular install puts them inside the package as `_share/<name>`.
    """
    for candidate in (_PACKAGE_DIR.parent / name, _PACKAGE_DIR / "_share" / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"shipped directory '{name}' not found next to {_PACKAGE_DIR}; reinstall simnav")


def worlds_dir() -> Path:
    """Directory of the shipped world files (YAML scenes, meshes, BARN JSON)."""
    return _shared_dir("worlds")


def configs_dir() -> Path:
    """Directory of the shipped YAML presets."""
    return _shared_dir("configs")


def weights_dir() -> Path:
    """Directory of the shipped network checkpoints (inside the package)."""
    return _PACKAGE_DIR / "weights"
