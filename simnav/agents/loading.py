"""Finding the agent that `trial.agent` names, and building it from the config.

`trial.agent` takes one of, tried in this order:
1. a built-in name: `stereo_dwa` (simnav.agents.stereo_dwa, the default);
2. the name of an entry point in the group `simnav.agents`, which an installed package declares in its
   pyproject.toml: `[project.entry-points."simnav.agents"]` then `my_agent = "my_package.agent:build_agent"`;
3. a bare NAME with a file `agents/NAME.py` in the current directory (a checkout's top-level agents/ folder,
   where user agents and examples live; it is not an installed package);
4. a path to a Python file, absolute or relative to the current directory: `path/to/agent.py` or
   `path/to/agent.py:callable`;
5. `package.module:callable`, importable from sys.path.
Without `:callable` the module's `build_agent` is used. It is called with the resolved SimnavConfig and returns an
Agent (simnav.agents.base).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from simnav.agents.base import Agent
from simnav.config import SimnavConfig
from simnav.errors import ConfigError

#: The entry-point group installed packages register their agents in.
ENTRY_POINT_GROUP = "simnav.agents"

#: Built-in agent name -> "module:callable". Named as strings so that importing this module stays light (the
#: stereo agent imports the perception backends, and with them torch).
BUILTIN_AGENTS: dict[str, str] = {"stereo_dwa": "simnav.agents.stereo_dwa:build_agent"}

#: Where the default agent lived before it moved into simnav, for a clear message to old configs.
_MOVED_MODULES = {"agents.stereo_dwa": "simnav.agents.stereo_dwa"}

AgentFactory = Callable[[SimnavConfig], Agent]


def load_agent(name: str, cfg: SimnavConfig) -> Agent:
    """Build the agent `name` (see the module docstring for the forms it takes) from `cfg`.

    Raises:
        ConfigError: the agent cannot be found, or its module has no such callable.
    """
    return agent_factory(name)(cfg)


def agent_factory(name: str) -> AgentFactory:
    """The callable that builds the agent `name`, without calling it.

    Raises:
        ConfigError: the agent cannot be found, or its module has no such callable.
    """
    if name in BUILTIN_AGENTS:
        return _from_module(BUILTIN_AGENTS[name], name)
    target, _, attr = name.partition(":")
    if target.endswith(".py"):
        path = Path(target)
        return _callable(_load_file(path, name), attr or "build_agent", name, str(path))
    if attr:
        return _from_module(name, name)
    entry_points = importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
    matches = [ep for ep in entry_points if ep.name == name]
    if matches:
        return matches[0].load()
    local = Path("agents") / f"{name}.py"
    if local.is_file():
        return _callable(_load_file(local, name), "build_agent", name, str(local))
    installed = sorted({*BUILTIN_AGENTS, *(ep.name for ep in entry_points)})
    raise ConfigError(f"trial.agent: unknown agent {name!r}; use one of {', '.join(installed)}, put agents/{name}.py "
                      f"(exposing build_agent(cfg)) in the current directory, or pass path/to/file.py[:callable] "
                      f"or package.module:callable")


def _from_module(spec: str, name: str) -> AgentFactory:
    """Import `module:callable` (`spec`); `name` is what the user wrote, for messages."""
    module_name, _, attr = spec.partition(":")
    if module_name in _MOVED_MODULES:
        # Checked before importing: a stale install of an older simnav may still provide the old module.
        raise ConfigError(f"trial.agent: {module_name} moved into simnav; use trial.agent=stereo_dwa "
                          f"(or {_MOVED_MODULES[module_name]}:{attr})")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if not (exc.name and module_name.startswith(exc.name)):
            raise  # the agent's module exists but one of its own imports is missing
        raise ConfigError(f"trial.agent: cannot import {module_name!r} for agent {name!r}; for a file in agents/ "
                          f"pass its path, agents/<file>.py:{attr}") from None
    return _callable(module, attr, name, module_name)


def _load_file(path: Path, name: str) -> ModuleType:
    """Import the Python file `path` as a module of its own, once per resolved path."""
    resolved = path.expanduser().resolve()
    if not resolved.is_file():
        raise ConfigError(f"trial.agent: {name!r}: no such file {resolved}")
    # A name derived from the path: the same file loads once, two files of the same name do not clash, and the
    # module is in sys.modules (dataclasses and pickling look classes up there).
    digest = hashlib.sha1(str(resolved).encode()).hexdigest()[:10]
    module_name = f"simnav_user_agent_{resolved.stem}_{digest}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, resolved)
    if spec is None or spec.loader is None:
        raise ConfigError(f"trial.agent: {name!r}: {resolved} cannot be imported as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[module_name]
        raise
    return module


def _callable(module: ModuleType, attr: str, name: str, where: str) -> AgentFactory:
    """`module.attr`, checked to be callable; `where` names the module or file in the message."""
    factory = getattr(module, attr, None)
    if not callable(factory):
        raise ConfigError(f"trial.agent: {name!r}: {where} has no callable {attr!r}")
    return factory
