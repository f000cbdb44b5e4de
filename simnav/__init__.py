"""simnav: a simulation-in-the-loop testbed for stereo-vision obstacle avoidance."""

__version__ = "0.1.0"
