"""Perception plug-ins: a user's Perceiver, built from `perception.backend`, behind checks of its protocol.

`perception.backend: package.module:callable` (or `path/to/file.py[:callable]`, default callable
`build_perceiver`) is found by simnav.plugins, called with the resolved SimnavConfig, and must return an object
with `infer(frame, max_level) -> (OccupancyPyramid, ComputeRecord)` (simnav.perception.base.Perceiver; the
contract is docs/perception-plugins.md). `PluginPerceiver` wraps it so that every tool treats it as a built-in
backend, and so that its mistakes are one line naming the backend: an exception inside `infer` becomes a
PluginError, and so does a result of the wrong type, ROI or shape. It fills in what a minimal plug-in may leave
out of its ComputeRecord: the level (the one asked for), the active voxels (counted on the pyramid) and, with no
stage times, one stage `infer` of the measured wall time.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from simnav import plugins
from simnav.config import SimnavConfig
from simnav.errors import ConfigError, PluginError, SimnavError
from simnav.perception.base import Perceiver, active_voxels, check_level
from simnav.types import ComputeRecord, StereoFrame
from simnav.voxels import NUM_LEVELS, OccupancyPyramid, VoxelGridSpec

log = logging.getLogger(__name__)

#: The config key plug-ins are named in, the start of lookup messages.
KEY = "perception.backend"
#: The callable a file spec without `:callable` names.
DEFAULT_CALLABLE = "build_perceiver"
#: Where the protocol is written down, for messages.
PROTOCOL_PAGE = "docs/perception-plugins.md"


def one_line(exc: BaseException) -> str:
    """`Type: message` of an exception on one line."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def plugin_factory(backend: str) -> Callable[[SimnavConfig], Any]:
    """The callable the plug-in spec `backend` names, without calling it.

    Raises:
        ConfigError: the module or file cannot be found, or has no such callable.
    """
    return plugins.find_callable(backend, KEY, DEFAULT_CALLABLE, "backend ",
                                 "; pass path/to/file.py:callable, or a module importable from the current "
                                 "directory or sys.path")


def default_name(backend: str) -> str:
    """A plug-in's name when it gives none: its module's or file's last part (`examples.stereo_bm:build`: stereo_bm)."""
    target, _ = plugins.split_spec(backend)
    return re.split(r"[./\\]", target.removesuffix(".py"))[-1] or "plugin"


def load_plugin(cfg: SimnavConfig) -> PluginPerceiver:
    """Build the plug-in `cfg.perception.backend` on the ROI `cfg.occupancy` and check what it returns.

    Raises:
        ConfigError: the plug-in cannot be found, returns no Perceiver, or perceives another ROI.
        SimnavError: the plug-in's own one-line errors (e.g. a bad `perception.options` key) pass unchanged.
        PluginError: building it raised any other exception.
    """
    backend = cfg.perception.backend
    factory = plugin_factory(backend)
    try:
        built = factory(cfg)
    except SimnavError:
        raise
    except Exception as exc:
        log.info("perception backend %r: building it raised", backend, exc_info=True)
        raise PluginError(f"perception backend {backend!r}: building it raised {one_line(exc)}") from exc
    return PluginPerceiver(built, backend, cfg.occupancy.grid())


class PluginPerceiver:
    """A plug-in's perceiver, checked once when built and on every `infer` (see the module docstring).

    Args:
        inner: what the plug-in's callable returned; needs a callable `infer`.
        backend: the spec it was built from (`examples.stereo_bm:build`), named in every message.
        grid: the config's ROI; the plug-in's pyramids must cover exactly this grid.

    Raises:
        ConfigError: `inner` has no `infer`, or its `grid` is another ROI.
    """

    def __init__(self, inner: Any, backend: str, grid: VoxelGridSpec) -> None:
        if not callable(getattr(inner, "infer", None)):
            raise ConfigError(f"{KEY}: {backend!r} returned a {type(inner).__name__}, not a Perceiver (no "
                              f"infer(frame, max_level) method); see {PROTOCOL_PAGE}")
        own = getattr(inner, "grid", grid)
        if own != grid:
            raise ConfigError(f"{KEY}: {backend!r} perceives the ROI {own}, not the config's {grid}; build it on "
                              f"cfg.occupancy.grid()")
        name = getattr(inner, "name", None)
        self.inner: Perceiver = inner
        self.backend = backend
        self.grid = grid
        self.name = re.sub(r"[^A-Za-z0-9_.-]+", "_", name) if isinstance(name, str) and name else \
            default_name(backend)

    def infer(self, frame: StereoFrame, max_level: int = NUM_LEVELS) -> tuple[OccupancyPyramid, ComputeRecord]:
        """The plug-in's occupancy of levels 1..max_level and its compute record, checked.

        Raises:
            PluginError: its `infer` raised, or returned something other than levels 1..max_level of the ROI.
        """
        check_level(max_level)
        start = time.perf_counter()
        try:
            result = self.inner.infer(frame, max_level)
        except Exception as exc:
            # The traceback is for the plug-in's author: `simnav -v ...` shows it, the error stays one line.
            log.info("perception backend %r: infer raised", self.backend, exc_info=True)
            raise PluginError(f"perception backend {self.backend!r}: infer raised {one_line(exc)}") from exc
        wall_ms = (time.perf_counter() - start) * 1e3
        return self._checked(result, max_level, wall_ms)

    def _fail(self, problem: str) -> PluginError:
        return PluginError(f"perception backend {self.backend!r}: infer {problem}; see {PROTOCOL_PAGE}")

    def _checked(self, result: Any, max_level: int, wall_ms: float) -> tuple[OccupancyPyramid, ComputeRecord]:
        """`result` as a pyramid of exactly levels 1..max_level in float32, and a complete compute record."""
        if not (isinstance(result, tuple) and len(result) == 2):
            raise self._fail(f"returned a {type(result).__name__}, expected (OccupancyPyramid, ComputeRecord)")
        pyramid, record = result
        if not isinstance(pyramid, OccupancyPyramid):
            raise self._fail(f"returned a {type(pyramid).__name__} as occupancy, expected an OccupancyPyramid")
        if not isinstance(record, ComputeRecord):
            raise self._fail(f"returned a {type(record).__name__} as its record, expected a ComputeRecord")
        if pyramid.spec != self.grid:
            raise self._fail(f"returned occupancy over {pyramid.spec}, not the config's ROI {self.grid}")
        if pyramid.max_level < max_level:
            raise self._fail(f"returned levels 1..{pyramid.max_level} when asked for 1..{max_level}")
        levels = []
        for level, grid in enumerate(pyramid.probabilities[:max_level], start=1):
            g = self.grid.level_size(level)
            if np.shape(grid) != (g, g, g):
                raise self._fail(f"returned level {level} of shape {np.shape(grid)}, expected {(g, g, g)}")
            levels.append(np.asarray(grid, dtype=np.float32))
        checked = OccupancyPyramid(self.grid, tuple(levels))
        if record.level not in (0, max_level):
            raise self._fail(f"reported level {record.level} when asked for {max_level}")
        record = replace(record, level=max_level, stage_ms=dict(record.stage_ms) or {"infer": wall_ms},
                         active_voxels=tuple(record.active_voxels) or active_voxels(checked))
        return checked, record
