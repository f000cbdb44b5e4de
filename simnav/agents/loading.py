"""Finding the agent that `trial.agent` names, and building it from the config.

`trial.agent` takes one of, tried in this order:
1. a built-in name: `stereo_dwa` (simnav.agents.stereo_dwa, the default);
2. the name of an entry point in the group `simnav.agents`, which an installed package declares in its
   pyproject.toml: `[project.entry-points."simnav.agents"]` then `my_agent = "my_package.agent:build_agent"`;
3. a bare NAME with a file `agents/NAME.py` in the current directory (a checkout's top-level agents/ folder,
   where user agents and examples live; it is not an installed package);
4. a path to a Python file, absolute or relative to the current directory: `path/to/agent.py` or
   `path/to/agent.py:callable`;
5. `package.module:callable`, importable from sys.path, else `package/module.py` under the current directory.
Without `:callable` the module's `build_agent` is used. It is called with the resolved SimnavConfig and returns an
Agent (simnav.agents.base). Forms 4 and 5 are the generic plug-in rules of simnav.plugins, which the perception
backends share.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Callable
from pathlib import Path

from simnav import plugins
from simnav.agents.base import Agent
from simnav.config import SimnavConfig
from simnav.errors import ConfigError

#: The config key this module resolves, the start of its messages.
KEY = "trial.agent"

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
    target, attr = plugins.split_spec(name)
    if target.endswith(".py"):
        return plugins.find_callable(name, KEY, "build_agent")
    if attr:
        return _from_module(name, name)
    entry_points = importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
    matches = [ep for ep in entry_points if ep.name == name]
    if matches:
        return matches[0].load()
    local = Path("agents") / f"{name}.py"
    if local.is_file():
        return plugins.get_callable(plugins.load_file(local, KEY, name), "build_agent", KEY, name, str(local))
    installed = sorted({*BUILTIN_AGENTS, *(ep.name for ep in entry_points)})
    raise ConfigError(f"trial.agent: unknown agent {name!r}; use one of {', '.join(installed)}, put agents/{name}.py "
                      f"(exposing build_agent(cfg)) in the current directory, or pass path/to/file.py[:callable] "
                      f"or package.module:callable")


def _from_module(spec: str, name: str) -> AgentFactory:
    """Import `module:callable` (`spec`); `name` is what the user wrote, for messages."""
    module_name, attr = plugins.split_spec(spec)
    if module_name in _MOVED_MODULES:
        # Checked before importing: a stale install of an older simnav may still provide the old module.
        raise ConfigError(f"trial.agent: {module_name} moved into simnav; use trial.agent=stereo_dwa "
                          f"(or {_MOVED_MODULES[module_name]}:{attr})")
    module = plugins.import_module(module_name, KEY, name, "agent ",
                                   f"; for a file in agents/ pass its path, agents/<file>.py:{attr}")
    return plugins.get_callable(module, attr, KEY, name, module_name)
