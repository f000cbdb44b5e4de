"""How `trial.agent` finds an agent: built-in names, entry points, the agents/ folder, file paths, module:callable."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import pytest

from simnav.agents import loading
from simnav.agents.loading import ENTRY_POINT_GROUP, agent_factory, load_agent
from simnav.agents.stereo_dwa import StereoDwaAgent, build_agent
from simnav.config import load_config
from simnav.errors import ConfigError
from simnav.types import Odometry, Pose2D, Twist

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "agents" / "straight_to_goal.py"


def test_the_default_agent_is_built_in():
    assert load_config().trial.agent == "stereo_dwa"
    assert agent_factory("stereo_dwa") is build_agent
    assert agent_factory("simnav.agents.stereo_dwa:StereoDwaAgent") is StereoDwaAgent


def test_a_bare_name_finds_agents_folder_of_the_current_directory(monkeypatch):
    monkeypatch.chdir(ROOT)
    agent = load_agent("straight_to_goal", load_config())
    assert agent.name == "straight_to_goal"
    agent.reset(Pose2D(0.0, 0.0, 0.0), (3.0, 0.0))
    step = agent.act(None, Odometry(Pose2D(0.0, 0.0, 0.0), Twist(), 0.0))
    assert step.twist.v_mps > 0 and step.twist.w_radps == 0 and step.perception.level == 0


def test_a_file_path_loads_from_anywhere_and_once(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="unknown agent 'straight_to_goal'"):
        agent_factory("straight_to_goal")  # no agents/ folder here
    first = agent_factory(f"{EXAMPLE}")
    assert agent_factory(f"{EXAMPLE}:build_agent") is first
    assert agent_factory(f"{EXAMPLE}:StraightToGoalAgent").__name__ == "StraightToGoalAgent"
    with pytest.raises(ConfigError, match="has no callable 'nope'"):
        agent_factory(f"{EXAMPLE}:nope")
    with pytest.raises(ConfigError, match="no such file"):
        agent_factory("elsewhere/missing.py")


def test_an_installed_package_registers_agents_as_entry_points(monkeypatch):
    point = importlib.metadata.EntryPoint(name="mine", value="simnav.agents.stereo_dwa:build_agent",
                                          group=ENTRY_POINT_GROUP)
    monkeypatch.setattr(loading.importlib.metadata, "entry_points",
                        lambda group: [point] if group == ENTRY_POINT_GROUP else [])
    assert agent_factory("mine") is build_agent
    with pytest.raises(ConfigError, match="use one of mine, stereo_dwa"):
        agent_factory("theirs")


def test_the_old_top_level_name_says_what_to_write_now():
    with pytest.raises(ConfigError) as caught:
        agent_factory("agents.stereo_dwa:StereoDwaAgent")
    message = str(caught.value)
    assert "trial.agent=stereo_dwa" in message and "simnav.agents.stereo_dwa:StereoDwaAgent" in message
    assert "\n" not in message
    with pytest.raises(ConfigError, match="cannot import 'no_such_package.agent'"):
        agent_factory("no_such_package.agent:build_agent")


def test_a_module_spec_falls_back_to_the_current_directory(monkeypatch):
    # The `simnav` console script does not put the current directory on sys.path; the module is found as a file.
    import sys

    monkeypatch.chdir(ROOT)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(ROOT))])
    for name in [m for m in sys.modules if m == "agents" or m.startswith("agents.")]:
        monkeypatch.delitem(sys.modules, name)
    factory = agent_factory("agents.straight_to_goal:build_agent")
    assert factory(load_config()).name == "straight_to_goal"
