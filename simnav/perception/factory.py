"""Build the perception backend a config names: a built-in one, or a plug-in (simnav.perception.plugin)."""

from __future__ import annotations

import cv2

from simnav.config import BUILTIN_BACKENDS, SimnavConfig
from simnav.errors import ConfigError
from simnav.perception.base import Perceiver
from simnav.perception.oracle import OraclePerceiver
from simnav.perception.sgbm import SgbmPerceiver
from simnav.plugins import is_plugin_spec

BACKENDS = BUILTIN_BACKENDS


def check_backend(backend: str) -> None:
    """Refuse a backend that is neither a built-in name nor a plug-in spec (nothing is imported).

    Raises:
        ConfigError: one line naming the choices.
    """
    if backend not in BACKENDS and not is_plugin_spec(backend):
        raise ConfigError(f"unknown perception backend {backend!r}: choose one of {', '.join(BACKENDS)}, or a "
                          f"plug-in package.module:callable or path/to/file.py[:callable]")


def make_perceiver(cfg: SimnavConfig) -> Perceiver:
    """The backend `cfg.perception.backend` on the ROI `cfg.occupancy`.

    Raises:
        ConfigError: unknown backend, a checkpoint that does not fit the camera or ROI, or a plug-in that cannot
            be found or returns no Perceiver.
        PluginError: building a plug-in raised.
    """
    grid = cfg.occupancy.grid()
    backend = cfg.perception.backend
    check_backend(backend)
    if backend == "oracle":
        return OraclePerceiver(grid)
    if backend == "sgbm":
        # OpenCV's default is one thread per core; trials running side by side would oversubscribe the cores.
        cv2.setNumThreads(cfg.perception.threads)
        return SgbmPerceiver(grid, cfg.perception.sgbm)
    if backend == "stereovoxelnet":
        from simnav.perception.network_backend import StereoVoxelNetPerceiver

        return StereoVoxelNetPerceiver.from_config(cfg)
    from simnav.perception.plugin import load_plugin

    return load_plugin(cfg)
