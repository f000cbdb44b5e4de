"""Build the perception backend a config names."""

from __future__ import annotations

import cv2

from simnav.config import SimnavConfig
from simnav.perception.base import Perceiver
from simnav.perception.oracle import OraclePerceiver
from simnav.perception.sgbm import SgbmPerceiver

BACKENDS = ("oracle", "sgbm", "stereovoxelnet")


def make_perceiver(cfg: SimnavConfig) -> Perceiver:
    """The backend `cfg.perception.backend` on the ROI `cfg.occupancy`.

    Raises:
        ConfigError: unknown backend, or a checkpoint that does not fit the camera or ROI.
    """
    grid = cfg.occupancy.grid()
    backend = cfg.perception.backend
    if backend == "oracle":
        return OraclePerceiver(grid)
    if backend == "sgbm":
        # OpenCV's default is one thread per core; trials running side by side would oversubscribe the cores.
        cv2.setNumThreads(cfg.perception.threads)
        return SgbmPerceiver(grid, cfg.perception.sgbm)
    from simnav.perception.network_backend import StereoVoxelNetPerceiver

    return StereoVoxelNetPerceiver.from_config(cfg)
