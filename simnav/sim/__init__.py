"""Simulation: the only package that imports pybullet (worlds, robot, stereo rig, contacts, sensor model)."""

import os
import sys


def _import_pybullet_quietly() -> None:
    """Import pybullet with its banner muted.

    Importing pybullet writes "pybullet build time: ..." straight to file descriptor 2, which would put a second
    line beside the CLI's one-line errors and into every worker's stderr. The descriptor is pointed at /dev/null
    for the import only; an import error still raises as usual.
    """
    if "pybullet" in sys.modules:
        return
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


_import_pybullet_quietly()
