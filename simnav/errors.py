"""Exceptions raised by the library; the CLI turns them into one-line errors with exit code 2."""


class SimnavError(Exception):
    """Base class of every user-facing error: bad input that the user can fix."""


class ConfigError(SimnavError):
    """A configuration key is unknown, has the wrong type or is out of range."""


class WorldError(SimnavError):
    """A world source cannot be found, parsed or built (missing file, bad YAML, mesh without UVs...)."""


class PoseError(SimnavError):
    """A requested robot pose or goal is invalid (inside an obstacle, outside the world)."""


class MissingExtraError(SimnavError):
    """An optional dependency that a command needs is not installed (the message names the extra)."""


class ExecutorError(SimnavError):
    """An executor cannot run trials: e.g. a Ray cluster that cannot be reached."""


class PluginError(SimnavError):
    """A user's plug-in (e.g. a perception backend) failed or broke its protocol while running; names the plug-in."""
