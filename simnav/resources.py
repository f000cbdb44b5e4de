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


def preset_path(kind: str, name_or_path: str | Path) -> Path:
    """Resolve a preset name (`sim`) to `configs/<kind>/sim.yaml`; a YAML path or an existing file is returned as is.

    Raises:
        ConfigError: no such preset (the message lists the known ones).
    """
    from simnav.errors import ConfigError  # noqa: PLC0415 - resources stays import-light

    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.is_file():
        return path
    candidate = configs_dir() / kind / f"{name_or_path}.yaml"
    if not candidate.is_file():
        known = sorted(p.stem for p in (configs_dir() / kind).glob("*.yaml"))
        raise ConfigError(f"{kind} preset {name_or_path!r} not found; known presets: {', '.join(known)}")
    return candidate


def weights_dir() -> Path:
    """Directory of the shipped network checkpoints (inside the package)."""
    return _PACKAGE_DIR / "weights"
