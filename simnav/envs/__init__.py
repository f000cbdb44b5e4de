"""Gymnasium environments. Importing this package registers `simnav/StereoNav-v0` (no pybullet import yet).

Example::

    import gymnasium as gym
    import simnav.envs  # noqa: F401  (gymnasium < 1.0 also finds it through the `gymnasium.envs` entry point)
    env = gym.make("simnav/StereoNav-v0", world="barn:1", overrides=["perception.backend=oracle"])
"""

from __future__ import annotations

ENV_ID = "simnav/StereoNav-v0"


def register_envs() -> None:
    """Register the simnav environments with gymnasium (idempotent; the `gymnasium.envs` entry point)."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        # A string entry point: the environment module (and pybullet) load only when an env is made.
        register(id=ENV_ID, entry_point="simnav.envs.stereo_nav:StereoNavEnv")


register_envs()

__all__ = ["ENV_ID", "register_envs"]
