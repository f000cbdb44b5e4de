"""Finding the user code a config key names: `path/to/file.py[:callable]` or `package.module:callable`.

The two plug-in points, `trial.agent` (simnav.agents.loading) and `perception.backend`
(simnav.perception.factory), find their callables with these rules:
- `path/to/file.py[:callable]`: a Python file, absolute or relative to the current directory, imported once per
  resolved path as a module of its own (two files of the same name do not clash);
- `package.module:callable`: imported from sys.path; when the module is not there, `package/module.py` (or
  `package/module/__init__.py`) under the current directory is loaded as a file instead. So `examples.stereo_bm:build`
  works from a checkout's root both under `python -m simnav` (which puts the current directory on sys.path) and
  under the `simnav` console script (which does not).
A lookup failure is a ConfigError of one line that starts with the config key and names what the user wrote; a
module that exists but fails inside (a missing dependency of its own, an error at import) raises as it is.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

from simnav.errors import ConfigError


def is_plugin_spec(text: str) -> bool:
    """Whether `text` has the form of a plug-in spec: `module:callable`, or `path.py` with an optional `:callable`."""
    target, _, _ = text.partition(":")
    return ":" in text or target.endswith(".py")


def split_spec(text: str) -> tuple[str, str]:
    """`target[:callable]` -> (target, callable or "")."""
    target, _, attr = text.partition(":")
    return target, attr


def load_file(path: Path, key: str, name: str) -> ModuleType:
    """Import the Python file `path` as a module of its own, once per resolved path.

    Args:
        path: the file, absolute or relative to the current directory.
        key: the config key being resolved, for messages (`trial.agent`).
        name: what the user wrote, for messages.

    Raises:
        ConfigError: no such file, or not importable as a module.
    """
    resolved = path.expanduser().resolve()
    if not resolved.is_file():
        raise ConfigError(f"{key}: {name!r}: no such file {resolved}")
    # A name derived from the path: the same file loads once, two files of the same name do not clash, and the
    # module is in sys.modules (dataclasses and pickling look classes up there).
    digest = hashlib.sha1(str(resolved).encode()).hexdigest()[:10]
    module_name = f"simnav_user_{resolved.stem}_{digest}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, resolved)
    if spec is None or spec.loader is None:
        raise ConfigError(f"{key}: {name!r}: {resolved} cannot be imported as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[module_name]
        raise
    return module


def local_module_file(module_name: str, root: Path | None = None) -> Path | None:
    """The file under `root` (default: the current directory) that `module_name` would be, if there is one."""
    base = (root if root is not None else Path.cwd()).joinpath(*module_name.split("."))
    for candidate in (base.with_name(base.name + ".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def import_module(module_name: str, key: str, name: str, what: str = "", hint: str = "") -> ModuleType:
    """Import `module_name` from sys.path, else from the current directory (see the module docstring).

    Args:
        module_name: the dotted module name.
        key: the config key being resolved, for messages.
        name: what the user wrote, for messages.
        what: the kind of plug-in with a trailing space (`agent `), for messages.
        hint: appended to the message when the module is found nowhere.

    Raises:
        ConfigError: the module is neither importable nor a file under the current directory.
        ModuleNotFoundError: the module exists but one of its own imports is missing (the user's to fix).
    """
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if not (exc.name and module_name.startswith(exc.name)):
            raise  # the module exists but one of its own imports is missing
        local = local_module_file(module_name)
        if local is not None:
            return load_file(local, key, name)
        raise ConfigError(f"{key}: cannot import {module_name!r} for {what}{name!r}{hint}") from None


def get_callable(module: ModuleType, attr: str, key: str, name: str, where: str) -> Callable[..., Any]:
    """`module.attr`, checked to be callable; `where` names the module or file in the message.

    Raises:
        ConfigError: the module has no such attribute, or it is not callable.
    """
    found = getattr(module, attr, None)
    if not callable(found):
        raise ConfigError(f"{key}: {name!r}: {where} has no callable {attr!r}")
    return found


def find_callable(text: str, key: str, default_attr: str, what: str = "", hint: str = "") -> Callable[..., Any]:
    """The callable a plug-in spec names, without calling it.

    Args:
        text: `path/to/file.py[:callable]` or `package.module:callable`.
        key: the config key being resolved, for messages.
        default_attr: the callable a file spec without `:callable` names (`build_agent`).
        what: the kind of plug-in with a trailing space (`agent `), for messages.
        hint: appended to the message when a module is found nowhere.

    Raises:
        ConfigError: one line naming the key, what was written and what is missing.
    """
    target, attr = split_spec(text)
    if target.endswith(".py"):
        path = Path(target)
        return get_callable(load_file(path, key, text), attr or default_attr, key, text, str(path))
    if not target or not attr:
        raise ConfigError(f"{key}: {text!r}: expected package.module:callable or path/to/file.py[:callable]")
    return get_callable(import_module(target, key, text, what, hint), attr, key, text, target)
