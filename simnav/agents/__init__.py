"""Navigation agents: the interface the trial loop drives, finding one by name, and the default agent.

Modules: `base` (the Agent protocol and AgentStep), `loading` (how `trial.agent` names an agent), `stereo_dwa`
(the default: perception + early exit + costmaps + A* global path + DWA).

The stereo agent is imported from its module, not from here: it brings the perception backends, and torch.
User agents live outside the library (a checkout's top-level agents/ folder, any file, or an installed package's
`simnav.agents` entry point); simnav.agents.loading says how `trial.agent` finds them.
"""

from simnav.agents.base import Agent, AgentStep
from simnav.agents.loading import load_agent

__all__ = ["Agent", "AgentStep", "load_agent"]
